//! The presets of the ESKF and of the variants, in one place: every number of their default
//! configurations, named once with its source (a datasheet, physics, statistics, or the
//! tuning described in the crate README), the `Default` of each ESKF configuration type, and
//! the default configuration of each variant ([`Variant::default_config`] reads them).
//!
//! The layers, from the bottom: the sensor defaults of `triaid-measurement`
//! ([`TriadConfig::default`], [`GyroConfig::default`]: the AH100B's chips), then the ESKF's
//! own defaults below (the classic AHRS, `eskf-gyro-vector`), then each variant's changes
//! ([`eskf`], [`eskf_gyro_triaid`], [`eskf_triaid`], [`eskf_6d`], [`triaid`]). A configuration file read
//! by `triaid-eval` is laid over a variant's defaults. The baselines' own defaults
//! (Madgwick's gain, ...) are with their filters.
//!
//! [`Variant::default_config`]: crate::Variant::default_config

use core::f64::consts::SQRT_2;

use triaid_measurement::{GyroConfig, Real, TriadConfig, VectorNoise};

use crate::eskf::{
    CarriedFieldConfig, DriftTestConfig, EskfConfig, ExternalAccelerationConfig, FrameComponents,
    GravityConfig, GyroFaultConfig, GyroScaleConfig, HardIronConfig, HeadingConfig,
    MagDisturbanceConfig, MagnetometerUse, Propagation, RestConfig, TriaidCorrelation,
    TriaidFusionConfig,
};
use crate::TriaidFilterConfig;

// Statistics.

/// The 99.9 % quantile of the chi-square distribution with one degree of freedom: the gate
/// of a scalar innovation (the heading of a TRIAD frame).
pub const CHI2_999_1DOF: f64 = 10.83;
/// The 99.9 % quantile of the chi-square distribution with three degrees of freedom: the
/// gate of a 3-D innovation (a whole TRIAD frame; the mean rate of a zero-rate update).
pub const CHI2_999_3DOF: f64 = 16.27;

// Sensor figures.

