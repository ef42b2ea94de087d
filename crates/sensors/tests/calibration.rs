//! The magnetometer calibration (ellipsoid fit) and the still-period gyro bias on the
//! simulated AH100B, the calibration file, and bad input.
//!
//! Tolerances: the (hard iron within 0.5 µT, soft iron within 1 %), plus the bounds
//! the noise implies (each derived where it is checked), so that a fit that only just meets
//! the figures on noise-only data would still fail.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, MagCalibration};
use triaid_sensors::calibration::{
    apply_calibration, calibrate, fit_magnetometer, longest_still_period, CalibrationError,
    CalibrationFile, CoverageVerdict, StillOptions, MIN_MAG_SAMPLES,
};
use triaid_sensors::trajectory::{ConstantRate, SmoothRandom, SmoothRandomConfig, Static};
use triaid_sensors::{Ah100b, Environment, Record, Simulation, Trajectory};

/// Hard iron in the module frame, µT (the offset).
fn hard_iron_module() -> Vector3<f64> {
    Vector3::new(15.0, -8.0, 22.0)
}

/// A symmetric soft-iron distortion in the module frame: eigenvalues 1.2, 1.0 and 0.9 on axes
/// tilted from the sensor's.
fn soft_iron_module() -> Matrix3<f64> {
    let r = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5)
        .to_rotation_matrix()
        .into_inner();
    r * Matrix3::from_diagonal(&Vector3::new(1.2, 1.0, 0.9)) * r.transpose()
}

/// The AH100B model (its noise, 0.227 µT resolution and 75 Hz magnetometer) with the iron
/// errors above.
fn iron_model() -> Ah100b {
    let mut m = Ah100b::default();
    m.mag.hard_iron = hard_iron_module();
    m.mag.soft_iron = soft_iron_module();
    m
}

fn simulate<Tr: Trajectory>(trajectory: Tr, model: Ah100b, seed: u64) -> Vec<Record<f64>> {
    Simulation::<_, f64>::new(trajectory, Environment::changchun(), model, seed)
        .unwrap()
        .collect()
}

fn samples(records: &[Record<f64>]) -> Vec<ImuSample<f64>> {
    records.iter().map(|r| r.sample).collect()
}

fn mags(records: &[Record<f64>]) -> Vec<Vector3<f64>> {
    records.iter().filter_map(|r| r.sample.mag).collect()
}

/// The `random` scenario's motion (120 s) with the tilt widened from its 0.5 rad standard
/// deviation per axis to 1 rad, so that the sensor also turns upside down: rich rotation.
fn rich_random_motion(seed: u64) -> SmoothRandom {
    SmoothRandom::new(&SmoothRandomConfig {
        duration: 120.0,
        angle_std: 1.0,
        seed,
        ..SmoothRandomConfig::default()
    })
}

