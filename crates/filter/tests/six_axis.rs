//! The ESKF without a magnetometer (6-axis) on simulated data: the inclination it recovers,
//! the consistency of its tilt covariance, a heading variance that only heading information
//! shrinks, and the re-anchoring of the heading by a magnetometer that starts late.

mod sim;

use nalgebra::{Matrix2, UnitQuaternion, Vector2, Vector3};
use sim::{eskf_config, inclination_error, Sensors, Sim};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{AttitudeFilter, Eskf, MagnetometerUse, Variant};

/// Wilson-Hilferty approximation of the chi-square quantile with `k` degrees of freedom at
/// the standard normal quantile `z`.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The heading variance of an attitude covariance: its part about the body-frame up
/// direction of `q`, rad².
fn heading_variance(f: &impl AttitudeFilter<f64>) -> f64 {
    let q = f.nav_from_body().unwrap();
    let up = q.inverse_transform_vector(&Vector3::z());
    (up.transpose() * f.attitude_covariance().unwrap() * up)[(0, 0)]
}

/// Tilt error `Π dθ` (rad, in a basis of the plane perpendicular to the estimated up) and
/// the tilt covariance in that basis. From `q_true = q Exp(dθ)`: `up_true = up - dθ x up`,
/// so `up x up_true = -(dθ - (up . dθ) up)`: the tilt error, whatever the heading error.
fn tilt_error(
    f: &impl AttitudeFilter<f64>,
    truth: &UnitQuaternion<f64>,
) -> (Vector2<f64>, Matrix2<f64>) {
    let q = f.nav_from_body().unwrap();
    let up = q.inverse_transform_vector(&Vector3::z());
    let up_true = truth.inverse_transform_vector(&Vector3::z());
    let e = -up.cross(&up_true);
    let e1 = up
        .cross(&Vector3::x())
        .try_normalize(1e-6)
        .unwrap_or_else(|| up.cross(&Vector3::y()).normalize());
    let e2 = up.cross(&e1);
    let p = f.attitude_covariance().unwrap();
    let b = [e1, e2];
    (
        Vector2::new(e1.dot(&e), e2.dot(&e)),
        Matrix2::from_fn(|i, j| (b[i].transpose() * p * b[j])[(0, 0)]),
    )
}

/// `seconds` of the simulated sensor (BROAD-like noise, a gyro bias) through `eskf-6d`, with
/// the magnetometer values in the samples (the filter must ignore them).
fn run_6d(seed: u64, seconds: f64, each: impl FnMut(&Eskf<f64>, &UnitQuaternion<f64>)) {
    run(Variant::Eskf6d, seed, seconds, each)
}

/// As [`run_6d`], for any ESKF variant.
fn run(
    v: Variant,
    seed: u64,
    seconds: f64,
    mut each: impl FnMut(&Eskf<f64>, &UnitQuaternion<f64>),
) {
    let s = Sensors {
        bias: Vector3::new(0.3, -0.2, 0.4) * 1f64.to_radians(),
        ..Sensors::default()
    };
    let mut sim = Sim::new(s, seed);
    let mut f = Eskf::new(eskf_config(v, &s)).unwrap();
    let first = sim.first();
    f.update(&first.sample).unwrap();
    each(&f, &first.truth);
    while sim.advance_time() < seconds {
        let st = sim.advance();
        f.update(&st.sample).unwrap();
        each(&f, &st.truth);
    }
}

#[test]
fn six_axis_recovers_the_inclination() {
    // Bound: the tilt of one accelerometer sample (noise 0.05 m/s² over 9.81 per axis, two
    // axes) is what the accelerometer alone gives; averaging with the gyro over the 3 s
    // low-pass must do better than that, and this bound is a third of it.
    let s = Sensors::default();
    let one_sample_tilt = 2f64.sqrt() * s.accel_std / s.g;
    for seed in [5, 6, 7] {
        let (mut sum, mut n) = (0.0, 0);
        run_6d(seed, 60.0, |f, truth| {
            assert!(!f.uses_magnetometer());
            if f.status().t >= 10.0 {
                sum += inclination_error(&f.nav_from_body().unwrap(), truth).powi(2);
                n += 1;
            }
        });
        let rms = (sum / n as f64).sqrt();
        assert!(
            rms < one_sample_tilt / 3.0,
            "seed {seed}: inclination RMS {} deg, bound {} deg",
            rms.to_degrees(),
            (one_sample_tilt / 3.0).to_degrees()
        );
    }
}

