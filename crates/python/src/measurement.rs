//! `triaid.triad` and `triaid.triaid_increments`: TRIAD attitudes and TRIAID increments with
//! their covariances, over arrays.

use nalgebra::{Matrix3, Vector3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use triaid_measurement::{
    Anchor, IncrementSource, MeasurementError, References, SampleField, Triad, TriadConfig, Triaid,
    TriaidConfig, TriaidExtraction, VectorNoise,
};

use crate::arrays::{self, Row};
use crate::errors::value_error;

/// The TRIAD settings shared by both functions, as keyword arguments.
pub struct TriadOptions<'a> {
    pub anchor: &'a str,
    pub min_angle: Option<f64>,
    pub accel_noise_std: Option<f64>,
    pub accel_quantisation: Option<f64>,
    pub mag_noise_std: Option<f64>,
    pub mag_quantisation: Option<f64>,
}

impl TriadOptions<'_> {
    /// The configuration: defaults of `TriadConfig` where an option is None; a quantisation
    /// step of 0 means none.
    fn config(&self) -> PyResult<TriadConfig<f64>> {
        let d = TriadConfig::<f64>::default();
        let anchor = match self.anchor {
            "accelerometer" => Anchor::Accelerometer,
            "magnetometer" => Anchor::Magnetometer,
            other => {
                return Err(value_error(format!(
                    "anchor: expected \"accelerometer\" or \"magnetometer\", got {other:?}"
                )))
            }
        };
        let noise = |std: Option<f64>, step: Option<f64>, d: VectorNoise<f64>| VectorNoise {
            noise_std: std.unwrap_or(d.noise_std),
            quantisation_step: match step {
                None => d.quantisation_step,
                Some(0.0) => None,
                Some(q) => Some(q),
            },
        };
        let c = TriadConfig {
            anchor,
            min_angle: self.min_angle.unwrap_or(d.min_angle),
            accel_noise: noise(self.accel_noise_std, self.accel_quantisation, d.accel_noise),
            mag_noise: noise(self.mag_noise_std, self.mag_quantisation, d.mag_noise),
        };
        c.validate().map_err(|e| value_error(e.to_string()))?;
        Ok(c)
    }
}

/// `degenerate="raise"` or `"skip"`: whether a row whose vectors are zero or nearly parallel
/// raises or is skipped.
fn skip_degenerate(option: &str) -> PyResult<bool> {
    match option {
        "raise" => Ok(false),
        "skip" => Ok(true),
        other => Err(value_error(format!(
            "degenerate: expected \"raise\" or \"skip\", got {other:?}"
        ))),
    }
}

/// A row TRIAD cannot use although it is finite: a zero vector, one no longer than its noise
/// or whose length overflows, or nearly parallel vectors.
fn is_degenerate(e: &MeasurementError) -> bool {
    matches!(
        e,
        MeasurementError::ZeroVector { .. }
            | MeasurementError::OutOfRange { .. }
            | MeasurementError::NearlyParallel { .. }
    )
}

/// A measurement error without its time (for `triad` called without `t`).
fn timeless(e: &MeasurementError) -> String {
    match e {
        MeasurementError::NonFinite { field, .. } => format!("{field} is not finite"),
        MeasurementError::ZeroVector { field, .. } => format!("{field} has zero length"),
        MeasurementError::NearlyParallel {
            angle_deg,
            min_angle_deg,
            ..
        } => format!(
            "accelerometer and magnetometer are {angle_deg:.3} deg apart, below the minimum \
             {min_angle_deg:.3} deg"
        ),
        other => other.to_string(),
    }
}

fn push_matrix(out: &mut Vec<f64>, m: &Matrix3<f64>) {
    for i in 0..3 {
        out.extend_from_slice(&[m[(i, 0)], m[(i, 1)], m[(i, 2)]]);
    }
}

