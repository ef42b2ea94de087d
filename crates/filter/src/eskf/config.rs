//! The ESKF's configuration: which increments propagate, the TRIAID, gravity, heading and
//! external-acceleration settings, and [`EskfConfig`] with its validation.

use triaid_measurement::{GyroConfig, GyroIncrements, Real, TriadConfig};

use super::carried_field::CarriedFieldConfig;
use super::gyro_fault::GyroFaultConfig;
use super::gyro_scale::GyroScaleConfig;
use super::hard_iron::HardIronConfig;
use super::heading::MagDisturbanceConfig;
use super::zero_rate::RestConfig;
use crate::common::{
    check_max_dt, check_non_negative, check_non_negative_f64, check_positive, check_positive_f64,
    invalid,
};
use crate::FilterError;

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

/// Whether the ESKF uses the magnetometer (see the module documentation, "Without a
/// magnetometer").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum MagnetometerUse {
    /// Uses it when the recording has one (the default): a fresh value within
    /// [`EskfConfig::mag_wait`] of the first sample starts the filter by TRIAD, as with
    /// [`Self::Required`]; without one the filter starts 6-axis, and the first fresh value
    /// that arrives later re-anchors the heading.
    #[default]
    Auto,
    /// Never: 6-axis from the first sample; magnetometer values are ignored (the filter
    /// reports [`uses_magnetometer`](crate::AttitudeFilter::uses_magnetometer) false, so it
    /// is scored on inclination).
    Off,
    /// Always: samples are refused until the first fresh value starts the filter by TRIAD.
    /// Required by TRIAID propagation.
    Required,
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
    /// None: the frames are built and kept only to bridge a faulted gyro (the gyro monitor,
    /// [`EskfConfig::gyro_fault`]); a healthy sample's accelerometer and magnetometer are
    /// fused as the gravity and heading observations alone, and the frames' anchor is not
    /// in the state. A frame's heading is the heading observation's with the raw
    /// accelerometer's tilt in place of the estimate's, so on a healthy gyro it adds the
    /// accelerometer's tilt noise (times `tan(dip)`) to what the heading observation of the
    /// same value already says.
    None,
}

/// TRIAID settings of the ESKF.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct TriaidFusionConfig<T> {
    /// TRIAD frame construction (anchor, minimum angle, sensor noise; in the ESKF the
    /// magnetometer noise is a fraction of the field norm, see
    /// [`HeadingConfig::mag_noise_relative`]). Default [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Treatment of the correlation. Default exact.
    pub correlation: TriaidCorrelation,
    /// Factor on each frame's covariance (unitless, >= 1). Use
    /// [`SHARED_SAMPLES_VARIANCE_SCALE`] when the same samples are also fused as gravity
    /// and heading observations, so that their information is not counted twice. Default 1.
    ///
    /// [`SHARED_SAMPLES_VARIANCE_SCALE`]: crate::presets::SHARED_SAMPLES_VARIANCE_SCALE
    pub noise_scale: T,
    /// Chi-square gate on the fused components of the frame innovation (squared Mahalanobis
    /// distance); `None` disables it. Default [`CHI2_999_3DOF`] (99.9 %;
    /// [`CHI2_999_1DOF`] is that for the heading alone).
    ///
    /// [`CHI2_999_3DOF`]: crate::presets::CHI2_999_3DOF
    /// [`CHI2_999_1DOF`]: crate::presets::CHI2_999_1DOF
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub gate: Option<T>,
    /// Which components of the frame innovation are fused. Default all.
    pub components: FrameComponents,
    /// With [`FrameComponents::Heading`] (and gyro propagation): time over which the frames'
    /// heading innovations are gathered into one update, s, as for
    /// [`HeadingConfig::period`] (the gate then applies to their combination); 0 fuses each
    /// frame. Default [`UPDATE_PERIOD`].
    ///
    /// [`UPDATE_PERIOD`]: crate::presets::UPDATE_PERIOD
    pub period: f64,
    /// External-acceleration test: a frame is not fused when its accelerometer direction is
    /// more than this angle (rad) away from the low-passed accelerometer (rotated into the
    /// same body frame by the gyro). Sensor data against sensor data, so the test does not
    /// depend on the estimate. `None` disables it. Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub max_accel_deviation: Option<T>,
    /// The accelerometer's residual bias after calibration, standard deviation per axis,
    /// m/s², that the reported attitude covariance
    /// ([`AttitudeFilter::attitude_covariance`](crate::AttitudeFilter::attitude_covariance))
    /// covers where the frames are the only tilt reference (their tilt fused,
    /// [`FrameComponents::All`], with gyro propagation and no gravity observation): a bias
    /// `b` tilts every frame's anchor by `b / g`, which no frame can see, so each tilt axis
    /// gets `(residual_bias / g)²`, as [`GravityConfig::residual_bias`] gives the gravity
    /// observation's. The filter's own covariance, which weighs the frames, is left alone.
    /// Default [`ACCEL_RESIDUAL_BIAS`].
    ///
    /// [`ACCEL_RESIDUAL_BIAS`]: crate::presets::ACCEL_RESIDUAL_BIAS
    pub residual_bias: T,
    /// Whether the reported attitude covariance covers the linear acceleration in the frames
    /// where they are the only tilt reference (as for [`Self::residual_bias`]). Each frame's
    /// anchor is the raw accelerometer, whose direction the frame's covariance gives the
    /// white sensor noise alone (`sigma_a²` per axis); in motion it also carries the linear
    /// acceleration. Taking that as alike in every direction, as
    /// [`GravityConfig::report_acceleration`] does, its variance per axis is the mean square
    /// of the relative norm deviation `(|f| - g) / g` at the fused frames, low-passed over
    /// [`ACCEL_LOWPASS_TAU`] about its own mean over [`GRAVITY_LEARNING_TAU`], less
    /// `sigma_a²`: the frames err by `1 + that / sigma_a²` times the variance they were
    /// weighed with, and so does the tilt they give the estimate, which is reported with
    /// its tilt variance scaled so (their errors taken as white: those of a motion that
    /// outlasts the frames' averaging are averaged less). The filter's own covariance,
    /// which weighs the frames, is left alone. Default true: on the 15 public BROAD trials
    /// `eskf-gyro-triaid`'s median inclination error² / reported variance goes from 48.7
    /// to 0.85 (9.6 with the residual bias alone; per trial 0.07, the phone's vibration, to
    /// 6.2, trial 30, whose accelerometer errs beyond its residual bias). On the simulated
    /// AH100B it is far better than without and still too confident: the demo's flight 220
    /// -> 5.3, `random` (seeds 301-306) 73 -> 6.5, `back-and-forth` (seeds 1-12) 33 -> 10.8:
    /// their sustained horizontal accelerations tilt the frames while barely changing the
    /// norm (as for the gravity observation, which a declared
    /// [`GravityConfig::sustained_acceleration`] covers; the frames have no such setting).
    ///
    /// [`ACCEL_LOWPASS_TAU`]: crate::presets::ACCEL_LOWPASS_TAU
    /// [`GRAVITY_LEARNING_TAU`]: crate::presets::GRAVITY_LEARNING_TAU
    pub report_acceleration: bool,
}

