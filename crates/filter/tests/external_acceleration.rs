//! Sustained linear acceleration (longer than the accelerometer low-pass): with the external-
//! acceleration detector enabled the gravity observation is rejected while it lasts, so the
//! inclination stays close to the gyro's.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sim::{
    back_and_forth_accel, eskf_config, heading_and_tilt_variance, inclination_error, lowpass_kept,
    Sensors, BACK_AND_FORTH_PERIODS,
};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{
    AttitudeFilter, Eskf, ExternalAccelerationConfig, FusionOutcome, RejectReason, Variant,
};

/// Runs 10 s at rest, 25 s at 1.5 m/s² forward (body x), 15 s at rest again, at a fixed
/// tilted attitude; returns the largest inclination error (deg), the time (s) for which
/// the gravity observation was rejected for external acceleration, and the largest
/// inclination error from 3 s into the acceleration to its end (deg).
fn run_with(v: Variant, detector: Option<ExternalAccelerationConfig<f64>>) -> (f64, f64, f64) {
    let s = Sensors::default();
    let mut cfg = eskf_config(v, &s);
    cfg.gravity.as_mut().unwrap().external_acceleration = detector;
    // Each gravity update stands for `period` of samples.
    let period = cfg.gravity.unwrap().period.max(s.dt);
    let mut f = Eskf::new(cfg).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.1, -0.05, 0.8);
    let mut rng = StdRng::seed_from_u64(7);
    let gyro_n = Normal::new(0.0, s.gyro_density / s.dt.sqrt()).unwrap();
    let acc_n = Normal::new(0.0, s.accel_std).unwrap();
    let mag_n = Normal::new(0.0, s.mag_std).unwrap();
    let (mut worst, mut rejected, mut held) = (0.0f64, 0, 0.0f64);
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
        let e = inclination_error(&f.nav_from_body().unwrap(), &q).to_degrees();
        if t > 2.0 {
            worst = worst.max(e);
        }
        if (13.0..35.0).contains(&t) {
            held = held.max(e);
        }
    }
    (worst, rejected as f64 * period, held)
}