/// Magnetometer white noise, standard deviation per axis, µT: the BROAD IMU's (0.77 µT
/// measured at rest on the trials; 0.7 is the figure the ESKF was tuned with). Used by the
/// `triaid` variant; the ESKF's heading observation, initial TRIAD and TRIAD frames use it
/// relative to the field ([`MAG_NOISE_RELATIVE`]).
pub const MAG_NOISE_STD: f64 = 0.7;
/// Earth's field norm where BROAD was recorded, µT: 44 (the first fresh value of the 15
/// public trials reads 41.5 to 46.9 µT, mean 43.8).
pub const BROAD_FIELD_NORM: f64 = 44.0;
/// The ESKF's magnetometer white noise, standard deviation per axis, as a fraction of the
/// field norm (unitless; the ESKF measures the field in units of its first value's norm, so
/// that µT, gauss or raw counts give the same estimate): [`MAG_NOISE_STD`] over
/// [`BROAD_FIELD_NORM`], 0.016.
pub const MAG_NOISE_RELATIVE: f64 = MAG_NOISE_STD / BROAD_FIELD_NORM;
/// Gyro angle random walk of the ESKF, rad/s/√Hz: 0.01 deg/s/√Hz (tuning; the BROAD IMU
/// measured 1.7e-3 rad/s per sample at rest, the `triaid-measurement` default is the
/// L3G4200D datasheet's 0.03 deg/s/√Hz; a larger figure looked better on the tuning trials
/// and worse on the check trials).
pub const GYRO_NOISE_DENSITY: f64 = 0.01f64.to_radians();
/// Gyro bias random walk, rad/s²/√Hz (tuning: a MEMS gyro's bias drifts by a few 0.01 deg/s
/// over minutes).
pub const BIAS_RANDOM_WALK: f64 = 2e-5;
/// Rate-proportional gyro noise density, 1/√Hz ([`EskfConfig::gyro_rate_noise`]). Chosen by
/// leave-one-kind-out cross-validation over the public BROAD trials
/// (`crates/eval/assets/cv-eskf.toml`; chosen in seven of the eight folds): a relative rate
/// error of about 1e-3 (scale factor and misalignment, seen by integrating the gyro alone
/// against the optical truth) shows as `6e-5 * sqrt(286 Hz) = 1e-3` per BROAD sample.
pub const GYRO_RATE_NOISE: f64 = 6e-5;
/// The gyro's relative rate error that the reported covariance covers in the low-passed
/// specific force, unitless ([`GravityConfig::rate_error`]): 1e-3, what BROAD's IMU shows
/// when its rates alone are integrated from the true attitude with the true rest bias (about
/// 0.4 deg/s of drift at 7 rad/s rms, issue #10), the figure [`GYRO_RATE_NOISE`] stands for
/// as white noise. (The L3G4200D's sensitivity spread, 2/3 % per axis, is the bound for an
/// uncalibrated chip; not tuned.)
///
/// [`GravityConfig::rate_error`]: crate::eskf::GravityConfig::rate_error
pub const GYRO_RATE_ERROR: f64 = 1e-3;
/// Prior standard deviation of each gyro axis's scale-factor error, unitless
/// ([`GyroScaleConfig::initial_std`]): 2/3 %, the L3G4200D's "sensitivity drift ±2 % from
/// -40 to +85 °C" taken as 3 σ (as the AH100B model of `triaid-sensors` draws it).
pub const GYRO_SCALE_INITIAL_STD: f64 = 0.02 / 3.0;
/// Random walk of each gyro axis's scale-factor error, 1/√s
/// ([`GyroScaleConfig::random_walk`]): 1e-5, 6e-4 in an hour. The L3G4200D's sensitivity
/// drift, 2 % over 125 K, is 1.6e-4 per kelvin; a device warming by a kelvin in ten minutes
/// drifts 1.6e-4 in 600 s, `1.6e-4 / sqrt(600) = 7e-6` per √s. (Not tuned.)
pub const GYRO_SCALE_RANDOM_WALK: f64 = 1e-5;
/// Smallest rate at which an axis repeating its exact value is taken as clipped, rad/s:
/// 100 deg/s, a fifth of the L3G4200D's middle range (500 deg/s); far below any range, and
/// far above the rates at which a quantised output repeats by chance (one 16-bit step at
/// 2000 deg/s is 0.07 deg/s).
pub const GYRO_CLIP_MIN_RATE: f64 = 100f64.to_radians();
/// Factor on the TRIAID increment's eq. 14 covariance while it bridges a faulted gyro.
pub const BRIDGE_NOISE_SCALE: f64 = 4.0;
/// White rate noise added while TRIAID bridges a faulted gyro, rad/s/√Hz.
pub const BRIDGE_RATE_NOISE: f64 = 0.1;
/// Standard deviation of the rate beyond the range on a clipped gyro axis, as a fraction of
/// the range: 0.5 (a clipped fast rotation is typically up to one and a half times the range).
pub const SATURATION_EXCESS: f64 = 0.5;
/// Length of a block of heading innovations in the gyro drift test, s
/// ([`DriftTestConfig::block`]): 1 s, long enough to average tens of values at a
/// magnetometer's 10-100 Hz (their noise falls with the square root of their number), short
/// against the span.
pub const DRIFT_BLOCK: f64 = 1.0;
/// Blocks between the two the drift test compares ([`DriftTestConfig::span`]): 4, so 4 s
/// apart: a bias error of 1 deg/s shows as 4 deg, about ten times two block means' noise at
/// rest; the magnetometer does not care how long the span is, the gyro's own noise grows
/// only as its square root, and a longer span delays the detection.
pub const DRIFT_SPAN: usize = 4;
/// Fewest accepted magnetometer values in a drift-test block ([`DriftTestConfig::min_values`]):
/// 5, so that the scatter says something of what the block's mean is worth.
pub const DRIFT_MIN_VALUES: u32 = 5;
/// The drift test's chi-square threshold, one degree of freedom
/// ([`DriftTestConfig::threshold`]): 15.1, a false alarm once in 1e4 tests (at one test a
/// second, once in three hours) when the covariances are honest.
pub const DRIFT_THRESHOLD: f64 = 15.137;
/// Initial gyro bias standard deviation per axis, rad/s: 0.5 deg/s (a MEMS gyro's turn-on
/// bias).
pub const INITIAL_BIAS_STD: f64 = 0.5f64.to_radians();
/// The AH100B's residual gyro bias per axis at the start, rad/s
/// ([`Sensor::Ah100b`](crate::Sensor::Ah100b)): 0.1 deg/s, what the module's gyro-zero
/// calibration leaves (its "resolution <0.1 °/s"; the `triaid-sensors` model draws the
/// turn-on residual with this standard deviation).
pub const AH100B_GYRO_BIAS_STD: f64 = 0.1f64.to_radians();
/// The AH100B gyro's relative rate error per axis, unitless: the L3G4200D's "sensitivity
/// drift ±2 %" taken as 3 σ, which the module's calibration does not remove (the
/// `triaid-sensors` model draws its scale factors with it). As [`GYRO_RATE_ERROR`] for the
/// BROAD IMU, ten times smaller, the ESKF takes it as rate-proportional white noise of that
/// size per sample ([`AH100B_GYRO_RATE_NOISE`]).
pub const AH100B_GYRO_RATE_ERROR: f64 = 0.02 / 3.0;
/// The AH100B's output period, s: 100 Hz.
pub const AH100B_SAMPLE_PERIOD: f64 = 0.01;
/// The AH100B's rate-proportional gyro noise density, 1/√Hz ([`EskfConfig::gyro_rate_noise`]):
/// [`AH100B_GYRO_RATE_ERROR`] per sample at [`AH100B_SAMPLE_PERIOD`],
/// `0.0067 * sqrt(0.01 s) = 6.7e-4`, the rule [`GYRO_RATE_NOISE`] follows for the BROAD IMU
/// (`1e-3 * sqrt(3.5 ms) = 5.9e-5`, chosen there by cross-validation as 6e-5).
pub const AH100B_GYRO_RATE_NOISE: f64 = AH100B_GYRO_RATE_ERROR * 0.1; // sqrt(0.01 s)
/// Delay of the gyro's output behind the motion, s ([`EskfConfig::gyro_delay`]): 0, the
/// BROAD IMU has no figure for it.
pub const GYRO_DELAY: f64 = 0.0;
/// Delay of the magnetometer's values behind the gyro's rows, s ([`EskfConfig::mag_delay`]):
/// 9.6 ms, the BROAD IMU's. `triaid_sensors::calibration::mag_delay` measures it from each
/// public recording alone (the field's change fitted against the gyro's rate, no truth):
/// 8.6-10.2 ms on 14 of the 15 (trial 32, its 1 cm magnet riding along, 5.8 +- 5.2), their
/// mean 9.6 ms. Rotating at 2.4 rad/s about the vertical, a value that late shows a heading
/// 1.3 deg behind.
pub const MAG_DELAY: f64 = 0.0096;
/// The AH100B's magnetometer delay, s: none. The module specifies no timing of its HMC5883L;
/// in the `triaid-sensors` model the magnetometer's values are on time and the gyro is
/// behind by its 40 Hz low-pass, so the fit finds the magnetometer 4.4 ms ahead, and told
/// so (`mag_delay = -0.004`) the filter is no better on the simulated `random` runs
/// (42 seeds, 4.0524 -> 4.0515 deg mean total).
pub const AH100B_MAG_DELAY: f64 = 0.0;
/// The AH100B's gyro bandwidth, Hz: "bandwidth 40 Hz" of its specification
/// (`shared/research/sensors.md`, the module's table; the `triaid-sensors` model's one-pole
/// cut-off).
pub const AH100B_GYRO_BANDWIDTH: f64 = 40.0;
/// The AH100B's gyro delay, s ([`EskfConfig::gyro_delay`]): the group delay of a one-pole
/// low-pass at [`AH100B_GYRO_BANDWIDTH`], `1 / (2 pi 40 Hz) = 4.0 ms`.
pub const AH100B_GYRO_DELAY: f64 = 1.0 / (2.0 * core::f64::consts::PI * AH100B_GYRO_BANDWIDTH);
/// Initial standard deviation of the TRIAD reference heading (the anchor), rad.
pub const ANCHOR_HEADING_STD: f64 = 0.05;
/// Accelerometer noise of the TRIAD frames the variants fuse, standard deviation per axis,
/// m/s²: the real sensor's model mismatch (about the [`GRAVITY_NOISE_STD`] of the gravity
/// observation at 1 g) rather than its white noise alone (0.05 m/s² measured at rest).
pub const FRAME_ACCEL_NOISE_STD: f64 = 0.1;

