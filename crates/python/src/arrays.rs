//! numpy arrays in and out: shape checks, sample validation with the row named, outputs.
//!
//! Inputs are copied into Rust values while the GIL is held (so no Python thread can change
//! them while a batch runs without the GIL); outputs are built in `Vec`s and handed to numpy
//! without a copy.

use std::borrow::Cow;

use nalgebra::Vector3;
use numpy::{AllowTypeChange, PyArray1, PyArrayLikeDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use triaid_measurement::{ImuSample, MeasurementError, SampleField};

use crate::errors::value_error;

/// `obj` read as a float64 array of any shape (lists, tuples and arrays of other number types
/// are converted); the error names `name`.
fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    obj.extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
        .map_err(|e| value_error(format!("{name}: not an array of numbers ({e})")))
}

fn shape_text(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// A checked input array: its values in row-major order, borrowed from numpy where the array
/// is contiguous (copied otherwise).
pub struct Input<'py>(PyArrayLikeDyn<'py, f64, AllowTypeChange>);

impl Input<'_> {
    /// The values, row-major (`N` for a column, `3 N` for vectors).
    pub fn values(&self) -> Cow<'_, [f64]> {
        match self.0.as_slice() {
            Ok(s) => Cow::Borrowed(s),
            Err(_) => Cow::Owned(self.0.as_array().iter().copied().collect()),
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.0.as_array().shape()[0]
    }
}

/// A 1-D array of `f64` (time stamps), of `rows` entries when given.
pub fn column<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    rows: Option<usize>,
) -> PyResult<Input<'py>> {
    let a = float_array(obj, name)?;
    let shape = a.as_array().shape().to_vec();
    if shape.len() != 1 {
        return Err(value_error(format!(
            "{name}: expected shape (N,), got {}",
            shape_text(&shape)
        )));
    }
    check_rows(name, shape[0], rows)?;
    Ok(Input(a))
}

/// An `N x 3` array of `f64`, of `rows` rows when given.
pub fn vectors<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    rows: Option<usize>,
) -> PyResult<Input<'py>> {
    let a = float_array(obj, name)?;
    let shape = a.as_array().shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(value_error(format!(
            "{name}: expected shape (N, 3), got {}",
            shape_text(&shape)
        )));
    }
    check_rows(name, shape[0], rows)?;
    Ok(Input(a))
}

/// Row `k` of a flat `N x 3` array.
#[inline]
pub fn row3(v: &[f64], k: usize) -> [f64; 3] {
    [v[3 * k], v[3 * k + 1], v[3 * k + 2]]
}

/// One 3-vector (shape `(3,)`).
pub fn vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 3]> {
    // Fast paths for the per-sample call: a float64 array of three (a row of an N x 3
    // array), a list or tuple of three numbers.
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if let (Some(x), Some(y), Some(z), None) = (
            a.get_owned([0]),
            a.get_owned([1]),
            a.get_owned([2]),
            a.get_owned([3]),
        ) {
            return Ok([x, y, z]);
        }
    } else if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        if let Ok(v) = obj.extract::<[f64; 3]>() {
            return Ok(v);
        }
    }
    let a = float_array(obj, name)?;
    let view = a.as_array();
    if view.shape() != [3] {
        return Err(value_error(format!(
            "{name}: expected shape (3,), got {}",
            shape_text(view.shape())
        )));
    }
    Ok([view[[0]], view[[1]], view[[2]]])
}

fn check_rows(name: &str, found: usize, rows: Option<usize>) -> PyResult<()> {
    match rows {
        Some(n) if n != found => Err(value_error(format!(
            "{name}: has {found} rows, `t` has {n}"
        ))),
        _ => Ok(()),
    }
}

/// Where a sample sits, for messages: `gyr[12]` in a batch, `gyr` for a single sample.
#[derive(Clone, Copy)]
pub enum Row {
    /// Row `k` of a batch.
    Batch(usize),
    /// The one sample of `Filter.update`.
    Single,
}

impl Row {
    /// `name[k]` or `name`.
    pub fn at(self, name: &str) -> String {
        match self {
            Row::Batch(k) => format!("{name}[{k}]"),
            Row::Single => name.to_string(),
        }
    }
}

fn array_of(field: SampleField) -> &'static str {
    match field {
        SampleField::Time => "t",
        SampleField::Gyro => "gyr",
        SampleField::Accel => "acc",
        _ => "mag",
    }
}

/// The message of a sample error: the input array and row, then the Rust error (which names
/// the sensor and the time), e.g. `gyr[12]: gyroscope at t = 0.042 s is not finite`.
pub fn sample_message(row: Row, e: &MeasurementError) -> String {
    format!("{}: {e}", row.at(error_array(e)))
}