#[test]
fn hard_and_soft_iron_are_recovered_on_the_simulated_ah100b() {
    let model = iron_model();
    // The errors act in the module frame; the samples come in the body frame, which is the
    // module frame turned by `body_from_module` (R): raw_body = R D Rᵀ m_body + R h.
    let r = model.body_from_module.to_rotation_matrix().into_inner();
    let hard_true = r * hard_iron_module();
    let distortion = r * soft_iron_module() * r.transpose();
    let inverse = distortion.try_inverse().unwrap();
    // The convention: soft iron with unit determinant, field norm = |B| det(D)^(1/3).
    let soft_true = inverse / inverse.determinant().cbrt();
    let field = Environment::changchun().field.norm();
    let norm_true = field * distortion.determinant().cbrt();
    let resolution = model.mag.sensor.resolution.unwrap();
    // Per-axis noise of one fresh value: 0.2 µT white plus the rounding's step²/12.
    let noise = (0.2f64.powi(2) + resolution * resolution / 12.0).sqrt();
    for seed in 1..=3 {
        let records = simulate(rich_random_motion(seed), model, seed);
        let fit = fit_magnetometer(&mags(&records)).unwrap();
        let hard_err = fit.calibration.hard_iron() - hard_true;
        let soft_err = (fit.calibration.soft_iron() - soft_true).amax();
        let norm_err = fit.field_norm / norm_true - 1.0;
        let predicted = noise / fit.field_norm;
        eprintln!(
            "seed {seed}: {} values, hard iron error {:.4} µT (std {:.4?}), soft iron error \
             {soft_err:.2e}, norm {:.3} µT (error {norm_err:.1e}), residual {:.5} (noise \
             {predicted:.5}), coverage {:.3} {}",
            fit.samples,
            hard_err.norm(),
            fit.hard_iron_std.as_slice(),
            fit.field_norm,
            fit.residual,
            fit.coverage.constraint,
            fit.coverage.verdict
        );
        assert_eq!(fit.coverage.verdict, CoverageVerdict::Good);
        // The figures.
        assert!(hard_err.norm() < 0.5, "hard iron off by {hard_err:?}");
        assert!(soft_err < 0.01, "soft iron off by {soft_err}");
        // The noise bound: |error|² / Σσ² is about χ²(3) when the reported standard
        // deviations are right; 25 (five times their root sum of squares) is exceeded with
        // probability 2e-5. (At 9 000 values of 0.21 µT noise they are about 0.005 µT, a
        // hundredth of the 0.5 µT.)
        let std_rss = fit.hard_iron_std.norm();
        assert!(
            hard_err.norm() < 5.0 * std_rss,
            "hard iron error {} beyond 5 x its std {std_rss}",
            hard_err.norm()
        );
        // The residual is the noise's radial part, relative: noise / norm (the rms over 9 000
        // values is within 2 % of it; 10 % leaves room for the quantisation's non-Gaussian
        // shape).
        assert!(
            (fit.residual / predicted - 1.0).abs() < 0.10,
            "residual {} for noise {predicted}",
            fit.residual
        );
        // The norm: the noise moves it by about noise / sqrt(N) / norm = 4e-5 (relative).
        assert!(norm_err.abs() < 1e-3, "field norm off by {norm_err}");
        // Calibrated values lie on the sphere of the fitted norm.
        let mut cal = records.clone();
        apply_calibration(
            &mut cal,
            &triaid_measurement::ImuCalibration {
                mag: Some(fit.calibration),
                gyro_bias: None,
            },
        );
        let worst = mags(&cal)
            .iter()
            .map(|m| (m.norm() / fit.field_norm - 1.0).abs())
            .fold(0.0, f64::max);
        // Six standard deviations of one value's radial noise.
        assert!(
            worst < 6.0 * predicted,
            "a calibrated value off the sphere by {worst}"
        );
    }
}

#[test]
fn rotation_about_one_axis_is_insufficient_coverage() {
    // Constant rate about one axis (level start: a vertical axis; and the `constant-rate`
    // scenario's tilted axis): the field traces one circle, which does not single out an
    // ellipsoid whatever the noise.
    for axis in [Vector3::z(), Vector3::new(0.1, -0.2, 0.3).normalize()] {
        let trajectory = ConstantRate {
            initial: UnitQuaternion::identity(),
            rate: axis * 20f64.to_radians(),
            duration: 60.0,
        };
        let records = simulate(trajectory, iron_model(), 7);
        let err = fit_magnetometer(&mags(&records)).unwrap_err();
        assert!(
            matches!(err, CalibrationError::InsufficientCoverage { .. }),
            "{err}"
        );
        let text = err.to_string();
        assert!(text.contains("insufficient coverage") && text.contains("Rotate the sensor"));
        // The whole calibration refuses too (no garbage fit with a gyro bias).
        assert!(calibrate(&samples(&records), &StillOptions::default()).is_err());
    }
}

