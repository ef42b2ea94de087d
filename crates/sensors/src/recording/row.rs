//! Row parsing: one data row's fields, checked against the file's [`Columns`] and converted
//! from its [`Units`], into a [`Row`] (values as `f64` in s, rad/s, m/s², µT, before the
//! freshness decision), and a row into a [`Record`].

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

use super::columns::{Columns, Field, FIELDS};
use super::freshness::text_resolution;
use super::units::TimeUnit;
use super::{BadRowReason, Location, Record, RecordingError, Units};

/// One parsed row before the freshness decision.
#[derive(Debug, Clone, Copy)]
pub(super) struct Row {
    pub(super) t: f64,
    /// `None` for a row whose three gyro cells are blank or `nan` (no gyro value).
    pub(super) gyro: Option<[f64; 3]>,
    pub(super) accel: [f64; 3],
    /// `None` for a 6-axis file or a row whose magnetometer cells are blank or `nan`.
    pub(super) mag: Option<[f64; 3]>,
    /// Rounding resolution of each mag field as written (one unit of its last decimal), µT.
    pub(super) mag_res: [f64; 3],
    pub(super) truth: Option<[f64; 4]>,
    pub(super) moving: Option<bool>,
    pub(super) line: u64,
}

/// A bad row: why (for the counts) and the error naming its line and field (for strict mode).
pub(super) type BadRow = (BadRowReason, RecordingError);

/// The fields of one data row.
pub(super) trait Fields {
    /// Number of fields.
    fn count(&self) -> usize;
    /// Field `i` (0-based), as written (not trimmed).
    fn field(&self, i: usize) -> &str;
}

impl Fields for csv::StringRecord {
    #[inline]
    fn count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn field(&self, i: usize) -> &str {
        self.get(i).unwrap_or("")
    }
}

/// One field's value: a number, or missing (blank, `nan`, `na`, `null`, `none`).
enum Cell {
    Value(f64),
    Missing,
}

#[inline]
/// A cell's text without its surrounding spaces and one pair of double quotes around it.
/// (Data rows are read with the csv crate's quoting off, so that a stray quote cannot join
/// the lines after it into one field: a recording has one data row per line.)
fn unquoted(text: &str) -> &str {
    let s = text.trim_ascii();
    s.strip_prefix('"')
        .and_then(|x| x.strip_suffix('"'))
        .map_or(s, str::trim_ascii)
}

fn cell(text: &str) -> Option<Cell> {
    let s = unquoted(text);
    if s.is_empty() {
        return Some(Cell::Missing);
    }
    match s.parse::<f64>() {
        Ok(x) if x.is_nan() => Some(Cell::Missing),
        Ok(x) => Some(Cell::Value(x)),
        Err(_) => ["na", "null", "none"]
            .iter()
            .any(|m| s.eq_ignore_ascii_case(m))
            .then_some(Cell::Missing),
    }
}

/// Parses the data rows of one file: where each field is and how to convert it.
#[derive(Debug, Clone)]
pub(super) struct RowParser {
    count: usize,
    index: [Option<usize>; FIELDS],
    time: TimeUnit,
    units: Units,
}

impl RowParser {
    pub(super) fn new(columns: &Columns, units: Units) -> Self {
        let mut index = [None; FIELDS];
        for f in Field::ALL {
            index[f as usize] = columns.index(f);
        }
        Self {
            count: columns.count(),
            index,
            time: units
                .time
                .or(columns.time_unit_from_name())
                .unwrap_or_default(),
            units,
        }
    }

    /// Parses one data row; `line` is its line number, `last_t` the time of the last row
    /// accepted (s), `location` gives the location of an error in a column (1-based).
    pub(super) fn parse(
        &self,
        fields: &impl Fields,
        line: u64,
        last_t: Option<f64>,
        location: impl Fn(Option<usize>) -> Location,
    ) -> Result<Row, BadRow> {
        let found = fields.count();
        if found != self.count {
            return Err((
                BadRowReason::FieldCount,
                RecordingError::ColumnCount {
                    location: location(None),
                    expected: self.count,
                    found,
                },
            ));
        }
        // Column of a field (present by construction where it is asked for).
        let col = |f: Field| self.index[f as usize].unwrap_or(0);
        let value = |f: Field, reason: BadRowReason, why: &'static str| {
            (
                reason,
                RecordingError::Value {
                    location: location(Some(col(f) + 1)),
                    name: f.name(),
                    reason: why,
                },
            )
        };
        let read = |f: Field| -> Result<Cell, BadRow> {
            let text = fields.field(col(f));
            cell(text).ok_or_else(|| {
                let text = unquoted(text);
                (
                    BadRowReason::NotANumber,
                    RecordingError::Number {
                        location: location(Some(col(f) + 1)),
                        name: f.name(),
                        text: text.chars().take(40).collect(),
                    },
                )
            })
        };
        // A value that must be there and finite.
        let required = |f: Field, missing: BadRowReason| -> Result<f64, BadRow> {
            match read(f)? {
                Cell::Value(x) if x.is_finite() => Ok(x),
                Cell::Value(_) => Err(value(f, BadRowReason::NonFinite, "must be finite")),
                Cell::Missing => Err(value(f, missing, "missing (blank or nan)")),
            }
        };

