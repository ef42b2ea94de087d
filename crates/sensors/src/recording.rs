//! Recording CSV files (the format of DESIGN.md and of the BROAD files in `shared/data/broad`).
//!
//! A recording is a text table with one header line and one row per sample:
//!
//! `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]`
//!
//! - `t`: time, s (`f64`);
//! - `gx..gz`: angular rate, rad/s, body frame;
//! - `ax..az`: specific force, m/s², body frame (points up at rest);
//! - `mx..mz`: magnetic field, body frame, µT (or the sensor's unitless scale);
//! - `qw..qz` (optional): truth `nav_from_body` (Hamilton, scalar first, nav = ENU), the literal
//!   `nan` in all four fields where the truth is missing;
//! - `moving` (optional): `1` if the sample lies in a scored movement phase, `0` otherwise.
//!
//! Files may be gzip-compressed (detected from the magic bytes `1f 8b`, not the file name).
//! Reading is streaming: memory use does not grow with the file.
//!
//! ## Magnetometer freshness
//! [`ImuSample::mag`] is `Some` only for a *fresh* magnetometer value. Recordings carry a value
//! on every row, so the reader decides which rows are fresh; see [`MagFreshness`]. What the
//! BROAD files contain (checked on all 15 files in `shared/data/broad`): the magnetometer rows
//! follow a fixed pattern of three kinds, for example `F H H I F I F H H I F I ...`:
//! - `F`, fresh: a new value, about 101 Hz (5.6e4 rows at 285.714 Hz hold about 2.0e4 of them);
//! - `H`, held: the previous row's value repeated exactly;
//! - `I`, interpolated: a value that differs from its neighbours but is their exact midpoint
//!   (to the written precision of 1e-4 µT). In every file the number of `I` rows equals the
//!   number of `F` rows (±2), and the count of midpoint rows is the same for any tolerance from
//!   1e-4 to 1e-2 µT, so the classification does not hinge on the tolerance.
//!
//! So only about 35 % of the rows carry a measurement; the README's "new value on 5 of 7 rows"
//! counts the interpolated rows as new. The default, [`MagFreshness::ChangedNotInterpolated`],
//! keeps only the `F` rows. Detecting `I` needs the next row, which the reader looks ahead to
//! (one row of lookahead, still streaming).

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

/// One row of a recording: the sample, its optional truth and movement flag, and where it was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record<T: Real> {
    /// The IMU sample (body frame, SI units; `mag` is `Some` only for fresh values).
    pub sample: ImuSample<T>,
    /// Truth orientation `nav_from_body` (nav = ENU), `None` if the file has no truth columns
    /// or this row's truth is `nan`.
    pub truth: Option<UnitQuaternion<T>>,
    /// The `moving` flag, `None` if the file has no such column.
    pub moving: Option<bool>,
    /// 1-based line number in the file (the header is line 1); 0 for records not read from a
    /// file (e.g. simulated).
    pub line: u64,
}

/// Where in an input an error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file, if known.
    pub path: Option<PathBuf>,
    /// 1-based line number (the header is line 1); 0 if the error is not tied to a line.
    pub line: u64,
    /// 1-based column (field) number, if the error is tied to one field.
    pub column: Option<usize>,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.path {
            Some(p) => write!(f, "{}", p.display())?,
            None => f.write_str("<input>")?,
        }
        write!(f, ": line {}", self.line)?;
        if let Some(c) = self.column {
            write!(f, ", column {c}")?;
        }
        Ok(())
    }
}

