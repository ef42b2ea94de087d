//! The error-state Kalman filter.
//!
//! # State
//! - Nominal: `nav_from_body` (unit quaternion), gyro bias `b` (rad/s, body), and the anchor
//!   `nav_from_triad` (the orientation of the TRIAD reference frame in the nav frame, see
//!   below).
//! - Error (12, with named slices [`ATT`], [`BIAS`], [`ANCHOR`], [`FRAME`]):
//!   body-frame attitude error `q_true = q * Exp(dtheta)`, bias error `b_true = b + db`,
//!   nav-frame anchor error `C_true = Exp(dc) C`, and the error of the last TRIAD frame used for
//!   propagation (only with TRIAID propagation).
//!
//! # TRIAID increments and their correlation
//! A TRIAD frame at sample `n` is `M_n = R_nᵀ C` (`R_n = nav_from_body`, `C = nav_from_triad`)
//! observed with an independent error `delta_n` (`M̃_n = Exp(delta_n) M_n`). A TRIAID increment
//! is `dA_n = M̃_n M̃_{n-1}ᵀ`: its error `delta_n - dA_n delta_{n-1}` shares `delta_{n-1}` with
//! the previous increment. The filter treats this exactly, in two ways:
//! - **TRIAID as a measurement (with gyro propagation).** The sequence of increments carries
//!   exactly the information of the frames with `C` unknown. So the filter keeps `C` in the
//!   state (initialised from the first frame, `C = R_0 M̃_0`, with its prior) and fuses each
//!   frame `M̃_n` against the prediction `R̂_nᵀ Ĉ`, innovation `Log(M̃_n M̂_nᵀ) ≈ delta_n -
//!   dtheta + R̂ᵀ dc`. Each frame's error is then white: no correlation is neglected. A small
//!   random walk on the heading of `C` (`anchor_heading_random_walk`) lets TRIAID follow a field
//!   whose direction changes for good.
//! - **TRIAID as the propagation (no gyro).** The last frame's error is kept in the state
//!   ([`FRAME`]): with `dA` the measured increment,
//!   `dtheta_n = dA (dtheta_{n-1} - delta_{n-1}) + delta_n`, `delta_{n-1}` the [`FRAME`]
//!   slice, and the new frame error `delta_n` enters both slices. [`TriaidCorrelation::Independent`] instead adds the increment's eq. 14
//!   covariance as white process noise (overconfident; for comparison only).
//!
//! # Gravity
//! The accelerometer is low-passed in the body frame, with the past samples rotated into the
//! current body frame by the bias-corrected increments (equivalent to VQF's low-pass in an
//! almost-inertial frame): linear accelerations average out over the time constant (velocity
//! stays bounded), while rotations do not blur the vector. The direction of the filtered vector
//! is fused as a 2-D tilt observation. Its dependence on the bias estimate (the past samples
//! were rotated with it) is tracked as a 3x3 sensitivity and enters the observation Jacobian,
//! and a bias correction re-expresses the filtered vector. Optional, off by default because
//! they made BROAD worse: a norm gate on the samples fed to the low-pass (leaving samples out
//! breaks the averaging: on the fast-translation trial a 0.3 gate gave 34.7 deg inclination RMSE
//! instead of 0.5), and a noise that grows with the recent linear acceleration.
//!
//! The filtered vector is fused every sample although its noise is correlated in time, so each
//! update uses the *white-equivalent* variance of that noise: for a first-order low-pass with
//! retention `k` per step, whose noise has variance `v` (in units of one raw sample's), the
//! error shared by consecutive updates is counted once when the update's variance is
//! `v (1 + k) / (1 - k)` raw-sample variances (the variance of the mean of `n` samples of such
//! a process is that over `n`). `v` is tracked from the start, `v <- k² v + (1 - k)²`, from 1
//! (the low-pass starts at the first sample). Once the low-pass has filled (a few `tau`)
//! the factor is 1 and the update weighs like one raw sample; right after the start it is
//! about `2 tau / dt`: the first sample's noise stays in the filtered vector for `tau`, and
//! fusing it hundreds of times at the raw variance made the filter overconfident (a mean NEES
//! of 7 instead of 3 after 30 s on the consistency test, 19 without TRIAID, and a bias NEES
//! of 38; with the factor 2.6 and 2.7, bias 2.7).
//!
//! Sustained accelerations (an aircraft's take-off roll, a coordinated turn) outlast the
//! low-pass; an opt-in detector ([`ExternalAccelerationConfig`]) compares the filtered
//! direction with the gyro-propagated prediction and stops the update while they disagree.
//! Zero-rate updates at rest are not fused when the low-passed rate shows a rotation beyond
//! the bias uncertainty ([`RestConfig::rate_floor`]), so that a slow roll into a turn is not
//! learnt as bias.
//!
//! # Magnetometer
//! Heading only: the innovation is the angle, about the nav vertical, between the measured field
//! rotated into the nav frame and magnetic north; the gain is projected so that the correction
//! rotates the estimate only about the vertical and leaves the bias alone, so a disturbance can
//! never tilt it (the Joseph form keeps the covariance right for the projected gain). The same
//! projection applies to the heading component of TRIAD frame innovations. Fresh values only. A disturbance is detected from the field
//! norm and dip against a reference learned while undisturbed and re-learned when a new field
//! stays stable (see [`MagDisturbanceConfig`]).

use nalgebra::{Matrix2, Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector2, Vector3};
use triaid_measurement::{
    so3, AngularIncrement, GyroConfig, GyroIncrements, ImuSample, IncrementSource,
    MeasurementError, ObservationFrame, Real, TriadConfig, Triaid, TriaidConfig, VectorNoise,
};

use crate::common::{
    check_max_dt, check_non_negative, check_positive, check_positive_f64, check_sample, dip_angle,
    initial_triad, invalid, lowpass_alpha, MagDisturbanceConfig, MagGate, RestConfig, RestDetector,
};
use crate::{AttitudeFilter, FilterError, FusionOutcome, RejectReason, StepStatus};

/// Number of error-state components.
pub const N: usize = 12;
/// Body-frame attitude error, rad.
pub const ATT: usize = 0;
/// Gyro bias error, rad/s, body frame.
pub const BIAS: usize = 3;
/// Anchor (TRIAD reference frame) error, rad, nav frame.
pub const ANCHOR: usize = 6;
/// Error of the last TRIAD frame used for propagation, rad, body frame at that frame.
pub const FRAME: usize = 9;

type Cov<T> = SMatrix<T, N, N>;

/// Time constant of the accelerometer low-pass when the gravity observation does not set one, s.
const DEFAULT_ACCEL_TAU: f64 = 3.0;
type StateVec<T> = SVector<T, N>;

/// Which increments propagate the nominal state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Propagation {
    /// Gyro increments (the default); TRIAID, if enabled, is a measurement.
    #[default]
    Gyro,
    /// TRIAID increments (no gyro); the gyro is not used at all.
    Triaid,
}

/// How consecutive TRIAID increments, which share a frame, are treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum TriaidCorrelation {
    /// Exactly: the shared frame error (or the anchor) is in the state (the default).
    #[default]
    Exact,
    /// As if independent (only with TRIAID propagation): the covariance is overconfident.
    /// For comparison only.
    Independent,
}

/// TRIAID settings of the ESKF.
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
pub struct TriaidFusionConfig<T> {
    /// TRIAD frame construction (anchor, minimum angle, sensor noise). Default
    /// [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Treatment of the correlation. Default exact.
    pub correlation: TriaidCorrelation,
    /// Factor on each frame's covariance (unitless, >= 1). Use 2 when the same samples are
    /// also fused as gravity and heading observations, so that their information is not
    /// counted twice. Default 1.
    pub noise_scale: T,
    /// Chi-square gate on the 3-D frame innovation (squared Mahalanobis distance); `None`
    /// disables it. Default 16.3 (99.9 % for 3 degrees of freedom).
    pub gate: Option<T>,
    /// External-acceleration test: a frame is not fused when its accelerometer direction is
    /// more than this angle (rad) away from the low-passed accelerometer (rotated into the
    /// same body frame by the gyro). Sensor data against sensor data, so the test does not
    /// depend on the estimate. `None` disables it. Default `None`.
    pub max_accel_deviation: Option<T>,
}

