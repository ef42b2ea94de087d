//! Mahony's explicit complementary filter ([`Mahony`]).

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{so3, ImuSample, Real};

use super::{fresh_status, fused_zero, mag_reference, InitConfig};
use crate::common::{check_max_dt, check_sample};
use crate::{AttitudeFilter, FilterError, StepStatus};

/// `R(q)ᵀ d` for a nav-frame vector `d`: the same direction in the body frame.
#[inline]
fn to_body<T: Real>(q: &UnitQuaternion<T>, d: &Vector3<T>) -> Vector3<T> {
    q.inverse_transform_vector(d)
}

/// Configuration of [`Mahony`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct MahonyConfig<T> {
    /// Proportional gain, rad/s per unit of the cross-product error. Default 1.
    pub kp: T,
    /// Integral gain (bias estimation), rad/s² per unit error. Default 0.3.
    pub ki: T,
    /// Initialisation.
    pub init: InitConfig<T>,
    /// Longest accepted step, s; `None` for no limit. Default 1 s.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub max_dt: Option<f64>,
}

impl<T: Real> Default for MahonyConfig<T> {
    fn default() -> Self {
        Self {
            kp: T::lit(1.0),
            ki: T::lit(0.3),
            init: InitConfig::default(),
            max_dt: Some(1.0),
        }
    }
}

/// Mahony's explicit complementary filter: `omega + kp e + ki ∫e`, with `e` the sum of the
/// cross products of measured and estimated directions, time step from the timestamps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mahony<T: Real> {
    config: MahonyConfig<T>,
    q: Option<UnitQuaternion<T>>,
    integral: Vector3<T>,
    last_t: Option<f64>,
    gap: crate::common::Gap,
    status: StepStatus<T>,
}

impl<T: Real> Mahony<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: MahonyConfig<T>) -> Result<Self, FilterError> {
        config.init.validate()?;
        crate::common::check_non_negative(config.kp, "kp")?;
        crate::common::check_non_negative(config.ki, "ki")?;
        check_max_dt(config.max_dt)?;
        Ok(Self {
            config,
            q: None,
            integral: Vector3::zeros(),
            last_t: None,
            gap: crate::common::Gap::default(),
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for Mahony<T> {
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
        let dt = check_sample(sample, self.last_t, self.config.max_dt)?;
        let (Some(q), Some(dt)) = (self.q, dt) else {
            self.q = Some(self.config.init.initial(sample)?);
            self.last_t = Some(sample.t);
            self.status = fresh_status(sample.t);
            return Ok(&self.status);
        };
        self.status = fresh_status(sample.t);
        let a = sample.accel.normalize();
        let mut e = a.cross(&to_body(&q, &Vector3::z()));
        self.status.gravity = Some(fused_zero());
        if let (true, Some(m)) = (self.config.init.use_magnetometer, sample.mag) {
            let m = m.normalize();
            e += m.cross(&to_body(&q, &mag_reference(&q, &m)));
            self.status.heading = Some(fused_zero());
        }
        let dt_t = T::lit(dt);
        self.integral += e * (self.config.ki * dt_t);
        let rate = gyro + e * self.config.kp + self.integral;
        self.q = Some(UnitQuaternion::new_normalize(
            (q * so3::exp(&(rate * dt_t))).into_inner(),
        ));
        self.last_t = Some(sample.t);
        self.status.gyro = Some(fused_zero());
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.q
    }

    fn gyro_bias(&self) -> Option<Vector3<T>> {
        self.q.map(|_| -self.integral)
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