/// Why a recording could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// Reading or writing failed (including a truncated or corrupt gzip stream).
    #[error("{location}: I/O error: {source}")]
    Io {
        /// Where (the line being read when it failed).
        location: Location,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The header line is missing or not one of the accepted layouts.
    #[error("{location}: bad header: {reason}")]
    Header {
        /// Where (line 1).
        location: Location,
        /// What is wrong.
        reason: String,
    },
    /// A row has the wrong number of fields.
    #[error("{location}: expected {expected} fields, found {found}")]
    ColumnCount {
        /// Where.
        location: Location,
        /// Fields the header announced.
        expected: usize,
        /// Fields found.
        found: usize,
    },
    /// A field is not a number.
    #[error("{location} ({name}): not a number: {text:?}")]
    Number {
        /// Where.
        location: Location,
        /// Column name.
        name: &'static str,
        /// The field's text (cut to 40 characters).
        text: String,
    },
    /// A field is a number but not an acceptable value.
    #[error("{location} ({name}): {reason}")]
    Value {
        /// Where.
        location: Location,
        /// Column name.
        name: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

impl RecordingError {
    /// Where the error was found.
    pub fn location(&self) -> &Location {
        match self {
            RecordingError::Io { location, .. }
            | RecordingError::Header { location, .. }
            | RecordingError::ColumnCount { location, .. }
            | RecordingError::Number { location, .. }
            | RecordingError::Value { location, .. } => location,
        }
    }

    fn set_path(&mut self, path: &Path) {
        let loc = match self {
            RecordingError::Io { location, .. }
            | RecordingError::Header { location, .. }
            | RecordingError::ColumnCount { location, .. }
            | RecordingError::Number { location, .. }
            | RecordingError::Value { location, .. } => location,
        };
        loc.path = Some(path.to_path_buf());
    }
}

/// How the reader decides that a row's magnetometer value is fresh (`sample.mag = Some`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub enum MagFreshness {
    /// Every row's value is passed as fresh.
    EveryRow,
    /// Fresh when it differs (in any axis) from the previous row's value; the first row is fresh.
    Changed,
    /// Fresh when changed and not the midpoint of its two neighbours: a row is taken as
    /// interpolated when, on every axis, `|2 m_k - (m_{k-1} + m_{k+1})| <= tol`, with `tol`
    /// 1.5 units of the finest decimal written so far in that column (1.5e-4 µT in the BROAD
    /// files: the midpoint test then allows the rounding of all three values), and the next
    /// row differs from this one. Needs one row of lookahead. The default.
    #[default]
    ChangedNotInterpolated,
}

/// Options of [`RecordingReader`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ReaderOptions {
    /// Magnetometer freshness rule. Default [`MagFreshness::ChangedNotInterpolated`].
    pub mag_freshness: MagFreshness,
}

/// The column layout of a recording, from its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// The file has the four truth columns `qw,qx,qy,qz`.
    pub truth: bool,
    /// The file has the `moving` column.
    pub moving: bool,
}

impl Layout {
    /// Number of fields per row.
    pub fn columns(&self) -> usize {
        10 + if self.truth { 4 } else { 0 } + usize::from(self.moving)
    }

    /// The header line (without newline).
    pub fn header(&self) -> String {
        let mut h = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz");
        if self.truth {
            h.push_str(",qw,qx,qy,qz");
        }
        if self.moving {
            h.push_str(",moving");
        }
        h
    }

    fn column_name(&self, index: usize) -> &'static str {
        const NAMES: [&str; 15] = [
            "t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz", "qw", "qx", "qy", "qz",
            "moving",
        ];
        if index >= 10 && !self.truth {
            return "moving";
        }
        NAMES.get(index).copied().unwrap_or("?")
    }

    fn parse_header(line: &str) -> Result<Self, String> {
        let names: Vec<&str> = line.split(',').map(str::trim).collect();
        for layout in [
            Layout {
                truth: true,
                moving: true,
            },
            Layout {
                truth: true,
                moving: false,
            },
            Layout {
                truth: false,
                moving: true,
            },
            Layout {
                truth: false,
                moving: false,
            },
        ] {
            if layout.header().split(',').eq(names.iter().copied()) {
                return Ok(layout);
            }
        }
        let shown: String = line.chars().take(80).collect();
        Err(format!(
            "expected `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]`, found {shown:?}"
        ))
    }
}

/// One parsed row before the freshness decision.
#[derive(Debug, Clone, Copy)]
struct Row {
    t: f64,
    gyro: [f64; 3],
    accel: [f64; 3],
    mag: [f64; 3],
    /// Rounding resolution of each mag field as written (one unit of its last decimal).
    mag_res: [f64; 3],
    truth: Option<[f64; 4]>,
    moving: Option<bool>,
    line: u64,
}