impl<T: Real> Default for TriaidFusionConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            correlation: TriaidCorrelation::Exact,
            noise_scale: T::one(),
            gate: Some(T::lit(16.27)),
            max_accel_deviation: None,
        }
    }
}

/// Gravity (accelerometer) observation settings.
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
pub struct GravityConfig<T> {
    /// Time constant of the low-pass (in the gyro-rotated body frame), s; `None` fuses each
    /// raw sample. Default 3 s (VQF's `tauAcc`).
    pub tau: Option<f64>,
    /// Standard deviation of the observed up direction per tilt axis, rad, for each fused
    /// sample (sensor noise and model mismatch). Default 0.01 rad.
    pub noise_std: T,
    /// Growth of the noise with the recent linear acceleration: the standard deviation becomes
    /// `noise_std + acceleration_gain * |a_lin| / g`, with `|a_lin|` the low-passed norm of the
    /// measured minus the predicted specific force (unitless factor). Default 0 (the low-pass
    /// already removes the linear acceleration; on BROAD any positive gain made it worse).
    pub acceleration_gain: T,
    /// Time constant of the linear-acceleration estimate, s. Default 1 s.
    pub acceleration_tau: f64,
    /// Samples with `||a| - g| / g` above this are not fed to the low-pass (unitless); `None`
    /// feeds every sample. Default `None`: leaving samples out breaks the averaging of the
    /// linear acceleration (on BROAD's fast translations a 0.3 gate makes the inclination error
    /// 30 times worse), and short impacts average out anyway.
    pub norm_gate: Option<T>,
    /// Chi-square gate on the 2-D innovation; `None` disables it. Default `None`.
    pub gate: Option<T>,
    /// Detection of sustained external acceleration (longer than the low-pass averages out),
    /// only with a low-pass; `None` disables it. Default `None`: with
    /// [`ExternalAccelerationConfig::default`] the simulated aircraft flight improves from 9.3
    /// to 3.7 deg inclination RMSE, but on BROAD the real gyro-propagated tilt drifts faster
    /// than the covariance says (scale errors, bias changes), the detector then mistakes the
    /// drift for acceleration, and the mean inclination grows from 0.68 to 0.87 deg (trials
    /// 15, 28, 30); a widening gate and a norm confirmation did not close the gap.
    pub external_acceleration: Option<ExternalAccelerationConfig<T>>,
}

impl<T: Real> Default for GravityConfig<T> {
    fn default() -> Self {
        Self {
            tau: Some(3.0),
            noise_std: T::lit(0.01),
            acceleration_gain: T::zero(),
            acceleration_tau: 1.0,
            norm_gate: None,
            gate: None,
            external_acceleration: None,
        }
    }
}

/// Sustained external acceleration (opt-in, see [`GravityConfig::external_acceleration`]):
/// the low-passed accelerometer direction is compared with
/// the up direction predicted by the gyro-propagated attitude, and the gravity observation
/// (and the TRIAD frames) are not fused while the angle exceeds
/// `floor + sigmas * sqrt(tilt variance of the prediction + noise left in the low-pass)`.
/// An acceleration that lasts longer than the low-pass tilts the filtered vector by
/// `atan(|a_lin| / g)` (9 deg at 1.6 m/s²; the bank angle in a coordinated turn), while the
/// gyro keeps the prediction within a fraction of a degree per minute. The gate widens during
/// a rejection by the unmodelled gyro errors (scale error times the rotation measured,
/// bias instability times the time). The rejection is bounded in time so that a truly wrong
/// attitude recovers. Rejections are reported as [`RejectReason::ExternalAcceleration`] (the
/// TRIAD frames are rejected with it).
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
pub struct ExternalAccelerationConfig<T> {
    /// Angle always accepted (model mismatch: gyro scale errors, accelerations the low-pass
    /// has not averaged out yet), rad. Default 2 deg.
    pub floor: T,
    /// Width of the statistical part of the gate, standard deviations (unitless). Default 3.
    pub sigmas: T,
    /// Longest continuous rejection, s: after it, the observation is fused again, without the
    /// test, until the angle is back within the gate. Default 60 s.
    pub max_rejection: f64,
    /// Unmodelled relative rate error (scale factor, misalignment) allowed for in the gate,
    /// unitless: the gate widens by this times the rotation angle the gyro has measured since
    /// the observation was last fused, so that after fast rotations a drifted estimate is
    /// corrected rather than taken for an acceleration. Default 0.02.
    pub gyro_scale_error: T,
    /// Unmodelled bias instability allowed for in the gate, rad/s: the gate widens by this
    /// times the time since the observation was last fused. Default 0.05 deg/s.
    pub bias_instability: T,
    /// Confirmation by the norm: an angle beyond the gate counts as acceleration only when
    /// the low-passed vector's norm is also more than this fraction away from the gravity
    /// learned at rest (unitless; a coordinated turn at 12 deg bank gives 2.2 %, 1.6 m/s²
    /// forward 1.3 %; a drifted attitude changes nothing); `None`: the angle alone decides.
    /// Default `None`.
    pub norm_tolerance: Option<T>,
}

impl<T: Real> Default for ExternalAccelerationConfig<T> {
    fn default() -> Self {
        Self {
            floor: T::lit(2f64.to_radians()),
            sigmas: T::lit(3.0),
            max_rejection: 60.0,
            gyro_scale_error: T::lit(0.02),
            bias_instability: T::lit(0.05f64.to_radians()),
            norm_tolerance: None,
        }
    }
}

/// Heading (magnetometer) observation settings.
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
pub struct HeadingConfig<T> {
    /// Magnetometer white noise, standard deviation per axis, magnetometer units (µT).
    /// Default 0.7 µT.
    pub mag_noise_std: T,
    /// Extra heading noise (model mismatch), standard deviation, rad. Default 0.02 rad.
    pub noise_floor: T,
    /// Chi-square gate on the 1-D innovation; `None` disables it. Default `None`.
    pub gate: Option<T>,
}

impl<T: Real> Default for HeadingConfig<T> {
    fn default() -> Self {
        Self {
            mag_noise_std: T::lit(0.7),
            noise_floor: T::lit(0.02),
            gate: None,
        }
    }
}

/// Configuration of [`Eskf`].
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
pub struct EskfConfig<T> {
    /// Which increments propagate. Default gyro.
    pub propagation: Propagation,
    /// Gyro increments; `noise_density` is the angle random walk, rad/s/√Hz.
    /// Default: rectangular, 0.01 deg/s/√Hz, longest step 1 s.
    pub gyro: GyroConfig<T>,
    /// Gyro bias random walk, rad/s²/√Hz. Default 2e-5.
    pub bias_random_walk: T,
    /// Relative rate error (scale factor and misalignment), standard deviation, unitless: each
    /// gyro increment adds `(gyro_scale_std |dtheta|)²` rad² of attitude variance per axis, so
    /// fast rotations make the filter trust its vector observations sooner. Default 0.
    pub gyro_scale_std: T,
    /// Initial bias standard deviation per axis, rad/s. Default 0.5 deg/s.
    pub initial_bias_std: T,
    /// Initial standard deviation of the TRIAD reference heading (the anchor), rad.
    /// Default 0.05 rad.
    pub anchor_heading_std: T,
    /// Random walk of the anchor heading, rad/√s. Default 0.
    pub anchor_heading_random_walk: T,
    /// TRIAID: a measurement with gyro propagation, or the propagation source. `None` when not
    /// used (only valid with gyro propagation). Default `None`.
    pub triaid: Option<TriaidFusionConfig<T>>,
    /// Gravity observation; `None` disables it. Default on.
    pub gravity: Option<GravityConfig<T>>,
    /// Heading observation; `None` disables it. Default on.
    pub heading: Option<HeadingConfig<T>>,
    /// Rest detection with zero-rate updates; `None` disables it. Default on.
    pub zero_rate: Option<RestConfig<T>>,
    /// Magnetic disturbance detection, applied to every fresh magnetometer value before it is
    /// used (heading observation and TRIAID frames).
    pub mag_disturbance: MagDisturbanceConfig<T>,
    /// Magnetic declination, rad, positive east (0: `+y` is magnetic north). Default 0.
    pub declination: T,
    /// TRIAD settings of the initialisation. Default [`TriadConfig::default`] with the
    /// magnetometer noise of `heading`.
    pub init: TriadConfig<T>,
}

