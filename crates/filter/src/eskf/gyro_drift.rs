//! The gyro drift test: the heading the gyro carries against the magnetometer's over seconds,
//! a chi-square test of their agreement with the covariances of both, and the bias error it
//! finds fused as a measurement (issue #11's test of the gyro over a window).
//!
//! A bias error about the vertical turns the estimate's heading, and the heading observation,
//! whose gain has no bias part (its innovations are correlated over seconds), does not learn
//! it: it takes the drift out of the heading sample by sample, and the heading settles an
//! error of the drift over the gain away (on BROAD's slow translation with a bias step of 1
//! deg/s, 9 deg for the 90 s until the next rest). The gravity observation sees such a bias
//! only as the body's up turns in the body. What the updates took out is known: the heading
//! component of every injected correction, summed (`C`). Each accepted magnetometer value's
//! heading innovation `y` plus `C` is the innovation the gyro alone would have left, which
//! drifts with the bias error, whatever the updates did, by `-uᵀ e` over a window (`u` the
//! integral of the body-frame up direction, `e` the bias error, body frame). So:
//!
//! - each block ([`DriftTestConfig::block`] s) averages `y + C` over its values (weighted by
//!   their information), with the variance of the mean: at least `1 / sum(1 / var)`, the
//!   values' scatter over the block divided by their number, and the noise of a block
//!   measured from the motion (half the mean square of consecutive blocks' differences about
//!   their mean, over [`NOISE_TAU`]: what the white model leaves out, the field's direction
//!   changing with position, values that passed the disturbance test);
//! - a block is compared with the one [`DriftTestConfig::span`] blocks back: their
//!   difference `r` against `S = V + uᵀ P_b u`, with `P_b` the filter's bias covariance and
//!   `V` the rest: the two blocks' variances, the gyro's angle random walk over the time
//!   apart, its relative rate error ([`DriftTestConfig::rate_error`]) times the rotation
//!   measured, and a magnetometer value up to the time between values late at the blocks'
//!   different rates (`|w| dt / cos(dip)`); at least the spread of the windows' differences
//!   themselves, measured two spans back (so before the windows a drift that has just begun
//!   is in) over [`NOISE_TAU`]: a back-and-forth motion's tilt error drags the heading
//!   innovations to and fro over seconds, which the blocks' own noise does not show;
//! - `r² / S` beyond [`DriftTestConfig::threshold`] (chi-square, one degree of freedom) is a
//!   detection when the window before (not overlapping) drifted the same way beyond twice its
//!   deviation too: a bias that changed stays, a disturbance or a knock comes and goes;
//! - unless the tilt explains it: the innovations take the tilt from the filter, and a tilt
//!   error `phi` (body frame) turns them by `-c . phi`, `c = m x (up x h) / |h|²` (`h` the
//!   field across `up`; `tan(dip)` for a tilt about the horizontal axis across the field). A
//!   bias error across the vertical drifts the tilt, and through it the innovations, as much
//!   as a vertical one drifts the heading, and the gravity observation corrects that one.
//!   The accelerometer measures the tilt error, `phi = up x (a - up)` (`a` its direction), with
//!   the non-gravity acceleration as noise; where `c . phi` changed between the two blocks
//!   by half the difference or more, the difference is not taken for the heading's.
//!
//! A detection widens the bias covariance along `u` to the bias error it shows (`r / |u|`;
//! the filter believed it knew the bias) and fuses the difference as a measurement of
//! `uᵀ e` with its variance `S` less the bias share, so that the bias moves at once rather
//! than over the bias random walk's minutes; `span` blocks follow without a test (their
//! windows hold the old bias). The test waits while the gyro is faulted and while the
//! attitude recovers from a fault, and until [`MIN_STEPS`] blocks and windows have been
//! measured (for the measured noise, which outlasts the interruptions).
//!
//! Measured and not built (design notes): the TRIAD frames telescoped against the gyro's
//! rotation (their block means carry the linear acceleration), and the tilt taken from the
//! accelerometer for the innovations themselves (on BROAD's translations its noise hides the
//! drift).

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, IncrementSource, Real};