/// Streaming reader of a recording, an iterator of `Result<Record<T>, RecordingError>`.
///
/// After an error the iterator goes on with the next line (so a caller may skip bad rows);
/// the freshness lookahead restarts after a bad row. An I/O error ends the iteration.
pub struct RecordingReader<R, T: Real = f64> {
    input: R,
    _t: std::marker::PhantomData<T>,
    path: Option<PathBuf>,
    options: ReaderOptions,
    layout: Option<Layout>,
    line_no: u64,
    buf: String,
    /// The previous row's magnetometer (for "changed" and the midpoint test).
    prev_mag: Option<[f64; 3]>,
    /// Finest resolution written so far in each magnetometer column (trailing zeros are often
    /// dropped, so one field's text can understate the precision).
    mag_res: [f64; 3],
    /// The row waiting for its successor (lookahead).
    pending: Option<Row>,
    /// An error met while looking ahead, to report after the pending row.
    queued_error: Option<RecordingError>,
    done: bool,
}

impl<R: BufRead, T: Real> RecordingReader<R, T> {
    /// A reader over `input`, with default options; `path` is used in error messages only.
    /// The header is read on the first call to `next` (or to [`Self::layout`]).
    pub fn new(input: R, path: Option<PathBuf>) -> Self {
        Self::with_options(input, path, ReaderOptions::default())
    }

    /// A reader with the given options.
    pub fn with_options(input: R, path: Option<PathBuf>, options: ReaderOptions) -> Self {
        Self {
            input,
            _t: std::marker::PhantomData,
            path,
            options,
            layout: None,
            line_no: 0,
            buf: String::with_capacity(256),
            prev_mag: None,
            mag_res: [f64::INFINITY; 3],
            pending: None,
            queued_error: None,
            done: false,
        }
    }

    /// Changes the options (takes effect from the next row).
    pub fn set_options(&mut self, options: ReaderOptions) {
        self.options = options;
    }

    /// The column layout, reading the header if not yet done.
    pub fn layout(&mut self) -> Result<Layout, RecordingError> {
        if let Some(l) = self.layout {
            return Ok(l);
        }
        let got = self.read_line()?;
        if !got {
            return Err(self.error_header("the input is empty"));
        }
        let layout = Layout::parse_header(self.buf.trim_end_matches(['\n', '\r']))
            .map_err(|reason| self.error_header(&reason))?;
        self.layout = Some(layout);
        Ok(layout)
    }

    fn location(&self, column: Option<usize>) -> Location {
        Location {
            path: self.path.clone(),
            line: self.line_no,
            column,
        }
    }

    fn error_header(&self, reason: &str) -> RecordingError {
        RecordingError::Header {
            location: self.location(None),
            reason: reason.to_string(),
        }
    }

    /// Reads the next line into `buf`; `false` at the end of the input.
    fn read_line(&mut self) -> Result<bool, RecordingError> {
        self.buf.clear();
        self.line_no += 1;
        match self.input.read_line(&mut self.buf) {
            Ok(0) => {
                self.line_no -= 1;
                Ok(false)
            }
            Ok(_) => Ok(true),
            Err(source) => Err(RecordingError::Io {
                location: self.location(None),
                source,
            }),
        }
    }

