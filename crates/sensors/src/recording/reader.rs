//! The streaming reader ([`RecordingReader`]): the header first (checked for text, its
//! delimiter found, its columns resolved: see [`Columns`]), then the rows (`row.rs`, split by
//! the `csv` crate), with one row of lookahead for the freshness decision (`freshness.rs`);
//! bad rows skipped and counted, or the first one an error in strict mode; and the functions
//! that open or read whole recordings, gzip or not.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use triaid_measurement::Real;

use super::columns::{ColumnMap, Columns, ResolveError};
use super::row::{to_record, Row, RowParser};
use super::{
    convert_record, BadRowReason, Layout, Location, MagFreshness, ReadSummary, Record,
    RecordingError, SensorAxes, Units,
};

/// Options of [`RecordingReader`]. The default reads the recording format of [`crate::recording`]
/// (columns by name, SI units and µT) and skips bad rows, counting them.
///
/// Build one with the fields you need and `..Default::default()`.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReaderOptions {
    /// Magnetometer freshness rule. Default [`MagFreshness::ChangedNotInterpolated`].
    pub mag_freshness: MagFreshness,
    /// Columns given by name, for fields the aliases do not find (default: none, every field
    /// by its aliases). Read with the header: changing it afterwards has no effect.
    pub columns: ColumnMap,
    /// Units of the columns (default: s, rad/s, m/s², µT); values are converted to those.
    pub units: Units,
    /// Axes of each sensor as the body's (default: the body's); each sample is turned into
    /// the body frame after its units are converted and its magnetometer freshness decided.
    pub axes: SensorAxes,
    /// Stop at the first bad row with its error (file, line, column, field) instead of
    /// skipping it and counting it in [`RecordingReader::summary`]. Default `false`.
    pub strict: bool,
}

/// Streaming reader of a recording, an iterator of `Result<Record<T>, RecordingError>`.
///
/// The header is read first: a UTF-8 byte-order mark is dropped, blank lines and lines
/// starting with `#` before it are skipped (after it, a `#` line is a bad row), the delimiter is `,` (or, when the header has none, a tab or `;`),
/// fields may be quoted (a data row is one line: a quote does not join lines, and a pair of
/// quotes around a cell is taken off), and the columns are found by name (see [`Columns`]). An input that
/// is not a recording (empty, binary, no time, gyro or accelerometer column) yields one
/// [`RecordingError::Header`]; inconsistent columns one [`RecordingError::Columns`].
///
/// Rows end in LF or CRLF; blank lines are passed over. A bad row (wrong field count, a field
/// that is not a number, a blank or `nan` time or accelerometer value, one or two blank or
/// `nan` gyro values, an infinite value, a time not after the previous row's, a bad truth or
/// movement flag) is skipped and counted by its [`BadRowReason`] in [`Self::summary`]; with
/// [`ReaderOptions::strict`] it is yielded as an error naming its line and field and the
/// iteration ends. Blank or `nan` magnetometer cells are not an error: the row has no fresh
/// value (`mag = None`); nor are three blank or `nan` gyro cells: the gyro delivered no value
/// (`gyro = None`, counted in [`ReadSummary::gyro_missing`]). The
/// freshness lookahead restarts after a skipped row. An I/O error ends the iteration.
pub struct RecordingReader<R, T: Real = f64> {
    /// The input before the header is read.
    input: Option<R>,
    /// The rows after it.
    rows: Option<csv::Reader<R>>,
    record: csv::StringRecord,
    _t: std::marker::PhantomData<T>,
    path: Option<PathBuf>,
    options: ReaderOptions,
    columns: Option<Columns>,
    parser: Option<RowParser>,
    /// Lines before the first data row (comments and the header).
    header_lines: u64,
    /// Time of the last row accepted, s.
    last_t: Option<f64>,
    /// The previous row's magnetometer (for "changed" and the midpoint test).
    prev_mag: Option<[f64; 3]>,
    /// Finest resolution written so far in each magnetometer column, µT (trailing zeros are
    /// often dropped, so one field's text can understate the precision).
    mag_res: [f64; 3],
    /// The row waiting for its successor (lookahead).
    pending: Option<Row>,
    /// An error met while looking ahead, to report after the pending row.
    queued_error: Option<RecordingError>,
    summary: ReadSummary,
    units_check: UnitsCheck,
    done: bool,
}

