//! Gyro faults: detection from the gyro's own output (a frozen output register, axes clipped
//! at the full-scale range, no value at all) and bridging by TRIAID: while the gyro is
//! faulted, the rate of the faulted axes is taken from the rotation between the last two TRIAD
//! frames.
//!
//! Detection uses direct evidence only, so that it costs a few comparisons per sample:
//! - **missing**: the sample has no gyro value ([`ImuSample::gyro`] `None`): a fault of all
//!   three axes from its first sample on, bridged exactly as a frozen gyro (the last value the
//!   gyro delivered stands for the rate between frames);
//! - **frozen**: the three gyro values are bit-identical to the previous sample's while the
//!   accelerometer's are not (a dropped packet repeats both; a working gyro's noise changes
//!   its output every sample); once detected, a repeated accelerometer value does not end it
//!   (a quantised accelerometer repeats by chance in steady motion);
//! - **saturated**: an axis at or beyond the full-scale range. The range is configured
//!   ([`GyroFaultConfig::range`]) or learned: an axis that repeats its exact value at a rate
//!   above [`GyroFaultConfig::clip_min_rate`] is clipped, and its magnitude is the range from
//!   then on.
//!
//! Bridging: the TRIAID increment between consecutive fresh magnetometer samples,
//! `log(dAᵀ)` with `dA = M_n M_{n-1}ᵀ`, divided by their time apart, is a drift-free rate.
//! A frozen gyro is replaced by it on every axis; a saturated axis by it where it is beyond the
//! range (the clipped value says `|w| >= R` and the sign), else by the range. Its noise is the
//! eq. 14 covariance of the increment per unit time, times a factor for what TRIAD carries
//! under motion (linear acceleration, field disturbance, magnetometer latency), plus a white
//! rate noise; the frames that give it are then not fused again as measurements.
//!
//! A fault of all axes first weighs the two ways to bridge ([`HeldRate`]): when the
//! accelerometer carried a sustained acceleration at the fault's start (a coordinated turn,
//! a take-off run) or a short-term one (a vibration, a translation), the frames would carry
//! it, and the rate held at the start propagates instead for as long as its own error (the
//! rate's recent variability times the time since) stays below the frames'; meanwhile the
//! accelerometer is not fused. The frames take over after that.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{so3, AngularIncrement, EndpointNoise, ImuSample, ObservationFrame, Real};

use crate::GyroHealth;

/// Gyro fault detection and bridging settings (the ESKF with gyro propagation).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct GyroFaultConfig<T> {
    /// Full-scale range of the gyro, rad/s (the L3G4200D's settings are 250, 500 and 2000
    /// deg/s); `None`: learned from clipped values. Default `None`.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::value"))]
    pub range: Option<T>,
    /// Smallest rate, rad/s, at which an axis that repeats its exact value is taken as clipped
    /// (below it a quantised output repeats by chance). Default
    /// [`GYRO_CLIP_MIN_RATE`](crate::presets::GYRO_CLIP_MIN_RATE).
    pub clip_min_rate: T,
    /// Whether bit-identical gyro samples while the accelerometer changes count as frozen.
    /// Default true.
    pub frozen: bool,
    /// Factor on the TRIAID increment's eq. 14 covariance while it bridges (unitless, >= 1):
    /// TRIAD under motion also carries linear acceleration, field disturbances and the
    /// magnetometer's latency. Default
    /// [`BRIDGE_NOISE_SCALE`](crate::presets::BRIDGE_NOISE_SCALE).
    pub bridge_noise_scale: T,
    /// White rate noise added while bridging, rad/s/√Hz. Default
    /// [`BRIDGE_RATE_NOISE`](crate::presets::BRIDGE_RATE_NOISE).
    pub bridge_rate_noise: T,
    /// Standard deviation of the rate beyond the range on a clipped axis, as a fraction of the
    /// range (unitless). Default
    /// [`SATURATION_EXCESS`](crate::presets::SATURATION_EXCESS).
    pub saturation_excess: T,
    /// Whether the TRIAD frames may take over a clipped gyro (see `follow_clip_bridge`): at a
    /// frame, the whole rotation since the last frame before the clipping is taken from the
    /// frames where they measure the clipped axes better than the clipped gyro, and the
    /// rotation lost to clipping is carried in the covariance as a linear (one-signed) sum.
    /// Default false: in a clean field (the simulated AH100B's 250 dps flight with an aileron
    /// roll) it takes `eskf` from 4.98 to 1.89 deg total RMSE (healthy 1.87), but on BROAD's
    /// fast handheld rotations the frames err by 10-60 deg (centripetal acceleration,
    /// magnetometer latency) beyond what their covariance, inflated by the measured
    /// acceleration and field deviation, admits, and `saturate:500` grows from 8.9 to 18 deg.
    pub clip_frames: bool,
    /// Whether a fault of all axes (frozen, missing) is first bridged with the held rate
    /// rather than the frames, for as long as the held rate is the better guess (see
    /// [`HeldRate`]). Default true.
    pub hold_rate: bool,
}