    /// Parses the line in `buf`.
    fn parse_row(&self, layout: Layout) -> Result<Row, RecordingError> {
        let text = self.buf.trim_end_matches(['\n', '\r']);
        let expected = layout.columns();
        let mut fields = [""; 15];
        let mut found = 0usize;
        for f in text.split(',') {
            if found < 15 {
                fields[found] = f;
            }
            found += 1;
        }
        if found != expected {
            return Err(RecordingError::ColumnCount {
                location: self.location(None),
                expected,
                found,
            });
        }
        let num = |i: usize| -> Result<f64, RecordingError> {
            let s = fields[i].trim();
            s.parse::<f64>().map_err(|_| RecordingError::Number {
                location: self.location(Some(i + 1)),
                name: layout.column_name(i),
                text: s.chars().take(40).collect(),
            })
        };
        let finite = |i: usize, x: f64| -> Result<f64, RecordingError> {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(RecordingError::Value {
                    location: self.location(Some(i + 1)),
                    name: layout.column_name(i),
                    reason: "must be finite",
                })
            }
        };
        let mut v = [0.0f64; 10];
        for (i, slot) in v.iter_mut().enumerate() {
            *slot = finite(i, num(i)?)?;
        }
        let mut mag_res = [0.0; 3];
        for (k, r) in mag_res.iter_mut().enumerate() {
            *r = text_resolution(fields[7 + k].trim());
        }
        let truth = if layout.truth {
            let mut q = [0.0f64; 4];
            let mut nan = 0;
            for (k, slot) in q.iter_mut().enumerate() {
                let x = num(10 + k)?;
                if x.is_nan() {
                    nan += 1;
                } else if x.is_infinite() {
                    return Err(RecordingError::Value {
                        location: self.location(Some(11 + k)),
                        name: layout.column_name(10 + k),
                        reason: "must be finite or nan",
                    });
                }
                *slot = x;
            }
            match nan {
                4 => None,
                0 => {
                    let n2: f64 = q.iter().map(|x| x * x).sum();
                    if !(n2 > 1e-12) {
                        return Err(RecordingError::Value {
                            location: self.location(Some(11)),
                            name: "qw",
                            reason: "truth quaternion has zero length",
                        });
                    }
                    Some(q)
                }
                _ => {
                    let first = q.iter().position(|x| x.is_nan()).unwrap_or(0);
                    return Err(RecordingError::Value {
                        location: self.location(Some(11 + first)),
                        name: layout.column_name(10 + first),
                        reason: "truth must be nan in all four fields or in none",
                    });
                }
            }
        } else {
            None
        };
        let moving = if layout.moving {
            let i = expected - 1;
            match fields[i].trim() {
                "0" => Some(false),
                "1" => Some(true),
                _ => {
                    return Err(RecordingError::Value {
                        location: self.location(Some(i + 1)),
                        name: "moving",
                        reason: "must be 0 or 1",
                    })
                }
            }
        } else {
            None
        };
        Ok(Row {
            t: v[0],
            gyro: [v[1], v[2], v[3]],
            accel: [v[4], v[5], v[6]],
            mag: [v[7], v[8], v[9]],
            mag_res,
            truth,
            moving,
            line: self.line_no,
        })
    }

    /// Reads and parses the next data row; `None` at the end of the input.
    fn next_row(&mut self) -> Option<Result<Row, RecordingError>> {
        let layout = match self.layout() {
            Ok(l) => l,
            Err(e) => {
                self.done = true;
                return Some(Err(e));
            }
        };
        loop {
            match self.read_line() {
                Ok(true) => {}
                Ok(false) => return None,
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
            // Tolerate blank lines (e.g. a trailing empty line).
            if self.buf.trim().is_empty() {
                continue;
            }
            let row = self.parse_row(layout);
            if let Ok(r) = &row {
                for k in 0..3 {
                    self.mag_res[k] = self.mag_res[k].min(r.mag_res[k]);
                }
            }
            return Some(row);
        }
    }

    /// Turns `row` into a record, given the row after it (for the midpoint test).
    fn finish(&mut self, row: Row, next: Option<&Row>) -> Record<f64> {
        let changed = self.prev_mag != Some(row.mag);
        let fresh = match self.options.mag_freshness {
            MagFreshness::EveryRow => true,
            MagFreshness::Changed => changed,
            MagFreshness::ChangedNotInterpolated => {
                changed && !next.is_some_and(|n| is_midpoint(self.prev_mag, &row, n, &self.mag_res))
            }
        };
        self.prev_mag = Some(row.mag);
        to_record(&row, fresh)
    }
}

fn v3<T: Real>(a: [f64; 3]) -> Vector3<T> {
    Vector3::new(T::lit(a[0]), T::lit(a[1]), T::lit(a[2]))
}