/// Plausibility of the values' units, from the first rows: the accelerometer's mean norm
/// (about 9.8 m/s² whatever the motion), the magnetometer's (25-65 µT on Earth), the spacing
/// of the rows.
#[derive(Debug, Default)]
struct UnitsCheck {
    rows: u32,
    accel_sum: f64,
    mags: u32,
    mag_sum: f64,
    last_t: Option<f64>,
    dts: Vec<f64>,
    done: bool,
}

impl UnitsCheck {
    /// Rows looked at.
    const ROWS: u32 = 1000;

    fn add(&mut self, row: &Row) {
        if self.rows >= Self::ROWS {
            return;
        }
        self.rows += 1;
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.accel_sum += norm(&row.accel);
        if let Some(m) = &row.mag {
            self.mags += 1;
            self.mag_sum += norm(m);
        }
        if let Some(t) = self.last_t {
            self.dts.push(row.t - t);
        }
        self.last_t = Some(row.t);
    }

    /// The notes, once.
    fn notes(&mut self) -> Vec<String> {
        if std::mem::replace(&mut self.done, true) || self.rows == 0 {
            return Vec::new();
        }
        let mut notes = Vec::new();
        let n = self.rows;
        let accel = self.accel_sum / f64::from(n);
        let hint = if accel < 2.5 {
            Some("in g? (declare accel=g)")
        } else if accel > 100.0 {
            Some("in milli-g? (declare accel=mg)")
        } else {
            None
        };
        if let Some(hint) = hint {
            notes.push(format!(
                "the accelerometer norm is {accel:.3} m/s² on average over the first {n} rows, \
                 not about 9.8: {hint}"
            ));
        }
        if self.mags > 0 {
            let mag = self.mag_sum / f64::from(self.mags);
            let hint = if mag < 2.0 {
                Some("in gauss? (declare mag=gauss)")
            } else if mag > 5000.0 {
                Some("in nT? (declare mag=nT)")
            } else {
                None
            };
            if let Some(hint) = hint {
                notes.push(format!(
                    "the magnetometer norm is {mag:.4} µT on average over the first {n} rows \
                     (the Earth's field is 25-65 µT): {hint}"
                ));
            }
        }
        if !self.dts.is_empty() {
            self.dts.sort_by(f64::total_cmp);
            let dt = self.dts[self.dts.len() / 2];
            if dt > 0.5 {
                notes.push(format!(
                    "rows are {dt} s apart (median over the first {n} rows): is the time in ms, \
                     us or ns? (declare time=ms)"
                ));
            }
        }
        notes
    }
}

/// What the next data row turned out to be.
enum Next {
    Row(Row),
    /// A bad row, skipped and counted.
    Skipped,
    End,
    Fatal(RecordingError),
}

/// Longest header line read, bytes.
const MAX_HEADER: usize = 1 << 16;

impl<R: BufRead, T: Real> RecordingReader<R, T> {
    /// A reader over `input`, with default options; `path` is used in error messages only.
    /// The header is read on the first call to `next` (or to [`Self::columns`],
    /// [`Self::layout`]).
    pub fn new(input: R, path: Option<PathBuf>) -> Self {
        Self::with_options(input, path, ReaderOptions::default())
    }

    /// A reader with the given options.
    pub fn with_options(input: R, path: Option<PathBuf>, options: ReaderOptions) -> Self {
        Self {
            input: Some(input),
            rows: None,
            record: csv::StringRecord::new(),
            _t: std::marker::PhantomData,
            path,
            options,
            columns: None,
            parser: None,
            header_lines: 0,
            last_t: None,
            prev_mag: None,
            mag_res: [f64::INFINITY; 3],
            pending: None,
            queued_error: None,
            summary: ReadSummary::default(),
            units_check: UnitsCheck::default(),
            done: false,
        }
    }

