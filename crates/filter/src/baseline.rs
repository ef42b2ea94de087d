//! The baseline filters: gyro dead reckoning, TRIAD per sample, integrated TRIAID, Madgwick
//! and Mahony.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{
    so3, tilt_angles, GyroConfig, GyroIncrements, ImuSample, IncrementSource, Real, Triad,
    TriadConfig, Triaid, TriaidConfig,
};

use crate::common::{check_max_dt, check_positive, check_sample, initial_triad, Initial};
use crate::{AttitudeFilter, FilterError, FusionOutcome, StepStatus};

fn fused_zero<T: Real>() -> FusionOutcome<T> {
    FusionOutcome::Fused {
        innovation: Vector3::zeros(),
        innovation_variance: Vector3::zeros(),
        test_ratio: T::zero(),
    }
}

fn fresh_status<T: Real>(t: f64) -> StepStatus<T> {
    StepStatus {
        t,
        initialised: true,
        ..StepStatus::default()
    }
}

/// Initialisation shared by the baselines: TRIAD from the first sample with a fresh
/// magnetometer value, or the accelerometer tilt with zero yaw without a magnetometer.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct InitConfig<T> {
    /// TRIAD settings (anchor, minimum angle, noise models). Default [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Magnetic declination, rad, positive east (0: `+y` is magnetic north). Default 0.
    pub declination: T,
    /// Whether the magnetometer is used (for the initial heading). Default true.
    pub use_magnetometer: bool,
}

impl<T: Real> Default for InitConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            declination: T::zero(),
            use_magnetometer: true,
        }
    }
}

impl<T: Real> InitConfig<T> {
    fn validate(&self) -> Result<(), FilterError> {
        self.triad.validate()?;
        if !self.declination.is_finite() {
            return Err(crate::common::invalid("declination", "must be finite"));
        }
        Ok(())
    }

    fn initial(&self, sample: &ImuSample<T>) -> Result<UnitQuaternion<T>, FilterError> {
        if self.use_magnetometer {
            Ok(initial_triad(sample, &self.triad, self.declination)?.nav_from_body)
        } else {
            Ok(tilt_angles(&sample.accel).to_rotation())
        }
    }
}

// ---------------------------------------------------------------------------------------------
// gyro

/// Configuration of [`GyroFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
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
        check_sample(sample, self.last_t, self.config.gyro.max_dt)?;
        let Some(q) = self.q else {
            let q0 = self.config.init.initial(sample)?;
            self.source.push(sample)?;
            self.q = Some(q0);
            self.last_t = Some(sample.t);
            self.rest = self.config.initial_rest.map(|_| RestAverage {
                start: sample.t,
                n: 1,
                gyro: sample.gyro,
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
                && sample.gyro.norm() < c.rest_rate
                && (sample.gyro - r.gyro / n).norm() < c.rest_gyro_tolerance
                && (sample.accel - r.accel / n).norm() < c.rest_accel_tolerance
                && mag_still;
            if !still {
                self.rest = None;
            } else {
                r.n += 1;
                r.gyro += sample.gyro;
                r.accel += sample.accel;
                if let Some(m) = sample.mag {
                    r.mag_n += 1;
                    r.mag += m;
                }
                if sample.t - r.start >= c.min_rest {
                    let n = T::lit(r.n as f64);
                    let mean = ImuSample {
                        t: sample.t,
                        gyro: Vector3::zeros(),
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

// ---------------------------------------------------------------------------------------------
// triad

/// Configuration of [`TriadFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct TriadFilterConfig<T> {
    /// TRIAD settings. Default [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Magnetic declination, rad, positive east. Default 0.
    pub declination: T,
}

impl<T: Real> Default for TriadFilterConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            declination: T::zero(),
        }
    }
}

/// TRIAD per sample, from the current accelerometer and the last fresh magnetometer value.
/// The reference field's dip is taken from the first sample (it does not matter for the
/// accelerometer anchor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadFilter<T: Real> {
    config: TriadFilterConfig<T>,
    triad: Option<Triad<T>>,
    mag: Option<Vector3<T>>,
    solution: Option<(UnitQuaternion<T>, Matrix3<T>)>,
    last_t: Option<f64>,
    status: StepStatus<T>,
}

impl<T: Real> TriadFilter<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: TriadFilterConfig<T>) -> Result<Self, FilterError> {
        InitConfig {
            triad: config.triad,
            declination: config.declination,
            use_magnetometer: true,
        }
        .validate()?;
        Ok(Self {
            config,
            triad: None,
            mag: None,
            solution: None,
            last_t: None,
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for TriadFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        check_sample(sample, self.last_t, None)?;
        let triad = match self.triad {
            Some(t) => t,
            None => initial_triad(sample, &self.config.triad, self.config.declination)?.triad,
        };
        let mag = sample.mag.or(self.mag).ok_or(FilterError::NotInitialised(
            "the first sample needs a fresh magnetometer value",
        ))?;
        self.status = fresh_status(sample.t);
        match triad.solve(&sample.accel, &mag, sample.t) {
            Ok(s) => {
                self.solution = Some((s.nav_from_body, s.covariance));
                self.status.attitude = Some(FusionOutcome::Fused {
                    innovation: Vector3::zeros(),
                    innovation_variance: s.covariance.diagonal(),
                    test_ratio: T::zero(),
                });
            }
            Err(_) if self.solution.is_some() => {
                self.status.attitude = Some(FusionOutcome::Rejected {
                    reason: crate::RejectReason::Degenerate,
                    test_ratio: None,
                });
            }
            Err(e) => return Err(e.into()),
        }
        self.triad = Some(triad);
        self.mag = Some(mag);
        self.last_t = Some(sample.t);
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.solution.map(|s| s.0)
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.solution.map(|s| s.1)
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        *self = Self::new(self.config).expect("configuration was validated");
    }
}

// ---------------------------------------------------------------------------------------------
// triaid

/// Configuration of [`TriaidFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct TriaidFilterConfig<T> {
    /// The TRIAID source (TRIAD settings, extraction, longest span).
    pub triaid: TriaidConfig<T>,
    /// Magnetic declination for the initial TRIAD, rad, positive east. Default 0.
    pub declination: T,
}