/// Standard deviation of a heading about which nothing is known, rad: `pi / sqrt(3)`, that
/// of a heading spread evenly over the circle (the start of a 6-axis ESKF).
pub const UNKNOWN_HEADING_STD: f64 = core::f64::consts::PI / 1.732_050_807_568_877_2;
/// Largest variance of the ESKF's attitude error per axis, rad²: `pi² / 3`, that of an angle
/// spread evenly over the circle ([`UNKNOWN_HEADING_STD`] squared). An error the filter
/// knows less about than that is an unknown angle; the propagation bounds each axis there
/// (keeping the correlations; the heading anchor's likewise), and a start whose specific
/// force is far from gravity starts no more uncertain. (Without the bound a corrupt sample could take the variance to 1e5
/// rad² and more, and the next update, collapsing it to 1e-4, would lose every digit of an
/// `f32`.)
pub const MAX_ATTITUDE_VARIANCE: f64 = UNKNOWN_HEADING_STD * UNKNOWN_HEADING_STD;
/// Largest variance of the ESKF's gyro-bias error per axis, (rad/s)²: `pi²`, a bias of half a
/// turn per second (the L3G4200D's zero-rate level is at most 75 deg/s, 1.3 rad/s). Bounded
/// like the attitude's, so that no setting makes the covariance overflow.
pub const MAX_BIAS_VARIANCE: f64 = core::f64::consts::PI * core::f64::consts::PI;
/// Largest variance of the ESKF's other error states (the TRIAD frame's error, rad², and the
/// gyro scale-factor error, unitless): 1.
pub const MAX_OTHER_VARIANCE: f64 = 1.0;
/// Longest wait for a first fresh magnetometer value before the ESKF starts 6-axis, s: ten
/// periods of a slow (10 Hz) magnetometer.
pub const MAG_WAIT: f64 = 1.0;

