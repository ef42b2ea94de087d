//! `triaid.read_recording` and `triaid.evaluate`: recordings and the BROAD evaluation.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use triaid_eval::evaluate::{EvalOptions, EvalRequest};
use triaid_eval::faults::GyroFault;
use triaid_eval::{evaluate, filters, report};
use triaid_sensors::recording::{
    open_recording_with, ColumnMap, MagFreshness, ReaderOptions, SensorAxes, Units,
};
use triaid_sensors::RecordingError;

use crate::arrays;
use crate::errors::{eval_error, os_error, value_error};

/// The value of `text` (the default without one), or a `ValueError` naming the argument.
fn parsed<V>(name: &str, text: Option<&str>) -> PyResult<V>
where
    V: std::str::FromStr + Default,
    V::Err: std::fmt::Display,
{
    text.map_or_else(
        || Ok(V::default()),
        |t| t.parse().map_err(|e| value_error(format!("{name}: {e}"))),
    )
}

/// read_recording(path, *, mag_freshness="changed-not-interpolated", columns=None, units=None,
/// axes=None) -> dict
///
/// Reads a recording CSV (`t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]`, gzipped or
/// not; columns found by the usual names in any order, as `triaid run` finds them) into
/// arrays: `t` (N,) s, `gyr` (N, 3) rad/s (rows of NaN where the gyro delivered no
/// value), `acc` (N, 3) m/s², `mag` (N, 3) µT with
/// rows of NaN where the value is not fresh, and where the file has them `quat` (N, 4) truth
/// `nav_from_body` w, x, y, z (ENU; NaN where missing) and `moving` (N,) bool. The arrays can
/// be passed to `run` as they are. `mag_freshness`: which rows carry a fresh magnetometer
/// value: "changed-not-interpolated" (the default of the Rust reader and of the `triaid`
/// command: new values only, not BROAD's held or interpolated rows), "changed" or
/// "every-row" (every row's value, as peers such as VQF take it). A file that cannot be
/// opened raises `OSError`; a malformed one `ValueError` naming the file, line and field.
/// `columns`, `units`, `axes`: the texts of `triaid run --columns`, `--units` and `--axes`
/// (e.g. `units="gyro=deg/s,accel=g,mag=gauss"`, `axes="mag=y,x,-z"`); a bad text raises
/// `ValueError` saying why.
#[pyfunction]
#[pyo3(signature = (path, *, mag_freshness="changed-not-interpolated", columns=None, units=None, axes=None))]
pub fn read_recording<'py>(
    py: Python<'py>,
    path: PathBuf,
    mag_freshness: &str,
    columns: Option<&str>,
    units: Option<&str>,
    axes: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let mag_freshness = match mag_freshness {
        "changed-not-interpolated" => MagFreshness::ChangedNotInterpolated,
        "changed" => MagFreshness::Changed,
        "every-row" => MagFreshness::EveryRow,
        other => {
            return Err(value_error(format!(
                "mag_freshness: expected \"changed-not-interpolated\", \"changed\" or \
                 \"every-row\", got {other:?}"
            )))
        }
    };
    // Strict: a malformed row raises (naming file, line and field), as documented.
    let options = ReaderOptions {
        mag_freshness,
        columns: parsed::<ColumnMap>("columns", columns)?,
        units: parsed::<Units>("units", units)?,
        axes: parsed::<SensorAxes>("axes", axes)?,
        strict: true,
    };
    let read: Result<_, RecordingError> = py.detach(|| {
        let mut reader = open_recording_with::<f64>(&path, options)?;
        let layout = reader.layout()?;
        let records = reader.collect::<Result<Vec<_>, RecordingError>>()?;
        Ok::<_, RecordingError>((layout, records))
    });
    let (layout, records) = read.map_err(|e| match &e {
        RecordingError::Io { source, .. } if e.location().line == 0 => {
            os_error(source.kind(), e.to_string())
        }
        _ => value_error(e.to_string()),
    })?;
    let n = records.len();
    let (mut t, mut gyr, mut acc, mut mag): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) = (
        Vec::with_capacity(n),
        Vec::with_capacity(3 * n),
        Vec::with_capacity(3 * n),
        Vec::with_capacity(3 * n),
    );
    let (mut quat, mut moving): (Vec<f64>, Vec<bool>) = (Vec::new(), Vec::new());
    for r in &records {
        let s = &r.sample;
        t.push(s.t);
        match s.gyro {
            Some(g) => gyr.extend(g.iter()),
            None => gyr.extend_from_slice(&[f64::NAN; 3]),
        }
        acc.extend(s.accel.iter());
        match s.mag {
            Some(m) => mag.extend(m.iter()),
            None => mag.extend_from_slice(&[f64::NAN; 3]),
        }
        if layout.truth {
            match r.truth {
                Some(q) => quat.extend_from_slice(&[q.w, q.i, q.j, q.k]),
                None => quat.extend_from_slice(&[f64::NAN; 4]),
            }
        }
        if layout.moving {
            moving.push(r.moving.unwrap_or(false));
        }
    }
    let d = PyDict::new(py);
    d.set_item("t", arrays::to_numpy(py, t, &[])?)?;
    d.set_item("gyr", arrays::to_numpy(py, gyr, &[3])?)?;
    d.set_item("acc", arrays::to_numpy(py, acc, &[3])?)?;
    d.set_item("mag", arrays::to_numpy(py, mag, &[3])?)?;
    if layout.truth {
        d.set_item("quat", arrays::to_numpy(py, quat, &[4])?)?;
    }
    if layout.moving {
        d.set_item("moving", arrays::to_numpy(py, moving, &[])?)?;
    }
    Ok(d)
}