fn run(v: Variant, detector: bool) -> (f64, f64) {
    let (worst, rejected, _) = run_with(v, detector.then(ExternalAccelerationConfig::default));
    (worst, rejected)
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

/// The onset taken back: until the test catches a sustained acceleration the gravity updates
/// follow it (at most 2.1 deg here, see above); once caught, the magnetometer's dip (a clean
/// field, fixed attitude) says that the attitude before those updates was right, and they are
/// taken back. The sum taken back keeps each update with the weight `exp(-age / 2 s)`; the
/// updates that followed lie within the 0.83 s before the test caught the acceleration, so at
/// least `exp(-0.83 / 2) = 0.66` of what was followed is taken back and at most a third stays.
/// From 3 s into the acceleration on, the error is then below a third of what it is without
/// the dip check (which keeps what was followed), plus the gyro's drift and the learnt bias
/// (0.03 + 0.25 deg, as above).
#[test]
fn the_onset_the_estimate_followed_is_taken_back() {
    for v in [Variant::Eskf, Variant::EskfGyroVector] {
        let (_, _, held) = run_with(v, Some(ExternalAccelerationConfig::default()));
        let without = ExternalAccelerationConfig {
            dip_check: false,
            ..ExternalAccelerationConfig::default()
        };
        let (_, _, held_without) = run_with(v, Some(without));
        eprintln!("{v}: inclination error from 3 s in {held:.3} deg, without the dip check {held_without:.3}");
        let bound = (1.0 - (-0.83f64 / 2.0).exp()) * held_without + 0.03 + 0.25;
        assert!(held < bound, "{v}: {held:.3} deg, bound {bound:.3}");
        assert!(
            held_without > bound,
            "{v}: without the dip check {held_without:.3} deg"
        );
    }
}

/// A gyro whose bias steps by 1 deg/s about body x at 20 s, in slow random rotation (0.1
/// rad/s per axis: never at rest, so no zero-rate update takes the bias) in a clean field:
/// the prediction tilts away, the low-passed accelerometer does not, and the angle alone
/// takes the disagreement for a sustained acceleration. The magnetometer's dip tells the
/// drift (the attitude that puts the low-passed vector up puts the field at its dip), so
/// the gravity updates go on, and learn the bias. Meanwhile the estimate follows the
/// low-passed vector, whose past samples the drifting gyro rotated: it lags the vertical by
/// up to the drift over one low-pass time constant (1 deg/s times 3 s), plus the gate's
/// floor (0.5 deg) and the TRIAD start (0.3 deg): 3.8 deg. At the end (70 s later) the bias
/// is learnt and the error is under 1 deg. Without the dip check the rejection lasts (up to
/// `max_rejection`, 60 s) and the error grows at the drift's rate: on average over the
/// seeds more than twice the bound.
#[test]
fn a_drifting_gyro_in_motion_is_not_taken_for_a_sustained_acceleration() {
    let s = Sensors {
        rate_amplitude: 0.1,
        ..Sensors::default()
    };
    let step = Vector3::new(1f64.to_radians(), 0.0, 0.0);
    let run = |seed: u64, dip_check: bool| {
        let mut cfg = eskf_config(Variant::Eskf, &s);
        let g = cfg.gravity.as_mut().unwrap();
        g.external_acceleration.as_mut().unwrap().dip_check = dip_check;
        let mut f = Eskf::new(cfg).unwrap();
        let mut sim = sim::Sim::new(s, seed);
        f.update(&sim.first().sample).unwrap();
        let (mut worst, mut last) = (0.0f64, 0.0);
        while sim.advance_time() < 90.0 {
            let mut st = sim.advance();
            if st.sample.t >= 20.0 {
                st.sample.gyro = st.sample.gyro.map(|w| w + step);
            }
            f.update(&st.sample).unwrap();
            last = inclination_error(&f.nav_from_body().unwrap(), &st.truth).to_degrees();
            if st.sample.t > 20.0 {
                worst = worst.max(last);
            }
        }
        (worst, last)
    };
    let bound = 3.0 + 0.5 + 0.3;
    let mut without = 0.0;
    let seeds = [1u64, 2, 3, 4];
    for seed in seeds {
        let (worst, last) = run(seed, true);
        let (worst_off, _) = run(seed, false);
        eprintln!("seed {seed}: largest {worst:.2} deg, at the end {last:.2}; without the dip check {worst_off:.2}");
        assert!(
            worst < bound,
            "seed {seed}: largest inclination error {worst:.2} deg"
        );
        assert!(
            last < 1.0,
            "seed {seed}: inclination error at the end {last:.2} deg"
        );
        without += worst_off / seeds.len() as f64;
    }
    assert!(
        without > 2.0 * bound,
        "without the dip check: mean largest error {without:.2} deg"
    );
}

/// Amplitude of the back-and-forth acceleration along each nav axis, m/s² (that of `triaid
/// simulate --scenario back-and-forth`).
const BACK_AND_FORTH_ACCEL: f64 = 2.0;

/// One run of `eskf` with its defaults on a slow rotation (0.5 rad/s per axis, a 2/3 % gyro
/// scale error, a bias within its prior) carried back and forth along each nav axis (2 m/s²
/// sinusoids at [`BACK_AND_FORTH_PERIODS`]), 80 s; `weighted` sets
/// `GravityConfig::acceleration_weighted_bias`. Returns, from 10 s on, the inclination RMSE
/// (deg), the largest gyro bias error (deg/s) and the mean of the inclination error² over
/// the reported tilt variance (the attitude covariance off the up axis).
fn slow_rotation_back_and_forth(seed: u64, weighted: bool) -> (f64, f64, f64) {
    let s = Sensors {
        rate_amplitude: 0.5,
        scale: Vector3::repeat(0.02 / 3.0),
        bias: Vector3::new(0.3, -0.2, 0.1).map(f64::to_radians),
        ..Sensors::default()
    };
    let mut config = Variant::Eskf.eskf_config::<f64>().unwrap();
    config.gravity.as_mut().unwrap().acceleration_weighted_bias = weighted;
    let mut sim = sim::Sim::new(s, 700 + seed);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let (mut sum2, mut n, mut worst_bias, mut ratio) = (0.0, 0usize, 0.0f64, 0.0);
    while sim.advance_time() < 80.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        let a = back_and_forth_accel(t, seed, BACK_AND_FORTH_ACCEL);
        st.sample.accel += st.truth.inverse_transform_vector(&a);
        f.update(&st.sample).unwrap();
        if t >= 10.0 {
            let q = f.nav_from_body().unwrap();
            let e = inclination_error(&q, &st.truth);
            sum2 += e * e;
            n += 1;
            let (_, tilt) = heading_and_tilt_variance(&q, &f.attitude_covariance().unwrap());
            ratio += e * e / tilt;
            worst_bias = worst_bias.max((f.gyro_bias().unwrap() - s.bias).norm());
        }
    }
    (
        (sum2 / n as f64).sqrt().to_degrees(),
        worst_bias.to_degrees(),
        ratio / n as f64,
    )
}

