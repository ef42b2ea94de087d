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
//! rate noise; the frames that give it are then not fused again as measurements. A clipping
//! is bridged by the rotation its slopes say it lost (`ClipExcess`), added when it ends, and
//! by the frames as it goes on where their specific force is gravity
//! ([`GyroFaultConfig::clip_frames`]).
//!
//! A fault of all axes first weighs the frames against a held rate (the last rate, the mean
//! rate, or none), by how each would have erred against the working gyro over the recent
//! past ([`BridgeHistory`]): the frames carry the non-gravity acceleration (a coordinated
//! turn, a vibration, a translation), a held rate the rate's change. The held rate with the
//! smallest error propagates while its error at the time elapsed is below the frames'; then
//! the frames take over, their first increment spanning the fault from its start.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{so3, AngularIncrement, EndpointNoise, ImuSample, ObservationFrame, Real};

use super::bridge_choice::{BridgeHistory, Curve};
use super::gyro_drift::DriftTestConfig;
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
    /// frames where they measure the clipped axes better than the clipped gyro, provided
    /// their specific force and field have been gravity and the reference field since the
    /// clipping began (within [`Self::clip_frames_tolerance`]); what they take back is not added again
    /// by the slopes' estimate ([`Self::clip_slopes`]) when the clipping ends. Default true.
    /// On the simulated AH100B flight with an aileron roll at the 250 dps setting
    /// (`simulate --scenario flight-roll --gyro-range 250`: the roll clips for 0.8 s and
    /// loses 60 deg, its specific force within 1.1 % of gravity) `eskf` goes from 4.25 deg
    /// total RMSE (the slopes alone) to 1.51 (healthy, 2000 dps: 1.38). On BROAD's fast
    /// handheld rotations, where the frames err by 10-60 deg (centripetal acceleration,
    /// magnetometer latency), the tolerance leaves all but two of 624 clippings to the slopes
    /// (`saturate:500` 4.80 -> 4.85 deg; without the tolerance the frames took 4.80 to 13.60).
    /// A horizontal acceleration that leaves the norm as it is passes the tolerance: the
    /// frames then still have to agree with the gyro on its unclipped axes.
    pub clip_frames: bool,
    /// Whether the rotation a clipped axis lost is estimated from the rate's slopes into and
    /// out of the clipping (see `ClipExcess`) and added, with its own size as its standard
    /// deviation, when the axis is back within range, less what the updates took back of it
    /// meanwhile; the clipped samples then carry no white excess noise
    /// ([`Self::saturation_excess`] is for when this is off). Default true. BROAD, mean
    /// total over the 15 public trials, from without it: `saturate:250` 23.58 -> 23.34 deg,
    /// `saturate:300` 20.32 -> 21.03 (worse), `saturate:400` 13.06 -> 11.99,
    /// `saturate:500` 8.47 -> 5.28, `saturate:600` 4.12 -> 3.95, `saturate:800` 2.63 ->
    /// 2.25. Per clipping, on the fast trials (06, 09, 28, 30) at 500 deg/s, the estimate
    /// errs by 4-12 deg rms where the rotation lost is 6-30 deg rms. Tried: added without
    /// carrying each sample's share into the body frame of the clipping's end, 9.44 at 500
    /// deg/s; with the white excess noise kept during the clipping, 5.64 there and worse at
    /// 250-300 deg/s; without subtracting what the updates took back, 5.23 at 500 and 20.14
    /// at 300 on BROAD, but on the simulated swing twice its derived bound
    /// (`tests/gyro_faults.rs`). Where the frames take a clipping over
    /// ([`Self::clip_frames`]) their correction counts among what was taken back (both
    /// added in full corrected the loss twice: the simulated 250 dps roll flight 1.89 ->
    /// 2.36 deg, when that flight gave 4.98 without the frames and 4.42 with the slopes).
    /// Without it, [`Self::clip_frames`] alone is the frames' bridge with the excess as
    /// white noise.
    pub clip_slopes: bool,
    /// With [`Self::clip_frames`]: the largest share of the frames' specific force and field
    /// that is not gravity and the reference field (`sqrt(da² + dm²)`, `da` the
    /// accelerometer norm's relative deviation from gravity, `dm` the field norm's from the
    /// reference) for the frames to take over a clipping: at every sample from the clipping's
    /// first on, so that a clipping in fast handheld motion (centripetal acceleration) is left
    /// to the slopes' estimate. Default
    /// [`CLIP_FRAMES_TOLERANCE`](crate::presets::CLIP_FRAMES_TOLERANCE).
    pub clip_frames_tolerance: T,
    /// Whether a fault of all axes (frozen, missing) is first bridged with a held rate
    /// rather than the frames, for as long as the errors measured before the fault say it is
    /// the better guess (see `BridgeHistory`). Default true.
    pub hold_rate: bool,
    /// The drift test of the gyro against the magnetometer's heading over seconds (see
    /// [`DriftTestConfig`]): a bias about the vertical that changed in motion, which neither
    /// the heading observation (no bias part in its gain) nor the gravity observation (while
    /// the body stays level) learns, found and fused as a measurement of the bias. `None`
    /// disables it. Default on: on the 15 public BROAD trials it finds nothing (every figure
    /// unchanged), with `bias-step:z:1:60` the mean goes 4.38 -> 3.96 deg (the slow
    /// translation 7.26 -> 1.52), with `bias-step:z:2:60` 9.29 -> 7.28; the other fault models
    /// are unchanged.
    #[cfg_attr(feature = "serde", serde(with = "crate::switch::block"))]
    pub drift: Option<DriftTestConfig<T>>,
}