fn to_record(row: &Row, fresh: bool) -> Record<f64> {
    Record {
        sample: ImuSample {
            t: row.t,
            gyro: v3(row.gyro),
            accel: v3(row.accel),
            mag: fresh.then(|| v3(row.mag)),
        },
        truth: row
            .truth
            .map(|q| UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))),
        moving: row.moving,
        line: row.line,
    }
}

/// Converts a record between float types.
pub fn convert_record<T: Real>(r: &Record<f64>) -> Record<T> {
    let c = |v: &Vector3<f64>| v.map(T::lit);
    Record {
        sample: ImuSample {
            t: r.sample.t,
            gyro: c(&r.sample.gyro),
            accel: c(&r.sample.accel),
            mag: r.sample.mag.as_ref().map(c),
        },
        truth: r.truth.map(|q| {
            let q = q.into_inner();
            UnitQuaternion::new_unchecked(Quaternion::new(
                T::lit(q.w),
                T::lit(q.i),
                T::lit(q.j),
                T::lit(q.k),
            ))
        }),
        moving: r.moving,
        line: r.line,
    }
}

/// Is `row`'s magnetometer the midpoint of `prev` and `next` (to the written precision), with
/// `next` different from `row`?
fn is_midpoint(prev: Option<[f64; 3]>, row: &Row, next: &Row, res: &[f64; 3]) -> bool {
    let Some(p) = prev else { return false };
    if next.mag == row.mag || p == row.mag {
        return false;
    }
    (0..3).all(|k| {
        let tol = 1.5 * res[k];
        (2.0 * row.mag[k] - (p[k] + next.mag[k])).abs() <= tol
    })
}

/// One unit of the last decimal written in a number's text (`"15.8218"` -> 1e-4,
/// `"-38"` -> 1, `"1.5e-3"` -> 1e-4); 0 when unknown.
fn text_resolution(s: &str) -> f64 {
    let (mantissa, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], s[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (s, 0),
    };
    let decimals = match mantissa.find('.') {
        Some(i) => (mantissa.len() - i - 1) as i32,
        None => 0,
    };
    10f64.powi(exp - decimals)
}

impl<R: BufRead, T: Real> Iterator for RecordingReader<R, T> {
    type Item = Result<Record<T>, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_f64().map(|r| r.map(|r| convert_record(&r)))
    }
}

impl<R: BufRead, T: Real> RecordingReader<R, T> {
    fn next_f64(&mut self) -> Option<Result<Record<f64>, RecordingError>> {
        if let Some(e) = self.queued_error.take() {
            return Some(Err(e));
        }
        if self.done {
            return None;
        }
        loop {
            match self.pending.take() {
                None => match self.next_row()? {
                    Ok(row) => {
                        if self.options.mag_freshness != MagFreshness::ChangedNotInterpolated {
                            return Some(Ok(self.finish(row, None)));
                        }
                        self.pending = Some(row);
                    }
                    Err(e) => {
                        self.prev_mag = None;
                        return Some(Err(e));
                    }
                },
                Some(row) => match self.next_row() {
                    None => return Some(Ok(self.finish(row, None))),
                    Some(Ok(next)) => {
                        let rec = self.finish(row, Some(&next));
                        self.pending = Some(next);
                        return Some(Ok(rec));
                    }
                    Some(Err(e)) => {
                        let rec = self.finish(row, None);
                        self.prev_mag = None;
                        self.queued_error = Some(e);
                        return Some(Ok(rec));
                    }
                },
            }
        }
    }
}

/// Opens a recording file, gzip-compressed or not (detected from the magic bytes).
///
/// The reader yields `Record<T>` (values are parsed as `f64` and rounded to `T`).
pub fn open_recording<T: Real>(
    path: &Path,
) -> Result<RecordingReader<Box<dyn BufRead>, T>, RecordingError> {
    open_recording_with(path, ReaderOptions::default())
}

