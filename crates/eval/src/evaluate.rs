//! Evaluating filters × recordings: finding the recording files, running every filter on
//! every file (files in parallel), and the per-file results and per-filter means.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;
use triaid_filter::AttitudeFilter;
use triaid_measurement::ImuCalibration;
use triaid_sensors::calibration::CalibrationFile;
use triaid_sensors::recording::{
    open_recording_with, read_recording_with, ReadSummary, ReaderOptions, Recording, RecordingError,
};

use crate::faults::GyroFault;
use crate::metric::{mean_scores, MeanScores, Scores};
use crate::runner::{run_filter, ErrorSeries, GyroFaultTally, Run, RunOptions, Tally};
use crate::{EvalError, Record};

/// A filter behind a box, as the evaluation builds them by name.
pub type DynFilter = Box<dyn AttitudeFilter<f64> + Send>;

/// Converts a recording error into this crate's (the message names file, line and field).
pub fn recording_error(path: &Path, e: RecordingError) -> EvalError {
    let no_line = e.location().line == 0;
    let message = e.to_string();
    let shown = path.display().to_string();
    // The recording error already starts with the path where it knows it.
    let message = message
        .strip_prefix(&shown)
        .map(|m| m.trim_start_matches(':').trim_start().to_string())
        .unwrap_or(message);
    // An error not tied to a line (opening the file) has no line to name.
    let message = match message.strip_prefix("line 0: ") {
        Some(rest) if no_line => rest.to_string(),
        _ => message,
    };
    EvalError::Recording {
        path: path.to_path_buf(),
        message,
    }
}

fn is_recording_name(p: &Path) -> bool {
    let name = p
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    name.ends_with(".csv") || name.ends_with(".csv.gz")
}

/// Expands `paths` into recording files: a file is taken as it is; a folder contributes its
/// `.csv` and `.csv.gz` files (not recursively, sorted by name) whose header is a recording
/// header, so an index such as BROAD's `trials.csv` is skipped. Fails on a path that does not
/// exist, or a folder without recordings.
pub fn find_recordings(paths: &[PathBuf]) -> Result<Vec<PathBuf>, EvalError> {
    find_recordings_with(paths, &ReaderOptions::default())
}

/// [`find_recordings`], with the headers of a folder's files resolved with `options` (its
/// column map). A file whose header is a recording's but whose columns do not resolve is an
/// error, not skipped.
pub fn find_recordings_with(
    paths: &[PathBuf],
    options: &ReaderOptions,
) -> Result<Vec<PathBuf>, EvalError> {
    let mut out = Vec::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(|source| EvalError::Io {
            path: p.clone(),
            source,
        })?;
        if !meta.is_dir() {
            out.push(p.clone());
            continue;
        }
        let mut found: Vec<PathBuf> = std::fs::read_dir(p)
            .map_err(|source| EvalError::Io {
                path: p.clone(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| f.is_file() && is_recording_name(f))
            .collect();
        found.sort();
        let before = out.len();
        for f in found {
            let header_ok = match open_recording_with::<f64>(&f, options.clone()) {
                Ok(mut r) => match r.layout() {
                    Ok(_) => true,
                    Err(RecordingError::Header { .. }) => false,
                    Err(e) => return Err(recording_error(&f, e)),
                },
                Err(e) => return Err(recording_error(&f, e)),
            };
            if header_ok {
                out.push(f);
            }
        }
        if out.len() == before {
            return Err(EvalError::NoRecordings { path: p.clone() });
        }
    }
    Ok(out)
}

/// Reads a whole recording (`f64`, default reader options: bad rows skipped), with errors
/// naming file, line and field.
pub fn load_recording(path: &Path) -> Result<Vec<Record<f64>>, EvalError> {
    Ok(load_recording_with(path, &ReaderOptions::default())?.records)
}

/// Reads a whole recording (`f64`) with reader options (column map, units, strict), with its
/// columns and what was skipped; errors name file, line and field.
pub fn load_recording_with(
    path: &Path,
    options: &ReaderOptions,
) -> Result<Recording<f64>, EvalError> {
    read_recording_with::<f64>(path, options.clone()).map_err(|e| recording_error(path, e))
}

/// How one file was read: rows skipped by reason, columns ignored, whether it has a
/// magnetometer.
#[derive(Debug, Clone, PartialEq)]
pub struct FileReading {
    /// The recording, as given.
    pub file: String,
    /// Rows skipped and columns ignored.
    pub summary: ReadSummary,
    /// Whether the file has magnetometer columns (`false`: a 6-axis recording).
    pub magnetometer: bool,
}

impl FileReading {
    /// Whether there is anything to say: rows skipped, columns ignored, values that look
    /// like undeclared units, or no magnetometer.
    pub fn is_notable(&self) -> bool {
        self.summary.line().is_some() || !self.magnetometer
    }

    /// The notes as one line (`skipped 1 of 1000 rows (...); ignored 1 column `temp``), empty
    /// when there is nothing to say.
    pub fn notes(&self) -> String {
        let mut parts: Vec<String> = Vec::new();
        if !self.magnetometer {
            parts.push("6-axis (no magnetometer columns)".into());
        }
        parts.extend(self.summary.line());
        parts.join("; ")
    }
}

/// Options of an evaluation besides the filters: how files are read, whether they are played
/// backwards, and a gyro fault to apply after reading.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvalOptions {
    /// How recordings are read (column map, units, strict).
    pub reader: ReaderOptions,
    /// Whether every recording is played backwards in time after it is read, before the
    /// fault model (see [`crate::reversal`]).
    pub reverse: bool,
    /// Gyro fault model applied to every recording after it is read (see [`crate::faults`]).
    pub fault: Option<GyroFault>,
    /// Every recording starts this long (s) before its first `moving` row instead of at its
    /// own first row (after `reverse`, before the fault model): the filters start at the end
    /// of the initial rest, or in motion with 0, without what the rest would teach them (the
    /// gyro bias, the field's norm and dip at rest). A recording without `moving` rows is
    /// kept whole. `None` keeps every row.
    pub start_before_motion: Option<f64>,
    /// Every this many rows become one (after `reverse`, before `start_before_motion`): the
    /// recording at a lower sample rate (see [`crate::decimation`]). `None` (or 1) keeps the
    /// rate.
    pub decimate: Option<usize>,
}

