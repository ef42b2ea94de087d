//! The error-state Kalman filter.
//!
//! # State
//! - Nominal: `nav_from_body` (unit quaternion), gyro bias `b` (rad/s, body), the gyro
//!   scale-factor error `s` (unitless, per axis; only with [`EskfConfig::gyro_scale`]), and
//!   the anchor `nav_from_triad` (the orientation of the TRIAD reference frame in the nav
//!   frame, see below).
//! - Error (10, with named slices [`ATT`], [`BIAS`], [`ANCHOR`], [`FRAME`] or [`SCALE`]):
//!   body-frame attitude error `q_true = q * Exp(dtheta)`, bias error `b_true = b + db`,
//!   the anchor's heading error `C_true = Exp(dc z) C` (one component, rad, about the nav
//!   vertical `z`: the anchor is initialised from a frame whose tilt is the attitude's own, so
//!   only its heading is uncertain, and it is only ever corrected and randomly walked about
//!   the vertical, so its tilt error stays exactly zero and is not carried), and either the
//!   error of the last TRIAD frame used for propagation (only with TRIAID propagation) or the
//!   scale error `s_true = s + ds` (only with gyro propagation and the scale states, see
//!   [`GyroScaleConfig`]): the two share the last three components.
//!
//! # Updates
//! The observations of one sample (zero rate, gravity, TRIAD frame, heading) are fused one
//! after the other at the same linearisation point: each innovation is taken against the
//! nominal state corrected by the error estimate so far (`y - H dx`), and the accumulated
//! error estimate is injected once, with one reset Jacobian, at the end of the sample. (This
//! is the batch update of the stacked observations; injecting after each of them moves the
//! linearisation point by about 1e-4 rad per sample, a second-order difference.) The public
//! `correct_*` methods inject at once. Slow or averaged quantities are fused every
//! [`UPDATE_PERIOD`](crate::presets::UPDATE_PERIOD)
//! rather than every sample, each update weighted as the samples it stands for: the
//! low-passed gravity ([`GravityConfig::period`]), the mean rate at rest
//! ([`RestConfig::period`]), and the heading innovations of the magnetometer and of
//! heading-only TRIAD frames, gathered by their information ([`HeadingConfig::period`]; the
//! heading error is carried unchanged by the propagation).
//!
//! # Increment sources
//! The filter propagates with the increments of one [`IncrementSource`], `S`: by default the
//! built-in one that [`EskfConfig::propagation`] selects ([`ConfiguredSource`]: the gyro or
//! TRIAID; every named variant), or any other through [`Eskf::with_source`]. Each increment
//! says what it is, and that decides how it propagates: white noise
//! ([`AngularIncrement::endpoints`](triaid_measurement::AngularIncrement::endpoints) `None`;
//! the bias estimate is subtracted when it [carries the gyro's
//! bias](triaid_measurement::AngularIncrement::carries_gyro_bias)) with gyro propagation, the
//! frames' shared noise with TRIAID propagation. An increment that does not match the
//! configured propagation is refused ([`FilterError::IncompatibleIncrement`]), not guessed at.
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
//!   whose direction changes for good. With [`FrameComponents::Heading`] (for a filter that
//!   also fuses the accelerometer as gravity) only the innovation's component about the
//!   predicted vertical is fused, with its marginal variance; with [`FrameComponents::None`]
//!   (the `eskf` variant) no frame is fused and `C` is not in the state: the frames bridge a
//!   faulted gyro (`gyro_fault.rs`) and tell rest from a slow rotation (`zero_rate.rs`).
//! - **TRIAID as the propagation (no gyro).** The last frame's error is kept in the state
//!   ([`FRAME`]): with `dA` the measured increment,
//!   `dtheta_n = dA (dtheta_{n-1} - delta_{n-1}) + delta_n`, `delta_{n-1}` the [`FRAME`]
//!   slice, and the new frame error `delta_n` enters both slices.
//!   [`TriaidCorrelation::Independent`] instead adds the increment's eq. 14 covariance as
//!   white process noise (overconfident; for comparison only).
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
//! (the low-pass starts at the first sample). Restarted after a gyro fault (see
//! `Eskf::restart_gravity_lowpass`), the low-pass is the plain mean of its samples until its
//! time constant holds as many, while `v` is tracked with `k` as above (not `1 / n`: the young
//! mean's error is the motion's acceleration, not white noise). An exponential restart kept
//! the one sample it restarted from, with whatever linear acceleration it carried, at weight
//! `exp(-t / tau)` (BROAD `freeze:10:1` 20.00 -> 15.99 deg, `drop:10:1` 19.83 -> 15.73;
//! unfaulted unchanged). Once the low-pass has filled (a few `tau`) the factor is 1 and the
//! update weighs like one raw sample; right after the start it is about `2 tau / dt`: the
//! first sample's noise stays in the filtered vector for `tau`, and fusing it hundreds of times at the raw variance made the filter overconfident (a mean NEES
//! of 7 instead of 3 after 30 s on the consistency test, 19 without TRIAID, and a bias NEES
//! of 38; with the factor 2.6 and 2.7, bias 2.7).
//!
//! Sustained accelerations (an aircraft's take-off roll, a coordinated turn) outlast the
//! low-pass; a detector ([`ExternalAccelerationConfig`], on by default) passes the difference
//! between the filtered direction and the gyro-propagated prediction through a second
//! low-pass and stops the update while it stays beyond its gate.
//! Zero-rate updates at rest are not fused when the low-passed rate shows a rotation beyond
//! the bias uncertainty ([`RestConfig::rate_floor`]), so that a slow roll into a turn is not
//! learnt as bias.
//!
//! # Magnetometer
//! Heading only: the innovation is the angle, about the nav vertical, between the measured field
//! rotated into the nav frame and magnetic north; the gain is projected so that the correction
//! rotates the estimate only about the vertical and leaves the bias alone, so a disturbance can
//! never tilt it (the Joseph form keeps the covariance right for the projected gain). The same
//! projection applies to the heading component of TRIAD frame innovations. Fresh values only.
//! A disturbance is detected from the field norm and dip against a reference learned while
//! undisturbed and re-learned when a new field stays stable (see [`MagDisturbanceConfig`]).
//! The field is measured in units of the norm of the first value the filter uses (every
//! value is scaled by it), so that the magnetometer noise figures are fractions of the field
//! norm ([`HeadingConfig::mag_noise_relative`]) and µT, gauss or raw counts give the same
//! estimate; the disturbance gates are relative already. Optionally (off by default,
//! [`EskfConfig::hard_iron`]), the magnetometer's hard iron is learned online and, once
//! converged, subtracted from every value first ([`HardIronConfig`], [`AttitudeFilter::hard_iron`]).
//! Each value is then cleared of a field carried with the body ([`CarriedFieldConfig`]) and,
//! last, turned forward over the magnetometer's delay behind the gyro
//! ([`EskfConfig::mag_delay`], BROAD's 9.6 ms by default): only the world's field turns
//! against the body, so the hard iron's and the carried field's estimates learn from the
//! values as they came.
//!
//! # Without a magnetometer
//! [`EskfConfig::magnetometer`] says whether the filter uses one ([`MagnetometerUse`]):
//! `Auto` (every variant that can do without: `eskf`, `eskf-gyro-vector`) starts by TRIAD
//! when a fresh value arrives within [`EskfConfig::mag_wait`] of the first sample (the
//! samples before it are refused, as before) and 6-axis otherwise; `Off` (`eskf-6d`) is
//! 6-axis from the first sample and never looks at the magnetometer; `Required`
//! (`eskf-gyro-triaid`, `eskf-triaid`, whose only heading or propagation is the TRIAD
//! frames) refuses samples until the first fresh value. A 6-axis start takes the tilt from
//! the accelerometer and the heading from [`EskfConfig::initial_heading`]; the heading is
//! unobservable, its variance (from [`EskfConfig::initial_heading_std`], a heading spread
//! over the circle) is kept apart from the covariance and only grows, every update's gain
//! is restricted to the tilt, and the gyro bias about the vertical is left to the zero-rate
//! updates and to the tilt it causes once the body turns (see `six_axis.rs`). With `Auto`, a
//! fresh value arriving later re-anchors the heading by a reset (the estimate turned about
//! the vertical onto the measured field), not by a linearised update across a large error.
//! [`AttitudeFilter::uses_magnetometer`] is false while 6-axis, so the filter is scored on
//! inclination.