#[test]
fn six_axis_heading_variance_only_grows_and_tilt_nees_is_sane() {
    const RUNS: usize = 40;
    // Mean of RUNS independent chi-square(2) values: RUNS * mean ~ chi-square(2 RUNS); the
    // upper end of its 95 % interval bounds an overconfident tilt covariance.
    let k = 2.0 * RUNS as f64;
    let hi = chi2_quantile(k, 1.959964) / RUNS as f64;
    let start = triaid_filter::presets::UNKNOWN_HEADING_STD.powi(2);
    let tilt_nees = |v: Variant, check_heading: bool| {
        let mut nees = 0.0;
        for run_index in 0..RUNS {
            let mut last_var = 0.0;
            let mut last = None;
            run(v, 2000 + run_index as u64, 30.0, |f, truth| {
                if check_heading {
                    let var = heading_variance(f);
                    // Nothing but heading information may shrink it; rounding of sums of
                    // variances of about 3 rad² (f64) stays below 1e-12 of it.
                    assert!(
                        var >= last_var * (1.0 - 1e-12),
                        "heading variance fell to {var}"
                    );
                    assert!(
                        var >= start * (1.0 - 1e-12),
                        "heading variance {var} below start"
                    );
                    last_var = var;
                }
                last = Some(tilt_error(f, truth));
            });
            let (e, p) = last.unwrap();
            nees += (e.transpose() * p.try_inverse().unwrap() * e)[(0, 0)];
        }
        nees / RUNS as f64
    };
    let six = tilt_nees(Variant::Eskf6d, true);
    // The classic AHRS with the magnetometer, on the same runs: its tilt covariance is
    // conservative on this simulation (mean tilt NEES 1.26 instead of 2). Keeping the
    // heading apart must not change the tilt's consistency: the 6-axis NEES is within 5 % of
    // it (the 95 % interval of a mean of 80 degrees of freedom is ±30 %, but the runs are
    // the same, so the two differ only by the filters), and not overconfident.
    let nine = tilt_nees(Variant::EskfGyroVector, false);
    assert!(
        six < hi,
        "6-axis mean tilt NEES {six} above {hi}: overconfident"
    );
    assert!(
        (six / nine - 1.0).abs() < 0.05,
        "6-axis mean tilt NEES {six}, with the magnetometer {nine}"
    );
    assert!(
        six > 0.5,
        "6-axis mean tilt NEES {six}: four times too conservative"
    );
}

#[test]
fn a_late_magnetometer_re_anchors_the_heading() {
    // `eskf` (magnetometer `Auto`) on a recording whose magnetometer starts after 20 s: it
    // starts 6-axis after `mag_wait`, with heading 0, far from the truth's; the first fresh
    // value turns the heading onto the field, by a reset.
    let s = Sensors::default();
    for v in [Variant::Eskf, Variant::EskfGyroVector] {
        let mut sim = Sim::new(s, 11);
        let c = eskf_config(v, &s);
        assert_eq!(c.magnetometer, MagnetometerUse::Auto);
        let mut f = Eskf::new(c).unwrap();
        let without = |st: &sim::Step| ImuSample {
            mag: None,
            ..st.sample
        };
        // Refused while waiting for a magnetometer value.
        assert!(f.update(&without(&sim.first())).is_err());
        let mut heading_before = 0.0;
        while sim.advance_time() < 20.0 {
            let st = sim.advance();
            let started = f.update(&without(&st)).is_ok();
            assert_eq!(started, st.sample.t >= c.mag_wait, "{v} at {}", st.sample.t);
            if started {
                assert!(f.six_axis() && !f.uses_magnetometer());
                let err = f.nav_from_body().unwrap().angle_to(&st.truth);
                heading_before = err;
            }
        }
        // The simulation's start heading is far from 0, so the 6-axis heading is wrong.
        assert!(
            heading_before > 0.5,
            "{v}: heading error {heading_before} rad"
        );
        let st = sim.advance();
        f.update(&st.sample).unwrap();
        assert!(
            !f.six_axis() && f.uses_magnetometer(),
            "{v}: not re-anchored"
        );
        // After the reset the attitude error is that of one TRIAD heading (magnetometer noise
        // 0.7 µT over the horizontal field, 45 µT cos 68 deg: 0.04 rad per axis, 3 sigma)
        // on top of the tilt, and the heading variance says so (below 0.05² rad²).
        let err = f.nav_from_body().unwrap().angle_to(&st.truth);
        let horizontal = s.field.xy().norm();
        let bound = 3.0 * s.mag_std / horizontal + 0.01;
        assert!(
            err < bound,
            "{v}: attitude error {err} rad after re-anchoring"
        );
        assert!(
            heading_variance(&f) < 0.05f64.powi(2),
            "{v}: heading variance"
        );
        // And it keeps tracking with the magnetometer.
        while sim.advance_time() < 40.0 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
        }
        let err = f.nav_from_body().unwrap().angle_to(&sim.advance().truth);
        assert!(
            err < 2f64.to_radians(),
            "{v}: attitude error {err} rad at 40 s"
        );
    }
}
