//! The `triaid` command: run, score and compare attitude filters on simulated and recorded
//! data, and reproduce the figures of Zhu et al. (2018).
//!
//! Every command writes its files whole or not at all, and on bad input prints one line
//! naming the file, line and field, and exits with status 1.
//!
//! This file declares the arguments (clap) and dispatches; the commands' bodies are in
//! `commands.rs`, `run.rs` and `live.rs` (a serial port), the inputs in `input.rs`, Ctrl-C in
//! `interrupt.rs`.
#![forbid(unsafe_code)]

mod commands;
mod input;
mod interrupt;
mod live;
mod run;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use triaid_sensors::recording::{ColumnMap, ReaderOptions, SensorAxes, Units};

/// Attitude and heading estimation with TRIAD-based angular increments (TRIAID).
///
/// Start with `triaid demo`: it simulates a RION AH100B on a two-minute flight, runs every
/// filter variant, prints their errors and cost, and writes plots.
///
/// Units: files hold SI units (s, rad/s, m/s², µT; quaternions `nav_from_body`, ENU);
/// reports give angles in degrees and cost in nanoseconds per sample. On bad input every
/// command prints one line `triaid: error: ...` and exits with status 1 (2 for bad
/// arguments), leaving no file half-written.
#[derive(Debug, Parser)]
#[command(name = "triaid", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Input/output format of sample files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Recording CSV: written as `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]` (s,
    /// rad/s, m/s², µT), gzip-compressed when the name ends in `.gz`; read with its columns in
    /// any order under the usual names (see `--columns`, `--units`).
    Csv,
    /// The AH100B's binary stream (57-byte `TM` frames, 100 Hz).
    Ah100b,
}

/// The filter names of this build, for the help.
fn filter_help(what: &str) -> String {
    let names = triaid_eval::filters::filter_names();
    let mut s = format!("{what}: {}", names.join(", "));
    // (The peers are built when any package of the build enables them in `triaid-eval`.)
    if !names.contains(&"peer-vqf") {
        s.push_str(" (peer-vqf, peer-madgwick, peer-mahony with `--features peers`)");
    } else if !names.contains(&"peer-madgwick") {
        s.push_str(" (peer-madgwick, peer-mahony with `--features peers`)");
    }
    s
}

/// The longest `simulate --duration`, s: one day.
const MAX_DURATION_S: f64 = 86_400.0;

/// `--duration`: a positive number of seconds, at most [`MAX_DURATION_S`].
fn parse_duration(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(d) if d.is_finite() && d > 0.0 && d <= MAX_DURATION_S => Ok(d),
        Ok(d) if d.is_finite() && d > MAX_DURATION_S => Err(format!(
            "{d} s is longer than the {MAX_DURATION_S} s (one day) this command simulates: at \
             100 Hz a day is 8.64 million samples, about {CSV_GB_PER_DAY} GB of CSV, and takes \
             minutes; simulate longer spans in pieces (--seed)"
        )),
        _ => Err("must be a positive number of seconds".into()),
    }
}

/// `--start-before-motion`: a finite number of seconds, zero or more.
fn non_negative_seconds(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s >= 0.0 => Ok(s),
        _ => Err("must be a finite number of seconds, 0 or more".into()),
    }
}

/// `--gyro-range`: 250, 500 or 2000 (deg/s).
fn parse_gyro_range(text: &str) -> Result<triaid_sensors::GyroFullScale, String> {
    text.trim()
        .parse::<u32>()
        .ok()
        .and_then(triaid_sensors::GyroFullScale::from_dps)
        .ok_or_else(|| "must be 250, 500 or 2000 (deg/s, the L3G4200D's settings)".into())
}

/// Size of a day of simulated CSV, GB (rounded; measured: about 230 bytes a row).
const CSV_GB_PER_DAY: f64 = 2.0;

/// `--every`: a whole number from 1.
fn parse_every(text: &str) -> Result<u64, String> {
    match text.trim().parse::<u64>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be a whole number from 1 to {}", u64::MAX)),
    }
}