use super::kernels::Jacobian;
use super::state::{block, block_mut, BIAS};
use super::update::Projection;
use super::Eskf;
use crate::common::lowpass_alpha;

/// Most blocks between the two compared ([`DriftTestConfig::span`]): 8, twice the default
/// (the state keeps two spans of blocks and windows: about 1.9 KB in `f64`, 1.1 KB in `f32`;
/// the whole `Eskf` is 10.8 KB / 6.2 KB).
pub const MAX_SPAN: usize = 8;
/// Blocks kept: two spans back from the newest.
const RING: usize = 2 * MAX_SPAN + 1;
/// Time constant of the measured block noise, s: long against the span, so that a drift
/// that has just begun does not hide itself.
pub const NOISE_TAU: f64 = 30.0;
/// Block differences and window differences measured before the test starts.
pub const MIN_STEPS: u32 = 8;

/// Gyro drift test settings (see [`GyroFaultConfig::drift`](super::GyroFaultConfig::drift)).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct DriftTestConfig<T> {
    /// Length of a block of heading innovations, s. Default
    /// [`DRIFT_BLOCK`](crate::presets::DRIFT_BLOCK).
    pub block: f64,
    /// Blocks between the two compared, 1 to [`MAX_SPAN`]. Default
    /// [`DRIFT_SPAN`](crate::presets::DRIFT_SPAN).
    pub span: usize,
    /// Fewest accepted magnetometer values in a block for it to count. Default
    /// [`DRIFT_MIN_VALUES`](crate::presets::DRIFT_MIN_VALUES).
    pub min_values: u32,
    /// Chi-square threshold, one degree of freedom (unitless). Default
    /// [`DRIFT_THRESHOLD`](crate::presets::DRIFT_THRESHOLD).
    pub threshold: T,
    /// The gyro's relative rate error allowed for, unitless: the difference's variance holds
    /// `(rate_error x rotation angle measured)²`. Default
    /// [`GYRO_RATE_ERROR`](crate::presets::GYRO_RATE_ERROR).
    pub rate_error: T,
}

/// A low-passed mean of a series and its mean square about it, with how many values came
/// (the first sets the mean).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Spread<T: Real> {
    mean: T,
    var: T,
    count: u32,
}

impl<T: Real> Spread<T> {
    fn new() -> Self {
        Self {
            mean: T::zero(),
            var: T::zero(),
            count: 0,
        }
    }

    fn add(&mut self, x: T, alpha: T) {
        if self.count == 0 {
            self.mean = x;
        } else {
            let e = x - self.mean;
            self.mean += e * alpha;
            self.var += (e * e - self.var) * alpha;
        }
        self.count = self.count.saturating_add(1);
    }
}

/// One block, in the terms of the current stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block<T: Real> {
    /// The weighted means of `y + C` and of the tilt coupling `c . phi`, rad.
    mean: T,
    coupling: T,
    /// The variance of `mean`, rad².
    var: T,
    /// End time, s.
    t: f64,
    /// The rotation angle measured up to the end since the stretch began, rad, and the
    /// integral of the body-frame up direction, s.
    angle: T,
    up: Vector3<T>,
    /// The block's mean rotation rate, rad/s, and the longest time between its values, s.
    rate: T,
    gap: T,
}

/// What a detection found: the difference, rad, the integral of the body's up direction
/// between the two blocks, s (the difference is `-upᵀ e` for a bias error `e`), and the
/// difference's variance without the bias share, rad².
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Drift<T: Real> {
    pub residual: T,
    pub up: Vector3<T>,
    pub var: T,
}

