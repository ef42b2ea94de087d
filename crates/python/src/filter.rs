//! `triaid.Filter` and `triaid.run`: any filter variant over numpy arrays.

use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use triaid_eval::runner::{error_name, fusion_name, reason_name};
use triaid_filter::{
    AnyFilter, AttitudeFilter, FilterError, Fusion, FusionOutcome, RejectReason, StepStatus,
};
use triaid_measurement::{ImuSample, MeasurementError, SampleField};

use crate::arrays::{self, Row};
use crate::config;
use crate::errors::value_error;

/// The fusion kinds of a step status, in the order of the `outcome_*` arrays and of
/// `triaid.FUSIONS` (new kinds last, so that the earlier indices keep their kinds).
const FUSIONS: [Fusion; 7] = [
    Fusion::Gyro,
    Fusion::Triaid,
    Fusion::Gravity,
    Fusion::Heading,
    Fusion::Attitude,
    Fusion::ZeroRate,
    Fusion::HardIron,
];

/// The rejection reasons with a code of their own (`triaid.OUTCOMES[2 + i]`).
const REASONS: [RejectReason; 7] = [
    RejectReason::InnovationGate,
    RejectReason::AccelerationNorm,
    RejectReason::ExternalAcceleration,
    RejectReason::FieldNorm,
    RejectReason::FieldDip,
    RejectReason::Degenerate,
    RejectReason::Stale,
];

/// Outcome code 0: the step did not attempt this fusion.
const OUTCOME_NONE: i8 = 0;
/// Outcome code 1: fused.
const OUTCOME_FUSED: i8 = 1;
/// Outcome code of a reason not in `REASONS` (the enum is non-exhaustive).
const OUTCOME_OTHER: i8 = 2 + REASONS.len() as i8;

/// The Python key of a fusion kind: its report name ([`fusion_name`]) with `_` for `-`.
fn fusion_key(kind: Fusion) -> &'static str {
    match fusion_name(kind) {
        "zero-rate" => "zero_rate",
        "hard-iron" => "hard_iron",
        name => name,
    }
}

/// `triaid.FUSIONS`: the fusion kinds, as the suffixes of the `outcome_*` arrays.
pub fn fusion_keys() -> Vec<&'static str> {
    FUSIONS.iter().map(|k| fusion_key(*k)).collect()
}

/// The name of an outcome code (`triaid.OUTCOMES[code]`).
fn outcome_name(code: i8) -> &'static str {
    match code {
        OUTCOME_NONE => "none",
        OUTCOME_FUSED => "fused",
        c => REASONS
            .get((c - 2) as usize)
            .map_or("other", |r| reason_name(*r)),
    }
}

/// `triaid.OUTCOMES`: the name of each outcome code.
pub fn outcome_names() -> Vec<&'static str> {
    (0..=OUTCOME_OTHER).map(outcome_name).collect()
}

/// `triaid.SAMPLE_ERRORS`: the name of each code of the `error` array (code 0: none), the
/// names of `triaid_eval::runner::error_name`.
pub fn sample_error_names() -> Vec<&'static str> {
    let m = |e: MeasurementError| error_name(&FilterError::Measurement(e));
    let mut v = vec![
        "",
        m(MeasurementError::NonFinite {
            field: SampleField::Time,
            t: 0.0,
        }),
        m(MeasurementError::ZeroVector {
            field: SampleField::Accel,
            t: 0.0,
        }),
        m(MeasurementError::NearlyParallel {
            t: 0.0,
            angle_deg: 0.0,
            min_angle_deg: 0.0,
        }),
        m(MeasurementError::NonIncreasingTime {
            t: 0.0,
            previous: 0.0,
        }),
        m(MeasurementError::TimeJump {
            t: 0.0,
            dt: 0.0,
            max_dt: 0.0,
        }),
        m(MeasurementError::MissingMagnetometer { t: 0.0 }),
        m(MeasurementError::InvalidConfig {
            field: "",
            reason: "",
        }),
        error_name(&FilterError::NotInitialised("")),
        error_name(&FilterError::UnknownVariant),
        // Last, so that the earlier codes keep their values.
        m(MeasurementError::MissingGyro { t: 0.0 }),
    ];
    v.dedup();
    if !v.contains(&"other") {
        v.push("other");
    }
    v
}

