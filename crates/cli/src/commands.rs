//! The bodies of the subcommands `eval`, `demo`, `simulate`, `calibrate` and `paper`:
//! progress bars, the checks on output paths, writing the results. `run` is in `run.rs` (a
//! live port in `live.rs`), the inputs in `input.rs`; the arguments are declared in `main.rs`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use triaid_eval::evaluate::{EvalOptions, EvalRequest, FileReading};
use triaid_eval::faults::GyroFault;
use triaid_eval::{crossval, evaluate, filters, report, EvalError};
use triaid_sensors::calibration::{CoverageVerdict, StillOptions};
use triaid_sensors::recording::ReaderOptions;

use crate::input::open_input;
use crate::Format;

/// Errors of the binary: the library's, plus the binary's own messages.
pub type Result<T> = std::result::Result<T, EvalError>;

fn progress_bar(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// What `eval` does besides scoring: `--inject`, `--reverse`, `--calibration`, `--plot`.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalPrepare<'a> {
    /// A filter configuration (TOML) laid over every filter's defaults.
    pub config: Option<&'a Path>,
    /// The sensor the ESKF variants are set for (under `config`).
    pub sensor: triaid_filter::Sensor,
    /// A gyro fault model.
    pub inject: Option<&'a str>,
    /// How the recordings are replayed (before the fault model).
    pub replay: Replay,
    /// A calibration file.
    pub calibration: Option<&'a Path>,
    /// A plot of the one recording.
    pub plot: Option<&'a Path>,
}

/// How `eval` replays each recording before the fault model: `--reverse`, `--decimate`,
/// `--start-before-motion`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Replay {
    /// Whether the recordings are played backwards in time.
    pub reverse: bool,
    /// Whether they start this long (s) before their first `moving` row.
    pub start_before_motion: Option<f64>,
    /// Whether every this many rows become one (a lower sample rate).
    pub decimate: Option<usize>,
}

/// The filters `eval --plot` scores and plots without `--filters`: `eskf` and, where built,
/// `peer-vqf`.
fn plot_filters() -> Vec<String> {
    let built = filters::filter_names();
    ["eskf", "peer-vqf"]
        .into_iter()
        .filter(|n| built.contains(n))
        .map(String::from)
        .collect()
}

/// `triaid eval`.
pub fn eval(
    filter_list: Option<&str>,
    json: bool,
    with: EvalPrepare<'_>,
    paths: &[PathBuf],
    reader: &ReaderOptions,
) -> Result<()> {
    let names = match (filter_list, with.plot) {
        (None, Some(_)) => plot_filters(),
        _ => filters::parse_filter_list(filter_list)?,
    };
    let fault = with.inject.map(str::parse::<GyroFault>).transpose()?;
    let calibration = with
        .calibration
        .map(evaluate::load_calibration)
        .transpose()?;
    let config = with
        .config
        .map(|path| {
            std::fs::read_to_string(path)
                .map(|text| (text, path))
                .map_err(|source| EvalError::Io {
                    path: path.to_path_buf(),
                    source,
                })
        })
        .transpose()?;
    if let Some(plot) = with.plot {
        triaid_eval::plot::check_name(plot)?;
        check_output_folder(plot)?;
    }
    let files = evaluate::find_recordings_with(paths, reader)?;
    let plotted = match (with.plot, files.as_slice()) {
        (Some(plot), [file]) => Some((plot, file)),
        (Some(plot), _) => {
            return Err(EvalError::Invalid(format!(
                "{}: --plot draws one recording, and {} were given (name one file)",
                plot.display(),
                files.len()
            )))
        }
        (None, _) => None,
    };
    let bar = progress_bar((files.len() * names.len()) as u64, "eval");
    let request = EvalRequest {
        overlay: config.as_ref().map(|(text, path)| (text.as_str(), *path)),
        sensor: with.sensor,
        options: EvalOptions {
            reader: reader.clone(),
            reverse: with.replay.reverse,
            start_before_motion: with.replay.start_before_motion,
            decimate: with.replay.decimate,
            fault,
        },
        calibration,
    };
    let setup = request.setup();
    let evaluation = match plotted {
        Some((plot, file)) => {
            let series = evaluate::evaluate_file_with_series(
                file,
                &names,
                |name| request.build(name),
                &request.options,
                |records| request.prepare(records),
            );
            bar.finish_and_clear();
            let series = series?;
            triaid_eval::trial_plot::save(&series, file, request.options.fault.as_ref(), plot)?;
            eprintln!("wrote {}", plot.display());
            series.evaluation
        }
        None => {
            let result = evaluate::evaluate_request(&files, &names, &request, || bar.inc(1));
            bar.finish_and_clear();
            result?
        }
    };
    let mut out = std::io::stdout().lock();
    let text = if json {
        if report::mentions_broad(&evaluation) {
            eprintln!("{}", report::BROAD_CREDIT);
        }
        report::json_for(&evaluation, with.sensor.unless_default()) + "\n"
    } else {
        let mut text = report::markdown(&evaluation);
        let mut said = names
            .iter()
            .filter_map(|n| crate::run::sensor_line(n, with.sensor))
            .chain(
                names
                    .iter()
                    .filter_map(|n| crate::run::backwards_line(n, setup)),
            )
            .peekable();
        if said.peek().is_some() {
            text.push('\n');
        }
        for line in said {
            text.push_str(&line);
            text.push('\n');
        }
        text
    };
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|source| EvalError::Io {
            path: PathBuf::from("<stdout>"),
            source,
        })
}