    /// Changes the options (takes effect from the next row; the column map only before the
    /// header is read).
    pub fn set_options(&mut self, options: ReaderOptions) {
        if let Some(c) = &self.columns {
            self.parser = Some(RowParser::new(c, options.units));
        }
        self.options = options;
    }

    /// The options.
    pub fn options(&self) -> &ReaderOptions {
        &self.options
    }

    /// The columns found in the header, reading it if not yet done.
    pub fn columns(&mut self) -> Result<&Columns, RecordingError> {
        self.read_header()?;
        Ok(self.columns.as_ref().expect("read_header sets the columns"))
    }

    /// The optional columns (truth, `moving`), reading the header if not yet done. A 6-axis
    /// file is told by [`Columns::has_mag`].
    pub fn layout(&mut self) -> Result<Layout, RecordingError> {
        let c = self.columns()?;
        Ok(Layout {
            truth: c.has_truth(),
            moving: c.has_moving(),
        })
    }

    /// What was skipped and ignored so far (complete once the iteration has ended).
    pub fn summary(&self) -> &ReadSummary {
        &self.summary
    }

    fn location(path: &Option<PathBuf>, line: u64, column: Option<usize>) -> Location {
        Location {
            path: path.clone(),
            line,
            column,
        }
    }

    fn header_error(&self, line: u64, reason: String) -> RecordingError {
        RecordingError::Header {
            location: Self::location(&self.path, line, None),
            reason,
        }
    }

    /// Reads one line of at most [`MAX_HEADER`] bytes (with its terminator); `None` at the
    /// end of the input.
    fn read_bounded_line(input: &mut R, line: &mut Vec<u8>) -> io::Result<Option<bool>> {
        line.clear();
        loop {
            let buf = match input.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if buf.is_empty() {
                return Ok((!line.is_empty()).then_some(true));
            }
            let room = MAX_HEADER + 1 - line.len();
            match buf.iter().take(room).position(|&b| b == b'\n') {
                Some(i) => {
                    line.extend_from_slice(&buf[..=i]);
                    input.consume(i + 1);
                    return Ok(Some(true));
                }
                None => {
                    let n = buf.len().min(room);
                    line.extend_from_slice(&buf[..n]);
                    input.consume(n);
                    if line.len() > MAX_HEADER {
                        return Ok(Some(false));
                    }
                }
            }
        }
    }