/// Consecutive repeats of an exact value that count as evidence (a clipped axis, a frozen
/// register): a quantised output repeats by chance at low rates (a still gyro with noise of
/// one or two steps repeats all three axes about once in 60 samples, five times in a row about
/// once in 1e9), and a real high rate passes through one output step in about one sample at
/// the peaks of fast motion; a clipped or frozen output stays.
const REPEATS: u32 = 5;

/// A fault of all axes, from its first sample: bridged with a held rate while its measured
/// error is below the frames' (see [`BridgeHistory`]), then by the frames.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HeldRate<T: Real> {
    /// Time since the fault began, s.
    elapsed: T,
    /// The rate held, rad/s (raw, as the gyro's).
    rate: Vector3<T>,
    /// The error curves of the held rate and of the frames, measured before the fault.
    held: Curve<T>,
    frames: Curve<T>,
    /// Whether the frames have taken over (for the rest of the fault).
    switched: bool,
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
    /// How each way to bridge would have erred, measured on healthy samples.
    history: BridgeHistory<T>,
    /// The current fault of all axes, from its first sample; `None` while none is.
    held: Option<HeldRate<T>>,
    /// Per axis, the slopes into and out of a clipping (see [`GyroFaultConfig::clip_slopes`]).
    excess: [ClipExcess<T>; 3],
    /// While an axis clips (and until its loss is added): the corrections the updates
    /// injected since, carried into the current body frame, rad.
    pub injected: Option<Vector3<T>>,
}

/// One axis's rotation lost to clipping, from the rate's slopes into and out of it: a
/// hand's or a vehicle's rate is smooth, so over a clipping of `D` s the rate beyond the
/// range is close to the cubic `p(tau)` that leaves the range with the slope `s_in` of the
/// last two unclipped samples before it and returns with the slope `s_out` of the first two
/// after (both in the clipped direction's sense): `p = a1 tau + a2 tau² + a3 tau³` with
/// `a1 = s_in`, `a2 = -(2 s_in + s_out) / D`, `a3 = (s_in + s_out) / D²`. Each clipped
/// sample's share of the lost rotation is about the axis as it was then; carried into the
/// current body frame with the increments since, the moments `V_k = sum R tau^k dt e_axis`
/// (k = 1, 2, 3) give the lost rotation `sum a_k V_k` once `D` and `s_out` are known.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ClipExcess<T: Real> {
    /// The last two unclipped values, rad/s (newest first), the newer with the time since
    /// the older, s.
    last: [Option<T>; 2],
    since_older: T,
    /// The current clipping, until the second unclipped value after it.
    clip: Option<Clipping<T>>,
}

/// One clipping of an axis (see [`ClipExcess`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Clipping<T: Real> {
    /// The clipped direction, +1 or -1.
    sign: T,
    /// The slope into it, rad/s², in that direction's sense.
    slope_in: T,
    /// Its duration so far, s.
    duration: T,
    /// The moments `V_1..V_3`, rad s^k, in the current body frame.
    moments: [Vector3<T>; 3],
    /// The first value back within range, rad/s.
    first_after: Option<T>,
}