// Physics.

/// Standard gravity, m/s² ([`triaid_measurement::STANDARD_GRAVITY`], 9.80665): the gravity
/// magnitude before the first sample gives one, and the reference of the start's
/// acceleration test.
pub use triaid_measurement::STANDARD_GRAVITY;

// Timing.

/// Time between two updates of a slow or averaged quantity (the low-passed gravity, the
/// mean rate at rest, the gathered heading innovations), s: 0.1 s, 30 updates per
/// [`ACCEL_LOWPASS_TAU`], so that fusing more often would add no information.
pub const UPDATE_PERIOD: f64 = 0.1;
/// Uncertainty of the accelerometer's timing against the gyro's, s
/// ([`GravityConfig::timing`]): 5 ms, the difference of the two sensors' own filter delays at
/// the usual 100 Hz output rate (the ADXL345 decimates to a bandwidth of half its output rate,
/// about 5 ms of delay; the L3G4200D's 12.5 or 25 Hz cut-off delays by 6-13 ms). BROAD's
/// accelerometer leads its gyro by about one of its 3.5 ms rows.
///
/// [`GravityConfig::timing`]: crate::eskf::GravityConfig::timing
pub const ACCEL_TIMING: f64 = 0.005;
/// Time constant of the accelerometer low-pass, s (VQF's `tauAcc`).
pub const ACCEL_LOWPASS_TAU: f64 = 3.0;
/// Time constant of the linear-acceleration estimate, s.
pub const LINEAR_ACCELERATION_TAU: f64 = 1.0;
/// Time constant with which the gravity magnitude is learned at rest, s.
pub const GRAVITY_LEARNING_TAU: f64 = 10.0;

// Observation noise.

/// Standard deviation of the observed up direction per tilt axis, rad (sensor noise and
/// model mismatch; tuned on the odd-numbered BROAD trials).
pub const GRAVITY_NOISE_STD: f64 = 0.01;
/// The accelerometer's residual bias after calibration, m/s² per axis: 3 mg, the AH100B
/// model's six-face calibration (`triaid-sensors` params, "calibrated 6-face: a few mg";
/// the ADXL345's raw zero-g offset is ±35-40 mg typical). It tilts the estimate by 0.17 deg,
/// which the reported covariance includes ([`GravityConfig::residual_bias`]).
///
/// [`GravityConfig::residual_bias`]: crate::eskf::GravityConfig::residual_bias
pub const ACCEL_RESIDUAL_BIAS: f64 = 0.003 * 9.806_65;
/// Extra heading noise (model mismatch), standard deviation, rad (tuned on BROAD trials 01,
/// 06, 11, 15, 24, 28, 32, 36).
pub const HEADING_NOISE_FLOOR: f64 = 0.02;
/// Factor on the variance of each use when the same samples are fused twice (TRIAD frames
/// and the vector observations): each use carries half of their information.
pub const SHARED_SAMPLES_VARIANCE_SCALE: f64 = 2.0;
/// [`SHARED_SAMPLES_VARIANCE_SCALE`] on a standard deviation: its square root.
pub const SHARED_SAMPLES_STD_SCALE: f64 = SQRT_2;
/// The default of [`GyroFaultConfig::clip_frames_tolerance`], three standard deviations of the
/// frames' accelerometer noise ([`FRAME_ACCEL_NOISE_STD`]) relative to gravity, about 3 %:
/// the frames take over a clipped gyro only while their specific force is gravity within
/// its own noise.
pub const CLIP_FRAMES_TOLERANCE: f64 = 3.0 * FRAME_ACCEL_NOISE_STD / 9.806_65;
/// Largest angle between a TRIAD frame's accelerometer and the low-passed one for the frame
/// to be fused (`eskf-gyro-triaid`, whose only tilt reference is the frames): 1.5 deg, about
/// five standard deviations of the direction noise.
pub const FRAME_MAX_ACCEL_DEVIATION: f64 = 1.5f64.to_radians();

// External acceleration.

