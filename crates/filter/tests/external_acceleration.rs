//! Sustained linear acceleration (longer than the accelerometer low-pass): with the external-
//! acceleration detector enabled the gravity observation is rejected while it lasts, so the
//! inclination stays close to the gyro's.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sim::{eskf_config, inclination_error, Sensors};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{
    AttitudeFilter, Eskf, ExternalAccelerationConfig, FusionOutcome, RejectReason, Variant,
};

/// Runs 10 s at rest, 25 s at 1.5 m/s² forward (body x), 15 s at rest again, at a fixed
/// tilted attitude; returns the largest inclination error (deg) and the time (s) for which
/// the gravity observation was rejected for external acceleration.
fn run(v: Variant, detector: bool) -> (f64, f64) {
    let s = Sensors::default();
    let mut cfg = eskf_config(v, &s);
    cfg.gravity.as_mut().unwrap().external_acceleration =
        detector.then(ExternalAccelerationConfig::default);
    // Each gravity update stands for `period` of samples.
    let period = cfg.gravity.unwrap().period.max(s.dt);
    let mut f = Eskf::new(cfg).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.1, -0.05, 0.8);
    let mut rng = StdRng::seed_from_u64(7);
    let gyro_n = Normal::new(0.0, s.gyro_density / s.dt.sqrt()).unwrap();
    let acc_n = Normal::new(0.0, s.accel_std).unwrap();
    let mag_n = Normal::new(0.0, s.mag_std).unwrap();
    let (mut worst, mut rejected) = (0.0f64, 0);
    for k in 0..5000 {
        let t = k as f64 * s.dt;
        let lin = if (10.0..35.0).contains(&t) { 1.5 } else { 0.0 };
        let mut noise = |n: &Normal<f64>| Vector3::from_fn(|_, _| n.sample(&mut rng));
        let gyro = s.bias + noise(&gyro_n);
        let accel = q.inverse_transform_vector(&Vector3::z()) * s.g
            + Vector3::new(lin, 0.0, 0.0)
            + noise(&acc_n);
        let mag = q.inverse_transform_vector(&s.field) + noise(&mag_n);
        let st = *f
            .update(&ImuSample::new(t, gyro, accel, Some(mag)))
            .unwrap();
        if let Some(FusionOutcome::Rejected {
            reason: RejectReason::ExternalAcceleration,
            ..
        }) = st.gravity
        {
            rejected += 1;
        }
        if t > 2.0 {
            worst = worst.max(inclination_error(&f.nav_from_body().unwrap(), &q).to_degrees());
        }
    }
    (worst, rejected as f64 * period)
}

#[test]
fn sustained_acceleration_is_rejected_and_does_not_tilt() {
    // Bound: the estimate follows the low-passed vector only until the residual through the
    // second low-pass passes the gate (floor 0.5 deg + 3 sigma of the prediction, a few
    // hundredths of a degree here). For a step of A = atan(1.5 / 9.81) = 8.7 deg through the
    // 3 s and 2 s low-passes that takes t = sqrt(2 * 3 s * 2 s * 0.5 deg / A) = 0.83 s, when
    // the first low-pass is A (1 - exp(-t / 3 s)) = 2.1 deg off the prediction: the most the
    // estimate can have followed. Afterwards the gyro alone carries the tilt: its white noise
    // (1e-4 rad/s/sqrt(Hz)) adds 1e-4 * sqrt(25 s) = 0.03 deg over the episode, the bias
    // learnt at rest (0.01 deg/s or better) at most 0.25 deg. 2.1 + 0.03 + 0.25 + the TRIAD
    // start (0.3 deg) < 2.7 deg. Without the detector the estimate tilts towards 8.7 deg.
    for v in [Variant::Eskf, Variant::EskfGyroVector] {
        let (worst, rejected) = run(v, true);
        let (worst_off, _) = run(v, false);
        assert!(worst < 2.7, "{v}: inclination error {worst} deg");
        // Rejected for most of the 25 s episode.
        assert!(rejected > 10.0, "{v}: rejected for {rejected} s");
        assert!(worst_off > 5.0, "{v}: without the detector {worst_off} deg");
    }
}
