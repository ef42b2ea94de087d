//! Trajectories: truth orientation, angular rate and acceleration as functions of time.
//!
//! Every trajectory gives, at any time `t` (s, from 0 to [`Trajectory::duration`]):
//! - `nav_from_body` (Hamilton, nav = ENU);
//! - the body-frame angular rate (rad/s) that is *exactly* the derivative of that
//!   orientation, `dq/dt = q * (0, omega/2)`; each trajectory is written in closed form (or,
//!   for recorded tracks, with piecewise-constant rate), so integrating the rate reproduces
//!   the orientation (tested);
//! - the kinematic linear acceleration in the nav frame (m/s²), from which
//!   [`TruthState::specific_force`] gives the body-frame specific force for a gravity.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use triaid_measurement::so3;

use crate::error_model::SensorRng;
use crate::recording::Record;
use triaid_measurement::Real;

/// The true motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthState {
    /// Orientation, body to nav (ENU).
    pub nav_from_body: UnitQuaternion<f64>,
    /// Angular rate of the body relative to the nav frame, body frame, rad/s.
    pub angular_rate: Vector3<f64>,
    /// Kinematic acceleration of the body, nav frame, m/s² (zero at rest).
    pub linear_accel: Vector3<f64>,
}

impl TruthState {
    /// At rest with orientation `q`.
    pub fn at_rest(q: UnitQuaternion<f64>) -> Self {
        Self {
            nav_from_body: q,
            angular_rate: Vector3::zeros(),
            linear_accel: Vector3::zeros(),
        }
    }

    /// Specific force in the body frame, m/s²: `R^T (a + g e_z)` for gravity magnitude
    /// `gravity` (m/s²) acting along −z (ENU).
    pub fn specific_force(&self, gravity: f64) -> Vector3<f64> {
        self.nav_from_body
            .inverse_transform_vector(&(self.linear_accel + Vector3::new(0.0, 0.0, gravity)))
    }
}

/// A motion over time.
pub trait Trajectory {
    /// The truth at time `t`, s (clamped to `[0, duration]` where a trajectory has an end).
    fn state(&self, t: f64) -> TruthState;
    /// Duration, s (`f64::INFINITY` for unbounded motions).
    fn duration(&self) -> f64;
}

impl<T: Trajectory + ?Sized> Trajectory for Box<T> {
    fn state(&self, t: f64) -> TruthState {
        (**self).state(t)
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
}

/// At rest in one orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Static {
    /// Orientation, body to nav.
    pub nav_from_body: UnitQuaternion<f64>,
    /// Duration, s.
    pub duration: f64,
}

impl Trajectory for Static {
    fn state(&self, _t: f64) -> TruthState {
        TruthState::at_rest(self.nav_from_body)
    }
    fn duration(&self) -> f64 {
        self.duration
    }
}

/// Constant body-frame rate from an initial orientation: `q(t) = q0 * Exp(omega t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstantRate {
    /// Orientation at t = 0, body to nav.
    pub initial: UnitQuaternion<f64>,
    /// Body-frame rate, rad/s.
    pub rate: Vector3<f64>,
    /// Duration, s.
    pub duration: f64,
}

impl Trajectory for ConstantRate {
    fn state(&self, t: f64) -> TruthState {
        TruthState {
            nav_from_body: self.initial * so3::exp(&(self.rate * t)),
            angular_rate: self.rate,
            linear_accel: Vector3::zeros(),
        }
    }
    fn duration(&self) -> f64 {
        self.duration
    }
}

/// The paper's ramp (Zhu et al. 2018, §3, Fig. 3): rotation about a fixed body axis whose
/// increment per sample grows by `step` (0.01 deg) every sample, from 0 up to `max_increment`
/// (5 deg), then stays there. Increment `n` (n = 1, 2, ...) over `((n-1) dt, n dt]` is
/// `min((n-1) step, max_increment)`; within a sample the rate is constant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ramp {
    /// Orientation at t = 0.
    pub initial: UnitQuaternion<f64>,
    /// Rotation axis, body frame (normalised on use).
    pub axis: Vector3<f64>,
    /// Growth of the increment per sample, rad (paper: 0.01 deg).
    pub step: f64,
    /// Largest increment, rad (paper: 5 deg).
    pub max_increment: f64,
    /// Sample period, s.
    pub dt: f64,
    /// Duration, s.
    pub duration: f64,
}

