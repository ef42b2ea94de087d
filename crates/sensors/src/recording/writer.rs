//! The writer ([`RecordingWriter`]) and [`create_recording`], gzip when the name ends in `.gz`.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use triaid_measurement::Real;

use super::{Layout, Location, Record, RecordingError};

/// Writer of recording files, in the layout of the BROAD files.
///
/// Numbers are written with Rust's shortest round-trip formatting (so reading back gives the
/// same `f64`, and `f32` values round-trip through `f64` exactly). The magnetometer is written
/// on every row: where a record's `mag` is `None`, the last fresh value is repeated (a held
/// value, as a sensor would deliver it), or zeros before the first one. A record without a gyro
/// value (`gyro` `None`) has blank gyro cells, which the reader reads back as `None`.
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
        match &s.gyro {
            Some(w) => {
                for x in w.iter() {
                    let _ = write!(line, ",{}", x.to_f64());
                }
            }
            None => line.push_str(",,,"),
        }
        for x in s.accel.iter() {
            let _ = write!(line, ",{}", x.to_f64());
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
    use nalgebra::{UnitQuaternion, Vector3};
    use triaid_measurement::ImuSample;

    use super::*;
    use crate::recording::read_recording_from;

    #[test]
    fn write_then_read_round_trips() {
        let mut recs = Vec::new();
        for i in 0..50 {
            let t = i as f64 * 0.01;
            let fresh = i % 3 == 0;
            // A run of rows without a gyro value, and one alone.
            let gyro = !(10..14).contains(&i) && i != 30;
            recs.push(Record {
                sample: ImuSample {
                    t,
                    gyro: gyro.then(|| Vector3::new(0.1 * t, -0.2, 1.0 / 3.0)),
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
        let text = String::from_utf8(bytes.clone()).unwrap();
        // Line 12 is record 10 (the header is line 1).
        assert!(
            text.lines().nth(11).unwrap().starts_with("0.1,,,,"),
            "{text}"
        );
        let mut reader = crate::recording::RecordingReader::<_, f64>::new(&bytes[..], None);
        let back: Vec<Record<f64>> = reader.by_ref().collect::<Result<_, _>>().unwrap();
        assert_eq!(reader.summary().gyro_missing, 5);
        assert_eq!(reader.summary().gyro_missing_from, Some(12));
        assert_eq!(reader.summary().skipped_rows(), 0);
        let again: Vec<Record<f64>> = read_recording_from(&bytes[..], None).unwrap();
        assert_eq!(back, again);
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