#[test]
fn rotation_about_two_axes_only_is_insufficient_coverage() {
    // One full turn about z, then one about x (noise-free field plus 0.2 µT noise): two
    // circles lie on a whole family of ellipsoids (a sphere plus any multiple of the pair of
    // their planes), so no fit may be returned.
    let field = Environment::changchun().field;
    let mut rng = triaid_sensors::error_model::SensorRng::new(3, 0);
    let mut values = Vec::new();
    for axis in [Vector3::z_axis(), Vector3::x_axis()] {
        for k in 0..2000 {
            let q = UnitQuaternion::from_axis_angle(&axis, k as f64 * 0.00314);
            values.push(q.inverse_transform_vector(&field) + rng.normal3() * 0.2);
        }
    }
    let err = fit_magnetometer(&values).unwrap_err();
    assert!(
        matches!(err, CalibrationError::InsufficientCoverage { .. }),
        "{err}"
    );
    // A third circle (about y) pins it down.
    for k in 0..2000 {
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), k as f64 * 0.00314);
        values.push(q.inverse_transform_vector(&field) + rng.normal3() * 0.2);
    }
    let fit = fit_magnetometer(&values).unwrap();
    assert!(fit.calibration.hard_iron().norm() < 0.5);
}

#[test]
fn bad_input_is_an_error_never_a_panic() {
    let records = simulate(rich_random_motion(1), iron_model(), 1);
    let good = mags(&records);
    // NaN and infinity, named by index.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut v = good.clone();
        v[17].y = bad;
        assert_eq!(
            fit_magnetometer(&v).unwrap_err(),
            CalibrationError::NonFinite { index: 17 }
        );
    }
    // Too few samples, none.
    assert_eq!(
        fit_magnetometer(&good[..MIN_MAG_SAMPLES - 1]).unwrap_err(),
        CalibrationError::TooFewSamples {
            found: MIN_MAG_SAMPLES - 1,
            needed: MIN_MAG_SAMPLES
        }
    );
    assert!(matches!(
        fit_magnetometer(&[]),
        Err(CalibrationError::TooFewSamples { found: 0, .. })
    ));
    // All equal (also all zero).
    for v in [Vector3::new(20.0, -3.0, 41.0), Vector3::zeros()] {
        assert_eq!(
            fit_magnetometer(&vec![v; 5000]).unwrap_err(),
            CalibrationError::NoSpread
        );
    }
    // A still sensor: only noise about one value: no ellipsoid, an error.
    let still = simulate(
        Static {
            nav_from_body: UnitQuaternion::identity(),
            duration: 60.0,
        },
        iron_model(),
        2,
    );
    let err = fit_magnetometer(&mags(&still)).unwrap_err();
    eprintln!("still sensor: {err}");
    // Any unit: the fit scales with the values (no overflow or underflow at extreme
    // magnitudes), the relative residual and the shape do not change.
    let reference = fit_magnetometer(&good).unwrap();
    for scale in [1e-300, 1e-30, 1e30, 1e300] {
        let v: Vec<_> = good.iter().map(|m| m * scale).collect();
        let fit = fit_magnetometer(&v).unwrap();
        assert!((fit.residual / reference.residual - 1.0).abs() < 1e-9);
        assert!((fit.field_norm / (reference.field_norm * scale) - 1.0).abs() < 1e-9);
        let h = fit.calibration.hard_iron() / scale - reference.calibration.hard_iron();
        assert!(h.norm() < 1e-9 * reference.field_norm);
        let s = fit.calibration.soft_iron() - reference.calibration.soft_iron();
        assert!(s.amax() < 1e-9);
    }
    // Samples without a magnetometer value.
    let no_mag: Vec<_> = samples(&records)
        .into_iter()
        .map(|s| ImuSample { mag: None, ..s })
        .collect();
    assert!(matches!(
        calibrate(&no_mag, &StillOptions::default()),
        Err(CalibrationError::TooFewSamples { found: 0, .. })
    ));
    // Still-period detection on degenerate input.
    assert!(longest_still_period(&[], &StillOptions::default()).is_none());
    let mut s = samples(&still);
    for x in s.iter_mut().step_by(3) {
        x.gyro.as_mut().unwrap().x = f64::NAN;
    }
    assert!(longest_still_period(&s, &StillOptions::default()).is_none());
    let same_time: Vec<_> = samples(&still)
        .into_iter()
        .map(|x| ImuSample { t: 1.0, ..x })
        .collect();
    assert!(longest_still_period(&same_time, &StillOptions::default()).is_none());
}

