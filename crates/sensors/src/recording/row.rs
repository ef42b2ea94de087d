//! Row parsing: one data line of a recording, split and checked against its [`Layout`], into a
//! [`Row`] (values as `f64`, before the freshness decision), and a row into a [`Record`].

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

use super::freshness::text_resolution;
use super::{Layout, Location, Record, RecordingError};

/// One parsed row before the freshness decision.
#[derive(Debug, Clone, Copy)]
pub(super) struct Row {
    pub(super) t: f64,
    pub(super) gyro: [f64; 3],
    pub(super) accel: [f64; 3],
    pub(super) mag: [f64; 3],
    /// Rounding resolution of each mag field as written (one unit of its last decimal).
    pub(super) mag_res: [f64; 3],
    pub(super) truth: Option<[f64; 4]>,
    pub(super) moving: Option<bool>,
    pub(super) line: u64,
}

/// Parses one data line (`text`, without its line ending) of a file with the given layout;
/// `line` is its line number, `location` gives the location of an error in a column.
pub(super) fn parse_row(
    text: &str,
    layout: Layout,
    line: u64,
    location: impl Fn(Option<usize>) -> Location,
) -> Result<Row, RecordingError> {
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
            location: location(None),
            expected,
            found,
        });
    }
    let num = |i: usize| -> Result<f64, RecordingError> {
        let s = fields[i].trim();
        s.parse::<f64>().map_err(|_| RecordingError::Number {
            location: location(Some(i + 1)),
            name: layout.column_name(i),
            text: s.chars().take(40).collect(),
        })
    };
    let finite = |i: usize, x: f64| -> Result<f64, RecordingError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(RecordingError::Value {
                location: location(Some(i + 1)),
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
                    location: location(Some(11 + k)),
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
                        location: location(Some(11)),
                        name: "qw",
                        reason: "truth quaternion has zero length",
                    });
                }
                Some(q)
            }
            _ => {
                let first = q.iter().position(|x| x.is_nan()).unwrap_or(0);
                return Err(RecordingError::Value {
                    location: location(Some(11 + first)),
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
                    location: location(Some(i + 1)),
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
        line,
    })
}

fn v3<T: Real>(a: [f64; 3]) -> Vector3<T> {
    Vector3::new(T::lit(a[0]), T::lit(a[1]), T::lit(a[2]))
}

pub(super) fn to_record(row: &Row, fresh: bool) -> Record<f64> {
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
