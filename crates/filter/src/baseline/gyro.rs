//! Gyro dead reckoning ([`GyroFilter`]), with the bias optionally taken from the initial rest.

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{so3, GyroConfig, GyroIncrements, ImuSample, IncrementSource, Real};

use super::{fresh_status, fused_zero, InitConfig};
use crate::common::{check_max_dt, check_positive, check_sample, require_gyro, Gap};
use crate::{AttitudeFilter, FilterError, StepStatus};

/// Configuration of [`GyroFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct GyroFilterConfig<T> {
    /// Gyro increments (integration rule, noise density, longest step).
    pub gyro: GyroConfig<T>,
    /// Initialisation.
    pub init: InitConfig<T>,
    /// Bias from the initial rest: when the sensor is detected at rest from the first sample
    /// on (see the `rest_*` fields) for at least `min_rest`, the mean rate is taken as the
    /// bias and the attitude is re-initialised from the mean accelerometer and magnetometer
    /// vectors, refined while the rest lasts, for at most this long (s). Without such a rest
    /// (motion from the start) the bias stays zero and the attitude is the first sample's:
    /// a bias is never estimated from motion. `None`: no bias. Default 20 s.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub initial_rest: Option<f64>,
    /// Largest rate (norm), rad/s, counted as rest. Default 5 deg/s.
    pub rest_rate: T,
    /// Shortest initial rest from which the bias is taken, s. Default 1 s.
    pub min_rest: f64,
    /// At rest every rate stays within this distance (norm, rad/s) of the mean rate of the
    /// rest so far (a steady rate: the bias plus noise). Default 1.5 deg/s.
    pub rest_gyro_tolerance: T,
    /// At rest every specific force stays within this distance (norm, m/s²) of the mean of
    /// the rest so far. Default 0.5 m/s² (about 3 deg of tilt).
    pub rest_accel_tolerance: T,
    /// At rest every fresh magnetometer value stays within this fraction of the field norm
    /// of the mean of the rest so far (unitless). Default 0.15 (about 9 deg: single values are
    /// noisy, and the early means average few of them; 0.05 ended BROAD's rests early).
    pub rest_mag_tolerance: T,
}