/// The true gyro bias (body frame) of each sample of a simulation, with its records.
fn simulate_with_bias<Tr: Trajectory>(
    trajectory: Tr,
    seed: u64,
) -> (Vec<Record<f64>>, Vec<Vector3<f64>>) {
    let model = Ah100b::default();
    let mut sim =
        Simulation::<_, f64>::new(trajectory, Environment::changchun(), model, seed).unwrap();
    let (mut records, mut bias) = (Vec::new(), Vec::new());
    while let Some((r, _)) = sim.step() {
        records.push(r);
        bias.push(
            model
                .body_from_module
                .transform_vector(&sim.gyro_sensor().bias()),
        );
    }
    (records, bias)
}

#[test]
fn gyro_bias_is_the_mean_over_the_still_period() {
    let (records, bias) = simulate_with_bias(
        Static {
            nav_from_body: UnitQuaternion::from_euler_angles(0.2, -0.1, 1.0),
            duration: 60.0,
        },
        11,
    );
    let p = longest_still_period(&samples(&records), &StillOptions::default()).unwrap();
    // The whole recording is still.
    assert_eq!(p.samples, records.len());
    let truth = bias.iter().sum::<Vector3<f64>>() / bias.len() as f64;
    // The mean's standard deviation: white noise of 0.03 deg/s/√Hz over 60 s is
    // 0.03 / √60 deg/s = 6.8e-5 rad/s per axis (the 40 Hz low-pass keeps the density at low
    // frequencies; the 0.07 deg/s rounding is dithered by noise four times its step).
    let sigma = 0.03f64.to_radians() / 60f64.sqrt();
    let err = p.gyro_mean - truth;
    eprintln!(
        "bias {:.6?} truth {:.6?} error {:.2e} (sigma {sigma:.1e})",
        p.gyro_mean.as_slice(),
        truth.as_slice(),
        err.amax()
    );
    assert!(err.amax() < 5.0 * sigma, "bias off by {err:?}");
}

#[test]
fn the_still_period_is_found_between_motions() {
    // 30 s of rich motion, 30 s still, 30 s of motion again (three simulations, times
    // shifted); the still stretch must be found to within one window (0.5 s) of its ends.
    let options = StillOptions::default();
    let moving = |seed| simulate(rich_random_motion(seed), Ah100b::default(), seed);
    let still = simulate(
        Static {
            nav_from_body: UnitQuaternion::identity(),
            duration: 29.99,
        },
        Ah100b::default(),
        5,
    );
    let mut all: Vec<ImuSample<f64>> = Vec::new();
    for (offset, part) in [
        (0.0, &moving(1)[..3000]),
        (30.0, &still[..]),
        (60.0, &moving(2)[..3000]),
    ] {
        all.extend(part.iter().map(|r| ImuSample {
            t: r.sample.t + offset,
            ..r.sample
        }));
    }
    let p = longest_still_period(&all, &options).unwrap();
    eprintln!("still {:.3}-{:.3} s", p.start, p.end);
    assert!(
        (p.start - 30.0).abs() <= options.window,
        "start {}",
        p.start
    );
    assert!((p.end - 59.99).abs() <= options.window, "end {}", p.end);
    // Motion alone has no still period.
    assert!(longest_still_period(&samples(&moving(3)), &options).is_none());
}