/// Consecutive repeats of an exact value that count as evidence (a clipped axis, a frozen
/// register): a quantised output repeats by chance at low rates (a still gyro with noise of
/// one or two steps repeats all three axes about once in 60 samples, five times in a row about
/// once in 1e9), and a real high rate passes through one output step in about one sample at
/// the peaks of fast motion; a clipped or frozen output stays.
const REPEATS: u32 = 5;

/// Time constant of the rate low-pass whose deviations measure how much the rate varies,
/// s: the held rate's error grows as that variability times the time since the fault (see
/// [`HeldRate`]). One second: the scale of a manoeuvre's rate change (a roll-in, a hand's
/// turn), long against the gyro's white noise per sample, which it also counts (the held
/// value keeps one sample's noise).
const RATE_VARIABILITY_TAU: f64 = 1.0;

/// A fault of all axes bridged with the rate the gyro held at its start.
///
/// The two ways to bridge err differently. The frames carry the non-gravity acceleration: at
/// the start of the fault its sustained part shows as the angle between the low-passed
/// specific force and the predicted up, and the frames' rotation over the fault is wrong by
/// up to its change (in a coordinated turn the specific force stays along the body's
/// vertical, so the frames miss a roll-out entirely); its short-term part (a vibration, a
/// translation) tilts each frame by at least the rms relative deviation of the specific
/// force's norm from gravity. The frames' error is taken as the root sum square of the two. The held rate is wrong by the rate's change since the fault,
/// about the rate's recent variability times the time elapsed. So the held rate propagates
/// until that product reaches the acceleration angle; then the frames take over, the step at
/// their first frame making the rotation since the last frame before the fault the TRIAID
/// increment between the two (the held-rate part is replaced, not added to).
#[derive(Debug, Clone, Copy, PartialEq)]
struct HeldRate<T: Real> {
    /// Time since the fault began, s.
    elapsed: T,
    /// How long the held rate is kept, s.
    limit: T,
    /// The rate's variability at the start (the length of its deviation from the low-pass),
    /// rad/s: the held rate's error is taken as this times `elapsed`.
    rate_std: T,
}

/// The monitor's running state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GyroMonitor<T: Real> {
    previous: Option<(Vector3<T>, Vector3<T>)>,
    /// Consecutive repeats of each axis's exact value, and of all three.
    axis_run: [u32; 3],
    run: u32,
    /// The full-scale range learned from clipped values, rad/s.
    range: Option<T>,
    /// The last fresh TRIAD frame.
    last_frame: Option<ObservationFrame<T>>,
    /// The body rotation propagated since that frame (`start_from_end`).
    since_frame: UnitQuaternion<T>,
    /// While clipping has lost rotation: the last frame before it was lost, the body rotation
    /// propagated since, and per axis the standard deviation of the rotation lost, rad (the
    /// excess of consecutive clipped samples has one sign, so it adds up linearly).
    clip: Option<ClipBridge<T>>,
    /// Whether the frames were used for propagation at this sample.
    pub bridged: bool,
    /// The rate's low-pass (rad/s) and the low-passed squared deviation from it ((rad/s)²),
    /// over healthy samples (see [`RATE_VARIABILITY_TAU`]).
    rate_lp: Option<Vector3<T>>,
    rate_var: T,
    /// The low-passed squared relative deviation of the specific force's norm from gravity.
    accel_dev2: T,
    /// The current fault of all axes, from its first sample; `None` while none is.
    held: Option<HeldRate<T>>,
}