impl<T: Real> Default for EskfConfig<T> {
    fn default() -> Self {
        Self {
            propagation: Propagation::Gyro,
            gyro: GyroConfig {
                noise_density: T::lit(0.01f64.to_radians()),
                ..GyroConfig::default()
            },
            bias_random_walk: T::lit(2e-5),
            gyro_scale_std: T::zero(),
            initial_bias_std: T::lit(0.5f64.to_radians()),
            anchor_heading_std: T::lit(0.05),
            anchor_heading_random_walk: T::zero(),
            triaid: None,
            gravity: Some(GravityConfig::default()),
            heading: Some(HeadingConfig::default()),
            zero_rate: Some(RestConfig::default()),
            mag_disturbance: MagDisturbanceConfig::default(),
            declination: T::zero(),
            init: TriadConfig {
                mag_noise: VectorNoise::white(T::lit(0.7)),
                ..TriadConfig::default()
            },
        }
    }
}

impl<T: Real> EskfConfig<T> {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), FilterError> {
        GyroIncrements::new(self.gyro)?;
        check_non_negative(self.bias_random_walk, "bias_random_walk")?;
        check_non_negative(self.gyro_scale_std, "gyro_scale_std")?;
        check_non_negative(self.initial_bias_std, "initial_bias_std")?;
        check_non_negative(self.anchor_heading_std, "anchor_heading_std")?;
        check_non_negative(
            self.anchor_heading_random_walk,
            "anchor_heading_random_walk",
        )?;
        check_max_dt(self.gyro.max_dt)?;
        self.init.validate()?;
        if !self.declination.is_finite() {
            return Err(invalid("declination", "must be finite"));
        }
        match (&self.triaid, self.propagation) {
            (None, Propagation::Triaid) => {
                return Err(invalid("triaid", "is required for TRIAID propagation"))
            }
            (Some(c), p) => {
                c.triad.validate()?;
                if !(c.noise_scale.is_finite() && c.noise_scale >= T::one()) {
                    return Err(invalid("triaid.noise_scale", "must be finite and >= 1"));
                }
                if let Some(g) = c.gate {
                    check_positive(g, "triaid.gate")?;
                }
                if c.correlation == TriaidCorrelation::Independent && p == Propagation::Gyro {
                    return Err(invalid(
                        "triaid.correlation",
                        "independent is only offered with TRIAID propagation",
                    ));
                }
            }
            _ => {}
        }
        if let Some(g) = &self.gravity {
            if let Some(tau) = g.tau {
                check_positive_f64(tau, "gravity.tau")?;
            }
            check_positive(g.noise_std, "gravity.noise_std")?;
            check_non_negative(g.acceleration_gain, "gravity.acceleration_gain")?;
            check_positive_f64(g.acceleration_tau, "gravity.acceleration_tau")?;
            if let Some(x) = g.norm_gate {
                check_positive(x, "gravity.norm_gate")?;
            }
            if let Some(x) = g.gate {
                check_positive(x, "gravity.gate")?;
            }
            if let Some(e) = &g.external_acceleration {
                check_non_negative(e.floor, "gravity.external_acceleration.floor")?;
                check_non_negative(e.sigmas, "gravity.external_acceleration.sigmas")?;
                check_positive_f64(
                    e.max_rejection,
                    "gravity.external_acceleration.max_rejection",
                )?;
                check_non_negative(
                    e.gyro_scale_error,
                    "gravity.external_acceleration.gyro_scale_error",
                )?;
                check_non_negative(
                    e.bias_instability,
                    "gravity.external_acceleration.bias_instability",
                )?;
                if let Some(x) = e.norm_tolerance {
                    check_positive(x, "gravity.external_acceleration.norm_tolerance")?;
                }
            }
        }
        if let Some(h) = &self.heading {
            check_non_negative(h.mag_noise_std, "heading.mag_noise_std")?;
            check_non_negative(h.noise_floor, "heading.noise_floor")?;
            if !(h.mag_noise_std > T::zero() || h.noise_floor > T::zero()) {
                return Err(invalid("heading", "needs a positive noise"));
            }
            if let Some(x) = h.gate {
                check_positive(x, "heading.gate")?;
            }
        }
        self.mag_disturbance.validate()?;
        if let Some(r) = &self.zero_rate {
            r.validate()?;
            if !(self.gyro.noise_density > T::zero()) {
                return Err(invalid(
                    "gyro.noise_density",
                    "must be positive for zero-rate updates",
                ));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Nominal<T: Real> {
    nav_from_body: UnitQuaternion<T>,
    bias: Vector3<T>,
    nav_from_triad: Rotation3<T>,
}

/// The error-state Kalman filter (see the module documentation for the model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eskf<T: Real> {
    config: EskfConfig<T>,
    gyro: GyroIncrements<T>,
    triaid: Option<Triaid<T>>,
    x: Option<Nominal<T>>,
    p: Cov<T>,
    /// Number of active error-state components: the leading slices that the configuration
    /// uses ([`ATT`], [`BIAS`]; [`ANCHOR`] with TRIAID frames; all with TRIAID propagation).
    /// The rows and columns beyond stay zero, so the covariance arithmetic skips them.
    n: usize,
    /// Low-passed specific force, body frame, m/s².
    accel_lp: Option<Vector3<T>>,
    /// Sensitivity of `accel_lp` to the bias error, `d accel_lp / d db`, (m/s²)/(rad/s).
    accel_lp_bias: Matrix3<T>,
    /// Variance of the white sensor noise left in `accel_lp`, in units of one sample's.
    accel_lp_var: T,
    /// Low-passed squared linear acceleration, (m/s²)².
    lin_acc2: T,
    /// Gravity magnitude learned at rest, m/s².
    gravity: T,
    /// Start of the current continuous external-acceleration rejection, s.
    accel_rejected_since: Option<f64>,
    /// After a rejection timed out: fusing without the test until the angle is back inside
    /// the gate.
    accel_recovering: bool,
    /// Rotation angle measured by the gyro during the current rejection, rad.
    accel_rejected_rotation: T,
    mag_gate: MagGate<T>,
    rest: RestDetector<T>,
    last_t: Option<f64>,
    status: StepStatus<T>,
}

fn rot<T: Real>(q: &UnitQuaternion<T>) -> Matrix3<T> {
    q.to_rotation_matrix().into_inner()
}

/// Restricts gain column `col` to heading: the attitude part keeps only its component along
/// the body-frame up direction `up`, the anchor part only its nav-z component, the bias and
/// frame parts nothing. (The Joseph form keeps the covariance right for such a gain.)
fn project_heading_gain<T: Real, const M: usize>(
    k: &mut SMatrix<T, N, M>,
    col: usize,
    up: &Vector3<T>,
) {
    let ka: Vector3<T> = k.fixed_view::<3, 1>(ATT, col).into_owned();
    k.fixed_view_mut::<3, 1>(ATT, col)
        .copy_from(&(up * up.dot(&ka)));
    // The bias is left alone: a heading correction moving the bias, even only along the
    // current vertical, would turn into tilt once the body rotates.
    k.fixed_view_mut::<3, 1>(BIAS, col).fill(T::zero());
    k[(ANCHOR, col)] = T::zero();
    k[(ANCHOR + 1, col)] = T::zero();
    k.fixed_view_mut::<3, 1>(FRAME, col).fill(T::zero());
}

/// An increment the filter can propagate with: positive duration, finite rotation.
fn check_increment<T: Real>(inc: &AngularIncrement<T>) -> Result<(), FilterError> {
    if !(inc.dt > T::zero()) || !inc.dtheta.iter().all(|v| v.is_finite()) {
        return Err(MeasurementError::NonFinite {
            field: triaid_measurement::SampleField::Gyro,
            t: inc.t,
        }
        .into());
    }
    Ok(())
}

fn wrap_pi<T: Real>(a: T) -> T {
    let mut a = a;
    while a > T::pi() {
        a -= T::two_pi();
    }
    while a <= -T::pi() {
        a += T::two_pi();
    }
    a
}

impl<T: Real> Eskf<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: EskfConfig<T>) -> Result<Self, FilterError> {
        config.validate()?;
        let triaid = match config.triaid {
            Some(c) => Some(Triaid::new(TriaidConfig {
                triad: c.triad,
                max_dt: config.gyro.max_dt,
                ..TriaidConfig::default()
            })?),
            None => None,
        };
        Ok(Self {
            config,
            gyro: GyroIncrements::new(config.gyro)?,
            triaid,
            x: None,
            p: Cov::zeros(),
            n: match (config.propagation, config.triaid) {
                (Propagation::Triaid, _) => N,
                (Propagation::Gyro, Some(_)) => FRAME,
                (Propagation::Gyro, None) => ANCHOR,
            },
            accel_lp: None,
            accel_lp_bias: Matrix3::zeros(),
            accel_lp_var: T::one(),
            lin_acc2: T::zero(),
            gravity: T::lit(9.81),
            accel_rejected_since: None,
            accel_recovering: false,
            accel_rejected_rotation: T::zero(),
            mag_gate: MagGate::new(),
            rest: RestDetector::new(),
            last_t: None,
            status: StepStatus::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EskfConfig<T> {
        &self.config
    }

    /// The full error-state covariance (slices [`ATT`], [`BIAS`], [`ANCHOR`], [`FRAME`]).
    pub fn covariance(&self) -> &SMatrix<T, N, N> {
        &self.p
    }

    /// The anchor `nav_from_triad` (orientation of the TRIAD reference frame), once
    /// initialised.
    pub fn nav_from_triad(&self) -> Option<Rotation3<T>> {
        self.x.map(|x| x.nav_from_triad)
    }

    /// The magnetic field reference (norm, dip) learned so far, if any.
    pub fn field_reference(&self) -> Option<crate::FieldReference<T>> {
        self.mag_gate.reference
    }

    /// Initialises from one sample (TRIAD); any previous state is replaced.
    pub fn initialise(&mut self, sample: &ImuSample<T>) -> Result<(), FilterError> {
        sample.check_all()?;
        let triad_cfg = self.config.triaid.map_or(self.config.init, |c| c.triad);
        let init = initial_triad(sample, &triad_cfg, self.config.declination)?;
        let mut triaid = self.triaid;
        if let Some(s) = triaid.as_mut() {
            s.reset();
            s.push(sample)?;
        }
        let mut gyro = self.gyro;
        gyro.reset();
        gyro.push(sample)?;
        let q = init.nav_from_body;
        let r = rot(&q);
        let c = r * init.frame.matrix;
        let mut p = Cov::zeros();
        let sc = self.config.anchor_heading_std;
        let pcc = Matrix3::from_diagonal(&Vector3::new(T::zero(), T::zero(), sc * sc));
        let p0 = init.covariance;
        let rt_pcc = r.transpose() * pcc;
        p.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(p0 + rt_pcc * r));
        if self.n > ANCHOR {
            // Without TRIAID frames nothing observes the anchor: it is left out of the state
            // (its correlation with the attitude would change no estimate).
            p.fixed_view_mut::<3, 3>(ATT, ANCHOR).copy_from(&rt_pcc);
            p.fixed_view_mut::<3, 3>(ANCHOR, ATT)
                .copy_from(&rt_pcc.transpose());
            p.fixed_view_mut::<3, 3>(ANCHOR, ANCHOR).copy_from(&pcc);
        }
        let sb = self.config.initial_bias_std;
        p.fixed_view_mut::<3, 3>(BIAS, BIAS)
            .copy_from(&Matrix3::from_diagonal_element(sb * sb));
        if self.config.propagation == Propagation::Triaid {
            // The first frame's error is the start of the first increment.
            p.fixed_view_mut::<3, 3>(FRAME, FRAME).copy_from(&p0);
            p.fixed_view_mut::<3, 3>(ATT, FRAME).copy_from(&p0);
            p.fixed_view_mut::<3, 3>(FRAME, ATT).copy_from(&p0);
        }
        let mag = sample.mag.expect("initial_triad checked the magnetometer");
        let mut gate = MagGate::new();
        // The first value is the first reference (the test cannot fail then).
        let _ = gate.test(
            &self.config.mag_disturbance,
            sample.t,
            mag.norm(),
            dip_angle(&sample.accel, &mag),
            true,
        );
        self.x = Some(Nominal {
            nav_from_body: q,
            bias: Vector3::zeros(),
            nav_from_triad: Rotation3::from_matrix_unchecked(c),
        });
        self.p = p;
        self.triaid = triaid;
        self.gyro = gyro;
        self.accel_lp = Some(sample.accel);
        self.accel_lp_bias = Matrix3::zeros();
        self.accel_lp_var = T::one();
        self.lin_acc2 = T::zero();
        self.gravity = sample.accel.norm();
        self.accel_rejected_since = None;
        self.accel_recovering = false;
        self.accel_rejected_rotation = T::zero();
        self.mag_gate = gate;
        self.rest = RestDetector::new();
        self.last_t = Some(sample.t);
        Ok(())
    }

    /// Propagates with one angular increment from any [`IncrementSource`]: a gyro increment
    /// (`endpoints: None`, white noise; the bias estimate is subtracted), or a TRIAID
    /// increment (`endpoints: Some`, the shared frame error is handled exactly unless the
    /// configuration says independent; no bias is subtracted).
    pub fn predict(&mut self, inc: &AngularIncrement<T>) -> Result<(), FilterError> {
        if self.x.is_none() {
            return Err(FilterError::NotInitialised(
                "predict before the first sample",
            ));
        }
        check_increment(inc)?;
        self.apply_increment(inc);
        Ok(())
    }

    /// [`Self::predict`] with a checked increment, on an initialised filter.
    fn apply_increment(&mut self, inc: &AngularIncrement<T>) {
        let Some(mut x) = self.x else { return };
        let dt = inc.dt;
        match (inc.endpoints, self.config.triaid.map(|c| c.correlation)) {
            (Some(e), Some(TriaidCorrelation::Exact)) => {
                let da = e.end_from_start();
                x.nav_from_body *= so3::exp(&inc.dtheta);
                // dtheta' = dA dtheta - dA frame + delta_n; frame' = delta_n.
                let mut phi = Cov::<T>::identity();
                phi.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&da);
                phi.fixed_view_mut::<3, 3>(ATT, FRAME).copy_from(&(-da));
                phi.fixed_view_mut::<3, 3>(FRAME, FRAME).fill(T::zero());
                let mut p = phi * self.p * phi.transpose();
                let pn = e.end_covariance();
                for (r, c) in [(ATT, ATT), (ATT, FRAME), (FRAME, ATT), (FRAME, FRAME)] {
                    let mut v = p.fixed_view_mut::<3, 3>(r, c);
                    v += pn;
                }
                // dtheta - frame has (almost) no tilt variance, so P is nearly singular; a
                // jitter of a thousand roundings keeps it positive definite in f32 (it is
                // negligible in f64).
                let jitter = T::default_epsilon() * T::lit(1e3) * pn.trace();
                for i in 0..3 {
                    p[(ATT + i, ATT + i)] += jitter;
                }
                self.p = (p + p.transpose()) * T::lit(0.5);
            }
            (Some(_), _) => {
                // Independent (for comparison): white noise with the eq. 14 covariance.
                x.nav_from_body *= so3::exp(&inc.dtheta);
                let phi = rot(&so3::exp(&inc.dtheta)).transpose();
                self.rotate_block(ATT, &phi);
                let mut v = self.p.fixed_view_mut::<3, 3>(ATT, ATT);
                v += inc.covariance;
            }
            (None, _) => {
                let dtheta = inc.dtheta - x.bias * dt;
                let step = so3::exp(&dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                let scale = self.config.gyro_scale_std * dtheta.norm();
                let noise = (
                    inc.covariance,
                    Matrix3::from_diagonal_element(scale * scale),
                );
                match self.n {
                    ANCHOR => self.propagate_gyro::<ANCHOR>(&phi, dt, &noise),
                    FRAME => self.propagate_gyro::<FRAME>(&phi, dt, &noise),
                    _ => self.propagate_gyro::<N>(&phi, dt, &noise),
                }
                let k2 = self.config.bias_random_walk * self.config.bias_random_walk * dt;
                for i in BIAS..BIAS + 3 {
                    self.p[(i, i)] += k2;
                }
            }
        }
        if self.n > ANCHOR {
            let rw = self.config.anchor_heading_random_walk;
            self.p[(ANCHOR + 2, ANCHOR + 2)] += rw * rw * dt;
        }
        x.nav_from_body = UnitQuaternion::new_normalize(x.nav_from_body.into_inner());
        self.x = Some(x);
    }

    /// The covariance part of a gyro propagation, on the `A` (`>= self.n`) leading states:
    /// `phi` the transition of the attitude error, `dt` s, `noise` the attitude noise added
    /// (the increment's, then the scale error's).
    fn propagate_gyro<const A: usize>(
        &mut self,
        phi: &Matrix3<T>,
        dt: T,
        noise: &(Matrix3<T>, Matrix3<T>),
    ) {
        // F = [[phi, -I dt], [0, I]] on (ATT, BIAS), the identity elsewhere: only the
        // ATT rows of F P differ from P, and only the ATT block of F P Fᵀ needs F
        // again.
        let rows =
            phi * self.p.fixed_view::<3, A>(ATT, 0) - self.p.fixed_view::<3, A>(BIAS, 0) * dt;
        let aa = rows.fixed_columns::<3>(ATT) * phi.transpose()
            - rows.fixed_columns::<3>(BIAS) * dt
            + noise.0
            + noise.1;
        self.set_block_rows(ATT, &rows, &aa);
    }

    /// Writes new rows `i..i+3` of a symmetric `P` (`rows`, 3 x A, `A >= self.n`) and their
    /// transpose as the columns, with the diagonal block replaced by the symmetric part of
    /// `diag`.
    fn set_block_rows<const A: usize>(
        &mut self,
        i: usize,
        rows: &SMatrix<T, 3, A>,
        diag: &Matrix3<T>,
    ) {
        let n = self.n.min(A);
        for j in (0..i).chain(i + 3..n) {
            for r in 0..3 {
                let v = rows[(r, j)];
                self.p[(i + r, j)] = v;
                self.p[(j, i + r)] = v;
            }
        }
        let half = T::lit(0.5);
        for r in 0..3 {
            for c in 0..3 {
                self.p[(i + r, i + c)] = (diag[(r, c)] + diag[(c, r)]) * half;
            }
        }
    }

    /// `P <- G P Gᵀ` with `G` the identity except `I - [a]x` in the 3x3 block at `(i, i)`:
    /// `G v = v - a x v` for each column of the block rows, then for each row of the new
    /// diagonal block (the reset Jacobian, without forming the matrix product).
    fn reset_block(&mut self, i: usize, a: &Vector3<T>) {
        let n = self.n.min(N);
        let turn = |v: Vector3<T>| v - a.cross(&v);
        // Column-major storage, `p[column][row]`: plain array indexing is much cheaper than
        // nalgebra's checked (row, column) indexing or its generic copies.
        let p = &mut self.p.data.0;
        for j in (0..i).chain(i + 3..n) {
            let v = turn(Vector3::new(p[j][i], p[j][i + 1], p[j][i + 2]));
            for r in 0..3 {
                p[j][i + r] = v[r];
                p[i + r][j] = v[r];
            }
        }
        // The diagonal block: G Pᵢᵢ Gᵀ, columns then rows, then its symmetric part.
        let mut d = Matrix3::zeros();
        for c in 0..3 {
            let v = turn(Vector3::new(p[i + c][i], p[i + c][i + 1], p[i + c][i + 2]));
            d.set_column(c, &v);
        }
        for r in 0..3 {
            let v = turn(d.row(r).transpose());
            d.set_row(r, &v.transpose());
        }
        let half = T::lit(0.5);
        for r in 0..3 {
            for c in 0..3 {
                p[i + c][i + r] = (d[(r, c)] + d[(c, r)]) * half;
            }
        }
    }

    /// `P <- B P Bᵀ` where `B` is the identity except the 3x3 block `m` at `(i, i)`.
    fn rotate_block(&mut self, i: usize, m: &Matrix3<T>) {
        let rows = m * self.p.fixed_rows::<3>(i);
        let diag = rows.fixed_columns::<3>(i) * m.transpose();
        self.set_block_rows(i, &rows, &diag);
    }

    /// The Kalman update with innovation `y`, Jacobian `H` given by its nonzero 3-column blocks
    /// (`(first state index, block)`; the rest of `H` is zero) and noise `r`; `project` may
    /// modify the gain (the Joseph form keeps the covariance right for any gain).
    fn fuse<const M: usize>(
        &mut self,
        y: &SVector<T, M>,
        h: &[(usize, SMatrix<T, M, 3>)],
        r: &SMatrix<T, M, M>,
        gate: Option<T>,
        project: impl FnOnce(&mut SMatrix<T, N, M>),
    ) -> FusionOutcome<T> {
        // The rows of P beyond the active states are zero, so are those of U, K and V: the
        // arithmetic is done on the active rows only (and the blocks of H), with the sizes
        // known at compile time.
        let rows = h.iter().fold(self.n, |a, (b, _)| a.max(b + 3));
        if rows <= ANCHOR {
            self.fuse_active::<ANCHOR, M>(y, h, r, gate, project)
        } else if rows <= FRAME {
            self.fuse_active::<FRAME, M>(y, h, r, gate, project)
        } else {
            self.fuse_active::<N, M>(y, h, r, gate, project)
        }
    }

    /// [`Self::fuse`] on the `A` leading states (`A >= self.n`, every block of `H` within them).
    fn fuse_active<const A: usize, const M: usize>(
        &mut self,
        y: &SVector<T, M>,
        h: &[(usize, SMatrix<T, M, 3>)],
        r: &SMatrix<T, M, M>,
        gate: Option<T>,
        project: impl FnOnce(&mut SMatrix<T, N, M>),
    ) -> FusionOutcome<T> {
        // U = P Hᵀ and S = H P Hᵀ + R from the blocks of H.
        let mut u = SMatrix::<T, A, M>::zeros();
        for (b, hb) in h {
            u += self.p.fixed_view::<A, 3>(0, *b) * hb.transpose();
        }
        let mut s = *r;
        for (b, hb) in h {
            s += hb * u.fixed_rows::<3>(*b);
        }
        let mut pad = Vector3::zeros();
        let mut var = Vector3::zeros();
        for i in 0..M.min(3) {
            pad[i] = y[i];
            var[i] = s[(i, i)];
        }
        let Some(s_inv) = s.try_inverse() else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            };
        };
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        let ratio = gate.map_or(T::zero(), |g| d2 / g);
        if !(ratio <= T::one()) {
            return FusionOutcome::Rejected {
                reason: RejectReason::InnovationGate,
                test_ratio: Some(ratio),
            };
        }
        let mut k_full = SMatrix::<T, N, M>::zeros();
        k_full.fixed_rows_mut::<A>(0).copy_from(&(u * s_inv));
        project(&mut k_full);
        let k: SMatrix<T, A, M> = k_full.fixed_rows::<A>(0).into_owned();
        let mut dx = StateVec::<T>::zeros();
        dx.fixed_rows_mut::<A>(0).copy_from(&(k * y));
        // Joseph form, (I - K H) P (I - K H)ᵀ + K R Kᵀ, multiplied out:
        //   P - K Uᵀ - U Kᵀ + K S Kᵀ = P + V Kᵀ - K Uᵀ,  V = K S - U,
        // the same expression for any gain (V = 0 for the optimal one; not for the projected
        // heading gain). Each term is an outer product of N x M factors, so the update costs
        // O(n² M) instead of the O(N³) of forming I - K H; it is computed on the upper
        // triangle of the active block and mirrored, so P stays exactly symmetric.
        let v = k * s - u;
        let n = self.n.min(A);
        // The anchor's tilt has no variance (see `inject`): when its rows of U and K are
        // zero (so V's too) its rows and columns of P get a zero correction and are left out.
        // This changes no nonzero entry of P.
        let zero_rows = |x: &SMatrix<T, A, M>| {
            (0..M).all(|m| x[(ANCHOR, m)] == T::zero() && x[(ANCHOR + 1, m)] == T::zero())
        };
        let skip_tilt = A > ANCHOR + 1 && n > ANCHOR + 1 && zero_rows(&u) && zero_rows(&k);
        let mut update = |i: usize, j: usize| {
            let mut d = T::zero();
            for m in 0..M {
                d += v[(i, m)] * k[(j, m)] - k[(i, m)] * u[(j, m)];
            }
            let e = self.p[(i, j)] + d;
            self.p[(i, j)] = e;
            self.p[(j, i)] = e;
        };
        // The active states are `0..lo` and `hi..n` (all of them unless the tilt is skipped).
        let (lo, hi) = if skip_tilt {
            (ANCHOR, ANCHOR + 2)
        } else {
            (n, n)
        };
        for j in 0..lo {
            for i in 0..=j {
                update(i, j);
            }
        }
        for j in hi..n {
            for i in (0..lo).chain(hi..=j) {
                update(i, j);
            }
        }
        self.inject(&dx);
        FusionOutcome::Fused {
            innovation: pad,
            innovation_variance: var,
            test_ratio: ratio,
        }
    }

