//! The streaming reader ([`RecordingReader`]): lines in, the header first (see [`Layout`]),
//! then the rows (`row.rs`), with one row of lookahead for the freshness decision
//! (`freshness.rs`); and the functions that open or read whole recordings, gzip or not.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use triaid_measurement::Real;

use super::row::{parse_row, to_record, Row};
use super::{convert_record, Layout, Location, MagFreshness, Record, RecordingError};

/// Options of [`RecordingReader`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ReaderOptions {
    /// Magnetometer freshness rule. Default [`MagFreshness::ChangedNotInterpolated`].
    pub mag_freshness: MagFreshness,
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
        parse_row(text, layout, self.line_no, |column| self.location(column))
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
        let rule = self.options.mag_freshness;
        let fresh = rule.is_fresh(self.prev_mag, &row, next, &self.mag_res);
        self.prev_mag = Some(row.mag);
        to_record(&row, fresh)
    }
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

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    fn read_str(s: &str) -> Vec<Result<Record<f64>, RecordingError>> {
        RecordingReader::<_, f64>::new(s.as_bytes(), None).collect()
    }

    const HEAD: &str = "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving\n";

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
}