impl<T> TriaidFusionConfig<T> {
    /// Whether the frames are fused as measurements (with gyro propagation): every
    /// [`FrameComponents`] but [`FrameComponents::None`], whose frames only bridge a faulted
    /// gyro and tell rest from a slow rotation.
    pub fn fused(&self) -> bool {
        self.components != FrameComponents::None
    }
}

/// Gravity (accelerometer) observation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct GravityConfig<T> {
    /// Time constant of the low-pass (in the gyro-rotated body frame), s; `None` fuses each
    /// raw sample. Default [`ACCEL_LOWPASS_TAU`].
    ///
    /// [`ACCEL_LOWPASS_TAU`]: crate::presets::ACCEL_LOWPASS_TAU
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub tau: Option<f64>,
    /// Standard deviation of the observed up direction per tilt axis, rad, for each fused
    /// sample (sensor noise and model mismatch). Default [`GRAVITY_NOISE_STD`].
    ///
    /// [`GRAVITY_NOISE_STD`]: crate::presets::GRAVITY_NOISE_STD
    pub noise_std: T,
    /// Growth of the noise with the recent linear acceleration: the standard deviation becomes
    /// `noise_std + acceleration_gain * |a_lin| / g`, with `|a_lin|` the low-passed norm of the
    /// measured minus the predicted specific force (unitless factor). Default 0 (the low-pass
    /// already removes the linear acceleration; on BROAD any positive gain made it worse).
    pub acceleration_gain: T,
    /// Time constant of the linear-acceleration estimate, s. Default
    /// [`LINEAR_ACCELERATION_TAU`].
    ///
    /// [`LINEAR_ACCELERATION_TAU`]: crate::presets::LINEAR_ACCELERATION_TAU
    pub acceleration_tau: f64,
    /// Samples with `||a| - g| / g` above this are not fed to the low-pass (unitless); `None`
    /// feeds every sample. Default `None`: leaving samples out breaks the averaging of the
    /// linear acceleration (on BROAD's fast translations a 0.3 gate makes the inclination error
    /// 30 times worse), and short impacts average out anyway.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub norm_gate: Option<T>,
    /// Chi-square gate on the 2-D innovation; `None` disables it. Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub gate: Option<T>,
    /// Time between two updates with the low-passed vector, s (only with a low-pass): the
    /// vector changes over `tau`, so fusing it at every sample adds no information over
    /// fusing it every `period`, each update weighted as the samples since the previous one
    /// (its white-equivalent variance divided by their number). 0 fuses every sample.
    /// Default [`UPDATE_PERIOD`].
    ///
    /// [`UPDATE_PERIOD`]: crate::presets::UPDATE_PERIOD
    pub period: f64,
    /// Detection of sustained external acceleration (longer than the low-pass averages out),
    /// only with a low-pass; `None` disables it. Default
    /// `Some(ExternalAccelerationConfig::default())`: on the demo's simulated aircraft flight
    /// (take-off roll, coordinated turn) it takes `eskf` from 10.9 to 1.8 deg total RMSE (9.2
    /// to 1.2 deg inclination), and it changes none of the 15 public BROAD trials by more
    /// than 0.01 deg. (Without its second low-pass,
    /// [`ExternalAccelerationConfig::persistence_tau`] `None`, it took the residual of a fast
    /// back-and-forth motion for acceleration and BROAD's mean grew from 1.98 to 2.19 deg.)
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub external_acceleration: Option<ExternalAccelerationConfig<T>>,
    /// The accelerometer's residual bias after calibration, standard deviation per axis,
    /// m/s². The filter does not estimate it: a bias `b` tilts the observed up direction by
    /// `b / g`, an error no update can see, so the reported attitude covariance
    /// ([`AttitudeFilter::attitude_covariance`](crate::AttitudeFilter::attitude_covariance))
    /// adds `(residual_bias / g)²` on each tilt axis, and with a magnetometer heading
    /// `tan²(dip)` times that on the heading, which the tilt about magnetic north drags with
    /// it (the filter's own covariance, which weighs the updates, is left alone). 0 reports
    /// the filter's covariance alone. Default
    /// [`ACCEL_RESIDUAL_BIAS`].
    ///
    /// [`ACCEL_RESIDUAL_BIAS`]: crate::presets::ACCEL_RESIDUAL_BIAS
    pub residual_bias: T,
    /// Whether the reported attitude covariance
    /// ([`AttitudeFilter::attitude_covariance`](crate::AttitudeFilter::attitude_covariance))
    /// covers the linear acceleration left in the low-passed specific force (with `tau`: the
    /// low-pass averages a motion's acceleration only as far as its velocity changes little
    /// over `tau`, and the updates take what is left for gravity). What is left, `r`, tilts
    /// the observed up direction by its horizontal part over g, and changes the vector's norm
    /// by its vertical part; taking it as alike in every direction, each tilt axis gets the
    /// mean square of the relative norm deviation `(|f| - g) / g`, low-passed over `tau`,
    /// about its own mean over [`GRAVITY_LEARNING_TAU`] (a motion's acceleration averages out
    /// over time, an error of the magnitude `g` does not: one taken from a single sample in
    /// motion is off by that sample's noise), less the white sensor noise the updates model;
    /// with a magnetometer heading, the heading gets `tan²(dip)` times it as well (as with
    /// [`residual_bias`](Self::residual_bias)). Without `tau` the raw samples' acceleration
    /// is the white noise the updates model, and nothing is added. The filter's own
    /// covariance, which weighs the updates, is left alone. Default true.
    ///
    /// [`GRAVITY_LEARNING_TAU`]: crate::presets::GRAVITY_LEARNING_TAU
    pub report_acceleration: bool,
    /// Whether the gravity updates learn the gyro bias more slowly where the low-passed
    /// specific force carries linear acceleration (with `tau`). The updates weigh the
    /// low-passed direction by its white noise alone, so a residual that an acceleration
    /// left in it (lasting about `tau`, seen again at every update) is taken for a bias as
    /// readily as for a tilt. What a bias can explain of the direction's variance per axis:
    /// one within its prior ([`EskfConfig::initial_bias_std`] `s0`) turns the low-pass's
    /// samples by about `s0 tau` (their mean age is `tau`), and the gyro's rate error, which
    /// the bias stands in for in fast rotation ([`rate_error`](Self::rate_error) `e`, `w²`
    /// the squared rate low-passed over `tau`), by `e |w| tau`. The acceleration left in it
    /// tilts the direction by `A` per axis, measured as
    /// [`report_acceleration`](Self::report_acceleration) measures it (a declared
    /// [`sustained_acceleration`](Self::sustained_acceleration) only reports, and is not
    /// counted here). The bias rows of the update's gain are scaled by the share the noise
    /// `r` and the bias explain, `(r + (s0 tau)² + (e tau)² w²) / (r + (s0 tau)² + (e tau)²
    /// w² + A)`: 1 where nothing but noise moves the norm, small where the acceleration's
    /// tilt is beyond any bias's. The attitude rows are left as they are, and the Joseph form
    /// keeps the covariance right for the gain used. Default true: in the filter tests'
    /// simulation of a slow rotation (0.5 rad/s) carried back and forth by 2 m/s² the bias
    /// learnt 15 deg/s (prior 0.5) in 12 s and the estimate diverged (`eskf` on twelve
    /// seeds: inclination 8.68 deg mean, 62 worst -> 3.35, 4.16); on the 15 public BROAD
    /// trials `eskf` 1.826 -> 1.829 deg total, inclination 0.641 -> 0.645 (`eskf-6d` alike),
    /// cross-validated 1.895 -> 1.846; the simulated AH100B's flights (seeds 1-8, 2018)
    /// 1.073 -> 1.113 (the heading: the bias learnt more slowly in a cruise whose norm moves
    /// by 7 % is carried into a turn).
    ///
    /// [`EskfConfig::initial_bias_std`]: super::EskfConfig::initial_bias_std
    pub acceleration_weighted_bias: bool,
    /// The gyro's relative rate error (scale factor and misalignment, unitless; 0 reports
    /// none) that the reported attitude covariance
    /// ([`AttitudeFilter::attitude_covariance`](crate::AttitudeFilter::attitude_covariance))
    /// covers in the low-passed specific force (with `tau`). Its past samples were turned
    /// into the current body frame with the gyro: a sample of age `u` is off by `e |w| u`
    /// more for a rate error `e`, and the exponential low-pass's mean age is `tau`, so its
    /// direction, which the updates take for up, errs by about `e |w| tau`. Each tilt axis
    /// gets `(e tau)²` times the squared rate low-passed over `tau` (and the heading its
    /// `tan²(dip)` share, as with [`residual_bias`](Self::residual_bias)); a steady rotation
    /// adds up so, a back-and-forth one partly cancels: the bound is kept for both, since
    /// the samples' error also reaches the bias the gravity updates learn, and the attitude
    /// the gyro carries between them (in a test of a 2/3 % scale error at 2 rad/s it covers
    /// the tilt error with room, mean error² / variance 0.33). Not with the scale-factor states
    /// ([`EskfConfig::gyro_scale`]), whose covariance covers it. The filter's own covariance,
    /// which weighs the updates, is left alone; the rate error does set how far the
    /// low-pass's time constant follows the motion ([`adapt_tau`](Self::adapt_tau)) and how
    /// much of the gravity updates' bias gain fast rotation keeps in acceleration
    /// ([`acceleration_weighted_bias`](Self::acceleration_weighted_bias)). Default
    /// [`GYRO_RATE_ERROR`].
    ///
    /// [`GYRO_RATE_ERROR`]: crate::presets::GYRO_RATE_ERROR
    pub rate_error: T,
    /// Uncertainty of the accelerometer's timing against the gyro's, s, that the reported
    /// attitude covariance covers in the low-passed specific force: the low-pass turns each
    /// sample with the gyro as if it had been taken at its row's time, and one taken `d`
    /// later has seen gravity turned by `-d w x f` in the body frame. The filter follows the
    /// low-passed vector's sensitivity to `d`, the low-pass of `f x w` turned along with it,
    /// and each tilt axis gets half of `d²` times its part across the vector, over the
    /// vector's squared length (with [`rate_error`](Self::rate_error)'s share): a steady
    /// rotation about a horizontal axis keeps `|w| d` whatever the time constant, a rotation
    /// back and forth averages out. The low-pass's error is all it
    /// covers: the gravity updates take part of it for gyro bias, which on a simulated 10 ms
    /// late accelerometer doubles the tilt error's variance
    /// (`tests/reported_covariance.rs`). Default [`ACCEL_TIMING`].
    ///
    /// [`ACCEL_TIMING`]: crate::presets::ACCEL_TIMING
    pub timing: f64,
    /// The horizontal acceleration the platform sustains, which the reported attitude
    /// covariance covers as far as the low-pass keeps it; `None` (the default) declares none.
    /// An acceleration that lasts longer than the low-pass's time constant tilts the
    /// low-passed specific force by its horizontal part over g, and no observation tells it
    /// from a tilt: the norm, which the [`report_acceleration`](Self::report_acceleration)
    /// share measures, moves with its vertical part only (a horizontal 0.5 m/s² changes it by
    /// 0.1 %). A body whose position stays within reach (a hand, a robot arm, a walker's
    /// sensor) sustains almost none: its acceleration is `(2 pi f)²` times its displacement,
    /// small at low frequencies. A vehicle does (a car speeding up, an aircraft's turn), and
    /// its user declares it here; each tilt axis then gets at least the share of the
    /// declared spectrum that the low-pass keeps (see [`AccelerationSpectrum`]), and the
    /// heading its `tan²(dip)` share. The filter's own covariance is left alone.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub sustained_acceleration: Option<AccelerationSpectrum<T>>,
    /// Whether the low-pass's time constant follows the motion, at most `tau`: shorter where
    /// the gyro's rate error in the turned samples would outweigh the linear acceleration the
    /// low-pass averages. Per tilt axis the low-passed direction errs by the rate error's
    /// `(e t)² w²` ([`rate_error`](Self::rate_error) `e`, `w²` the squared rate low-passed over
    /// `tau`) and by the acceleration it leaves, `A / t` (the share an exponential low-pass
    /// of time constant `t` keeps of a white acceleration). `A` is `r t` for the share `r`
    /// measured at the current `t` (as [`report_acceleration`](Self::report_acceleration)
    /// measures it, and at least the white sensor noise's share, below which the norm
    /// deviation cannot tell an acceleration). Their sum is least at
    /// `t* = (A / (2 e² w²))^(1/3)`, which the time constant follows at each gravity update
    /// over `tau` (followed at once, the time constant and the acceleration it lets through
    /// chase each other), not below [`period`](Self::period). Only with the low-pass, the
    /// gyro propagating, a nonzero `rate_error` and without the scale-factor states (whose
    /// estimate takes the rate error out of the turned samples). The updates' noise, the
    /// bias sensitivity and the reported shares follow the time constant in use. Default
    /// true: on the 15 public BROAD trials the time constant is 1.2-1.8 s in the fast and
    /// slow rotations and stays at 3 s in the translations and the vibration; `eskf` 1.874
    /// -> 1.862 deg total, inclination 0.656 -> 0.643 (and so `eskf-6d`'s), the trials played
    /// backwards 2.965 -> 2.942, `saturate:500` 5.16 -> 4.64; the simulated AH100B flights,
    /// whose accelerometer noise exceeds the acceleration share, keep 3 s.
    pub adapt_tau: bool,
    /// Whether the gravity update corrects the tilt only: its gain loses its attitude part
    /// along the body-frame up direction, so that it never turns the estimate about the
    /// vertical, as the heading observation never tilts it (the bias and other parts of the
    /// gain are kept; the Joseph form keeps the covariance right for that gain). The
    /// accelerometer carries no heading: the optimal gain corrects the heading only through
    /// the covariance's tilt-heading correlation, and in motion the innovations it would carry
    /// over are mostly linear acceleration, far beyond the modelled noise (BROAD's fast
    /// translation: 0.04 rad against a modelled 0.002), which the magnetometer would have to
    /// take out of the heading again. While the gyro is faulted, and while the tilt recovers
    /// after a fault, the optimal gain is used: the bridged increments' error then lies in all
    /// three axes and its modelled correlation is what corrects the heading part of a
    /// clipped or held rotation. Default true: on the 15 public BROAD trials `eskf` 1.863 ->
    /// 1.84 deg (leave-one-kind-out 1.928 -> 1.800), `saturate:500` 4.64 -> 4.62; with the
    /// heading observation off (`heading = false`, frames still fused) the heading no longer
    /// runs away (41.2 -> 17.4 deg).
    pub tilt_only: bool,
}

