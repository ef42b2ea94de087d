//! Pieces shared by the filters: configuration and sample checks, the low-pass coefficient,
//! the dip angle, and the initialisation by TRIAD.

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{
    ImuSample, MeasurementError, ObservationFrame, Real, References, Triad, TriadConfig,
};

use crate::{AttitudeFilter, FilterError};

pub(crate) fn invalid(field: &'static str, reason: &'static str) -> FilterError {
    FilterError::InvalidConfig { field, reason }
}

/// A setting is finite and so is its square (in its type: below about 1e154 in `f64`, 1e19
/// in `f32`): the filters square standard deviations, gains and times, and a square that
/// overflows would carry infinities, then NaN, into the state. A positive setting's square
/// must be positive too. No setting of a sensor's figures comes near either bound.
fn square_finite<T: Real>(x: T) -> bool {
    (x * x).is_finite()
}

pub(crate) fn check_positive<T: Real>(x: T, field: &'static str) -> Result<(), FilterError> {
    // (A positive setting whose square underflows to zero is a zero noise in the filters'
    // arithmetic: below about 1e-154 in `f64`, 1e-19 in `f32`.)
    if square_finite(x) && x > T::zero() && x * x > T::zero() {
        Ok(())
    } else {
        Err(invalid(
            field,
            "must be finite and positive (its square too)",
        ))
    }
}

pub(crate) fn check_non_negative<T: Real>(x: T, field: &'static str) -> Result<(), FilterError> {
    if square_finite(x) && x >= T::zero() {
        Ok(())
    } else {
        Err(invalid(
            field,
            "must be finite and non-negative (its square too)",
        ))
    }
}

pub(crate) fn check_positive_f64(x: f64, field: &'static str) -> Result<(), FilterError> {
    check_positive(x, field)
}

pub(crate) fn check_non_negative_f64(x: f64, field: &'static str) -> Result<(), FilterError> {
    check_non_negative(x, field)
}

/// The gyro value of a sample for a filter that needs it (not yet checked for finiteness:
/// [`check_sample`] does that); a sample without one is [`MeasurementError::MissingGyro`].
#[inline]
pub(crate) fn require_gyro<T: Real>(sample: &ImuSample<T>) -> Result<Vector3<T>, FilterError> {
    sample
        .gyro
        .ok_or(MeasurementError::MissingGyro { t: sample.t }.into())
}

/// Validates a whole sample (every present field) and its time against the previous accepted
/// sample; returns the step `dt` (s) when there was a previous sample.
pub(crate) fn check_sample<T: Real>(
    sample: &ImuSample<T>,
    previous_t: Option<f64>,
    max_dt: Option<f64>,
) -> Result<Option<f64>, FilterError> {
    sample.check_all()?;
    check_time_step(sample.t, previous_t, max_dt)
}

/// The time part of [`check_sample`]: `t` against the previous accepted sample; returns the
/// step `dt` (s) when there was a previous sample.
#[inline]
pub(crate) fn check_time_step(
    t: f64,
    previous_t: Option<f64>,
    max_dt: Option<f64>,
) -> Result<Option<f64>, FilterError> {
    let Some(p) = previous_t else { return Ok(None) };
    let dt = t - p;
    if !(dt > 0.0) {
        return Err(MeasurementError::NonIncreasingTime { t, previous: p }.into());
    }
    if let Some(m) = max_dt {
        if dt > m {
            return Err(MeasurementError::TimeJump { t, dt, max_dt: m }.into());
        }
    }
    Ok(Some(dt))
}

/// Validates an optional maximum step.
pub(crate) fn check_max_dt(max_dt: Option<f64>) -> Result<(), FilterError> {
    match max_dt {
        Some(m) if !(m.is_finite() && m > 0.0) => {
            Err(invalid("max_dt", "must be finite and positive"))
        }
        _ => Ok(()),
    }
}

/// The squared chord of a unit quaternion's rotation, rad²: `(2 sin(angle / 2))²`, four times
/// its vector part's squared norm; the squared angle to within `angle⁴ / 12`, with no
/// trigonometry (a step's rotation, or an error between two).
#[inline]
pub(crate) fn chord2<T: Real>(q: &UnitQuaternion<T>) -> T {
    T::lit(4.0) * q.imag().norm_squared()
}

/// First-order low-pass coefficient for a step `dt` and time constant `tau` (both s).
#[inline]
pub(crate) fn lowpass_alpha<T: Real>(dt: f64, tau: f64) -> T {
    T::lit(dt / (tau + dt))
}

/// [`MeanStart`] count once the low-pass has filled.
const FILLED: u32 = u32::MAX;

/// A first-order low-pass that starts as the plain mean of its inputs (the `n`-th weighs
/// `1 / n`) until its own coefficient weighs more: what it started from is then forgotten as
/// `1 / n`, not kept at weight `exp(-t / tau)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MeanStart {
    /// Inputs so far, while the mean weighs them; [`FILLED`] after.
    count: u32,
}

impl MeanStart {
    /// Started from one input.
    pub fn started() -> Self {
        Self { count: 1 }
    }