fn outcome_code(o: &FusionOutcome<f64>) -> i8 {
    match o {
        FusionOutcome::Fused { .. } => OUTCOME_FUSED,
        FusionOutcome::Rejected { reason, .. } => REASONS
            .iter()
            .position(|r| r == reason)
            .map_or(OUTCOME_OTHER, |i| 2 + i as i8),
    }
}

fn outcome_of(status: &StepStatus<f64>, kind: Fusion) -> Option<FusionOutcome<f64>> {
    match kind {
        Fusion::Gyro => status.gyro,
        Fusion::Triaid => status.triaid,
        Fusion::Gravity => status.gravity,
        Fusion::Heading => status.heading,
        Fusion::Attitude => status.attitude,
        Fusion::ZeroRate => status.zero_rate,
        Fusion::HardIron => status.hard_iron,
        _ => None,
    }
}

/// Fused and rejected counts of one step, as `triaid eval`'s tally counts them: a rejection
/// for lack of a fresh value (`stale`) is not a rejection.
fn counts(status: &StepStatus<f64>) -> (u8, u8) {
    let (mut fused, mut rejected) = (0u8, 0u8);
    for (_, o) in status.outcomes() {
        match o {
            FusionOutcome::Fused { .. } => fused += 1,
            FusionOutcome::Rejected { reason, .. } => {
                rejected += u8::from(reason != RejectReason::Stale);
            }
        }
    }
    (fused, rejected)
}

/// The per-sample outputs of a batch, filled without the GIL.
#[derive(Default)]
struct Batch {
    quat: Vec<f64>,
    bias: Vec<f64>,
    std: Vec<f64>,
    /// Only when asked for (it is the largest output).
    covariance: Option<Vec<f64>>,
    accepted: Vec<bool>,
    error: Vec<i8>,
    initialised: Vec<bool>,
    at_rest: Vec<bool>,
    fused: Vec<u8>,
    rejected: Vec<u8>,
    outcome: [Vec<i8>; FUSIONS.len()],
}

impl Batch {
    fn with_capacity(n: usize, full_covariance: bool) -> Self {
        Self {
            quat: Vec::with_capacity(4 * n),
            bias: Vec::with_capacity(3 * n),
            std: Vec::with_capacity(3 * n),
            covariance: full_covariance.then(|| Vec::with_capacity(9 * n)),
            accepted: Vec::with_capacity(n),
            error: Vec::with_capacity(n),
            initialised: Vec::with_capacity(n),
            at_rest: Vec::with_capacity(n),
            fused: Vec::with_capacity(n),
            rejected: Vec::with_capacity(n),
            outcome: std::array::from_fn(|_| Vec::with_capacity(n)),
        }
    }

    /// Records the estimate after one sample and what the step did.
    fn push(&mut self, f: &AnyFilter<f64>, result: Result<(), FilterError>) {
        const NAN3: [f64; 3] = [f64::NAN; 3];
        let q = f.nav_from_body();
        match q {
            Some(q) => self.quat.extend_from_slice(&[q.w, q.i, q.j, q.k]),
            None => self.quat.extend_from_slice(&[f64::NAN; 4]),
        }
        match f.gyro_bias() {
            Some(b) => self.bias.extend_from_slice(&[b.x, b.y, b.z]),
            None => self.bias.extend_from_slice(&NAN3),
        }
        match f.attitude_covariance() {
            Some(c) => {
                // The same 1-sigma as `triaid run` writes.
                self.std.extend((0..3).map(|i| c[(i, i)].max(0.0).sqrt()));
                // Row-major, as numpy reads it.
                if let Some(cov) = self.covariance.as_mut() {
                    for i in 0..3 {
                        cov.extend_from_slice(&[c[(i, 0)], c[(i, 1)], c[(i, 2)]]);
                    }
                }
            }
            None => {
                self.std.extend_from_slice(&NAN3);
                if let Some(cov) = self.covariance.as_mut() {
                    cov.extend_from_slice(&[f64::NAN; 9]);
                }
            }
        }
        self.initialised.push(q.is_some());
        match result {
            Ok(()) => {
                let s = f.status();
                let (fused, rejected) = counts(s);
                self.accepted.push(true);
                self.error.push(0);
                self.at_rest.push(s.at_rest);
                self.fused.push(fused);
                self.rejected.push(rejected);
                for (slot, kind) in self.outcome.iter_mut().zip(FUSIONS) {
                    slot.push(outcome_of(s, kind).map_or(OUTCOME_NONE, |o| outcome_code(&o)));
                }
            }
            Err(e) => {
                self.accepted.push(false);
                self.error.push(error_code(&e));
                self.at_rest.push(false);
                self.fused.push(0);
                self.rejected.push(0);
                for slot in &mut self.outcome {
                    slot.push(OUTCOME_NONE);
                }
            }
        }
    }