    fn read_header(&mut self) -> Result<(), RecordingError> {
        if self.columns.is_some() {
            return Ok(());
        }
        let Some(mut input) = self.input.take() else {
            return Err(self.header_error(
                1,
                "the header could not be read (see the first error)".into(),
            ));
        };
        let mut line = Vec::with_capacity(256);
        let mut line_no = 0u64;
        loop {
            line_no += 1;
            let got = Self::read_bounded_line(&mut input, &mut line).map_err(|source| {
                RecordingError::Io {
                    location: Self::location(&self.path, line_no, None),
                    source,
                }
            })?;
            match got {
                None if line_no == 1 => {
                    return Err(self.header_error(0, "the input is empty".into()))
                }
                None => {
                    return Err(self.header_error(
                        line_no - 1,
                        "not a recording: no header line, only blank or `#` comment lines".into(),
                    ))
                }
                Some(false) => {
                    return Err(self.header_error(
                        line_no,
                        format!(
                            "not a recording: no line break in the first {} KiB",
                            MAX_HEADER >> 10
                        ),
                    ))
                }
                Some(true) => {}
            }
            if line_no == 1 && line.starts_with(b"\xEF\xBB\xBF") {
                line.drain(..3);
            }
            let text = line.trim_ascii();
            if let Some(at) = text
                .iter()
                .position(|&b| b < 0x20 && b != b'\t' || b == 0x7f)
            {
                if text[at] == b'\r' {
                    return Err(self.header_error(
                        line_no,
                        "lines end in a bare CR (classic Mac OS): convert them to LF or CRLF"
                            .into(),
                    ));
                }
                return Err(self.header_error(
                    line_no,
                    format!(
                        "not a recording: binary data, not a text table (byte 0x{:02x} at offset {at})",
                        text[at]
                    ),
                ));
            }
            if std::str::from_utf8(text).is_err() {
                return Err(self.header_error(
                    line_no,
                    "not a recording: binary data, not a text table (not UTF-8)".into(),
                ));
            }
            if text.is_empty() || text.starts_with(b"#") {
                continue;
            }
            break;
        }
        let text = line.trim_ascii();
        let count = |c: u8| text.iter().filter(|&&b| b == c).count();
        let delimiter = if count(b',') > 0 {
            b','
        } else if count(b'\t') > 0 {
            b'\t'
        } else if count(b';') > 0 {
            b';'
        } else {
            b','
        };
        let mut header = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .delimiter(delimiter)
            .from_reader(text);
        let mut names = csv::StringRecord::new();
        // In-memory UTF-8 text (checked above): reading cannot fail.
        let _ = header.read_record(&mut names);
        let names: Vec<String> = names.iter().map(|n| n.trim().to_string()).collect();
        let columns = Columns::resolve(names, &self.options.columns).map_err(|e| match e {
            ResolveError::NotARecording(reason) => self.header_error(line_no, reason),
            ResolveError::Inconsistent(reason) => RecordingError::Columns {
                location: Self::location(&self.path, line_no, None),
                reason,
            },
        })?;
        self.summary.ignored_columns = columns.ignored().map(str::to_string).collect();
        // What the user declared is said back with what was read.
        if !self.options.units.is_si() {
            self.summary
                .notes
                .push(format!("read as {}", self.options.units));
        }
        if !self.options.axes.is_identity() {
            self.summary
                .notes
                .push(format!("axes {}", self.options.axes));
        }
        self.parser = Some(RowParser::new(&columns, self.options.units));
        self.columns = Some(columns);
        self.header_lines = line_no;
        self.rows = Some(
            csv::ReaderBuilder::new()
                .has_headers(false)
                .flexible(true)
                .delimiter(delimiter)
                // Rows end at LF only: a CR before it stays in the last field and is trimmed
                // with the spaces (the csv crate's CRLF handling reports the line of the
                // previous row for every row after the first).
                .terminator(csv::Terminator::Any(b'\n'))
                // One data row per line: a quote is part of its cell (`unquoted` takes a pair
                // off), so that a stray one cannot join every line after it into one field.
                .quoting(false)
                .buffer_capacity(1 << 16)
                .from_reader(input),
        );
        Ok(())
    }

