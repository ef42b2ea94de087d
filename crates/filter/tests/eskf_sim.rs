//! Behaviour of the ESKF on simulated data: zero innovation at the prediction, bias
//! convergence, NEES consistency, magnetic disturbances.

mod sim;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sim::{attitude_error, eskf_config, inclination_error, Sensors, Sim};
use triaid_filter::measurement::ImuSample;
use triaid_filter::presets::CARRIED_INITIAL_STD;
use triaid_filter::{AttitudeFilter, Eskf, FusionOutcome, Variant};

/// The ESKF variants: those with an ESKF configuration.
/// The largest per-axis error of `f`'s gyro bias against `truth`, and its largest reported
/// standard deviation, deg/s.
fn bias_error_and_std(f: &Eskf<f64>, truth: &Vector3<f64>) -> (f64, f64) {
    let err = (f.gyro_bias().unwrap() - truth).amax().to_degrees();
    let bias = triaid_filter::eskf::BIAS;
    let sd = triaid_filter::eskf::block(f.covariance(), bias, bias)
        .diagonal()
        .map(f64::sqrt)
        .amax()
        .to_degrees();
    (err, sd)
}

fn eskf_variants() -> impl Iterator<Item = Variant> {
    Variant::ALL
        .into_iter()
        .filter(|v| v.eskf_config::<f64>().is_some())
}

/// Wilson-Hilferty approximation of the chi-square quantile with `k` degrees of freedom at
/// the standard normal quantile `z`.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

#[test]
fn observation_equal_to_prediction_changes_nothing() {
    let q = UnitQuaternion::from_euler_angles(0.7, -0.4, 2.1);
    let dip = 65f64.to_radians();
    let field = Vector3::new(0.0, dip.cos(), -dip.sin()) * 45.0;
    let sample = |t: f64| {
        ImuSample::new(
            t,
            Vector3::zeros(),
            q.inverse_transform_vector(&Vector3::z()) * 9.81,
            Some(q.inverse_transform_vector(&field)),
        )
    };
    for v in eskf_variants() {
        let mut f = Eskf::new(v.eskf_config::<f64>().unwrap()).unwrap();
        f.update(&sample(0.0)).unwrap();
        let q0 = f.nav_from_body().unwrap();
        let uses_mag = f.uses_magnetometer();
        if uses_mag {
            assert!(q0.angle_to(&q) < 1e-12, "{v}: TRIAD init");
        } else {
            // 6-axis: the tilt of the accelerometer, the configured heading (0).
            let (up, up0) = (
                q.inverse_transform_vector(&Vector3::z()),
                q0.inverse_transform_vector(&Vector3::z()),
            );
            assert!(up.cross(&up0).norm() < 1e-12, "{v}: tilt init");
            let yaw = q0.euler_angles().2;
            assert!(yaw.abs() < 1e-12, "{v}: initial yaw {yaw}");
        }
        let (mut gravity_updates, mut heading_updates) = (0, 0);
        for k in 1..200 {
            let st = *f.update(&sample(k as f64 * 0.01)).unwrap();
            for (kind, o) in st.outcomes() {
                if let FusionOutcome::Fused { innovation, .. } = o {
                    assert!(
                        innovation.norm() < 1e-12,
                        "{v}: {kind:?} innovation {innovation}"
                    );
                }
            }
            gravity_updates += usize::from(st.gravity.is_some());
            heading_updates += usize::from(st.heading.is_some());
        }
        // The low-passed gravity and the heading are fused every `period` (0.1 s): 19 times
        // in 1.99 s (the heading at every sample with TRIAID propagation).
        if v != Variant::EskfGyroTriaid {
            assert!(
                gravity_updates >= 19,
                "{v}: {gravity_updates} gravity updates"
            );
            assert!(
                heading_updates >= 19 || !uses_mag && heading_updates == 0,
                "{v}: {heading_updates} heading updates"
            );
        }
        let q1 = f.nav_from_body().unwrap();
        assert!(
            q1.angle_to(&q0) < 1e-12,
            "{v}: attitude moved by {}",
            q1.angle_to(&q0)
        );
        if let Some(b) = f.gyro_bias() {
            assert!(b.norm() < 1e-12, "{v}: bias moved to {b}");
        }
    }
}