    /// Whether the anchor's tilt (rows `ANCHOR`, `ANCHOR + 1` of P) has zero variance and
    /// correlation.
    fn anchor_tilt_free(&self) -> bool {
        let n = self.n.min(N);
        (0..n).all(|j| self.p[(ANCHOR, j)] == T::zero() && self.p[(ANCHOR + 1, j)] == T::zero())
    }

    /// Injects the error estimate into the nominal state and resets the covariance.
    fn inject(&mut self, dx: &StateVec<T>) {
        let Some(mut x) = self.x else { return };
        let dth: Vector3<T> = dx.fixed_rows::<3>(ATT).into_owned();
        let dc: Vector3<T> = dx.fixed_rows::<3>(ANCHOR).into_owned();
        x.nav_from_body =
            UnitQuaternion::new_normalize((x.nav_from_body * so3::exp(&dth)).into_inner());
        let db: Vector3<T> = dx.fixed_rows::<3>(BIAS).into_owned();
        x.bias += db;
        // Re-express the low-passed accelerometer as if it had been filtered with the new bias.
        if let Some(lp) = self.accel_lp.as_mut() {
            *lp += self.accel_lp_bias * db;
        }
        if self.n > ANCHOR {
            x.nav_from_triad = Rotation3::from_matrix_unchecked(
                rot(&so3::exp(&dc)) * x.nav_from_triad.into_inner(),
            );
        }
        self.x = Some(x);
        // Reset Jacobian: body-frame error G = I - [dth/2]x; nav-frame anchor G = I + [dc/2]x.
        let half = T::lit(0.5);
        self.reset_block(ATT, &(dth * half));
        // The anchor's reset turns its error about the correction's axis. A correction of the
        // heading only (`dc` along nav z, which is all the anchor ever gets) while the anchor's
        // tilt has no variance (its rows of P are zero, as they stay from the start) leaves P
        // exactly as it is, so the reset is skipped then.
        if self.n > ANCHOR && !(dc.x == T::zero() && dc.y == T::zero() && self.anchor_tilt_free()) {
            self.reset_block(ANCHOR, &(-dc * half));
        }
    }

