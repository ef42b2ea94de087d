//! `triaid run`: one filter over a file (or, with the `serial` feature, a live AH100B, see
//! `live.rs`), its estimates as CSV rows, and the one-line summary of what it fused.

use std::io::Write;
use std::path::{Path, PathBuf};

use triaid_eval::evaluate::DynFilter;
use triaid_eval::faults::{FaultInjector, GyroFault};
use triaid_eval::{filters, EvalError, Tally};
use triaid_filter::{Sensor, Variant};
use triaid_measurement::{ImuCalibration, ImuSample};
use triaid_sensors::recording::ReaderOptions;

use crate::commands::{check_output_folder, Result};
use crate::input::{infer_format, open_input};
use crate::Format;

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

/// Where `run` reads from.
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    /// A file, in this format (`--format`, or from its name).
    File(&'a Path, Format),
    /// A serial port with an AH100B.
    Serial(&'a str),
}

impl<'a> Source<'a> {
    /// The sensor a run on this source is set for without `--sensor`: the AH100B for its
    /// capture or port, the defaults' otherwise.
    pub fn sensor(&self) -> Sensor {
        match self {
            Source::Serial(_) => Sensor::Ah100b,
            Source::File(_, Format::Ah100b) => Sensor::Ah100b,
            Source::File(_, Format::Csv) => Sensor::Broad,
        }
    }

    /// The source of `--input` or `--serial` (clap requires exactly one).
    pub fn of(
        input: Option<&'a Path>,
        serial: Option<&'a str>,
        format: Option<Format>,
    ) -> Result<Self> {
        match (serial, input) {
            (Some(port), None) => Ok(Source::Serial(port)),
            (None, Some(path)) => Ok(Source::File(
                path,
                format.unwrap_or_else(|| infer_format(path)),
            )),
            _ => Err(EvalError::Invalid(
                "exactly one of --input and --serial is needed".into(),
            )),
        }
    }
}

/// What is done to each sample before the filter: the fault model, then the calibration.
pub struct Preparation {
    injector: Option<FaultInjector>,
    calibration: Option<ImuCalibration<f64>>,
}

impl Preparation {
    pub(crate) fn new(p: &Prepare<'_>) -> Result<Self> {
        Ok(Self {
            injector: p
                .inject
                .map(str::parse::<GyroFault>)
                .transpose()?
                .map(FaultInjector::new),
            calibration: p
                .calibration
                .map(triaid_eval::evaluate::load_calibration)
                .transpose()?,
        })
    }

    /// The sample the filter sees.
    pub fn apply(&mut self, mut s: ImuSample<f64>) -> ImuSample<f64> {
        if let Some(i) = self.injector.as_mut() {
            i.apply(&mut s);
        }
        match &self.calibration {
            Some(c) => c.apply(&s),
            None => s,
        }
    }
}

/// The estimate rows: the header `t,qw,qx,qy,qz[,bx,by,bz][,sx,sy,sz]` (the optional columns
/// where the filter has them, decided at its first estimate), then one row per estimate.
#[derive(Debug, Default)]
pub struct EstimateRows {
    /// Whether the bias and the attitude std columns are written, once decided.
    columns: Option<(bool, bool)>,
}

impl EstimateRows {
    /// The header when no estimate was written (no optional columns).
    pub const BARE_HEADER: &'static str = "t,qw,qx,qy,qz\n";

    /// Whether a row (and so the header) has been written.
    pub fn started(&self) -> bool {
        self.columns.is_some()
    }

    /// Appends the filter's estimate at `t` to `out` (the header before the first row);
    /// false (nothing appended) while the filter has no estimate.
    pub fn push(&mut self, out: &mut String, t: f64, f: &DynFilter) -> bool {
        use std::fmt::Write as _;
        let Some(q) = f.nav_from_body() else {
            return false;
        };
        let (bias, cov) = (f.gyro_bias(), f.attitude_covariance());
        let cols = *self.columns.get_or_insert_with(|| {
            out.push_str("t,qw,qx,qy,qz");
            if bias.is_some() {
                out.push_str(",bx,by,bz");
            }
            if cov.is_some() {
                out.push_str(",sx,sy,sz");
            }
            out.push('\n');
            (bias.is_some(), cov.is_some())
        });
        let _ = write!(out, "{},{},{},{},{}", t, q.w, q.i, q.j, q.k);
        if cols.0 {
            let b = bias.unwrap_or_default();
            let _ = write!(out, ",{},{},{}", b.x, b.y, b.z);
        }
        if cols.1 {
            let c = cov.unwrap_or_default();
            let _ = write!(
                out,
                ",{},{},{}",
                c[(0, 0)].max(0.0).sqrt(),
                c[(1, 1)].max(0.0).sqrt(),
                c[(2, 2)].max(0.0).sqrt()
            );
        }
        out.push('\n');
        true
    }
}

/// `triaid run`: `every` writes one row per `every` estimates (1: each sample's).
pub fn run(
    filter: &str,
    config: Option<&Path>,
    sensor: Option<Sensor>,
    source: Source<'_>,
    prepare: Prepare<'_>,
    every: u64,
    out: Option<&Path>,
) -> Result<()> {
    if let Some(path) = out {
        check_output_folder(path)?;
    }
    let mut preparation = Preparation::new(&prepare)?;
    let text = config
        .map(|path| {
            std::fs::read_to_string(path).map_err(|source| EvalError::Io {
                path: path.to_path_buf(),
                source,
            })
        })
        .transpose()?;
    let overlay = text.as_deref().zip(config);
    let sensor = sensor.unwrap_or(source.sensor());
    let mut f = filters::build_filter_for(filter, sensor, overlay)?;
    let said = sensor_line(filter, sensor);
    let (path, format) = match source {
        Source::File(path, format) => (path, format),
        Source::Serial(port) => {
            return crate::live::run_serial(
                port,
                filter,
                &mut f,
                &mut preparation,
                every,
                out,
                said,
            );
        }
    };
    let mut samples = open_input(path, Some(format), prepare.reader)?;
    if let Some(line) = said {
        eprintln!("{line}");
    }
    let mut tally = Tally::new();
    let mut lowpass = LowpassSpan::default();
    let mut rows = EstimateRows::default();
    let mut body = String::new();
    let mut estimates = 0u64;
    let mut stdout = std::io::stdout().lock();
    while let Some(s) = samples.next() {
        let s = preparation.apply(s?);
        tally.record(f.update(&s));
        lowpass.follow(&f);
        if f.nav_from_body().is_none() {
            continue;
        }
        estimates += 1;
        if (estimates - 1) % every == 0 {
            rows.push(&mut body, s.t, &f);
        }
        // To stdout in chunks, so that memory stays bounded on long inputs.
        if out.is_none() && body.len() > 1 << 16 {
            stdout_write(&mut stdout, &body)?;
            body.clear();
        }
    }
    let note = samples.finish(tally.samples)?;
    if !rows.started() {
        body.push_str(EstimateRows::BARE_HEADER);
    }
    match out {
        Some(path) => triaid_eval::output::write_bytes(path, body.as_bytes())?,
        None => stdout_write(&mut stdout, &body)?,
    }
    if let Some(note) = note {
        eprintln!("{note}");
    }
    for line in end_of_run_lines(filter, &tally, &f, &lowpass) {
        eprintln!("{line}");
    }
    Ok(())
}

/// What a run (of a file or a live port) ends with on stderr: the summary of samples fused
/// and rejected, then, where the filter has them, its gyro faults, online hard iron, carried
/// field, gyro drift detections and the low-pass's time constant.
pub fn end_of_run_lines(
    filter: &str,
    tally: &Tally,
    f: &DynFilter,
    lowpass: &LowpassSpan,
) -> Vec<String> {
    let mut lines = vec![summary_line(filter, tally)];
    lines.extend(
        [
            gyro_fault_line(filter, tally),
            hard_iron_line(filter, f),
            carried_field_line(filter, f),
            gyro_drift_line(filter, f),
            lowpass.line(filter),
        ]
        .into_iter()
        .flatten(),
    );
    lines
}

/// The line that says which sensor's gyro errors an ESKF variant was set for, when not the
/// defaults' (`NAME: set for the ah100b gyro: bias prior 0.10 deg/s, rate noise 6.7e-4 /√Hz,
/// delay 4.0 ms; magnetometer delay 0.0 ms (--sensor)`); `None` for the baselines, the peers
/// and `broad`.
pub fn sensor_line(filter: &str, sensor: Sensor) -> Option<String> {
    let name = sensor.unless_default()?;
    let variant: Variant = filter.parse().ok()?;
    variant.eskf_config::<f64>()?;
    let g = sensor.gyro();
    Some(format!(
        "{filter}: set for the {name} gyro: bias prior {:.2} deg/s, rate noise {:.1e} /√Hz, delay {:.1} ms; magnetometer delay {:.1} ms (--sensor)",
        g.bias_std.to_degrees(),
        g.rate_noise,
        g.delay * 1e3,
        sensor.mag_delay() * 1e3
    ))
}

/// What `eval --reverse` tells an ESKF variant (its sensor's delays, negated: leads in the
/// reversed recordings), or `None` for other filters or recordings played forwards.
pub fn backwards_line(filter: &str, setup: triaid_eval::filters::Setup) -> Option<String> {
    if !setup.backwards {
        return None;
    }
    let variant: Variant = filter.parse().ok()?;
    let triaid_filter::VariantConfig::Eskf(c) = setup.config(variant) else {
        return None;
    };
    Some(format!(
        "{filter}: played backwards (--reverse), so told the sensor's lags are leads: gyro delay {:.1} ms, magnetometer delay {:.1} ms (a --config file can say otherwise)",
        c.gyro_delay * 1e3,
        c.mag_delay * 1e3
    ))
}

/// The accelerometer low-pass's time constant over a run, where the filter has one (the
/// ESKF's, which follows the motion by default): its range and mean over the samples.
#[derive(Debug, Default, Clone, Copy)]
pub struct LowpassSpan {
    samples: u64,
    sum: f64,
    range: Option<(f64, f64)>,
}

impl LowpassSpan {
    /// Follows the time constant after a sample.
    pub fn follow(&mut self, f: &DynFilter) {
        let Some(tau) = f.lowpass_tau() else { return };
        self.samples += 1;
        self.sum += tau;
        self.range = Some(
            self.range
                .map_or((tau, tau), |(lo, hi)| (lo.min(tau), hi.max(tau))),
        );
    }

    /// The summary line, when the filter had a low-pass.
    pub fn line(&self, filter: &str) -> Option<String> {
        let (lo, hi) = self.range?;
        let mean = self.sum / self.samples as f64;
        Some(format!(
            "{filter}: accelerometer low-pass time constant {lo:.2}-{hi:.2} s (mean {mean:.2} s)"
        ))
    }
}

/// Writes `text` and flushes; errors name `<stdout>`.
pub fn stdout_write(out: &mut impl Write, text: &str) -> Result<()> {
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
    let fused = tally.fused_lines();
    if !fused.is_empty() {
        let parts: Vec<String> = fused.iter().map(|(k, n)| format!("{k} {n}")).collect();
        s.push_str(&format!("; fusions: {}", parts.join(", ")));
    }
    s
}

/// The gyro faults the filter's monitor found over a run, when it found any: runs of faulted
/// samples, the time they lasted, and the samples by kind (each bridged instead of
/// propagated by the gyro's value).
pub fn gyro_fault_line(filter: &str, tally: &Tally) -> Option<String> {
    let g = &tally.gyro;
    (g.faulted() > 0).then(|| {
        format!(
            "{filter}: gyro faulted {} times, {:.2} s in all (longest {:.2} s); samples bridged: \
             frozen {}, saturated {}, missing {}",
            g.episodes, g.faulted_s, g.longest_s, g.frozen, g.saturated, g.missing
        )
    })
}

/// The carried-field estimate at the end of a run, where the filter tracks one (the ESKF's
/// gyro-propagated variants): the field riding with the sensor, its std, whether it is
/// subtracted, and how often a value opened it, in the recording's magnetometer unit (µT
/// once read).
pub fn carried_field_line(filter: &str, f: &DynFilter) -> Option<String> {
    let c = f.carried_field()?;
    let state = match (c.applied, c.rescue_only) {
        (true, false) => "subtracted",
        (true, true) => "subtracted from the values the disturbance test rejects",
        (false, _) => "not subtracted",
    };
    Some(format!(
        "{filter}: carried field [{:.2}, {:.2}, {:.2}] µT (std [{:.2}, {:.2}, {:.2}]), {state}, \
         opened {} times",
        c.field.x, c.field.y, c.field.z, c.std.x, c.std.y, c.std.z, c.openings
    ))
}

/// The gyro drift test's detections over a run, where the filter has the test (the ESKF's
/// gyro-propagated variants with a magnetometer): each is a bias about the vertical learnt
/// again in motion.
pub fn gyro_drift_line(filter: &str, f: &DynFilter) -> Option<String> {
    let n = f.gyro_drift_detections()?;
    Some(format!(
        "{filter}: gyro drift test found the bias about the vertical changed {n} times"
    ))
}

/// The online hard-iron estimate at the end of a run, where the filter has one (the ESKF
/// with `hard_iron` on): offset, its std and the field norm, in the recording's magnetometer
/// unit (µT once read), and whether it was applied.
pub fn hard_iron_line(filter: &str, f: &DynFilter) -> Option<String> {
    let h = f.hard_iron()?;
    Some(format!(
        "{filter}: online hard iron [{:.2}, {:.2}, {:.2}] µT (std [{:.2}, {:.2}, {:.2}]), \
         field norm {:.2} µT, from {} values, {}",
        h.offset.x,
        h.offset.y,
        h.offset.z,
        h.std.x,
        h.std.y,
        h.std.z,
        h.field_norm,
        h.values,
        if h.applied {
            "applied"
        } else {
            "not applied (not converged)"
        }
    ))
}