mod bridge_choice;
mod carried_field;
mod config;
mod frame;
mod gravity;
mod gyro_drift;
mod gyro_fault;
mod gyro_scale;
mod hard_iron;
mod heading;
mod kernels;
mod propagate;
mod six_axis;
mod state;
mod update;
mod zero_rate;

use nalgebra::{Matrix3, Rotation3, SMatrix, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

pub use carried_field::{CarriedFieldConfig, CarriedFieldEstimate};
pub use config::{
    AccelerationSpectrum, EskfConfig, ExternalAccelerationConfig, FrameComponents, GravityConfig,
    HeadingConfig, MagnetometerUse, Propagation, TriaidCorrelation, TriaidFusionConfig,
};
pub use gyro_drift::{DriftTestConfig, MAX_SPAN as DRIFT_MAX_SPAN};
pub use gyro_fault::GyroFaultConfig;
pub use gyro_scale::GyroScaleConfig;
pub use hard_iron::{HardIronConfig, HardIronEstimate};
pub use heading::{FieldReference, MagDisturbanceConfig};
pub use propagate::ConfiguredSource;
pub use state::{block, Slice, ANCHOR, ATT, BIAS, FRAME, N, SCALE};
pub use zero_rate::RestConfig;

use crate::common::{check_sample, initial_triad, restart_after_gap};
use crate::{AttitudeFilter, FilterError, FusionOutcome, GyroHealth, RejectReason, StepStatus};
use heading::MagGate;
use state::{block_mut, rot, Coefficients, Cov, Nominal, State};

/// The error-state Kalman filter (see the module documentation for the model), propagated
/// by the increment source `S`: by default the built-in one its configuration selects
/// ([`ConfiguredSource`], [`Eskf::new`]); any [`IncrementSource`] with
/// [`Eskf::with_source`].
///
/// Its parts: the configuration as given (the parameters), the coefficients derived from it
/// once, the evolving state with the source (one reset, used by [`Eskf::with_source`],
/// [`Eskf::initialise`] and [`AttitudeFilter::reset`]), and the status of the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eskf<T: Real, S = ConfiguredSource<T>> {
    config: EskfConfig<T>,
    coef: Coefficients<T>,
    state: State<T, S>,
    status: StepStatus<T>,
}