/// Angle always accepted by the external-acceleration test, rad: 0.5 deg, three times the
/// tilt that a calibrated accelerometer's residual bias makes (3 mg = 0.17 deg, the AH100B's
/// six-face calibration, `triaid-sensors` params), which turns with the body and shows as a
/// residual that the gyro cannot explain. Not tuned: with the allowance's hysteresis, any
/// floor from 0 to 1.5 deg with [`EXTERNAL_ACCELERATION_PERSISTENCE_TAU`] 1-3 s moves the
/// public BROAD mean by under 0.005 deg (a second low-pass of 0.3-0.7 s does move it).
pub const EXTERNAL_ACCELERATION_FLOOR: f64 = 0.5f64.to_radians();
/// Time constant of the external-acceleration test's second low-pass, s: "sustained" is
/// what keeps one direction for longer than about 2 s (a turn, a take-off run), while a
/// hand's back-and-forth motion (0.5 Hz and faster) changes sign within it and is averaged
/// out a further `2 pi f tau` (6) times.
pub const EXTERNAL_ACCELERATION_PERSISTENCE_TAU: f64 = 2.0;
/// Width of the statistical part of the external-acceleration gate, standard deviations.
pub const EXTERNAL_ACCELERATION_SIGMAS: f64 = 3.0;
/// Longest continuous external-acceleration rejection, s.
pub const EXTERNAL_ACCELERATION_MAX_REJECTION: f64 = 60.0;
/// Unmodelled relative rate error allowed for in the external-acceleration gate (a MEMS
/// gyro's scale factor and misalignment, about 2 %).
pub const GYRO_SCALE_ERROR: f64 = 0.02;
/// Unmodelled bias instability allowed for in the external-acceleration gate, rad/s:
/// 0.05 deg/s.
pub const BIAS_INSTABILITY: f64 = 0.05f64.to_radians();

// Rest detection (as VQF's).

/// Largest gyro rate at rest, rad/s: 2 deg/s.
pub const REST_GYRO_THRESHOLD: f64 = 2f64.to_radians();
/// Largest deviation of the accelerometer from its low-passed value at rest, m/s².
pub const REST_ACCEL_THRESHOLD: f64 = 0.5;
/// Time the rest conditions must hold, s.
pub const REST_MIN_DURATION: f64 = 1.5;
/// Time constant of the rest detector's low-passes, s.
pub const REST_TAU: f64 = 0.5;
/// Smallest rate a zero-rate update may still take for the bias, rad/s: 0.05 deg/s (the
/// bias instability, [`BIAS_INSTABILITY`]).
pub const REST_RATE_FLOOR: f64 = BIAS_INSTABILITY;

// Magnetic disturbance.

/// Largest relative deviation of the field norm from its reference: 5 %, about three
/// standard deviations of the norm of one sample of a 45 µT field with [`MAG_NOISE_STD`]
/// per axis.
pub const FIELD_NORM_TOLERANCE: f64 = 0.05;
/// Largest deviation of the dip from its reference, rad: 10 deg.
pub const FIELD_DIP_TOLERANCE: f64 = 10f64.to_radians();
/// Time constant with which the field reference follows the undisturbed field, s.
pub const FIELD_REFERENCE_TAU: f64 = 20.0;
/// Time a new, stable field takes to replace the reference, s.
pub const FIELD_RELEARN_AFTER: f64 = 20.0;
/// Time constant of the candidate reference while disturbed, s.
pub const FIELD_CANDIDATE_TAU: f64 = 1.0;
/// Time constant of the norm and dip a candidate reference is tested with, s: 0.05 s, the
/// value VQF gives its own (D. Laidig, T. Seel, "VQF: Highly Accurate IMU Orientation
/// Estimation with Bias Estimation and Magnetic Disturbance Rejection", Information Fusion
/// 91, 2023, `magCurrentTau`); at BROAD's 286 Hz about 14 values, at 100 Hz 5.
pub const FIELD_CURRENT_TAU: f64 = 0.05;
/// Time a new, stable field takes to replace a reference not yet confirmed, s: 5 s (VQF's
/// `magNewFirstTime`, same source).
pub const FIELD_RELEARN_FIRST_AFTER: f64 = 5.0;
/// Time constant of the low-pass on the dip's deviation from its reference before its mean
/// square is taken ([`HeadingConfig::report_field_spread`]), s: it leaves a tenth of the
/// sensor noise of values at 30-100 Hz (its variance times `dt / 2 tau`) and keeps the
/// changes of the field the sensor moves through in a second.
///
/// [`HeadingConfig::report_field_spread`]: crate::eskf::HeadingConfig::report_field_spread
pub const FIELD_SPREAD_SMOOTHING_TAU: f64 = 1.0;

// Online hard iron (off by default; see `eskf::HardIronConfig`).

/// Prior standard deviation of each hard-iron component, fraction of the first value's norm:
/// 1, a diffuse prior (an offset as large as the field; the data outweigh it after a few
/// values).
pub const HARD_IRON_INITIAL_STD: f64 = 1.0;
/// Largest hard-iron norm, fraction of the field norm: 1 (a magnetometer whose offset exceeds
/// the field it is to measure never reads through zero, and is not a compass without a
/// calibration; the 15/-8/22 µT is 0.63 of BROAD's field).
pub const HARD_IRON_MAX_OFFSET: f64 = 1.0;
/// The hard-iron estimate is applied once `sqrt(trace)` of its covariance is at most this
/// fraction of the field norm: 0.01 (0.44 µT in 44 µT; the heading error a horizontal offset
/// `d` makes is `d / h`, `h` the horizontal field's fraction, 0.4 at BROAD's dip, so under
/// 1.4 deg at the moment it is applied, and shrinking as the estimate goes on).
pub const HARD_IRON_CONVERGED_STD: f64 = 0.01;
/// Smallest rotation of the body since the last value that entered the hard-iron estimate,
/// rad: 10 deg. A still sensor adds nothing (its noise cloud is no sphere), and a turning
/// one a value per 10 deg, which moves the field by up to 0.17 of its norm, ten times the
/// noise of a value ([`MAG_NOISE_RELATIVE`]).
pub const HARD_IRON_MIN_ROTATION: f64 = 10f64.to_radians();
/// Random walk of each hard-iron component, fraction of the field norm per √s: 1e-4 (0.26
/// µT per hour in 44 µT: an offset is constant unless something in the device moves).
pub const HARD_IRON_RANDOM_WALK: f64 = 1e-4;