/// triad(acc, mag, *, t=None, anchor="accelerometer", min_angle=None, accel_noise_std=None,
/// accel_quantisation=None, mag_noise_std=None, mag_quantisation=None, inclination=None,
/// declination=0.0, field=None) -> (quat, covariance)
///
/// TRIAD per row (Zhu et al. 2018, eqs. 5-7) with its error covariance (eq. 15, denominator
/// `|w1 x w2|²`). `acc` (N, 3) m/s² and `mag` (N, 3) µT, body frame; rows of NaN in `mag`
/// give rows of NaN. Returns `quat` (N, 4) `nav_from_body` w, x, y, z (ENU) and `covariance`
/// (N, 3, 3) of the body-frame attitude error, rad². Noise options: per-axis standard
/// deviations and quantisation steps in the sensor's units (None: the defaults of
/// `TriadConfig`, 0.03 m/s² and 3.9 mg, 0.2 µT and 0.227 µT; a step of 0: none); `min_angle`
/// (rad, default 5 deg). References: `field` (3,) in ENU, or `inclination` (rad, positive
/// down) and `declination` (rad, positive east); by default the inclination is the dip
/// measured at the first row with a magnetometer value. `t` (N,) s is only used in messages.
/// `degenerate`: a row with a zero vector or vectors closer than `min_angle` raises
/// ("raise") or gives a row of NaN ("skip"; real recordings have a few).
#[pyfunction]
#[pyo3(signature = (acc, mag, *, t=None, anchor="accelerometer", min_angle=None,
    accel_noise_std=None, accel_quantisation=None, mag_noise_std=None, mag_quantisation=None,
    inclination=None, declination=0.0, field=None, degenerate="raise"))]
#[allow(clippy::too_many_arguments)]
pub fn triad<'py>(
    py: Python<'py>,
    acc: &Bound<'py, PyAny>,
    mag: &Bound<'py, PyAny>,
    t: Option<&Bound<'py, PyAny>>,
    anchor: &str,
    min_angle: Option<f64>,
    accel_noise_std: Option<f64>,
    accel_quantisation: Option<f64>,
    mag_noise_std: Option<f64>,
    mag_quantisation: Option<f64>,
    inclination: Option<f64>,
    declination: f64,
    field: Option<&Bound<'py, PyAny>>,
    degenerate: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let skip = skip_degenerate(degenerate)?;
    let config = TriadOptions {
        anchor,
        min_angle,
        accel_noise_std,
        accel_quantisation,
        mag_noise_std,
        mag_quantisation,
    }
    .config()?;
    let acc = arrays::vectors(acc, "acc", None)?;
    let n = Some(acc.rows());
    let mag = arrays::vectors(mag, "mag", n)?;
    let times = match t.filter(|t| !t.is_none()) {
        Some(t) => Some(arrays::column(t, "t", n)?),
        None => None,
    };
    let times = times.as_ref().map(|t| t.values());
    let (acc, mag) = (acc.values(), mag.values());
    // Only the accelerometer and magnetometer are checked here: times need not increase.
    let time_of = |k: usize| times.as_ref().map_or(0.0, |t| t[k]);
    let message = |k: usize, e: &MeasurementError| match times {
        Some(_) => arrays::sample_message(Row::Batch(k), e),
        None => format!(
            "{}: {}",
            Row::Batch(k).at(arrays::error_array(e)),
            timeless(e)
        ),
    };
    let mut rows = Vec::with_capacity(acc.len() / 3);
    for k in 0..acc.len() / 3 {
        let (a, m) = (arrays::row3(&acc, k), arrays::row3(&mag, k));
        let non_finite = |field| MeasurementError::NonFinite {
            field,
            t: time_of(k),
        };
        if !a.iter().all(|x| x.is_finite()) {
            return Err(value_error(message(k, &non_finite(SampleField::Accel))));
        }
        let m = if m.iter().all(|x| x.is_nan()) {
            None
        } else if m.iter().all(|x| x.is_finite()) {
            Some(Vector3::from(m))
        } else {
            let mut msg = message(k, &non_finite(SampleField::Mag));
            if m.iter().any(|x| x.is_nan()) {
                msg.push_str(arrays::PARTLY_NAN);
            }
            return Err(value_error(msg));
        };
        rows.push((Vector3::from(a), m));
    }
    let references = match (field, inclination) {
        (Some(f), _) => References::from_field(Vector3::from(arrays::vector(f, "field")?))
            .map_err(|e| value_error(format!("field: {e}")))?,
        (None, Some(i)) => References::from_inclination_declination(i, declination),
        (None, None) => {
            let dip = rows
                .iter()
                .filter_map(|(a, m)| {
                    let m = (*m)?;
                    let c = a.dot(&m) / (a.norm() * m.norm());
                    c.is_finite().then(|| (-c).clamp(-1.0, 1.0).asin())
                })
                .next()
                .unwrap_or(0.0);
            References::from_inclination_declination(dip, declination)
        }
    };
    if !declination.is_finite() {
        return Err(value_error("declination: must be finite"));
    }
    let solver = Triad::new(config, references).map_err(|e| value_error(e.to_string()))?;
    let solved = py.detach(|| {
        let mut quat = Vec::with_capacity(4 * rows.len());
        let mut cov = Vec::with_capacity(9 * rows.len());
        for (k, (a, m)) in rows.iter().enumerate() {
            let Some(m) = m else {
                quat.extend_from_slice(&[f64::NAN; 4]);
                cov.extend_from_slice(&[f64::NAN; 9]);
                continue;
            };
            let s = match solver.solve(a, m, time_of(k)) {
                Ok(s) => s,
                Err(e) if skip && is_degenerate(&e) => {
                    quat.extend_from_slice(&[f64::NAN; 4]);
                    cov.extend_from_slice(&[f64::NAN; 9]);
                    continue;
                }
                Err(e) => return Err((k, e)),
            };
            let q = s.nav_from_body;
            quat.extend_from_slice(&[q.w, q.i, q.j, q.k]);
            push_matrix(&mut cov, &s.covariance);
        }
        Ok((quat, cov))
    });
    let (quat, cov) = solved.map_err(|(k, e)| value_error(message(k, &e)))?;
    Ok((
        arrays::to_numpy(py, quat, &[4])?,
        arrays::to_numpy(py, cov, &[3, 3])?,
    ))
}