/// `triaid eval --cross-validate`.
pub fn cross_validate(
    filter_list: Option<&str>,
    candidates: &Path,
    inject: Option<&str>,
    replay: Replay,
    paths: &[PathBuf],
    reader: &ReaderOptions,
) -> Result<()> {
    let names = filters::parse_filter_list(filter_list)?;
    let [filter] = names.as_slice() else {
        return Err(EvalError::Invalid(
            "--cross-validate takes exactly one filter in --filters".into(),
        ));
    };
    let text = std::fs::read_to_string(candidates).map_err(|source| EvalError::Io {
        path: candidates.to_path_buf(),
        source,
    })?;
    let candidates = crossval::parse_candidates(&text, candidates)?;
    let options = EvalOptions {
        reader: reader.clone(),
        reverse: replay.reverse,
        start_before_motion: replay.start_before_motion,
        decimate: replay.decimate,
        fault: inject.map(str::parse::<GyroFault>).transpose()?,
    };
    let files = evaluate::find_recordings_with(paths, reader)?;
    let bar = progress_bar((files.len() * candidates.len()) as u64, "cross-validate");
    let table = crossval::score_candidates_with(
        &files,
        filter,
        &candidates,
        crossval::Criterion::for_filter(filter)?,
        &options,
        || bar.inc(1),
    );
    bar.finish_and_clear();
    let (table, reading) = table?;
    print!("{}", table.markdown());
    let notable: Vec<&FileReading> = reading.iter().filter(|r| r.is_notable()).collect();
    if !notable.is_empty() {
        println!("\nReading:");
        for r in notable {
            println!("- {}: {}", r.file, r.notes());
        }
    }
    if table.recordings.iter().any(|r| r.contains("disturbed_")) {
        println!("\n{}", report::BROAD_CREDIT);
    }
    Ok(())
}

/// `triaid demo`.
pub fn demo(out: &Path) -> Result<()> {
    // A note while it runs, for people at a terminal (on error, stderr holds one line).
    if std::io::stderr().is_terminal() {
        eprintln!("simulating the AH100B on the built-in flight and running every filter...");
    }
    let report = triaid_eval::demo::run_demo(out)?;
    print!("{}", report.table);
    print!("\n{}", report.explanation);
    println!(
        "\n{} samples, {} filters, {:.1} s. Wrote:",
        report.samples,
        report.runs.len(),
        report.seconds
    );
    for f in &report.files {
        println!("  {}", f.display());
    }
    Ok(())
}