impl EvalOptions {
    /// Refuses options that describe no replay: `decimate` of 0 rows, `start_before_motion`
    /// not a finite duration of 0 s or more (errors name the option).
    pub fn check(&self) -> Result<(), EvalError> {
        if self.decimate == Some(0) {
            return Err(EvalError::Invalid(
                "decimate: expected a whole number of rows, 1 or more".into(),
            ));
        }
        if self
            .start_before_motion
            .is_some_and(|s| !(s.is_finite() && s >= 0.0))
        {
            return Err(EvalError::Invalid(
                "start_before_motion: expected a finite duration in s, 0 or more".into(),
            ));
        }
        Ok(())
    }

    /// Prepares the freshly read `records` as these options ask: played backwards, at the
    /// lower rate, cut to start before the motion, then the fault model applied (in that
    /// order: a fault's windows count from the first row of the recording the filters see).
    /// Returns the spans the fault acts on, s, when `spans` asks for them (empty otherwise).
    pub fn prepare(&self, records: &mut Vec<Record<f64>>, spans: bool) -> Vec<(f64, f64)> {
        if self.reverse {
            crate::reversal::reverse_in_time(records);
        }
        if let Some(n) = self.decimate {
            crate::decimation::decimate(records, n);
        }
        if let Some(before) = self.start_before_motion {
            if let Some(first) = records.iter().position(|r| r.moving == Some(true)) {
                let start = records[first].sample.t - before;
                let keep = records
                    .iter()
                    .position(|r| r.sample.t >= start)
                    .unwrap_or(first);
                records.drain(..keep);
            }
        }
        let mut fault_spans = Vec::new();
        if let Some(f) = self.fault {
            if spans {
                fault_spans = f.spans(records);
            }
            f.apply(records);
        }
        fault_spans
    }
}

/// The result of one filter on one file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileResult {
    /// The recording, as given.
    pub file: String,
    /// The filter's name.
    pub filter: String,
    /// RMSEs over the scored samples, deg.
    #[serde(flatten)]
    pub scores: Scores,
    /// Samples read.
    pub samples: u64,
    /// Samples rejected (see [`Tally`]).
    pub rejected: u64,
    /// Wall-clock cost of the update loop per sample, ns.
    pub ns_per_sample: f64,
    /// Full counts of fusions and rejections.
    #[serde(skip)]
    pub tally: Tally,
    /// Scored samples before the filter had an estimate.
    #[serde(skip)]
    pub unestimated: u64,
    /// How often the gyro drift test fired, where the filter has one ([`Run`]).
    #[serde(skip)]
    pub gyro_drift_detections: Option<u32>,
}