impl Ramp {
    /// The paper's ramp about body `z` at `rate_hz`, lasting until the increment has reached
    /// 5 deg (501 samples).
    pub fn paper(rate_hz: f64) -> Self {
        let step = 0.01f64.to_radians();
        let max = 5f64.to_radians();
        let dt = 1.0 / rate_hz;
        Self {
            initial: UnitQuaternion::identity(),
            axis: Vector3::z(),
            step,
            max_increment: max,
            dt,
            duration: 501.0 * dt,
        }
    }

    /// Increment of sample `n` (1-based), rad.
    pub fn increment(&self, n: u64) -> f64 {
        (n.saturating_sub(1) as f64 * self.step).min(self.max_increment)
    }

    /// Sum of the first `m` increments, rad, in closed form.
    fn angle_after(&self, m: u64) -> f64 {
        // Increments (i-1) step for i <= k + 1 where k = floor(max/step), then max.
        let k = (self.max_increment / self.step).floor() as u64;
        let ramp_n = m.min(k + 1);
        let ramp_sum = self.step * (ramp_n as f64) * (ramp_n as f64 - 1.0) / 2.0;
        ramp_sum + (m - ramp_n) as f64 * self.max_increment
    }
}

impl Trajectory for Ramp {
    fn state(&self, t: f64) -> TruthState {
        let t = t.clamp(0.0, self.duration);
        let axis = self.axis.try_normalize(0.0).unwrap_or_else(Vector3::z);
        let x = t / self.dt;
        let full = x.floor().max(0.0) as u64;
        let frac = x - full as f64;
        // t lies in sample interval n = full + 1 (for frac > 0).
        let inc = self.increment(full + 1);
        let angle = self.angle_after(full) + inc * frac;
        TruthState {
            nav_from_body: self.initial * so3::exp(&(axis * angle)),
            angular_rate: axis * (inc / self.dt),
            linear_accel: Vector3::zeros(),
        }
    }
    fn duration(&self) -> f64 {
        self.duration
    }
}

/// The right Jacobian of SO(3): for `q(t) = Exp(phi(t))`, the body rate is
/// `omega = Jr(phi) * dphi/dt`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let th2 = phi.norm_squared();
    let th = th2.sqrt();
    let k = phi.cross_matrix();
    let (a, b) = if th < 1e-4 {
        (0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0)
    } else {
        ((1.0 - th.cos()) / th2, (th - th.sin()) / (th2 * th))
    };
    Matrix3::identity() - k * a + k * k * b
}

/// One sinusoid `amplitude * sin(2 pi f t + phase)` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Tone {
    amplitude: Vector3<f64>,
    frequency_hz: Vector3<f64>,
    phase: Vector3<f64>,
}

/// Smooth random rotation and translation, band-limited: the rotation vector
/// `phi(t) = sum_i a_i sin(2 pi f_i t + p_i)` (per axis, `f_i` uniform in
/// `(0, bandwidth_hz]`) gives `q(t) = q0 * Exp(phi(t))`, plus a heading drift
/// `Rz(yaw_rate t)` on the nav side; the position is a similar sum, so the acceleration is
/// band-limited too. Drawn from a seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmoothRandom {
    initial: UnitQuaternion<f64>,
    yaw_rate: f64,
    rotation: Vec<Tone>,
    translation: Vec<Tone>,
    duration: f64,
}