/// `triaid simulate`.
pub fn simulate(
    scenario: &str,
    gyro_range: Option<triaid_sensors::GyroFullScale>,
    duration: Option<f64>,
    seed: u64,
    format: Format,
    out: &Path,
) -> Result<()> {
    // Gzip by the name's extension, as `triaid_sensors::recording::create_recording` does
    // (readers detect gzip by its magic bytes).
    check_output_folder(out)?;
    let gzip = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    if gzip && format == Format::Ah100b {
        return Err(EvalError::Invalid(format!(
            "{}: gzip output is for CSV recordings; AH100B captures are read as plain bytes \
             (drop the `.gz`)",
            out.display()
        )));
    }
    let mut scenario = triaid_eval::scenario::scenario(scenario, duration, seed)?;
    if let Some(fs) = gyro_range {
        scenario = scenario.with_gyro_full_scale(fs);
    }
    let mut sim = scenario.simulation(seed)?;
    triaid_eval::output::write_atomically(out, |w| match format {
        Format::Csv if gzip => {
            let z = flate2::write::GzEncoder::new(w, flate2::Compression::default());
            sim.write_recording(z)
                .map_err(std::io::Error::other)?
                .finish()
                .map(|_| ())
        }
        Format::Csv => sim
            .write_recording(w)
            .map(|_| ())
            .map_err(std::io::Error::other),
        Format::Ah100b => sim.write_stream(w).map(|_| ()),
    })?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// `triaid paper`.
pub fn paper(figure: u8, out: &Path) -> Result<()> {
    let files = triaid_eval::paper::figure(figure, out)?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Checks that the folder of an output file exists: a file output never creates folders (a
/// mistyped folder is an error, as for a shell's `>`); `demo --out DIR` and `paper --out DIR`
/// name folders, which they create.
pub fn check_output_folder(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => {
            Err(EvalError::Invalid(format!(
                "{}: the folder `{}` does not exist (create it first: output files never \
                 create folders)",
                path.display(),
                dir.display()
            )))
        }
        _ => Ok(()),
    }
}

/// `triaid calibrate`.
pub fn calibrate(
    input: &Path,
    format: Option<Format>,
    read: &ReaderOptions,
    out: &Path,
) -> Result<()> {
    check_output_folder(out)?;
    let mut reader = open_input(input, format, read)?;
    let mut samples = Vec::new();
    while let Some(s) = reader.next() {
        samples.push(s?);
    }
    reader.finish(samples.len() as u64)?;
    let result = triaid_sensors::calibration::calibrate(&samples, &StillOptions::default())
        .map_err(|e| EvalError::Invalid(format!("{}: {e}", input.display())))?;
    let file = result.to_file(&input.display().to_string());
    let text = file
        .to_toml()
        .map_err(|e| EvalError::Invalid(format!("{}: {e}", out.display())))?;
    triaid_eval::output::write_bytes(out, text.as_bytes())?;
    print!("{}", calibration_report(input, &result));
    println!("wrote {}", out.display());
    Ok(())
}

/// What `triaid calibrate` prints: the fit, its residual and norm, the coverage verdict, the
/// gyro bias.
fn calibration_report(input: &Path, c: &triaid_sensors::Calibration) -> String {
    use std::fmt::Write as _;
    let m = &c.mag;
    let h = m.calibration.hard_iron();
    let s = m.calibration.soft_iron();
    let mut r = String::new();
    let _ = writeln!(
        r,
        "{}: {} samples, {} magnetometer values fitted",
        input.display(),
        c.samples,
        m.samples
    );
    let _ = writeln!(
        r,
        "hard iron:  [{:.3}, {:.3}, {:.3}] µT (± [{:.3}, {:.3}, {:.3}] from the residual)",
        h.x, h.y, h.z, m.hard_iron_std.x, m.hard_iron_std.y, m.hard_iron_std.z
    );
    for i in 0..3 {
        let label = if i == 0 { "soft iron: " } else { "           " };
        let _ = writeln!(
            r,
            "{label} [{:8.5}, {:8.5}, {:8.5}]{}",
            s[(i, 0)],
            s[(i, 1)],
            s[(i, 2)],
            if i == 0 {
                "   (body frame, symmetric, determinant 1)"
            } else {
                ""
            }
        );
    }
    let _ = writeln!(
        r,
        "field norm: {:.3} µT (raw ellipsoid semi-axes {:.2}, {:.2}, {:.2})",
        m.field_norm, m.semi_axes.x, m.semi_axes.y, m.semi_axes.z
    );
    let _ = writeln!(
        r,
        "residual:   {:.2} % rms of |calibrated| / norm - 1",
        m.residual * 100.0
    );
    let _ = writeln!(
        r,
        "coverage:   {} (constraint {:.3}: 1 = the whole sphere, refused below {}, marginal \
         below {}; {:.0} % of the sphere's directions seen)",
        m.coverage.verdict,
        m.coverage.constraint,
        triaid_sensors::calibration::INSUFFICIENT_CONSTRAINT,
        triaid_sensors::calibration::MARGINAL_CONSTRAINT,
        m.coverage.bins * 100.0
    );
    if m.coverage.verdict == CoverageVerdict::Marginal {
        let _ = writeln!(
            r,
            "warning: coverage is marginal: the fit is usable, but rotating the sensor through \
             more orientations (about all three axes, upside down too) gives a better one"
        );
    }
    match &c.still {
        Some(p) => {
            let b = p.gyro_mean;
            let d = b * (180.0 / std::f64::consts::PI);
            let _ = writeln!(
                r,
                "gyro bias:  [{:.5}, {:.5}, {:.5}] rad/s ([{:.3}, {:.3}, {:.3}] deg/s), mean over \
                 the still period {:.2}-{:.2} s ({} samples)",
                b.x, b.y, b.z, d.x, d.y, d.z, p.start, p.end, p.samples
            );
        }
        None => {
            let _ = writeln!(
                r,
                "gyro bias:  not calibrated: no still period of {} s or more (hold the sensor \
                 still for a few seconds while recording)",
                StillOptions::default().min_duration
            );
        }
    }
    match &c.mag_delay {
        Some(d) => {
            let (ms, std) = (d.delay * 1e3, d.std * 1e3);
            let way = if d.delay >= 0.0 { "behind" } else { "ahead of" };
            let _ = writeln!(
                r,
                "mag timing: {:.1} ms {way} the gyro (± {std:.1} ms, from {} rows; not in the \
                 file: `mag_delay = {:.4}` in a --config file turns each value forward by it, \
                 the defaults' is BROAD's {}; the carried-field tracker, which sees the values \
                 as they come, wants `carried_field.timing` of at least {:.3} s)",
                ms.abs(),
                d.rows,
                d.delay,
                triaid_filter::presets::MAG_DELAY,
                (d.delay.abs() + 2.0 * d.std)
            );
        }
        None => {
            let _ = writeln!(
                r,
                "mag timing: not measured (the recording turns too little to tell the \
                 magnetometer's delay against the gyro)"
            );
        }
    }
    r
}