// The carried field (see `eskf::CarriedFieldConfig`).

/// Random walk of the ambient field seen in the body frame by the carried-field tracker,
/// fraction of the field norm per √s: 0.01 (0.44 µT in a second in 44 µT; BROAD's field in
/// motion wanders by 0.8-1 µT rms about its mean, against 0.6-0.7 µT of noise at rest).
pub const CARRIED_AMBIENT_RANDOM_WALK: f64 = 0.01;
/// Prior standard deviation of each carried-field component at the start, fraction of the
/// field norm: 0.02 (a calibrated magnetometer's residual hard iron, about 1 µT in 44).
pub const CARRIED_INITIAL_STD: f64 = 0.02;
/// Standard deviation of each carried-field component when a value opens it, fraction of
/// the field norm: 2 (a magnet close to the sensor; BROAD's at 1 cm adds 59 µT, 1.3 field
/// norms).
pub const CARRIED_OPEN_STD: f64 = 2.0;
/// Rotation of the body with every value agreeing after which an opened carried field is
/// subtracted, rad: 45 deg (a field fixed in the world then differs, in the body frame, by
/// `2 sin(22.5 deg) = 0.77` of itself from one that is carried).
pub const CARRIED_SETTLE_ROTATION: f64 = 45f64.to_radians();

/// Uncertainty of the magnetometer's timing against the gyro's, s: 0.01, a magnetometer's
/// sample period and filter delay at the usual 75-200 Hz output rates (the HMC5883L's 75 Hz
/// is 13 ms between values).
pub const CARRIED_TIMING: f64 = 0.01;

impl<T: Real> Default for CarriedFieldConfig<T> {
    fn default() -> Self {
        Self {
            noise_relative: T::lit(MAG_NOISE_RELATIVE),
            ambient_random_walk: T::lit(CARRIED_AMBIENT_RANDOM_WALK),
            random_walk: T::lit(HARD_IRON_RANDOM_WALK),
            initial_std: T::lit(CARRIED_INITIAL_STD),
            open_std: T::lit(CARRIED_OPEN_STD),
            gate: T::lit(CHI2_999_3DOF),
            settle_rotation: T::lit(CARRIED_SETTLE_ROTATION),
            converged_std: T::lit(HARD_IRON_CONVERGED_STD),
            min_field: T::lit(FIELD_NORM_TOLERANCE),
            timing: CARRIED_TIMING,
        }
    }
}

impl<T: Real> Default for HardIronConfig<T> {
    fn default() -> Self {
        Self {
            noise_relative: T::lit(MAG_NOISE_RELATIVE),
            initial_std: T::lit(HARD_IRON_INITIAL_STD),
            max_offset: T::lit(HARD_IRON_MAX_OFFSET),
            converged_std: T::lit(HARD_IRON_CONVERGED_STD),
            min_rotation: T::lit(HARD_IRON_MIN_ROTATION),
            random_walk: T::lit(HARD_IRON_RANDOM_WALK),
            gate: Some(T::lit(CHI2_999_1DOF)),
        }
    }
}

impl<T: Real> Default for GyroScaleConfig<T> {
    fn default() -> Self {
        Self {
            initial_std: T::lit(GYRO_SCALE_INITIAL_STD),
            random_walk: T::lit(GYRO_SCALE_RANDOM_WALK),
        }
    }
}

impl<T: Real> Default for DriftTestConfig<T> {
    fn default() -> Self {
        Self {
            block: DRIFT_BLOCK,
            span: DRIFT_SPAN,
            min_values: DRIFT_MIN_VALUES,
            threshold: T::lit(DRIFT_THRESHOLD),
            rate_error: T::lit(GYRO_RATE_ERROR),
        }
    }
}