impl<T: Real> Default for TriaidFilterConfig<T> {
    fn default() -> Self {
        Self {
            triaid: TriaidConfig::default(),
            declination: T::zero(),
        }
    }
}

/// Integrated TRIAID increments (the paper's Fig. 6): initialised by TRIAD, then
/// `q <- q Exp(dtheta)` for every TRIAID increment. With the exact extraction the product
/// telescopes to TRIAD of the latest frame; its covariance is then that frame's covariance
/// (the correlation of consecutive increments cancels exactly; summing the increments'
/// covariances as if independent would grow without bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriaidFilter<T: Real> {
    config: TriaidFilterConfig<T>,
    source: Triaid<T>,
    q: Option<UnitQuaternion<T>>,
    covariance: Matrix3<T>,
    last_t: Option<f64>,
    status: StepStatus<T>,
}

impl<T: Real> TriaidFilter<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: TriaidFilterConfig<T>) -> Result<Self, FilterError> {
        check_max_dt(config.triaid.max_dt)?;
        Ok(Self {
            config,
            source: Triaid::new(config.triaid)?,
            q: None,
            covariance: Matrix3::zeros(),
            last_t: None,
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for TriaidFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        check_sample(sample, self.last_t, None)?;
        let Some(q) = self.q else {
            let Initial {
                nav_from_body,
                covariance,
                ..
            } = initial_triad(sample, &self.config.triaid.triad, self.config.declination)?;
            let mut source = self.source;
            source.push(sample)?;
            self.source = source;
            self.q = Some(nav_from_body);
            self.covariance = covariance;
            self.last_t = Some(sample.t);
            self.status = fresh_status(sample.t);
            return Ok(&self.status);
        };
        let mut source = self.source;
        let inc = match source.push(sample) {
            Ok(inc) => inc,
            // A degenerate frame is skipped (the next increment spans it); bad data is an error.
            Err(triaid_measurement::MeasurementError::NearlyParallel { .. }) => None,
            Err(e) => return Err(e.into()),
        };
        self.source = source;
        self.last_t = Some(sample.t);
        self.status = fresh_status(sample.t);
        if let Some(inc) = inc {
            self.q = Some(UnitQuaternion::new_normalize(
                (q * so3::exp(&inc.dtheta)).into_inner(),
            ));
            if let Some(e) = inc.endpoints {
                self.covariance = e.end_covariance();
            }
            self.status.triaid = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
        }
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.q
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.q.map(|_| self.covariance)
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        *self = Self::new(self.config).expect("configuration was validated");
    }
}

// ---------------------------------------------------------------------------------------------
// Madgwick and Mahony

/// `R(q)ᵀ d` for a nav-frame vector `d`: the same direction in the body frame.
#[inline]
fn to_body<T: Real>(q: &UnitQuaternion<T>, d: &Vector3<T>) -> Vector3<T> {
    q.inverse_transform_vector(d)
}

/// The magnetic reference direction (unit, nav frame) that Madgwick and Mahony use: the
/// measured field rotated into the nav frame, with its horizontal part turned onto north:
/// `(0, |h_xy|, h_z)` (ENU). Written from the definition, so without the original C code's
/// factor-2 error.
#[inline]
fn mag_reference<T: Real>(q: &UnitQuaternion<T>, m_unit: &Vector3<T>) -> Vector3<T> {
    let h = q.transform_vector(m_unit);
    Vector3::new(T::zero(), (h.x * h.x + h.y * h.y).sqrt(), h.z)
}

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
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct MadgwickConfig<T> {
    /// Gradient-descent gain beta, rad/s (the rate at which the quaternion is pulled towards the
    /// vector observations). Default 0.041 (the Python `ahrs` default).
    pub beta: T,
    /// Initialisation (TRIAD from the first sample; `use_magnetometer` also switches the
    /// magnetometer term on or off).
    pub init: InitConfig<T>,
    /// Longest accepted step, s; `None` for no limit. Default 1 s.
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
        let mut qdot = q.quaternion() * Quaternion::from_imag(sample.gyro) * half;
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

/// Configuration of [`Mahony`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: Real + serde::Deserialize<'de>"
    ))
)]
pub struct MahonyConfig<T> {
    /// Proportional gain, rad/s per unit of the cross-product error. Default 1.
    pub kp: T,
    /// Integral gain (bias estimation), rad/s² per unit error. Default 0.3.
    pub ki: T,
    /// Initialisation.
    pub init: InitConfig<T>,
    /// Longest accepted step, s; `None` for no limit. Default 1 s.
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
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for Mahony<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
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
        let rate = sample.gyro + e * self.config.kp + self.integral;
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