impl<T: Real> ClipExcess<T> {
    fn new() -> Self {
        Self {
            last: [None, None],
            since_older: T::zero(),
            clip: None,
        }
    }

    /// Keeps an unclipped value `w` (rad/s), `dt` s after the last one, as the newest.
    #[inline]
    fn keep(&mut self, w: T, dt: T) {
        self.last = [Some(w), self.last[0]];
        self.since_older = dt;
    }

    /// Follows one sample of axis `axis`: its raw rate `w` (rad/s), whether it is clipped,
    /// the step `dt` (s) and the step's `end_from_start` rotation. Returns the rotation lost
    /// to the clipping just ended, rad, in the current body frame. The duration is counted
    /// in whole clipped samples (interpolating the range's crossings between samples was
    /// tried: BROAD `saturate:400` 11.99 -> 12.21 deg, `saturate:500` 5.28 -> 5.38).
    fn follow(
        &mut self,
        axis: usize,
        w: T,
        clipped: bool,
        dt: T,
        end_from_start: &Matrix3<T>,
    ) -> Option<Vector3<T>> {
        if let Some(c) = &mut self.clip {
            for m in c.moments.iter_mut() {
                *m = end_from_start * *m;
            }
        }
        if clipped {
            let c = match &mut self.clip {
                Some(c) if c.first_after.is_none() => c,
                _ => {
                    let sign = if w < T::zero() { -T::one() } else { T::one() };
                    let slope_in = match self.last {
                        [Some(a), Some(b)] if self.since_older > T::zero() => {
                            ((a - b) / self.since_older * sign).max(T::zero())
                        }
                        _ => T::zero(),
                    };
                    self.clip.insert(Clipping {
                        sign,
                        slope_in,
                        duration: T::zero(),
                        moments: [Vector3::zeros(); 3],
                        first_after: None,
                    })
                }
            };
            c.duration += dt;
            let mut e = Vector3::zeros();
            e[axis] = c.sign * dt;
            let tau = c.duration - dt * T::lit(0.5);
            c.moments[0] += e * tau;
            c.moments[1] += e * (tau * tau);
            c.moments[2] += e * (tau * tau * tau);
            self.last = [None, None];
            return None;
        }
        self.keep(w, dt);
        let mut c = self.clip?;
        let Some(first) = c.first_after else {
            c.first_after = Some(w);
            self.clip = Some(c);
            return None;
        };
        self.clip = None;
        let s_in = c.slope_in;
        let s_out = ((w - first) / dt * c.sign).min(T::zero());
        let d = c.duration;
        let a2 = -(T::lit(2.0) * s_in + s_out) / d;
        let a3 = (s_in + s_out) / (d * d);
        let [v1, v2, v3] = c.moments;
        Some(v1 * s_in + v2 * a2 + v3 * a3)
    }
}