/// The anchor of a saturation bridge (see [`GyroMonitor::bridge`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ClipBridge<T: Real> {
    anchor: ObservationFrame<T>,
    /// The non-gravity acceleration at the anchor, as an angle (see `acceleration_angle`).
    anchor_acceleration: T,
    since_anchor: UnitQuaternion<T>,
    lost: Vector3<T>,
}

impl<T: Real> GyroMonitor<T> {
    pub fn new() -> Self {
        Self {
            previous: None,
            axis_run: [0; 3],
            run: 0,
            range: None,
            last_frame: None,
            since_frame: UnitQuaternion::identity(),
            clip: None,
            bridged: false,
            rate_lp: None,
            rate_var: T::zero(),
            accel_dev2: T::zero(),
            held: None,
        }
    }

    /// Whether the held rate propagates this sample (see [`HeldRate`]).
    pub fn holding(&self) -> bool {
        self.held.is_some_and(|h| h.elapsed < h.limit)
    }

    /// Follows the rate's variability, and the specific force's relative norm deviation from
    /// gravity `accel_dev`, on a healthy sample of `dt` s.
    fn follow_rate(&mut self, w: &Vector3<T>, dt: T, accel_dev: T) {
        let a = (dt / T::lit(RATE_VARIABILITY_TAU)).min(T::one());
        let lp = self.rate_lp.get_or_insert(*w);
        *lp += (w - *lp) * a;
        self.rate_var += ((w - *lp).norm_squared() - self.rate_var) * a;
        self.accel_dev2 += (accel_dev * accel_dev - self.accel_dev2) * a;
    }

    /// Starts or follows a fault of all axes at a step of `dt` s; `accel_angle` the angle
    /// between the low-passed specific force and the predicted up at its first sample, rad.
    fn follow_held(&mut self, config: &GyroFaultConfig<T>, dt: T, accel_angle: impl Fn() -> T) {
        match &mut self.held {
            Some(h) => h.elapsed += dt,
            None => {
                let std = self.rate_var.sqrt();
                let limit = if config.hold_rate && self.last_frame.is_some() && std > T::zero() {
                    // The frames' error: the sustained acceleration's angle, and at least the
                    // rms relative deviation of the specific force's norm from gravity (a
                    // lower bound of the non-gravity acceleration over g, which tilts each
                    // frame; a vibration, a translation).
                    let angle = accel_angle();
                    (angle * angle + self.accel_dev2).sqrt() / std
                } else {
                    T::zero()
                };
                self.held = Some(HeldRate {
                    elapsed: dt,
                    limit,
                    rate_std: std,
                });
            }
        }
    }

    /// The rate that stands for a missing gyro value between frames, rad/s: the last value the
    /// gyro delivered (as a frozen register holds it), zero before any.
    pub fn held_rate(&self) -> Vector3<T> {
        self.previous.map_or_else(Vector3::zeros, |p| p.0)
    }

    /// The gyro's health at `sample` (before it is used). A missing value is
    /// [`GyroHealth::Missing`] at once, and leaves the repeat counts and the last value as
    /// they were (the gyro's next value is compared with its last one).
    #[inline]
    pub fn check(&mut self, config: &GyroFaultConfig<T>, sample: &ImuSample<T>) -> GyroHealth {
        let Some(w) = sample.gyro else {
            return GyroHealth::Missing;
        };
        let Some((pw, pa)) = self.previous.replace((w, sample.accel)) else {
            return GyroHealth::Healthy;
        };
        let mut all_repeat = true;
        for i in 0..3 {
            if w[i] == pw[i] {
                self.axis_run[i] += 1;
                if self.axis_run[i] >= REPEATS
                    && config.range.is_none()
                    && w[i].abs() >= config.clip_min_rate
                {
                    let level = w[i].abs();
                    self.range = Some(self.range.map_or(level, |r| r.min(level)));
                }
            } else {
                self.axis_run[i] = 0;
                all_repeat = false;
            }
        }
        // A dropped packet repeats the accelerometer too: not the gyro's fault, so only a
        // changed accelerometer value counts towards a frozen gyro. An unchanged one is no
        // evidence either way (a quantised accelerometer in steady motion repeats by chance)
        // and holds the count: resetting it would end a detected freeze for a few samples,
        // handing the propagation back to the frozen value and restarting the recovery.
        if !all_repeat {
            self.run = 0;
        } else if sample.accel != pa {
            self.run += 1;
        }
        let mut axes = 0u8;
        if let Some(r) = config.range.or(self.range) {
            // Clipped values sit at the range up to its rounding in the output format.
            let (at, beyond) = (r * (T::one() - T::lit(1e-6)), r * (T::one() + T::lit(1e-6)));
            for i in 0..3 {
                let a = w[i].abs();
                if a > beyond && config.range.is_none() {
                    // A value beyond the learned range: it was not the range.
                    self.range = None;
                    axes = 0;
                    break;
                }
                if a >= at {
                    axes |= 1 << i;
                }
            }
        }
        // Three axes clipped at once repeat too: that is saturation, not a frozen register.
        if config.frozen && self.run >= REPEATS && axes != 0b111 {
            GyroHealth::Frozen
        } else if axes != 0 {
            GyroHealth::Saturated(axes)
        } else {
            GyroHealth::Healthy
        }
    }

