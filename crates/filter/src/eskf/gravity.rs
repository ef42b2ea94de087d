//! The gravity observation: the accelerometer low-passed in the gyro-rotated body frame (with
//! its sensitivity to the bias estimate and the variance of the noise left in it), fused as
//! a 2-D tilt observation every period with its white-equivalent variance, and the
//! sustained external-acceleration test.

use nalgebra::{Matrix2, Matrix3, SMatrix, UnitQuaternion, Vector2, Vector3};
use triaid_measurement::{so3, ImuSample, IncrementSource, Real};

use super::config::{ExternalAccelerationConfig, FrameComponents, Propagation};
use super::kernels::Jacobian;
use super::state::{block, block_mut, ATT, BIAS};
use super::update::Projection;
use super::{period_elapsed, Eskf};
use crate::common::{chord2, lowpass_alpha, MeanStart};
use crate::presets::{
    ACCEL_LOWPASS_TAU, FIELD_SPREAD_SMOOTHING_TAU, GRAVITY_LEARNING_TAU, STANDARD_GRAVITY,
};
use crate::{FusionOutcome, GyroHealth, RejectReason};

/// The accelerometer low-pass and the gravity observation's running state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GravityState<T: Real> {
    /// Low-passed specific force, body frame, m/s².
    pub accel_lp: Option<Vector3<T>>,
    /// Sensitivity of `accel_lp` to the bias error, `d accel_lp / d db`, (m/s²)/(rad/s).
    pub accel_lp_bias: Matrix3<T>,
    /// Variance of the white sensor noise left in `accel_lp`, in units of one sample's.
    pub accel_lp_var: T,
    /// After a restart at a gyro fault's end, `accel_lp` is the plain mean of its samples until
    /// its time constant holds as many (see `Eskf::lowpass_accel`); filled from the filter's
    /// start.
    pub accel_lp_start: MeanStart,
    /// Low-passed squared linear acceleration, (m/s²)².
    pub lin_acc2: T,
    /// The squared rate the gyro measured, low-passed over the accelerometer low-pass's time
    /// constant, (rad/s)² (for [`GravityConfig::rate_error`](super::GravityConfig::rate_error)).
    pub rate2_lp: T,
    /// Sensitivity of `accel_lp` to the accelerometer's timing against the gyro's,
    /// `d accel_lp / d d`, m/s³ (for the reported timing share).
    pub lp_timing_sens: Vector3<T>,
    /// The low-pass's time constant in use, s, when it follows the motion
    /// ([`GravityConfig::adapt_tau`](super::GravityConfig::adapt_tau)); `None`: the
    /// configured one.
    pub tau_now: Option<f64>,
    /// The low-passed specific force's norm deviation, for the reported tilt variance
    /// ([`GravityConfig::report_acceleration`](super::GravityConfig::report_acceleration)).
    pub norm_deviation: NormDeviation<T>,
    /// Samples and time since the last gravity update (see
    /// [`GravityConfig::period`](super::GravityConfig::period)).
    pub wait: (u32, f64),
    /// Gravity magnitude, m/s²: [`STANDARD_GRAVITY`] before the first sample, then that
    /// sample's specific-force norm (the start is taken as at rest, as the initial attitude
    /// is), then learnt at the zero-rate detector's rest over [`GRAVITY_LEARNING_TAU`] (see
    /// `Eskf::update_rest`).
    pub magnitude: T,
    /// Start of the current continuous external-acceleration rejection, s.
    pub rejected_since: Option<f64>,
    /// After a rejection timed out, or after a gyro fault: fusing without the test until the
    /// angle is back inside the gate (and not before `recover_until`).
    pub recovering: bool,
    /// Time before which a recovery does not end, s.
    pub recover_until: f64,
    /// Whether the gyro was faulted at the previous sample (no axis usable, or some
    /// clipped; see [`Eskf::gravity_after_gyro_fault`]).
    pub gyro_was_faulted: bool,
    /// Rotation angle measured by the gyro during the current rejection, rad.
    pub rejected_rotation: T,
    /// The external-acceleration residual (low-passed specific force direction minus the
    /// predicted up, body frame, unitless) through its second low-pass.
    pub residual_lp: Vector3<T>,
    /// The tilt corrections the gravity updates made recently, nav frame, rad (summed, each
    /// decaying with the persistence time constant), for the dip check.
    pub onset: Vector3<T>,
    /// The bias corrections that came with them, rad/s (body frame), summed alike.
    pub onset_bias: Vector3<T>,
    /// Time of `onset`'s last correction, s (it decays from then).
    pub onset_t: f64,
    /// The magnetometer low-passed in the gyro-rotated body frame (the values the
    /// disturbance test accepts), for the dip check.
    pub field_lp: Option<FieldLowpass<T>>,
    /// During a rejection not yet told from a drift: the onset corrections at its start.
    pub undecided: Option<(Vector3<T>, Vector3<T>)>,
    /// After the dip check decided for a drift, for one persistence time: the corrections
    /// until then are the drift's, not an acceleration's onset. Time, s.
    pub onset_after: f64,
}

impl<T: Real> GravityState<T> {
    /// Before the first sample.
    pub fn new() -> Self {
        Self {
            accel_lp: None,
            accel_lp_bias: Matrix3::zeros(),
            accel_lp_var: T::one(),
            accel_lp_start: MeanStart::filled(),
            lin_acc2: T::zero(),
            rate2_lp: T::zero(),
            lp_timing_sens: Vector3::zeros(),
            tau_now: None,
            norm_deviation: NormDeviation::new(),
            wait: (0, 0.0),
            magnitude: T::lit(STANDARD_GRAVITY),
            rejected_since: None,
            recovering: false,
            recover_until: f64::NEG_INFINITY,
            gyro_was_faulted: false,
            rejected_rotation: T::zero(),
            residual_lp: Vector3::zeros(),
            onset: Vector3::zeros(),
            onset_bias: Vector3::zeros(),
            onset_t: 0.0,
            field_lp: None,
            undecided: None,
            onset_after: f64::NEG_INFINITY,
        }
    }