    fn into_dict<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("quat", arrays::to_numpy(py, self.quat, &[4])?)?;
        d.set_item("bias", arrays::to_numpy(py, self.bias, &[3])?)?;
        d.set_item("std", arrays::to_numpy(py, self.std, &[3])?)?;
        if let Some(cov) = self.covariance {
            d.set_item("covariance", arrays::to_numpy(py, cov, &[3, 3])?)?;
        }
        d.set_item("accepted", arrays::to_numpy(py, self.accepted, &[])?)?;
        d.set_item("error", arrays::to_numpy(py, self.error, &[])?)?;
        d.set_item("initialised", arrays::to_numpy(py, self.initialised, &[])?)?;
        d.set_item("at_rest", arrays::to_numpy(py, self.at_rest, &[])?)?;
        d.set_item("fused", arrays::to_numpy(py, self.fused, &[])?)?;
        d.set_item("rejected", arrays::to_numpy(py, self.rejected, &[])?)?;
        for (v, kind) in self.outcome.into_iter().zip(FUSIONS) {
            let key = format!("outcome_{}", fusion_key(kind));
            d.set_item(key, arrays::to_numpy(py, v, &[])?)?;
        }
        Ok(d)
    }
}

/// A body-frame 3-vector as a NumPy array of shape (3,).
fn vector3(py: Python<'_>, v: nalgebra::Vector3<f64>) -> PyResult<Bound<'_, PyAny>> {
    arrays::to_numpy(py, vec![v.x, v.y, v.z], &[])
}

fn error_code(e: &FilterError) -> i8 {
    let name = error_name(e);
    let names = sample_error_names();
    names
        .iter()
        .position(|n| *n == name)
        .or_else(|| names.iter().position(|n| *n == "other"))
        .map_or(0, |i| i as i8)
}

/// A filter's refusal of row `row` as a `ValueError` (strict mode).
fn refusal(row: Row, e: &FilterError) -> PyErr {
    match e {
        FilterError::Measurement(m) => value_error(arrays::sample_message(row, m)),
        other => value_error(format!("{}: {other}", row.at("sample"))),
    }
}

/// An attitude filter of any variant, fed one sample at a time or in batches.
///
/// Units and frames: `t` in s, `gyr` in rad/s, `acc` in m/s² (specific force, pointing up
/// at rest), `mag` in µT (or any unit: only its direction and its norm relative to the
/// reference are used), all in the body frame; a row of NaN in `mag` marks a sample without
/// a fresh magnetometer value. Estimates are `nav_from_body` Hamilton quaternions `w, x, y,
/// z` (ENU navigation frame: x east, y magnetic north, z up), covariances those of the
/// body-frame attitude error (`q_true = q_est * Exp(delta)`), rad².
///
/// Bad input (non-finite values, a partly NaN magnetometer row, time not increasing, wrong
/// shapes) raises `ValueError` naming the array, the row and the time, and feeds nothing. A
/// sample the filter refuses although it is well formed (no magnetometer value to start
/// from, a time jump longer than the filter's `max_dt`, vectors too close to parallel) is
/// recorded in the status (`accepted` false, `error`) and leaves the filter as it was; with
/// `strict=True` it raises `ValueError` instead.
#[pyclass(module = "triaid", name = "Filter")]
pub struct Filter {
    filter: AnyFilter<f64>,
    name: String,
    strict: bool,
    /// Time of the last sample fed (accepted or refused), s.
    last_t: Option<f64>,
    /// What the last `update` did: `None` before any; the refusal if it was refused.
    last: Option<Result<(), FilterError>>,
}

impl Filter {
    /// Feeds `samples` (already validated): all of them, or in strict mode none if one is
    /// refused (the filter is restored and the row's error returned).
    fn feed(&mut self, samples: &[ImuSample<f64>], full_covariance: bool) -> Result<Batch, PyErr> {
        let saved = self.strict.then_some(self.filter);
        let mut out = Batch::with_capacity(samples.len(), full_covariance);
        let mut last = self.last;
        for (k, s) in samples.iter().enumerate() {
            let result = self.filter.update(s).map(|_| ());
            if let (Err(e), Some(saved)) = (&result, saved) {
                self.filter = saved;
                return Err(refusal(Row::Batch(k), e));
            }
            out.push(&self.filter, result);
            last = Some(result);
        }
        self.last = last;
        if let Some(s) = samples.last() {
            self.last_t = Some(s.t);
        }
        Ok(out)
    }

    fn status_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let s = self.filter.status();
        let initialised = self.filter.nav_from_body().is_some();
        d.set_item(intern!(py, "t"), self.last_t)?;
        d.set_item(intern!(py, "initialised"), initialised)?;
        let outcomes = PyDict::new(py);
        let (accepted, error, message) = match self.last {
            Some(Err(e)) => (false, Some(error_name(&e)), Some(e.to_string())),
            last => (last.is_some(), None, None),
        };
        d.set_item(intern!(py, "accepted"), accepted)?;
        d.set_item(intern!(py, "error"), error)?;
        d.set_item(intern!(py, "message"), message)?;
        if error.is_some() {
            d.set_item(intern!(py, "at_rest"), false)?;
            d.set_item(intern!(py, "fused"), 0)?;
            d.set_item(intern!(py, "rejected"), 0)?;
        } else {
            let (fused, rejected) = counts(s);
            d.set_item(intern!(py, "at_rest"), s.at_rest)?;
            d.set_item(intern!(py, "fused"), fused)?;
            d.set_item(intern!(py, "rejected"), rejected)?;
            for (kind, o) in s.outcomes() {
                let od = PyDict::new(py);
                od.set_item(intern!(py, "outcome"), outcome_name(outcome_code(&o)))?;
                match o {
                    FusionOutcome::Fused {
                        innovation: i,
                        innovation_variance: v,
                        test_ratio,
                    } => {
                        od.set_item(intern!(py, "innovation"), (i.x, i.y, i.z))?;
                        od.set_item(intern!(py, "innovation_variance"), (v.x, v.y, v.z))?;
                        od.set_item(intern!(py, "test_ratio"), test_ratio)?;
                    }
                    FusionOutcome::Rejected { test_ratio, .. } => {
                        od.set_item(intern!(py, "test_ratio"), test_ratio)?;
                    }
                }
                outcomes.set_item(fusion_key(kind), od)?;
            }
        }
        d.set_item(intern!(py, "outcomes"), outcomes)?;
        Ok(d)
    }

    /// Validates, then feeds a batch without the GIL.
    fn batch<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        gyr: &Bound<'py, PyAny>,
        acc: &Bound<'py, PyAny>,
        mag: Option<&Bound<'py, PyAny>>,
        full_covariance: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = arrays::column(t, "t", None)?;
        let n = Some(t.rows());
        let gyr = arrays::vectors(gyr, "gyr", n)?;
        let acc = arrays::vectors(acc, "acc", n)?;
        let mag = match mag.filter(|m| !m.is_none()) {
            Some(m) => Some(arrays::vectors(m, "mag", n)?),
            None => None,
        };
        let mag = mag.as_ref().map(|m| m.values());
        let samples = arrays::samples(
            &t.values(),
            Some(&gyr.values()),
            &acc.values(),
            mag.as_deref(),
            self.last_t,
            false,
        )?;
        let out = py.detach(|| self.feed(&samples, full_covariance))?;
        out.into_dict(py)
    }
}