    /// Records a fresh TRIAD frame: the TRIAID increment since the previous one (its rotation
    /// vector, rad, and eq. 14 covariance, rad²), when there was one.
    /// Computed only when `wanted` (a fault is being bridged): on a healthy gyro the frame is
    /// only kept.
    pub fn push_frame(
        &mut self,
        frame: &ObservationFrame<T>,
        wanted: bool,
    ) -> Option<(Vector3<T>, Matrix3<T>)> {
        let inc = self.last_frame.filter(|_| wanted).map(|prev| {
            let e = EndpointNoise::new(&prev, frame);
            let da = e.end_from_start();
            let cov = e.end_covariance() + da * e.start_covariance() * da.transpose();
            (so3::log_matrix(&da.transpose()), cov)
        });
        self.last_frame = Some(*frame);
        inc
    }

    /// Follows the propagation: `step` the body rotation applied at this sample, `frame`
    /// whether a frame was taken at it (the rotation since the frame restarts).
    pub fn advance(&mut self, step: &UnitQuaternion<T>, frame: bool) {
        // While the held rate propagates, the rotation counts from the last frame before the
        // fault: the frames' first increment will span it.
        self.since_frame = if frame && !self.holding() {
            UnitQuaternion::identity()
        } else {
            self.since_frame * step
        };
        if let Some(c) = &mut self.clip {
            c.since_anchor *= step;
        }
    }

    /// Standard deviation of one clipped sample's unknown excess over the range, rad, for a
    /// step of `dt` s (see [`GyroFaultConfig::saturation_excess`]).
    fn clip_excess(&self, config: &GyroFaultConfig<T>, dt: T) -> T {
        config.range.or(self.range).unwrap_or_else(T::zero) * config.saturation_excess * dt
    }

    /// The saturation bridge at one sample, before the frame of the sample is recorded:
    /// opens at the first clipped sample, anchored at the last frame before it.
    fn open_clip_bridge(&mut self, health: GyroHealth, acceleration: T) {
        if let (GyroHealth::Saturated(_), None, Some(anchor)) = (health, self.clip, self.last_frame)
        {
            self.clip = Some(ClipBridge {
                anchor,
                anchor_acceleration: acceleration,
                since_anchor: self.since_frame,
                lost: Vector3::zeros(),
            });
        }
    }

