//! A small IMU simulation for the filter tests (the `sensors` crate is not a dependency of
//! `filter`): smooth random rotation, white sensor noise, constant gyro bias and scale-factor
//! error, no linear acceleration unless asked for.
#![allow(dead_code)]

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use triaid_filter::eskf::EskfConfig;
use triaid_filter::measurement::{ImuSample, VectorNoise};
use triaid_filter::{FrameComponents, Variant};

/// Sensor figures of the simulation (close to the BROAD IMU).
#[derive(Clone, Copy, Debug)]
pub struct Sensors {
    /// Sample period, s.
    pub dt: f64,
    /// Relative timestamp jitter (uniform, ± this fraction of dt).
    pub jitter: f64,
    /// Gyro white noise density, rad/s/√Hz.
    pub gyro_density: f64,
    /// Gyro bias, rad/s, body frame.
    pub bias: Vector3<f64>,
    /// Gyro scale-factor error per axis, unitless: the gyro reads `(1 + scale) ⊙ omega +
    /// bias + noise`.
    pub scale: Vector3<f64>,
    /// Accelerometer noise std per axis, m/s².
    pub accel_std: f64,
    /// Accelerometer bias, m/s², body frame.
    pub accel_bias: Vector3<f64>,
    /// Magnetometer noise std per axis, µT.
    pub mag_std: f64,
    /// Gravity, m/s².
    pub g: f64,
    /// Earth field, nav frame (ENU), µT.
    pub field: Vector3<f64>,
    /// Amplitude of each rate component, rad/s.
    pub rate_amplitude: f64,
    /// Residual hard iron: a constant field in the body frame, µT.
    pub hard_iron: Vector3<f64>,
}

impl Default for Sensors {
    fn default() -> Self {
        let dip = 68f64.to_radians();
        Self {
            dt: 0.01,
            jitter: 0.0,
            gyro_density: 1e-4,
            bias: Vector3::zeros(),
            scale: Vector3::zeros(),
            accel_std: 0.05,
            accel_bias: Vector3::zeros(),
            mag_std: 0.7,
            g: 9.81,
            field: Vector3::new(0.0, dip.cos(), -dip.sin()) * 45.0,
            rate_amplitude: 1.0,
            hard_iron: Vector3::zeros(),
        }
    }
}

/// One simulated step: the sample and the true orientation at its time.
pub struct Step {
    pub sample: ImuSample<f64>,
    pub truth: UnitQuaternion<f64>,
}

/// A deterministic simulation run.
pub struct Sim {
    pub s: Sensors,
    rng: StdRng,
    t: f64,
    q: UnitQuaternion<f64>,
    freq: [f64; 3],
    phase: [f64; 3],
    /// Extra magnetic field in the nav frame, µT, as a function of time.
    pub disturbance: fn(f64) -> Vector3<f64>,
    /// Extra magnetic field in the body frame (carried by the sensor), µT, as a function of
    /// time.
    pub carried: fn(f64) -> Vector3<f64>,
    /// Factor on the rate as a function of time (1: the smooth random rotation throughout;
    /// 0: at rest).
    pub envelope: fn(f64) -> f64,
    /// The body rate as a function of time, rad/s, instead of the smooth random rotation
    /// (the envelope still applies).
    pub rate: Option<fn(f64) -> Vector3<f64>>,
    /// Steps by which the magnetometer lags the other sensors (its value is that of the
    /// attitude this many steps earlier), and the attitudes it needs.
    pub mag_lag: usize,
    past: std::collections::VecDeque<UnitQuaternion<f64>>,
}

fn no_disturbance(_: f64) -> Vector3<f64> {
    Vector3::zeros()
}

fn always_moving(_: f64) -> f64 {
    1.0
}