/// triaid_increments(t, acc, mag, *, anchor="accelerometer", min_angle=None,
/// accel_noise_std=None, accel_quantisation=None, mag_noise_std=None, mag_quantisation=None,
/// extraction="exact", max_dt=1.0) -> dict
///
/// TRIAID (Zhu et al. 2018, eq. 8): the angular increments between the TRIAD frames of
/// consecutive rows with a magnetometer value (rows of NaN in `mag` are spanned). `t` (N,) s,
/// `acc` (N, 3) m/s², `mag` (N, 3) µT, body frame. Returns, one row per increment: `t` (end,
/// s), `dt` (s), `index` and `start_index` (rows of its end and start frames), `dtheta`
/// (M, 3) rad, the body-frame rotation vector with `q_end = q_start * Exp(dtheta)`;
/// `covariance` (M, 3, 3) rad² of its error (eq. 14, `P_n + dA P_{n-1} dAᵀ`); and
/// `cross_covariance` (M, 3, 3) rad², `Cov(eps_previous, eps_this) = -P_{n-1} dAᵀ`, the
/// correlation with the row before (NaN in the first row, which has none). `extraction`:
/// "exact" (the logarithm of `dAᵀ`) or "paper-small-angle" (eqs. 9-10). `max_dt`: the
/// longest span between two frames, s (None: no limit); a longer one raises. `degenerate`:
/// "raise", or "skip" to span a row with a zero vector or nearly parallel vectors. TRIAD
/// options as for `triad`.
#[pyfunction]
#[pyo3(signature = (t, acc, mag, *, anchor="accelerometer", min_angle=None,
    accel_noise_std=None, accel_quantisation=None, mag_noise_std=None, mag_quantisation=None,
    extraction="exact", max_dt=Some(1.0), degenerate="raise"))]