    /// From the first sample's specific force `accel` (m/s², body frame). The low-pass is the
    /// exponential from that sample, not a mean: the initial attitude came from it, and a
    /// mean of the first samples in motion, fused against it, is the motion's acceleration
    /// (a 1 m/s² back-and-forth from the start, ten seeds: inclination 1.3-1.8 deg rms with
    /// the exponential, 1.6-2.0 with the mean, and two lock-outs at 21-25 deg with the mean
    /// weighed as `1 / n`).
    pub fn started(accel: &Vector3<T>) -> Self {
        Self {
            accel_lp: Some(*accel),
            magnitude: accel.norm(),
            ..Self::new()
        }
    }
}

/// The low-passed specific force's relative norm deviation `(|f| - g) / g` at the gravity
/// updates (see [`GravityConfig::report_acceleration`](super::GravityConfig::report_acceleration)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NormDeviation<T: Real> {
    /// Its mean over [`GRAVITY_LEARNING_TAU`] (the plain mean of the updates while fewer
    /// than that holds): the offset of the magnitude `g` against the true one. `None` before
    /// the first update.
    mean: Option<(T, MeanStart)>,
    /// The squared deviation from the mean, low-passed over the accelerometer low-pass's
    /// time constant.
    pub square: T,
}

impl<T: Real> NormDeviation<T> {
    pub fn new() -> Self {
        Self {
            mean: None,
            square: T::zero(),
        }
    }

    /// Follows one gravity update of the low-passed specific force `v` (m/s², body frame)
    /// against the magnitude `g` (m/s²), `elapsed` s after the previous one, with the
    /// low-pass time constant `tau` (s).
    pub fn follow(&mut self, v: &Vector3<T>, g: T, elapsed: f64, tau: f64) {
        let dev = (v.norm() - g) / g;
        let mean = match &mut self.mean {
            Some((mean, start)) => {
                let a = start.gain(lowpass_alpha::<T>(elapsed, GRAVITY_LEARNING_TAU));
                *mean += (dev - *mean) * a;
                *mean
            }
            None => self.mean.insert((dev, MeanStart::started())).0,
        };
        let d = dev - mean;
        self.square += (d * d - self.square) * lowpass_alpha::<T>(elapsed, tau);
    }

    /// The mean square beyond `white`, the share the white sensor noise gives it (rad²; not
    /// below 0).
    pub fn beyond(&self, white: T) -> T {
        (self.square - white).max(T::zero())
    }
}

/// The magnetometer low-passed in the gyro-rotated body frame, for the dip check
/// ([`ExternalAccelerationConfig::dip_check`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FieldLowpass<T: Real> {
    /// The low-passed value, body frame, magnetometer units.
    pub value: Vector3<T>,
    /// Variance of the white noise left in it, in units of one value's.
    pub var: T,
    /// Time of the last value, s.
    pub last_t: f64,
    /// The last step between values, s, and its low-pass gain.
    pub gain: (f64, T),
    /// Mean square of the dip deviation where the low-passed accelerometer is up, at the
    /// fused gravity updates, rad², low-passed over the persistence time (see
    /// `Eskf::follow_dip_residual`).
    pub residual2: T,
}

impl<T: Real> GravityState<T> {
    /// The low-pass's time constant in use, s, given the `configured` one (what it follows
    /// with [`GravityConfig::adapt_tau`](super::GravityConfig::adapt_tau), or that).
    pub fn tau_in_use(&self, configured: f64) -> f64 {
        self.tau_now.unwrap_or(configured)
    }

    /// Follows the low-pass's sensitivity to the accelerometer's timing through one step of
    /// `dt` s: the body turned by `step` (`end_from_start` its matrix), the new sample
    /// `accel` enters with the weight `1 - keep`. A sample taken `d` later than its row has
    /// seen gravity turned by `-d w x f` in the body frame (`f` the sample, `w` the step's
    /// rate), so `J = d lp / d d` follows `J <- keep dAᵀ J + (1 - keep) (f x w)`: the
    /// low-pass of `f x w`, turned along with the low-passed vector. A steady rotation about
    /// a horizontal axis builds it up to `g |w|`; a rotation back and forth, or about the
    /// vertical (which leaves gravity where it is), keeps it small.
    pub fn follow_timing(
        &mut self,
        end_from_start: &Matrix3<T>,
        accel: &Vector3<T>,
        step: &UnitQuaternion<T>,
        dt: f64,
        keep: T,
    ) {
        // The step's rotation vector over its duration, to within (w dt)² / 24 relative.
        let rate = step.imag() * T::lit(2.0 / dt);
        self.lp_timing_sens =
            end_from_start * self.lp_timing_sens * keep + accel.cross(&rate) * (T::one() - keep);
    }

    /// The tilt variance per axis of the accelerometer's timing (standard deviation
    /// `timing`, s) in the low-passed specific force, rad²: the low-passed vector errs by
    /// `J d` ([`Self::follow_timing`]), which tilts its direction by the part across it over
    /// its length; half the tilt variance on each of the two tilt axes.
    pub fn timing_share(&self, timing: T) -> T {
        let Some(v) = self.accel_lp else {
            return T::zero();
        };
        let n2 = v.norm_squared();
        if !(n2 > T::zero()) {
            return T::zero();
        }
        let across = (v / n2.sqrt()).cross(&self.lp_timing_sens);
        across.norm_squared() * timing * timing / (n2 * T::lit(2.0))
    }

    /// The tilt variance per axis of the linear acceleration left in the low-passed specific
    /// force, rad² (see
    /// [`GravityConfig::report_acceleration`](super::GravityConfig::report_acceleration)):
    /// the mean square of its relative norm deviation less what the white sensor noise left
    /// in the low-pass gives it (`noise_std²` times `accel_lp_var`, which the updates model).
    /// Zero without the low-pass (`tau`), where the deviation is not followed.
    pub fn residual_acceleration_variance(&self, gc: &super::GravityConfig<T>) -> T {
        self.norm_deviation
            .beyond(gc.noise_std * gc.noise_std * self.accel_lp_var)
    }

    /// The tilt variance per axis, rad², that a gyro rate error `rate_error` (relative) leaves
    /// in the low-pass's turned samples at the time constant in use (configured `tau`, s):
    /// `(e tau)²` times the squared rate low-passed (see
    /// [`GravityConfig::rate_error`](super::GravityConfig::rate_error)).
    pub fn rate_error_tilt_variance(&self, rate_error: T, tau: f64) -> T {
        let turned = rate_error * T::lit(self.tau_in_use(tau));
        self.rate2_lp * turned * turned
    }