impl Sim {
    pub fn new(s: Sensors, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let q = UnitQuaternion::from_euler_angles(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-3.0..3.0),
        );
        let freq = [
            rng.gen_range(0.1..0.5),
            rng.gen_range(0.1..0.5),
            rng.gen_range(0.1..0.5),
        ];
        let phase = [
            rng.gen_range(0.0..6.3),
            rng.gen_range(0.0..6.3),
            rng.gen_range(0.0..6.3),
        ];
        Self {
            s,
            rng,
            t: 0.0,
            q,
            freq,
            phase,
            disturbance: no_disturbance,
            carried: no_disturbance,
            envelope: always_moving,
            rate: None,
            mag_lag: 0,
            past: std::collections::VecDeque::new(),
        }
    }

    /// The same run from the attitude `q` (nav from body) instead of a random one.
    pub fn starting_at(mut self, q: UnitQuaternion<f64>) -> Self {
        self.q = q;
        self
    }

    fn rate(&self, t: f64) -> Vector3<f64> {
        if let Some(rate) = self.rate {
            return rate(t) * (self.envelope)(t);
        }
        let a = self.s.rate_amplitude * (self.envelope)(t);
        Vector3::from_fn(|i, _| {
            a * (std::f64::consts::TAU * self.freq[i] * t + self.phase[i]).sin()
        })
    }

    fn noise(&mut self, std: f64) -> Vector3<f64> {
        let n = Normal::new(0.0, std.max(1e-300)).expect("valid std");
        Vector3::from_fn(|_, _| n.sample(&mut self.rng))
    }

    fn step_inner(&mut self) -> Step {
        let omega = self.rate(self.t);
        let gyro_std = self.s.gyro_density / self.s.dt.sqrt();
        let gyro = omega + omega.component_mul(&self.s.scale) + self.s.bias + self.noise(gyro_std);
        let up_body = self.q.inverse_transform_vector(&Vector3::z()) * self.s.g;
        let accel = up_body + self.s.accel_bias + self.noise(self.s.accel_std);
        let field = self.s.field + (self.disturbance)(self.t);
        self.past.push_back(self.q);
        while self.past.len() > self.mag_lag + 1 {
            self.past.pop_front();
        }
        let q_mag = self.past[0];
        let mag = q_mag.inverse_transform_vector(&field)
            + (self.carried)(self.t)
            + self.s.hard_iron
            + self.noise(self.s.mag_std);
        Step {
            sample: ImuSample::new(self.t, gyro, accel, Some(mag)),
            truth: self.q,
        }
    }

    /// Advances time and the truth by one (possibly jittered) step and returns that sample.
    pub fn advance(&mut self) -> Step {
        let j = if self.s.jitter > 0.0 {
            self.rng.gen_range(-self.s.jitter..self.s.jitter)
        } else {
            0.0
        };
        let dt = self.s.dt * (1.0 + j);
        self.t += dt;
        let omega = self.rate(self.t);
        self.q *= UnitQuaternion::from_scaled_axis(omega * dt);
        self.q = UnitQuaternion::new_normalize(self.q.into_inner());
        self.step_inner()
    }

    /// Current simulation time, s.
    pub fn advance_time(&self) -> f64 {
        self.t
    }

    /// The sample at the current time without advancing (use once, for t = 0).
    pub fn first(&mut self) -> Step {
        self.step_inner()
    }
}

/// The default ESKF configuration of `variant` with its noise figures set to the simulation's
/// (what a user with a calibrated sensor would do); everything else stays at its default.
pub fn eskf_config(variant: Variant, s: &Sensors) -> EskfConfig<f64> {
    let mut c = variant.eskf_config::<f64>().expect("an ESKF variant");
    // The magnetometer is split between the heading observation and the frames only when the
    // frames are fused (as the presets split it).
    let frames_fused = c.triaid.is_some_and(|t| t.fused());
    let split = if frames_fused && c.heading.is_some() {
        2f64.sqrt()
    } else {
        1.0
    };
    c.gyro.noise_density = s.gyro_density;
    c.bias_random_walk = 1e-7;
    // The simulated gyro has no scale-factor or misalignment error.
    c.gyro_rate_noise = 0.0;
    c.initial_bias_std = 1f64.to_radians();
    c.anchor_heading_std = 0.0;
    // The ESKF's magnetometer noise is a fraction of the field norm (it measures the field
    // in units of its first value's norm, here the simulated field's to the noise).
    let mag_rel = s.mag_std / s.field.norm();
    c.init.accel_noise = VectorNoise::white(s.accel_std);
    c.init.mag_noise = VectorNoise::white(mag_rel);
    if let Some(t) = c.triaid.as_mut() {
        t.triad.accel_noise = VectorNoise::white(s.accel_std);
        t.triad.mag_noise = VectorNoise::white(mag_rel);
        // Where the frames are the only tilt reference, the reported covariance covers the
        // accelerometer's bias and acceleration in them, as the gravity observation's (below).
        t.residual_bias = s.accel_bias.norm() / 3f64.sqrt();
        t.report_acceleration = false;
    }
    if let Some(h) = c.heading.as_mut() {
        h.mag_noise_relative = mag_rel * split;
        h.noise_floor = 0.0;
        // The simulated field is the same everywhere (unless a test disturbs it): no spread
        // of its direction to report.
        h.report_field_spread = false;
    }
    if let Some(cf) = c.carried_field.as_mut() {
        cf.noise_relative = mag_rel;
    }
    // The accelerometer is split between gravity and the frames only when the frames fuse
    // their tilt too.
    let frames_tilt = c
        .triaid
        .is_some_and(|t| t.components == FrameComponents::All);
    if let Some(g) = c.gravity.as_mut() {
        g.noise_std = s.accel_std / s.g * if frames_tilt { split } else { 1.0 };
        // The residual bias the reported covariance covers: the simulated one's size (none
        // unless a test gives one).
        g.residual_bias = s.accel_bias.norm() / 3f64.sqrt();
        // The simulated accelerometer has no linear acceleration (unless a test gives one):
        // none to report. (Reported, the norm's shrink while the early bias error spreads
        // the low-passed samples adds about a quarter to the tilt variance at 30 s, which
        // the bias covariance already covers: NEES 2.76 -> 2.23 on `attitude_nees_is_consistent`.)
        g.report_acceleration = false;
        // Nor a rate error in the low-pass beyond the simulated gyro's scale error (none
        // unless a test gives one).
        g.rate_error = s.scale.abs().max();
        // The simulated sensors are sampled together: no timing between them to report.
        g.timing = 0.0;
    }
    c
}

