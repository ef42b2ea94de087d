//! How each way of bridging a faulted gyro would have erred, measured against the gyro while
//! it works.
//!
//! A fault of all axes (frozen, missing) can be bridged by the TRIAD frames (their rotation
//! telescoped over the fault) or by a rate held from before it: the last rate, the mean rate
//! of the last half second, or no rotation at all. Which is better depends on the motion:
//! the frames carry the non-gravity acceleration (a coordinated turn tilts them by its bank,
//! a vibration or a translation shakes them), a held rate misses the rate's change (a turn's
//! roll-out; a hand's back-and-forth motion, where no rotation at all is closer). Rather than
//! model either, the history measures them: at ticks `TICK` s apart, over horizons of
//! `TICK * 2^k` s (`k < HORIZONS`: 0.125 to 2 s; each horizon every `2^k` ticks, so that
//! its windows do not overlap), the rotation each way would have given since the tick a
//! horizon back is compared with the rotation the gyro integrated, and the squared errors
//! (as chords, `2 sin(angle / 2)`: the angle to within 1 % up to 28 deg, 5 % at 60 deg,
//! without an inverse trigonometric function) are low-passed over `ERROR_TAU`. At a fault,
//! the held rate with the smallest error at one second propagates for as long as its error
//! at the time elapsed is below the frames'; then the frames take over.
//!
//! The gyro is the reference here, its own noise and bias errors are far below the errors
//! measured (a few tenths of a degree per second against degrees). Per sample it costs one
//! first-order quaternion step (normalised at the ticks); per tick (8 Hz) about two
//! horizons' comparisons, each two quaternion exponentials and products.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{so3, Real};

use crate::common::{chord2, lowpass_alpha};

/// Time between ticks, s.
pub const TICK: f64 = 0.125;
/// Horizons measured: `TICK * 2^k` for `k < HORIZONS` (0.125, 0.25, 0.5, 1, 2 s).
pub const HORIZONS: usize = 5;
/// Ticks kept: the longest horizon and its start.
const RING: usize = (1 << (HORIZONS - 1)) + 1;
/// Time constant of the low-passed squared errors, s: long against the horizons (so that
/// each holds many comparisons), short against a recording's change of motion.
const ERROR_TAU: f64 = 10.0;
/// Time constant of the mean rate, s.
const MEAN_TAU: f64 = 0.5;
/// The horizon whose error picks the held rate (1 s, `k = 3`): the length of a short fault.
const PICK: usize = 3;

/// A rate held over a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Held {
    /// The last rate before the fault.
    Last,
    /// The mean rate over the last [`MEAN_TAU`].
    Mean,
    /// No rotation.
    Zero,
}

const HELD: [Held; 3] = [Held::Last, Held::Mean, Held::Zero];

/// One tick: its time, the gyro's integrated rotation, the last TRIAD frame (`body_from_triad`)
/// and the two rates a fault would hold.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tick<T: Real> {
    t: f64,
    q: UnitQuaternion<T>,
    frame: Option<Matrix3<T>>,
    last: Vector3<T>,
    mean: Vector3<T>,
}

/// Error curves of one way to bridge: the low-passed squared error (chord) per horizon,
/// rad², and whether it has been measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curve<T: Real> {
    err2: [T; HORIZONS],
    seen: [bool; HORIZONS],
}

impl<T: Real> Curve<T> {
    pub fn new() -> Self {
        Self {
            err2: [T::zero(); HORIZONS],
            seen: [false; HORIZONS],
        }
    }

    fn add(&mut self, k: usize, e2: T, alpha: T) {
        if self.seen[k] {
            self.err2[k] += (e2 - self.err2[k]) * alpha;
        } else {
            self.err2[k] = e2;
            self.seen[k] = true;
        }
    }

    /// Whether every horizon has been measured.
    pub fn complete(&self) -> bool {
        self.seen.iter().all(|&s| s)
    }

    /// The rms error after `t` s, rad: linear between horizons; below the first, a held
    /// rate's error shrinks in proportion to the time (`grows`), the frames' does not (two
    /// frames' noise however close); beyond the last, a held rate's grows in proportion, the
    /// frames' stays.
    pub fn at(&self, t: T, grows: bool) -> T {
        let h = |k: usize| T::lit(TICK * f64::from(1u32 << k));
        let e = |k: usize| self.err2[k].max(T::zero()).sqrt();
        let last = HORIZONS - 1;
        if t <= h(0) {
            return if grows { e(0) * t / h(0) } else { e(0) };
        }
        if t >= h(last) {
            return if grows {
                e(last) * t / h(last)
            } else {
                e(last)
            };
        }
        let mut k = 0;
        while t > h(k + 1) {
            k += 1;
        }
        let f = (t - h(k)) / (h(k + 1) - h(k));
        e(k) + (e(k + 1) - e(k)) * f
    }
}

/// The history: the ticks of the current stretch of healthy samples and the error curves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgeHistory<T: Real> {
    ring: [Option<Tick<T>>; RING],
    /// Index of the newest tick, and ticks since the stretch began.
    head: usize,
    ticks: u32,
    next_tick: Option<f64>,
    /// The gyro's integrated rotation (`start_from_end` from the stretch's start).
    q: UnitQuaternion<T>,
    last: Vector3<T>,
    mean: Option<Vector3<T>>,
    /// Whether a frame came in the stretch (the ticks take the latest one).
    framed: bool,
    held: [Curve<T>; 3],
    frames: Curve<T>,
}