    /// The recent gravity corrections ([`Self::onset`], [`Self::onset_bias`]) at time `t`
    /// (s), decayed with the time constant `tau` (s) since the last.
    pub fn decayed_onset(&self, t: f64, tau: f64) -> (Vector3<T>, Vector3<T>) {
        let k = T::lit(-(t - self.onset_t).max(0.0) / tau).exp();
        (self.onset * k, self.onset_bias * k)
    }

    /// [`Self::decayed_onset`], which starts afresh.
    fn take_onset(&mut self, t: f64, tau: f64) -> (Vector3<T>, Vector3<T>) {
        let taken = self.decayed_onset(t, tau);
        self.onset = Vector3::zeros();
        self.onset_bias = Vector3::zeros();
        taken
    }
}

/// Whether the dip check runs ([`ExternalAccelerationConfig::dip_check`], with the
/// accelerometer low-pass it compares).
fn dip_check_on<T: Real>(gc: &super::GravityConfig<T>) -> bool {
    gc.tau.is_some() && gc.external_acceleration.is_some_and(|ec| ec.dip_check)
}

/// Time constant of the recent gravity corrections the dip check takes back, s: the
/// persistence low-pass's (the low-pass's without one).
fn onset_tau<T: Real>(gc: &super::GravityConfig<T>) -> f64 {
    gc.external_acceleration
        .as_ref()
        .and_then(|ec| ec.persistence_tau)
        .or(gc.tau)
        .unwrap_or(ACCEL_LOWPASS_TAU)
}

/// Time constants of the accelerometer low-pass for which the external-acceleration test is
/// suspended after a gyro fault (see [`Eskf::gravity_after_gyro_fault`]): by then the
/// low-pass, restarted at the hand-back, keeps e^-3 (5 %) of what it held then, so the test
/// compares the prediction with the accelerometer of the time since.
pub const RECOVERY_TIME_CONSTANTS: f64 = 3.0;

