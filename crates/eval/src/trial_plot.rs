//! A plot of one recording (`triaid eval --plot`): each filter's attitude error against the
//! recording's truth over time, with the stretches where a gyro fault model acts shaded.
//!
//! The error is BROAD's: the total angle for a filter that uses the magnetometer, the
//! inclination for one that does not (as it is scored). The legend gives each filter's RMSE
//! over the scored (`moving`) samples, the figure the evaluation prints; the lines show every
//! sample with a finite truth, rest phases included.

use std::path::Path;

use crate::evaluate::SeriesEvaluation;
use crate::faults::GyroFault;
use crate::plot::{self, Chart, Line, Shading};
use crate::report::{is_broad_path, BROAD_CREDIT_SHORT};
use crate::EvalError;

/// Size of the plot, pixels.
pub const SIZE: (u32, u32) = (1000, 460);

/// The legend name of a filter: the peers by their crates' names.
fn display_name(filter: &str) -> String {
    let peer = match filter {
        "peer-vqf" => Some("vqf-rs"),
        "peer-vqf-6d" => Some("vqf-rs 6D"),
        "peer-madgwick" => Some("ahrs Madgwick"),
        "peer-mahony" => Some("ahrs Mahony"),
        _ => None,
    };
    match peer {
        Some(p) => format!("{filter} ({p})"),
        None => filter.to_string(),
    }
}

/// What the shading of `fault` marks, for the legend.
fn shading_name(fault: &GyroFault) -> String {
    match fault {
        GyroFault::Freeze { .. } => format!("gyro frozen ({fault})"),
        GyroFault::Drop { .. } => format!("no gyro value ({fault})"),
        GyroFault::Saturate { .. } => format!("an axis clipped ({fault})"),
        GyroFault::BiasStep { .. } => format!("after the bias step ({fault})"),
        GyroFault::Scale { .. } => format!("every row ({fault}, not shaded)"),
    }
}

/// The chart of `eval` (one recording, `file`), with the stretches of `fault` shaded.
pub fn chart(eval: &SeriesEvaluation, file: &Path, fault: Option<&GyroFault>) -> Chart {
    let t0 = eval.start;
    let lines = eval
        .series
        .iter()
        .map(|f| {
            let rmse = eval
                .evaluation
                .results
                .iter()
                .find(|r| r.filter == f.filter)
                .map(|r| {
                    if f.uses_magnetometer {
                        r.scores.total_rmse_deg
                    } else {
                        r.scores.inclination_rmse_deg
                    }
                });
            let what = if f.uses_magnetometer {
                "total"
            } else {
                "inclination"
            };
            let name = match rmse {
                Some(x) if x.is_finite() => {
                    format!("{}: {what}, RMSE {x:.2} deg", display_name(&f.filter))
                }
                _ => format!("{}: {what}", display_name(&f.filter)),
            };
            let points = f
                .series
                .t
                .iter()
                .zip(&f.series.error_deg)
                .map(|(t, e)| {
                    let y = if f.uses_magnetometer {
                        e.total
                    } else {
                        e.inclination
                    };
                    (t - t0, y)
                })
                .collect();
            Line::new(name, points)
        })
        .collect();
    let short = file
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("recording")
        .trim_end_matches(".gz")
        .trim_end_matches(".csv");
    let title = match fault {
        Some(f) => format!("{short}: attitude error, gyro fault {f}"),
        None => format!("{short}: attitude error"),
    };
    let shading = fault.map(|f| Shading {
        name: shading_name(f),
        spans: eval
            .fault_spans
            .iter()
            .map(|&(a, b)| (a - t0, b - t0))
            .collect(),
    });
    let mut note =
        String::from("error against the recording's truth; RMSE over the moving samples");
    if is_broad_path(file) {
        note.push_str(". ");
        note.push_str(BROAD_CREDIT_SHORT);
    }
    Chart {
        title,
        x_label: "time from the first row (s)".into(),
        y_label: "attitude error (deg)".into(),
        lines,
        y_range: None,
        note: Some(note),
        shading,
        // The errors jump at every TRIAD frame inside a bridged window: thin lines, which
        // do not overshoot.
        line_width: Some(1),
    }
}

/// Draws the chart of `eval` into `out` (PNG or SVG by its name, [`SIZE`]), whole or not at
/// all.
pub fn save(
    eval: &SeriesEvaluation,
    file: &Path,
    fault: Option<&GyroFault>,
    out: &Path,
) -> Result<(), EvalError> {
    plot::save(&chart(eval, file, fault), out, SIZE)
}