impl<T: Real> BridgeHistory<T> {
    pub fn new() -> Self {
        Self {
            ring: [None; RING],
            head: 0,
            ticks: 0,
            next_tick: None,
            q: UnitQuaternion::identity(),
            last: Vector3::zeros(),
            mean: None,
            framed: false,
            held: [Curve::new(); 3],
            frames: Curve::new(),
        }
    }

    /// Ends the stretch of healthy samples (a fault, a gap): the ticks restart, the curves
    /// stay.
    pub fn interrupt(&mut self) {
        // Nothing followed since the last interruption (or the start): nothing to end (the
        // ring is not cleared again at every sample of a fault).
        if self.next_tick.is_none() {
            return;
        }
        self.ring = [None; RING];
        self.ticks = 0;
        self.next_tick = None;
        self.q = UnitQuaternion::identity();
        self.mean = None;
        self.framed = false;
    }

    /// Follows a healthy sample at `t` (s): its raw rate `w` (rad/s) over `dt` (s), whether
    /// it has a TRIAD frame (`framed`), and the latest frame up to it (`latest`: its own, or
    /// the last before it; read only at a tick, so that no frame is copied per sample).
    #[inline]
    pub fn follow(
        &mut self,
        t: f64,
        w: &Vector3<T>,
        dt: T,
        framed: bool,
        latest: Option<&Matrix3<T>>,
    ) {
        // First order: the rotation over one sample is small; the norm is restored at ticks.
        let h = w * (dt * T::lit(0.5));
        let q = self.q.into_inner() * Quaternion::new(T::one(), h.x, h.y, h.z);
        self.q = UnitQuaternion::new_unchecked(q);
        self.last = *w;
        let a = lowpass_alpha::<T>(dt.to_f64(), MEAN_TAU);
        let mean = self.mean.get_or_insert(*w);
        *mean += (w - *mean) * a;
        self.framed |= framed;
        let next = *self.next_tick.get_or_insert(t);
        if t < next {
            return;
        }
        self.next_tick = Some(next + TICK);
        self.q = UnitQuaternion::new_normalize(self.q.into_inner());
        self.head = (self.head + 1) % RING;
        self.ticks = self.ticks.wrapping_add(1);
        self.ring[self.head] = Some(Tick {
            t,
            q: self.q,
            frame: latest.copied().filter(|_| self.framed),
            last: self.last,
            mean: *mean,
        });
        self.measure();
    }

    /// Compares, for each horizon back from the newest tick, each way to bridge with the gyro.
    fn measure(&mut self) {
        let Some(end) = &self.ring[self.head] else {
            return;
        };
        for k in 0..HORIZONS {
            let back = 1usize << k;
            if self.ticks % (back as u32) != 0 {
                continue;
            }
            let alpha = T::lit(TICK * back as f64 / ERROR_TAU);
            let Some(start) = &self.ring[(self.head + RING - back) % RING] else {
                continue;
            };
            let h = T::lit(end.t - start.t);
            let actual = start.q.inverse() * end.q;
            let back_from_end = actual.inverse();
            for (i, held) in HELD.iter().enumerate() {
                let e2 = match held {
                    Held::Last => chord2(&(back_from_end * so3::exp(&(start.last * h)))),
                    Held::Mean => chord2(&(back_from_end * so3::exp(&(start.mean * h)))),
                    // Holding no rotation errs by the whole rotation.
                    Held::Zero => chord2(&back_from_end),
                };
                self.held[i].add(k, e2, alpha);
            }
            if let (Some(a), Some(b)) = (start.frame, end.frame) {
                // The frames' rotation, `start_from_end` = M_start M_endᵀ, against the gyro's
                // `R`: the error `D = Rᵀ M_start M_endᵀ`, whose chord² is `3 - tr D`, with
                // `tr D` the entrywise product of `R` and `M_start M_endᵀ`.
                let r = actual.to_rotation_matrix().into_inner();
                let trace = r.component_mul(&(a * b.transpose())).sum();
                self.frames
                    .add(k, (T::lit(3.0) - trace).max(T::zero()), alpha);
            }
        }
    }

    /// At a fault's start: the held rate to propagate (rad/s) and its error curve, with the
    /// frames', when every curve has been measured; `None` before.
    pub fn choose(&self) -> Option<(Vector3<T>, Curve<T>, Curve<T>)> {
        if !self.frames.complete() || !self.held.iter().all(Curve::complete) {
            return None;
        }
        let mut i = 0;
        for (j, c) in self.held.iter().enumerate() {
            if c.err2[PICK] < self.held[i].err2[PICK] {
                i = j;
            }
        }
        let rate = match HELD[i] {
            Held::Last => self.last,
            Held::Mean => self.mean.unwrap_or(self.last),
            Held::Zero => Vector3::zeros(),
        };
        Some((rate, self.held[i], self.frames))
    }
}