/// The test's running state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DriftTest<T: Real> {
    ring: [Option<Block<T>>; RING],
    head: usize,
    /// The heading corrections injected since the stretch began (less the blocks' means
    /// taken off at each block, so that the numbers stay small), rad.
    pub corrections: T,
    /// Rotation angle measured since the stretch began, rad, and the integral of the
    /// body-frame up direction, s.
    angle: T,
    up: Vector3<T>,
    /// The current block: its start, its sums, its rotation and the longest time between
    /// its values (with the last value's time).
    block_start: Option<f64>,
    n: u32,
    information: T,
    weighted: T,
    weighted2: T,
    weighted_coupling: T,
    block_angle: T,
    longest_gap: f64,
    last_value: Option<f64>,
    /// Blocks left without a test after a detection.
    quiet: usize,
    /// The spread of consecutive blocks' differences (half of it is one block's noise).
    steps: Spread<T>,
    /// The windows' differences of the last two spans (per block, newest at `head`), and the
    /// spread of those two spans old: the difference's spread as the motion makes it,
    /// measured before the windows a drift that has just begun would be in.
    windows: [Option<T>; RING],
    window_spread: Spread<T>,
    /// Detections so far.
    pub detections: u32,
}

impl<T: Real> DriftTest<T> {
    pub fn new() -> Self {
        Self {
            ring: [None; RING],
            head: 0,
            corrections: T::zero(),
            angle: T::zero(),
            up: Vector3::zeros(),
            block_start: None,
            n: 0,
            information: T::zero(),
            weighted: T::zero(),
            weighted2: T::zero(),
            weighted_coupling: T::zero(),
            block_angle: T::zero(),
            longest_gap: 0.0,
            last_value: None,
            quiet: 0,
            steps: Spread::new(),
            windows: [None; RING],
            window_spread: Spread::new(),
            detections: 0,
        }
    }

    /// Ends the stretch (a faulted gyro, a recovery, a gap): the blocks restart; the measured
    /// block noise stays (it is the motion's and the sensor's), and the detections count on.
    pub fn interrupt(&mut self) {
        if self.block_start.is_none() {
            return;
        }
        *self = Self {
            steps: self.steps,
            window_spread: self.window_spread,
            detections: self.detections,
            ..Self::new()
        };
    }

    /// Whether a stretch is open (the injected corrections are followed).
    pub fn open(&self) -> bool {
        self.block_start.is_some()
    }

    /// Takes an accepted magnetometer value at `t` (s): its heading innovation `y` (rad), its
    /// variance `var` (rad²) and the tilt coupling `coupling` the accelerometer shows (rad).
    fn observe(&mut self, t: f64, y: T, var: T, coupling: T) {
        if self.block_start.is_none() || !(var > T::zero()) {
            return;
        }
        if let Some(last) = self.last_value.replace(t) {
            self.longest_gap = self.longest_gap.max(t - last);
        }
        let free = y + self.corrections;
        let info = T::one() / var;
        self.n += 1;
        self.information += info;
        self.weighted += info * free;
        self.weighted2 += info * free * free;
        self.weighted_coupling += info * coupling;
    }

    /// Follows a healthy step at sample time `t` (s), `dt` s long, that turned the body by
    /// `angle` rad, with the body-frame `up`; whether the block is complete (to be ended by
    /// [`Self::test`]).
    #[inline]
    fn follow(
        &mut self,
        config: &DriftTestConfig<T>,
        t: f64,
        dt: T,
        angle: T,
        up: &Vector3<T>,
    ) -> bool {
        self.angle += angle;
        self.block_angle += angle;
        self.up += up * dt;
        let start = *self.block_start.get_or_insert(t);
        t - start >= config.block
    }