    /// The saturation bridge after the clipped increment `inc` was formed: the rotation lost
    /// to clipping is followed (its variance added to `inc` as the square of a linear sum, not
    /// a sum of squares), and at a frame the whole rotation since the anchor is taken from the
    /// frames where they measure the clipped axes better: their TRIAID increment's variance
    /// (eq. 14, times [`GyroFaultConfig::bridge_noise_scale`], plus the non-gravity
    /// acceleration at both frames as an angle squared) below that of the rotation lost.
    /// The step is then `since_anchor⁻¹ Exp(dtheta)`: over the bridge the rotation telescopes
    /// to the change between the anchor and this frame, so neither the clipping nor the
    /// frames in between leave an error. A bridge that the frames do not close by the first
    /// frame after the clipping ends is dropped. Returns whether the frames propagated.
    fn follow_clip_bridge(
        &mut self,
        config: &GyroFaultConfig<T>,
        health: GyroHealth,
        inc: &mut AngularIncrement<T>,
        frame: Option<&ObservationFrame<T>>,
        acceleration: T,
    ) -> bool {
        let Some(mut c) = self.clip else {
            return false;
        };
        if let GyroHealth::Saturated(axes) = health {
            let excess = self.clip_excess(config, inc.dt);
            for i in 0..3 {
                if axes & (1 << i) != 0 {
                    // (lost + excess)² - lost² - excess² (the excess² is already in `inc`).
                    inc.covariance[(i, i)] += T::lit(2.0) * c.lost[i] * excess;
                    c.lost[i] += excess;
                }
            }
        }
        self.clip = Some(c);
        let Some(frame) = frame else {
            return false;
        };
        let e = EndpointNoise::new(&c.anchor, frame);
        let da = e.end_from_start();
        let extra = c.anchor_acceleration * c.anchor_acceleration + acceleration * acceleration;
        let cov = (e.end_covariance() + da * e.start_covariance() * da.transpose())
            * config.bridge_noise_scale
            + Matrix3::from_diagonal_element(extra);
        let dtheta = so3::log_matrix(&da.transpose());
        let step = so3::log(&(c.since_anchor.inverse() * so3::exp(&dtheta)));
        // The correction the frames make to the rotation propagated since the anchor, at
        // the end of this sample (the gyro's own step `inc.dtheta` is what they replace).
        let correction = step - inc.dtheta;
        // Where clipping lost nothing the two measure the same rotation: the frames must
        // agree with the gyro there within three of their standard deviations, else what
        // they carry (acceleration, latency, disturbance) is more than their covariance says.
        let frames_better = (0..3).all(|i| {
            if c.lost[i] > T::zero() {
                cov[(i, i)] < c.lost[i] * c.lost[i]
            } else {
                correction[i] * correction[i] <= T::lit(9.0) * cov[(i, i)]
            }
        });
        if frames_better {
            inc.dtheta = step;
            inc.covariance = cov;
            inc.carries_gyro_bias = false;
            self.clip = None;
            true
        } else {
            if !health.is_faulted() {
                self.clip = None;
            }
            false
        }
    }

    /// The bridged increment for a faulted gyro, from the gyro's own increment `inc` and the
    /// TRIAID increment `frame_inc` ending at this sample, if any.
    ///
    /// At a frame, the step is the one that makes the rotation since the previous frame equal
    /// the TRIAID increment (`since_frame⁻¹ Exp(dtheta)`), so that over a fault the bridged
    /// rotation telescopes to the change between its first and last frames: the frames'
    /// noise does not accumulate. Between frames, the gyro's own increment (the last good
    /// rate of a frozen gyro, the range of a clipped axis) with a white rate noise.
    pub fn bridge(
        &self,
        config: &GyroFaultConfig<T>,
        health: GyroHealth,
        inc: &AngularIncrement<T>,
        frame_inc: Option<(Vector3<T>, Matrix3<T>)>,
    ) -> AngularIncrement<T> {
        let mut out = *inc;
        if let GyroHealth::Saturated(axes) = health {
            // A clipped axis says `|w| >= R` with its sign: the range is kept as the rate,
            // with the unknown excess as noise; the other axes are the gyro's. (Frames at
            // each sample in place of the whole rate were tried: on BROAD's fast rotations
            // their noise costs more than the clipping; see `follow_clip_bridge` for when
            // they take over.)
            let excess = self.clip_excess(config, inc.dt);
            for i in 0..3 {
                if axes & (1 << i) != 0 {
                    out.covariance[(i, i)] += excess * excess;
                }
            }
            return out;
        }
        match frame_inc {
            Some((dtheta, cov)) => {
                out.dtheta = so3::log(&(self.since_frame.inverse() * so3::exp(&dtheta)));
                out.covariance = cov * config.bridge_noise_scale;
                out.carries_gyro_bias = false;
            }
            None => {
                // The held rate's error grows linearly over the fault, the frames' rate
                // between frames is white.
                let added = match self.held.filter(|h| h.elapsed < h.limit) {
                    Some(h) => {
                        let before = (h.elapsed - inc.dt).max(T::zero());
                        // (`rate_std` is the deviation's length: a third of its square
                        // per axis.)
                        h.rate_std * h.rate_std * (h.elapsed * h.elapsed - before * before)
                            / T::lit(3.0)
                    }
                    None => config.bridge_rate_noise * config.bridge_rate_noise * inc.dt,
                };
                for i in 0..3 {
                    out.covariance[(i, i)] += added;
                }
            }
        }
        out
    }
}