    /// Fuses a specific force (body frame, any length) as an observation of the up
    /// direction.  `noise_std` is the observation's angular standard deviation per tilt axis,
    /// rad. `bias_sensitivity` is `d accel / d db` ((m/s²)/(rad/s)): nonzero when `accel`
    /// was filtered with increments that depend on the bias estimate; zero for a raw sample.
    pub fn correct_gravity(
        &mut self,
        accel: &Vector3<T>,
        bias_sensitivity: &Matrix3<T>,
        noise_std: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let Some(x) = self.x else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let n = accel.norm();
        if !(n > T::zero()) {
            return FusionOutcome::Rejected {
                reason: RejectReason::AccelerationNorm,
                test_ratio: None,
            };
        }
        let meas = accel / n;
        let up = x.nav_from_body.inverse_transform_vector(&Vector3::z());
        // Tangent basis at the predicted up direction.
        let helper = if up.x.abs() < T::lit(0.8) {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = up.cross(&helper).normalize();
        let e2 = up.cross(&e1);
        let y = Vector2::new(e1.dot(&meas), e2.dot(&meas));
        // d up / d dtheta = [up]x, and with e2 = up x e1: e1ᵀ [up]x = -e2ᵀ, e2ᵀ [up]x = e1ᵀ.
        let h_att = SMatrix::<T, 2, 3>::from_rows(&[-e2.transpose(), e1.transpose()]);
        // unit(accel) = u_true - (I - u uᵀ) D db / |accel|.
        let basis = SMatrix::<T, 2, 3>::from_rows(&[e1.transpose(), e2.transpose()]);
        let h_bias = basis * bias_sensitivity * (-T::one() / n);
        let r = Matrix2::from_diagonal_element(noise_std * noise_std);
        self.fuse(&y, &[(ATT, h_att), (BIAS, h_bias)], &r, gate, |_| {})
    }

    /// The sustained external-acceleration test of the low-passed accelerometer `lp` at time
    /// `t` (see [`ExternalAccelerationConfig`]); `noise_std` is the gravity observation's per
    /// raw sample. Returns the test ratio (angle over gate) when the observation must not be
    /// fused, and keeps the rejection timer.
    fn external_acceleration(
        &mut self,
        ec: &ExternalAccelerationConfig<T>,
        lp: &Vector3<T>,
        noise_std: T,
        t: f64,
    ) -> Option<T> {
        let x = self.x?;
        let n = lp.norm();
        if !(n > T::zero()) {
            return None;
        }
        let up = x.nav_from_body.inverse_transform_vector(&Vector3::z());
        let cos = (up.dot(lp) / n).clamp(-T::one(), T::one());
        let angle = cos.acos();
        // Expected squared angle: the prediction's tilt variance (the attitude covariance off
        // the up axis, trace minus the up-up part) plus the sensor noise left in the low-pass
        // (two axes).
        let pa = self.p.fixed_view::<3, 3>(ATT, ATT);
        let tilt_var = pa.trace() - (up.transpose() * pa * up)[(0, 0)];
        let var = tilt_var + T::lit(2.0) * noise_std * noise_std * self.accel_lp_var;
        // Unmodelled gyro errors accumulated since the observation was last fused.
        let drift = match self.accel_rejected_since {
            Some(since) => {
                ec.gyro_scale_error * self.accel_rejected_rotation
                    + ec.bias_instability * T::lit(t - since)
            }
            None => T::zero(),
        };
        let gate = ec.floor + drift + ec.sigmas * var.max(T::zero()).sqrt();
        // Confirmation by the norm: a sustained linear acceleration that tilts the filtered
        // vector also changes its length, a drifted attitude does not.
        let norm_off = ec
            .norm_tolerance
            .is_none_or(|tol| !(((n - self.gravity) / self.gravity).abs() <= tol));
        let accelerated = !(angle <= gate) && norm_off;
        let ratio = if gate > T::zero() {
            angle / gate
        } else {
            T::zero()
        };
        if self.accel_recovering {
            if !accelerated {
                self.accel_recovering = false;
            }
            return None;
        }
        if !accelerated {
            self.accel_rejected_since = None;
            self.accel_rejected_rotation = T::zero();
            return None;
        }
        if self.accel_rejected_since.is_none() {
            self.accel_rejected_since = Some(t);
            self.accel_rejected_rotation = T::zero();
        }
        let since = self.accel_rejected_since.unwrap_or(t);
        if t - since > ec.max_rejection {
            self.accel_rejected_since = None;
            self.accel_rejected_rotation = T::zero();
            self.accel_recovering = true;
            return None;
        }
        Some(ratio)
    }

    /// Fuses a fresh magnetometer value (body frame) as a heading observation, after the
    /// disturbance test. The correction turns the estimate only about the nav vertical.
    pub fn correct_heading(&mut self, mag: &Vector3<T>) -> FusionOutcome<T> {
        let (Some(x), Some(cfg)) = (self.x, self.config.heading) else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let norm = mag.norm();
        let h_nav = x.nav_from_body.transform_vector(mag);
        let hor2 = h_nav.x * h_nav.x + h_nav.y * h_nav.y;
        if !(hor2 > (norm * T::lit(0.1)) * (norm * T::lit(0.1))) {
            return FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            };
        }
        let north = T::frac_pi_2() - self.config.declination;
        let y = SVector::<T, 1>::new(wrap_pi(north - h_nav.y.atan2(h_nav.x)));
        let up = x.nav_from_body.inverse_transform_vector(&Vector3::z());
        let h = [(ATT, up.transpose())];
        let var = cfg.mag_noise_std * cfg.mag_noise_std / hor2 + cfg.noise_floor * cfg.noise_floor;
        let r = SMatrix::<T, 1, 1>::new(var);
        self.fuse(&y, &h, &r, cfg.gate, |k| project_heading_gain(k, 0, &up))
    }