    /// Already filled: the plain low-pass.
    pub fn filled() -> Self {
        Self { count: FILLED }
    }

    /// The coefficient for the next input, given the low-pass's own `alpha`.
    #[inline]
    pub fn gain<T: Real>(&mut self, alpha: T) -> T {
        if self.count == FILLED {
            return alpha;
        }
        self.count += 1;
        let mean = T::one() / T::lit(f64::from(self.count));
        if mean > alpha {
            mean
        } else {
            self.count = FILLED;
            alpha
        }
    }
}

/// The dip (inclination, rad, positive when the field points down) of `mag` relative to the
/// up direction `up` (both body frame, any length).
#[inline]
pub(crate) fn dip_angle<T: Real>(up: &Vector3<T>, mag: &Vector3<T>) -> T {
    let s = -up.dot(mag) / (up.norm() * mag.norm());
    s.clamp(-T::one(), T::one()).asin()
}

/// What the first valid sample gives: the TRIAD attitude, its covariance and the solver
/// (with references whose dip is the one measured in that sample).
pub(crate) struct Initial<T: Real> {
    pub nav_from_body: UnitQuaternion<T>,
    pub covariance: nalgebra::Matrix3<T>,
    pub frame: ObservationFrame<T>,
    pub triad: Triad<T>,
}

/// TRIAD from one sample, with the reference field's dip taken from that sample (the
/// accelerometer anchor makes the result independent of it; the magnetometer anchor needs
/// it) and the given declination (rad).
pub(crate) fn initial_triad<T: Real>(
    sample: &ImuSample<T>,
    config: &TriadConfig<T>,
    declination: T,
) -> Result<Initial<T>, FilterError> {
    let (mag, _) = sample.check_mag().map_err(|e| match e {
        MeasurementError::MissingMagnetometer { .. } => {
            FilterError::NotInitialised("the first sample needs a fresh magnetometer value")
        }
        e => e.into(),
    })?;
    let frame = ObservationFrame::from_vectors(&sample.accel, &mag, config, sample.t)?;
    let dip = dip_angle(&sample.accel, &mag);
    let references = References::from_inclination_declination(dip, declination);
    let triad = Triad::new(*config, references)?;
    let sol = triad.solve_frame(&frame);
    Ok(Initial {
        nav_from_body: sol.nav_from_body,
        covariance: sol.covariance,
        frame,
        triad,
    })
}

/// What a filter remembers of a time jump (a step longer than its longest step), so that a
/// gap in the data restarts it instead of leaving it to refuse every later sample: the sample
/// after a jump is refused ([`MeasurementError::TimeJump`]) and its time kept; when the next
/// valid sample follows that time within the longest step, the data has resumed on the new
/// time base and the filter restarts from it. A single wild timestamp is refused and
/// forgotten: the sample after it continues the old time base.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Gap {
    after: Option<f64>,
}

/// The gap test of every filter, before it takes `sample`: when the sample resumes the data
/// after a gap, a reset copy of the filter takes it and replaces the filter, or, when the
/// copy refuses it, the filter is left as it was and the next sample that continues from it
/// restarts it (the copy is made only then). `Some` with the outcome when the sample resumed
/// the data (the caller returns it), `None` when it did not (the caller takes it as usual).
/// `gap` is the filter's gap state; `last_t` and `max_dt` its last time and longest step.
pub(crate) fn restart_after_gap<T: Real, F: AttitudeFilter<T> + Clone>(
    filter: &mut F,
    gap: fn(&mut F) -> &mut Gap,
    last_t: Option<f64>,
    max_dt: Option<f64>,
    sample: &ImuSample<T>,
) -> Option<Result<(), FilterError>> {
    let mut g = *gap(filter);
    if !g.resumes(sample, last_t, max_dt) {
        *gap(filter) = g;
        return None;
    }
    let mut fresh = filter.clone();
    fresh.reset();
    Some(match fresh.update(sample) {
        Ok(_) => {
            *filter = fresh;
            Ok(())
        }
        Err(e) => {
            *gap(filter) = Gap::retry_after(sample.t);
            Err(e)
        }
    })
}

impl Gap {
    /// After a sample at `t` that resumed the data but could not start the filter (which is
    /// then left as it was before it): the next sample that continues from `t` resumes again.
    pub fn retry_after(t: f64) -> Self {
        Self { after: Some(t) }
    }

    /// Whether `sample` resumes the data after a gap (the caller resets the filter before
    /// taking it), given the last accepted time and the longest step.
    pub fn resumes<T: Real>(
        &mut self,
        sample: &ImuSample<T>,
        last_t: Option<f64>,
        max_dt: Option<f64>,
    ) -> bool {
        let (Some(last), Some(max)) = (last_t, max_dt) else {
            return false;
        };
        let jump = sample.t - last > max;
        if !jump || sample.check_all().is_err() {
            if !jump {
                self.after = None;
            }
            return false;
        }
        match self.after {
            Some(a) if sample.t > a && sample.t - a <= max => {
                self.after = None;
                true
            }
            _ => {
                self.after = Some(sample.t);
                false
            }
        }
    }
}