/// Settings of [`SmoothRandom`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmoothRandomConfig {
    /// Highest frequency, Hz. Default 1 Hz.
    pub bandwidth_hz: f64,
    /// Standard deviation of each rotation-vector component over time, rad. Default 0.5.
    pub angle_std: f64,
    /// Heading drift rate about nav z, rad/s. Default 0.2.
    pub yaw_rate: f64,
    /// Standard deviation of each acceleration component over time, m/s². Default 1.
    pub accel_std: f64,
    /// Sinusoids per axis. Default 6.
    pub components: usize,
    /// Duration, s. Default 60.
    pub duration: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for SmoothRandomConfig {
    fn default() -> Self {
        Self {
            bandwidth_hz: 1.0,
            angle_std: 0.5,
            yaw_rate: 0.2,
            accel_std: 1.0,
            components: 6,
            duration: 60.0,
            seed: 1,
        }
    }
}

impl SmoothRandom {
    /// Draws a motion.
    pub fn new(config: &SmoothRandomConfig) -> Self {
        let mut rng = SensorRng::new(config.seed, 0x7261_6e64);
        let n = config.components.max(1);
        // Each tone's amplitude ~ N(0, s²) with s² = 2 std² / n so the sum's variance
        // (sum of a²/2) is std² on average.
        let mut tones = |std: f64| -> Vec<Tone> {
            (0..n)
                .map(|_| {
                    let s = (2.0 / n as f64).sqrt() * std;
                    let mut f = Vector3::zeros();
                    let mut p = Vector3::zeros();
                    for k in 0..3 {
                        f[k] = config.bandwidth_hz * (1.0 - rng.uniform()).max(1e-3);
                        p[k] = std::f64::consts::TAU * rng.uniform();
                    }
                    Tone {
                        amplitude: rng.normal3() * s,
                        frequency_hz: f,
                        phase: p,
                    }
                })
                .collect()
        };
        let rotation = tones(config.angle_std);
        // Acceleration amplitude b (2 pi f)² -> position amplitude b.
        let translation = tones(config.accel_std);
        Self {
            initial: UnitQuaternion::identity(),
            yaw_rate: config.yaw_rate,
            rotation,
            translation,
            duration: config.duration,
        }
    }

    /// This motion's rotation with its translation replaced by one sinusoid of acceleration
    /// per nav axis, `amplitude` m/s² at `periods` s (phases drawn from `seed`): a slow,
    /// large back-and-forth motion, which an accelerometer low-pass of a few seconds keeps a
    /// good part of.
    pub fn with_sinusoidal_acceleration(
        mut self,
        amplitude: f64,
        periods: [f64; 3],
        seed: u64,
    ) -> Self {
        let mut rng = SensorRng::new(seed, 0x6261_636b);
        self.translation = vec![Tone {
            amplitude: Vector3::repeat(amplitude),
            frequency_hz: Vector3::from_fn(|k, _| 1.0 / periods[k]),
            phase: Vector3::from_fn(|_, _| std::f64::consts::TAU * rng.uniform()),
        }];
        self
    }

    fn phi(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let mut v = Vector3::zeros();
        let mut d = Vector3::zeros();
        for tone in &self.rotation {
            for k in 0..3 {
                let w = std::f64::consts::TAU * tone.frequency_hz[k];
                let (s, c) = (w * t + tone.phase[k]).sin_cos();
                v[k] += tone.amplitude[k] * s;
                d[k] += tone.amplitude[k] * w * c;
            }
        }
        (v, d)
    }
}

impl Trajectory for SmoothRandom {
    fn state(&self, t: f64) -> TruthState {
        let (phi, dphi) = self.phi(t);
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rate * t);
        let b = self.initial * so3::exp(&phi);
        // q = Rz(yaw) * B: body rate = B^T (yaw rate e_z) + omega_B.
        let omega_b = right_jacobian(&phi) * dphi;
        let omega = b.inverse_transform_vector(&Vector3::new(0.0, 0.0, self.yaw_rate)) + omega_b;
        let mut a = Vector3::zeros();
        for tone in &self.translation {
            for k in 0..3 {
                let w = std::f64::consts::TAU * tone.frequency_hz[k];
                // The tone is the acceleration itself: a = amplitude sin(w t + p).
                a[k] += tone.amplitude[k] * (w * t + tone.phase[k]).sin();
            }
        }
        TruthState {
            nav_from_body: yaw * b,
            angular_rate: omega,
            linear_accel: a,
        }
    }
    fn duration(&self) -> f64 {
        self.duration
    }
}