/// Two unit vectors completing the unit vector `up` to a right-handed orthonormal basis
/// `(up, e1, e2)`: the tangent plane of the up direction.
pub(super) fn tangent_basis<T: Real>(up: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    let helper = if up.x.abs() < T::lit(0.8) {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = up.cross(&helper).normalize();
    let e2 = up.cross(&e1);
    (e1, e2)
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// The tilt variance per horizontal axis, rad², that the first sample's linear
    /// acceleration may hold, beyond the noise its start covariance already has
    /// (`accel_angular_std`, rad): the start takes that sample's specific force `accel` as the
    /// vertical, so a body moving then starts tilted by `a_h / g`. Its vertical part shows in
    /// the norm, `(|f| - g) / g`; taken as isotropic (as the reported acceleration share is,
    /// [`GravityConfig::report_acceleration`](super::GravityConfig::report_acceleration)), each
    /// horizontal axis gets its square, less what the noise and the accelerometer's residual
    /// bias ([`GravityConfig::residual_bias`](super::GravityConfig::residual_bias)) explain:
    /// nothing at rest, where the norm is the sensor's own error; at most
    /// [`MAX_ATTITUDE_VARIANCE`](crate::presets::MAX_ATTITUDE_VARIANCE) (a shock at the start).
    pub(super) fn start_acceleration_variance(
        &self,
        accel: &Vector3<T>,
        accel_angular_std: T,
    ) -> T {
        let g = T::lit(STANDARD_GRAVITY);
        let dev = (accel.norm() - g) / g;
        let rb = self
            .config
            .gravity
            .as_ref()
            .map_or(T::zero(), |gc| gc.residual_bias / g);
        (dev * dev - accel_angular_std * accel_angular_std - rb * rb)
            .max(T::zero())
            .min(T::lit(crate::presets::MAX_ATTITUDE_VARIANCE))
    }

    /// The tilt variance per horizontal axis that the filter's covariance leaves out, rad²:
    /// that of the accelerometer's residual bias
    /// ([`GravityConfig::residual_bias`](super::GravityConfig::residual_bias)), of the linear
    /// acceleration left in the low-passed specific force
    /// ([`GravityConfig::report_acceleration`](super::GravityConfig::report_acceleration)), and
    /// of the gyro's rate error and of the accelerometer's timing in the low-pass's turned
    /// samples ([`GravityConfig::rate_error`](super::GravityConfig::rate_error) at the time
    /// constant in use, [`GravityConfig::timing`](super::GravityConfig::timing)); zero without
    /// the gravity observation.
    pub(super) fn unestimated_tilt_variance(&self) -> T {
        let Some(g) = self.config.gravity.as_ref() else {
            return self.frames_unestimated_tilt_variance();
        };
        let mut var = self.bias_tilt_variance(g.residual_bias);
        let declared = match (g.sustained_acceleration, g.tau) {
            (Some(spectrum), Some(tau)) => {
                let gs = &self.state.gravity;
                let m = gs.magnitude;
                spectrum.kept_variance(gs.tau_in_use(tau)) / (m * m)
            }
            _ => T::zero(),
        };
        if g.report_acceleration {
            var += self
                .state
                .gravity
                .residual_acceleration_variance(g)
                .max(declared);
        } else {
            var += declared;
        }
        if let Some((rate_error, timing, tau)) = self.rate_shares() {
            let gs = &self.state.gravity;
            var += gs.rate_error_tilt_variance(rate_error, tau) + gs.timing_share(T::lit(timing));
        }
        var
    }

    /// The share of the gravity update's gain its bias rows keep
    /// ([`GravityConfig::acceleration_weighted_bias`](super::GravityConfig::acceleration_weighted_bias)),
    /// for an update of noise variance `r` per axis (rad²) with the low-pass: what the noise,
    /// a bias within its prior and the gyro's rate error explain of the low-passed
    /// direction's variance, against that and the acceleration left in it.
    fn acceleration_bias_gain(&self, g: &super::GravityConfig<T>, r: T) -> T {
        let (true, Some(tau)) = (g.acceleration_weighted_bias, g.tau) else {
            return T::one();
        };
        let gs = &self.state.gravity;
        let prior = self.config.initial_bias_std * T::lit(gs.tau_in_use(tau));
        let mut explained = r + prior * prior;
        if let Some((rate_error, _, _)) = self.rate_shares() {
            explained += gs.rate_error_tilt_variance(rate_error, tau);
        }
        let total = explained + gs.residual_acceleration_variance(g);
        if total > T::zero() {
            explained / total
        } else {
            T::one()
        }
    }

    /// The tilt variance per axis an accelerometer bias of `residual_bias` (m/s² per axis)
    /// makes, rad²: `(b / g)²`.
    fn bias_tilt_variance(&self, residual_bias: T) -> T {
        let tilt = residual_bias / self.state.gravity.magnitude;
        tilt * tilt
    }

    /// The TRIAD frames' settings where they are the only tilt reference: their tilt fused
    /// ([`FrameComponents::All`]), gyro propagation, no gravity observation (see
    /// [`TriaidFusionConfig::residual_bias`](super::TriaidFusionConfig::residual_bias)).
    pub(super) fn frames_only_tilt_reference(&self) -> Option<&super::TriaidFusionConfig<T>> {
        if self.config.gravity.is_some() || self.config.propagation != Propagation::Gyro {
            return None;
        }
        self.config
            .triaid
            .as_ref()
            .filter(|c| c.components == FrameComponents::All)
    }

    /// [`Self::unestimated_tilt_variance`] where the frames are the only tilt reference
    /// ([`Self::frames_only_tilt_reference`]): the accelerometer's residual bias and the
    /// linear acceleration in the fused frames.
    fn frames_unestimated_tilt_variance(&self) -> T {
        let Some(c) = self.frames_only_tilt_reference() else {
            return T::zero();
        };
        let mut var = self.bias_tilt_variance(c.residual_bias);
        if c.report_acceleration {
            let up = self.state.predicted_up();
            let per_axis = self.state.tilt_variance(&up) * T::lit(0.5);
            var += self.state.frame.acceleration_variance(per_axis);
        }
        var
    }

    /// What the reported covariance covers of the gyro's rate in the low-pass: the rate error
    /// ([`GravityConfig::rate_error`](super::GravityConfig::rate_error); zero with the
    /// scale-factor states, whose covariance holds the low-pass's sensitivity to the scale
    /// error already), the accelerometer's timing
    /// ([`GravityConfig::timing`](super::GravityConfig::timing), s), and the low-pass's
    /// configured time constant, s. `None` without the low-pass or when both are zero.
    fn rate_shares(&self) -> Option<(T, f64, f64)> {
        let g = self.config.gravity.as_ref()?;
        let tau = g.tau?;
        let error = if self.config.gyro_scale.is_none() {
            g.rate_error
        } else {
            T::zero()
        };
        (error > T::zero() || g.timing > 0.0).then_some((error, g.timing, tau))
    }

    /// Follows the low-pass's time constant at a gravity update `elapsed` s after the
    /// previous one ([`GravityConfig::adapt_tau`](super::GravityConfig::adapt_tau)).
    fn adapt_lowpass_tau(&mut self, gc: &super::GravityConfig<T>, elapsed: f64) {
        let (true, Some((e, _, tau))) = (gc.adapt_tau, self.rate_shares()) else {
            return;
        };
        // The rate error is the gyro's: with TRIAID propagation the low-pass is turned by the
        // frames, whose errors are not proportional to the rate.
        if !(e > T::zero()) || self.config.propagation != Propagation::Gyro {
            return;
        }
        let gs = &mut self.state.gravity;
        let now = gs.tau_in_use(tau);
        let white = gc.noise_std * gc.noise_std * gs.accel_lp_var;
        let share = gs.residual_acceleration_variance(gc).max(white);
        let rate = T::lit(2.0) * e * e * gs.rate2_lp;
        let best = if rate > T::zero() {
            (share * T::lit(now) / rate).cbrt().to_f64()
        } else {
            tau
        };
        let best = if best.is_finite() {
            best.clamp(gc.period.min(tau), tau)
        } else {
            tau
        };
        gs.tau_now = Some(now + (best - now) * elapsed / (tau + elapsed));
    }

    /// Follows the squared rate of a step of `dt` s whose body rotation is `step` (its chord
    /// over `dt`: the rate to within `(w dt)² / 24`), over the low-pass's time constant; only
    /// where it is used ([`Self::rate_shares`]).
    fn follow_rate(&mut self, dt: f64, step: &UnitQuaternion<T>) {
        if let (Some((_, _, tau)), true) = (self.rate_shares(), dt > 0.0) {
            let rate2 = chord2(step) / T::lit(dt * dt);
            let gs = &mut self.state.gravity;
            gs.rate2_lp += (rate2 - gs.rate2_lp) * lowpass_alpha::<T>(dt, tau);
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
        let outcome =
            self.observe_gravity(accel, bias_sensitivity, None, noise_std, gate, T::one());
        self.inject();
        outcome
    }

    /// The accelerometer's part of a sample after a step `dt` (s) that rotated the body by
    /// `body_change` (the step's quaternion and its `end_from_start` matrix): the recent
    /// linear acceleration, the low-pass, and the gravity update when one is due. Returns
    /// whether a sustained external acceleration was detected (the TRIAD frames are then
    /// not fused either).
    pub(super) fn update_gravity(
        &mut self,
        sample: &ImuSample<T>,
        dt: f64,
        body_change: &(UnitQuaternion<T>, Matrix3<T>),
    ) -> bool {
        self.track_linear_acceleration(sample, dt);
        self.follow_rate(dt, &body_change.0);
        let lp_white_factor = self.lowpass_accel(sample, dt, (&body_change.0, &body_change.1));
        let Some(gc) = self.config.gravity else {
            return false;
        };
        let dip_check = dip_check_on(&gc);
        if dip_check {
            if let Some(f) = self.state.gravity.field_lp.as_mut() {
                f.value = body_change.1 * f.value;
            }
        }
        let gs = &self.state.gravity;
        let ext = match (&gc.external_acceleration, gc.tau, gs.accel_lp) {
            (Some(ec), Some(_), Some(lp)) => {
                self.external_acceleration(ec, &lp, gc.noise_std, sample.t, dt, &body_change.1)
            }
            _ => None,
        };
        let gs = &mut self.state.gravity;
        let g = gs.magnitude;
        let norm_ok = gc
            .norm_gate
            .is_none_or(|gate| ((sample.accel.norm() - g) / g).abs() <= gate);
        let observed = match gc.tau {
            Some(_) => gs.accel_lp,
            None => norm_ok.then_some(sample.accel),
        };
        // The low-passed vector is fused every `period`, standing for the samples since
        // the previous update; the raw one at every sample.
        let (waited, time) = &mut gs.wait;
        *waited += 1;
        *time += dt;
        let due = gc.tau.is_none() || period_elapsed(*time, dt, gc.period);
        let samples = T::lit(f64::from(*waited));
        let elapsed = *time;
        if due {
            gs.wait = (0, 0.0);
            let followed = gc.report_acceleration || gc.adapt_tau || gc.acceleration_weighted_bias;
            if let (true, Some(tau), Some(v)) = (followed, gc.tau, observed) {
                gs.norm_deviation.follow(&v, g, elapsed, tau);
            }
            self.adapt_lowpass_tau(&gc, elapsed);
        }
        self.status.gravity = if due {
            Some(match observed {
                Some(_) if ext.is_some() => FusionOutcome::Rejected {
                    reason: RejectReason::ExternalAcceleration,
                    test_ratio: ext,
                },
                Some(v) => {
                    let gs = &self.state.gravity;
                    let mut sd = gc.noise_std + gc.acceleration_gain * gs.lin_acc2.sqrt() / g;
                    if gc.tau.is_some() {
                        sd *= (lp_white_factor / samples).sqrt();
                    }
                    let (d, e) = if gc.tau.is_some() {
                        (gs.accel_lp_bias, self.state.scale.accel_lp)
                    } else {
                        (Matrix3::zeros(), Matrix3::zeros())
                    };
                    let e = self.coef.active.scale().then_some(e);
                    let before = self.state.pending;
                    let bias_gain = self.acceleration_bias_gain(&gc, sd * sd);
                    let outcome = self.observe_gravity(&v, &d, e.as_ref(), sd, gc.gate, bias_gain);
                    let onset = dip_check && sample.t >= self.state.gravity.onset_after;
                    if let (true, Some(x)) = (onset, self.state.x) {
                        let correction = self.state.pending - before;
                        let gs = &mut self.state.gravity;
                        let (att, bias) = gs.decayed_onset(sample.t, onset_tau(&gc));
                        gs.onset = att + x.nav_from_body * ATT.of(&correction);
                        gs.onset_bias = bias + BIAS.of(&correction);
                        gs.onset_t = sample.t;
                    }
                    if dip_check && matches!(outcome, FusionOutcome::Fused { .. }) {
                        self.follow_dip_residual(&v, elapsed, onset_tau(&gc));
                    }
                    outcome
                }
                None => FusionOutcome::Rejected {
                    reason: RejectReason::AccelerationNorm,
                    test_ratio: None,
                },
            })
        } else {
            None
        };
        ext.is_some()
    }

    /// The recent linear acceleration: measured minus predicted specific force, squared
    /// norm low-passed, (m/s²)². Only tracked when it is used.
    fn track_linear_acceleration(&mut self, sample: &ImuSample<T>, dt: f64) {
        if let Some(tau) = self
            .config
            .gravity
            .as_ref()
            .and_then(|g| (g.acceleration_gain > T::zero()).then_some(g.acceleration_tau))
        {
            let lin = sample.accel - self.state.predicted_up() * self.state.gravity.magnitude;
            let gs = &mut self.state.gravity;
            gs.lin_acc2 += (lin.norm_squared() - gs.lin_acc2) * lowpass_alpha::<T>(dt, tau);
        }
    }

    /// The accelerometer low-passed in the gyro-rotated body frame, kept whatever is fused
    /// (the gravity observation and the TRIAID external-acceleration test use it), after a
    /// step `dt` (s) whose body rotation is `end_from_start`. Returns the white-equivalent
    /// variance factor of the noise left in it (see the module documentation of the ESKF).
    fn lowpass_accel(
        &mut self,
        sample: &ImuSample<T>,
        dt: f64,
        (step, end_from_start): (&UnitQuaternion<T>, &Matrix3<T>),
    ) -> T {
        let configured = self.config.gravity.as_ref().and_then(|g| g.tau);
        let tau = self
            .state
            .gravity
            .tau_in_use(configured.unwrap_or(ACCEL_LOWPASS_TAU));
        let norm_gate = self.config.gravity.as_ref().and_then(|gc| gc.norm_gate);
        let propagation = self.config.propagation;
        // The timing share's sensitivity, where it is reported (with gyro propagation).
        let follow_timing = propagation == Propagation::Gyro
            && dt > 0.0
            && self
                .rate_shares()
                .is_some_and(|(_, timing, _)| timing > 0.0);
        let scale = self.coef.active.scale().then_some(&mut self.state.scale);
        let gs = &mut self.state.gravity;
        let g = gs.magnitude;
        let norm_ok = norm_gate.is_none_or(|gate| ((sample.accel.norm() - g) / g).abs() <= gate);
        let prev = gs.accel_lp.unwrap_or(sample.accel);
        let rotated = end_from_start * prev;
        let alpha = lowpass_alpha::<T>(dt, tau);
        let k_nom = T::one() - alpha;
        // Restarted after a gyro fault, the low-pass is the mean of its samples (the new one
        // weighs 1 / n) until its time constant holds as many: the exponential would keep
        // the restart sample's error (the linear acceleration of the fault's end, in fast
        // motion 2-3 g) with weight exp(-t / tau), against an attitude the bridge brought
        // that knows nothing of it. Its noise variance (`accel_lp_var`, which weighs the
        // updates) stays the exponential's: the young mean's error is the motion's
        // acceleration, not white noise that 1 / n would describe (fusing the mean with
        // that variance followed it into a wrong bias and a lock-out, started in motion).
        // At the filter's start the low-pass is the exponential from the first sample, the
        // one the initial attitude came from (see `GravityState::started`).
        let keep = if norm_ok {
            T::one() - gs.accel_lp_start.gain(alpha)
        } else {
            T::one()
        };
        // The past samples were rotated with the bias estimate: with the true bias b + db
        // each step rotates by -db dt more, so d lp / d db follows
        // D <- keep (dAᵀ D - dt [dAᵀ lp_prev]x).
        // With the scale states, the step's bias column is `-diag(cb)` rather than `-I dt`,
        // and its scale column `-diag(cs)` moves each step by `-cs ⊙ ds` likewise:
        // E <- keep (dAᵀ E - [dAᵀ lp_prev]x diag(cs)).
        if let Some(sc) = scale {
            sc.follow_lowpass(&mut gs.accel_lp_bias, end_from_start, &rotated, keep);
        } else if propagation == Propagation::Gyro {
            gs.accel_lp_bias =
                (end_from_start * gs.accel_lp_bias - so3::skew(&rotated) * T::lit(dt)) * keep;
        }
        if follow_timing {
            gs.follow_timing(end_from_start, &sample.accel, step, dt, keep);
        }
        gs.accel_lp = Some(rotated * keep + sample.accel * (T::one() - keep));
        let k = if norm_ok { k_nom } else { T::one() };
        gs.accel_lp_var = gs.accel_lp_var * k * k + (T::one() - k) * (T::one() - k);
        gs.accel_lp_var * (T::one() + k_nom) / (T::one() - k_nom)
    }

    /// Follows the fresh magnetometer value of `sample` into the low-passed field of the dip
    /// check, when the disturbance test `accepted` it.
    pub(super) fn follow_field(&mut self, sample: &ImuSample<T>, accepted: bool) {
        let on = self.config.gravity.as_ref().is_some_and(dip_check_on);
        let (true, true, Some(m)) = (on, accepted, sample.mag) else {
            return;
        };
        let gs = &mut self.state.gravity;
        gs.field_lp = Some(match gs.field_lp {
            Some(f) => {
                // The gain of the last step is kept: values come at a steady rate.
                let dt = sample.t - f.last_t;
                let a = if dt == f.gain.0 {
                    f.gain.1
                } else {
                    lowpass_alpha::<T>(dt, FIELD_SPREAD_SMOOTHING_TAU)
                };
                let k = T::one() - a;
                FieldLowpass {
                    value: f.value + (m - f.value) * a,
                    var: f.var * k * k + a * a,
                    last_t: sample.t,
                    gain: (dt, a),
                    ..f
                }
            }
            None => FieldLowpass {
                value: m,
                var: T::one(),
                last_t: sample.t,
                gain: (f64::NAN, T::zero()),
                residual2: T::zero(),
            },
        });
    }

    /// The dip the low-passed field has where the low-passed accelerometer `lp` (body frame)
    /// is up, less the reference dip, rad: attitude-free (the angle between the two vectors),
    /// so a drifted prediction leaves it as it is; `None` without a field.
    fn lowpassed_dip_deviation(&self, lp: &Vector3<T>) -> Option<T> {
        let reference = self.state.heading.gate.reference?;
        let field = self.state.gravity.field_lp?;
        if !(lp.norm() > T::zero() && field.value.norm() > T::zero()) {
            return None;
        }
        Some(crate::common::dip_angle(lp, &field.value) - reference.dip)
    }

    /// Follows, at a gravity update that was fused after `elapsed` s, how far the low-passed
    /// field's dip strays from the reference where the low-passed accelerometer is up (the
    /// field's direction where the sensor has just been, and what the low-pass holds of the
    /// motion's acceleration): its mean square, low-passed over the persistence time.
    fn follow_dip_residual(&mut self, lp: &Vector3<T>, elapsed: f64, tau: f64) {
        let Some(d) = self.lowpassed_dip_deviation(lp) else {
            return;
        };
        let a = lowpass_alpha::<T>(elapsed, tau);
        if let Some(f) = self.state.gravity.field_lp.as_mut() {
            f.residual2 += (d * d - f.residual2) * a;
        }
    }

    /// Raises the attitude covariance so that the tilt variance off `up` (body frame), now
    /// `tilt_var`, is at least `angle²` (rad²), half on each tilt axis.
    fn raise_tilt_variance(&mut self, angle: T, tilt_var: T, up: &Vector3<T>) {
        if angle * angle > tilt_var {
            let c = (angle * angle - tilt_var) * T::lit(0.5);
            let tilt = (Matrix3::identity() - up * up.transpose()) * c;
            let mut pa = block_mut(&mut self.state.p, ATT, ATT);
            pa += tilt;
        }
    }

    /// Ends a rejection at time `t` (s) that the dip check found to be a drift of the
    /// prediction by `angle` (rad) off `up` (body frame), whose tilt variance is `tilt_var`
    /// (rad²): the tilt variance is raised to the squared angle, and the bias variance about
    /// the tilt axes to the rate that drifts by the angle in one persistence time `tau` (s;
    /// the disagreement grew past the gate within about that), so that the gravity updates
    /// correct the tilt at once and learn the bias. The corrections of the next persistence
    /// time are the drift's, not an acceleration's onset.
    fn take_drift(&mut self, t: f64, tau: f64, angle: T, tilt_var: T, up: &Vector3<T>) {
        let gs = &mut self.state.gravity;
        gs.rejected_since = None;
        gs.rejected_rotation = T::zero();
        gs.undecided = None;
        gs.take_onset(t, tau);
        gs.onset_after = t + tau;
        self.raise_tilt_variance(angle, tilt_var, up);
        let rate = angle / T::lit(tau);
        let across = Matrix3::identity() - up * up.transpose();
        let mut pb = block_mut(&mut self.state.p, BIAS, BIAS);
        pb += across * (rate * rate * T::lit(0.5));
    }

    /// Which the magnetometer's dip favours where the low-passed accelerometer `lp` (body
    /// frame) disagrees with the prediction, after the gravity updates moved the attitude by
    /// `onset` (nav frame, rad) in the time before: `Some(true)` a sustained acceleration
    /// (the attitude before those corrections puts the field at its reference dip), `Some(false)`
    /// a drifted attitude (the attitude that puts `lp` up does), `None` when their
    /// log-likelihood ratio is within that of a 3 sigma deviation (the disagreement about the
    /// horizontal field's direction, which leaves the dip as it is), or without a field.
    fn dip_favours(&self, onset: &Vector3<T>, lp: &Vector3<T>) -> Option<bool> {
        let x = self.state.x?;
        let reference = self.state.heading.gate.reference?;
        let field = self.state.gravity.field_lp?;
        let h = x.nav_from_body * field.value;
        let e_acc =
            crate::common::dip_angle(&Vector3::z(), &(so3::exp(&-onset) * h)) - reference.dip;
        let e_drift = self.lowpassed_dip_deviation(lp)?;
        // The dip's variance under each: the field's direction spread, how far the dip where
        // the low-passed vector is up strayed from the reference while gravity was fused,
        // the noise left in the low-passed field and the uncertainty of a carried field
        // subtracted from it (relative per axis, so an angle), plus the uncertainty of the
        // attitude the hypothesis names about one tilt axis: the prediction's tilt (the
        // attitude before the corrections), or the low-passed vector's direction through its
        // sensitivity to the bias error (its past samples were rotated with the bias
        // estimate: after a bias change it is off by as much).
        let up = self.state.predicted_up();
        let noise = self
            .config
            .heading
            .as_ref()
            .map_or(T::zero(), |h| h.mag_noise_relative);
        let field_var = self.state.heading.spread.variance()
            + field.residual2
            + noise * noise * field.var
            + self.state.carried_var;
        let half = T::lit(0.5);
        let var_acc = field_var + self.state.tilt_variance(&up) * half;
        let d = self.state.gravity.accel_lp_bias;
        let pb = block(&self.state.p, BIAS, BIAS);
        let var_drift = field_var + (d * pb * d.transpose()).trace() * half / lp.norm_squared();
        if !(var_acc > T::zero() && var_drift > T::zero()) {
            return None;
        }
        // Log-likelihood ratio of the two (Gaussian), decided beyond that of a 3 sigma
        // deviation against none.
        let ratio = e_drift * e_drift / var_drift - e_acc * e_acc / var_acc;
        let gate = T::lit(9.0);
        if ratio > gate {
            Some(true)
        } else if ratio < -gate {
            Some(false)
        } else {
            None
        }
    }

    /// [`Self::correct_gravity`] without the injection; `scale_sensitivity`, `d accel / d ds`
    /// (m/s²), with the scale states; the gain's bias rows scaled by `bias_gain`.
    fn observe_gravity(
        &mut self,
        accel: &Vector3<T>,
        bias_sensitivity: &Matrix3<T>,
        scale_sensitivity: Option<&Matrix3<T>>,
        noise_std: T,
        gate: Option<T>,
        bias_gain: T,
    ) -> FusionOutcome<T> {
        if self.state.x.is_none() {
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
        let up = self.state.predicted_up();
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
            scale: scale_sensitivity.map(|e| basis * e * (-T::one() / n)),
        };
        let r = Matrix2::from_diagonal_element(noise_std * noise_std);
        // The tilt only (`GravityConfig::tilt_only`), except while a fault's bridged error
        // lies in all three axes.
        let tilt_only =
            self.config.gravity.as_ref().is_some_and(|g| g.tilt_only) && !self.bridged_error();
        let projection = if tilt_only {
            Projection::Tilt
        } else {
            Projection::Optimal
        };
        self.fuse(&y, &h, &r, gate, projection, bias_gain)
    }

    /// Whether the attitude still recovers from a gyro fault (see
    /// [`Self::gravity_after_gyro_fault`]): the heading's recovery is on, or the gravity's. Its
    /// errors are then the bridge's, which the tests over the gyro's healthy samples (the
    /// drift test, the carried field's first subtraction) leave alone.
    pub(super) fn recovering_from_gyro_fault(&self) -> bool {
        self.state.heading.recover_until.is_some() || self.state.gravity.recovering
    }

    /// The gravity observation around a gyro fault of all axes (frozen or missing), `faulted`
    /// whether this sample is one, at time `t`. While no axis can be used the low-pass
    /// restarts at every sample (its past samples were rotated by increments that did not
    /// come from a working gyro). At the hand-back the sustained external-acceleration test
    /// is suspended for [`RECOVERY_TIME_CONSTANTS`] time constants of the low-pass, and after
    /// that until the angle is back inside its gate: the test protects a gyro-propagated prediction against an
    /// accelerometer that disagrees with it for seconds, but here the prediction comes from
    /// the bridge (TRIAD frames that carried the linear acceleration of their samples, or a
    /// held rate), and the disagreement of the young low-pass with it is the bridge's error
    /// as much as acceleration. Tested, the bridge's tilt error was taken for a sustained
    /// acceleration and kept for up to [`ExternalAccelerationConfig::max_rejection`].
    ///
    /// A held rate (`GyroMonitor::holding`) propagates like a gyro, so the low-pass is not
    /// restarted under it, but its hand-back is recovered from the same way: a held rate
    /// misses the motion's change over the fault, and its covariance (the error measured
    /// before) does not foresee it (BROAD `freeze:10:1` 31.50 -> 29.49 deg, `drop:10:1`
    /// 31.07 -> 29.28, `freeze:20:2` 22.86 -> 20.45, `freeze:30:3` 22.66 -> 20.50;
    /// unfaulted unchanged). Unless the fault began while the test was rejecting a sustained
    /// acceleration: then the disagreement after it is that acceleration still (the
    /// simulated flight frozen for 2 s in its coordinated turn, `freeze:60:2`, went 1.53 ->
    /// 5.18 deg without this exception, its tilt pulled 13 deg towards the turn's specific
    /// force). During a fault of all axes, and as long as the gravity recovers after it,
    /// the heading recovers too (see `Eskf::recover_heading`).
    ///
    /// A clipped gyro (some axes saturated) is handed back the same way, but its low-pass is
    /// not restarted: the unclipped axes still rotate it, and the clipped ones by the range,
    /// so the past samples keep most of their information, while the prediction carries the
    /// rotation lost to clipping (BROAD `saturate:500` 9.30 -> 9.01 deg, `saturate:250`
    /// 26.12 -> 24.73, `saturate:1000` unchanged).
    pub(super) fn gravity_after_gyro_fault(
        &mut self,
        sample: &ImuSample<T>,
        health: GyroHealth,
        holding: bool,
    ) {
        let tau = self.config.gravity.as_ref().and_then(|g| g.tau);
        let recover_until = sample.t + RECOVERY_TIME_CONSTANTS * tau.unwrap_or(0.0);
        if health.is_all_axes() {
            let starting = self.state.heading.recover_until != Some(f64::INFINITY);
            if !holding {
                self.restart_gravity_lowpass(sample);
                self.state.gravity.gyro_was_faulted = true;
            } else if starting {
                let gs = &mut self.state.gravity;
                gs.gyro_was_faulted = gs.rejected_since.is_none();
            }
            self.state.heading.recover_until = Some(f64::INFINITY);
            return;
        }
        if let Some(until) = self.state.heading.recover_until.as_mut() {
            if !health.is_faulted() && *until == f64::INFINITY {
                *until = recover_until;
            }
        }
        if health.is_faulted() {
            self.state.gravity.gyro_was_faulted = true;
        } else if self.state.gravity.gyro_was_faulted {
            let gs = &mut self.state.gravity;
            gs.gyro_was_faulted = false;
            gs.recovering = true;
            gs.recover_until = recover_until;
            gs.rejected_since = None;
            gs.rejected_rotation = T::zero();
            gs.residual_lp = Vector3::zeros();
        }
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
        dt: f64,
        end_from_start: &Matrix3<T>,
    ) -> Option<T> {
        self.state.x?;
        let n = lp.norm();
        if !(n > T::zero()) {
            return None;
        }
        let up = self.state.predicted_up();
        let angle = if let Some(tau) = ec.persistence_tau {
            // The residual rotates with the body like the low-pass; its length is the chord
            // between the two unit vectors, 2 sin(angle / 2).
            let gs = &mut self.state.gravity;
            let prev = end_from_start * gs.residual_lp;
            gs.residual_lp = prev + (lp / n - up - prev) * lowpass_alpha::<T>(dt, tau);
            let half_chord = (gs.residual_lp.norm() * T::lit(0.5)).min(T::one());
            half_chord.asin() * T::lit(2.0)
        } else {
            let cos = (up.dot(lp) / n).clamp(-T::one(), T::one());
            cos.acos()
        };
        // Expected squared angle: the prediction's tilt variance (the attitude covariance off
        // the up axis, trace minus the up-up part) plus the sensor noise left in the low-pass
        // (two axes).
        let tilt_var = self.state.tilt_variance(&up);
        let gs = &mut self.state.gravity;
        let var = tilt_var + T::lit(2.0) * noise_std * noise_std * gs.accel_lp_var;
        // Unmodelled gyro errors accumulated since the observation was last fused.
        let drift = match gs.rejected_since {
            Some(since) => {
                ec.gyro_scale_error * gs.rejected_rotation + ec.bias_instability * T::lit(t - since)
            }
            None => T::zero(),
        };
        let base = ec.floor + ec.sigmas * var.max(T::zero()).sqrt();
        let gate = base + drift;
        // Confirmation by the norm: a sustained linear acceleration that tilts the filtered
        // vector also changes its length, a drifted attitude does not.
        let g = gs.magnitude;
        let norm_off = ec
            .norm_tolerance
            .is_none_or(|tol| !(((n - g) / g).abs() <= tol));
        let accelerated = !(angle <= gate) && norm_off;
        let ratio = if gate > T::zero() {
            angle / gate
        } else {
            T::zero()
        };
        if gs.recovering {
            if !accelerated && t >= gs.recover_until {
                gs.recovering = false;
            } else {
                // While recovering, the prediction is known to carry an error of the size of
                // the disagreement (the bridge's, a timed-out rejection's): the tilt
                // variance is raised to the squared angle, half on each tilt axis, so that
                // the gravity updates correct it at the speed the disagreement calls for
                // (its covariance said 0.02-0.3 deg for tens of degrees after BROAD's
                // faults). BROAD: `saturate:500` 9.01 -> 8.51 deg, `saturate:250` 24.73 ->
                // 23.91, `drop:10:1` 31.68 -> 31.01, `freeze:20:2` 23.50 -> 22.85,
                // `drop:20:2` 24.33 -> 23.69, `freeze:7:0.5` 32.62 -> 32.17; but `freeze:30:3`
                // 20.47 -> 22.66, one trial (32, a magnet attached) 26 -> 70; raised only
                // after the suspension, it changed little either way; unfaulted 1.978 -> 1.976.
                self.raise_tilt_variance(angle, tilt_var, &up);
            }
            return None;
        }
        if !accelerated {
            // Inside the gate. After a rejection the allowance for unmodelled gyro errors is
            // kept until the angle is back inside the gate without it (the fused updates take
            // it there): were it dropped at the first accepted sample, the gate would shrink
            // at once and reject again, and the observation would be fused in a limit cycle
            // of single samples.
            if angle <= base || !norm_off {
                gs.rejected_since = None;
                gs.rejected_rotation = T::zero();
            }
            return None;
        }
        let recent_tau = self
            .config
            .gravity
            .as_ref()
            .map_or(ACCEL_LOWPASS_TAU, onset_tau);
        if gs.rejected_since.is_none() {
            gs.rejected_since = Some(t);
            gs.rejected_rotation = T::zero();
            gs.undecided = Some(gs.take_onset(t, recent_tau));
        }
        // Acceleration or drift, by the magnetometer's dip, while rejecting (see
        // `ExternalAccelerationConfig::dip_check`). At rest a drift is left to the zero-rate
        // updates, which measure the bias itself: fused at once there, the tilt error the
        // old bias left pulls the bias being relearnt through their correlation (a 0.5 deg/s
        // step at rest: 0.013 deg/s off after 10 s against a std of 0.002).
        if ec.dip_check && !self.status.gyro_health.is_faulted() {
            let onset = self
                .state
                .gravity
                .undecided
                .map_or_else(Vector3::zeros, |u| u.0);
            match self.dip_favours(&onset, lp) {
                Some(false) if !self.status.at_rest => {
                    self.take_drift(t, recent_tau, angle, tilt_var, &up);
                    return None;
                }
                Some(true) => {
                    // The corrections followed the acceleration: taken back (as part of
                    // this sample's correction).
                    if let (Some((onset, bias)), Some(x)) =
                        (self.state.gravity.undecided.take(), self.state.x)
                    {
                        let p = &mut self.state.pending;
                        let mut att = p.fixed_rows_mut::<3>(ATT.start);
                        att -= x.nav_from_body.inverse_transform_vector(&onset);
                        let mut b = p.fixed_rows_mut::<3>(BIAS.start);
                        b -= bias;
                    }
                }
                _ => {}
            }
        }
        let gs = &mut self.state.gravity;
        let since = gs.rejected_since.unwrap_or(t);
        if t - since > ec.max_rejection {
            gs.rejected_since = None;
            gs.rejected_rotation = T::zero();
            gs.recovering = true;
            return None;
        }
        Some(ratio)
    }
}