/// A slow rotation carried back and forth ([`slow_rotation_back_and_forth`]): the 3 s
/// low-pass keeps `1 / sqrt(1 + (2 pi tau / P)²)` of each sinusoid (0.19 and 0.27 of the
/// horizontal ones), so the low-passed direction, which the gravity updates take for up,
/// is tilted by `(A / g) sqrt((k_x² + k_y²) / 2)` rms, 2.75 deg. With the bias learnt
/// from it weighted by the acceleration the norm shows
/// (`GravityConfig::acceleration_weighted_bias`, the default) the estimate errs by no more
/// than half again that in every run (measured RMSE 2.28-2.86 deg over ten seeds; the
/// bias error at most 0.9-5.9 deg/s, mostly about the vertical, which the heading's gain
/// leaves alone). Learnt as readily as a tilt, the bias followed the acceleration to
/// 6-23 deg/s and the estimate diverged in some runs (RMSE up to 19 deg): the test is
/// checked to tell the two apart. The reported covariance says so too: each run's mean of
/// inclination error² over the reported tilt variance (which covers the acceleration the
/// norm shows, `report_acceleration`) is within [0.5, 2] (measured 0.77-1.16); unweighted
/// it reached 3.1, 4.2 and 45.
#[test]
fn a_back_and_forth_acceleration_is_not_learnt_as_gyro_bias() {
    let tau = triaid_filter::presets::ACCEL_LOWPASS_TAU;
    let kept = |axis: usize| lowpass_kept(tau, BACK_AND_FORTH_PERIODS[axis]);
    let tilt = (BACK_AND_FORTH_ACCEL / 9.81) * ((kept(0).powi(2) + kept(1).powi(2)) / 2.0).sqrt();
    let bound = 1.5 * tilt.to_degrees();
    let mut unweighted_over = 0;
    for seed in 0..10 {
        let (e, b, c) = slow_rotation_back_and_forth(seed, true);
        let (e0, b0, c0) = slow_rotation_back_and_forth(seed, false);
        eprintln!(
            "seed {seed}: inclination RMSE {e:.2} deg, bias error up to {b:.2} deg/s, \
             error² / variance {c:.2} (unweighted {e0:.2}, {b0:.2}, {c0:.2})"
        );
        assert!(
            (0.5..=2.0).contains(&c),
            "seed {seed}: inclination error² / reported variance {c:.2}"
        );
        assert!(
            e <= bound,
            "seed {seed}: inclination RMSE {e:.2} deg > {bound:.2}"
        );
        if e0 > bound {
            unweighted_over += 1;
        }
    }
    assert!(
        unweighted_over > 0,
        "no unweighted run exceeds {bound:.2} deg"
    );
}