#[pymethods]
impl Filter {
    /// Filter(filter, config=None, *, strict=False, sensor="broad", **options)
    ///
    /// `filter`: a variant name (`triaid.VARIANTS`: gyro, triad, triaid, madgwick, mahony,
    /// eskf, eskf-gyro-triaid, eskf-gyro-vector, eskf-triaid, eskf-6d). `config`: a dict or
    /// TOML text of the variant's configuration keys (SI units: s, rad, rad/s, m/s², µT; the
    /// ESKF's magnetometer noise as a fraction of the field norm), laid over its
    /// defaults as `triaid run --config` does; `options`: more keys, laid over `config`.
    /// Unknown keys and out-of-range values raise `ValueError` naming the key. `sensor`
    /// (`triaid.SENSORS`): the sensor the ESKF variants are set for, under `config`
    /// (`"ah100b"`: the AH100B's gyro bias prior and rate error; `"broad"`: the defaults), as
    /// `triaid run --sensor`.
    #[new]
    #[pyo3(signature = (filter, config=None, *, strict=false, sensor="broad", **options))]
    fn new(
        filter: &str,
        config: Option<&Bound<'_, PyAny>>,
        strict: bool,
        sensor: &str,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        Ok(Self {
            filter: config::build(filter, config::sensor(sensor)?, config, options)?,
            name: filter.to_string(),
            strict,
            last_t: None,
            last: None,
        })
    }

