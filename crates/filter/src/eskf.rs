//! The error-state Kalman filter.
//!
//! # State
//! - Nominal: `nav_from_body` (unit quaternion), gyro bias `b` (rad/s, body), and the anchor
//!   `nav_from_triad` (the orientation of the TRIAD reference frame in the nav frame, see
//!   below).
//! - Error (10, with named slices [`ATT`], [`BIAS`], [`ANCHOR`], [`FRAME`]):
//!   body-frame attitude error `q_true = q * Exp(dtheta)`, bias error `b_true = b + db`,
//!   the anchor's heading error `C_true = Exp(dc z) C` (one component, rad, about the nav
//!   vertical `z`: the anchor is initialised from a frame whose tilt is the attitude's own, so
//!   only its heading is uncertain, and it is only ever corrected and randomly walked about
//!   the vertical, so its tilt error stays exactly zero and is not carried), and the error of
//!   the last TRIAD frame used for propagation (only with TRIAID propagation).
//!
//! # Updates
//! The observations of one sample (zero rate, gravity, TRIAD frame, heading) are fused one
//! after the other at the same linearisation point: each innovation is taken against the
//! nominal state corrected by the error estimate so far (`y - H dx`), and the accumulated
//! error estimate is injected once, with one reset Jacobian, at the end of the sample. (This
//! is the batch update of the stacked observations; injecting after each of them moves the
//! linearisation point by about 1e-4 rad per sample, a second-order difference.) The public
//! `correct_*` methods inject at once. Slow or averaged quantities are fused every 0.1 s
//! rather than every sample, each update weighted as the samples it stands for: the
//! low-passed gravity ([`GravityConfig::period`]), the mean rate at rest
//! ([`RestConfig::period`]), and the heading innovations of the magnetometer and of
//! heading-only TRIAD frames, gathered by their information ([`HeadingConfig::period`]; the
//! heading error is carried unchanged by the propagation).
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
//!   whose direction changes for good. With [`FrameComponents::Heading`] (the `eskf` variant,
//!   which also fuses the accelerometer as gravity) only the innovation's component about the
//!   predicted vertical is fused, with its marginal variance.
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
    check_max_dt, check_non_negative, check_non_negative_f64, check_positive, check_positive_f64,
    check_sample, dip_angle, initial_triad, invalid, lowpass_alpha, MagDisturbanceConfig, MagGate,
    RestConfig, RestDetector,
};
use crate::{AttitudeFilter, FilterError, FusionOutcome, RejectReason, StepStatus};

/// Number of error-state components.
pub const N: usize = 10;
/// Body-frame attitude error, rad (three components).
pub const ATT: usize = 0;
/// Gyro bias error, rad/s, body frame (three components).
pub const BIAS: usize = 3;
/// Anchor (TRIAD reference frame) heading error, rad, about the nav vertical (one component).
pub const ANCHOR: usize = 6;
/// Error of the last TRIAD frame used for propagation, rad, body frame at that frame (three
/// components).
pub const FRAME: usize = 7;

type Cov<T> = SMatrix<T, N, N>;

/// Rate-proportional gyro noise density of [`EskfConfig::gyro_rate_noise`], 1/√Hz. Chosen by
/// leave-one-kind-out cross-validation over the public BROAD trials
/// (`crates/eval/assets/cv-eskf.toml`): a relative rate error of about 1e-3 (scale factor and
/// misalignment, from integrating the gyro alone against the optical truth) shows as
/// `6e-5 * sqrt(286 Hz) = 1e-3` per BROAD sample.
pub const DEFAULT_GYRO_RATE_NOISE: f64 = 6e-5;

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

/// Which components of a TRIAD frame innovation are fused (with gyro propagation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum FrameComponents {
    /// All three: the two tilt components (the accelerometer's direction) and the heading
    /// about the vertical (the default; what a filter without a gravity observation needs).
    #[default]
    All,
    /// The heading about the vertical only, with its marginal variance. For a filter that
    /// also fuses the accelerometer as its (low-passed, acceleration-robust) gravity
    /// observation: the frame's tilt is the raw accelerometer direction again, which would
    /// count the accelerometer twice (on BROAD it changes no figure of `eskf` at two
    /// decimals, and costs a 3-D update per sample instead of a 1-D one).
    Heading,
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
    /// Chi-square gate on the fused components of the frame innovation (squared Mahalanobis
    /// distance); `None` disables it. Default 16.3 (99.9 % for 3 degrees of freedom; 10.8 is
    /// that for the heading alone).
    pub gate: Option<T>,
    /// Which components of the frame innovation are fused. Default all.
    pub components: FrameComponents,
    /// With [`FrameComponents::Heading`] (and gyro propagation): time over which the frames'
    /// heading innovations are gathered into one update, s, as for
    /// [`HeadingConfig::period`] (the gate then applies to their combination); 0 fuses each
    /// frame. Default 0.1 s.
    pub period: f64,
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
            components: FrameComponents::All,
            period: 0.1,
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
    /// Time between two updates with the low-passed vector, s (only with a low-pass): the
    /// vector changes over `tau`, so fusing it at every sample adds no information over
    /// fusing it every `period`, each update weighted as the samples since the previous one
    /// (its white-equivalent variance divided by their number). 0 fuses every sample.
    /// Default 0.1 s (30 updates per `tau`).
    pub period: f64,
    /// Detection of sustained external acceleration (longer than the low-pass averages out),
    /// only with a low-pass; `None` disables it. Default `None`: with
    /// [`ExternalAccelerationConfig::default`] the simulated aircraft flight of the demo
    /// improves from 9.2 to 1.9 deg inclination RMSE, but on BROAD the real gyro-propagated
    /// tilt drifts faster than the covariance says (scale errors, bias changes), the detector
    /// then mistakes the drift for acceleration, and the mean inclination grows from 0.68 to
    /// 0.88 deg; a widening gate and a norm confirmation did not close the gap.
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
            period: 0.1,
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
    /// Time over which the heading innovations of the fresh values are gathered into one
    /// update, s (with gyro propagation; 0 fuses each value). The heading error, the attitude
    /// error's component about the vertical, is carried unchanged by the propagation (to the
    /// gyro noise over the period), so the values of a period are independent measurements of
    /// the same error: combined by their information (weighted mean, variance `1 / sum(1 /
    /// var)`) they carry what fusing them one by one does, at the cost of one update (each
    /// value still passes the gate on its own). The updates are not identical because the
    /// heading-only gain is not the optimal one: on the simulated consistency runs the heading
    /// variances differ by under 3 % after the start-up and the attitudes by under 0.05 of
    /// their standard deviation (`tests/eskf_sim.rs`); BROAD is unchanged at two decimals.
    /// Default 0.1 s.
    pub period: f64,
}