/// The JSON text of `triaid eval --json` for these recordings (files or folders) and
/// filters (None: every variant), told what `triaid eval` is told by its options: `sensor`
/// (`--sensor`), `config` (TOML text, `--config`), `inject` (`--inject`), `reverse`,
/// `decimate`, `start_before_motion`, `calibration` (a file, `--calibration`), and how the
/// files are read (`columns`, `units`, `axes`, `strict`); `triaid.evaluate` parses it.
#[pyfunction]
#[pyo3(signature = (paths, filters=None, sensor="broad", *, config=None, inject=None,
    reverse=false, decimate=None, start_before_motion=None, calibration=None, columns=None,
    units=None, axes=None, strict=false))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate_json(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    filters: Option<Vec<String>>,
    sensor: &str,
    config: Option<&Bound<'_, PyAny>>,
    inject: Option<&str>,
    reverse: bool,
    decimate: Option<usize>,
    start_before_motion: Option<f64>,
    calibration: Option<PathBuf>,
    columns: Option<&str>,
    units: Option<&str>,
    axes: Option<&str>,
    strict: bool,
) -> PyResult<String> {
    let sensor = crate::config::sensor(sensor)?;
    let list = filters.map(|f| f.join(","));
    let names = filters::parse_filter_list(list.as_deref()).map_err(eval_error)?;
    let config = config
        .filter(|c| !c.is_none())
        .map(crate::config::toml_text)
        .transpose()?;
    let fault = inject
        .map(|m| {
            m.parse::<GyroFault>()
                .map_err(|e| value_error(format!("inject: {e}")))
        })
        .transpose()?;
    let calibration = calibration
        .map(|p| evaluate::load_calibration(&p))
        .transpose()
        .map_err(eval_error)?;
    let reader = ReaderOptions {
        columns: parsed::<ColumnMap>("columns", columns)?,
        units: parsed::<Units>("units", units)?,
        axes: parsed::<SensorAxes>("axes", axes)?,
        strict,
        ..ReaderOptions::default()
    };
    let files = evaluate::find_recordings_with(&paths, &reader).map_err(eval_error)?;
    let request = EvalRequest {
        overlay: config
            .as_deref()
            .map(|text| (text, std::path::Path::new("<config>"))),
        sensor,
        options: EvalOptions {
            reader,
            reverse,
            start_before_motion,
            decimate,
            fault,
        },
        calibration,
    };
    let evaluation = py
        .detach(|| evaluate::evaluate_request(&files, &names, &request, || ()))
        .map_err(eval_error)?;
    Ok(report::json_for(&evaluation, sensor.unless_default()))
}