        let t = self
            .time
            .to_seconds(required(Field::T, BadRowReason::TimeMissing)?);
        // All three gyro cells blank or `nan`: no gyro value at this row; one or two: a bad row.
        let mut gyro = [0.0; 3];
        let mut gyro_missing = [false; 3];
        let gyro_fields = [Field::Gx, Field::Gy, Field::Gz];
        for (k, f) in gyro_fields.into_iter().enumerate() {
            match read(f)? {
                Cell::Value(x) if x.is_finite() => gyro[k] = self.units.gyro.to_rad_per_second(x),
                Cell::Value(_) => return Err(value(f, BadRowReason::NonFinite, "must be finite")),
                Cell::Missing => gyro_missing[k] = true,
            }
        }
        let gyro = match gyro_missing {
            [false, false, false] => Some(gyro),
            [true, true, true] => None,
            _ => {
                let k = gyro_missing.iter().position(|&m| m).unwrap_or(0);
                return Err(value(
                    gyro_fields[k],
                    BadRowReason::GyroPartlyMissing,
                    "missing (blank or nan) while other gyro axes have values",
                ));
            }
        };
        let mut accel = [0.0; 3];
        for (k, f) in [Field::Ax, Field::Ay, Field::Az].into_iter().enumerate() {
            accel[k] = self
                .units
                .accel
                .to_metre_per_second_squared(required(f, BadRowReason::AccelMissing)?);
        }
        let mut mag_res = [0.0; 3];
        let mag = if self.index[Field::Mx as usize].is_some() {
            let mut m = [0.0; 3];
            let mut present = true;
            for (k, f) in [Field::Mx, Field::My, Field::Mz].into_iter().enumerate() {
                match read(f)? {
                    Cell::Value(x) if x.is_finite() => {
                        m[k] = self.units.mag.to_microtesla(x);
                        let text = unquoted(fields.field(col(f)));
                        mag_res[k] = self.units.mag.to_microtesla(text_resolution(text));
                    }
                    Cell::Value(_) => {
                        return Err(value(f, BadRowReason::NonFinite, "must be finite"))
                    }
                    Cell::Missing => present = false,
                }
            }
            present.then_some(m)
        } else {
            None
        };
        let truth = if self.index[Field::Qw as usize].is_some() {
            let fs = [Field::Qw, Field::Qx, Field::Qy, Field::Qz];
            let mut q = [0.0f64; 4];
            let mut first_missing = None;
            for (k, f) in fs.into_iter().enumerate() {
                match read(f)? {
                    Cell::Value(x) if x.is_finite() => q[k] = x,
                    Cell::Value(_) => {
                        return Err(value(f, BadRowReason::Truth, "must be finite or nan"))
                    }
                    Cell::Missing => {
                        first_missing.get_or_insert(f);
                    }
                }
            }
            match first_missing {
                None => {
                    let n2: f64 = q.iter().map(|x| x * x).sum();
                    if !(n2 > 1e-12) {
                        return Err(value(
                            Field::Qw,
                            BadRowReason::Truth,
                            "truth quaternion has zero length",
                        ));
                    }
                    Some(q)
                }
                Some(f) => {
                    let all = fs
                        .iter()
                        .all(|g| matches!(cell(fields.field(col(*g))), Some(Cell::Missing)));
                    if !all {
                        return Err(value(
                            f,
                            BadRowReason::Truth,
                            "truth must be nan in all four fields or in none",
                        ));
                    }
                    None
                }
            }
        } else {
            None
        };
        let moving = if self.index[Field::Moving as usize].is_some() {
            let text = unquoted(fields.field(col(Field::Moving)));
            let flag = match text {
                "0" => Some(false),
                "1" => Some(true),
                _ if text.eq_ignore_ascii_case("false") => Some(false),
                _ if text.eq_ignore_ascii_case("true") => Some(true),
                _ => match read(Field::Moving) {
                    Ok(Cell::Value(0.0)) => Some(false),
                    Ok(Cell::Value(1.0)) => Some(true),
                    _ => None,
                },
            };
            match flag {
                Some(b) => Some(b),
                None => {
                    return Err(value(
                        Field::Moving,
                        BadRowReason::Moving,
                        "must be 0 or 1 (or true, false)",
                    ))
                }
            }
        } else {
            None
        };
        if let Some(last) = last_t {
            if !(t > last) {
                return Err(value(
                    Field::T,
                    BadRowReason::TimeNotIncreasing,
                    "time must increase from row to row",
                ));
            }
        }
        Ok(Row {
            t,
            gyro,
            accel,
            mag,
            mag_res,
            truth,
            moving,
            line,
        })
    }
}

fn v3<T: Real>(a: [f64; 3]) -> Vector3<T> {
    Vector3::new(T::lit(a[0]), T::lit(a[1]), T::lit(a[2]))
}

pub(super) fn to_record(row: &Row, fresh: bool) -> Record<f64> {
    Record {
        sample: ImuSample {
            t: row.t,
            gyro: row.gyro.map(v3),
            accel: v3(row.accel),
            mag: row.mag.filter(|_| fresh).map(v3),
        },
        truth: row
            .truth
            .map(|q| UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))),
        moving: row.moving,
        line: row.line,
    }
}
