//! The bodies of the subcommands (`eval`, `demo`, `simulate`, `run`, `calibrate`, `paper`): opening the
//! inputs (recording CSV, AH100B streams, a serial port), progress bars, writing the results,
//! the one-line run summary. The arguments are declared in `main.rs`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use triaid_eval::evaluate::{EvalOptions, FileReading};
use triaid_eval::faults::GyroFault;
use triaid_eval::{crossval, evaluate, filters, report, EvalError, Tally};
use triaid_measurement::{ImuCalibration, ImuSample};
use triaid_sensors::calibration::{
    CalibrationError, CalibrationFile, CoverageVerdict, StillOptions,
};
use triaid_sensors::recording::{ReaderOptions, RecordingReader};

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

/// `triaid eval`.
pub fn eval(
    filter_list: Option<&str>,
    json: bool,
    inject: Option<&str>,
    calibration: Option<&Path>,
    paths: &[PathBuf],
    reader: &ReaderOptions,
) -> Result<()> {
    let names = filters::parse_filter_list(filter_list)?;
    let fault = inject.map(str::parse::<GyroFault>).transpose()?;
    let calibration = calibration.map(load_calibration).transpose()?;
    let files = evaluate::find_recordings_with(paths, reader)?;
    let bar = progress_bar((files.len() * names.len()) as u64, "eval");
    let options = EvalOptions {
        reader: reader.clone(),
        fault,
    };
    let prepare = |records: &mut [triaid_eval::Record<f64>]| {
        if let Some(c) = &calibration {
            triaid_sensors::calibration::apply_calibration(records, c);
        }
    };
    let result = evaluate::evaluate_files_prepared(
        &files,
        &names,
        filters::build_filter,
        &options,
        prepare,
        || bar.inc(1),
    );
    bar.finish_and_clear();
    let evaluation = result?;
    let mut out = std::io::stdout().lock();
    let text = if json {
        if report::mentions_broad(&evaluation) {
            eprintln!("{}", report::BROAD_CREDIT);
        }
        report::json(&evaluation) + "\n"
    } else {
        report::markdown(&evaluation)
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
    let files = evaluate::find_recordings_with(paths, reader)?;
    let bar = progress_bar((files.len() * candidates.len()) as u64, "cross-validate");
    let table = crossval::score_candidates_with(
        &files,
        filter,
        &candidates,
        crossval::Criterion::for_filter(filter)?,
        reader,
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

fn infer_format(path: &Path) -> Format {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if name.ends_with(".ah100b") || name.ends_with(".bin") {
        Format::Ah100b
    } else {
        Format::Csv
    }
}

/// Samples from a port, one at a time; errors name the port.
type SampleIter<'a> = Box<dyn Iterator<Item = Result<ImuSample<f64>>> + 'a>;

#[cfg(feature = "serial")]
fn frames_to_samples<'a, R: std::io::Read + 'a>(
    frames: triaid_sensors::FrameReader<R>,
    name: PathBuf,
) -> SampleIter<'a> {
    let mut conv = triaid_sensors::protocol::FrameToSample::new(100.0);
    Box::new(frames.map(move |f| {
        f.map(|f| conv.convert::<f64>(&f))
            .map_err(|source| EvalError::Io {
                path: name.clone(),
                source,
            })
    }))
}

/// The input of `run`: samples one at a time (errors name file and line), and after the
/// last one what there is to say about the input, or an error when it held no sample.
enum Input {
    Csv {
        reader: Box<RecordingReader<Box<dyn std::io::BufRead>, f64>>,
        path: PathBuf,
        magnetometer: bool,
    },
    Capture {
        frames: triaid_sensors::FrameReader<std::fs::File>,
        conv: triaid_sensors::protocol::FrameToSample,
        path: PathBuf,
    },
    Port(SampleIter<'static>),
}

impl Input {
    fn next(&mut self) -> Option<Result<ImuSample<f64>>> {
        match self {
            Input::Csv { reader, path, .. } => reader.next().map(|r| {
                r.map(|r| r.sample)
                    .map_err(|e| evaluate::recording_error(path, e))
            }),
            Input::Capture { frames, conv, path } => frames.next().map(|f| {
                f.map(|f| conv.convert::<f64>(&f))
                    .map_err(|source| EvalError::Io {
                        path: path.clone(),
                        source,
                    })
            }),
            Input::Port(samples) => samples.next(),
        }
    }

    /// After the last sample: a note on the input (rows skipped, columns ignored, bytes
    /// discarded), or an error when no sample was read.
    fn finish(&self, samples: u64) -> Result<Option<String>> {
        match self {
            Input::Csv {
                reader,
                path,
                magnetometer,
            } => {
                let summary = reader.summary();
                let mut notes: Vec<String> = Vec::new();
                if !magnetometer {
                    notes.push("6-axis (no magnetometer columns)".into());
                }
                notes.extend(summary.line());
                if samples == 0 {
                    let why = summary
                        .skipped_line()
                        .unwrap_or_else(|| "the header has no rows after it".into());
                    return Err(EvalError::Recording {
                        path: path.clone(),
                        message: format!("no valid samples: {why}"),
                    });
                }
                Ok(
                    (!notes.is_empty())
                        .then(|| format!("{}: {}", path.display(), notes.join("; "))),
                )
            }
            Input::Capture { frames, path, .. } => {
                let st = frames.stats();
                if st.frames == 0 {
                    return Err(EvalError::Recording {
                        path: path.clone(),
                        message: format!(
                            "no valid AH100B frame in {} bytes (57-byte `TM` frames; {} bad \
                             CRC, {} bad header); is it a CSV recording? (--format csv)",
                            st.bytes, st.bad_crc, st.bad_header
                        ),
                    });
                }
                Ok((st.rejected_bytes > 0).then(|| {
                    format!(
                        "{}: AH100B: {} frames, {} bytes discarded in {} runs ({} bad CRC, {} \
                         bad header)",
                        path.display(),
                        st.frames,
                        st.rejected_bytes,
                        st.rejected_runs,
                        st.bad_crc,
                        st.bad_header
                    )
                }))
            }
            Input::Port(_) => Ok(None),
        }
    }
}

fn open_input(
    input: Option<&Path>,
    serial: Option<&str>,
    format: Option<Format>,
    reader: &ReaderOptions,
) -> Result<Input> {
    if let Some(port) = serial {
        return open_serial(port).map(Input::Port);
    }
    let path = input.ok_or_else(|| EvalError::Invalid("--input or --serial is required".into()))?;
    match format.unwrap_or_else(|| infer_format(path)) {
        Format::Csv => {
            let mut csv =
                triaid_sensors::recording::open_recording_with::<f64>(path, reader.clone())
                    .map_err(|e| evaluate::recording_error(path, e))?;
            // A file that is not a recording fails here, before any output.
            let magnetometer = csv
                .columns()
                .map_err(|e| evaluate::recording_error(path, e))?
                .has_mag();
            Ok(Input::Csv {
                reader: Box::new(csv),
                path: path.to_path_buf(),
                magnetometer,
            })
        }
        Format::Ah100b => {
            let frames =
                triaid_sensors::protocol::open_capture(path).map_err(|source| EvalError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
            Ok(Input::Capture {
                frames,
                conv: triaid_sensors::protocol::FrameToSample::new(100.0),
                path: path.to_path_buf(),
            })
        }
    }
}

#[cfg(feature = "serial")]
fn open_serial(port: &str) -> Result<SampleIter<'static>> {
    let frames = triaid_sensors::protocol::open_serial(port)
        .map_err(|e| EvalError::Invalid(format!("{port}: {e}")))?;
    Ok(frames_to_samples(frames, PathBuf::from(port)))
}

#[cfg(not(feature = "serial"))]
fn open_serial(port: &str) -> Result<SampleIter<'static>> {
    Err(EvalError::Invalid(format!(
        "{port}: this build cannot read serial ports (build triaid-cli with `--features serial`)"
    )))
}

/// How `run` reads its input and what is done to each sample before the filter sees it
/// (`--columns`/`--units`/`--strict`, `--inject`, `--calibration`).
#[derive(Debug, Clone, Copy)]
pub struct Prepare<'a> {
    /// How a recording is read.
    pub reader: &'a ReaderOptions,
    /// A gyro fault model.
    pub inject: Option<&'a str>,
    /// A calibration file.
    pub calibration: Option<&'a Path>,
}

/// `triaid run`.
pub fn run(
    filter: &str,
    config: Option<&Path>,
    input: Option<&Path>,
    serial: Option<&str>,
    format: Option<Format>,
    prepare: Prepare<'_>,
    out: Option<&Path>,
) -> Result<()> {
    let Prepare {
        reader,
        inject,
        calibration,
    } = prepare;
    let mut injector = inject
        .map(str::parse::<GyroFault>)
        .transpose()?
        .map(triaid_eval::faults::FaultInjector::new);
    let calibration = calibration.map(load_calibration).transpose()?;
    let mut f = match config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            filters::build_filter_from_toml(filter, &text, path)?
        }
        None => filters::build_filter(filter)?,
    };
    let mut samples = open_input(input, serial, format, reader)?;
    let mut tally = Tally::new();
    let mut body = String::new();
    let mut columns: Option<(bool, bool)> = None;
    let mut stdout_rows = out.is_none();
    let mut stdout = std::io::stdout().lock();
    while let Some(s) = samples.next() {
        let mut s = s?;
        if let Some(i) = injector.as_mut() {
            i.apply(&mut s);
        }
        if let Some(c) = &calibration {
            s = c.apply(&s);
        }
        tally.record(f.update(&s));
        let Some(q) = f.nav_from_body() else { continue };
        let (bias, cov) = (f.gyro_bias(), f.attitude_covariance());
        let cols = *columns.get_or_insert_with(|| {
            let mut h = String::from("t,qw,qx,qy,qz");
            if bias.is_some() {
                h.push_str(",bx,by,bz");
            }
            if cov.is_some() {
                h.push_str(",sx,sy,sz");
            }
            h.push('\n');
            body.push_str(&h);
            (bias.is_some(), cov.is_some())
        });
        use std::fmt::Write as _;
        let _ = write!(body, "{},{},{},{},{}", s.t, q.w, q.i, q.j, q.k);
        if cols.0 {
            let b = bias.unwrap_or_default();
            let _ = write!(body, ",{},{},{}", b.x, b.y, b.z);
        }
        if cols.1 {
            let c = cov.unwrap_or_default();
            let _ = write!(
                body,
                ",{},{},{}",
                c[(0, 0)].max(0.0).sqrt(),
                c[(1, 1)].max(0.0).sqrt(),
                c[(2, 2)].max(0.0).sqrt()
            );
        }
        body.push('\n');
        // Streaming to stdout (serial ports never end): flush in chunks.
        if stdout_rows && body.len() > 1 << 16 {
            stdout_write(&mut stdout, &body)?;
            body.clear();
        }
    }
    let note = samples.finish(tally.samples)?;
    match out {
        Some(path) => {
            if columns.is_none() {
                body.push_str("t,qw,qx,qy,qz\n");
            }
            triaid_eval::output::write_bytes(path, body.as_bytes())?;
        }
        None => {
            stdout_write(&mut stdout, &body)?;
            stdout_rows = false;
        }
    }
    let _ = stdout_rows;
    if let Some(note) = note {
        eprintln!("{note}");
    }
    eprintln!("{}", summary_line(filter, &tally));
    Ok(())
}