/// The mean over files of one filter (equal weight per file).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilterMean {
    /// The filter's name.
    pub filter: String,
    /// Mean RMSEs, deg.
    #[serde(flatten)]
    pub scores: MeanScores,
    /// Mean cost per sample over files, ns.
    #[serde(skip)]
    pub ns_per_sample: f64,
    /// Rejected samples over all files.
    #[serde(skip)]
    pub rejected: u64,
    /// Samples over all files.
    #[serde(skip)]
    pub samples: u64,
    /// The gyro faults the filter reported, over all files.
    #[serde(skip)]
    pub gyro: GyroFaultTally,
    /// The gyro drift test's detections over all files, where the filter has the test (on
    /// any file).
    #[serde(skip)]
    pub gyro_drift_detections: Option<u64>,
}

/// Results of filters × files.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// One entry per file and filter, files in the order given, filters in the order asked.
    pub results: Vec<FileResult>,
    /// One entry per filter.
    pub mean: Vec<FilterMean>,
    /// How each file was read (rows skipped, columns ignored), files in the order given;
    /// empty when built from results alone.
    #[serde(skip)]
    pub reading: Vec<FileReading>,
}

impl Evaluation {
    /// Builds the per-filter means from per-file results.
    pub fn from_results(results: Vec<FileResult>, filters: &[String]) -> Self {
        let mean = filters
            .iter()
            .filter_map(|f| {
                let rows: Vec<&FileResult> = results.iter().filter(|r| &r.filter == f).collect();
                let scores = mean_scores(rows.iter().map(|r| &r.scores))?;
                let ns = rows.iter().map(|r| r.ns_per_sample).sum::<f64>() / rows.len() as f64;
                Some(FilterMean {
                    filter: f.clone(),
                    scores,
                    ns_per_sample: ns,
                    rejected: rows.iter().map(|r| r.rejected).sum(),
                    samples: rows.iter().map(|r| r.samples).sum(),
                    gyro: rows.iter().fold(GyroFaultTally::default(), |mut sum, r| {
                        sum.add(&r.tally.gyro);
                        sum
                    }),
                    gyro_drift_detections: rows
                        .iter()
                        .filter_map(|r| r.gyro_drift_detections)
                        .map(u64::from)
                        .reduce(|a, b| a + b),
                })
            })
            .collect();
        Self {
            results,
            mean,
            reading: Vec::new(),
        }
    }

    /// The result of `filter` on `file`, if present.
    pub fn get(&self, file: &str, filter: &str) -> Option<&FileResult> {
        self.results
            .iter()
            .find(|r| r.file == file && r.filter == filter)
    }

    /// The mean of `filter`, if present.
    pub fn mean_of(&self, filter: &str) -> Option<&FilterMean> {
        self.mean.iter().find(|m| m.filter == filter)
    }
}

/// Runs one filter on loaded records and turns the run into a [`FileResult`].
pub fn evaluate_records(
    file: &str,
    filter_name: &str,
    filter: &mut (dyn AttitudeFilter<f64> + Send),
    records: &[Record<f64>],
) -> FileResult {
    evaluate_records_with(file, filter_name, filter, records, RunOptions::default()).0
}

/// [`evaluate_records`] with run options; also returns the run (its error series, if kept).
fn evaluate_records_with(
    file: &str,
    filter_name: &str,
    filter: &mut (dyn AttitudeFilter<f64> + Send),
    records: &[Record<f64>],
    options: RunOptions,
) -> (FileResult, Run) {
    let run = run_filter(filter, records, options);
    let result = FileResult {
        file: file.to_string(),
        filter: filter_name.to_string(),
        scores: run.scores,
        samples: run.tally.samples,
        rejected: run.tally.rejected_samples,
        ns_per_sample: run.ns_per_sample,
        tally: run.tally.clone(),
        unestimated: run.unestimated,
        gyro_drift_detections: run.gyro_drift_detections,
    };
    (result, run)
}

/// One filter's error over time on one recording (see [`evaluate_file_with_series`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterSeries {
    /// The filter's name.
    pub filter: String,
    /// Whether the filter uses the magnetometer (so its total error is scored; else its
    /// inclination).
    pub uses_magnetometer: bool,
    /// The error at every sample with a finite truth and an estimate.
    pub series: ErrorSeries,
}