/// `--units`: `SENSOR=UNIT,...`.
fn parse_units(text: &str) -> Result<Units, String> {
    text.parse::<Units>().map_err(|e| e.to_string())
}

/// `--axes`: `SENSOR=AXES,...`.
fn parse_axes(text: &str) -> Result<SensorAxes, String> {
    text.parse::<SensorAxes>().map_err(|e| e.to_string())
}

/// `--columns`: `FIELD=COLUMN,...`.
fn parse_columns(text: &str) -> Result<ColumnMap, String> {
    text.parse::<ColumnMap>().map_err(|e| e.to_string())
}

/// How recording CSV files are read (`run`, `eval` and `calibrate`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ReadArgs {
    /// Columns by name where the usual names do not find them: `FIELD=COLUMN,...` with FIELD
    /// one of t, gx, gy, gz, ax, ay, az, mx, my, mz, qw, qx, qy, qz, moving (e.g.
    /// `--columns t=Zeit,gx=rate_x`). Without it columns are found by name in any order,
    /// case and `_`/`-`/spaces ignored: t/time/timestamp/time_s (time_ms, time_us, time_ns
    /// carry their unit), gx/gyro_x/gyr_x/wx/omega_x, ax/acc_x/accel_x, mx/mag_x/magn_x,
    /// qw/quat_w, moving/movement; other columns are ignored (and named in the summary).
    #[arg(long, value_name = "MAP", value_parser = parse_columns)]
    pub columns: Option<ColumnMap>,
    /// Units of the CSV columns: `SENSOR=UNIT,...`: time=s|ms|us|ns, gyro=rad/s|deg/s,
    /// accel=m/s^2|g|mg (milli-g), mag=uT|gauss|mG|nT (default s, rad/s, m/s², µT); values
    /// are converted to those as they are read.
    #[arg(long, value_name = "UNITS", value_parser = parse_units)]
    pub units: Option<Units>,
    /// Axes of a sensor whose columns are not the body's: `SENSOR=AXES,...`, SENSOR one of
    /// gyro, accel, mag, AXES the sensor's columns that are the body's x, y and z, with
    /// their signs (e.g. `--axes mag=y,x,-z`: body x = the file's my, body y = mx, body z =
    /// -mz, a magnetometer chip mounted turned against the accelerometer's). Applied after
    /// `--units`; the truth columns are taken as the body frame's.
    #[arg(long, value_name = "AXES", value_parser = parse_axes)]
    pub axes: Option<SensorAxes>,
    /// Stop at the first bad CSV row (wrong field count, not a number, blank or nan time or
    /// accelerometer, one or two blank or nan gyro cells, time not increasing, bad truth or
    /// `moving`) with its file, line and column, instead of skipping it and counting it by
    /// reason in the summary. Blank or nan magnetometer cells are never bad: that row has no
    /// fresh magnetometer value; nor are three blank or nan gyro cells: that row has no gyro
    /// value (counted in the summary).
    #[arg(long)]
    pub strict: bool,
}

impl ReadArgs {
    /// The reader options these arguments give.
    pub fn options(&self) -> ReaderOptions {
        ReaderOptions {
            columns: self.columns.clone().unwrap_or_default(),
            units: self.units.unwrap_or_default(),
            axes: self.axes.unwrap_or_default(),
            strict: self.strict,
            ..Default::default()
        }
    }
}

/// `--seed`: an unsigned 64-bit integer.
fn parse_seed(text: &str) -> Result<u64, String> {
    text.trim()
        .parse::<u64>()
        .map_err(|_| format!("must be a whole number from 0 to {}", u64::MAX))
}