    /// Fuses a TRIAD frame (built from this sample) against the prediction `R̂ᵀ Ĉ`.
    pub fn correct_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        noise_scale: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let Some(x) = self.x else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let r_hat = rot(&x.nav_from_body);
        let predicted = r_hat.transpose() * x.nav_from_triad.into_inner();
        let y = so3::log_matrix(&(frame.matrix * predicted.transpose()));
        // Express the innovation in the basis (up, e1, e2) of the predicted body frame: the
        // component about up is the magnetometer's (heading); it may only turn the estimate
        // about the vertical, like the heading observation, so a magnetic disturbance that
        // passes the tests still cannot tilt the estimate.
        let up = x.nav_from_body.inverse_transform_vector(&Vector3::z());
        let helper = if up.x.abs() < T::lit(0.8) {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = up.cross(&helper).normalize();
        let e2 = up.cross(&e1);
        let b = Matrix3::from_rows(&[up.transpose(), e1.transpose(), e2.transpose()]);
        let y = b * y;
        // H = B [-I at ATT, R̂ᵀ at ANCHOR].
        let h = [(ATT, -b), (ANCHOR, b * r_hat.transpose())];
        let r = b * frame.covariance() * b.transpose() * noise_scale;
        self.fuse(&y, &h, &r, gate, |k| project_heading_gain(k, 0, &up))
    }