impl<T: Real> Default for HeadingConfig<T> {
    fn default() -> Self {
        Self {
            mag_noise_std: T::lit(0.7),
            noise_floor: T::lit(0.02),
            gate: None,
            period: 0.1,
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
    /// Rate-proportional gyro noise density (scale-factor and misalignment errors as a random
    /// walk), 1/√Hz: each gyro step adds `gyro_rate_noise² |omega|² dt` rad² of attitude
    /// variance per axis, independent of the sample rate. Default
    /// [`DEFAULT_GYRO_RATE_NOISE`].
    pub gyro_rate_noise: T,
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
            gyro_rate_noise: T::lit(DEFAULT_GYRO_RATE_NOISE),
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
        check_non_negative(self.gyro_rate_noise, "gyro_rate_noise")?;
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
                check_non_negative_f64(c.period, "triaid.period")?;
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
            check_non_negative_f64(g.period, "gravity.period")?;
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
            check_non_negative_f64(h.period, "heading.period")?;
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
    /// Error estimate fused in this sample and not yet injected (zero between samples).
    pending: StateVec<T>,
    /// `sin²` of the TRIAD frames' smallest angle between the vectors (evaluated once).
    frame_min_sin2: T,
    /// Magnetic north in the nav frame, horizontal unit vector `(sin d, cos d)` for the
    /// declination `d` (evaluated once).
    north: (T, T),
    /// Low-passed specific force, body frame, m/s².
    accel_lp: Option<Vector3<T>>,
    /// Sensitivity of `accel_lp` to the bias error, `d accel_lp / d db`, (m/s²)/(rad/s).
    accel_lp_bias: Matrix3<T>,
    /// Variance of the white sensor noise left in `accel_lp`, in units of one sample's.
    accel_lp_var: T,
    /// Low-passed squared linear acceleration, (m/s²)².
    lin_acc2: T,
    /// Samples and time since the last gravity update (see [`GravityConfig::period`]).
    gravity_wait: (u32, f64),
    /// Heading innovations gathered since the last heading update (see
    /// [`HeadingConfig::period`]).
    heading_mean: HeadingMean<T>,
    /// Frame heading innovations gathered since the last frame update (see
    /// [`TriaidFusionConfig::period`]).
    frame_mean: HeadingMean<T>,
    /// Raw gyro rates summed over the samples at rest since the last zero-rate update,
    /// rad/s, and their duration, s (see [`RestConfig::period`]).
    rest_sum: (Vector3<T>, f64),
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

/// Scalar heading innovations gathered between two updates (see [`HeadingConfig::period`]),
/// combined by their information.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HeadingMean<T: Real> {
    /// `sum(1 / var_k)`, rad⁻².
    information: T,
    /// `sum(y_k / var_k)`, rad⁻¹.
    weighted: T,
    /// Time since the last update, s.
    time: f64,
}

impl<T: Real> HeadingMean<T> {
    fn new() -> Self {
        Self {
            information: T::zero(),
            weighted: T::zero(),
            time: 0.0,
        }
    }

    /// Adds the innovation `y` (rad) of variance `var` (rad²).
    fn add(&mut self, y: T, var: T) {
        let w = T::one() / var;
        self.information += w;
        self.weighted += y * w;
    }

    /// The prediction moved by `d` rad in the innovations' sense (an injection): each gathered
    /// innovation is now `y_k - d`.
    fn shift(&mut self, d: T) {
        self.weighted -= d * self.information;
    }

    /// The combined innovation and its variance, if anything was gathered; starts afresh.
    fn take(&mut self) -> Option<(T, T)> {
        let taken = (self.information > T::zero()).then(|| {
            (
                self.weighted / self.information,
                T::one() / self.information,
            )
        });
        *self = Self::new();
        taken
    }
}

/// An observation Jacobian `H` (M x [`N`]) by its nonzero blocks: the columns of the
/// attitude error and of the bias error (M x 3 each) and of the anchor's heading (M x 1);
/// the frame error's columns are always zero. `None` blocks are zero.
struct Jacobian<T: Real, const M: usize> {
    att: Option<SMatrix<T, M, 3>>,
    bias: Option<SMatrix<T, M, 3>>,
    anchor: Option<SVector<T, M>>,
}

/// The heading component of a TRIAD frame innovation `log(M̃ M̂ᵀ) = y` about the body-frame
/// `up`, and its marginal variance: the (0, 0) entry of `B P Bᵀ` for the basis `B` whose
/// first row is `upᵀ`; with `P` in the frame's axes and `upᵀ M = (up.s1, up.s2, up.s3)`, that
/// is `iso + extra (up.s1)² + 2 cross (up.s1) (up.s3)`, times `noise_scale`.
fn frame_heading<T: Real>(
    frame: &ObservationFrame<T>,
    y: &Vector3<T>,
    up: &Vector3<T>,
    noise_scale: T,
) -> (T, T) {
    let f = &frame.frame_covariance;
    let (u1, u3) = (
        up.dot(&frame.matrix.column(0)),
        up.dot(&frame.matrix.column(2)),
    );
    let var = (f.iso + f.extra * u1 * u1 + T::lit(2.0) * f.cross * u1 * u3) * noise_scale;
    (up.dot(y), var)
}

/// The observation row of a heading innovation about the body-frame `up`: its attitude part
/// and its anchor entry; `upᵀ` and 0 for the magnetometer, `-upᵀ` and 1 for a TRIAD frame
/// (whose heading is measured against the anchor).
fn heading_row<T: Real>(up: &Vector3<T>, frame: bool) -> (Vector3<T>, T) {
    if frame {
        (-up, T::one())
    } else {
        (*up, T::zero())
    }
}

/// Whether `time` (s) accumulated step by step has reached `period` (s) at a step `dt` (s):
/// half a step of slack, so that rounding in the sum of the steps does not cost a sample.
fn period_elapsed(time: f64, dt: f64, period: f64) -> bool {
    time + 0.5 * dt >= period
}

/// Two unit vectors completing the unit vector `up` to a right-handed orthonormal basis
/// `(up, e1, e2)`: the tangent plane of the up direction.
fn tangent_basis<T: Real>(up: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    let helper = if up.x.abs() < T::lit(0.8) {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = up.cross(&helper).normalize();
    let e2 = up.cross(&e1);
    (e1, e2)
}

/// `atan2(s, c)`, by the Taylor series of `atan(s / c)` when that ratio is below 0.05
/// (`c > 0`; the heading innovations of a tracking filter), where the terms to the 11th
/// power are exact to f64 rounding (the first omitted, `z^13 / 13`, is below 1e-18 of `z`),
/// and by `atan2` otherwise.
fn small_atan2<T: Real>(s: T, c: T) -> T {
    if c > T::zero() && s.abs() <= T::lit(0.05) * c {
        let z = s / c;
        let z2 = z * z;
        let series = T::lit(-1.0 / 11.0);
        let series = series * z2 + T::lit(1.0 / 9.0);
        let series = series * z2 - T::lit(1.0 / 7.0);
        let series = series * z2 + T::lit(1.0 / 5.0);
        let series = series * z2 - T::lit(1.0 / 3.0);
        z + z * z2 * series
    } else {
        s.atan2(c)
    }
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
            pending: StateVec::zeros(),
            frame_min_sin2: config.triaid.map_or(T::zero(), |c| c.triad.min_sin2()),
            north: config.declination.sin_cos(),
            n: match (config.propagation, config.triaid) {
                (Propagation::Triaid, _) => N,
                (Propagation::Gyro, Some(_)) => FRAME,
                (Propagation::Gyro, None) => ANCHOR,
            },
            accel_lp: None,
            accel_lp_bias: Matrix3::zeros(),
            accel_lp_var: T::one(),
            lin_acc2: T::zero(),
            gravity_wait: (0, 0.0),
            heading_mean: HeadingMean::new(),
            frame_mean: HeadingMean::new(),
            rest_sum: (Vector3::zeros(), 0.0),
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
        // C = R M̃_0: the anchor's error is the frame's (already in the attitude's, `p0`) and
        // the reference heading's, `sc` about the nav vertical; in the body frame that turn is
        // about `up = Rᵀ z`.
        let sc2 = self.config.anchor_heading_std * self.config.anchor_heading_std;
        let up: Vector3<T> = r.row(2).transpose();
        let p0 = init.covariance;
        p.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(p0 + up * up.transpose() * sc2));
        if self.n > ANCHOR {
            // Without TRIAID frames nothing observes the anchor: it is left out of the state
            // (its correlation with the attitude would change no estimate).
            for i in 0..3 {
                p[(ATT + i, ANCHOR)] = up[i] * sc2;
                p[(ANCHOR, ATT + i)] = up[i] * sc2;
            }
            p[(ANCHOR, ANCHOR)] = sc2;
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
        self.pending = StateVec::zeros();
        self.triaid = triaid;
        self.gyro = gyro;
        self.accel_lp = Some(sample.accel);
        self.accel_lp_bias = Matrix3::zeros();
        self.accel_lp_var = T::one();
        self.lin_acc2 = T::zero();
        self.gravity_wait = (0, 0.0);
        self.heading_mean = HeadingMean::new();
        self.frame_mean = HeadingMean::new();
        self.rest_sum = (Vector3::zeros(), 0.0);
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
    ///
    /// Returns the body-frame rotation of the step, `start_from_end`, and its matrix
    /// transposed, `end_from_start` (coordinates in the previous body frame to the new one).
    fn apply_increment(&mut self, inc: &AngularIncrement<T>) -> (UnitQuaternion<T>, Matrix3<T>) {
        let Some(mut x) = self.x else {
            return (UnitQuaternion::identity(), Matrix3::identity());
        };
        let dt = inc.dt;
        let turn = match (inc.endpoints, self.config.triaid.map(|c| c.correlation)) {
            (Some(e), Some(TriaidCorrelation::Exact)) => {
                let da = e.end_from_start();
                let step = so3::exp(&inc.dtheta);
                x.nav_from_body *= step;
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
                (step, da)
            }
            (Some(_), _) => {
                // Independent (for comparison): white noise with the eq. 14 covariance.
                let step = so3::exp(&inc.dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                self.rotate_block(ATT, &phi);
                let mut v = self.p.fixed_view_mut::<3, 3>(ATT, ATT);
                v += inc.covariance;
                (step, phi)
            }
            (None, _) => {
                let dtheta = inc.dtheta - x.bias * dt;
                let step = so3::exp(&dtheta);
                x.nav_from_body *= step;
                let phi = rot(&step).transpose();
                let mut noise = inc.covariance;
                if self.config.gyro_rate_noise > T::zero() && dt > T::zero() {
                    let r = self.config.gyro_rate_noise;
                    let v = r * r * dtheta.norm_squared() / dt;
                    for i in 0..3 {
                        noise[(i, i)] += v;
                    }
                }
                if self.config.gyro_scale_std > T::zero() {
                    let scale = self.config.gyro_scale_std * dtheta.norm();
                    for i in 0..3 {
                        noise[(i, i)] += scale * scale;
                    }
                }
                match self.n {
                    ANCHOR => self.propagate_gyro::<ANCHOR>(&phi, dt, &noise),
                    FRAME => self.propagate_gyro::<FRAME>(&phi, dt, &noise),
                    _ => self.propagate_gyro::<N>(&phi, dt, &noise),
                }
                let k2 = self.config.bias_random_walk * self.config.bias_random_walk * dt;
                for i in BIAS..BIAS + 3 {
                    self.p[(i, i)] += k2;
                }
                (step, phi)
            }
        };
        if self.n > ANCHOR {
            let rw = self.config.anchor_heading_random_walk;
            self.p[(ANCHOR, ANCHOR)] += rw * rw * dt;
        }
        x.nav_from_body = UnitQuaternion::new_normalize(x.nav_from_body.into_inner());
        self.x = Some(x);
        turn
    }

    /// The covariance part of a gyro propagation, on the `A` (`== self.n`) leading states:
    /// `phi` the transition of the attitude error, `dt` s, `q` the attitude noise added.
    fn propagate_gyro<const A: usize>(&mut self, phi: &Matrix3<T>, dt: T, q: &Matrix3<T>) {
        // F = [[phi, -I dt], [0, I]] on (ATT, BIAS), the identity elsewhere: only the ATT
        // rows of F P differ from P, and only the ATT block of F P Fᵀ needs F again.
        // Column-major storage, `p[column][row]`, and P symmetric: plain array indexing with
        // sizes known at compile time (nalgebra's checked indexing and strided views cost
        // several times more here).
        let p = &mut self.p.data.0;
        let f = &phi.data.0;
        // rows[r][j] = sum_k phi[r][k] P[k][j] - dt P[BIAS + r][j], read down the columns
        // `p[k]` (P[k][j] = p[k][j] by symmetry), contiguous in j.
        let mut rows = [[T::zero(); A]; 3];
        for (r, row) in rows.iter_mut().enumerate() {
            for j in 0..A {
                row[j] =
                    f[0][r] * p[0][j] + f[1][r] * p[1][j] + f[2][r] * p[2][j] - p[BIAS + r][j] * dt;
            }
        }
        let mut aa = [[T::zero(); 3]; 3];
        for (r, row) in rows.iter().enumerate() {
            for c in 0..3 {
                aa[r][c] = row[0] * f[0][c] + row[1] * f[1][c] + row[2] * f[2][c]
                    - row[BIAS + c] * dt
                    + q[(r, c)];
            }
        }
        for j in 3..A {
            for r in 0..3 {
                p[j][r] = rows[r][j];
                p[r][j] = rows[r][j];
            }
        }
        let half = T::lit(0.5);
        for r in 0..3 {
            for c in 0..3 {
                p[c][r] = (aa[r][c] + aa[c][r]) * half;
            }
        }
    }

    /// Writes new rows `i..i+3` of a symmetric `P` (`rows`, 3 x N) and their transpose as the
    /// columns, with the diagonal block replaced by the symmetric part of `diag`.
    fn set_block_rows(&mut self, i: usize, rows: &SMatrix<T, 3, N>, diag: &Matrix3<T>) {
        let n = self.n.min(N);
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

    /// `P <- G P Gᵀ` with `G` the identity except `I - [a]x` in the attitude block: `G v =
    /// v - a x v` for each column of the attitude rows, then for each row of the new diagonal
    /// block (the reset Jacobian, without forming the matrix product); on the `A`
    /// (`== self.n`) leading states.
    // Index loops over fixed sizes are the clearest form of this kernel (several arrays
    // indexed together).
    #[allow(clippy::needless_range_loop)]
    fn reset_attitude<const A: usize>(&mut self, a: &Vector3<T>) {
        let turn = |v: [T; 3]| {
            [
                v[0] - (a.y * v[2] - a.z * v[1]),
                v[1] - (a.z * v[0] - a.x * v[2]),
                v[2] - (a.x * v[1] - a.y * v[0]),
            ]
        };
        let p = &mut self.p.data.0;
        for j in ATT + 3..A {
            let v = turn([p[j][0], p[j][1], p[j][2]]);
            for r in 0..3 {
                p[j][r] = v[r];
                p[r][j] = v[r];
            }
        }
        // The diagonal block: G Pₐₐ Gᵀ, columns then rows, then its symmetric part.
        let mut d = [[T::zero(); 3]; 3];
        for c in 0..3 {
            d[c] = turn([p[c][0], p[c][1], p[c][2]]);
        }
        // d[c][r] now holds (G P)[r][c]; turn its rows.
        for r in 0..3 {
            let v = turn([d[0][r], d[1][r], d[2][r]]);
            for c in 0..3 {
                d[c][r] = v[c];
            }
        }
        let half = T::lit(0.5);
        for r in 0..3 {
            for c in 0..3 {
                p[c][r] = (d[c][r] + d[r][c]) * half;
            }
        }
    }

    /// `P <- B P Bᵀ` where `B` is the identity except the 3x3 block `m` at `(i, i)`.
    fn rotate_block(&mut self, i: usize, m: &Matrix3<T>) {
        let rows = m * self.p.fixed_rows::<3>(i);
        let diag = rows.fixed_columns::<3>(i) * m.transpose();
        self.set_block_rows(i, &rows, &diag);
    }

    /// The Kalman update with innovation `y` (taken at the nominal state), Jacobian `h` and
    /// noise `r`. With `heading_up` (the
    /// body-frame up direction) the gain of the first component is restricted to heading:
    /// its attitude part keeps only its component along `up`, the bias and frame parts
    /// nothing, the anchor heading its own (the Joseph form keeps the covariance right for
    /// such a gain). The error estimate is accumulated in `pending`, not injected.
    fn fuse<const M: usize>(
        &mut self,
        y: &SVector<T, M>,
        h: &Jacobian<T, M>,
        r: &SMatrix<T, M, M>,
        gate: Option<T>,
        heading_up: Option<&Vector3<T>>,
    ) -> FusionOutcome<T> {
        // The rows of P beyond the active states are zero, so are those of U, K and V: the
        // arithmetic is done on the active states only, with sizes known at compile time.
        match self.n {
            ANCHOR => self.fuse_active::<ANCHOR, M>(y, h, r, gate, heading_up),
            FRAME => self.fuse_active::<FRAME, M>(y, h, r, gate, heading_up),
            _ => self.fuse_active::<N, M>(y, h, r, gate, heading_up),
        }
    }

    /// [`Self::fuse`] on the `A` (`== self.n`) leading states.
    // Index loops over fixed sizes are the clearest form of this kernel (several arrays
    // indexed together).
    #[allow(clippy::needless_range_loop)]
    fn fuse_active<const A: usize, const M: usize>(
        &mut self,
        y: &SVector<T, M>,
        h: &Jacobian<T, M>,
        r: &SMatrix<T, M, M>,
        gate: Option<T>,
        heading_up: Option<&Vector3<T>>,
    ) -> FusionOutcome<T> {
        // Column-major storage, `p[column][row]`; the factors below are kept as M rows of A
        // entries, so that every inner loop runs over contiguous state indices.
        let p = &self.p.data.0;
        // The innovation against the nominal state corrected by the pending estimate, and
        // U = P Hᵀ (M x A) and S = H U + R, from the nonzero columns of H. Every loop has
        // bounds known at compile time, so that they unroll and vectorise.
        let mut ye = *y;
        let mut u = [[T::zero(); A]; M];
        let mut column = |j: usize, hj: &SVector<T, M>| {
            for m in 0..M {
                ye[m] -= hj[m] * self.pending[j];
                for i in 0..A {
                    u[m][i] += p[j][i] * hj[m];
                }
            }
        };
        for (first, block) in [(ATT, &h.att), (BIAS, &h.bias)] {
            if let Some(b) = block {
                for k in 0..3 {
                    column(first + k, &b.column(k).into_owned());
                }
            }
        }
        if let (Some(a), true) = (&h.anchor, A > ANCHOR) {
            column(ANCHOR, a);
        }
        let mut s = *r;
        for m in 0..M {
            for l in 0..M {
                let mut acc = T::zero();
                for (first, block) in [(ATT, &h.att), (BIAS, &h.bias)] {
                    if let Some(b) = block {
                        for k in 0..3 {
                            acc += b[(m, k)] * u[l][first + k];
                        }
                    }
                }
                if let (Some(a), true) = (&h.anchor, A > ANCHOR) {
                    acc += a[m] * u[l][ANCHOR.min(A - 1)];
                }
                s[(m, l)] += acc;
            }
        }
        let mut pad = Vector3::zeros();
        let mut var = Vector3::zeros();
        for i in 0..M.min(3) {
            pad[i] = ye[i];
            var[i] = s[(i, i)];
        }
        let Some(s_inv) = s.try_inverse() else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            };
        };
        let w = s_inv * ye;
        let d2 = ye.dot(&w);
        let ratio = gate.map_or(T::zero(), |g| d2 / g);
        if !(ratio <= T::one()) {
            return FusionOutcome::Rejected {
                reason: RejectReason::InnovationGate,
                test_ratio: Some(ratio),
            };
        }
        // K = U S⁻¹ (kept as Kᵀ, M x A).
        let mut k = [[T::zero(); A]; M];
        for (m, km) in k.iter_mut().enumerate() {
            for (l, ul) in u.iter().enumerate() {
                let c = s_inv[(l, m)];
                for (kmi, uli) in km.iter_mut().zip(ul.iter()) {
                    *kmi += *uli * c;
                }
            }
        }
        if let Some(up) = heading_up {
            let k0 = &mut k[0];
            let along = up.x * k0[ATT] + up.y * k0[ATT + 1] + up.z * k0[ATT + 2];
            for i in 0..3 {
                k0[ATT + i] = up[i] * along;
                // The bias is left alone: a heading correction moving the bias, even only
                // along the current vertical, would turn into tilt once the body rotates.
                k0[BIAS + i] = T::zero();
            }
            for v in k0.iter_mut().skip(FRAME) {
                *v = T::zero();
            }
        }
        // dx = K (y - H dx_pending); with the optimal gain that is U S⁻¹ (...) = U w.
        for (km, ym) in k.iter().zip(ye.iter()) {
            for (d, kmi) in self.pending.iter_mut().zip(km.iter()) {
                *d += *kmi * *ym;
            }
        }
        // Joseph form, (I - K H) P (I - K H)ᵀ + K R Kᵀ, multiplied out:
        //   P - K Uᵀ - U Kᵀ + K S Kᵀ = P + V Kᵀ - K Uᵀ,  V = K S - U,
        // the same expression for any gain (V = 0 for the optimal one; not for the projected
        // heading gain). Each term is an outer product of A x M factors, so the update costs
        // O(A² M) instead of the O(A³) of forming I - K H; it is computed on the upper
        // triangle and mirrored, so P stays exactly symmetric.
        let mut v = [[T::zero(); A]; M];
        for (m, vm) in v.iter_mut().enumerate() {
            for (vmi, umi) in vm.iter_mut().zip(u[m].iter()) {
                *vmi = -*umi;
            }
            for (l, kl) in k.iter().enumerate() {
                let c = s[(l, m)];
                for (vmi, kli) in vm.iter_mut().zip(kl.iter()) {
                    *vmi += *kli * c;
                }
            }
        }
        // The upper triangle, mirrored so that P stays exactly symmetric (the loops have
        // fixed bounds, so that they unroll; the test `i <= j` is then resolved at compile
        // time).
        let p = &mut self.p.data.0;
        for j in 0..A {
            for i in 0..A {
                if i <= j {
                    let mut d = T::zero();
                    for m in 0..M {
                        d += v[m][i] * k[m][j] - k[m][i] * u[m][j];
                    }
                    let e = p[j][i] + d;
                    p[j][i] = e;
                    p[i][j] = e;
                }
            }
        }
        FusionOutcome::Fused {
            innovation: pad,
            innovation_variance: var,
            test_ratio: ratio,
        }
    }
    /// Gathers a heading innovation (see [`Self::fuse_heading`] for `frame`) for the next
    /// update, after its own chi-square test against the current prediction (so that an
    /// outlier is left out alone, as when each value is fused); returns the rejection.
    fn gather(
        &mut self,
        y: T,
        var: T,
        up: &Vector3<T>,
        frame: bool,
        gate: Option<T>,
    ) -> Option<FusionOutcome<T>> {
        // With the row h of `fuse_heading`: y - h dx_pending and h P hᵀ + var.
        let (att, anchor) = heading_row(up, frame);
        let pa = self.p.fixed_view::<3, 3>(ATT, ATT);
        let mut s = (att.transpose() * pa * att)[(0, 0)] + var;
        let mut ye = y - att.dot(&self.pending.fixed_rows::<3>(ATT).into_owned());
        if frame && self.n > ANCHOR {
            let pac = self.p.fixed_view::<3, 1>(ATT, ANCHOR).into_owned();
            s += anchor * anchor * self.p[(ANCHOR, ANCHOR)] + T::lit(2.0) * anchor * att.dot(&pac);
            ye -= anchor * self.pending[ANCHOR];
        }
        if let Some(g) = gate {
            let ratio = ye * ye / s / g;
            if !(ratio <= T::one()) {
                return Some(FusionOutcome::Rejected {
                    reason: RejectReason::InnovationGate,
                    test_ratio: Some(ratio),
                });
            }
        }
        let mean = if frame {
            &mut self.frame_mean
        } else {
            &mut self.heading_mean
        };
        mean.add(y, var);
        None
    }

    /// The body-frame up direction of the nominal attitude (`z` before initialisation).
    fn predicted_up(&self) -> Vector3<T> {
        self.x.as_ref().map_or(Vector3::z(), |x| {
            x.nav_from_body.inverse_transform_vector(&Vector3::z())
        })
    }

    /// Injects the pending error estimate into the nominal state and resets the covariance.
    fn inject(&mut self) {
        let dx = self.pending;
        self.pending = StateVec::zeros();
        let Some(mut x) = self.x else { return };
        if dx.iter().all(|v| *v == T::zero()) {
            return;
        }
        let dth: Vector3<T> = dx.fixed_rows::<3>(ATT).into_owned();
        // Heading innovations gathered for a later update are relative to the prediction:
        // this correction moves it by `H dx` (`up . dth` for the magnetometer, `-up . dth +
        // dc` for the frames).
        if self.heading_mean.information > T::zero() || self.frame_mean.information > T::zero() {
            let up = self.predicted_up();
            let dc = if self.n > ANCHOR {
                dx[ANCHOR]
            } else {
                T::zero()
            };
            for (mean, frame) in [
                (&mut self.heading_mean, false),
                (&mut self.frame_mean, true),
            ] {
                let (att, anchor) = heading_row(&up, frame);
                mean.shift(att.dot(&dth) + anchor * dc);
            }
        }
        x.nav_from_body =
            UnitQuaternion::new_normalize((x.nav_from_body * so3::exp(&dth)).into_inner());
        let db: Vector3<T> = dx.fixed_rows::<3>(BIAS).into_owned();
        x.bias += db;
        // Re-express the low-passed accelerometer as if it had been filtered with the new bias.
        if let Some(lp) = self.accel_lp.as_mut() {
            *lp += self.accel_lp_bias * db;
        }
        if self.n > ANCHOR {
            // C <- Rz(dc) C. A turn about the fixed nav vertical leaves the anchor's heading
            // error as it is: no reset term.
            let half_turn = so3::exp(&Vector3::new(T::zero(), T::zero(), dx[ANCHOR]));
            let (w, s) = (half_turn.w, half_turn.k);
            let (sin, cos) = (T::lit(2.0) * w * s, w * w - s * s);
            let mut c = x.nav_from_triad.into_inner();
            for col in 0..3 {
                let (c0, c1) = (c[(0, col)], c[(1, col)]);
                c[(0, col)] = cos * c0 - sin * c1;
                c[(1, col)] = sin * c0 + cos * c1;
            }
            x.nav_from_triad = Rotation3::from_matrix_unchecked(c);
        }
        self.x = Some(x);
        // Reset Jacobian of the body-frame attitude error: G = I - [dth/2]x.
        let a = dth * T::lit(0.5);
        match self.n {
            ANCHOR => self.reset_attitude::<ANCHOR>(&a),
            FRAME => self.reset_attitude::<FRAME>(&a),
            _ => self.reset_attitude::<N>(&a),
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
        let outcome = self.observe_gravity(accel, bias_sensitivity, noise_std, gate);
        self.inject();
        outcome
    }

    /// [`Self::correct_gravity`] without the injection.
    fn observe_gravity(
        &mut self,
        accel: &Vector3<T>,
        bias_sensitivity: &Matrix3<T>,
        noise_std: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        if self.x.is_none() {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        }
        let n = accel.norm();
        if !(n > T::zero()) {
            return FusionOutcome::Rejected {
                reason: RejectReason::AccelerationNorm,
                test_ratio: None,
            };
        }
        let meas = accel / n;
        let up = self.predicted_up();
        let (e1, e2) = tangent_basis(&up);
        let y = Vector2::new(e1.dot(&meas), e2.dot(&meas));
        // d up / d dtheta = [up]x, and with e2 = up x e1: e1ᵀ [up]x = -e2ᵀ, e2ᵀ [up]x = e1ᵀ.
        let h_att = SMatrix::<T, 2, 3>::from_rows(&[-e2.transpose(), e1.transpose()]);
        // unit(accel) = u_true - (I - u uᵀ) D db / |accel|.
        let basis = SMatrix::<T, 2, 3>::from_rows(&[e1.transpose(), e2.transpose()]);
        let h = Jacobian {
            att: Some(h_att),
            bias: Some(basis * bias_sensitivity * (-T::one() / n)),
            anchor: None,
        };
        let r = Matrix2::from_diagonal_element(noise_std * noise_std);
        self.fuse(&y, &h, &r, gate, None)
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
        self.x?;
        let n = lp.norm();
        if !(n > T::zero()) {
            return None;
        }
        let up = self.predicted_up();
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
        let outcome = self.observe_heading(mag);
        self.inject();
        outcome
    }

    /// [`Self::correct_heading`] without the injection.
    fn observe_heading(&mut self, mag: &Vector3<T>) -> FusionOutcome<T> {
        match self.heading_innovation(mag) {
            Ok((y, var, up)) => {
                self.fuse_heading(y, var, &up, false, self.config.heading.and_then(|h| h.gate))
            }
            Err(rejected) => rejected,
        }
    }

    /// The heading innovation of a fresh magnetometer value (body frame): the angle, rad,
    /// from the measured horizontal field to magnetic north, its variance, rad², and the
    /// body-frame up direction it was taken about.
    fn heading_innovation(&self, mag: &Vector3<T>) -> Result<(T, T, Vector3<T>), FusionOutcome<T>> {
        let (Some(x), Some(cfg)) = (self.x.as_ref(), self.config.heading.as_ref()) else {
            return Err(FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            });
        };
        let norm = mag.norm();
        let h_nav = x.nav_from_body.transform_vector(mag);
        let hor2 = h_nav.x * h_nav.x + h_nav.y * h_nav.y;
        if !(hor2 > (norm * T::lit(0.1)) * (norm * T::lit(0.1))) {
            return Err(FusionOutcome::Rejected {
                reason: RejectReason::Degenerate,
                test_ratio: None,
            });
        }
        // The angle from the horizontal field to magnetic north (unit vector `n` in the nav
        // horizontal plane), positive about nav z: atan2(h x n, h . n), within (-pi, pi].
        let (nx, ny) = self.north;
        let y = small_atan2(h_nav.x * ny - h_nav.y * nx, h_nav.x * nx + h_nav.y * ny);
        let up = self.predicted_up();
        let var = cfg.mag_noise_std * cfg.mag_noise_std / hor2 + cfg.noise_floor * cfg.noise_floor;
        Ok((y, var, up))
    }

    /// Fuses a heading innovation `y` (rad, variance `var`) about the body-frame `up`: of the
    /// magnetometer (Jacobian `upᵀ` on the attitude) or of a TRIAD frame (`-upᵀ` on the
    /// attitude, 1 on the anchor).
    fn fuse_heading(
        &mut self,
        y: T,
        var: T,
        up: &Vector3<T>,
        frame: bool,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let (att, anchor) = heading_row(up, frame);
        let h = Jacobian {
            att: Some(att.transpose()),
            bias: None,
            anchor: frame.then(|| SVector::<T, 1>::new(anchor)),
        };
        let y = SVector::<T, 1>::new(y);
        let r = SMatrix::<T, 1, 1>::new(var);
        self.fuse(&y, &h, &r, gate, Some(up))
    }

    /// Fuses a TRIAD frame (built from this sample) against the prediction `R̂ᵀ Ĉ`.
    pub fn correct_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        components: FrameComponents,
        noise_scale: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let outcome = self.observe_frame(frame, components, noise_scale, gate);
        self.inject();
        outcome
    }

    /// The innovation `log(M̃ M̂ᵀ)` of a TRIAD frame against the prediction `M̂ = R̂ᵀ Ĉ`, rad,
    /// body frame, and the body-frame up direction; `None` before initialisation.
    fn frame_innovation(&self, frame: &ObservationFrame<T>) -> Option<(Vector3<T>, Vector3<T>)> {
        let x = self.x.as_ref()?;
        let r_hat = rot(&x.nav_from_body);
        let predicted = r_hat.transpose() * x.nav_from_triad.into_inner();
        let y = so3::log_matrix(&(frame.matrix * predicted.transpose()));
        Some((y, r_hat.row(2).transpose()))
    }

    /// [`Self::correct_frame`] without the injection.
    fn observe_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        components: FrameComponents,
        noise_scale: T,
        gate: Option<T>,
    ) -> FusionOutcome<T> {
        let Some((y, up)) = self.frame_innovation(frame) else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        // Express the innovation in the basis (up, e1, e2) of the predicted body frame: the
        // component about up is the magnetometer's (heading); it may only turn the estimate
        // about the vertical, like the heading observation, so a magnetic disturbance that
        // passes the tests still cannot tilt the estimate.
        if components == FrameComponents::Heading {
            let (y, var) = frame_heading(frame, &y, &up, noise_scale);
            return self.fuse_heading(y, var, &up, true, gate);
        }
        let (e1, e2) = tangent_basis(&up);
        let b = Matrix3::from_rows(&[up.transpose(), e1.transpose(), e2.transpose()]);
        let y = b * y;
        // H = B [-I at ATT, R̂ᵀ z at ANCHOR], and B R̂ᵀ z = B up = (1, 0, 0): the anchor's
        // heading enters the heading component only.
        let h = Jacobian {
            att: Some(-b),
            bias: None,
            anchor: Some(Vector3::x()),
        };
        // B P Bᵀ, with P in its frame's axes: the frame seen in the basis B is B M.
        let r = frame.frame_covariance.in_body(&(b * frame.matrix)) * noise_scale;
        self.fuse(&y, &h, &r, gate, Some(&up))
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
        let outcome = self.observe_zero_rate(rate, dt);
        self.inject();
        outcome
    }

    /// [`Self::correct_zero_rate`] without the injection.
    fn observe_zero_rate(&mut self, rate: &Vector3<T>, dt: T) -> FusionOutcome<T> {
        let Some(x) = self.x else {
            return FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            };
        };
        let y = rate - x.bias;
        let h = Jacobian {
            att: None,
            bias: Some(Matrix3::identity()),
            anchor: None,
        };
        let nd = self.config.gyro.noise_density;
        let r = Matrix3::from_diagonal_element(nd * nd / dt);
        self.fuse(&y, &h, &r, None, None)
    }