/// One recording evaluated with every filter's error series kept, for a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesEvaluation {
    /// The same evaluation [`evaluate_files_prepared`] gives for this one file.
    pub evaluation: Evaluation,
    /// Per filter, in the order asked.
    pub series: Vec<FilterSeries>,
    /// Time of the recording's first row, s (the fault model's times count from it).
    pub start: f64,
    /// Where the fault model acts ([`GyroFault::spans`]; empty without one), s on the
    /// recording's clock.
    pub fault_spans: Vec<(f64, f64)>,
}

/// Reads one recording, applies the fault model and `prepare` as
/// [`evaluate_files_prepared`] does, runs every filter and keeps each one's error series.
pub fn evaluate_file_with_series<B, F>(
    path: &Path,
    filters: &[String],
    build: B,
    options: &EvalOptions,
    prepare: F,
) -> Result<SeriesEvaluation, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError>,
    F: Fn(&mut [Record<f64>]),
{
    options.check()?;
    for f in filters {
        build(f)?;
    }
    let run = run_file(path, filters, &build, options, &prepare, &|| {}, true)?;
    let mut evaluation = Evaluation::from_results(run.results, filters);
    evaluation.reading = vec![run.reading];
    let series = filters
        .iter()
        .zip(run.runs)
        .map(|(name, r)| FilterSeries {
            filter: name.clone(),
            uses_magnetometer: r.uses_magnetometer,
            series: r.series.unwrap_or_default(),
        })
        .collect();
    Ok(SeriesEvaluation {
        evaluation,
        series,
        start: run.start,
        fault_spans: run.fault_spans,
    })
}

/// What [`run_file`] gives: per filter its result (and its run, where series were kept).
struct FileRun {
    results: Vec<FileResult>,
    runs: Vec<Run>,
    reading: FileReading,
    start: f64,
    fault_spans: Vec<(f64, f64)>,
}

/// One file through the evaluation: read, fault model, `prepare`, every filter.
fn run_file<B, F, P>(
    path: &Path,
    filters: &[String],
    build: &B,
    options: &EvalOptions,
    prepare: &F,
    progress: &P,
    keep_series: bool,
) -> Result<FileRun, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError>,
    F: Fn(&mut [Record<f64>]),
    P: Fn(),
{
    let Recording {
        mut records,
        columns,
        summary,
    } = load_recording_with(path, &options.reader)?;
    let fault_spans = options.prepare(&mut records, keep_series);
    let start = records.first().map_or(0.0, |r| r.sample.t);
    prepare(&mut records);
    let label = path.display().to_string();
    let run_options = RunOptions {
        keep_series,
        ..RunOptions::default()
    };
    let mut results = Vec::with_capacity(filters.len());
    let mut runs = Vec::new();
    for name in filters {
        let mut filter = build(name)?;
        let (r, run) = evaluate_records_with(&label, name, filter.as_mut(), &records, run_options);
        progress();
        results.push(r);
        if keep_series {
            runs.push(run);
        }
    }
    let reading = FileReading {
        file: label,
        summary,
        magnetometer: columns.has_mag(),
    };
    Ok(FileRun {
        results,
        runs,
        reading,
        start,
        fault_spans,
    })
}

/// Runs every filter in `filters` (built by `build`) on every file, files in parallel, and
/// calls `progress` after each filter × file. Fails on the first unreadable file or filter
/// that cannot be built.
pub fn evaluate_files<B, P>(
    files: &[PathBuf],
    filters: &[String],
    build: B,
    progress: P,
) -> Result<Evaluation, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError> + Sync,
    P: Fn() + Sync,
{
    evaluate_files_with_fault(files, filters, build, None, progress)
}

/// [`evaluate_files`] with a gyro fault model applied to every recording after it is read
/// (see [`crate::faults`]).
pub fn evaluate_files_with_fault<B, P>(
    files: &[PathBuf],
    filters: &[String],
    build: B,
    fault: Option<GyroFault>,
    progress: P,
) -> Result<Evaluation, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError> + Sync,
    P: Fn() + Sync,
{
    let options = EvalOptions {
        fault,
        ..Default::default()
    };
    evaluate_files_with(files, filters, build, &options, progress)
}