    /// The motion test of the zero-rate update (see [`RestConfig::rate_floor`]): the test
    /// ratio when the low-passed bias-corrected rate shows a rotation.
    fn zero_rate_motion(&self, rc: &RestConfig<T>) -> Option<T> {
        let floor = rc.rate_floor?;
        let y = self.rest.rate_lp()?;
        let nd = self.config.gyro.noise_density;
        // White rate noise of density nd through a first-order low-pass of time constant tau.
        let lp_var = nd * nd / T::lit(2.0 * rc.tau);
        let mut s: Matrix3<T> = self.p.fixed_view::<3, 3>(BIAS, BIAS).into_owned();
        for i in 0..3 {
            s[(i, i)] += lp_var + floor * floor;
        }
        let d2 = (y.transpose() * s.try_inverse()? * y)[(0, 0)];
        let ratio = d2 / T::lit(16.27);
        (ratio > T::one()).then_some(ratio)
    }

    /// Zero-rate update: at rest the gyro measures its bias. `rate` rad/s (raw), `dt` s.
    pub fn correct_zero_rate(&mut self, rate: &Vector3<T>, dt: T) -> FusionOutcome<T> {
        let Some(x) = self.x else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let y = rate - x.bias;
        let h = [(BIAS, Matrix3::identity())];
        let nd = self.config.gyro.noise_density;
        let r = Matrix3::from_diagonal_element(nd * nd / dt);
        self.fuse(&y, &h, &r, None, |_| {})
    }