/// A scalar channel made of C¹ pieces: between knots `(t_i, v_i)` and `(t_{i+1}, v_{i+1})`
/// the value follows the smoothstep `v_i + (v_{i+1} - v_i) s(u)`, `s(u) = 3u² - 2u³`; before the
/// first knot and after the last the value is held. Value, derivative, second derivative and
/// integral are exact. `Default`: no knots, the value 0 throughout.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SmoothProfile {
    /// Knots `(time s, value)`, times strictly increasing.
    pub knots: Vec<(f64, f64)>,
}

impl SmoothProfile {
    /// `(value, first derivative, second derivative)` at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let k = &self.knots;
        let Some(&(t0, v0)) = k.first() else {
            return (0.0, 0.0, 0.0);
        };
        if t <= t0 {
            return (v0, 0.0, 0.0);
        }
        for w in k.windows(2) {
            let ((ta, va), (tb, vb)) = (w[0], w[1]);
            if t <= tb {
                let h = tb - ta;
                let u = (t - ta) / h;
                let dv = vb - va;
                return (
                    va + dv * (3.0 * u * u - 2.0 * u * u * u),
                    dv * (6.0 * u - 6.0 * u * u) / h,
                    dv * (6.0 - 12.0 * u) / (h * h),
                );
            }
        }
        (k[k.len() - 1].1, 0.0, 0.0)
    }

    /// `integral_0^t value dt'`, assuming the first knot is at or after 0.
    pub fn integral(&self, t: f64) -> f64 {
        let k = &self.knots;
        let Some(&(t0, v0)) = k.first() else {
            return 0.0;
        };
        let mut acc = v0 * t.min(t0).max(0.0);
        if t <= t0 {
            return acc;
        }
        for w in k.windows(2) {
            let ((ta, va), (tb, vb)) = (w[0], w[1]);
            let h = tb - ta;
            let te = t.min(tb);
            let u = (te - ta) / h;
            // integral of s from 0 to u is u³ - u⁴/2.
            acc += h * (va * u + (vb - va) * (u * u * u - 0.5 * u * u * u * u));
            if t <= tb {
                return acc;
            }
        }
        acc + k[k.len() - 1].1 * (t - k[k.len() - 1].0)
    }
}

/// Aircraft-like flight: stand, take-off roll, rotation and climb, level-off, coordinated
/// turns, level flight.
///
/// The aircraft flies along its body x axis (no angle of attack or sideslip): the flight path
/// angle equals the pitch, the velocity is `V (cos g cos psi, cos g sin psi, -sin g)` in NED.
/// The bank angle is that of a coordinated turn, `atan(V psi' / g0)`, so in a level turn the
/// specific force has no lateral component. Aircraft body axes are forward-right-down; the
/// project body frame is reached by π about x (forward-left-up), the same mounting as the
/// AH100B default, so the simulated module sits level in the aircraft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// Airspeed, m/s.
    pub speed: SmoothProfile,
    /// Pitch = flight path angle, rad.
    pub pitch: SmoothProfile,
    /// Heading rate (clockwise from north, NED yaw rate), rad/s.
    pub yaw_rate: SmoothProfile,
    /// Roll added to the coordinated bank about the forward axis, rad (an aileron roll: a
    /// knot at 0 and one at 2π a second later). Default none.
    #[serde(default)]
    pub roll: SmoothProfile,
    /// Heading at t = 0, rad clockwise from north.
    pub initial_heading: f64,
    /// Gravity used for the coordinated bank, m/s².
    pub gravity: f64,
    /// Duration, s.
    pub duration: f64,
}