impl<T: Real, S: triaid_measurement::IncrementSource<T> + Clone> super::Eskf<T, S> {
    /// Whether a sample without a gyro value is bridged (gyro propagation with the monitor and
    /// TRIAD frames to bridge with) rather than refused.
    pub(super) fn bridges_missing_gyro(&self) -> bool {
        self.config.propagation == super::Propagation::Gyro
            && self.config.gyro_fault.is_some()
            && self.config.triaid.is_some()
    }

    /// Restarts the accelerometer low-pass at `sample` while no gyro axis can be used (frozen
    /// or missing): the past samples in it were rotated into the body frame by increments that
    /// did not come from a working gyro (the frames' or the held rate), whose error would stay
    /// in the low-passed vector for its time constant and be fused as gravity. Restarted, it holds one sample, with the variance factor of one (so the
    /// gravity update weighs it as the low-pass's first sample, see the ESKF's module
    /// documentation).
    pub(super) fn restart_gravity_lowpass(&mut self, sample: &ImuSample<T>) {
        let g = &mut self.state.gravity;
        g.accel_lp = Some(sample.accel);
        g.accel_lp_var = T::one();
        g.accel_lp_bias = Matrix3::zeros();
    }

    /// Tests the gyro at `sample` and, when it is faulted, replaces its increment `inc` by the
    /// bridged one (see [`GyroMonitor::bridge`]); records the health in the status. `inc` is
    /// changed in place, so that a healthy gyro costs no copy of it.
    pub(super) fn monitor_gyro(
        &mut self,
        sample: &ImuSample<T>,
        inc: &mut AngularIncrement<T>,
        frame: Option<&ObservationFrame<T>>,
    ) -> GyroHealth {
        self.state.gyro.bridged = false;
        let Some(config) = self.config.gyro_fault.as_ref() else {
            return GyroHealth::Healthy;
        };
        // What TRIAD carries besides the attitude, as an angle (only for `clip_frames`): the
        // non-gravity acceleration, at least |(|f| - g) / g| rad, and a field disturbance, at
        // least the field norm's relative deviation from the reference.
        let acceleration = if config.clip_frames {
            let g = self.state.gravity.magnitude;
            let field = match (sample.mag, self.state.heading.gate.reference) {
                (Some(m), Some(r)) if r.norm > T::zero() => ((m.norm() - r.norm) / r.norm).abs(),
                _ => T::zero(),
            };
            let ga = ((sample.accel.norm() - g) / g).abs();
            (ga * ga + field * field).sqrt()
        } else {
            T::zero()
        };
        let up = self.state.predicted_up();
        let accel_lp = self.state.gravity.accel_lp;
        let monitor = &mut self.state.gyro;
        let health = monitor.check(config, sample);
        if config.clip_frames {
            monitor.open_clip_bridge(health, acceleration);
        }
        if let (GyroHealth::Healthy, Some(w)) = (health, sample.gyro) {
            let g = self.state.gravity.magnitude;
            monitor.follow_rate(&w, inc.dt, (sample.accel.norm() - g) / g);
        }
        if health.is_all_axes() {
            monitor.follow_held(config, inc.dt, || {
                accel_lp.map_or(T::zero(), |f| {
                    let n = f.norm();
                    if n > T::zero() {
                        (f / n).cross(&up).norm().asin()
                    } else {
                        T::zero()
                    }
                })
            });
        } else {
            monitor.held = None;
        }
        // While the held rate propagates, the last frame before the fault is kept.
        let frame_inc = frame
            .filter(|_| !monitor.holding())
            .and_then(|f| monitor.push_frame(f, health.is_all_axes()));
        if health.is_faulted() {
            self.status.gyro_health = health;
            monitor.bridged = health.is_all_axes() && frame_inc.is_some();
            *inc = monitor.bridge(config, health, inc, frame_inc);
        }
        if config.clip_frames
            && monitor.follow_clip_bridge(config, health, inc, frame, acceleration)
        {
            monitor.bridged = true;
        }
        health
    }
}