    fn step(&mut self, sample: &ImuSample<T>, dt: f64) -> Result<(), FilterError> {
        let cfg = self.config;
        let dt_t = T::lit(dt);
        let mut status = StepStatus {
            t: sample.t,
            initialised: true,
            ..StepStatus::default()
        };
        // Build the TRIAD frame first so that a degenerate frame does not change the state.
        let frame = match (&cfg.triaid, sample.mag) {
            (Some(c), Some(m)) => {
                match ObservationFrame::from_vectors(&sample.accel, &m, &c.triad, sample.t) {
                    Ok(f) => Some(f),
                    Err(MeasurementError::NearlyParallel { .. }) => {
                        status.triaid = Some(FusionOutcome::Rejected {
                            reason: RejectReason::Degenerate,
                            test_ratio: None,
                        });
                        None
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            _ => None,
        };
        let x_before = self.x.expect("initialised");
        // Propagation: everything that can fail happens before the state changes.
        let mut gyro = self.gyro;
        let gyro_inc = gyro.push(sample)?;
        let mut triaid = self.triaid;
        let inc = match cfg.propagation {
            Propagation::Gyro => gyro_inc,
            Propagation::Triaid => match (frame.is_some(), triaid.as_mut()) {
                (true, Some(src)) => src.push(sample)?,
                _ => None,
            },
        };
        if let Some(inc) = &inc {
            check_increment(inc)?;
        }
        self.gyro = gyro;
        self.triaid = triaid;
        if let Some(inc) = inc {
            self.apply_increment(&inc);
            let fused = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
            match cfg.propagation {
                Propagation::Gyro => status.gyro = fused,
                Propagation::Triaid => status.triaid = fused,
            }
        }
        let x = self.x.expect("initialised");
        // The rotation from the previous body frame to this one, for the low-passes.
        let body_change = x_before.nav_from_body.inverse() * x.nav_from_body;
        if self.accel_rejected_since.is_some() {
            self.accel_rejected_rotation += body_change.angle();
        }
        // Rest detection and zero-rate updates (gyro only).
        if let (Some(rc), Propagation::Gyro) = (&cfg.zero_rate, cfg.propagation) {
            let at_rest =
                self.rest
                    .update(rc, sample.t, dt, &(sample.gyro - x.bias), &sample.accel);
            status.at_rest = at_rest;
            if at_rest {
                status.zero_rate = Some(match self.zero_rate_motion(rc) {
                    Some(ratio) => FusionOutcome::Rejected {
                        reason: RejectReason::InnovationGate,
                        test_ratio: Some(ratio),
                    },
                    None => self.correct_zero_rate(&sample.gyro, dt_t),
                });
                let a = lowpass_alpha::<T>(dt, 10.0);
                self.gravity += (sample.accel.norm() - self.gravity) * a;
            }
        }
        // The recent linear acceleration: measured minus predicted specific force, squared
        // norm low-passed, (m/s²)².
        {
            let up = self
                .x
                .expect("initialised")
                .nav_from_body
                .inverse_transform_vector(&Vector3::z());
            let lin = sample.accel - up * self.gravity;
            let tau = cfg.gravity.map_or(1.0, |g| g.acceleration_tau);
            self.lin_acc2 += (lin.norm_squared() - self.lin_acc2) * lowpass_alpha::<T>(dt, tau);
        }
        let lp_white_factor;
        // The accelerometer low-passed in the gyro-rotated body frame, kept whatever is
        // fused (the gravity observation and the TRIAID external-acceleration test use it).
        {
            let tau = cfg.gravity.and_then(|g| g.tau).unwrap_or(DEFAULT_ACCEL_TAU);
            let g = self.gravity;
            let norm_ok = cfg
                .gravity
                .and_then(|gc| gc.norm_gate)
                .is_none_or(|gate| ((sample.accel.norm() - g) / g).abs() <= gate);
            let prev = self.accel_lp.unwrap_or(sample.accel);
            let rotated = body_change.inverse_transform_vector(&prev);
            let keep = if norm_ok {
                T::one() - lowpass_alpha::<T>(dt, tau)
            } else {
                T::one()
            };
            // The past samples were rotated with the bias estimate: with the true bias b + db
            // each step rotates by -db dt more, so d lp / d db follows
            // D <- keep (dAᵀ D - dt [dAᵀ lp_prev]x).
            if cfg.propagation == Propagation::Gyro {
                let da_t = rot(&body_change).transpose();
                self.accel_lp_bias =
                    (da_t * self.accel_lp_bias - so3::skew(&rotated) * dt_t) * keep;
            }
            self.accel_lp = Some(rotated * keep + sample.accel * (T::one() - keep));
            self.accel_lp_var =
                self.accel_lp_var * keep * keep + (T::one() - keep) * (T::one() - keep);
            let k_nom = T::one() - lowpass_alpha::<T>(dt, tau);
            lp_white_factor = self.accel_lp_var * (T::one() + k_nom) / (T::one() - k_nom);
        }
        // Gravity.
        let mut external_acceleration = false;
        if let Some(gc) = &cfg.gravity {
            let ext = match (&gc.external_acceleration, gc.tau, self.accel_lp) {
                (Some(ec), Some(_), Some(lp)) => {
                    self.external_acceleration(ec, &lp, gc.noise_std, sample.t)
                }
                _ => None,
            };
            external_acceleration = ext.is_some();
            let g = self.gravity;
            let norm_ok = gc
                .norm_gate
                .is_none_or(|gate| ((sample.accel.norm() - g) / g).abs() <= gate);
            let observed = match gc.tau {
                Some(_) => self.accel_lp,
                None => norm_ok.then_some(sample.accel),
            };
            status.gravity = Some(match observed {
                Some(_) if ext.is_some() => FusionOutcome::Rejected {
                    reason: RejectReason::ExternalAcceleration,
                    test_ratio: ext,
                },
                Some(v) => {
                    let mut sd = gc.noise_std + gc.acceleration_gain * self.lin_acc2.sqrt() / g;
                    if gc.tau.is_some() {
                        sd *= lp_white_factor.sqrt();
                    }
                    let d = if gc.tau.is_some() {
                        self.accel_lp_bias
                    } else {
                        Matrix3::zeros()
                    };
                    self.correct_gravity(&v, &d, sd, gc.gate)
                }
                None => FusionOutcome::Rejected {
                    reason: RejectReason::AccelerationNorm,
                    test_ratio: None,
                },
            });
        }
        // The magnetic disturbance test, once per fresh value, against the attitude as
        // corrected by gravity (so the dip is as clean as it gets).
        let mag_ok = match sample.mag {
            Some(m) if cfg.heading.is_some() || cfg.triaid.is_some() => {
                let xx = self.x.expect("initialised");
                let h_nav = xx.nav_from_body.transform_vector(&m);
                let n = m.norm();
                let dip = (-h_nav.z / n).clamp(-T::one(), T::one()).asin();
                self.mag_gate
                    .test(&cfg.mag_disturbance, sample.t, n, dip, true)
            }
            _ => Ok(()),
        };
        // TRIAID as a measurement. (Growing the frame's accelerometer noise with the recent
        // linear acceleration was tried: the estimate of that acceleration includes the tilt
        // error, so a tilted estimate stops being corrected; on BROAD it ran away.)
        if let (Some(c), Some(f), Propagation::Gyro) = (&cfg.triaid, &frame, cfg.propagation) {
            {
                let accelerated = match (c.max_accel_deviation, self.accel_lp) {
                    (Some(max), Some(lp)) => !(sample.accel.angle(&lp) <= max),
                    _ => false,
                } || external_acceleration;
                status.triaid = Some(match mag_ok {
                    Ok(()) if accelerated => FusionOutcome::Rejected {
                        reason: RejectReason::ExternalAcceleration,
                        test_ratio: None,
                    },
                    Ok(()) => self.correct_frame(f, c.noise_scale, c.gate),
                    Err(reason) => FusionOutcome::Rejected {
                        reason,
                        test_ratio: None,
                    },
                });
            }
        }
        // Heading.
        if let (Some(_), Some(m)) = (&cfg.heading, sample.mag) {
            status.heading = Some(match mag_ok {
                Ok(()) => self.correct_heading(&m),
                Err(reason) => FusionOutcome::Rejected {
                    reason,
                    test_ratio: None,
                },
            });
        }
        self.status = status;
        self.last_t = Some(sample.t);
        Ok(())
    }
}

impl<T: Real> AttitudeFilter<T> for Eskf<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        let dt = check_sample(sample, self.last_t, self.config.gyro.max_dt)?;
        match (self.x, dt) {
            (Some(_), Some(dt)) => {
                // `step` fails only before it changes the state.
                self.step(sample, dt)?;
            }
            _ => {
                self.initialise(sample)?;
                self.status = StepStatus {
                    t: sample.t,
                    initialised: true,
                    ..StepStatus::default()
                };
            }
        }
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.x.map(|x| x.nav_from_body)
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.x
            .map(|_| self.p.fixed_view::<3, 3>(ATT, ATT).into_owned())
    }

    fn gyro_bias(&self) -> Option<Vector3<T>> {
        match self.config.propagation {
            Propagation::Gyro => self.x.map(|x| x.bias),
            Propagation::Triaid => None,
        }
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