impl Default for Flight {
    /// 0-5 s stand; 5-30 s take-off roll to 40 m/s; 30-35 s rotate to 8° and climb; 60-65 s
    /// level off; 70-75 s roll into a 3°/s right turn, hold to 100 s, roll out by 105 s;
    /// level to 120 s; 120-125 s into a 4°/s left turn, out by 155 s; level to 180 s.
    fn default() -> Self {
        let d = std::f64::consts::PI / 180.0;
        Self {
            speed: SmoothProfile {
                knots: vec![(5.0, 0.0), (30.0, 40.0), (60.0, 45.0)],
            },
            pitch: SmoothProfile {
                knots: vec![(30.0, 0.0), (35.0, 8.0 * d), (60.0, 8.0 * d), (65.0, 0.0)],
            },
            yaw_rate: SmoothProfile {
                knots: vec![
                    (70.0, 0.0),
                    (75.0, 3.0 * d),
                    (100.0, 3.0 * d),
                    (105.0, 0.0),
                    (120.0, 0.0),
                    (125.0, -4.0 * d),
                    (150.0, -4.0 * d),
                    (155.0, 0.0),
                ],
            },
            roll: SmoothProfile::default(),
            initial_heading: 30.0 * d,
            gravity: crate::params::STANDARD_GRAVITY,
            duration: 180.0,
        }
    }
}

impl Trajectory for Flight {
    fn state(&self, t: f64) -> TruthState {
        let (v, dv, _) = self.speed.eval(t);
        let (th, dth, _) = self.pitch.eval(t);
        let (r, dr, _) = self.yaw_rate.eval(t);
        let psi = self.initial_heading + self.yaw_rate.integral(t);
        // Coordinated bank phi = atan(c), c = V psi' / g.
        let c = v * r / self.gravity;
        let (roll, droll, _) = self.roll.eval(t);
        let phi = c.atan() + roll;
        let dphi = (dv * r + v * dr) / self.gravity / (1.0 + c * c) + droll;
        let ned_from_frd = UnitQuaternion::from_euler_angles(phi, th, psi);
        // Euler rates to FRD body rates (ZYX).
        let (sp, cp) = phi.sin_cos();
        let (st, ct) = th.sin_cos();
        let p = dphi - r * st;
        let q = dth * cp + r * sp * ct;
        let rr = -dth * sp + r * cp * ct;
        // Acceleration, NED: d/dt (V u(psi, theta)).
        let (spsi, cpsi) = psi.sin_cos();
        let u = Vector3::new(ct * cpsi, ct * spsi, -st);
        let du_dpsi = Vector3::new(-ct * spsi, ct * cpsi, 0.0);
        let du_dth = Vector3::new(-st * cpsi, -st * spsi, -ct);
        let a_ned = u * dv + (du_dpsi * r + du_dth * dth) * v;
        let enu_from_ned = triaid_measurement::frames::ned_from_enu::<f64>();
        let frd_from_body =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        TruthState {
            nav_from_body: enu_from_ned * ned_from_frd * frd_from_body,
            angular_rate: Vector3::new(p, -q, -rr),
            linear_accel: Vector3::new(a_ned.y, a_ned.x, -a_ned.z),
        }
    }
    fn duration(&self) -> f64 {
        self.duration
    }
}

/// Replay of a recorded truth track (e.g. a BROAD trial): between consecutive known
/// orientations the body rotates at the constant rate `Log(q_k^-1 q_{k+1}) / (t_{k+1} - t_k)`
/// (so the track is reproduced exactly by integrating the rate); gaps in the truth are
/// bridged the same way. The linear acceleration is zero (the recordings carry no position).
/// Time is shifted so that the first known orientation is at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    times: Vec<f64>,
    attitudes: Vec<UnitQuaternion<f64>>,
    rates: Vec<Vector3<f64>>,
}