/// [`open_recording`] with options.
pub fn open_recording_with<T: Real>(
    path: &Path,
    options: ReaderOptions,
) -> Result<RecordingReader<Box<dyn BufRead>, T>, RecordingError> {
    let io_err = |source: io::Error| RecordingError::Io {
        location: Location {
            path: Some(path.to_path_buf()),
            line: 0,
            column: None,
        },
        source,
    };
    let file = File::open(path).map_err(io_err)?;
    let mut input = BufReader::with_capacity(1 << 16, file);
    let magic = input.fill_buf().map_err(io_err)?;
    let gz = magic.len() >= 2 && magic[0] == 0x1f && magic[1] == 0x8b;
    let input: Box<dyn BufRead> = if gz {
        Box::new(BufReader::with_capacity(
            1 << 16,
            flate2::bufread::MultiGzDecoder::new(input),
        ))
    } else {
        Box::new(input)
    };
    Ok(RecordingReader::with_options(
        input,
        Some(path.to_path_buf()),
        options,
    ))
}

/// Reads a whole recording into memory (default options).
pub fn read_recording<T: Real>(path: &Path) -> Result<Vec<Record<T>>, RecordingError> {
    open_recording::<T>(path)?.collect()
}

/// Reads a recording from any byte source (gzip detected from the magic bytes), default
/// options; `name` is used in error messages.
pub fn read_recording_from<T: Real, R: Read>(
    input: R,
    name: Option<&Path>,
) -> Result<Vec<Record<T>>, RecordingError> {
    let mut input = BufReader::new(input);
    let magic = input.fill_buf().map_err(|source| {
        let mut e = RecordingError::Io {
            location: Location {
                path: None,
                line: 0,
                column: None,
            },
            source,
        };
        if let Some(p) = name {
            e.set_path(p);
        }
        e
    })?;
    let gz = magic.len() >= 2 && magic[0] == 0x1f && magic[1] == 0x8b;
    let input: Box<dyn BufRead + '_> = if gz {
        Box::new(BufReader::new(flate2::bufread::MultiGzDecoder::new(input)))
    } else {
        Box::new(input)
    };
    RecordingReader::<_, T>::new(input, name.map(Path::to_path_buf)).collect()
}

/// Writer of recording files, in the layout of the BROAD files.
///
/// Numbers are written with Rust's shortest round-trip formatting (so reading back gives the
/// same `f64`, and `f32` values round-trip through `f64` exactly). The magnetometer is written
/// on every row: where a record's `mag` is `None`, the last fresh value is repeated (a held
/// value, as a sensor would deliver it), or zeros before the first one.
pub struct RecordingWriter<W: Write> {
    out: W,
    layout: Layout,
    last_mag: [f64; 3],
    line: u64,
    path: Option<PathBuf>,
}

impl<W: Write> RecordingWriter<W> {
    /// A writer with the given layout; writes the header line at once.
    pub fn new(out: W, layout: Layout) -> Result<Self, RecordingError> {
        let mut w = Self {
            out,
            layout,
            last_mag: [0.0; 3],
            line: 1,
            path: None,
        };
        let header = layout.header();
        writeln!(w.out, "{header}").map_err(|e| w.io(e))?;
        Ok(w)
    }

    /// A writer with all columns (`t..mz,qw..qz,moving`), like the BROAD files.
    pub fn broad(out: W) -> Result<Self, RecordingError> {
        Self::new(
            out,
            Layout {
                truth: true,
                moving: true,
            },
        )
    }

    fn io(&self, source: io::Error) -> RecordingError {
        RecordingError::Io {
            location: Location {
                path: self.path.clone(),
                line: self.line,
                column: None,
            },
            source,
        }
    }