/// [`evaluate_files`] with options: how the files are read, and a gyro fault model applied
/// to every recording after it is read. The evaluation's [`Evaluation::reading`] says what
/// was skipped and ignored in each file.
pub fn evaluate_files_with<B, P>(
    files: &[PathBuf],
    filters: &[String],
    build: B,
    options: &EvalOptions,
    progress: P,
) -> Result<Evaluation, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError> + Sync,
    P: Fn() + Sync,
{
    evaluate_files_prepared(files, filters, build, options, |_| {}, progress)
}

/// Everything an evaluation is told besides the recordings and the filters, as `triaid eval`
/// takes it: a configuration laid over every filter's defaults, the sensor the ESKF variants
/// are set for, how the recordings are read and replayed (with a fault model), and a
/// calibration applied to them. The Python bindings' `triaid.evaluate` takes the same.
#[derive(Debug, Clone, Default)]
pub struct EvalRequest<'a> {
    /// A filter configuration (TOML text) and where it came from (named in its errors), laid
    /// over every filter's defaults (see [`crate::filters::build_filter_set`]).
    pub overlay: Option<(&'a str, &'a Path)>,
    /// The sensor the ESKF variants are set for (under `overlay`).
    pub sensor: triaid_filter::Sensor,
    /// How the recordings are read and replayed, and the fault model.
    pub options: EvalOptions,
    /// A calibration applied to every recording after the fault model.
    pub calibration: Option<ImuCalibration<f64>>,
}

impl EvalRequest<'_> {
    /// What the ESKF variants are told of the recordings: their sensor, and whether they are
    /// played backwards.
    pub fn setup(&self) -> crate::filters::Setup {
        crate::filters::Setup {
            sensor: self.sensor,
            backwards: self.options.reverse,
        }
    }

    /// The filter `name` as this request sets it.
    pub fn build(&self, name: &str) -> Result<DynFilter, EvalError> {
        crate::filters::build_filter_set(name, self.setup(), self.overlay)
    }

    /// Applies the calibration, if any, to freshly read and replayed `records`.
    pub fn prepare(&self, records: &mut [Record<f64>]) {
        if let Some(c) = &self.calibration {
            triaid_sensors::calibration::apply_calibration(records, c);
        }
    }
}

/// Reads a calibration file (`triaid calibrate --out FILE.toml`).
pub fn load_calibration(path: &Path) -> Result<ImuCalibration<f64>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    CalibrationFile::from_toml(&text)
        .and_then(|f| f.imu_calibration::<f64>())
        .map_err(|e| EvalError::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// Every filter of `filters` on every recording of `files` as `request` asks (files in
/// parallel; `progress` called once per file and filter).
pub fn evaluate_request<P>(
    files: &[PathBuf],
    filters: &[String],
    request: &EvalRequest<'_>,
    progress: P,
) -> Result<Evaluation, EvalError>
where
    P: Fn() + Sync,
{
    evaluate_files_prepared(
        files,
        filters,
        |name| request.build(name),
        &request.options,
        |records| request.prepare(records),
        progress,
    )
}

/// [`evaluate_files_with`] with `prepare` applied to every recording after it is read (and
/// after the options' fault model) and before any filter sees it: a calibration
/// ([`triaid_sensors::calibration::apply_calibration`]), say.
pub fn evaluate_files_prepared<B, F, P>(
    files: &[PathBuf],
    filters: &[String],
    build: B,
    options: &EvalOptions,
    prepare: F,
    progress: P,
) -> Result<Evaluation, EvalError>
where
    B: Fn(&str) -> Result<DynFilter, EvalError> + Sync,
    F: Fn(&mut [Record<f64>]) + Sync,
    P: Fn() + Sync,
{
    // Fail on bad options or an unknown filter before reading any file.
    options.check()?;
    for f in filters {
        build(f)?;
    }
    type PerFile = (Vec<FileResult>, FileReading);
    let per_file: Vec<Result<PerFile, EvalError>> = files
        .par_iter()
        .map(|path| {
            let run = run_file(path, filters, &build, options, &prepare, &progress, false)?;
            Ok((run.results, run.reading))
        })
        .collect();
    let mut results = Vec::with_capacity(files.len() * filters.len());
    let mut reading = Vec::with_capacity(files.len());
    for r in per_file {
        let (r, how) = r?;
        results.extend(r);
        reading.push(how);
    }
    let mut evaluation = Evaluation::from_results(results, filters);
    evaluation.reading = reading;
    Ok(evaluation)
}