/// `--sensor`: a name of [`triaid_filter::Sensor::NAMES`].
fn parse_sensor(text: &str) -> std::result::Result<triaid_filter::Sensor, String> {
    text.parse().map_err(|_| {
        format!(
            "unknown sensor `{text}` (known: {})",
            triaid_filter::Sensor::NAMES.join(", ")
        )
    })
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate the AH100B on a built-in 120 s flight (seed 2018), run every filter variant,
    /// print their errors and cost, explain where the errors were made, and write plots.
    ///
    /// The ESKF variants are set for the AH100B they fly (as `run --sensor ah100b`).
    ///
    /// Prints a table of total / heading / inclination RMSE (deg), ns per sample and rejected
    /// samples, then the flight's phases from the truth (steady, accelerating, turning) and
    /// each filter's inclination RMSE per phase. Writes `errors.png`, `inclination.png`,
    /// `increments.png`, `errors.csv`, `increments.csv` and `summary.md` (the printed text).
    Demo {
        /// Folder for the plots, CSV files and summary (created if missing).
        #[arg(long, value_name = "DIR", default_value = "triaid-demo")]
        out: PathBuf,
    },
    /// Simulate the AH100B on a scenario and write the samples (CSV with truth and
    /// `moving`, or the AH100B byte stream).
    Simulate {
        /// Scenario: static, constant-rate, paper-ramp, random, flight, flight-roll (the
        /// flight with an aileron roll at 110 s, peak 360 deg/s), magnetic-disturbance,
        /// back-and-forth (the random rotation with a 2 m/s² sinusoidal acceleration along
        /// each nav axis at periods of 3.7, 5.3 and 4.4 s).
        #[arg(long, value_name = "NAME")]
        scenario: String,
        /// The gyro's full-scale setting, deg/s: 250, 500 or 2000 (the L3G4200D's; the
        /// module ships at 2000). Rates beyond it are clipped, as the chip does.
        #[arg(long, value_name = "DPS", value_parser = parse_gyro_range)]
        gyro_range: Option<triaid_sensors::GyroFullScale>,
        /// Duration, s (positive, at most 86400 = one day; default: the scenario's own, 60 s
        /// for static and constant-rate, 120 s for random, flight and magnetic-disturbance, the
        /// ramp's length for paper-ramp).
        #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = parse_duration)]
        duration: Option<f64>,
        /// Random seed of the sensor noise and of the `random` motion (0 to 2^64 - 1).
        #[arg(long, value_name = "N", default_value_t = 1, allow_negative_numbers = true,
              value_parser = parse_seed)]
        seed: u64,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Csv)]
        format: Format,
        /// Output file; CSV is gzip-compressed when the name ends in `.gz`. Its folder must
        /// exist. Written as `FILE.XXXXXX.part` beside it and renamed when complete; on an
        /// error or Ctrl-C the partial file is removed.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Run one filter over a file (or a serial port) and write its estimates.
    ///
    /// Writes `t,qw,qx,qy,qz` (s; quaternion `nav_from_body`, ENU) and, where the filter has
    /// them, the gyro bias (`bx,by,bz`, rad/s) and the attitude standard deviation
    /// (`sx,sy,sz`, rad, body frame); prints the samples read, fused and rejected (by reason)
    /// to stderr, and a line on the input where CSV rows were skipped (by reason) or columns
    /// ignored. An input with no valid sample (a CSV read as `--format ah100b`, a header
    /// without rows) is an error.
    ///
    /// With `--serial PORT` (a build with `--features serial`) it reads a live AH100B
    /// (115200 baud 8N1, output mode 1: 57-byte frames at 100 Hz) and writes each estimate as
    /// soon as its frame is decoded; resynchronisations (bad CRC, bad header, stray bytes)
    /// are reported on stderr with their counts as they happen, and the end of the stream
    /// (the device gone) with every count, as an error (status 1). Ctrl-C stops it with
    /// the counts (status 0).
    Run {
        #[arg(long, value_name = "NAME", help = filter_help("Filter"))]
        filter: String,
        /// Filter configuration (TOML): keys of the filter's configuration type in SI units
        /// (s, rad, rad/s, m/s², µT), laid over its defaults; unknown keys are rejected. An
        /// optional block or number is `false` when off (`heading = false`); a block also takes
        /// `true` (its defaults) or a table.
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
        /// The sensor the ESKF variants are set for (their gyro errors; other filters are
        /// unchanged): `broad` (the BROAD IMU's figures, the defaults) or `ah100b` (the
        /// AH100B's gyro: a 0.1 deg/s bias prior, its 2/3 % sensitivity spread as rate
        /// noise; its magnetometer not delayed). Default: `ah100b` for an AH100B capture or
        /// port, `broad` otherwise. A `--config` file is laid over it.
        #[arg(long, value_name = "NAME", value_parser = parse_sensor)]
        sensor: Option<triaid_filter::Sensor>,
        /// Input file: a recording CSV (gzipped or not) or an AH100B capture.
        #[arg(
            long,
            value_name = "FILE",
            required_unless_present = "serial",
            conflicts_with = "serial"
        )]
        input: Option<PathBuf>,
        /// Read a live AH100B from this serial port instead (`/dev/ttyUSB0`, `COM3`):
        /// 115200 baud 8N1, the module in output mode 1 (Euler angles plus sensors, its
        /// default) at 100 Hz; needs a build with `--features serial`.
        #[arg(long, value_name = "PORT")]
        serial: Option<String>,
        /// Input format (default: from the file name; `.ah100b`/`.bin` = AH100B, else CSV).
        #[arg(long, value_enum)]
        format: Option<Format>,
        /// Gyro fault model applied to the input before the filter (as `eval --inject`).
        #[arg(long, value_name = "MODEL")]
        inject: Option<String>,
        /// Output CSV file (default: stdout); its folder must exist. From a file it is
        /// written whole when the run ends (or not at all); from a serial port row by row as
        /// the estimates come.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Write one row per N estimates (default 1: every sample's).
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = parse_every)]
        every: u64,
        /// Calibration file from `triaid calibrate` (TOML), applied to every sample before
        /// the filter: the magnetometer's hard and soft iron, the gyro bias subtracted.
        #[arg(long, value_name = "FILE.toml")]
        calibration: Option<PathBuf>,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Score filters on recordings with ground truth (BROAD's metric).
    ///
    /// PATH is a recording (`.csv`, `.csv.gz`) or a folder of them. Scores are RMSE over the
    /// `moving` samples, in degrees; filters without a magnetometer are scored on
    /// inclination only. Prints a markdown table (files x filters, total / heading /
    /// inclination, the mean row over files with equal weight, and for BROAD trials the
    /// means of the undisturbed and the disturbed trials and of each kind of motion: slow
    /// rotation, fast rotation, ..., attached magnet), then ns per sample and rejected
    /// samples per filter, then for the filters that report a covariance its consistency
    /// (mean of squared error over the reported variance, heading / inclination, per file
    /// with the mean and median rows; 1 is honest), and a line per file with rows skipped
    /// (by reason), columns ignored or no magnetometer; or with `--json` exactly one JSON
    /// object (each result and mean with "consistency", null without a covariance):
    /// {"results":[...],"mean":[...]} (plus "reading":[...] for such files). With `--plot`
    /// (one recording) it also draws each filter's error over time.
    Eval {
        #[arg(long, value_name = "LIST", help = filter_help(
            "Comma-separated filter names (default: all; with --plot: eskf, peer-vqf)"
        ))]
        filters: Option<String>,
        /// Print one JSON object instead of markdown.
        #[arg(long)]
        json: bool,
        /// Leave-one-kind-out cross-validation of configuration candidates (TOML: one table
        /// per candidate, its keys laid over the filter's defaults) for the one filter of
        /// `--filters`: prints each candidate's mean per kind of recording (from the file
        /// names: slow rotation, tapping, ...), then, per held-out kind, the candidate chosen
        /// on the other kinds, and the cross-validated mean next to the in-sample best.
        #[arg(long, value_name = "CANDIDATES.toml", conflicts_with = "json")]
        cross_validate: Option<PathBuf>,
        /// Filter configuration (TOML, as `run --config`) laid over the defaults of every
        /// filter of `--filters` (so usually one), to score a variant of it.
        #[arg(long, value_name = "FILE.toml", conflicts_with = "cross_validate")]
        config: Option<PathBuf>,
        /// The sensor the ESKF variants are set for (as `run --sensor`), default `broad`:
        /// `ah100b` for recordings of the AH100B (`triaid simulate` writes them).
        #[arg(long, value_name = "NAME", value_parser = parse_sensor, conflicts_with = "cross_validate")]
        sensor: Option<triaid_filter::Sensor>,
        /// Gyro fault model applied to every recording after it is read, times from its first
        /// row: `saturate:R` (each axis clipped to ±R deg/s), `freeze:P:L` (the value before
        /// each window held for L s of every P s, windows from P/2), `drop:P:L` (no gyro value
        /// in the same windows), `bias-step:AXIS:DEG_S:T`, `scale:S`; with `--cross-validate`
        /// the candidates are scored on the faulted recordings.
        #[arg(long, value_name = "MODEL")]
        inject: Option<String>,
        /// Play every recording backwards in time before `--inject` and the filters: a
        /// recording of the reversed motion (rows in reverse order on the same clock, the gyro
        /// rates negated, each fresh magnetometer value at its own row), more test data for
        /// what the defaults were not tuned on. Sensor lags turn into leads (BROAD's
        /// accelerometer, a row ahead of the gyro, falls a row behind, and its magnetometer,
        /// 9.6 ms behind, is as far ahead): the ESKF variants are told so, their gyro and
        /// magnetometer delays negated (`mag_delay = -0.0096` for BROAD), before a `--config`
        /// file, which can say otherwise.
        #[arg(long)]
        reverse: bool,
        /// Start every recording this many seconds before its first `moving` row instead of
        /// at its first row (after `--reverse`, before `--inject`): the filters then start at
        /// the end of the initial rest (0: in motion), without what the rest would teach them
        /// (the gyro bias, the field at rest), more test data for what the defaults were not
        /// tuned on. A recording without `moving` rows is kept whole
        #[arg(long, value_name = "SECONDS", value_parser = non_negative_seconds)]
        start_before_motion: Option<f64>,
        /// Make one row of every N (after `--reverse`, before `--start-before-motion`): the
        /// recording at 1/N of its sample rate, as a slower sensor would have recorded it
        /// (each row at the time of the last of its N with its accelerometer value, the gyro
        /// their mean rate, the magnetometer the newest fresh value among them), more test
        /// data for what the
        /// defaults were not tuned on (BROAD's 286 Hz with 3: 95 Hz, the AH100B's rate)
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
        decimate: Option<u16>,
        /// Calibration file from `triaid calibrate` (TOML), applied to every sample of every
        /// recording (after `--inject`) before the filters: one sensor's calibration.
        #[arg(long, value_name = "FILE.toml", conflicts_with = "cross_validate")]
        calibration: Option<PathBuf>,
        /// Also draw a plot of the one recording (PNG or SVG, by the name's ending): each
        /// filter's attitude error against the recording's truth over time (deg; total, or
        /// inclination for a filter without a magnetometer; its RMSE in the legend), with the
        /// rows where the `--inject` model acts shaded (the `freeze`/`drop` windows, the rows
        /// with an axis clipped by `saturate`, the rows after a bias step). Needs exactly one
        /// recording; without `--filters` it scores and plots `eskf` and, with `--features
        /// peers`, `peer-vqf`. Its folder must exist; written whole or not at all.
        #[arg(long, value_name = "FILE.png", conflicts_with = "cross_validate")]
        plot: Option<PathBuf>,
        /// Recordings or folders of recordings.
        #[arg(value_name = "PATH", required = true)]
        paths: Vec<PathBuf>,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Calibrate the magnetometer (hard and soft iron) and the gyro bias from a recording,
    /// and write the calibration file for `run` and `eval` (`--calibration`).
    ///
    /// The recording should turn the sensor through as many orientations as possible (about
    /// all three axes, upside down too) away from iron and magnets, and hold it still for a
    /// few seconds once (for the gyro bias). Prints the hard iron (µT), the soft iron (body
    /// frame, symmetric, unit determinant), the field norm, the fit's residual, the coverage
    /// verdict and the gyro bias with the still period it came from. Too little rotation is
    /// an error that says so; nothing is written then.
    Calibrate {
        /// Input file: a recording CSV (gzipped or not) or an AH100B capture.
        #[arg(long, value_name = "FILE")]
        input: PathBuf,
        /// Input format (default: from the file name; `.ah100b`/`.bin` = AH100B, else CSV).
        #[arg(long, value_enum)]
        format: Option<Format>,
        /// The calibration file to write (TOML); its folder must exist.
        #[arg(long, value_name = "FILE.toml")]
        out: PathBuf,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Reproduce a figure of Zhu et al. 2018 on the AH100B model (CSV + PNG).
    Paper {
        /// Figure: 3 (increment error vs increment size), 4 (vs noise level), 5 (TRIAID vs
        /// gyro increments, with their lag), 6 (integrated gyro vs TRIAID vs truth; also
        /// `fig6-error.png`, their errors).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(3..=6))]
        figure: u8,
        /// Output folder for `figN.csv` and `figN.png` (and `fig6-error.png`; created if
        /// missing).
        #[arg(long, value_name = "DIR", default_value = "triaid-paper")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    interrupt::install();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            // One line: clap's message without its usage block.
            let text = e.to_string();
            let message: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty() && !l.starts_with("Usage:"))
                .map(str::trim)
                .collect();
            let message = message.join(" ");
            let message = message.strip_prefix("error: ").unwrap_or(&message);
            eprintln!("triaid: error: {message} (see `triaid --help`)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Demo { out } => commands::demo(&out),
        Command::Simulate {
            scenario,
            gyro_range,
            duration,
            seed,
            format,
            out,
        } => commands::simulate(&scenario, gyro_range, duration, seed, format, &out),
        Command::Run {
            filter,
            config,
            sensor,
            input,
            serial,
            format,
            inject,
            out,
            every,
            calibration,
            read,
        } => run::Source::of(input.as_deref(), serial.as_deref(), format).and_then(|source| {
            run::run(
                &filter,
                config.as_deref(),
                sensor,
                source,
                run::Prepare {
                    reader: &read.options(),
                    inject: inject.as_deref(),
                    calibration: calibration.as_deref(),
                },
                every,
                out.as_deref(),
            )
        }),
        Command::Eval {
            filters,
            json,
            cross_validate,
            config,
            sensor,
            inject,
            reverse,
            start_before_motion,
            decimate,
            calibration,
            plot,
            paths,
            read,
        } => match cross_validate {
            Some(c) => commands::cross_validate(
                filters.as_deref(),
                &c,
                inject.as_deref(),
                commands::Replay {
                    reverse,
                    start_before_motion,
                    decimate: decimate.map(usize::from),
                },
                &paths,
                &read.options(),
            ),
            None => commands::eval(
                filters.as_deref(),
                json,
                commands::EvalPrepare {
                    config: config.as_deref(),
                    sensor: sensor.unwrap_or_default(),
                    inject: inject.as_deref(),
                    replay: commands::Replay {
                        reverse,
                        start_before_motion,
                        decimate: decimate.map(usize::from),
                    },
                    calibration: calibration.as_deref(),
                    plot: plot.as_deref(),
                },
                &paths,
                &read.options(),
            ),
        },
        Command::Calibrate {
            input,
            format,
            out,
            read,
        } => commands::calibrate(&input, format, &read.options(), &out),
        Command::Paper { figure, out } => commands::paper(figure, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("triaid: error: {e}");
            ExitCode::FAILURE
        }
    }
}