impl<T: Real> Default for GyroFaultConfig<T> {
    fn default() -> Self {
        Self {
            range: None,
            clip_min_rate: T::lit(GYRO_CLIP_MIN_RATE),
            frozen: true,
            bridge_noise_scale: T::lit(BRIDGE_NOISE_SCALE),
            bridge_rate_noise: T::lit(BRIDGE_RATE_NOISE),
            saturation_excess: T::lit(SATURATION_EXCESS),
            clip_frames: true,
            clip_slopes: true,
            clip_frames_tolerance: T::lit(CLIP_FRAMES_TOLERANCE),
            hold_rate: true,
            drift: Some(DriftTestConfig::default()),
        }
    }
}

impl<T: Real> Default for EskfConfig<T> {
    /// The classic AHRS (`eskf-gyro-vector`): gyro propagation, gravity, heading, zero rate.
    fn default() -> Self {
        Self {
            propagation: Propagation::Gyro,
            gyro: GyroConfig {
                noise_density: T::lit(GYRO_NOISE_DENSITY),
                ..GyroConfig::default()
            },
            bias_random_walk: T::lit(BIAS_RANDOM_WALK),
            gyro_scale_std: T::zero(),
            gyro_rate_noise: T::lit(GYRO_RATE_NOISE),
            gyro_delay: GYRO_DELAY,
            mag_delay: MAG_DELAY,
            gyro_scale: None,
            initial_bias_std: T::lit(INITIAL_BIAS_STD),
            anchor_heading_std: T::lit(ANCHOR_HEADING_STD),
            anchor_heading_random_walk: T::zero(),
            triaid: None,
            gravity: Some(GravityConfig::default()),
            heading: Some(HeadingConfig::default()),
            zero_rate: Some(RestConfig::default()),
            mag_disturbance: MagDisturbanceConfig::default(),
            gyro_fault: Some(GyroFaultConfig::default()),
            hard_iron: None,
            carried_field: Some(CarriedFieldConfig::default()),
            declination: T::zero(),
            init: TriadConfig {
                mag_noise: VectorNoise::white(T::lit(MAG_NOISE_RELATIVE)),
                ..TriadConfig::default()
            },
            magnetometer: MagnetometerUse::Auto,
            mag_wait: MAG_WAIT,
            initial_heading: T::zero(),
            initial_heading_std: T::lit(UNKNOWN_HEADING_STD),
        }
    }
}

impl<T: Real> Default for TriaidFusionConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            correlation: TriaidCorrelation::Exact,
            noise_scale: T::one(),
            gate: Some(T::lit(CHI2_999_3DOF)),
            components: FrameComponents::All,
            period: UPDATE_PERIOD,
            max_accel_deviation: None,
            residual_bias: T::lit(ACCEL_RESIDUAL_BIAS),
            report_acceleration: true,
        }
    }
}

impl<T: Real> Default for GravityConfig<T> {
    fn default() -> Self {
        Self {
            tau: Some(ACCEL_LOWPASS_TAU),
            noise_std: T::lit(GRAVITY_NOISE_STD),
            acceleration_gain: T::zero(),
            acceleration_tau: LINEAR_ACCELERATION_TAU,
            norm_gate: None,
            gate: None,
            period: UPDATE_PERIOD,
            external_acceleration: Some(ExternalAccelerationConfig::default()),
            residual_bias: T::lit(ACCEL_RESIDUAL_BIAS),
            report_acceleration: true,
            acceleration_weighted_bias: true,
            rate_error: T::lit(GYRO_RATE_ERROR),
            timing: ACCEL_TIMING,
            sustained_acceleration: None,
            adapt_tau: true,
            tilt_only: true,
        }
    }
}

impl<T: Real> Default for ExternalAccelerationConfig<T> {
    fn default() -> Self {
        Self {
            floor: T::lit(EXTERNAL_ACCELERATION_FLOOR),
            sigmas: T::lit(EXTERNAL_ACCELERATION_SIGMAS),
            max_rejection: EXTERNAL_ACCELERATION_MAX_REJECTION,
            gyro_scale_error: T::lit(GYRO_SCALE_ERROR),
            bias_instability: T::lit(BIAS_INSTABILITY),
            norm_tolerance: None,
            persistence_tau: Some(EXTERNAL_ACCELERATION_PERSISTENCE_TAU),
            dip_check: true,
        }
    }
}

impl<T: Real> Default for HeadingConfig<T> {
    fn default() -> Self {
        Self {
            mag_noise_relative: T::lit(MAG_NOISE_RELATIVE),
            noise_floor: T::lit(HEADING_NOISE_FLOOR),
            gate: None,
            period: UPDATE_PERIOD,
            report_field_spread: true,
        }
    }
}

impl<T: Real> Default for RestConfig<T> {
    fn default() -> Self {
        Self {
            gyro_threshold: T::lit(REST_GYRO_THRESHOLD),
            accel_threshold: T::lit(REST_ACCEL_THRESHOLD),
            min_duration: REST_MIN_DURATION,
            tau: REST_TAU,
            rate_floor: Some(T::lit(REST_RATE_FLOOR)),
            period: UPDATE_PERIOD,
        }
    }
}