#[allow(clippy::too_many_arguments)]
pub fn triaid_increments<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    mag: &Bound<'py, PyAny>,
    anchor: &str,
    min_angle: Option<f64>,
    accel_noise_std: Option<f64>,
    accel_quantisation: Option<f64>,
    mag_noise_std: Option<f64>,
    mag_quantisation: Option<f64>,
    extraction: &str,
    max_dt: Option<f64>,
    degenerate: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let skip = skip_degenerate(degenerate)?;
    let triad = TriadOptions {
        anchor,
        min_angle,
        accel_noise_std,
        accel_quantisation,
        mag_noise_std,
        mag_quantisation,
    }
    .config()?;
    let extraction = match extraction {
        "exact" => TriaidExtraction::Exact,
        "paper-small-angle" => TriaidExtraction::PaperSmallAngle,
        other => {
            return Err(value_error(format!(
                "extraction: expected \"exact\" or \"paper-small-angle\", got {other:?}"
            )))
        }
    };
    let mut source = Triaid::new(TriaidConfig {
        triad,
        extraction,
        max_dt,
    })
    .map_err(|e| value_error(e.to_string()))?;
    let t = arrays::column(t, "t", None)?;
    let n = Some(t.rows());
    let acc = arrays::vectors(acc, "acc", n)?;
    let mag = arrays::vectors(mag, "mag", n)?;
    let samples = arrays::samples(
        &t.values(),
        None,
        &acc.values(),
        Some(&mag.values()),
        None,
        false,
    )?;

    #[derive(Default)]
    struct Out {
        t: Vec<f64>,
        dt: Vec<f64>,
        index: Vec<i64>,
        start_index: Vec<i64>,
        dtheta: Vec<f64>,
        covariance: Vec<f64>,
        cross: Vec<f64>,
    }
    let out = py.detach(|| {
        let mut out = Out::default();
        let mut last_frame: Option<usize> = None;
        for (k, s) in samples.iter().enumerate() {
            let inc = match source.push(s) {
                Ok(inc) => inc,
                // The source is unchanged: the next frame's increment spans this row.
                Err(e) if skip && is_degenerate(&e) => continue,
                Err(e) => return Err((k, e)),
            };
            if let Some(inc) = inc {
                out.t.push(inc.t);
                out.dt.push(inc.dt);
                out.index.push(k as i64);
                out.start_index.push(last_frame.map_or(-1, |i| i as i64));
                out.dtheta.extend(inc.dtheta.iter());
                push_matrix(&mut out.covariance, &inc.covariance);
                if out.t.len() == 1 {
                    out.cross.extend_from_slice(&[f64::NAN; 9]);
                } else {
                    push_matrix(&mut out.cross, &inc.cross_covariance_with_previous());
                }
            }
            if s.mag.is_some() {
                last_frame = Some(k);
            }
        }
        Ok(out)
    });
    let out = out.map_err(|(k, e): (usize, MeasurementError)| {
        value_error(arrays::sample_message(Row::Batch(k), &e))
    })?;
    let d = PyDict::new(py);
    d.set_item("t", arrays::to_numpy(py, out.t, &[])?)?;
    d.set_item("dt", arrays::to_numpy(py, out.dt, &[])?)?;
    d.set_item("index", arrays::to_numpy(py, out.index, &[])?)?;
    d.set_item("start_index", arrays::to_numpy(py, out.start_index, &[])?)?;
    d.set_item("dtheta", arrays::to_numpy(py, out.dtheta, &[3])?)?;
    d.set_item("covariance", arrays::to_numpy(py, out.covariance, &[3, 3])?)?;
    d.set_item(
        "cross_covariance",
        arrays::to_numpy(py, out.cross, &[3, 3])?,
    )?;
    Ok(d)
}