/// The input array a sample error is about.
pub fn error_array(e: &MeasurementError) -> &'static str {
    match e {
        MeasurementError::NonFinite { field, .. }
        | MeasurementError::ZeroVector { field, .. }
        | MeasurementError::OutOfRange { field, .. } => array_of(*field),
        MeasurementError::NearlyParallel { .. } => "acc/mag",
        MeasurementError::MissingMagnetometer { .. } => "mag",
        MeasurementError::MissingGyro { .. } => "gyr",
        _ => "t",
    }
}

/// Added to the message of a magnetometer row that is only partly NaN.
pub const PARTLY_NAN: &str =
    " (a row of three NaN marks a value that is not fresh; this one is only partly NaN)";

/// Added to the message of a gyroscope row that is only partly NaN.
pub const PARTLY_NAN_GYRO: &str =
    " (a row of three NaN marks a sample without a gyro value; this one is only partly NaN)";

/// The magnetometer or gyroscope (`field`) of one row: all NaN = no value (`None`: not fresh,
/// or the gyro delivered none); all finite = `Some`; anything else is an error.
fn optional_of(
    v: [f64; 3],
    field: SampleField,
    t: f64,
    row: Row,
) -> PyResult<Option<Vector3<f64>>> {
    if v.iter().all(|x| x.is_nan()) {
        return Ok(None);
    }
    if v.iter().all(|x| x.is_finite()) {
        return Ok(Some(Vector3::from(v)));
    }
    let e = MeasurementError::NonFinite { field, t };
    let hint = match (v.iter().any(|x| x.is_nan()), field) {
        (false, _) => "",
        (true, SampleField::Gyro) => PARTLY_NAN_GYRO,
        (true, _) => PARTLY_NAN,
    };
    Err(value_error(format!("{}{hint}", sample_message(row, &e))))
}

/// Builds and checks the samples of a batch from flat row-major arrays (`acc`, and `gyr` and
/// `mag` where given, hold `3 N` values): every time finite and later than the one before
/// (and than `after`, the last time fed to a filter), the accelerometer finite, the gyroscope
/// finite or a row of NaN (no gyro value: the filters that need one refuse the sample, the
/// ESKF bridges it), the magnetometer finite or a row of NaN (not fresh). Nothing is fed
/// before all rows pass, so a bad row leaves a filter as it was. `gyr: None` gives zero rates
/// (for TRIAID, which does not read them).
pub fn samples(
    t: &[f64],
    gyr: Option<&[f64]>,
    acc: &[f64],
    mag: Option<&[f64]>,
    after: Option<f64>,
    single: bool,
) -> PyResult<Vec<ImuSample<f64>>> {
    let n = t.len();
    if acc.len() != 3 * n
        || gyr.is_some_and(|g| g.len() != 3 * n)
        || mag.is_some_and(|m| m.len() != 3 * n)
    {
        return Err(value_error(
            "t, gyr, acc and mag must have the same number of rows",
        ));
    }
    let mut out = Vec::with_capacity(n);
    let mut previous = after;
    for (k, &tk) in t.iter().enumerate() {
        let row = if single { Row::Single } else { Row::Batch(k) };
        let fail = |e: MeasurementError| value_error(sample_message(row, &e));
        if !tk.is_finite() {
            return Err(fail(MeasurementError::NonFinite {
                field: SampleField::Time,
                t: tk,
            }));
        }
        if let Some(p) = previous {
            if !(tk > p) {
                return Err(fail(MeasurementError::NonIncreasingTime {
                    t: tk,
                    previous: p,
                }));
            }
        }
        previous = Some(tk);
        let g = gyr.map_or([0.0; 3], |g| row3(g, k));
        let g = optional_of(g, SampleField::Gyro, tk, row)?;
        let a = row3(acc, k);
        if !a.iter().all(|x| x.is_finite()) {
            return Err(fail(MeasurementError::NonFinite {
                field: SampleField::Accel,
                t: tk,
            }));
        }
        let m = match mag {
            Some(m) => optional_of(row3(m, k), SampleField::Mag, tk, row)?,
            None => None,
        };
        out.push(ImuSample {
            t: tk,
            gyro: g,
            accel: Vector3::from(a),
            mag: m,
        });
    }
    Ok(out)
}

/// A flat `Vec` of `rows * prod(shape)` values as a numpy array of shape `(rows, *shape)`.
pub fn to_numpy<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let per_row: usize = shape.iter().product();
    let rows = data.len().checked_div(per_row).unwrap_or(0);
    let flat = PyArray1::from_vec(py, data);
    let mut dims = vec![rows];
    dims.extend_from_slice(shape);
    Ok(flat.reshape(dims)?.into_any())
}