/// A platform's horizontal acceleration as a flat spectrum
/// ([`GravityConfig::sustained_acceleration`]): standard deviation `std` per horizontal axis
/// (m/s²), its power spread evenly over the frequencies up to `bandwidth_hz`. An exponential
/// low-pass of time constant `t` keeps `1 / (1 + (2 pi f t)²)` of a frequency's power, so of
/// the whole `atan(2 pi t B) / (2 pi t B)` (8 % for 1 Hz and 3 s): each tilt axis gets
/// `std²` times that over `g²`, at the time constant in use.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct AccelerationSpectrum<T> {
    /// Standard deviation of each horizontal component of the acceleration, m/s².
    pub std: T,
    /// The highest frequency of the acceleration, Hz.
    pub bandwidth_hz: f64,
}

impl<T: Real> AccelerationSpectrum<T> {
    /// The variance per horizontal axis that an exponential low-pass of time constant `tau`
    /// (s) keeps, (m/s²)².
    pub fn kept_variance(&self, tau: f64) -> T {
        let x = T::lit(2.0 * core::f64::consts::PI * tau * self.bandwidth_hz);
        let kept = if x > T::zero() {
            x.atan() / x
        } else {
            T::one()
        };
        self.std * self.std * kept
    }
}

/// Sustained external acceleration (see [`GravityConfig::external_acceleration`]): the
/// low-passed accelerometer direction is compared with the up direction predicted by the
/// gyro-propagated attitude, the difference passes a second low-pass
/// ([`Self::persistence_tau`]), and the gravity observation (and the TRIAD frames) are not
/// fused while its angle exceeds
/// `floor + sigmas * sqrt(tilt variance of the prediction + noise left in the low-pass)`.
/// An acceleration that lasts longer than the low-pass tilts the filtered vector by
/// `atan(|a_lin| / g)` (9 deg at 1.6 m/s²; the bank angle in a coordinated turn), while the
/// gyro keeps the prediction within a fraction of a degree per minute. The gate widens during
/// a rejection by the unmodelled gyro errors (scale error times the rotation measured,
/// bias instability times the time), and keeps that allowance, once the observation is fused
/// again, until the angle is back inside the gate without it (no limit cycle of single
/// accepted samples). The rejection is bounded in time so that a truly wrong
/// attitude recovers. Rejections are reported as [`RejectReason::ExternalAcceleration`] (the
/// TRIAD frames are rejected with it).
///
/// [`RejectReason::ExternalAcceleration`]: crate::RejectReason::ExternalAcceleration
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct ExternalAccelerationConfig<T> {
    /// Angle always accepted (model mismatch: gyro scale errors, accelerations the low-pass
    /// has not averaged out yet), rad. Default [`EXTERNAL_ACCELERATION_FLOOR`].
    ///
    /// [`EXTERNAL_ACCELERATION_FLOOR`]: crate::presets::EXTERNAL_ACCELERATION_FLOOR
    pub floor: T,
    /// Width of the statistical part of the gate, standard deviations (unitless). Default
    /// [`EXTERNAL_ACCELERATION_SIGMAS`].
    ///
    /// [`EXTERNAL_ACCELERATION_SIGMAS`]: crate::presets::EXTERNAL_ACCELERATION_SIGMAS
    pub sigmas: T,
    /// Longest continuous rejection, s: after it, the observation is fused again, without the
    /// test, until the angle is back within the gate. Default
    /// [`EXTERNAL_ACCELERATION_MAX_REJECTION`].
    ///
    /// [`EXTERNAL_ACCELERATION_MAX_REJECTION`]: crate::presets::EXTERNAL_ACCELERATION_MAX_REJECTION
    pub max_rejection: f64,
    /// Unmodelled relative rate error (scale factor, misalignment) allowed for in the gate,
    /// unitless: the gate widens by this times the rotation angle the gyro has measured since
    /// the observation was last fused, so that after fast rotations a drifted estimate is
    /// corrected rather than taken for an acceleration. Default [`GYRO_SCALE_ERROR`].
    ///
    /// [`GYRO_SCALE_ERROR`]: crate::presets::GYRO_SCALE_ERROR
    pub gyro_scale_error: T,
    /// Unmodelled bias instability allowed for in the gate, rad/s: the gate widens by this
    /// times the time since the observation was last fused. Default [`BIAS_INSTABILITY`].
    ///
    /// [`BIAS_INSTABILITY`]: crate::presets::BIAS_INSTABILITY
    pub bias_instability: T,
    /// Confirmation by the norm: an angle beyond the gate counts as acceleration only when
    /// the low-passed vector's norm is also more than this fraction away from the gravity
    /// learned at rest (unitless; a coordinated turn at 12 deg bank gives 2.2 %, 1.6 m/s²
    /// forward 1.3 %; a drifted attitude changes nothing); `None`: the angle alone decides.
    /// Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub norm_tolerance: Option<T>,
    /// Time constant, s, of the second low-pass through which the residual (the low-passed
    /// specific force's direction minus the predicted up direction, body frame) passes before
    /// the test; `None`: the angle of the low-passed vector itself is tested. A sustained
    /// acceleration (a coordinated turn, a take-off run) keeps its direction for many
    /// seconds and passes; what a back-and-forth motion leaves in the first low-pass changes
    /// sign with the motion and is averaged out, so the test can use a narrower floor without
    /// taking a hand's motion for acceleration. Default
    /// [`EXTERNAL_ACCELERATION_PERSISTENCE_TAU`].
    ///
    /// [`EXTERNAL_ACCELERATION_PERSISTENCE_TAU`]: crate::presets::EXTERNAL_ACCELERATION_PERSISTENCE_TAU
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub persistence_tau: Option<f64>,
    /// Whether the magnetometer's dip tells a sustained acceleration from a drifted
    /// attitude while the observation is rejected. The two explain the same disagreement
    /// with different attitudes: an acceleration says the attitude before the gravity updates
    /// of about the last [`Self::persistence_tau`] was right (they followed the acceleration's
    /// onset until the test caught it), a drift (a gyro bias that changed) says the attitude
    /// that puts the low-passed vector up is. The one whose attitude puts the low-passed
    /// field (the values the disturbance test accepts) nearer its reference dip wins, when
    /// their log-likelihood ratio exceeds that of a 3 sigma deviation. The variance: how far
    /// the dip where the low-passed vector is up (attitude-free: the angle between the two
    /// low-passed vectors) strayed from the reference at the fused updates of the last
    /// persistence time (the field's irregularity where the sensor moves, and what the
    /// low-pass holds of the motion's acceleration), the field's direction spread, the noise
    /// left in the low-passed field, a subtracted carried field's uncertainty, and each
    /// attitude's own: the prediction's tilt, or the low-passed vector's through its
    /// sensitivity to the bias error. An acceleration has those updates taken back (their
    /// attitude and bias corrections); a drift
    /// ends the rejection with the tilt variance raised to the disagreement and the bias
    /// variance to the rate that drifts by it in one persistence time, so that the gravity
    /// updates correct both. Nothing is decided at rest (the zero-rate updates learn the
    /// bias), while the gyro is faulted (the low-passed vector was rotated by it), without a
    /// magnetometer, in an irregular field, or while the disagreement lies about the
    /// horizontal field's direction (where the dip does not change). Default true: the
    /// simulated AH100B flights (seeds 1-8) 1.18-2.01 -> 0.73-1.47 deg total RMSE and the
    /// demo's (seed 2018) 1.84 -> 1.32; on BROAD, whose lab field is irregular, it decides
    /// rarely: unfaulted bit-identical (and so the cross-validation, 1.942), `scale:1.01`,
    /// `freeze`, `drop`, `saturate`, `bias-step:z:1:60` unchanged, `bias-step:x:1:60` 2.335
    /// -> 2.334, `bias-step:y:1:60` 5.63 -> 2.74 (the phone trial 27, locked out for a
    /// minute: 50 -> 6.6).
    pub dip_check: bool,
}