    fn step(&mut self, sample: &ImuSample<T>, dt: f64) -> Result<(), FilterError> {
        // The parts of the configuration read here are copied one by one (copying it whole,
        // half a kilobyte, was a noticeable part of a step).
        let propagation = self.config.propagation;
        let dt_t = T::lit(dt);
        let mut frame_outcome = None;
        // Build the TRIAD frame first so that a degenerate frame does not change the state.
        let frame = match (&self.config.triaid, sample.mag) {
            (Some(c), Some(m)) => {
                match ObservationFrame::from_vectors_with(
                    &sample.accel,
                    &m,
                    &c.triad,
                    self.frame_min_sin2,
                    sample.t,
                ) {
                    Ok(f) => Some(f),
                    Err(MeasurementError::NearlyParallel { .. }) => {
                        frame_outcome = Some(FusionOutcome::Rejected {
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
        // Propagation: everything that can fail happens before the state changes. (Each
        // source is copied and pushed only when it propagates: the other is not used.)
        let mut gyro_after = None;
        let mut triaid_after = None;
        let inc = match propagation {
            Propagation::Gyro => {
                let mut gyro = self.gyro;
                let inc = gyro.push(sample)?;
                gyro_after = Some(gyro);
                inc
            }
            Propagation::Triaid => {
                let mut triaid = self.triaid;
                let inc = match (frame.is_some(), triaid.as_mut()) {
                    (true, Some(src)) => src.push(sample)?,
                    _ => None,
                };
                triaid_after = Some(triaid);
                inc
            }
        };
        if let Some(inc) = &inc {
            check_increment(inc)?;
        }
        if let Some(g) = gyro_after {
            self.gyro = g;
        }
        if let Some(t) = triaid_after {
            self.triaid = t;
        }
        // Nothing fails from here on: the status is written in place.
        self.status = StepStatus {
            t: sample.t,
            initialised: true,
            triaid: frame_outcome,
            ..StepStatus::default()
        };
        // The rotation from the previous body frame to this one, for the low-passes: the
        // step's quaternion and `end_from_start` matrix.
        let mut body_change = (UnitQuaternion::identity(), Matrix3::identity());
        if let Some(inc) = inc {
            body_change = self.apply_increment(&inc);
            let fused = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
            match propagation {
                Propagation::Gyro => self.status.gyro = fused,
                Propagation::Triaid => self.status.triaid = fused,
            }
        }
        let x = self.x.expect("initialised");
        if self.accel_rejected_since.is_some() {
            self.accel_rejected_rotation += body_change.0.angle();
        }
        // Rest detection and zero-rate updates (gyro only).
        if let (Some(rc), Propagation::Gyro) = (&{ self.config.zero_rate }, propagation) {
            let at_rest =
                self.rest
                    .update(rc, sample.t, dt, &(sample.gyro - x.bias), &sample.accel);
            self.status.at_rest = at_rest;
            if at_rest {
                // The raw rates at rest, averaged over `rc.period`: the mean over a time `T`
                // measures the bias with the variance `nd² / T`, the information of the
                // samples one by one (the bias does not change over `T`).
                let (sum, time) = &mut self.rest_sum;
                *sum += sample.gyro * dt_t;
                *time += dt;
                if period_elapsed(*time, dt, rc.period) {
                    let (sum, time) =
                        core::mem::replace(&mut self.rest_sum, (Vector3::zeros(), 0.0));
                    self.status.zero_rate = Some(match self.zero_rate_motion(rc) {
                        Some(ratio) => FusionOutcome::Rejected {
                            reason: RejectReason::InnovationGate,
                            test_ratio: Some(ratio),
                        },
                        None => self.observe_zero_rate(&(sum / T::lit(time)), T::lit(time)),
                    });
                }
                let a = lowpass_alpha::<T>(dt, 10.0);
                self.gravity += (sample.accel.norm() - self.gravity) * a;
            } else {
                self.rest_sum = (Vector3::zeros(), 0.0);
            }
        }
        // The recent linear acceleration: measured minus predicted specific force, squared
        // norm low-passed, (m/s²)². Only tracked when it is used.
        if let Some(tau) = self
            .config
            .gravity
            .as_ref()
            .and_then(|g| (g.acceleration_gain > T::zero()).then_some(g.acceleration_tau))
        {
            let lin = sample.accel - self.predicted_up() * self.gravity;
            self.lin_acc2 += (lin.norm_squared() - self.lin_acc2) * lowpass_alpha::<T>(dt, tau);
        }
        let lp_white_factor;
        // The accelerometer low-passed in the gyro-rotated body frame, kept whatever is
        // fused (the gravity observation and the TRIAID external-acceleration test use it).
        {
            let tau = self
                .config
                .gravity
                .as_ref()
                .and_then(|g| g.tau)
                .unwrap_or(DEFAULT_ACCEL_TAU);
            let g = self.gravity;
            let norm_ok = self
                .config
                .gravity
                .as_ref()
                .and_then(|gc| gc.norm_gate)
                .is_none_or(|gate| ((sample.accel.norm() - g) / g).abs() <= gate);
            let prev = self.accel_lp.unwrap_or(sample.accel);
            let rotated = body_change.1 * prev;
            let k_nom = T::one() - lowpass_alpha::<T>(dt, tau);
            let keep = if norm_ok { k_nom } else { T::one() };
            // The past samples were rotated with the bias estimate: with the true bias b + db
            // each step rotates by -db dt more, so d lp / d db follows
            // D <- keep (dAᵀ D - dt [dAᵀ lp_prev]x).
            if propagation == Propagation::Gyro {
                let da_t = body_change.1;
                self.accel_lp_bias =
                    (da_t * self.accel_lp_bias - so3::skew(&rotated) * dt_t) * keep;
            }
            self.accel_lp = Some(rotated * keep + sample.accel * (T::one() - keep));
            self.accel_lp_var =
                self.accel_lp_var * keep * keep + (T::one() - keep) * (T::one() - keep);
            lp_white_factor = self.accel_lp_var * (T::one() + k_nom) / (T::one() - k_nom);
        }
        // Gravity.
        let mut external_acceleration = false;
        if let Some(gc) = &{ self.config.gravity } {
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
            // The low-passed vector is fused every `period`, standing for the samples since
            // the previous update; the raw one at every sample.
            let (waited, time) = &mut self.gravity_wait;
            *waited += 1;
            *time += dt;
            let due = gc.tau.is_none() || period_elapsed(*time, dt, gc.period);
            let samples = T::lit(f64::from(*waited));
            if due {
                self.gravity_wait = (0, 0.0);
            }
            self.status.gravity = due.then(|| match observed {
                Some(_) if ext.is_some() => FusionOutcome::Rejected {
                    reason: RejectReason::ExternalAcceleration,
                    test_ratio: ext,
                },
                Some(v) => {
                    let mut sd = gc.noise_std + gc.acceleration_gain * self.lin_acc2.sqrt() / g;
                    if gc.tau.is_some() {
                        sd *= (lp_white_factor / samples).sqrt();
                    }
                    let d = if gc.tau.is_some() {
                        self.accel_lp_bias
                    } else {
                        Matrix3::zeros()
                    };
                    self.observe_gravity(&v, &d, sd, gc.gate)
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
            Some(m) if self.config.heading.is_some() || self.config.triaid.is_some() => {
                // With the correction fused so far (not injected yet), to first order.
                let xx = self.x.expect("initialised");
                let dth: Vector3<T> = self.pending.fixed_rows::<3>(ATT).into_owned();
                let h_nav = xx.nav_from_body.transform_vector(&(m + dth.cross(&m)));
                let n = m.norm();
                let dip = (-h_nav.z / n).clamp(-T::one(), T::one()).asin();
                self.mag_gate
                    .test(&self.config.mag_disturbance, sample.t, n, dip, true)
            }
            _ => Ok(()),
        };
        // TRIAID as a measurement. (Growing the frame's accelerometer noise with the recent
        // linear acceleration was tried: the estimate of that acceleration includes the tilt
        // error, so a tilted estimate stops being corrected; on BROAD it ran away.)
        let frame_fusion = self.config.triaid.as_ref().map(|c| {
            (
                c.max_accel_deviation,
                c.components,
                c.noise_scale,
                c.gate,
                c.period,
            )
        });
        if let (Some(c), Propagation::Gyro) = (frame_fusion, propagation) {
            let (max_accel_deviation, components, noise_scale, gate, period) = c;
            // Heading-only frames are gathered over `period` (see `TriaidFusionConfig`).
            let gathered = components == FrameComponents::Heading && period > 0.0;
            if let Some(f) = &frame {
                let accelerated = match (max_accel_deviation, self.accel_lp) {
                    (Some(max), Some(lp)) => !(sample.accel.angle(&lp) <= max),
                    _ => false,
                } || external_acceleration;
                let outcome = match mag_ok {
                    Ok(()) if accelerated => Some(FusionOutcome::Rejected {
                        reason: RejectReason::ExternalAcceleration,
                        test_ratio: None,
                    }),
                    Ok(()) if gathered => match self.frame_innovation(f) {
                        Some((y, up)) => {
                            let (y, var) = frame_heading(f, &y, &up, noise_scale);
                            self.gather(y, var, &up, true, gate)
                        }
                        None => None,
                    },
                    Ok(()) => Some(self.observe_frame(f, components, noise_scale, gate)),
                    Err(reason) => Some(FusionOutcome::Rejected {
                        reason,
                        test_ratio: None,
                    }),
                };
                self.status.triaid = outcome;
            }
            if gathered {
                self.frame_mean.time += dt;
                if period_elapsed(self.frame_mean.time, dt, period) {
                    if let Some((y, var)) = self.frame_mean.take() {
                        let up = self.predicted_up();
                        self.status.triaid = Some(self.fuse_heading(y, var, &up, true, None));
                    }
                }
            }
        }
        // Heading, gathered over `period` with gyro propagation.
        if let Some((period, gate)) = self.config.heading.as_ref().map(|h| (h.period, h.gate)) {
            let gathered = period > 0.0 && propagation == Propagation::Gyro;
            if let Some(m) = sample.mag {
                self.status.heading = match mag_ok {
                    Ok(()) if gathered => match self.heading_innovation(&m) {
                        Ok((y, var, up)) => self.gather(y, var, &up, false, gate),
                        Err(rejected) => Some(rejected),
                    },
                    Ok(()) => Some(self.observe_heading(&m)),
                    Err(reason) => Some(FusionOutcome::Rejected {
                        reason,
                        test_ratio: None,
                    }),
                };
            }
            if gathered {
                self.heading_mean.time += dt;
                if period_elapsed(self.heading_mean.time, dt, period) {
                    if let Some((y, var)) = self.heading_mean.take() {
                        let up = self.predicted_up();
                        self.status.heading = Some(self.fuse_heading(y, var, &up, false, None));
                    }
                }
            }
        }
        self.inject();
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