    /// Ends the block at sample time `t` (s) and tests it against the one `span` back, given
    /// the bias covariance `pb` (rad²/s², body frame), the gyro's angle random walk `arw`
    /// (rad/√s) and `1 / cos²(dip)`. Returns what a detection found.
    fn test(
        &mut self,
        config: &DriftTestConfig<T>,
        t: f64,
        pb: &Matrix3<T>,
        arw: T,
        sec2_dip: T,
    ) -> Option<Drift<T>> {
        let block = self.take_block(config, t);
        let alpha = lowpass_alpha::<T>(config.block, NOISE_TAU);
        if let (Some(b), Some(p)) = (block, self.ring[self.head]) {
            self.steps.add(b.mean - p.mean, alpha);
        }
        if let Some(b) = block {
            self.corrections -= b.mean;
            for kept in self.ring.iter_mut().flatten() {
                kept.mean -= b.mean;
            }
        }
        self.head = (self.head + 1) % RING;
        self.ring[self.head] = block.map(|b| Block {
            mean: T::zero(),
            ..b
        });
        let span = config.span.clamp(1, MAX_SPAN);
        let (newest, back) = (
            self.ring[self.head],
            self.ring[(self.head + RING - span) % RING],
        );
        self.windows[self.head] = newest.zip(back).map(|(k, j)| k.mean - j.mean);
        if let Some(r) = self.windows[(self.head + RING - 2 * span) % RING] {
            self.window_spread.add(r, alpha);
        }
        let (Some(k), Some(j)) = (newest, back) else {
            return None;
        };
        if self.quiet > 0 {
            self.quiet -= 1;
            return None;
        }
        if self.steps.count < MIN_STEPS || self.window_spread.count < MIN_STEPS {
            return None;
        }
        // The difference over a window, its variance without the bias share, and with it.
        let block_noise = self.steps.var * T::lit(0.5);
        let window = |k: &Block<T>, j: &Block<T>| {
            let time = T::lit(k.t - j.t);
            let rot = (k.angle - j.angle) * config.rate_error;
            let late = (k.rate - j.rate) * k.gap.max(j.gap);
            let var = (k.var.max(block_noise)
                + j.var.max(block_noise)
                + arw * arw * time
                + rot * rot
                + late * late * sec2_dip)
                .max(self.window_spread.var);
            let u = k.up - j.up;
            (
                k.mean - j.mean,
                u,
                var,
                var + (u.transpose() * pb * u)[(0, 0)],
            )
        };
        let (residual, u, var, s) = window(&k, &j);
        let failed = residual * residual > config.threshold * s
            && (k.coupling - j.coupling).abs() * T::lit(2.0) <= residual.abs();
        // A bias that changed stays: the window before this one (not overlapping it) drifts
        // the same way, beyond twice its standard deviation (a step within it shows in part).
        let earlier = self.ring[(self.head + RING - 2 * span) % RING].map(|i| {
            let (r, _, _, s) = window(&j, &i);
            (r, s)
        });
        let confirmed = failed
            && earlier.is_some_and(|(r, s)| r * residual > T::zero() && r * r > T::lit(4.0) * s);
        if !confirmed {
            return None;
        }
        self.quiet = span;
        self.detections = self.detections.saturating_add(1);
        Some(Drift {
            residual,
            up: u,
            var,
        })
    }

    /// Closes the current block's sums into a block at `t` (s) (none with too few values).
    fn take_block(&mut self, config: &DriftTestConfig<T>, t: f64) -> Option<Block<T>> {
        let start = self.block_start.replace(t).unwrap_or(t);
        let (n, info, w, w2, wc) = (
            self.n,
            self.information,
            self.weighted,
            self.weighted2,
            self.weighted_coupling,
        );
        let rate = self.block_angle / T::lit((t - start).max(f64::MIN_POSITIVE));
        let gap = T::lit(self.longest_gap);
        self.n = 0;
        self.information = T::zero();
        self.weighted = T::zero();
        self.weighted2 = T::zero();
        self.weighted_coupling = T::zero();
        self.block_angle = T::zero();
        self.longest_gap = 0.0;
        if n < config.min_values.max(2) || !(info > T::zero()) {
            return None;
        }
        let mean = w / info;
        let nt = T::lit(f64::from(n));
        // The weighted scatter per value (n - 1 for the mean's degree of freedom), over n.
        let scatter = (w2 / info - mean * mean).max(T::zero()) / (nt - T::one());
        Some(Block {
            mean,
            coupling: wc / info,
            var: scatter.max(T::one() / info),
            t,
            angle: self.angle,
            up: self.up,
            rate,
            gap,
        })
    }
}