/// Heading (magnetometer) observation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct HeadingConfig<T> {
    /// Magnetometer white noise, standard deviation per axis, as a fraction of the field
    /// norm (unitless): the ESKF takes the norm of the first magnetometer value it uses as
    /// the field's unit and scales every value by it, so that this figure, the TRIAD noise of
    /// [`EskfConfig::init`] and [`TriaidFusionConfig::triad`] and the disturbance gates
    /// (relative already) are the same in µT, gauss or raw counts. Default
    /// [`MAG_NOISE_RELATIVE`] (0.7 µT in a 44 µT field).
    ///
    /// [`MAG_NOISE_RELATIVE`]: crate::presets::MAG_NOISE_RELATIVE
    pub mag_noise_relative: T,
    /// Extra heading noise (model mismatch), standard deviation, rad. Default
    /// [`HEADING_NOISE_FLOOR`].
    ///
    /// [`HEADING_NOISE_FLOOR`]: crate::presets::HEADING_NOISE_FLOOR
    pub noise_floor: T,
    /// Chi-square gate on the 1-D innovation; `None` disables it. Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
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
    /// Default [`UPDATE_PERIOD`].
    ///
    /// [`UPDATE_PERIOD`]: crate::presets::UPDATE_PERIOD
    pub period: f64,
    /// Whether the reported attitude covariance includes the spread of the field's
    /// direction where the sensor moves ([`AttitudeFilter::attitude_covariance`]). Indoors
    /// the field's direction changes from place to place by degrees (steel, wiring): an
    /// error of the heading reference that follows the sensor's position, correlated over
    /// seconds, which the white magnetometer noise does not model. The filter learns its size
    /// from the dip of the values it accepts in motion (their deviation from the reference
    /// dip, low-passed over [`FIELD_SPREAD_SMOOTHING_TAU`] to leave the sensor noise out, its
    /// mean square over [`FIELD_REFERENCE_TAU`]) and, taking the direction's changes as alike
    /// in azimuth and elevation, reports `spread² / cos²(dip)` more heading variance. The
    /// filter's own covariance, which weighs the updates, is left alone. Default true.
    ///
    /// [`AttitudeFilter::attitude_covariance`]: crate::AttitudeFilter::attitude_covariance
    /// [`FIELD_SPREAD_SMOOTHING_TAU`]: crate::presets::FIELD_SPREAD_SMOOTHING_TAU
    /// [`FIELD_REFERENCE_TAU`]: crate::presets::FIELD_REFERENCE_TAU
    pub report_field_spread: bool,
}