impl<T: Real> Default for MagDisturbanceConfig<T> {
    fn default() -> Self {
        Self {
            norm_tolerance: T::lit(FIELD_NORM_TOLERANCE),
            dip_tolerance: T::lit(FIELD_DIP_TOLERANCE),
            reference_tau: FIELD_REFERENCE_TAU,
            relearn_after: Some(FIELD_RELEARN_AFTER),
            candidate_tau: FIELD_CANDIDATE_TAU,
            current_tau: FIELD_CURRENT_TAU,
            relearn_first_after: FIELD_RELEARN_FIRST_AFTER,
        }
    }
}

/// The TRIAD frames of the ESKF variants: the initial TRIAD's settings (the magnetometer
/// noise of the heading observation) with [`FRAME_ACCEL_NOISE_STD`].
fn variant_frames<T: Real>(base: &EskfConfig<T>) -> TriaidFusionConfig<T> {
    TriaidFusionConfig {
        triad: TriadConfig {
            accel_noise: VectorNoise::white(T::lit(FRAME_ACCEL_NOISE_STD)),
            ..base.init
        },
        ..TriaidFusionConfig::default()
    }
}

/// `eskf-gyro-vector`: the classic AHRS, [`EskfConfig::default`].
pub fn eskf_gyro_vector<T: Real>() -> EskfConfig<T> {
    EskfConfig::default()
}

/// `eskf`: every source, each for what it measures best. On a healthy gyro the accelerometer
/// and the magnetometer are fused as the gravity and heading observations; the TRIAD frames
/// of the same samples are kept to bridge a faulted gyro ([`FrameComponents::None`]: TRIAID
/// measures the rotation where the gyro cannot, `EskfConfig::gyro_fault`). Fusing the
/// frames' heading on a healthy gyro as well (the magnetometer's information split between
/// them and the heading observation, [`SHARED_SAMPLES_VARIANCE_SCALE`], gated at
/// [`CHI2_999_1DOF`]), as this variant did until the magnetometer's delay was compensated
/// ([`MAG_DELAY`]), took the 15 public BROAD trials from 1.826 to 1.874 deg mean total, at a
/// third of their rate from 1.878 to 1.903, played backwards from 2.583 to 2.636; with the
/// delay left in it had gained (1.911 -> 1.844), so what the frames added then was a
/// correction of the lag's heading bias by other means (their tilt is the raw
/// accelerometer's, about a row ahead of the gyro on BROAD), not information the heading
/// observation lacked.
pub fn eskf<T: Real>() -> EskfConfig<T> {
    let base = EskfConfig::<T>::default();
    EskfConfig {
        triaid: Some(TriaidFusionConfig {
            components: FrameComponents::None,
            ..variant_frames(&base)
        }),
        ..base
    }
}

/// `eskf-gyro-triaid`: gyro propagation and TRIAD frames only. Its only tilt reference is
/// the raw accelerometer in the frames: frames whose accelerometer is more than
/// [`FRAME_MAX_ACCEL_DEVIATION`] away from the low-passed one are left out.
pub fn eskf_gyro_triaid<T: Real>() -> EskfConfig<T> {
    let base = EskfConfig::<T>::default();
    EskfConfig {
        triaid: Some(TriaidFusionConfig {
            max_accel_deviation: Some(T::lit(FRAME_MAX_ACCEL_DEVIATION)),
            ..variant_frames(&base)
        }),
        gravity: None,
        heading: None,
        // Its only tilt reference is the frames, which need the magnetometer.
        magnetometer: MagnetometerUse::Required,
        ..base
    }
}

/// `eskf-6d`: the classic AHRS without a magnetometer ([`MagnetometerUse::Off`]): gyro
/// propagation, gravity and zero rate; the heading is unobserved.
pub fn eskf_6d<T: Real>() -> EskfConfig<T> {
    EskfConfig {
        heading: None,
        magnetometer: MagnetometerUse::Off,
        ..EskfConfig::default()
    }
}

/// `eskf-triaid`: propagated by TRIAID increments (no gyro, so no zero-rate update), with
/// the vector observations.
pub fn eskf_triaid<T: Real>() -> EskfConfig<T> {
    let base = EskfConfig::<T>::default();
    EskfConfig {
        propagation: Propagation::Triaid,
        triaid: Some(variant_frames(&base)),
        zero_rate: None,
        magnetometer: MagnetometerUse::Required,
        carried_field: None,
        ..base
    }
}

/// `triaid`: integrated TRIAID increments, with the BROAD-like magnetometer noise
/// ([`MAG_NOISE_STD`]; the `triaid-measurement` default is for a cleaner sensor).
pub fn triaid<T: Real>() -> TriaidFilterConfig<T> {
    let mut c = TriaidFilterConfig::default();
    c.triaid.triad.mag_noise = VectorNoise::white(T::lit(MAG_NOISE_STD));
    c
}