    /// Reads and parses the next data row.
    fn next_row(&mut self) -> Next {
        if let Err(e) = self.read_header() {
            return Next::Fatal(e);
        }
        let (Some(rows), Some(parser)) = (self.rows.as_mut(), self.parser.as_ref()) else {
            return Next::End;
        };
        loop {
            match rows.read_record(&mut self.record) {
                Ok(true) => {}
                Ok(false) => {
                    let notes = self.units_check.notes();
                    self.summary.notes.extend(notes);
                    return Next::End;
                }
                Err(e) if matches!(e.kind(), csv::ErrorKind::Utf8 { .. }) => {
                    // Not text: a bad row (the reader goes on after it).
                    let line = e.position().map_or(0, |p| p.line() + self.header_lines);
                    let err = RecordingError::Value {
                        location: Self::location(&self.path, line, None),
                        name: "row",
                        reason: "not UTF-8 text",
                    };
                    if self.options.strict {
                        return Next::Fatal(err);
                    }
                    self.summary.skip(BadRowReason::NotANumber, line);
                    return Next::Skipped;
                }
                Err(e) => {
                    let line = e.position().map_or(0, |p| p.line() + self.header_lines);
                    let source = match e.into_kind() {
                        csv::ErrorKind::Io(source) => source,
                        other => io::Error::other(format!("{other:?}")),
                    };
                    return Next::Fatal(RecordingError::Io {
                        location: Self::location(&self.path, line, None),
                        source,
                    });
                }
            }
            // Blank lines (spaces only) are passed over.
            if self.record.len() == 1 && self.record[0].trim_ascii().is_empty() {
                continue;
            }
            let line = self
                .record
                .position()
                .map_or(0, |p| p.line() + self.header_lines);
            let path = &self.path;
            return match parser.parse(&self.record, line, self.last_t, |column| {
                Self::location(path, line, column)
            }) {
                Ok(row) => {
                    self.last_t = Some(row.t);
                    self.units_check.add(&row);
                    if row.mag.is_some() {
                        for k in 0..3 {
                            self.mag_res[k] = self.mag_res[k].min(row.mag_res[k]);
                        }
                    }
                    Next::Row(row)
                }
                Err((_, e)) if self.options.strict => Next::Fatal(e),
                Err((reason, _)) => {
                    self.summary.skip(reason, line);
                    Next::Skipped
                }
            };
        }
    }

    /// Turns `row` into a record, given the row after it (for the midpoint test).
    fn finish(&mut self, row: Row, next: Option<&Row>) -> Record<f64> {
        let rule = self.options.mag_freshness;
        let fresh = rule.is_fresh(self.prev_mag, &row, next, &self.mag_res);
        self.prev_mag = row.mag;
        self.summary.records += 1;
        if row.gyro.is_none() {
            self.summary.gyro_missing_at(row.line);
        }
        let mut record = to_record(&row, fresh);
        if !self.options.axes.is_identity() {
            record.sample = self.options.axes.apply(&record.sample);
        }
        record
    }

    fn next_f64(&mut self) -> Option<Result<Record<f64>, RecordingError>> {
        if let Some(e) = self.queued_error.take() {
            self.done = true;
            return Some(Err(e));
        }
        if self.done {
            return None;
        }
        let lookahead = self.options.mag_freshness == MagFreshness::ChangedNotInterpolated;
        loop {
            match self.pending.take() {
                None => match self.next_row() {
                    Next::Row(row) if lookahead => self.pending = Some(row),
                    Next::Row(row) => return Some(Ok(self.finish(row, None))),
                    Next::Skipped => self.prev_mag = None,
                    Next::End => {
                        self.done = true;
                        return None;
                    }
                    Next::Fatal(e) => {
                        self.done = true;
                        return Some(Err(e));
                    }
                },
                Some(row) => {
                    return match self.next_row() {
                        Next::Row(next) => {
                            let rec = self.finish(row, Some(&next));
                            self.pending = Some(next);
                            Some(Ok(rec))
                        }
                        Next::Skipped => {
                            let rec = self.finish(row, None);
                            self.prev_mag = None;
                            Some(Ok(rec))
                        }
                        Next::End => {
                            self.done = true;
                            Some(Ok(self.finish(row, None)))
                        }
                        Next::Fatal(e) => {
                            let rec = self.finish(row, None);
                            self.queued_error = Some(e);
                            Some(Ok(rec))
                        }
                    }
                }
            }
        }
    }
}

impl<R: BufRead, T: Real> Iterator for RecordingReader<R, T> {
    type Item = Result<Record<T>, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_f64().map(|r| r.map(|r| convert_record(&r)))
    }
}

/// A whole recording read into memory: its records, its columns and what the reader skipped
/// and ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording<T: Real = f64> {
    /// The records, in file order.
    pub records: Vec<Record<T>>,
    /// The columns found in the header.
    pub columns: Columns,
    /// Rows skipped (by reason) and columns ignored.
    pub summary: ReadSummary,
}

