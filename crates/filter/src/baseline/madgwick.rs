//! Madgwick's gradient-descent AHRS ([`Madgwick`]) and its gradient.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

use super::{fresh_status, fused_zero, mag_reference, InitConfig};
use crate::common::check_max_dt;
use crate::{AttitudeFilter, FilterError, StepStatus};

/// Gradient, with respect to the quaternion's four coordinates, of `½|R(q)ᵀ d - s|²`
/// (`d` nav frame, `s` body frame, both unit). With `f = vec(q* d q) - s`, the derivative of
/// `vec(q* d q)` along the basis quaternion `e_i` is `2 vec(q* d e_i)`.
#[inline]
fn madgwick_gradient<T: Real>(
    q: &UnitQuaternion<T>,
    d: &Vector3<T>,
    s: &Vector3<T>,
) -> Quaternion<T> {
    let qc = q.quaternion().conjugate();
    let p = qc * Quaternion::from_imag(*d);
    let f = (p * q.quaternion()).imag() - s;
    let two = T::lit(2.0);
    // vec(p e_i) for the basis quaternions 1, i, j, k, written out (the products with the
    // basis' zeros and ones are exact, so this is the same arithmetic as the full products).
    let (w, x, y, z) = (p.w, p.i, p.j, p.k);
    let g0 = Vector3::new(x, y, z).dot(&f);
    let g1 = Vector3::new(w, z, -y).dot(&f);
    let g2 = Vector3::new(-z, w, x).dot(&f);
    let g3 = Vector3::new(y, -x, w).dot(&f);
    Quaternion::new(two * g0, two * g1, two * g2, two * g3)
}

/// Configuration of [`Madgwick`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct MadgwickConfig<T> {
    /// Gradient-descent gain beta, rad/s (the rate at which the quaternion is pulled towards the
    /// vector observations). Default 0.041 (the Python `ahrs` default).
    pub beta: T,
    /// Initialisation (TRIAD from the first sample; `use_magnetometer` also switches the
    /// magnetometer term on or off).
    pub init: InitConfig<T>,
    /// Longest accepted step, s; `None` for no limit. Default 1 s.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub max_dt: Option<f64>,
}

impl<T: Real> Default for MadgwickConfig<T> {
    fn default() -> Self {
        Self {
            beta: T::lit(0.041),
            init: InitConfig::default(),
            max_dt: Some(1.0),
        }
    }
}

/// Madgwick's gradient-descent AHRS, with the time step of each update taken from the
/// timestamps, initialised by TRIAD. The magnetometer term is used on fresh values only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Madgwick<T: Real> {
    config: MadgwickConfig<T>,
    q: Option<UnitQuaternion<T>>,
    last_t: Option<f64>,
    gap: crate::common::Gap,
    status: StepStatus<T>,
    /// Whether `status` already holds the record of a regular step (gyro and gravity fused,
    /// nothing else but the heading), so that a step only rewrites `t` and the heading.
    steady: bool,
    /// Smallest gradient norm that is followed, `sqrt(eps)`.
    min_gradient: T,
}

impl<T: Real> Madgwick<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: MadgwickConfig<T>) -> Result<Self, FilterError> {
        config.init.validate()?;
        crate::common::check_non_negative(config.beta, "beta")?;
        check_max_dt(config.max_dt)?;
        Ok(Self {
            config,
            q: None,
            last_t: None,
            gap: crate::common::Gap::default(),
            status: StepStatus::default(),
            steady: false,
            min_gradient: T::default_epsilon().sqrt(),
        })
    }
}

/// Validates a sample like `check_sample` (same checks, same order, same errors) and returns
/// the step and the accelerometer and magnetometer norms it computed on the way.
#[inline]
fn check_sample_norms<T: Real>(
    sample: &ImuSample<T>,
    previous_t: Option<f64>,
    max_dt: Option<f64>,
) -> Result<(Option<f64>, T, Option<T>), FilterError> {
    sample.check_gyro()?;
    let an = sample.check_accel()?;
    let mn = match sample.mag {
        Some(_) => Some(sample.check_mag()?.1),
        None => None,
    };
    let dt = crate::common::check_time_step(sample.t, previous_t, max_dt)?;
    Ok((dt, an, mn))
}

impl<T: Real> AttitudeFilter<T> for Madgwick<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        // Before the gap test: a sample this filter cannot use does not reset it.
        let gyro = crate::common::require_gyro(sample)?;
        // The data resume after a gap: the filter restarts from this sample, or, when it
        // cannot start from it, is left as it was, to restart at the next.
        let (last_t, max_dt) = (self.last_t, self.config.max_dt);
        if let Some(r) =
            crate::common::restart_after_gap(self, |f| &mut f.gap, last_t, max_dt, sample)
        {
            r?;
            return Ok(&self.status);
        }
        let (dt, an, mn) = check_sample_norms(sample, self.last_t, self.config.max_dt)?;
        let (Some(q), Some(dt)) = (self.q, dt) else {
            self.q = Some(self.config.init.initial(sample)?);
            self.last_t = Some(sample.t);
            self.status = fresh_status(sample.t);
            self.steady = false;
            return Ok(&self.status);
        };
        if !self.steady {
            self.status = fresh_status(sample.t);
            self.status.gravity = Some(fused_zero());
            self.status.gyro = Some(fused_zero());
            self.steady = true;
        }
        self.status.t = sample.t;
        // `v / |v|` with the norm the validation computed: the same as `normalize`.
        let a = sample.accel / an;
        let mut grad = madgwick_gradient(&q, &Vector3::z(), &a);
        let heading = match (self.config.init.use_magnetometer, sample.mag, mn) {
            (true, Some(m), Some(n)) => {
                let m = m / n;
                grad += madgwick_gradient(&q, &mag_reference(&q, &m), &m);
                true
            }
            _ => false,
        };
        if heading != self.status.heading.is_some() {
            self.status.heading = heading.then(fused_zero);
        }
        let half = T::lit(0.5);
        let mut qdot = q.quaternion() * Quaternion::from_imag(gyro) * half;
        let gn = grad.norm();
        // The step has the fixed size beta dt whatever the gradient's norm, so a gradient
        // made only of rounding (observation equal to prediction) must not be followed.
        if gn > self.min_gradient {
            qdot -= grad * (self.config.beta / gn);
        }
        let qn = q.quaternion() + qdot * T::lit(dt);
        self.q = Some(UnitQuaternion::new_normalize(qn));
        self.last_t = Some(sample.t);
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.q
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        self.config.init.use_magnetometer
    }

    fn reset(&mut self) {
        *self = Self::new(self.config).expect("configuration was validated");
    }
}
