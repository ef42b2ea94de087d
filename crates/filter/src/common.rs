//! Pieces shared by the filters: sample checks, initialisation by TRIAD, rest detection,
//! and the magnetic reference with its disturbance test.

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{
    ImuSample, MeasurementError, ObservationFrame, Real, References, Triad, TriadConfig,
};

use crate::{FilterError, RejectReason};

pub(crate) fn invalid(field: &'static str, reason: &'static str) -> FilterError {
    FilterError::InvalidConfig { field, reason }
}

pub(crate) fn check_positive<T: Real>(x: T, field: &'static str) -> Result<(), FilterError> {
    if x.is_finite() && x > T::zero() {
        Ok(())
    } else {
        Err(invalid(field, "must be finite and positive"))
    }
}

pub(crate) fn check_non_negative<T: Real>(x: T, field: &'static str) -> Result<(), FilterError> {
    if x.is_finite() && x >= T::zero() {
        Ok(())
    } else {
        Err(invalid(field, "must be finite and non-negative"))
    }
}

pub(crate) fn check_positive_f64(x: f64, field: &'static str) -> Result<(), FilterError> {
    check_positive(x, field)
}

pub(crate) fn check_non_negative_f64(x: f64, field: &'static str) -> Result<(), FilterError> {
    check_non_negative(x, field)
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

/// First-order low-pass coefficient for a step `dt` and time constant `tau` (both s).
#[inline]
pub(crate) fn lowpass_alpha<T: Real>(dt: f64, tau: f64) -> T {
    T::lit(dt / (tau + dt))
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

/// Rest detection (as VQF does it): the gyro rate stays below a threshold and the
/// accelerometer stays close to its low-passed value, for a minimum time.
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
pub struct RestConfig<T> {
    /// Largest gyro rate at rest (norm of the low-passed rate minus the bias estimate), rad/s.
    /// Default 2 deg/s.
    pub gyro_threshold: T,
    /// Largest deviation of the accelerometer from its low-passed value at rest, m/s².
    /// Default 0.5 m/s².
    pub accel_threshold: T,
    /// Time the conditions must hold before rest is declared, s. Default 1.5 s.
    pub min_duration: f64,
    /// Time constant of the low-pass filters, s. Default 0.5 s.
    pub tau: f64,
    /// ESKF only: smallest rate, rad/s, that a zero-rate update may still take for the bias
    /// (model mismatch: bias instability). A zero-rate update is not fused when the low-passed
    /// bias-corrected rate is beyond the chi-square gate (99.9 %, 3 degrees of freedom) of the
    /// bias covariance plus the low-passed gyro noise plus this floor squared: a slow rotation
    /// below `gyro_threshold` (an aircraft rolling into a turn) is then not learnt as bias.
    /// `None` fuses every sample at rest. Default 0.05 deg/s.
    pub rate_floor: Option<T>,
    /// ESKF only: time over which the raw rates at rest are averaged into one zero-rate
    /// update, s (the mean over a time `T` measures the bias with variance `nd² / T`, the
    /// information of the samples fused one by one, for a bias constant over `T`). 0 fuses
    /// every sample. Default 0.1 s.
    pub period: f64,
}

impl<T: Real> Default for RestConfig<T> {
    fn default() -> Self {
        Self {
            gyro_threshold: T::lit(2f64.to_radians()),
            accel_threshold: T::lit(0.5),
            min_duration: 1.5,
            tau: 0.5,
            rate_floor: Some(T::lit(0.05f64.to_radians())),
            period: 0.1,
        }
    }
}

impl<T: Real> RestConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.gyro_threshold, "rest.gyro_threshold")?;
        check_positive(self.accel_threshold, "rest.accel_threshold")?;
        check_non_negative(self.min_duration, "rest.min_duration")?;
        check_non_negative_f64(self.period, "rest.period")?;
        if let Some(x) = self.rate_floor {
            check_non_negative(x, "rest.rate_floor")?;
        }
        check_positive_f64(self.tau, "rest.tau")
    }
}

/// The running state of rest detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RestDetector<T: Real> {
    gyro_lp: Option<Vector3<T>>,
    accel_lp: Option<Vector3<T>>,
    since: Option<f64>,
    pub at_rest: bool,
}

impl<T: Real> RestDetector<T> {
    /// The low-passed bias-corrected rate, rad/s, once fed.
    pub fn rate_lp(&self) -> Option<Vector3<T>> {
        self.gyro_lp
    }

    pub fn new() -> Self {
        Self {
            gyro_lp: None,
            accel_lp: None,
            since: None,
            at_rest: false,
        }
    }

    /// Feeds the bias-corrected rate (rad/s) and the specific force (m/s²) at time `t` after a
    /// step `dt` (s); returns whether the sensor is at rest.
    pub fn update(
        &mut self,
        cfg: &RestConfig<T>,
        t: f64,
        dt: f64,
        rate: &Vector3<T>,
        accel: &Vector3<T>,
    ) -> bool {
        let a = lowpass_alpha::<T>(dt, cfg.tau);
        let g = match self.gyro_lp {
            Some(g) => g + (rate - g) * a,
            None => *rate,
        };
        let f = match self.accel_lp {
            Some(f) => f + (accel - f) * a,
            None => *accel,
        };
        self.gyro_lp = Some(g);
        self.accel_lp = Some(f);
        let quiet = g.norm() < cfg.gyro_threshold
            && rate.norm() < cfg.gyro_threshold * T::lit(2.0)
            && (accel - f).norm() < cfg.accel_threshold;
        if quiet {
            let since = *self.since.get_or_insert(t);
            self.at_rest = t - since >= cfg.min_duration;
        } else {
            self.since = None;
            self.at_rest = false;
        }
        self.at_rest
    }
}