impl<R: BufRead, T: Real> RecordingReader<R, T> {
    /// Reads the rest of the input into a [`Recording`] (the first error ends it: an I/O
    /// error, a bad header, or in strict mode a bad row).
    pub fn read_all(mut self) -> Result<Recording<T>, RecordingError> {
        self.read_header()?;
        let records = self.by_ref().collect::<Result<Vec<_>, _>>()?;
        Ok(Recording {
            records,
            columns: self.columns.take().expect("the header was read"),
            summary: std::mem::take(&mut self.summary),
        })
    }
}

fn is_gzip(magic: &[u8]) -> bool {
    magic.len() >= 2 && magic[0] == 0x1f && magic[1] == 0x8b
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
    let input: Box<dyn BufRead> = if is_gzip(magic) {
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

/// Reads a whole recording into memory (default options: bad rows are skipped; use
/// [`read_recording_with`] to see how many).
pub fn read_recording<T: Real>(path: &Path) -> Result<Vec<Record<T>>, RecordingError> {
    open_recording::<T>(path)?.collect()
}

/// Reads a whole recording with options into a [`Recording`] (records, columns, and what was
/// skipped and ignored).
///
/// ```
/// use triaid_sensors::recording::{read_recording_with, ColumnMap, Field, ReaderOptions};
/// # let dir = std::env::temp_dir().join(format!("triaid-doc-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir)?;
/// # let path = dir.join("my_imu.csv");
/// # std::fs::write(&path, "Zeit,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n\
/// #     0,1,0,0,0,0,1,0.2,0,-0.4\n10,1,0,0,0,0,1,,,\n20,1,nan,0,0,0,1,,,\n\
/// #     30,1,0,0,0,0,1,0.21,0,-0.4\n40,,,,0,0,1,0.21,0,-0.4\n")?;
/// let options = ReaderOptions {
///     units: "time=ms,gyro=deg/s,accel=g,mag=gauss".parse()?,
///     columns: ColumnMap::new().with(Field::T, "Zeit"),
///     ..Default::default()
/// };
/// let rec = read_recording_with::<f64>(&path, options)?;
/// assert_eq!(
///     rec.summary.line().unwrap(),
///     "skipped 1 of 5 rows (gyro-partly-missing 1 from line 4); \
///      1 row without a gyro value (from line 6); \
///      read as time=ms,gyro=deg/s,accel=g,mag=gauss"
/// );
/// assert_eq!(rec.records.len(), 4);
/// assert_eq!(rec.records[3].sample.gyro, None); // blank cells: no gyro value
/// assert!(rec.columns.has_mag());
/// assert_eq!(rec.records[1].sample.mag, None); // blank cells: not fresh
/// assert_eq!(rec.records[2].sample.t, 0.03); // ms
/// assert_eq!(rec.records[0].sample.accel.z, 9.80665); // g
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_recording_with<T: Real>(
    path: &Path,
    options: ReaderOptions,
) -> Result<Recording<T>, RecordingError> {
    open_recording_with::<T>(path, options)?.read_all()
}

/// Reads a recording from any byte source (gzip detected from the magic bytes), default
/// options; `name` is used in error messages.
pub fn read_recording_from<T: Real, R: Read>(
    input: R,
    name: Option<&Path>,
) -> Result<Vec<Record<T>>, RecordingError> {
    Ok(read_recording_from_with(input, name, ReaderOptions::default())?.records)
}

/// [`read_recording_from`] with options, into a [`Recording`].
pub fn read_recording_from_with<T: Real, R: Read>(
    input: R,
    name: Option<&Path>,
    options: ReaderOptions,
) -> Result<Recording<T>, RecordingError> {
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
    let input: Box<dyn BufRead + '_> = if is_gzip(magic) {
        Box::new(BufReader::new(flate2::bufread::MultiGzDecoder::new(input)))
    } else {
        Box::new(input)
    };
    RecordingReader::<_, T>::with_options(input, name.map(Path::to_path_buf), options).read_all()
}

#[cfg(test)]
#[path = "reader_tests.rs"]
mod tests;