#[test]
fn constant_bias_is_estimated_within_0_05_deg_per_s_after_60_s() {
    let bias = Vector3::new(0.5, -0.5, 0.5).normalize() * 0.5f64.to_radians() * 3f64.sqrt();
    // 0.5 deg/s on each axis.
    assert!((bias.x.abs().to_degrees() - 0.5).abs() < 1e-12);
    let s = Sensors {
        bias,
        ..Sensors::default()
    };
    for v in [
        Variant::Eskf,
        Variant::EskfGyroVector,
        Variant::EskfGyroTriaid,
    ] {
        let mut sim = Sim::new(s, 7);
        let mut f = Eskf::new(eskf_config(v, &s)).unwrap();
        f.update(&sim.first().sample).unwrap();
        while sim.advance_time() < 60.0 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
        }
        let (err, sd) = bias_error_and_std(&f, &bias);
        // The tolerance is the issue's; the filter's own 4-sigma must be inside it too, so the
        // pass is not luck.
        assert!(err < 0.05, "{v}: bias error {err} deg/s");
        assert!(4.0 * sd < 0.05, "{v}: bias sd {sd} deg/s");
    }
}

fn nees_run(v: Variant, s: Sensors, seed: u64, times: &[f64]) -> Vec<f64> {
    let mut sim = Sim::new(s, seed);
    // The variants as shipped: the default low-passed gravity observation (its correlated
    // noise is fused with the white-equivalent variance, see `eskf`).
    let c = eskf_config(v, &s);
    assert!(c.gravity.is_none() || c.gravity.unwrap().tau.is_some());
    let mut f = Eskf::new(c).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut out = Vec::new();
    for &t_end in times {
        let mut last = None;
        while sim.advance_time() < t_end {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
            last = Some(st.truth);
        }
        let e = attitude_error(&f.nav_from_body().unwrap(), &last.unwrap());
        let p: Matrix3<f64> = f.attitude_covariance().unwrap();
        out.push((e.transpose() * p.try_inverse().unwrap() * e)[(0, 0)]);
    }
    out
}

#[test]
fn attitude_nees_is_consistent() {
    const RUNS: usize = 50;
    // Mean of RUNS independent chi-square(3) values: RUNS * mean ~ chi-square(3 RUNS).
    let k = 3.0 * RUNS as f64;
    let (lo, hi) = (
        chi2_quantile(k, -1.959964) / RUNS as f64,
        chi2_quantile(k, 1.959964) / RUNS as f64,
    );
    let s = Sensors {
        bias: Vector3::new(0.3, -0.2, 0.4) * 1f64.to_radians(),
        jitter: 0.3,
        ..Sensors::default()
    };
    let times = [30.0];
    for v in [
        Variant::Eskf,
        Variant::EskfGyroTriaid,
        Variant::EskfGyroVector,
    ] {
        let mut sum = vec![0.0; times.len()];
        for run in 0..RUNS {
            // Each run's magnetometer has a residual hard iron drawn from the prior the
            // filter's carried-field tracker assumes (`CARRIED_INITIAL_STD` of the field per
            // axis): the reported heading covariance covers such a field until it is known.
            let mut rng = StdRng::seed_from_u64(7000 + run as u64);
            let normal = Normal::new(0.0, CARRIED_INITIAL_STD * s.field.norm()).unwrap();
            let s = Sensors {
                hard_iron: Vector3::from_fn(|_, _| normal.sample(&mut rng)),
                ..s
            };
            for (acc, x) in sum
                .iter_mut()
                .zip(nees_run(v, s, 1000 + run as u64, &times))
            {
                *acc += x;
            }
        }
        for (t, x) in times.iter().zip(sum) {
            let mean = x / RUNS as f64;
            assert!(
                lo < mean && mean < hi,
                "{v}: mean NEES {mean} at {t} s outside [{lo}, {hi}]"
            );
        }
    }
}