/// Whether `time` (s) accumulated step by step has reached `period` (s) at a step `dt` (s):
/// half a step of slack, so that rounding in the sum of the steps does not cost a sample.
fn period_elapsed(time: f64, dt: f64, period: f64) -> bool {
    time + 0.5 * dt >= period
}

impl<T: Real> Eskf<T> {
    /// Creates the filter with the increment source its configuration selects
    /// ([`EskfConfig::propagation`]); fails on an invalid configuration.
    pub fn new(config: EskfConfig<T>) -> Result<Self, FilterError> {
        config.validate()?;
        Self::with_source(config, ConfiguredSource::new(&config)?)
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Creates the filter propagated by `source`, any [`IncrementSource`] (it is reset);
    /// fails on an invalid configuration. Its increments must match
    /// [`EskfConfig::propagation`] (see [`Self::predict`]); `config.gyro` still gives the
    /// longest step and, for zero-rate updates, the gyro's noise density.
    pub fn with_source(config: EskfConfig<T>, mut source: S) -> Result<Self, FilterError> {
        config.validate()?;
        source.reset();
        Ok(Self {
            config,
            coef: Coefficients::new(&config),
            state: State::new(source),
            status: StepStatus::default(),
        })
    }

    /// The increment source.
    pub fn source(&self) -> &S {
        &self.state.source
    }

    /// The configuration.
    pub fn config(&self) -> &EskfConfig<T> {
        &self.config
    }

    /// The full error-state covariance (slices [`ATT`], [`BIAS`], [`ANCHOR`], and [`FRAME`]
    /// with TRIAID propagation or [`SCALE`] with [`EskfConfig::gyro_scale`]; see [`block`]). While [`six_axis`](Self::six_axis), the heading variance is kept apart
    /// (it is in [`AttitudeFilter::attitude_covariance`]).
    pub fn covariance(&self) -> &SMatrix<T, N, N> {
        &self.state.p
    }

    /// The estimated gyro scale-factor error per axis, unitless (the gyro reads `(1 + s) ⊙
    /// omega + bias`, see [`GyroScaleConfig`]), once initialised and with
    /// [`EskfConfig::gyro_scale`]; its covariance is the [`SCALE`] block of
    /// [`Self::covariance`].
    pub fn gyro_scale(&self) -> Option<Vector3<T>> {
        self.config
            .gyro_scale
            .and(self.state.x.map(|_| self.state.scale.estimate))
    }

    /// The anchor `nav_from_triad` (orientation of the TRIAD reference frame), once
    /// initialised.
    pub fn nav_from_triad(&self) -> Option<Rotation3<T>> {
        self.state.x.map(|x| x.nav_from_triad)
    }

    /// The magnetic field reference (norm in magnetometer units, dip) learned so far, if
    /// any.
    pub fn field_reference(&self) -> Option<FieldReference<T>> {
        let scale = self.state.mag_scale.unwrap_or_else(T::one);
        self.state.heading.gate.reference.map(|r| FieldReference {
            norm: r.norm / scale,
            dip: r.dip,
        })
    }

    /// Initialises from one sample (TRIAD); any previous state is replaced.
    /// The magnetometer value, if any, is taken as the field's unit (see
    /// [`HeadingConfig::mag_noise_relative`]).
    pub fn initialise(&mut self, sample: &ImuSample<T>) -> Result<(), FilterError> {
        sample.check_all()?;
        let scale = sample.mag.map(|m| T::one() / m.norm());
        let sample = &Self::scaled(sample, scale);
        let triad_cfg = self.config.triaid.map_or(self.config.init, |c| c.triad);
        let init = initial_triad(sample, &triad_cfg, self.config.declination)?;
        let mut source = self.state.source.clone();
        source.reset();
        source.push(sample)?;
        let q = init.nav_from_body;
        let r = rot(&q);
        let c = r * init.frame.matrix;
        let mut p = Cov::zeros();
        // C = R M̃_0: the anchor's error is the frame's (already in the attitude's, `p0`) and
        // the reference heading's, `sc` about the nav vertical; in the body frame that turn is
        // about `up = Rᵀ z`.
        let sc2 = self.anchor_variance_in_state();
        let up: Vector3<T> = r.row(2).transpose();
        // The start's tilt: TRIAD's (white noise) and what a linear acceleration of this
        // sample adds (see `start_acceleration_variance`).
        let norm = sample.accel.norm();
        let moving = self
            .start_acceleration_variance(&sample.accel, triad_cfg.accel_noise.angular_std(norm));
        let p0 = init.covariance + (Matrix3::identity() - up * up.transpose()) * moving;
        block_mut(&mut p, ATT, ATT).copy_from(&(p0 + up * up.transpose() * sc2));
        if self.coef.active.anchor() {
            // Without TRIAID frames nothing observes the anchor: it is left out of the state
            // (its correlation with the attitude would change no estimate).
            block_mut(&mut p, ATT, ANCHOR).copy_from(&(up * sc2));
            block_mut(&mut p, ANCHOR, ATT).copy_from(&(up * sc2).transpose());
            block_mut(&mut p, ANCHOR, ANCHOR).fill(sc2);
        }
        let sb = self.config.initial_bias_std;
        block_mut(&mut p, BIAS, BIAS).copy_from(&Matrix3::from_diagonal_element(sb * sb));
        if let Some(g) = &self.config.gyro_scale {
            g.set_prior(&mut p);
        }
        if self.config.propagation == Propagation::Triaid {
            // The first frame's error is the start of the first increment.
            block_mut(&mut p, FRAME, FRAME).copy_from(&p0);
            block_mut(&mut p, ATT, FRAME).copy_from(&p0);
            block_mut(&mut p, FRAME, ATT).copy_from(&p0);
        }
        // (A prior beyond a state's bound, `initial_bias_std` of 1e9 rad/s say, starts there.)
        kernels::bound_variances(&mut p.data.0);
        let mag = sample.mag.expect("initial_triad checked the magnetometer");
        let gate = MagGate::seeded(&self.config.mag_disturbance, sample.t, &mag, &sample.accel);
        let mut state = State::new(source);
        state.x = Some(Nominal {
            nav_from_body: q,
            bias: Vector3::zeros(),
            nav_from_triad: Rotation3::from_matrix_unchecked(c),
        });
        state.p = p;
        state.gravity = gravity::GravityState::started(&sample.accel);
        state.heading.gate = gate;
        state.last_t = Some(sample.t);
        state.mag_scale = scale;
        self.state = state;
        Ok(())
    }

    /// The variance of the TRIAD reference heading (the anchor) carried in the state, rad²:
    /// [`EskfConfig::anchor_heading_std`] squared while the heading observation gives the
    /// absolute heading, 0 without it. Without a heading observation nothing observes the
    /// absolute heading: an uncertain anchor then lets every frame update turn the body and
    /// the anchor together by a share of its innovation, a direction no frame sees, and
    /// frames whose errors keep one sign for seconds take both away (BROAD, `eskf-gyro-triaid`:
    /// 35 deg in 20 s at rest on trial 01, 4.89 deg mean total; the simulated flight 5.12).
    /// With the anchor exact in the state the frames carry the reference's absolute heading
    /// (4.38; the flight 1.20), and its uncertainty, a constant offset of every frame,
    /// is added to the reported heading variance instead ([`Self::anchor_variance_apart`]).
    pub(super) fn anchor_variance_in_state(&self) -> T {
        if self.config.heading.is_some() {
            self.config.anchor_heading_std * self.config.anchor_heading_std
        } else {
            T::zero()
        }
    }

    /// The reference heading's variance kept out of the state (see
    /// [`Self::anchor_variance_in_state`]), rad²: what the reported heading variance adds for
    /// it after a TRIAD start (not while 6-axis, whose heading variance is its own).
    fn anchor_variance_apart(&self) -> T {
        if self.config.heading.is_none() && !self.state.six_axis {
            self.config.anchor_heading_std * self.config.anchor_heading_std
        } else {
            T::zero()
        }
    }

    /// `sample` with its magnetometer value multiplied by `scale` (when both are there).
    fn scaled(sample: &ImuSample<T>, scale: Option<T>) -> ImuSample<T> {
        match (sample.mag, scale) {
            (Some(m), Some(k)) => ImuSample {
                mag: Some(m * k),
                ..*sample
            },
            _ => *sample,
        }
    }

    /// The first sample of a run (see [`MagnetometerUse`]): a TRIAD start with a fresh
    /// magnetometer value, a 6-axis start without one (at once with
    /// [`MagnetometerUse::Off`], after [`EskfConfig::mag_wait`] with
    /// [`MagnetometerUse::Auto`]), otherwise the refusal of [`Self::initialise`].
    fn start(&mut self, sample: &ImuSample<T>) -> Result<(), FilterError> {
        match (self.config.magnetometer, sample.mag) {
            (MagnetometerUse::Off, _) => self.initialise_tilt(sample),
            (MagnetometerUse::Auto, None) => {
                sample.check_all()?;
                let since = *self.state.waiting_since.get_or_insert(sample.t);
                if sample.t - since >= self.config.mag_wait || !self.mag_wanted() {
                    self.initialise_tilt(sample)
                } else {
                    self.initialise(sample)
                }
            }
            _ => self.initialise(sample),
        }
    }

    /// One sample after the first, `dt` (s) after the previous one: the sequence of its
    /// operations. Everything that can fail (the TRIAD frame, the increment) happens before
    /// the state changes; the observations are fused at one linearisation point and injected
    /// once, at the end.
    fn step(&mut self, sample: &ImuSample<T>, dt: f64) -> Result<(), FilterError> {
        // Once the online hard-iron estimate is applied, every fresh value is corrected
        // first; the estimate itself learns from the uncorrected value (`raw_mag`).
        let raw_mag = sample.mag;
        let corrected;
        let sample = if self.hard_iron_applied() && sample.mag.is_some() {
            corrected = self.corrected_sample(sample);
            &corrected
        } else {
            sample
        };
        // Then the carried field, once it has shown that it turns with the body; it learns
        // from the value before its own correction (`carried_input`).
        let carried_input = sample.mag;
        let without_carried;
        self.state.carried_var = T::zero();
        let correction = self.carried_correction();
        if let (Some((d, false)), Some(m)) = (correction, sample.mag) {
            self.relearn_reference_at_first_subtraction(&m, &d);
        }
        let sample = match (correction, sample.mag) {
            (Some((d, rescue_only)), Some(m)) if !rescue_only || self.disturbed_as_is(&m) => {
                // The heading observation carries the subtracted field's uncertainty too.
                self.state.carried_var = self.state.carried.variance_per_axis();
                without_carried = Self::without_carried(sample, &d);
                &without_carried
            }
            _ => sample,
        };
        // Last, a late magnetometer's value turned forward to the row's time (`mag_delay`)
        // by the gyro's rate (so never where the gyro does not propagate): only what is left
        // is the world's field, which turns against the body; a hard iron and a carried
        // field ride with it and show no delay, and their estimates learn from the values as
        // they came.
        let timed;
        let k = self.coef.mag_turn;
        let sample = match (
            k != T::zero(),
            sample.mag,
            sample.gyro,
            self.state.x.as_ref(),
        ) {
            (true, Some(m), Some(w), Some(x)) => {
                let turn = (w - x.bias) * k;
                timed = ImuSample {
                    mag: Some(triaid_measurement::so3::exp(&turn).transform_vector(&m)),
                    ..*sample
                };
                &timed
            }
            _ => sample,
        };
        let (frame, frame_outcome) = self.build_frame(sample)?;
        // A missing gyro value, where it is bridged, is propagated as a frozen one: the source
        // takes the held rate (the monitor replaces it by the frames' at each frame).
        let held;
        let source_sample = match sample.gyro {
            None if self.bridges_missing_gyro() => {
                held = ImuSample {
                    gyro: Some(self.state.gyro.held_rate()),
                    ..*sample
                };
                &held
            }
            _ => sample,
        };
        let mut inc = self.next_increment(source_sample)?;
        // Nothing fails from here on: the status is written in place.
        self.status = StepStatus {
            t: sample.t,
            initialised: true,
            triaid: frame_outcome,
            ..StepStatus::default()
        };
        let gyro_propagation = self.config.propagation == Propagation::Gyro;
        let health = match (gyro_propagation, inc.as_mut()) {
            (true, Some(inc)) => self.monitor_gyro(sample, inc, frame.as_ref()),
            _ => GyroHealth::Healthy,
        };
        let body_change = self.propagate(inc);
        // The rotation since the last frame is only needed to bridge with frames, which a
        // 6-axis filter has none of.
        if gyro_propagation && self.config.gyro_fault.is_some() && self.bridges_with_frames() {
            self.state.gyro.advance(&body_change.0, frame.is_some());
        }
        if health.is_faulted() {
            let reason = match health {
                GyroHealth::Frozen => RejectReason::GyroFrozen,
                GyroHealth::Missing => RejectReason::GyroMissing,
                _ => RejectReason::GyroSaturated,
            };
            self.status.gyro = Some(FusionOutcome::Rejected {
                reason,
                test_ratio: None,
            });
            if self.state.gyro.bridged {
                self.status.triaid = Some(FusionOutcome::Fused {
                    innovation: Vector3::zeros(),
                    innovation_variance: Vector3::zeros(),
                    test_ratio: T::zero(),
                });
            }
        }
        if gyro_propagation && !health.is_faulted() {
            // No bias is learnt at rest from a suspect gyro.
            self.update_rest(sample, dt);
        }
        // The held rate propagates like a gyro (see `GyroMonitor::holding`): the low-pass and
        // the external-acceleration test go on as with a working gyro (its hand-back is
        // recovered from like that of any fault of all axes).
        let holding = self.state.gyro.holding();
        self.gravity_after_gyro_fault(sample, health, holding);
        let external_acceleration = self.update_gravity(sample, dt, &body_change);
        let mag_ok = self.test_mag(sample);
        // Whether the gyro propagated this sample unfaulted (the drift test and the
        // carried-field tracker follow only such samples).
        let healthy =
            gyro_propagation && !health.is_faulted() && !self.state.gyro.bridged && !holding;
        // The gyro drift test, before this sample's updates (which its detection informs).
        self.follow_drift(sample, dt, &body_change.0, healthy);
        self.follow_field(sample, mag_ok.is_ok());
        if gyro_propagation && !self.state.gyro.bridged && !holding {
            self.update_frame(sample, dt, frame.as_ref(), mag_ok, external_acceleration);
        }
        self.update_heading(sample, dt, mag_ok);
        self.inject();
        let suspect = self.state.gyro.repeating();
        self.track_carried_field(&body_change.0, dt, carried_input, healthy, suspect);
        self.learn_hard_iron(sample, raw_mag, mag_ok);
        if self.config.gyro_delay != 0.0 {
            // With the bias as this step leaves it.
            self.state.output_rate = match (gyro_propagation && !health.is_faulted(), sample.gyro) {
                (true, Some(w)) => self.state.x.map_or_else(Vector3::zeros, |x| w - x.bias),
                _ => Vector3::zeros(),
            };
        }
        self.state.last_t = Some(sample.t);
        Ok(())
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> AttitudeFilter<T> for Eskf<T, S> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        // Without the magnetometer, the filter never sees it (a bad value is still refused).
        let without_mag;
        let sample = match (self.config.magnetometer, sample.mag) {
            (MagnetometerUse::Off, Some(_)) => {
                sample.check_all()?;
                without_mag = ImuSample {
                    mag: None,
                    ..*sample
                };
                &without_mag
            }
            _ => sample,
        };
        // The data resume after a gap: the filter restarts from this sample, or, when it
        // cannot start from it, is left as it was, to restart at the next.
        let (last_t, max_dt) = (self.state.last_t, self.config.gyro.max_dt);
        if let Some(r) = restart_after_gap(self, |f| &mut f.state.gap, last_t, max_dt, sample) {
            r?;
            return Ok(&self.status);
        }
        let dt = check_sample(sample, self.state.last_t, self.config.gyro.max_dt)?;
        match (self.state.x.is_some(), dt) {
            (true, Some(dt)) if self.state.six_axis && sample.mag.is_some() => {
                // A 6-axis step, then the heading re-anchored on the value when it is used,
                // the value's norm the field's unit from then on.
                self.step(
                    &ImuSample {
                        mag: None,
                        ..*sample
                    },
                    dt,
                )?;
                if self.mag_wanted() {
                    let scale = sample.mag.map(|m| T::one() / m.norm());
                    if self.reanchor(&Self::scaled(sample, scale)) {
                        self.state.mag_scale = scale;
                    }
                }
            }
            (true, Some(dt)) => {
                // `step` fails only before it changes the state. The magnetometer value in
                // the field's unit (no copy of a sample without one).
                match (sample.mag, self.state.mag_scale) {
                    (Some(_), Some(k)) => self.step(&Self::scaled(sample, Some(k)), dt)?,
                    _ => self.step(sample, dt)?,
                }
            }
            _ => {
                self.start(sample)?;
                self.status = StepStatus {
                    t: sample.t,
                    initialised: true,
                    ..StepStatus::default()
                };
            }
        }
        Ok(&self.status)
    }

    /// The estimate, carried over the gyro's delay ([`EskfConfig::gyro_delay`]) when there is
    /// one.
    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        let q = self.state.x.as_ref()?.nav_from_body;
        let delay = self.config.gyro_delay;
        Some(if delay != 0.0 {
            q * triaid_measurement::so3::exp(&(self.state.output_rate * T::lit(delay)))
        } else {
            q
        })
    }