    /// update(t, gyr, acc, mag=None) -> bool
    ///
    /// Feeds one sample: `t` (s), `gyr` (3,) rad/s, `acc` (3,) m/s², `mag` (3,) µT or None
    /// (or NaN) when the magnetometer has no fresh value. Returns whether the filter accepted
    /// the sample; `status` says what it did with it.
    #[pyo3(signature = (t, gyr, acc, mag=None))]
    fn update<'py>(
        &mut self,
        t: f64,
        gyr: &Bound<'py, PyAny>,
        acc: &Bound<'py, PyAny>,
        mag: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<bool> {
        let g = arrays::vector(gyr, "gyr")?;
        let a = arrays::vector(acc, "acc")?;
        let m = match mag.filter(|m| !m.is_none()) {
            Some(m) => Some(arrays::vector(m, "mag")?),
            None => None,
        };
        let samples = arrays::samples(
            &[t],
            Some(&g),
            &a,
            m.as_ref().map(|m| &m[..]),
            self.last_t,
            true,
        )?;
        let [sample] = samples[..] else {
            return Err(value_error("one sample expected"));
        };
        let result = self.filter.update(&sample).map(|_| ());
        if let (Err(e), true) = (&result, self.strict) {
            return Err(refusal(Row::Single, e));
        }
        let accepted = result.is_ok();
        self.last = Some(result);
        self.last_t = Some(sample.t);
        Ok(accepted)
    }

    /// update_batch(t, gyr, acc, mag=None, *, full_covariance=False) -> dict of arrays
    ///
    /// Feeds N samples (`t` (N,) s, `gyr` (N, 3) rad/s, `acc` (N, 3) m/s², `mag` (N, 3) µT
    /// with rows of NaN where not fresh, or None) without holding the GIL, and returns the
    /// estimate after each, as `triaid.run` does. Every row is checked before the first is
    /// fed; in strict mode a refused row restores the filter to its state before the call.
    #[pyo3(signature = (t, gyr, acc, mag=None, *, full_covariance=false))]
    fn update_batch<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        gyr: &Bound<'py, PyAny>,
        acc: &Bound<'py, PyAny>,
        mag: Option<&Bound<'py, PyAny>>,
        full_covariance: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.batch(py, t, gyr, acc, mag, full_covariance)
    }

    /// Orientation `nav_from_body` as `w, x, y, z` (ENU navigation frame), or None before
    /// the filter is initialised.
    #[getter]
    fn nav_from_body<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.filter
            .nav_from_body()
            .map(|q| arrays::to_numpy(py, vec![q.w, q.i, q.j, q.k], &[]))
            .transpose()
    }

    /// Covariance (3, 3) of the body-frame attitude error, rad², or None where the filter
    /// has none (madgwick, mahony, gyro) or before it is initialised.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.filter
            .attitude_covariance()
            .map(|c| {
                let rows: Vec<f64> = (0..3)
                    .flat_map(|i| [c[(i, 0)], c[(i, 1)], c[(i, 2)]])
                    .collect();
                arrays::to_numpy(py, rows, &[3])
            })
            .transpose()
    }

    /// Gyro bias estimate (3,), rad/s, body frame, or None where the filter has none.
    #[getter]
    fn bias<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.filter.gyro_bias().map(|b| vector3(py, b)).transpose()
    }

    /// The online hard-iron estimate (the ESKF with `hard_iron` on), or None (off, or no
    /// value has entered it yet): a dict with `offset` and `std` (3,) in the magnetometer's
    /// unit, body frame (raw = field + offset), `field_norm`, `applied` (subtracted from the
    /// values once converged) and `values` (how many entered it).
    #[getter]
    fn hard_iron<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(h) = self.filter.hard_iron() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item(intern!(py, "offset"), vector3(py, h.offset)?)?;
        d.set_item(intern!(py, "std"), vector3(py, h.std)?)?;
        d.set_item(intern!(py, "field_norm"), h.field_norm)?;
        d.set_item(intern!(py, "applied"), h.applied)?;
        d.set_item(intern!(py, "values"), h.values)?;
        Ok(Some(d))
    }

    /// The field riding with the sensor as the ESKF's carried-field tracker has it (on in
    /// every gyro-propagated ESKF variant), or None (off, or no value has entered it yet): a
    /// dict with `field` and `std` (3,) in the magnetometer's unit, body frame (a value is
    /// the ambient field plus `field`), `applied` (subtracted from the values),
    /// `rescue_only` (after a gyro fault, subtracted only from values the disturbance test
    /// rejects, until it has turned with the body again) and `openings` (how often a value
    /// opened it).
    #[getter]
    fn carried_field<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = self.filter.carried_field() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item(intern!(py, "field"), vector3(py, c.field)?)?;
        d.set_item(intern!(py, "std"), vector3(py, c.std)?)?;
        d.set_item(intern!(py, "applied"), c.applied)?;
        d.set_item(intern!(py, "rescue_only"), c.rescue_only)?;
        d.set_item(intern!(py, "openings"), c.openings)?;
        Ok(Some(d))
    }

    /// How many times the ESKF's gyro drift test found the bias about the vertical changed
    /// in motion (and learnt it again), or None where the filter has no such test (a
    /// baseline, the drift test off, TRIAID propagation, no magnetometer in use).
    #[getter]
    fn gyro_drift_detections(&self) -> Option<u32> {
        self.filter.gyro_drift_detections()
    }

    /// Status of the last `update` (or of the last row of `update_batch`): `t` (s),
    /// `accepted`, `error` (a `triaid.SAMPLE_ERRORS` name or None), `message`,
    /// `initialised`, `at_rest`, `fused` and `rejected` counts, and `outcomes`: per fusion
    /// kind tried (`triaid.FUSIONS`), `outcome` (a `triaid.OUTCOMES` name), `test_ratio`
    /// and, when fused, `innovation` and `innovation_variance` (tuples of three; rad or the
    /// observation's unit).
    #[getter]
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.status_dict(py)
    }

    /// The variant name.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Whether the filter uses the magnetometer (and so estimates absolute heading).
    #[getter]
    fn uses_magnetometer(&self) -> bool {
        self.filter.uses_magnetometer()
    }

    /// Forgets all state (the configuration stays); the next sample initialises the filter.
    fn reset(&mut self) {
        self.filter.reset();
        self.last_t = None;
        self.last = None;
    }

    fn __repr__(&self) -> String {
        format!(
            "Filter({:?}, initialised={}, t={:?})",
            self.name,
            self.filter.nav_from_body().is_some(),
            self.last_t
        )
    }
}