impl Replay {
    /// From `(time s, nav_from_body)` pairs; times must increase strictly (pairs that do not
    /// are skipped). Returns `None` with fewer than one pair.
    pub fn new(track: impl IntoIterator<Item = (f64, UnitQuaternion<f64>)>) -> Option<Self> {
        let mut times = Vec::new();
        let mut attitudes = Vec::new();
        for (t, q) in track {
            if !t.is_finite() || times.last().is_some_and(|&l| t <= l) {
                continue;
            }
            times.push(t);
            attitudes.push(q);
        }
        let t0 = *times.first()?;
        for t in &mut times {
            *t -= t0;
        }
        let rates = (0..times.len().saturating_sub(1))
            .map(|k| {
                so3::log(&(attitudes[k].inverse() * attitudes[k + 1])) / (times[k + 1] - times[k])
            })
            .collect();
        Some(Self {
            times,
            attitudes,
            rates,
        })
    }

    /// From recording records with truth (records without truth are skipped).
    pub fn from_records<T: Real>(records: &[Record<T>]) -> Option<Self> {
        Self::new(records.iter().filter_map(|r| {
            r.truth.map(|q| {
                let q = q.into_inner();
                (
                    r.sample.t,
                    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        q.w.to_f64(),
                        q.i.to_f64(),
                        q.j.to_f64(),
                        q.k.to_f64(),
                    )),
                )
            })
        }))
    }
}

impl Trajectory for Replay {
    fn state(&self, t: f64) -> TruthState {
        let n = self.times.len();
        let t = t.clamp(0.0, self.times[n - 1]);
        if n == 1 {
            return TruthState::at_rest(self.attitudes[0]);
        }
        // Interval k with times[k] <= t < times[k+1] (the last interval includes its end).
        let k = match self.times.partition_point(|&x| x <= t) {
            0 => 0,
            i => (i - 1).min(n - 2),
        };
        let w = self.rates[k];
        TruthState {
            nav_from_body: self.attitudes[k] * so3::exp(&(w * (t - self.times[k]))),
            angular_rate: w,
            linear_accel: Vector3::zeros(),
        }
    }
    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates the truth rate with the midpoint exponential rule and returns the largest
    /// attitude error against the trajectory's own orientation, rad.
    fn integration_error(tr: &dyn Trajectory, h: f64, end: f64) -> f64 {
        let mut q = tr.state(0.0).nav_from_body;
        let mut t = 0.0;
        let mut worst = 0.0f64;
        while t + h <= end + 1e-12 {
            let w = tr.state(t + 0.5 * h).angular_rate;
            q *= so3::exp(&(w * h));
            t += h;
            worst = worst.max(q.angle_to(&tr.state(t).nav_from_body));
        }
        worst
    }