    /// Writes one row. A missing truth is written as `nan`; a missing `moving` flag as `0`.
    pub fn write<T: Real>(&mut self, record: &Record<T>) -> Result<(), RecordingError> {
        self.line += 1;
        let s = &record.sample;
        if let Some(m) = s.mag {
            self.last_mag = [m.x.to_f64(), m.y.to_f64(), m.z.to_f64()];
        }
        let mut line = String::with_capacity(200);
        use std::fmt::Write as _;
        let _ = write!(line, "{}", s.t);
        for v in [&s.gyro, &s.accel] {
            for x in v.iter() {
                let _ = write!(line, ",{}", x.to_f64());
            }
        }
        for x in self.last_mag {
            let _ = write!(line, ",{x}");
        }
        if self.layout.truth {
            match record.truth {
                Some(q) => {
                    for x in [q.w, q.i, q.j, q.k] {
                        let _ = write!(line, ",{}", x.to_f64());
                    }
                }
                None => line.push_str(",nan,nan,nan,nan"),
            }
        }
        if self.layout.moving {
            line.push_str(if record.moving == Some(true) {
                ",1"
            } else {
                ",0"
            });
        }
        line.push('\n');
        self.out.write_all(line.as_bytes()).map_err(|e| self.io(e))
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.out.flush().map_err(|e| self.io(e))?;
        Ok(self.out)
    }
}