    /// The filter's attitude covariance plus what it does not estimate but knows to be there:
    /// the tilt of the accelerometer's residual bias ([`GravityConfig::residual_bias`]), that
    /// of the linear acceleration left in the low-passed specific force
    /// ([`GravityConfig::report_acceleration`]), that of the gyro's rate error and the
    /// accelerometer's timing in it ([`GravityConfig::rate_error`],
    /// [`GravityConfig::timing`]), the heading error these drag with them while the
    /// magnetometer holds the heading (a tilt about magnetic north turns the
    /// estimate about the field, see `tilt_heading_coupling`), and the heading error of the
    /// field's direction spread ([`HeadingConfig::report_field_spread`]).
    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.state.x.map(|_| {
            let mut p = block(&self.state.p, ATT, ATT).into_owned();
            let up = self.state.predicted_up();
            let vertical = up * up.transpose();
            // Each share taken from the samples at most that of an unknown angle
            // (`MAX_ATTITUDE_VARIANCE`): beyond it, a figure from a corrupt sample would only
            // carry rounding into the other axes.
            let max = T::lit(crate::presets::MAX_ATTITUDE_VARIANCE);
            if self.heading_apart() {
                // The heading variance kept apart (see `six_axis.rs`).
                p += vertical * self.state.heading_var;
            }
            // The reference heading's, kept out of the state where nothing observes the
            // absolute heading (see `anchor_variance_in_state`).
            p += vertical * self.anchor_variance_apart();
            p += vertical * self.field_spread_variance().min(max);
            if let (Some(cfg), Some(x), false) = (
                self.config.carried_field.as_ref(),
                self.state.x.as_ref(),
                self.state.six_axis,
            ) {
                p += vertical
                    * self
                        .state
                        .carried
                        .unsubtracted_heading_variance(cfg, &x.nav_from_body)
                        .min(max);
            }
            let var = self.unestimated_tilt_variance().min(max);
            p += (Matrix3::identity() - vertical) * var;
            if let Some(coupling) = self.tilt_heading_coupling(&up) {
                p += coupling * var;
            }
            p
        })
    }

    /// The online hard-iron estimate (magnetometer units, body frame), with its standard
    /// deviation and whether it is applied; `None` when [`EskfConfig::hard_iron`] is off or
    /// no value has entered it since the start.
    fn hard_iron(&self) -> Option<HardIronEstimate<T>> {
        self.config.hard_iron?;
        self.state
            .hard_iron
            .estimate(self.state.mag_scale.unwrap_or_else(T::one))
    }

    /// The carried-field estimate (magnetometer units, body frame), with its standard
    /// deviation, whether it is subtracted and how often it was opened; `None` when
    /// [`EskfConfig::carried_field`] is off or no value has entered it since the start.
    fn carried_field(&self) -> Option<CarriedFieldEstimate<T>> {
        let cfg = self.config.carried_field?;
        self.state
            .carried
            .estimate(&cfg, self.state.mag_scale.unwrap_or_else(T::one))
    }

    /// The gyro drift test's detections since the start or the last reset; `None` when
    /// [`GyroFaultConfig::drift`] is off, with TRIAID propagation, or without a
    /// magnetometer in use (the test needs the heading).
    fn gyro_drift_detections(&self) -> Option<u32> {
        let on = self.config.propagation == Propagation::Gyro
            && self.config.gyro_fault.is_some_and(|g| g.drift.is_some())
            && self.config.heading.is_some()
            && !self.state.six_axis;
        on.then_some(self.state.drift.detections)
    }

    /// The accelerometer low-pass's time constant in use, s: the configured one, or what
    /// it follows with [`GravityConfig::adapt_tau`]; `None` without the low-pass.
    fn lowpass_tau(&self) -> Option<f64> {
        let tau = self.config.gravity.as_ref()?.tau?;
        Some(self.state.gravity.tau_in_use(tau))
    }

    fn gyro_bias(&self) -> Option<Vector3<T>> {
        match self.config.propagation {
            Propagation::Gyro => self.state.x.map(|x| x.bias),
            Propagation::Triaid => None,
        }
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    /// With [`MagnetometerUse::Auto`], true until a start without one (and again after a
    /// re-anchoring or a reset).
    fn uses_magnetometer(&self) -> bool {
        match self.config.magnetometer {
            MagnetometerUse::Off => false,
            MagnetometerUse::Required => true,
            MagnetometerUse::Auto => !self.six_axis(),
        }
    }

    fn reset(&mut self) {
        let mut source = self.state.source.clone();
        source.reset();
        self.state = State::new(source);
        self.status = StepStatus::default();
    }
}