    #[test]
    fn truth_rate_integrates_to_truth_attitude() {
        let cr = ConstantRate {
            initial: UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
            rate: Vector3::new(0.5, -1.0, 2.0),
            duration: 10.0,
        };
        // Constant rate: the midpoint rule is exact.
        assert!(integration_error(&cr, 1e-3, 10.0) < 1e-9);
        // Smooth motions: the midpoint rule's global error is O(h²), so a consistent rate
        // gives a small error that falls about fourfold when h is halved; an inconsistent
        // one (wrong frame, missing Jacobian) gives an error of order 0.1 rad that does not
        // fall with h.
        let sr = SmoothRandom::new(&SmoothRandomConfig::default());
        let fl = Flight::default();
        // The rotation is the motion's own whatever its translation.
        let swung = SmoothRandom::new(&SmoothRandomConfig::default()).with_sinusoidal_acceleration(
            2.0,
            [3.7, 5.3, 4.4],
            1,
        );
        for k in 0..50 {
            let t = k as f64 * 0.7;
            assert_eq!(swung.state(t).nav_from_body, sr.state(t).nav_from_body);
        }
        // An aileron roll in the climb: a full turn about the forward axis in 1.5 s.
        let rolling = Flight {
            roll: SmoothProfile {
                knots: vec![(40.0, 0.0), (41.5, 2.0 * std::f64::consts::PI)],
            },
            ..Flight::default()
        };
        // The smoothstep's peak rate is 1.5 times the mean: 360 deg/s.
        let peak = (0..150)
            .map(|k| rolling.state(40.0 + k as f64 * 0.01).angular_rate.norm())
            .fold(0.0, f64::max);
        assert!(
            (peak.to_degrees() - 360.0).abs() < 1.0,
            "{}",
            peak.to_degrees()
        );
        for (name, tr, end) in [
            ("smooth", &sr as &dyn Trajectory, 30.0),
            ("flight", &fl, fl.duration),
            ("rolling flight", &rolling, 60.0),
        ] {
            let e1 = integration_error(tr, 2e-3, end);
            let e2 = integration_error(tr, 1e-3, end);
            assert!(e2 < 1e-4, "{name}: {e2}");
            assert!(
                e2 < e1 / 3.0 || e2 < 1e-9,
                "{name}: {e1} -> {e2} is not O(h²)"
            );
        }
        // Ramp: piecewise-constant rate; with a step that divides the sample period, the
        // midpoint samples never straddle a rate change, so integration is exact to rounding.
        let rp = Ramp::paper(100.0);
        let e = integration_error(&rp, 1e-3, rp.duration);
        assert!(e < 1e-9, "ramp {e}");
        // Replay, also piecewise constant.
        let track: Vec<_> = (0..200)
            .map(|k| {
                let t = k as f64 * 0.01;
                (t + 5.0, sr.state(t).nav_from_body)
            })
            .collect();
        let rep = Replay::new(track.clone()).unwrap();
        let e = integration_error(&rep, 1e-3, rep.duration());
        assert!(e < 1e-9, "replay {e}");
        for (t, q) in &track {
            assert!(rep.state(t - 5.0).nav_from_body.angle_to(q) < 1e-12);
        }
    }

    #[test]
    fn ramp_increments_follow_the_paper() {
        let rp = Ramp::paper(100.0);
        let d = |a: f64, b: f64| {
            rp.state(b)
                .nav_from_body
                .angle_to(&rp.state(a).nav_from_body)
        };
        // Increment n = 2 is 0.01 deg, n = 101 is 1 deg, n >= 501 is 5 deg.
        assert!((d(0.01, 0.02).to_degrees() - 0.01).abs() < 1e-9);
        assert!((d(1.00, 1.01).to_degrees() - 1.0).abs() < 1e-9);
        assert!((d(5.00, 5.01).to_degrees() - 5.0).abs() < 1e-9);
        assert_eq!(rp.increment(1), 0.0);
        assert!((rp.increment(10_000) - 5f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn flight_turns_are_coordinated_and_climb_is_up() {
        let fl = Flight::default();
        let g = fl.gravity;
        // Mid-turn (level): specific force has no lateral (body y) component and is larger
        // than g (load factor 1/cos(bank)).
        let s = fl.state(90.0);
        let f = s.specific_force(g);
        assert!(f.y.abs() < 1e-9, "{f}");
        assert!(f.norm() > g);
        // Body rate about body z matches the heading rate component.
        // Take-off roll: acceleration forward, no rotation.
        let s = fl.state(15.0);
        assert!(s.angular_rate.norm() < 1e-12 && s.linear_accel.norm() > 0.5);
        // During climb the nav velocity has an upward component: check through the
        // acceleration at the start of rotation (pitching up, the path bends upward).
        let s = fl.state(32.5);
        assert!(s.linear_accel.z > 0.0);
        // At rest before take-off: specific force is +g along body z (level, FLU body).
        let f = fl.state(1.0).specific_force(g);
        assert!((f - Vector3::new(0.0, 0.0, g)).norm() < 1e-9);
    }

    #[test]
    fn smooth_profile_integral_matches_quadrature() {
        let p = SmoothProfile {
            knots: vec![(1.0, 2.0), (3.0, -1.0), (4.0, 0.5)],
        };
        let mut acc = 0.0;
        let h = 1e-4;
        let mut t = 0.0;
        while t < 5.0 - 1e-12 {
            acc += p.eval(t + 0.5 * h).0 * h;
            t += h;
        }
        assert!((acc - p.integral(5.0)).abs() < 1e-6);
    }
}