/// The anchor of a saturation bridge (see [`GyroMonitor::bridge`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ClipBridge<T: Real> {
    anchor: ObservationFrame<T>,
    /// The non-gravity acceleration at the anchor, as an angle (see `acceleration_angle`).
    anchor_acceleration: T,
    since_anchor: UnitQuaternion<T>,
    lost: Vector3<T>,
    /// Whether the samples' accelerometer and field have been gravity and the reference field
    /// (their non-gravity share within [`GyroFaultConfig::clip_frames_tolerance`]) at every
    /// sample since the bridge opened (the first clipped one, which stands for the anchor as
    /// in `anchor_acceleration`).
    eligible: bool,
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
            history: BridgeHistory::new(),
            held: None,
            excess: [ClipExcess::new(); 3],
            injected: None,
        }
    }

    /// The clip slopes at a sample where an axis clips, a clipping is open or corrections
    /// are carried along (see [`ClipExcess`]): each axis follows its clipping in the step's
    /// rotation (`inc`, raw rate `w`, clipped `axes`). Returns the rotation lost to a
    /// clipping that has just ended, less what the updates took back of it meanwhile, rad
    /// (zero when none ended).
    fn follow_clip_slopes(
        &mut self,
        w: &Vector3<T>,
        axes: u8,
        inc: &AngularIncrement<T>,
    ) -> Vector3<T> {
        let step = so3::exp(&inc.dtheta)
            .to_rotation_matrix()
            .into_inner()
            .transpose();
        let mut lost = Vector3::zeros();
        for (i, excess) in self.excess.iter_mut().enumerate() {
            let clipped = axes & (1 << i) != 0;
            if let Some(l) = excess.follow(i, w[i], clipped, inc.dt, &step) {
                lost += l;
            }
        }
        // The corrections injected while an axis clips, carried along.
        let injected = self.injected.map(|v| step * v);
        if lost != Vector3::zeros() {
            // What the updates already took back of it during the clipping (they saw the
            // prediction lag) is not added again.
            let n = lost.norm();
            let taken = injected.map_or(T::zero(), |v| v.dot(&lost) / n);
            lost *= (T::one() - taken / n).clamp(T::zero(), T::one());
        }
        let open = self.excess.iter().any(|e| e.clip.is_some());
        self.injected = open.then(|| injected.unwrap_or_else(Vector3::zeros));
        lost
    }

    /// Whether the held rate propagates this sample (see [`HeldRate`]).
    pub fn holding(&self) -> bool {
        self.held.is_some_and(|h| !h.switched)
    }

    /// Starts or follows a fault of all axes at a step of `dt` s.
    fn follow_held(&mut self, config: &GyroFaultConfig<T>, dt: T) {
        let h = match &mut self.held {
            Some(h) => {
                h.elapsed += dt;
                h
            }
            None => {
                let chosen = (config.hold_rate && self.last_frame.is_some())
                    .then(|| self.history.choose())
                    .flatten();
                let h = match chosen {
                    Some((rate, held, frames)) => HeldRate {
                        elapsed: dt,
                        rate,
                        held,
                        frames,
                        switched: false,
                    },
                    None => HeldRate {
                        elapsed: dt,
                        rate: Vector3::zeros(),
                        held: Curve::new(),
                        frames: Curve::new(),
                        switched: true,
                    },
                };
                self.held.insert(h)
            }
        };
        if !h.switched && h.held.at(h.elapsed, true) >= h.frames.at(h.elapsed, false) {
            h.switched = true;
        }
    }

    /// The rate that stands for a missing gyro value between frames, rad/s: the last value the
    /// gyro delivered (as a frozen register holds it), zero before any.
    pub fn held_rate(&self) -> Vector3<T> {
        self.previous.map_or_else(Vector3::zeros, |p| p.0)
    }

    /// Whether the gyro's last value repeats the one before it exactly on all three axes: a
    /// frozen register before it is detected (or a still gyro's chance repeat).
    pub fn repeating(&self) -> bool {
        self.run > 0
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
                // Tested at every sample from this one on (`follow_clip_bridge`).
                eligible: true,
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
        c.eligible &= acceleration <= config.clip_frames_tolerance;
        if let GyroHealth::Saturated(axes) = health {
            let excess = self.clip_excess(config, inc.dt);
            for i in 0..3 {
                if axes & (1 << i) != 0 {
                    // (lost + excess)² - lost² - excess² (the excess² is already in `inc`),
                    // where the clipped samples carry the excess as noise (without the
                    // slopes' estimate).
                    if !config.clip_slopes {
                        inc.covariance[(i, i)] += T::lit(2.0) * c.lost[i] * excess;
                    }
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
        if frames_better && c.eligible {
            // What the frames take back of a clipping's loss is not added again at its end
            // (the slopes' estimate subtracts the corrections injected meanwhile).
            if let Some(v) = self.injected.as_mut() {
                *v += correction;
            }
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
            // A clipped axis says `|w| >= R` with its sign: the range is kept as the rate;
            // the other axes are the gyro's. The rotation lost beyond the range is added
            // when the clipping ends, estimated from the rate's slopes with its error as
            // covariance (`ClipExcess`, `GyroFaultConfig::clip_slopes`); without that
            // estimate the unknown excess is white noise here. (Frames at each sample in
            // place of the whole rate were tried: on BROAD's fast rotations their noise
            // costs more than the clipping; see `follow_clip_bridge` for when they take
            // over.)
            if config.clip_slopes {
                return out;
            }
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
                let added = match self.held.filter(|h| !h.switched) {
                    Some(h) => {
                        out.dtheta = h.rate * inc.dt;
                        let before = (h.elapsed - inc.dt).max(T::zero());
                        let (now, then) = (h.held.at(h.elapsed, true), h.held.at(before, true));
                        // (The error's length: a third of its square per axis.)
                        (now * now - then * then).max(T::zero()) / T::lit(3.0)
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
    /// Whether TRIAD frames can bridge a faulted gyro: the filter builds them and uses the
    /// magnetometer (not 6-axis).
    pub(super) fn bridges_with_frames(&self) -> bool {
        self.config.triaid.is_some() && !self.state.six_axis
    }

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
    /// in the low-passed vector for its time constant and be fused as gravity. Restarted, it
    /// holds one sample, with the variance factor of one (so the gravity update weighs it as
    /// the low-pass's first sample, see the ESKF's module documentation), and is the mean of
    /// the samples that follow until its time constant holds as many (see
    /// `Eskf::lowpass_accel`).
    pub(super) fn restart_gravity_lowpass(&mut self, sample: &ImuSample<T>) {
        let g = &mut self.state.gravity;
        g.accel_lp = Some(sample.accel);
        g.accel_lp_var = T::one();
        g.accel_lp_start = crate::common::MeanStart::started();
        g.accel_lp_bias = Matrix3::zeros();
        g.lp_timing_sens = Vector3::zeros();
        self.state.scale.accel_lp = Matrix3::zeros();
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
        let health = self.state.gyro.check(config, sample);
        // A held rate is chosen only to bridge until the frames take over (see `follow_held`):
        // without frames the history is not followed. (Held for a whole fault, with the
        // accelerometer low-pass going on as with a working gyro, it was tried: `eskf-6d`
        // `freeze:10:1` inclination 12.5 -> 23.3 deg, `eskf-gyro-vector` total 22.8 -> 43.0;
        // the frozen value with white noise and the low-pass restarted recover faster.)
        let follow_history = config.hold_rate && self.bridges_with_frames();
        // What TRIAD carries besides the attitude, as an angle (only for `clip_frames`, where
        // a clipping opens or is followed): the non-gravity acceleration, at least
        // |(|f| - g) / g| rad, and a field disturbance, at least the field norm's relative
        // deviation from the reference.
        let clip_bridge = config.clip_frames
            && (matches!(health, GyroHealth::Saturated(_)) || self.state.gyro.clip.is_some());
        let acceleration = if clip_bridge {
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
        if config.clip_slopes {
            // The rotation lost to a clipping that has just ended (see `ClipExcess`), with
            // the shape model's error, taken as large as the estimate, as its covariance.
            if let (Some(w), false) = (sample.gyro, health.is_all_axes()) {
                let axes = match health {
                    GyroHealth::Saturated(a) => a,
                    _ => 0,
                };
                let monitor = &mut self.state.gyro;
                // With no axis clipped, no clipping open and no correction carried along, only
                // each axis's last values move on (neither the step's rotation nor a loss is
                // needed).
                let carried = axes != 0
                    || monitor.injected.is_some()
                    || monitor.excess.iter().any(|e| e.clip.is_some());
                if !carried {
                    for (i, excess) in monitor.excess.iter_mut().enumerate() {
                        excess.keep(w[i], inc.dt);
                    }
                } else {
                    let lost = monitor.follow_clip_slopes(&w, axes, inc);
                    if lost != Vector3::zeros() {
                        inc.dtheta += lost;
                        inc.covariance += lost * lost.transpose();
                        // The heading innovations gathered for the next update were taken
                        // against the prediction without it (as for an injection, see `inject`).
                        let up = self.state.predicted_up();
                        let along = up.dot(&lost);
                        self.state.heading.mean.shift(along);
                        self.state.frame.mean.shift(-along);
                    }
                }
            } else {
                self.state.gyro.excess = [ClipExcess::new(); 3];
            }
        }
        let monitor = &mut self.state.gyro;
        if clip_bridge {
            monitor.open_clip_bridge(health, acceleration);
        }
        match (health, sample.gyro) {
            (GyroHealth::Healthy, Some(w)) if follow_history => {
                // The last frame is the stretch's latest once one came in it: every frame of
                // a healthy sample is pushed below (no rate is held then).
                let latest = frame.or(monitor.last_frame.as_ref()).map(|f| &f.matrix);
                monitor
                    .history
                    .follow(sample.t, &w, inc.dt, frame.is_some(), latest);
            }
            _ => monitor.history.interrupt(),
        }
        if health.is_all_axes() {
            monitor.follow_held(config, inc.dt);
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
        if clip_bridge && monitor.follow_clip_bridge(config, health, inc, frame, acceleration) {
            monitor.bridged = true;
        }
        health
    }
}