#[test]
fn calibration_file_round_trips_and_rejects_bad_values() {
    let records = simulate(rich_random_motion(2), iron_model(), 2);
    let c = calibrate(&samples(&records), &StillOptions::default()).unwrap();
    let file = c.to_file("sim.csv");
    let text = file.to_toml().unwrap();
    eprintln!("{text}");
    let back = CalibrationFile::from_toml(&text).unwrap();
    assert_eq!(back, file);
    let imu = back.imu_calibration::<f64>().unwrap();
    assert_eq!(imu, c.imu_calibration());
    // Written by hand: only what the filters use.
    let minimal = "[mag]\nhard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, \
                   0.0], [0.0, 0.0, 1.0]]\n";
    let m = CalibrationFile::from_toml(minimal).unwrap();
    let cal = m.imu_calibration::<f32>().unwrap();
    assert_eq!(
        cal.mag,
        Some(MagCalibration::new(Vector3::new(1.0, 2.0, 3.0), Matrix3::identity()).unwrap())
    );
    assert_eq!(cal.gyro_bias, None);
    let gyro_only = "[gyro]\nbias = [0.01, 0.0, -0.02]\n";
    assert!(CalibrationFile::from_toml(gyro_only).is_ok());
    // Bad files.
    for bad in [
        "",
        "input = \"x\"\n",
        "[mag]\nhard_iron = [1.0, 2.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, \
         0.0, 1.0]]\n",
        "[mag]\nhard_iron = [nan, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], \
         [0.0, 0.0, 1.0]]\n",
        "[mag]\nhard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], \
         [0.0, 0.0, 0.0]]\n",
        "[mag]\nhard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], \
         [0.0, 0.0, -1.0]]\n",
        "[mag]\nhard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], \
         [0.0, 0.0, 1.0]]\nhard_irn = 3\n",
        "[gyro]\nbias = [inf, 0.0, 0.0]\n",
        "[gyro]\nbias = \"zero\"\n",
    ] {
        let err = CalibrationFile::from_toml(bad).unwrap_err();
        assert!(matches!(err, CalibrationError::File(_)), "{bad}: {err}");
    }
}

/// The magnetometer's delay against the gyro ([`calibrate`]'s `mag_delay`, fitted on the
/// calibrated values): on the simulated AH100B with its iron errors (75 Hz magnetometer
/// held at the 100 Hz output, gyro behind its 40 Hz one-pole), the same recording with every
/// magnetometer value moved `k` rows later is fitted `k` rows (10 ms each) later, within the
/// two fits' error bound (their jackknife standard deviations have seven degrees of freedom:
/// 5.41 is the Student t's 99.9 % two-sided quantile; measured 10.00 and 30.00 ms for 1 and
/// 3 rows, within 0.2-0.35 ms). Unmoved, the model's magnetometer is ahead of its gyro
/// (measured 4.4 ms): the gyro lags behind its 40 Hz one-pole (4.0 ms at low frequencies),
/// the magnetometer has no filter.
#[test]
fn the_magnetometer_delay_against_the_gyro_is_measured() {
    for seed in [1, 2] {
        let records = simulate(rich_random_motion(seed), iron_model(), seed);
        let base = calibrate(&samples(&records), &StillOptions::default()).unwrap();
        let d0 = base.mag_delay.expect("a delay from rich rotation");
        eprintln!("seed {seed}: {d0:?}");
        assert!(d0.std < 1e-3, "{d0:?}");
        let gyro_lag = 1.0 / (2.0 * std::f64::consts::PI * 40.0);
        assert!(d0.delay < 0.0 && d0.delay > -2.0 * gyro_lag, "{d0:?}");
        for k in [1usize, 3] {
            let mut late = samples(&records);
            for i in (0..late.len()).rev() {
                late[i].mag = if i >= k { late[i - k].mag } else { None };
            }
            let d = calibrate(&late, &StillOptions::default())
                .unwrap()
                .mag_delay
                .unwrap();
            let moved = d.delay - d0.delay;
            let bound = 5.41 * (d.std.powi(2) + d0.std.powi(2)).sqrt();
            eprintln!(
                "  {k} rows later: {:.2} ms (± {:.2})",
                moved * 1e3,
                bound * 1e3
            );
            assert!(
                (moved - k as f64 * 0.01).abs() < bound,
                "seed {seed}, {k} rows: moved {moved} s, bound {bound} s"
            );
        }
    }
    // A still recording says nothing about it.
    let still = simulate(
        Static {
            nav_from_body: UnitQuaternion::identity(),
            duration: 30.0,
        },
        Ah100b::default(),
        1,
    );
    let s = samples(&still);
    assert_eq!(triaid_sensors::calibration::mag_delay(&s), None);
}