impl<T: Real, S: IncrementSource<T> + Clone> Eskf<T, S> {
    /// Hands the drift test an accepted magnetometer value `m` (body frame, as the heading
    /// used it) with its heading innovation `y` (rad), its variance `var` (rad²) and the body's
    /// `up` it was taken about, and the sample's accelerometer value `accel`, before any gate
    /// (a drifting gyro's values are what a gate refuses).
    pub(super) fn observe_drift(
        &mut self,
        t: f64,
        m: &Vector3<T>,
        accel: &Vector3<T>,
        (y, var, up): (T, T, &Vector3<T>),
    ) {
        if !self.state.drift.open() {
            return;
        }
        let h = m - up * up.dot(m);
        let (h2, a) = (h.norm_squared(), accel.norm());
        if !(h2 > T::zero() && a > T::zero()) {
            return;
        }
        let c = m.cross(&up.cross(&h)) / h2;
        let phi = up.cross(&(accel / a - up));
        self.state.drift.observe(t, y, var, c.dot(&phi));
    }

    /// Follows the drift test at `sample` after a step of `dt` s whose body rotation is
    /// `step`; `healthy` whether the gyro propagated it unfaulted (see the module
    /// documentation).
    pub(super) fn follow_drift(
        &mut self,
        sample: &ImuSample<T>,
        dt: f64,
        step: &UnitQuaternion<T>,
        healthy: bool,
    ) {
        let Some(config) = self
            .config
            .gyro_fault
            .as_ref()
            .and_then(|g| g.drift.as_ref())
        else {
            return;
        };
        // Not while the attitude recovers from a gyro fault: its errors are the bridge's; nor
        // in a 6-axis filter, which has no heading innovations to test.
        if !healthy || self.state.six_axis || self.recovering_from_gyro_fault() || dt > config.block
        {
            self.state.drift.interrupt();
            return;
        }
        // The step's angle: twice its quaternion's vector norm, 2 sin(angle / 2).
        let angle = step.as_ref().vector().norm() * T::lit(2.0);
        let up = self.state.predicted_up();
        if !self
            .state
            .drift
            .follow(config, sample.t, T::lit(dt), angle, &up)
        {
            return;
        }
        let pb = block(&self.state.p, BIAS, BIAS).into_owned();
        let arw = self.config.gyro.noise_density;
        let sec2_dip = self.state.heading.gate.reference.map_or(T::one(), |r| {
            let c = r.dip.cos();
            T::one() / (c * c).max(T::lit(1e-2))
        });
        let Some(drift) = self.state.drift.test(config, sample.t, &pb, arw, sec2_dip) else {
            return;
        };
        let n2 = drift.up.norm_squared();
        if !(n2 > T::zero()) {
            return;
        }
        self.inject();
        let along = drift.residual * drift.residual / n2;
        {
            let mut p = block_mut(&mut self.state.p, BIAS, BIAS);
            p += drift.up * drift.up.transpose() * (along / n2);
        }
        let h = Jacobian {
            att: None,
            bias: Some(drift.up.transpose()),
            anchor: None,
            scale: None,
        };
        self.fuse(
            &SVector::<T, 1>::new(-drift.residual),
            &h,
            &SMatrix::<T, 1, 1>::new(drift.var),
            None,
            Projection::Optimal,
            T::one(),
        );
        self.inject();
    }
}