/// Magnetic disturbance detection against a reference (norm and dip) learned while the field is
/// undisturbed, re-learned when the field has changed for good.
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
pub struct MagDisturbanceConfig<T> {
    /// Largest relative deviation of the field norm from its reference (unitless, 0.05 = 5 %).
    /// Default 0.05: about three standard deviations of the norm of one sample of a 45 µT
    /// field with 0.7 µT noise per axis.
    pub norm_tolerance: T,
    /// Largest deviation of the dip from its reference, rad. Default 10 deg.
    pub dip_tolerance: T,
    /// Time constant with which the reference follows the undisturbed field, s. Default 20 s.
    pub reference_tau: f64,
    /// A new field that stays within the tolerances of itself (norm and dip) for this long,
    /// s, while in motion, replaces the reference. `None`: never re-learn. Default 20 s.
    pub relearn_after: Option<f64>,
    /// Time constant of the candidate reference while disturbed, s. Default 1 s.
    pub candidate_tau: f64,
}

impl<T: Real> Default for MagDisturbanceConfig<T> {
    fn default() -> Self {
        Self {
            norm_tolerance: T::lit(0.05),
            dip_tolerance: T::lit(10f64.to_radians()),
            reference_tau: 20.0,
            relearn_after: Some(20.0),
            candidate_tau: 1.0,
        }
    }
}

impl<T: Real> MagDisturbanceConfig<T> {
    pub(crate) fn validate(&self) -> Result<(), FilterError> {
        check_positive(self.norm_tolerance, "mag_disturbance.norm_tolerance")?;
        check_positive(self.dip_tolerance, "mag_disturbance.dip_tolerance")?;
        check_positive_f64(self.reference_tau, "mag_disturbance.reference_tau")?;
        check_positive_f64(self.candidate_tau, "mag_disturbance.candidate_tau")?;
        if let Some(r) = self.relearn_after {
            check_positive_f64(r, "mag_disturbance.relearn_after")?;
        }
        Ok(())
    }
}

/// The learned field: norm (magnetometer units) and dip (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldReference<T> {
    /// Field norm, magnetometer units (µT or unitless).
    pub norm: T,
    /// Dip, rad, positive downwards.
    pub dip: T,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MagGate<T: Real> {
    pub reference: Option<FieldReference<T>>,
    candidate: Option<(FieldReference<T>, f64)>,
    last_t: Option<f64>,
}

impl<T: Real> MagGate<T> {
    pub fn new() -> Self {
        Self {
            reference: None,
            candidate: None,
            last_t: None,
        }
    }

    fn within(
        cfg: &MagDisturbanceConfig<T>,
        r: &FieldReference<T>,
        norm: T,
        dip: T,
    ) -> Result<(), RejectReason> {
        if !((norm / r.norm - T::one()).abs() <= cfg.norm_tolerance) {
            return Err(RejectReason::FieldNorm);
        }
        if !((dip - r.dip).abs() <= cfg.dip_tolerance) {
            return Err(RejectReason::FieldDip);
        }
        Ok(())
    }

    /// Tests one fresh magnetometer value (norm, dip) at time `t`; `learn` allows the reference
    /// to follow (pass false when the dip itself is unreliable, e.g. under acceleration).
    pub fn test(
        &mut self,
        cfg: &MagDisturbanceConfig<T>,
        t: f64,
        norm: T,
        dip: T,
        learn: bool,
    ) -> Result<(), RejectReason> {
        let dt = self.last_t.map_or(0.0, |p| (t - p).max(0.0));
        self.last_t = Some(t);
        let Some(r) = self.reference else {
            self.reference = Some(FieldReference { norm, dip });
            return Ok(());
        };
        match Self::within(cfg, &r, norm, dip) {
            Ok(()) => {
                self.candidate = None;
                if learn {
                    let a = lowpass_alpha::<T>(dt, cfg.reference_tau);
                    self.reference = Some(FieldReference {
                        norm: r.norm + (norm - r.norm) * a,
                        dip: r.dip + (dip - r.dip) * a,
                    });
                }
                Ok(())
            }
            Err(reason) => {
                if let Some(relearn) = cfg.relearn_after {
                    match self.candidate {
                        Some((c, since)) if Self::within(cfg, &c, norm, dip).is_ok() => {
                            let a = lowpass_alpha::<T>(dt, cfg.candidate_tau);
                            let c = FieldReference {
                                norm: c.norm + (norm - c.norm) * a,
                                dip: c.dip + (dip - c.dip) * a,
                            };
                            if t - since >= relearn {
                                self.reference = Some(c);
                                self.candidate = None;
                                return Ok(());
                            }
                            self.candidate = Some((c, since));
                        }
                        _ => self.candidate = Some((FieldReference { norm, dip }, t)),
                    }
                }
                Err(reason)
            }
        }
    }
}