/// run(filter, t, gyr, acc, mag=None, config=None, *, strict=False, full_covariance=False,
/// **options) -> dict
///
/// Runs a fresh `Filter(filter, config, strict=strict, **options)` over N samples and returns
/// a dict of numpy arrays, one row per sample: `quat` (N, 4) `nav_from_body` w, x, y, z (ENU),
/// NaN before initialisation; `bias` (N, 3) rad/s, NaN where the filter has none; `std` (N, 3)
/// attitude 1-sigma per body axis, rad; with `full_covariance`, `covariance` (N, 3, 3) rad²;
/// `accepted`, `initialised`,
/// `at_rest` (bool); `error` (int8, codes of `triaid.SAMPLE_ERRORS`, 0 = none); `fused` and
/// `rejected` (uint8 counts; `stale` is not a rejection); `outcome_<kind>` for each kind of
/// `triaid.FUSIONS` (int8, codes of `triaid.OUTCOMES`: 0 not tried, 1 fused, else the reason).
#[pyfunction]
#[pyo3(signature = (filter, t, gyr, acc, mag=None, config=None, *, strict=false,
    full_covariance=false, sensor="broad", **options))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    filter: &str,
    t: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    mag: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PyAny>>,
    strict: bool,
    full_covariance: bool,
    sensor: &str,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut f = Filter::new(filter, config, strict, sensor, options)?;
    f.batch(py, t, gyr, acc, mag, full_covariance)
}

/// The module's tables of names.
pub fn add_names(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FUSIONS", PyTuple::new(py, fusion_keys())?)?;
    m.add("OUTCOMES", PyTuple::new(py, outcome_names())?)?;
    m.add("SAMPLE_ERRORS", PyTuple::new(py, sample_error_names())?)?;
    m.add(
        "VARIANTS",
        PyTuple::new(py, triaid_filter::VARIANT_NAMES.iter().copied())?,
    )?;
    m.add(
        "SENSORS",
        PyTuple::new(py, triaid_filter::Sensor::NAMES.iter().copied())?,
    )?;
    Ok(())
}