#[test]
fn magnetic_disturbance_does_not_tilt() {
    fn strong(t: f64) -> Vector3<f64> {
        // A magnet nearby for 10 s: norm and dip change a lot (rejected).
        if (20.0..30.0).contains(&t) {
            Vector3::new(30.0, -10.0, 25.0)
        } else {
            Vector3::zeros()
        }
    }
    fn subtle(t: f64) -> Vector3<f64> {
        // The horizontal field turns by 20 deg with norm and dip kept (accepted: it can only
        // pull the heading).
        if (20.0..40.0).contains(&t) {
            let dip = 68f64.to_radians();
            let h = 45.0 * dip.cos();
            let a = 20f64.to_radians();
            Vector3::new(-h * a.sin(), h * a.cos() - h, 0.0)
        } else {
            Vector3::zeros()
        }
    }
    let s = Sensors::default();
    for v in [Variant::Eskf, Variant::EskfGyroVector] {
        for d in [strong as fn(f64) -> Vector3<f64>, subtle] {
            let mut clean = Sim::new(s, 3);
            let mut dist = Sim::new(s, 3);
            dist.disturbance = d;
            let mut fc = Eskf::new(eskf_config(v, &s)).unwrap();
            let mut fd = fc;
            fc.update(&clean.first().sample).unwrap();
            fd.update(&dist.first().sample).unwrap();
            let mut worst = 0.0f64;
            while clean.advance_time() < 60.0 {
                let a = clean.advance();
                let b = dist.advance();
                fc.update(&a.sample).unwrap();
                fd.update(&b.sample).unwrap();
                let ic = inclination_error(&fc.nav_from_body().unwrap(), &a.truth);
                let id = inclination_error(&fd.nav_from_body().unwrap(), &b.truth);
                worst = worst.max((id - ic).abs());
            }
            assert!(
                worst.to_degrees() < 0.5,
                "{v}: inclination changed by {} deg",
                worst.to_degrees()
            );
        }
    }
}

#[test]
fn triaid_propagation_covariance_is_exact_and_independent_is_not() {
    use triaid_filter::TriaidCorrelation;
    // With TRIAID increments alone the attitude error is the latest frame's error, which is
    // independent from sample to sample: the NEES is averaged over the last 5 s (500 samples)
    // of each run and over the runs, RUNS * 500 independent chi-square(3) values.
    const RUNS: usize = 50;
    const LAST: usize = 500;
    let m = (RUNS * LAST) as f64;
    let (lo, hi) = (
        chi2_quantile(3.0 * m, -1.959964) / m,
        chi2_quantile(3.0 * m, 1.959964) / m,
    );
    let s = Sensors::default();
    let mut means = [0.0; 2];
    for (i, corr) in [TriaidCorrelation::Exact, TriaidCorrelation::Independent]
        .into_iter()
        .enumerate()
    {
        let mut sum = 0.0;
        for run in 0..RUNS {
            let mut sim = Sim::new(s, 900 + run as u64);
            let mut c = eskf_config(Variant::EskfTriaid, &s);
            // TRIAID increments alone: the attitude is the latest TRIAD frame in disguise.
            c.gravity = None;
            c.heading = None;
            c.triaid.as_mut().unwrap().correlation = corr;
            let mut f = Eskf::new(c).unwrap();
            f.update(&sim.first().sample).unwrap();
            for k in 0..2000 {
                let st = sim.advance();
                f.update(&st.sample).unwrap();
                if k >= 2000 - LAST {
                    let e = attitude_error(&f.nav_from_body().unwrap(), &st.truth);
                    let p: Matrix3<f64> = f.attitude_covariance().unwrap();
                    sum += (e.transpose() * p.try_inverse().unwrap() * e)[(0, 0)];
                }
            }
        }
        means[i] = sum / m;
    }
    assert!(
        lo < means[0] && means[0] < hi,
        "exact: mean NEES {} outside [{lo}, {hi}]",
        means[0]
    );
    // Summing the increments' covariances as if independent lets the covariance grow without
    // bound while the error stays that of one frame.
    assert!(
        means[1] < lo,
        "independent: mean NEES {} should be far below {lo}",
        means[1]
    );
}