/// Configuration of [`Eskf`](super::Eskf).
///
/// `EskfConfig::default()` is the `eskf-gyro-vector` variant
/// ([`presets::eskf_gyro_vector`](crate::presets::eskf_gyro_vector)): gyro propagation with
/// the gravity, heading and zero-rate observations and the gyro fault monitor, and no TRIAD
/// frames. It is the base every preset starts from; the `eskf` variant (the same, with TRIAD
/// frames kept to bridge a faulted gyro) is
/// [`presets::eskf`](crate::presets::eskf), and a configuration file is laid over the
/// chosen variant's defaults ([`Variant::default_config`](crate::Variant::default_config)),
/// not over this.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct EskfConfig<T> {
    /// Which increments propagate. Default gyro.
    pub propagation: Propagation,
    /// Gyro increments; `noise_density` is the angle random walk, rad/s/√Hz.
    /// Default: [`GyroConfig::default`] with [`GYRO_NOISE_DENSITY`].
    ///
    /// [`GYRO_NOISE_DENSITY`]: crate::presets::GYRO_NOISE_DENSITY
    pub gyro: GyroConfig<T>,
    /// Gyro bias random walk, rad/s²/√Hz. Default [`BIAS_RANDOM_WALK`].
    ///
    /// [`BIAS_RANDOM_WALK`]: crate::presets::BIAS_RANDOM_WALK
    pub bias_random_walk: T,
    /// Relative rate error (scale factor and misalignment), standard deviation, unitless: each
    /// gyro increment adds `(gyro_scale_std |dtheta|)²` rad² of attitude variance per axis, so
    /// fast rotations make the filter trust its vector observations sooner. Default 0.
    pub gyro_scale_std: T,
    /// Rate-proportional gyro noise density (scale-factor and misalignment errors as a random
    /// walk), 1/√Hz: each gyro step adds `gyro_rate_noise² |omega|² dt` rad² of attitude
    /// variance per axis, independent of the sample rate. Default [`GYRO_RATE_NOISE`].
    ///
    /// [`GYRO_RATE_NOISE`]: crate::presets::GYRO_RATE_NOISE
    pub gyro_rate_noise: T,
    /// Delay of the gyro's output behind the motion, s: the group delay of its low-pass (a
    /// one-pole filter of cut-off `f_c` delays slow motion by `1 / (2 pi f_c)`). The
    /// filter's state follows the sensors as they come, so it lags the body by about that
    /// much (its accelerometer and magnetometer lag alike or less); the reported attitude
    /// ([`AttitudeFilter::nav_from_body`](crate::AttitudeFilter::nav_from_body)) is the
    /// estimate carried forward over the delay by the last bias-corrected rate,
    /// `q Exp((w - b) gyro_delay)`, so that it is the body's at the sample's time. Nothing
    /// else changes (the state, the covariance, what the updates see); while the gyro is
    /// faulted nothing is carried. Negative: the output leads the motion (a lagging gyro's
    /// recording played backwards, [`EskfConfig::play_backwards`]), and the estimate is
    /// carried back. Default [`GYRO_DELAY`]: 0, as for the BROAD IMU, whose timing has no
    /// figure (its lag against the optical truth is not a sensor figure).
    ///
    /// [`GYRO_DELAY`]: crate::presets::GYRO_DELAY
    pub gyro_delay: f64,
    /// Delay of the magnetometer's values behind the gyro's rows, s (negative: ahead), as
    /// `triaid calibrate` measures it (`triaid_sensors::calibration::mag_delay`): each fresh
    /// value is turned forward to its row's time by the gyro's bias-corrected rate,
    /// `Exp(-(w - b) mag_delay) m` (the field fixed in the world turns against the body), once
    /// the hard iron and the carried field are subtracted (they ride with the body and show no
    /// delay; their estimates learn from the values as they came), before the heading
    /// observation and the frames use it (gyro propagation only). On the simulated AH100B
    /// with its magnetometer 30 ms late it recovers 84 % of what the delay cost
    /// (`crates/eval/tests/mag_delay.rs`). Default [`MAG_DELAY`]: BROAD's 9.6 ms, measured
    /// from its recordings alone. On the 15 public trials (`eskf`, its frames bridging only)
    /// it takes the heading in fast rotation off the lag's bias (fast rotation with breaks
    /// 1.48 -> 1.21 deg) and the mean from 1.844 to 1.826 deg (one trial loses, 28, 1.93 ->
    /// 2.74, where the lag's heading bias had offset a tilt error); played backwards (told
    /// -9.6 ms: a lag played back leads) 2.96 -> 2.58, at a third of the rate 2.00 -> 1.88,
    /// started 0.5 s before the motion 3.97 -> 3.64. Set it to 0 for a magnetometer on time,
    /// or to what `triaid calibrate` measures.
    ///
    /// [`MAG_DELAY`]: crate::presets::MAG_DELAY
    pub mag_delay: f64,
    /// Per-axis gyro scale-factor error states (see [`GyroScaleConfig`]; gyro propagation
    /// only): the increments are corrected by the estimated scale error, which the filter
    /// learns from the attitude it accumulates while the body turns ([`SCALE`] in the error
    /// state, [`Eskf::gyro_scale`]). `None` disables them. Default `None`.
    ///
    /// [`SCALE`]: super::SCALE
    /// [`Eskf::gyro_scale`]: super::Eskf::gyro_scale
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub gyro_scale: Option<GyroScaleConfig<T>>,
    /// Initial bias standard deviation per axis, rad/s. Default [`INITIAL_BIAS_STD`].
    ///
    /// [`INITIAL_BIAS_STD`]: crate::presets::INITIAL_BIAS_STD
    pub initial_bias_std: T,
    /// Initial standard deviation of the TRIAD reference heading (the anchor), rad.
    /// Default [`ANCHOR_HEADING_STD`].
    ///
    /// With the heading observation on ([`Self::heading`]), the anchor is uncertain in the
    /// state: the TRIAD frames are then fused as increments (they say where the body is
    /// relative to the anchor, not where north is), and the heading observation gives the
    /// absolute heading. (Set to 0 there, BROAD's `eskf` moved from 1.874 to 1.843 but the
    /// simulated flight from 1.84 to 1.91: the frames' tilt is the raw accelerometer's; so
    /// the default stays.) Without a heading observation nothing else observes the absolute
    /// heading: an uncertain anchor would let every frame update turn the body and the anchor
    /// together, a direction no frame sees (BROAD's trial 01, `eskf-gyro-triaid`: 35 deg in
    /// 20 s at rest; `eskf` with `heading = false`: 41 deg mean total). So the anchor is then
    /// exact in the state, the frames carry the reference's absolute heading, and this
    /// standard deviation, a constant offset of every frame's heading, is added to the
    /// reported heading variance instead (`eskf-gyro-triaid` 4.89 -> 4.38 deg on the 15
    /// public trials, heading consistency 2.58 -> 1.72; the simulated flight 5.12 -> 1.19;
    /// `eskf` with `heading = false` 17.4 -> 3.41).
    ///
    /// [`ANCHOR_HEADING_STD`]: crate::presets::ANCHOR_HEADING_STD
    pub anchor_heading_std: T,
    /// Random walk of the anchor heading, rad/√s. Default 0.
    pub anchor_heading_random_walk: T,
    /// TRIAID: a measurement with gyro propagation, or the propagation source. `None` when not
    /// used (only valid with gyro propagation). Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub triaid: Option<TriaidFusionConfig<T>>,
    /// Gravity observation; `None` disables it. Default on.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub gravity: Option<GravityConfig<T>>,
    /// Heading observation; `None` disables it. Default on.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub heading: Option<HeadingConfig<T>>,
    /// Rest detection with zero-rate updates; `None` disables it. Default on.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub zero_rate: Option<RestConfig<T>>,
    /// Magnetic disturbance detection, applied to every fresh magnetometer value before it is
    /// used (heading observation and TRIAID frames).
    pub mag_disturbance: MagDisturbanceConfig<T>,
    /// Gyro fault detection, and bridging by TRIAID frames when [`Self::triaid`] gives them
    /// (gyro propagation only); `None` disables it. Default on.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub gyro_fault: Option<GyroFaultConfig<T>>,
    /// Online hard-iron estimate, subtracted from the magnetometer once converged (see
    /// [`HardIronConfig`]; gyro propagation only); `None` disables it. Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub hard_iron: Option<HardIronConfig<T>>,
    /// The carried-field tracker: a field that rides with the sensor, followed with the gyro
    /// and subtracted once it has shown that it turns with the body (see
    /// [`CarriedFieldConfig`]; gyro propagation only); `None` disables it.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub carried_field: Option<CarriedFieldConfig<T>>,
    /// Magnetic declination, rad, positive east (0: `+y` is magnetic north). Default 0.
    pub declination: T,
    /// TRIAD settings of the initialisation, the magnetometer noise as a fraction of the field
    /// norm (see [`HeadingConfig::mag_noise_relative`]). Default [`TriadConfig::default`] with
    /// the magnetometer noise of `heading`.
    pub init: TriadConfig<T>,
    /// Whether the magnetometer is used. Default [`MagnetometerUse::Auto`].
    pub magnetometer: MagnetometerUse,
    /// With [`MagnetometerUse::Auto`]: how long samples without a fresh magnetometer value
    /// are refused at the start, s, before the filter starts 6-axis. Default
    /// [`MAG_WAIT`].
    ///
    /// [`MAG_WAIT`]: crate::presets::MAG_WAIT
    pub mag_wait: f64,
    /// Heading of a 6-axis start, rad: the yaw (ENU, about nav `z`, aerospace ZYX order) of
    /// the initial attitude. Default 0.
    pub initial_heading: T,
    /// Standard deviation of the heading of a 6-axis start, rad: nothing but heading
    /// information (a magnetometer) reduces it. Default [`UNKNOWN_HEADING_STD`].
    ///
    /// [`UNKNOWN_HEADING_STD`]: crate::presets::UNKNOWN_HEADING_STD
    pub initial_heading_std: T,
}