fn stdout_write(out: &mut impl Write, text: &str) -> Result<()> {
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|source| EvalError::Io {
            path: PathBuf::from("<stdout>"),
            source,
        })
}

/// The summary of a run: samples read, fused and rejected by reason.
pub fn summary_line(filter: &str, tally: &Tally) -> String {
    let mut s = format!(
        "{filter}: read {} samples, fused {}, rejected {}",
        tally.samples, tally.fused_samples, tally.rejected_samples
    );
    let lines = tally.rejection_lines();
    if !lines.is_empty() {
        let parts: Vec<String> = lines.iter().map(|(k, n)| format!("{k} {n}")).collect();
        s.push_str(&format!(" ({})", parts.join(", ")));
    }
    s
}

/// `triaid paper`.
pub fn paper(figure: u8, out: &Path) -> Result<()> {
    let files = triaid_eval::paper::figure(figure, out)?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Reads a calibration file (`--calibration`); errors name the file.
fn load_calibration(path: &Path) -> Result<ImuCalibration<f64>> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |e: CalibrationError| EvalError::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    CalibrationFile::from_toml(&text)
        .and_then(|f| f.imu_calibration::<f64>())
        .map_err(bad)
}

/// `triaid calibrate`.
pub fn calibrate(input: &Path, format: Option<Format>, out: &Path) -> Result<()> {
    let mut reader = open_input(Some(input), None, format, &ReaderOptions::default())?;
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
    r
}