#[test]
fn gathered_heading_updates_match_fusing_each_value() {
    // The heading error (about the vertical) is carried unchanged by the propagation, so the
    // magnetometer and frame heading innovations of a 0.1 s period, combined by their
    // information, carry what fusing them one by one does (the gyro noise of one period,
    // 1e-4 rad/sqrt(s) over 0.1 s, is 1e-9 rad² against heading variances above 1e-6 rad²).
    // With an optimal gain the two updates would be identical; the heading-only gain is not
    // optimal (it leaves the bias alone), so the Joseph-form covariances of one update and of
    // several differ a little, most while the filter converges. Asserted, right after a
    // gathered update and once past the start-up (15 s): heading variances within 5 % (the
    // information of the two within 5 %) and attitudes within a quarter of the heading
    // standard deviation (a difference far inside the filter's own uncertainty).
    let s = Sensors::default();
    let (mut worst_var, mut worst_diff) = (0.0f64, 0.0f64);
    for seed in 0..10 {
        let gathered = eskf_config(Variant::Eskf, &s);
        assert!(gathered.heading.unwrap().period > 0.0 && gathered.triaid.unwrap().period > 0.0);
        let mut each = gathered;
        each.heading.as_mut().unwrap().period = 0.0;
        each.triaid.as_mut().unwrap().period = 0.0;
        let mut sim = Sim::new(s, 500 + seed);
        let mut a = Eskf::new(gathered).unwrap();
        let mut b = Eskf::new(each).unwrap();
        let first = sim.first().sample;
        a.update(&first).unwrap();
        b.update(&first).unwrap();
        let mut compared = 0;
        while sim.advance_time() < 30.0 {
            let st = sim.advance();
            let fused = matches!(
                a.update(&st.sample).unwrap().heading,
                Some(FusionOutcome::Fused { .. })
            );
            b.update(&st.sample).unwrap();
            if fused && sim.advance_time() > 15.0 {
                let qa = a.nav_from_body().unwrap();
                let up = qa.inverse_transform_vector(&Vector3::z());
                let var = |f: &Eskf<f64>| {
                    let p = f.attitude_covariance().unwrap();
                    (up.transpose() * p * up)[(0, 0)]
                };
                let (va, vb) = (var(&a), var(&b));
                let diff = qa.angle_to(&b.nav_from_body().unwrap()) / vb.sqrt();
                worst_var = worst_var.max((va / vb - 1.0).abs());
                worst_diff = worst_diff.max(diff);
                compared += 1;
            }
        }
        // 15 s of updates every 0.1 s.
        assert!(compared >= 140, "seed {seed}: {compared} comparisons");
    }
    println!(
        "worst heading variance ratio - 1: {worst_var:.4}, attitude difference {worst_diff:.3} sd"
    );
    assert!(
        worst_var < 0.05,
        "heading variances {worst_var} apart (relative)"
    );
    assert!(worst_diff < 0.25, "attitudes {worst_diff} heading sd apart");
}

/// A bias that steps while the sensor is at rest (0.5 deg/s per axis at 20 s, the filter
/// converged on the old bias): the gyro's rate, beyond the bias covariance, looks like a slow
/// rotation to the zero-rate motion test, but the TRIAD frames of the low-passed accelerometer
/// and magnetometer see no rotation, so the bias covariance is widened and the zero-rate
/// updates take the bias to its new value. Ten seconds later it is within five of the
/// filter's own standard deviations, and that deviation is what ten seconds of zero-rate
/// updates can give (the gyro noise density over sqrt(8 s), taken as 0.01 deg/s). Without
/// frames (`eskf-gyro-vector`) the step stays in the estimate.
#[test]
fn a_bias_step_at_rest_is_learnt_again() {
    let s = Sensors {
        rate_amplitude: 0.0,
        ..Sensors::default()
    };
    let step = Vector3::repeat(0.5f64.to_radians());
    let at = 20.0;
    let run = |v: Variant| {
        let mut sim = Sim::new(s, 3);
        let mut f = Eskf::new(eskf_config(v, &s)).unwrap();
        f.update(&sim.first().sample).unwrap();
        while sim.advance_time() < at + 10.0 {
            let mut st = sim.advance();
            if st.sample.t >= at {
                st.sample.gyro = st.sample.gyro.map(|w| w + step);
            }
            f.update(&st.sample).unwrap();
        }
        bias_error_and_std(&f, &(s.bias + step))
    };
    let (err, sd) = run(Variant::Eskf);
    eprintln!("eskf: bias error {err:.4} deg/s, sd {sd:.4}");
    assert!(
        err < 5.0 * sd && sd < 0.01,
        "eskf: bias error {err:.4} deg/s, sd {sd:.4} deg/s"
    );
    let (err, _) = run(Variant::EskfGyroVector);
    assert!(err > 0.25, "eskf-gyro-vector: bias error {err:.4} deg/s");
}