impl<T: Real> EskfConfig<T> {
    /// Sets this configuration for its sensor's recordings played backwards in time (rows in
    /// reverse order, rates negated: a recording of the reversed motion): a sensor's lag
    /// behind the motion is then a lead by as much, so [`EskfConfig::gyro_delay`] and
    /// [`EskfConfig::mag_delay`] change sign. Nothing else in the configuration depends on
    /// the direction of time.
    pub fn play_backwards(&mut self) {
        // `0 - d`, not `-d`: a delay of 0 stays +0 (it prints as 0, not -0).
        self.gyro_delay = 0.0 - self.gyro_delay;
        self.mag_delay = 0.0 - self.mag_delay;
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), FilterError> {
        GyroIncrements::new(self.gyro)?;
        check_non_negative(self.bias_random_walk, "bias_random_walk")?;
        check_non_negative(self.gyro_scale_std, "gyro_scale_std")?;
        check_non_negative(self.gyro_rate_noise, "gyro_rate_noise")?;
        if !(-1.0..=1.0).contains(&self.mag_delay) {
            return Err(crate::common::invalid(
                "mag_delay",
                "must be between -1 and 1 s",
            ));
        }
        if !(-1.0..=1.0).contains(&self.gyro_delay) {
            return Err(crate::common::invalid(
                "gyro_delay",
                "must be between -1 and 1 s",
            ));
        }
        if let Some(g) = &self.gyro_scale {
            g.validate()?;
            if self.propagation == Propagation::Triaid {
                return Err(invalid(
                    "gyro_scale",
                    "is only offered with gyro propagation (TRIAID propagation uses no gyro)",
                ));
            }
        }
        check_non_negative(self.initial_bias_std, "initial_bias_std")?;
        check_non_negative(self.anchor_heading_std, "anchor_heading_std")?;
        check_non_negative(
            self.anchor_heading_random_walk,
            "anchor_heading_random_walk",
        )?;
        check_max_dt(self.gyro.max_dt)?;
        self.init.validate()?;
        check_non_negative_f64(self.mag_wait, "mag_wait")?;
        check_positive(self.initial_heading_std, "initial_heading_std")?;
        if !self.initial_heading.is_finite() {
            return Err(invalid("initial_heading", "must be finite"));
        }
        if self.propagation == Propagation::Triaid && self.magnetometer != MagnetometerUse::Required
        {
            return Err(invalid(
                "magnetometer",
                "must be required for TRIAID propagation (TRIAD frames need it)",
            ));
        }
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
                check_non_negative(c.residual_bias, "triaid.residual_bias")?;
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
            check_non_negative(g.residual_bias, "gravity.residual_bias")?;
            check_non_negative(g.rate_error, "gravity.rate_error")?;
            check_non_negative_f64(g.timing, "gravity.timing")?;
            if let Some(a) = &g.sustained_acceleration {
                check_non_negative(a.std, "gravity.sustained_acceleration.std")?;
                check_positive_f64(
                    a.bandwidth_hz,
                    "gravity.sustained_acceleration.bandwidth_hz",
                )?;
            }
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
            check_non_negative(h.mag_noise_relative, "heading.mag_noise_relative")?;
            check_non_negative(h.noise_floor, "heading.noise_floor")?;
            // (A positive noise whose square underflows is a zero one in the arithmetic.)
            let (r, f) = (h.mag_noise_relative, h.noise_floor);
            if !(r * r > T::zero() || f * f > T::zero()) {
                return Err(invalid("heading", "needs a positive noise"));
            }
            if let Some(x) = h.gate {
                check_positive(x, "heading.gate")?;
            }
            check_non_negative_f64(h.period, "heading.period")?;
        }
        self.mag_disturbance.validate()?;
        if let Some(h) = &self.hard_iron {
            h.validate()?;
            if self.propagation == Propagation::Triaid {
                return Err(invalid(
                    "hard_iron",
                    "is only offered with gyro propagation (applying the estimate would change \
                     the frames that propagate)",
                ));
            }
        }
        if let Some(c) = &self.carried_field {
            c.validate()?;
            if self.propagation == Propagation::Triaid {
                return Err(invalid(
                    "carried_field",
                    "is only offered with gyro propagation (it follows the field with the gyro)",
                ));
            }
        }
        if let Some(g) = &self.gyro_fault {
            if let Some(r) = g.range {
                check_positive(r, "gyro_fault.range")?;
            }
            check_positive(g.clip_min_rate, "gyro_fault.clip_min_rate")?;
            if !(g.bridge_noise_scale.is_finite() && g.bridge_noise_scale >= T::one()) {
                return Err(invalid(
                    "gyro_fault.bridge_noise_scale",
                    "must be finite and >= 1",
                ));
            }
            check_non_negative(g.bridge_rate_noise, "gyro_fault.bridge_rate_noise")?;
            check_non_negative(g.saturation_excess, "gyro_fault.saturation_excess")?;
            check_non_negative(g.clip_frames_tolerance, "gyro_fault.clip_frames_tolerance")?;
            if let Some(d) = &g.drift {
                check_positive_f64(d.block, "gyro_fault.drift.block")?;
                if !(1..=super::gyro_drift::MAX_SPAN).contains(&d.span) {
                    return Err(invalid("gyro_fault.drift.span", "must be 1 to 8"));
                }
                check_positive(d.threshold, "gyro_fault.drift.threshold")?;
                check_non_negative(d.rate_error, "gyro_fault.drift.rate_error")?;
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Variant;

    #[test]
    fn the_default_is_the_eskf_gyro_vector_variant_not_eskf() {
        let d = EskfConfig::<f64>::default();
        assert_eq!(Variant::EskfGyroVector.eskf_config::<f64>(), Some(d));
        assert_ne!(Variant::Eskf.eskf_config::<f64>(), Some(d));
        // What the documentation says it holds.
        assert_eq!(d.propagation, Propagation::Gyro);
        assert!(d.triaid.is_none());
        assert!(d.gravity.is_some() && d.heading.is_some() && d.zero_rate.is_some());
        assert!(d.gyro_fault.is_some());
        d.validate().unwrap();
    }
}
