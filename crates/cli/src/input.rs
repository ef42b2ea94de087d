//! The inputs of `run` and `calibrate`: a recording CSV (gzipped or not) or an AH100B
//! capture, read one sample at a time, with what there is to say about the input once it is
//! read (rows skipped, columns ignored, bytes discarded). A live serial port is `live.rs`.

use std::path::{Path, PathBuf};

use triaid_eval::{evaluate, EvalError};
use triaid_measurement::ImuSample;
use triaid_sensors::protocol::FrameToSample;
use triaid_sensors::recording::{ReaderOptions, RecordingReader};

use crate::commands::Result;
use crate::Format;

pub(crate) fn infer_format(path: &Path) -> Format {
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

/// The input of `run`: samples one at a time (errors name file and line), and after the
/// last one what there is to say about the input, or an error when it held no sample.
pub enum Input {
    Csv {
        reader: Box<RecordingReader<Box<dyn std::io::BufRead>, f64>>,
        path: PathBuf,
        magnetometer: bool,
    },
    Capture {
        frames: triaid_sensors::FrameReader<std::fs::File>,
        conv: triaid_sensors::protocol::FrameToSample,
        path: PathBuf,
        /// The decoder's rejected bytes already counted as lost frames, and those frames.
        rejected_seen: u64,
        lost: u64,
    },
}

impl Input {
    pub fn next(&mut self) -> Option<Result<ImuSample<f64>>> {
        match self {
            Input::Csv { reader, path, .. } => reader.next().map(|r| {
                r.map(|r| r.sample)
                    .map_err(|e| evaluate::recording_error(path, e))
            }),
            Input::Capture {
                frames,
                conv,
                path,
                rejected_seen,
                lost,
            } => frames.next().map(|f| {
                // The frames lost in the bytes rejected before this one (a bad CRC) keep
                // their time: the module sent them at its rate.
                let rejected = frames.stats().rejected_bytes;
                let missed = FrameToSample::frames_in_run(rejected - *rejected_seen);
                conv.skip(missed);
                *lost += missed;
                *rejected_seen = rejected;
                f.map(|f| conv.convert::<f64>(&f))
                    .map_err(|source| EvalError::Io {
                        path: path.clone(),
                        source,
                    })
            }),
        }
    }

    /// After the last sample: a note on the input (rows skipped, columns ignored, bytes
    /// discarded), or an error when no sample was read.
    pub fn finish(&self, samples: u64) -> Result<Option<String>> {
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
            Input::Capture {
                frames, path, lost, ..
            } => {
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
                         bad header), taken as {} lost frame{} (the frames after them keep \
                         their times)",
                        path.display(),
                        st.frames,
                        st.rejected_bytes,
                        st.rejected_runs,
                        st.bad_crc,
                        st.bad_header,
                        lost,
                        if *lost == 1 { "" } else { "s" }
                    )
                }))
            }
        }
    }
}

pub fn open_input(path: &Path, format: Option<Format>, reader: &ReaderOptions) -> Result<Input> {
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
                conv: FrameToSample::new(100.0),
                path: path.to_path_buf(),
                rejected_seen: 0,
                lost: 0,
            })
        }
    }
}