impl<T: Real> Default for GyroFilterConfig<T> {
    fn default() -> Self {
        Self {
            gyro: GyroConfig::default(),
            init: InitConfig::default(),
            initial_rest: Some(20.0),
            rest_rate: T::lit(5f64.to_radians()),
            min_rest: 1.0,
            rest_gyro_tolerance: T::lit(1.5f64.to_radians()),
            rest_accel_tolerance: T::lit(0.5),
            rest_mag_tolerance: T::lit(0.15),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct RestAverage<T: Real> {
    start: f64,
    n: usize,
    gyro: Vector3<T>,
    accel: Vector3<T>,
    mag_n: usize,
    mag: Vector3<T>,
}

/// Gyro dead reckoning: `q <- q Exp((omega - b) dt)`, initialised by TRIAD, with the bias
/// optionally taken from the initial rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroFilter<T: Real> {
    config: GyroFilterConfig<T>,
    source: GyroIncrements<T>,
    q: Option<UnitQuaternion<T>>,
    bias: Vector3<T>,
    rest: Option<RestAverage<T>>,
    last_t: Option<f64>,
    gap: Gap,
    status: StepStatus<T>,
}

impl<T: Real> GyroFilter<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: GyroFilterConfig<T>) -> Result<Self, FilterError> {
        config.init.validate()?;
        check_max_dt(config.gyro.max_dt)?;
        check_positive(config.rest_rate, "rest_rate")?;
        if !(config.min_rest >= 0.0 && config.min_rest.is_finite()) {
            return Err(crate::common::invalid(
                "min_rest",
                "must be finite and >= 0",
            ));
        }
        check_positive(config.rest_gyro_tolerance, "rest_gyro_tolerance")?;
        check_positive(config.rest_accel_tolerance, "rest_accel_tolerance")?;
        check_positive(config.rest_mag_tolerance, "rest_mag_tolerance")?;
        if let Some(r) = config.initial_rest {
            check_positive(r, "initial_rest")?;
        }
        Ok(Self {
            config,
            source: GyroIncrements::new(config.gyro)?,
            q: None,
            bias: Vector3::zeros(),
            rest: None,
            last_t: None,
            gap: Gap::default(),
            status: StepStatus::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GyroFilterConfig<T> {
        &self.config
    }
}

impl<T: Real> AttitudeFilter<T> for GyroFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        // Before the gap test: a sample this filter cannot use does not reset it.
        let gyro = require_gyro(sample)?;
        // The data resume after a gap: the filter restarts from this sample, or, when it
        // cannot start from it, is left as it was, to restart at the next.
        let (last_t, max_dt) = (self.last_t, self.config.gyro.max_dt);
        if let Some(r) =
            crate::common::restart_after_gap(self, |f| &mut f.gap, last_t, max_dt, sample)
        {
            r?;
            return Ok(&self.status);
        }
        check_sample(sample, self.last_t, self.config.gyro.max_dt)?;
        let Some(q) = self.q else {
            let q0 = self.config.init.initial(sample)?;
            self.source.push(sample)?;
            self.q = Some(q0);
            self.last_t = Some(sample.t);
            self.rest = self.config.initial_rest.map(|_| RestAverage {
                start: sample.t,
                n: 1,
                gyro,
                accel: sample.accel,
                mag_n: usize::from(sample.mag.is_some()),
                mag: sample.mag.unwrap_or_else(Vector3::zeros),
            });
            self.status = fresh_status(sample.t);
            return Ok(&self.status);
        };
        let inc = self.source.push(sample)?;
        self.last_t = Some(sample.t);
        self.status = fresh_status(sample.t);
        // Initial rest: average while the sensor is still; once the rest has lasted
        // `min_rest`, take the bias and re-initialise. Motion ends it for good.
        if let (Some(r), Some(window)) = (self.rest.as_mut(), self.config.initial_rest) {
            let c = &self.config;
            let n = T::lit(r.n as f64);
            let mag_still = match (sample.mag, r.mag_n) {
                (Some(m), k) if k > 0 => {
                    let mean = r.mag / T::lit(k as f64);
                    (m - mean).norm() < c.rest_mag_tolerance * mean.norm()
                }
                _ => true,
            };
            let still = sample.t - r.start <= window
                && gyro.norm() < c.rest_rate
                && (gyro - r.gyro / n).norm() < c.rest_gyro_tolerance
                && (sample.accel - r.accel / n).norm() < c.rest_accel_tolerance
                && mag_still;
            if !still {
                self.rest = None;
            } else {
                r.n += 1;
                r.gyro += gyro;
                r.accel += sample.accel;
                if let Some(m) = sample.mag {
                    r.mag_n += 1;
                    r.mag += m;
                }
                if sample.t - r.start >= c.min_rest {
                    let n = T::lit(r.n as f64);
                    let mean = ImuSample {
                        t: sample.t,
                        gyro: Some(Vector3::zeros()),
                        accel: r.accel / n,
                        mag: (r.mag_n > 0).then(|| r.mag / T::lit(r.mag_n as f64)),
                    };
                    if let Ok(q0) = c.init.initial(&mean) {
                        self.bias = r.gyro / n;
                        self.q = Some(q0);
                        self.status.at_rest = true;
                        return Ok(&self.status);
                    }
                }
            }
        }
        if let Some(inc) = inc {
            let dtheta = inc.dtheta - self.bias * inc.dt;
            self.q = Some(UnitQuaternion::new_normalize(
                (q * so3::exp(&dtheta)).into_inner(),
            ));
            self.status.gyro = Some(fused_zero());
        }
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.q
    }

    fn gyro_bias(&self) -> Option<Vector3<T>> {
        self.q.map(|_| self.bias)
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        self.config.init.use_magnetometer
    }

    fn reset(&mut self) {
        *self = Self {
            source: {
                let mut s = self.source;
                s.reset();
                s
            },
            q: None,
            bias: Vector3::zeros(),
            rest: None,
            last_t: None,
            status: StepStatus::default(),
            ..*self
        };
    }
}
