//! Line charts as PNG or SVG, with a bundled font (DejaVu Sans, see `assets/LICENSE-DejaVu.txt`)
//! so that text renders on machines without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::EvalError;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            // The font is bundled and known to parse; a failure would only lose text.
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

/// One named line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend entry.
    pub name: String,
    /// Points `(x, y)`, in drawing order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

impl Line {
    /// A line from its name and points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
        }
    }
}

/// A line chart: title, axis labels and lines.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis (with its unit).
    pub x_label: String,
    /// Label of the y axis (with its unit).
    pub y_label: String,
    /// The lines.
    pub lines: Vec<Line>,
    /// Fixed y range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// A note printed under the title (e.g. a data credit).
    pub note: Option<String>,
    /// Stretches of the x axis shaded behind the lines (e.g. fault windows), with a legend
    /// entry.
    pub shading: Option<Shading>,
    /// Width of the lines, pixels; `None` is 2. Use 1 for dense, jagged lines: a wider line
    /// is drawn as a polygon whose corners overshoot sharp turns.
    pub line_width: Option<u32>,
}

/// Shaded stretches of a chart's x axis, drawn behind its lines over the whole y range.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Shading {
    /// Legend entry.
    pub name: String,
    /// `(start, end)` in x units; stretches outside the lines' x range are cut to it.
    pub spans: Vec<(f64, f64)>,
}

/// Most points drawn per line; longer lines are thinned evenly (the shape of a time series
/// of a few minutes at 100-300 Hz survives that).
const MAX_POINTS: usize = 6000;

fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let finite = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    if points.len() <= MAX_POINTS {
        return finite.collect();
    }
    let step = points.len().div_ceil(MAX_POINTS);
    finite.step_by(step).collect()
}

fn ranges(chart: &Chart, lines: &[Vec<(f64, f64)>]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for &(px, py) in lines.iter().flatten() {
        x = (x.0.min(px), x.1.max(px));
        y = (y.0.min(py), y.1.max(py));
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
        y = (0.0, 1.0);
    }
    if let Some(r) = chart.y_range {
        y = r;
    }
    let widen = |(a, b): (f64, f64)| {
        if b - a > 0.0 {
            let pad = if chart.y_range.is_some() {
                0.0
            } else {
                0.04 * (b - a)
            };
            (a - pad, b + pad)
        } else {
            (a - 0.5 * a.abs().max(1e-9), b + 0.5 * b.abs().max(1e-9))
        }
    };
    let xr = if x.1 > x.0 { x } else { widen(x) };
    (xr, widen(y))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    chart: &Chart,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    register_font();
    let lines: Vec<Vec<(f64, f64)>> = chart.lines.iter().map(|l| thin(&l.points)).collect();
    let ((x0, x1), (y0, y1)) = ranges(chart, &lines);
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = match &chart.note {
        Some(note) => {
            let (h, _) = root.dim_in_pixel();
            let _ = h;
            root.draw(&Text::new(
                note.as_str(),
                (10, root.dim_in_pixel().1 as i32 - 16),
                ("sans-serif", 11).into_font().color(&BLACK.mix(0.7)),
            ))
            .map_err(|e| e.to_string())?;
            root.margin(0, 18, 0, 0)
        }
        None => root,
    };
    let mut cc = ChartBuilder::on(&root)
        .caption(chart.title.as_str(), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    cc.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style(("sans-serif", 13))
        .light_line_style(BLACK.mix(0.06))
        .draw()
        .map_err(|e| e.to_string())?;
    if let Some(shading) = &chart.shading {
        let fill = RGBColor(230, 85, 13).mix(0.18);
        let spans: Vec<(f64, f64)> = shading
            .spans
            .iter()
            .map(|&(a, b)| (a.max(x0), b.min(x1)))
            .filter(|(a, b)| a.is_finite() && b.is_finite() && b >= a)
            .collect();
        cc.draw_series(
            spans
                .iter()
                .map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], fill.filled())),
        )
        .map_err(|e| e.to_string())?
        .label(shading.name.as_str())
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], fill.filled()));
    }
    for (i, (line, pts)) in chart.lines.iter().zip(&lines).enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let width = chart.line_width.unwrap_or(2);
        cc.draw_series(LineSeries::new(
            pts.iter().copied(),
            color.stroke_width(width),
        ))
        .map_err(|e| e.to_string())?
        .label(line.name.as_str())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if chart.lines.len() > 1
        || chart.lines.iter().any(|l| !l.name.is_empty())
        || chart.shading.is_some()
    {
        cc.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// An 8-bit RGB image as PNG bytes, best compression, adaptive filters.
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Best);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

/// The extension of a plot's file name, lower case, if [`save`] can write it (`png`, `svg`).
fn plot_extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .filter(|e| e == "png" || e == "svg")
}

/// Checks that [`save`] can write a plot named `path` (its name ends in `.png` or `.svg`),
/// so that a command can refuse a bad name before it does any work.
pub fn check_name(path: &Path) -> Result<(), EvalError> {
    match plot_extension(path) {
        Some(_) => Ok(()),
        None => Err(EvalError::Plot {
            path: path.to_path_buf(),
            message: "the file name must end in .png or .svg".into(),
        }),
    }
}

/// Draws `chart` into `path` as PNG (if the name ends in `.png`) or SVG (`.svg`), `size`
/// pixels. The file appears whole or not at all.
pub fn save(chart: &Chart, path: &Path, size: (u32, u32)) -> Result<(), EvalError> {
    let plot_err = |message: String| EvalError::Plot {
        path: path.to_path_buf(),
        message,
    };
    check_name(path)?;
    match plot_extension(path).as_deref() {
        Some("svg") => {
            let mut svg = String::new();
            draw(
                SVGBackend::with_string(&mut svg, size).into_drawing_area(),
                chart,
            )
            .map_err(plot_err)?;
            crate::output::write_bytes(path, svg.as_bytes())
        }
        _ => {
            // PNG (the name was checked above), drawn into memory and compressed harder
            // than the bitmap backend's own encoder does (a quarter of the size).
            let (w, h) = size;
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            draw(
                BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
                chart,
            )
            .map_err(plot_err)?;
            let bytes = encode_png(&rgb, size).map_err(|e| plot_err(e.to_string()))?;
            crate::output::write_bytes(path, &bytes)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_png_and_svg_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let chart = Chart {
            title: "sine".into(),
            x_label: "t (s)".into(),
            y_label: "y".into(),
            lines: vec![
                Line::new(
                    "a",
                    (0..100)
                        .map(|i| (i as f64, (i as f64 / 10.0).sin()))
                        .collect(),
                ),
                Line::new("b", vec![(0.0, 0.0), (99.0, 1.0)]),
            ],
            note: Some("note".into()),
            ..Chart::default()
        };
        let png = dir.path().join("a.png");
        save(&chart, &png, (640, 400)).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let svg = dir.path().join("a.svg");
        save(&chart, &svg, (640, 400)).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("sine"));
        assert!(save(&chart, &dir.path().join("a.jpg"), (10, 10)).is_err());
        // Only the two plots are left: no temporary files.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