/// Creates a recording file; gzip-compressed when the name ends in `.gz`.
pub fn create_recording(
    path: &Path,
    layout: Layout,
) -> Result<RecordingWriter<Box<dyn Write>>, RecordingError> {
    let file = File::create(path).map_err(|source| RecordingError::Io {
        location: Location {
            path: Some(path.to_path_buf()),
            line: 0,
            column: None,
        },
        source,
    })?;
    let buf = io::BufWriter::new(file);
    let out: Box<dyn Write> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::write::GzEncoder::new(
            buf,
            flate2::Compression::default(),
        ))
    } else {
        Box::new(buf)
    };
    let mut w = RecordingWriter::new(out, layout).map_err(|mut e| {
        e.set_path(path);
        e
    })?;
    w.path = Some(path.to_path_buf());
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_str(s: &str) -> Vec<Result<Record<f64>, RecordingError>> {
        RecordingReader::<_, f64>::new(s.as_bytes(), None).collect()
    }

    const HEAD: &str = "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving\n";

    #[test]
    fn text_resolution_counts_decimals() {
        assert_eq!(text_resolution("15.8218"), 1e-4);
        assert_eq!(text_resolution("-38"), 1.0);
        assert!((text_resolution("1.5e-3") - 1e-4).abs() < 1e-18);
    }

    #[test]
    fn freshness_rules_on_a_broad_like_pattern() {
        // F H H I F I F
        let mags = [
            "0,10,-20",
            "0,10,-20",
            "0,10,-20",
            "1,10.5,-20.25",
            "2,11,-20.5",
            "2.5,11.25,-20",
            "3,11.5,-19.5",
        ];
        let mut s = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz\n");
        for (i, m) in mags.iter().enumerate() {
            s.push_str(&format!("{},0,0,0,0,0,9.8,{m}\n", i as f64 * 0.01));
        }
        let fresh = |opt: MagFreshness| -> Vec<bool> {
            RecordingReader::<_, f64>::with_options(
                s.as_bytes(),
                None,
                ReaderOptions { mag_freshness: opt },
            )
            .map(|r| r.unwrap().sample.mag.is_some())
            .collect()
        };
        assert_eq!(fresh(MagFreshness::EveryRow), vec![true; 7]);
        assert_eq!(
            fresh(MagFreshness::Changed),
            vec![true, false, false, true, true, true, true]
        );
        assert_eq!(
            fresh(MagFreshness::ChangedNotInterpolated),
            vec![true, false, false, false, true, false, true]
        );
    }

    #[test]
    fn nan_truth_and_moving() {
        let s = format!(
            "{HEAD}0,1,2,3,4,5,6,7,8,9,nan,nan,nan,nan,0\n0.1,1,2,3,4,5,6,7,8,9,0,0,0,2,1\n"
        );
        let r: Vec<_> = read_str(&s).into_iter().map(Result::unwrap).collect();
        assert_eq!(r.len(), 2);
        assert!(r[0].truth.is_none());
        assert_eq!(r[0].moving, Some(false));
        assert_eq!(r[0].line, 2);
        let q = r[1].truth.unwrap();
        assert!((q.k - 1.0).abs() < 1e-15);
        assert_eq!(r[1].moving, Some(true));
    }

    #[test]
    fn malformed_lines_name_line_and_column() {
        let cases = [
            ("", "line 0"),
            ("x,y\n", "bad header"),
            (
                &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0\n") as &str,
                "expected 15 fields, found 14",
            ),
            (
                &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n0,1,2,zz,4,5,6,7,8,9,1,0,0,0,0\n"),
                "line 3, column 4 (gz): not a number",
            ),
            (
                &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,nan,0,0,0\n"),
                "column 12 (qx)",
            ),
            (
                &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,2\n"),
                "column 15 (moving)",
            ),
            (
                &format!("{HEAD}0,1,2,3,4,inf,6,7,8,9,1,0,0,0,0\n"),
                "column 6 (ay): must be finite",
            ),
            (
                &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,0,0,0,0,0\n"),
                "zero length",
            ),
        ];
        for (text, want) in cases {
            let all = read_str(text);
            let err = all
                .into_iter()
                .find_map(Result::err)
                .unwrap_or_else(|| panic!("no error for {text:?}"));
            let msg = err.to_string();
            assert!(msg.contains(want), "{msg:?} lacks {want:?}");
        }
    }

    #[test]
    fn reader_goes_on_after_a_bad_row() {
        let s =
            format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\nbad\n0.2,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n");
        let all = read_str(&s);
        assert_eq!(all.len(), 3);
        assert!(all[0].is_ok() && all[1].is_err() && all[2].is_ok());
        assert_eq!(all[2].as_ref().unwrap().line, 4);
    }

    #[test]
    fn truncated_gzip_is_an_error_not_a_panic() {
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        let mut text = String::from(HEAD);
        for i in 0..2000 {
            text.push_str(&format!("{i},1,2,3,4,5,6,7,8,9,1,0,0,0,0\n"));
        }
        gz.write_all(text.as_bytes()).unwrap();
        let bytes = gz.finish().unwrap();
        let whole: Vec<Record<f64>> = read_recording_from(&bytes[..], None).unwrap();
        assert_eq!(whole.len(), 2000);
        for cut in [1, 5, 20, bytes.len() / 2, bytes.len() - 3] {
            let r: Result<Vec<Record<f64>>, _> =
                read_recording_from(&bytes[..cut], Some(Path::new("cut.csv.gz")));
            let e = r.expect_err("truncated gzip must fail");
            assert!(e.to_string().contains("cut.csv.gz"), "{e}");
        }
    }

    #[test]
    fn write_then_read_round_trips() {
        let mut recs = Vec::new();
        for i in 0..50 {
            let t = i as f64 * 0.01;
            let fresh = i % 3 == 0;
            recs.push(Record {
                sample: ImuSample {
                    t,
                    gyro: Vector3::new(0.1 * t, -0.2, 1.0 / 3.0),
                    accel: Vector3::new(0.0, 0.01, 9.81),
                    mag: fresh.then(|| Vector3::new(20.0 + t, 1.0 / 7.0, -40.0 - t * t)),
                },
                truth: (i % 5 != 0).then(|| UnitQuaternion::from_euler_angles(0.1, 0.2 * t, -0.3)),
                moving: Some(i % 2 == 0),
                line: 0,
            });
        }
        let mut w = RecordingWriter::broad(Vec::new()).unwrap();
        for r in &recs {
            w.write(r).unwrap();
        }
        let bytes = w.finish().unwrap();
        let back: Vec<Record<f64>> = read_recording_from(&bytes[..], None).unwrap();
        assert_eq!(back.len(), recs.len());
        for (a, b) in recs.iter().zip(&back) {
            assert_eq!(a.sample.t, b.sample.t);
            assert_eq!(a.sample.gyro, b.sample.gyro);
            assert_eq!(a.sample.accel, b.sample.accel);
            assert_eq!(a.sample.mag, b.sample.mag);
            assert_eq!(a.moving, b.moving);
            match (a.truth, b.truth) {
                (None, None) => {}
                (Some(x), Some(y)) => assert!(x.angle_to(&y) < 1e-12),
                _ => panic!("truth presence differs"),
            }
        }
    }
}