/// BROAD's inclination error, rad: the angle between the true and estimated up directions.
pub fn inclination_error(est: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> f64 {
    let e = est * truth.inverse();
    2.0 * (e.w * e.w + e.k * e.k).sqrt().min(1.0).acos()
}

/// Body-frame attitude error `Log(est⁻¹ truth)`, rad.
pub fn attitude_error(est: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> Vector3<f64> {
    (est.inverse() * truth).scaled_axis()
}

/// What a filter reports after any sample, taken or refused: a finite unit attitude, a finite
/// covariance with a positive diagonal and a finite gyro bias (each where it has one). The
/// failure names the variant `v`, the sample `k` and the value.
pub fn check_estimate<T: triaid_filter::measurement::Real>(
    f: &triaid_filter::AnyFilter<T>,
    v: Variant,
    k: usize,
) -> Result<(), String> {
    use triaid_filter::AttitudeFilter;
    let finite = |x: &T| x.is_finite();
    if let Some(q) = f.nav_from_body() {
        if !q.coords.iter().all(finite) {
            return Err(format!("{v}: quaternion at {k}: {q:?}"));
        }
        let n = q.coords.norm().to_f64();
        if (n - 1.0).abs() >= 1e-4 {
            return Err(format!("{v}: |q| = {n} at {k}"));
        }
    }
    if let Some(p) = f.attitude_covariance() {
        if !p.iter().all(finite) || !p.diagonal().iter().all(|&x| x > T::zero()) {
            return Err(format!("{v}: covariance at {k}: {p:?}"));
        }
    }
    if let Some(b) = f.gyro_bias() {
        if !b.iter().all(finite) {
            return Err(format!("{v}: bias at {k}: {b:?}"));
        }
    }
    Ok(())
}

/// A property test's configuration: `cases` cases (or `PROPTEST_CASES`), drawn from `seed`
/// unless `PROPTEST_RNG_SEED` names another, so that the suite gives the same verdict on every
/// run (a longer hunt: `PROPTEST_CASES=20000 PROPTEST_RNG_SEED=...`).
pub fn seeded(seed: u64, cases: u32) -> proptest::test_runner::Config {
    let mut config = proptest::test_runner::Config::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = cases;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = proptest::test_runner::RngSeed::Fixed(seed);
    }
    config
}

/// Periods of the back-and-forth acceleration along east, north and up (nav frame), s (those
/// of `triaid simulate --scenario back-and-forth`): slower than a 3 s low-pass averages.
pub const BACK_AND_FORTH_PERIODS: [f64; 3] = [3.7, 5.3, 4.4];

/// The back-and-forth linear acceleration at time `t` (s), nav frame, m/s²: a sinusoid of
/// `amplitude` per axis at [`BACK_AND_FORTH_PERIODS`], its phases set by `seed`.
pub fn back_and_forth_accel(t: f64, seed: u64, amplitude: f64) -> Vector3<f64> {
    Vector3::from_fn(|i, _| {
        let phase = seed as f64 * (1.0 + i as f64);
        amplitude * (std::f64::consts::TAU * t / BACK_AND_FORTH_PERIODS[i] + phase).sin()
    })
}

/// The share of a sinusoid of period `period` (s) that an exponential low-pass of time
/// constant `tau` (s) keeps: `1 / sqrt(1 + (2 pi tau / period)²)`.
pub fn lowpass_kept(tau: f64, period: f64) -> f64 {
    1.0 / (1.0 + (std::f64::consts::TAU * tau / period).powi(2)).sqrt()
}

/// The heading and the tilt variance (both tilt axes together) of a body-frame attitude
/// covariance `p` at the estimate `q` (nav from body), rad².
pub fn heading_and_tilt_variance(
    q: &UnitQuaternion<f64>,
    p: &nalgebra::Matrix3<f64>,
) -> (f64, f64) {
    let up = q.inverse_transform_vector(&Vector3::z());
    let h = (up.transpose() * p * up)[(0, 0)];
    (h, p.trace() - h)
}
