//! The ESKF's online hard-iron estimate (`EskfConfig::hard_iron`): on the simulated AH100B
//! with the 15/-8/22 µT offset (convergence within the bound the noise and the
//! directions seen imply, and a reported standard deviation that matches the error), on a
//! still sensor (nothing learned, and said so), and on the vendored BROAD trial 05 with the
//! offset injected (BROAD, CC BY 4.0: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD - A
//! Benchmark for Robust Inertial Orientation Estimation", Data 6(7):72, 2021; see
//! tests/data/README.md of the workspace).

// `!(x <= bound)` is used on purpose: a NaN must fail.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use triaid_eval::evaluate::load_recording;
use triaid_eval::metric::{is_scored, AttitudeError};
use triaid_eval::Record;
use triaid_filter::eskf::{Eskf, HardIronConfig};
use triaid_filter::{AttitudeFilter, Variant};
use triaid_sensors::trajectory::{SmoothRandom, SmoothRandomConfig, Static};
use triaid_sensors::{Ah100b, Environment, Simulation, Trajectory};

/// The hard iron, module frame, µT.
fn hard_iron_module() -> Vector3<f64> {
    Vector3::new(15.0, -8.0, 22.0)
}

/// The AH100B with the hard iron (no soft iron: the online model is a sphere).
fn iron_model() -> Ah100b {
    let mut m = Ah100b::default();
    m.mag.hard_iron = hard_iron_module();
    m
}

/// The offset the samples carry: the module frame's, turned into the body frame.
fn hard_iron_body(model: &Ah100b) -> Vector3<f64> {
    model.body_from_module.to_rotation_matrix().into_inner() * hard_iron_module()
}

/// Per-axis noise of one AH100B magnetometer value, µT: 0.2 µT white plus the 0.227 µT
/// rounding's step²/12.
fn ah100b_mag_noise(model: &Ah100b) -> f64 {
    let q = model.mag.sensor.resolution.unwrap();
    (0.2f64.powi(2) + q * q / 12.0).sqrt()
}

fn simulate<Tr: Trajectory>(trajectory: Tr, model: Ah100b, seed: u64) -> Vec<Record<f64>> {
    Simulation::<_, f64>::new(trajectory, Environment::changchun(), model, seed)
        .unwrap()
        .collect()
}

/// `eskf` with the online estimate, its noise that of the AH100B relative to the field, and
/// no random walk (the simulated offset is constant, so the model is then exact). Its other
/// figures are the defaults', BROAD's: each magnetometer value is turned by BROAD's 9.6 ms
/// delay, which this simulated magnetometer does not have, so the estimate must learn from
/// the values as they came (fed the turned values, which turn the offset too, seed 1 errs
/// 0.18 µT against its bound of 0.04).
fn eskf_for_ah100b(model: &Ah100b) -> Eskf<f64> {
    let field = Environment::changchun().field.norm();
    let mut c = Variant::Eskf.eskf_config::<f64>().unwrap();
    c.hard_iron = Some(HardIronConfig {
        noise_relative: ah100b_mag_noise(model) / field,
        random_walk: 0.0,
        ..HardIronConfig::default()
    });
    Eskf::new(c).unwrap()
}

/// The smallest eigenvalue of the covariance of the unit field directions in the body
/// frame over the fresh magnetometer values (from the truth): the spread of directions seen.
fn direction_spread(records: &[Record<f64>]) -> f64 {
    let field = Environment::changchun().field.normalize();
    let dirs: Vec<Vector3<f64>> = records
        .iter()
        .filter(|r| r.sample.mag.is_some())
        .map(|r| r.truth.unwrap().inverse_transform_vector(&field))
        .collect();
    let n = dirs.len() as f64;
    let mean = dirs.iter().sum::<Vector3<f64>>() / n;
    let cov = dirs
        .iter()
        .map(|d| (d - mean) * (d - mean).transpose())
        .sum::<nalgebra::Matrix3<f64>>()
        / n;
    cov.symmetric_eigenvalues().min()
}

/// 99.95 % and 0.05 % quantiles of the chi-square distribution with 24 degrees of freedom
/// (a two-sided 99.9 % interval; by bisection on the regularised incomplete gamma function).
const CHI2_24_LOW: f64 = 7.45;
const CHI2_24_HIGH: f64 = 53.48;
/// The 99.9 % quantile of the chi-square distribution with 3 degrees of freedom.
const CHI2_999_3DOF: f64 = 16.27;

#[test]
fn the_estimate_converges_on_the_simulated_ah100b_and_its_std_matches_the_error() {
    let model = iron_model();
    let truth = hard_iron_body(&model);
    let field = Environment::changchun().field.norm();
    let sigma = ah100b_mag_noise(&model);
    let mut nees_sum = 0.0;
    let seeds = 1..=8u64;
    for seed in seeds.clone() {
        let motion = SmoothRandom::new(&SmoothRandomConfig {
            duration: 120.0,
            angle_std: 1.0,
            seed,
            ..SmoothRandomConfig::default()
        });
        let records = simulate(motion, model, seed);
        let mut f = eskf_for_ah100b(&model);
        let mut applied_at = None;
        for r in &records {
            f.update(&r.sample).unwrap();
            if applied_at.is_none() && f.hard_iron().is_some_and(|h| h.applied) {
                applied_at = Some(r.sample.t);
            }
        }
        let est = f.hard_iron().unwrap();
        let err = est.offset - truth;
        // The reported covariance is diagonal only in its report; the test uses the std
        // per axis, so the NEES below is that of independent axes (their correlation is
        // small for directions spread over the sphere).
        let nees: f64 = (0..3).map(|i| (err[i] / est.std[i]).powi(2)).sum();
        nees_sum += nees;
        // The bound the noise and the geometry imply: information `N λ / (σ² r²)` along the
        // weakest direction (`N` values entered, `λ` the smallest eigenvalue of the spread
        // of unit directions, `σ` the noise per axis, `r` the field norm: the residual
        // `|m - b|² - r²` has variance `4 σ² r²` against a Jacobian `2 r u` in `b`), so
        // `|e|² ≤ χ²₃(99.9 %) σ² r² / (N λ)` but once in a thousand.
        let spread = direction_spread(&records);
        let bound = (CHI2_999_3DOF / (f64::from(est.values) * spread)).sqrt() * sigma;
        eprintln!(
            "seed {seed}: error {:.4} µT (bound {bound:.4}), std {:.4?} µT, NEES {nees:.2}, \
             {} values, spread {spread:.3}, field {:.3} µT (true {field:.3}), applied at \
             {applied_at:?} s",
            err.norm(),
            est.std.as_slice(),
            est.values,
            est.field_norm,
        );
        assert!(est.applied, "seed {seed}: never applied");
        assert!(err.norm() <= bound, "seed {seed}: {err:?} beyond {bound}");
        // The estimate is applied within the first 10 s (1-2 s on these seeds).
        assert!(applied_at.unwrap() < 10.0, "seed {seed}: {applied_at:?}");
    }
    // Eight seeds of a consistent 3-D estimate: the NEES sum is chi-square with 24 degrees of
    // freedom.
    eprintln!("NEES sum {nees_sum:.2} (99.9 % interval {CHI2_24_LOW}..{CHI2_24_HIGH})");
    assert!(
        (CHI2_24_LOW..=CHI2_24_HIGH).contains(&nees_sum),
        "NEES sum {nees_sum} outside the 99.9 % interval of chi-square(24)"
    );
}

#[test]
fn a_still_sensor_learns_nothing_and_says_so() {
    let model = iron_model();
    let still = Static {
        nav_from_body: UnitQuaternion::from_euler_angles(0.4, -0.3, 1.0),
        duration: 120.0,
    };
    let records = simulate(still, model, 3);
    let mut f = eskf_for_ah100b(&model);
    let mut first = None;
    for r in &records {
        f.update(&r.sample).unwrap();
        if first.is_none() {
            first = f.hard_iron();
        }
    }
    let first = first.expect("the first value enters");
    let last = f.hard_iron().unwrap();
    eprintln!("first {first:?}\nlast  {last:?}");
    // Only the first value entered: the estimate did not move at all.
    assert_eq!(last.values, 1);
    assert_eq!(last.offset, first.offset);
    assert!(!last.applied);
    // And it says that it knows nothing: its std is the prior's (`initial_std` 1, of the
    // first value's norm), within what one value can take off it along its own direction.
    let prior = f.config().hard_iron.unwrap().initial_std * last.field_norm;
    assert!(
        last.std.norm() > 0.5 * prior,
        "std {:?} for a prior of {prior}",
        last.std
    );
}

fn trial_05() -> Vec<Record<f64>> {
    load_recording(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz"),
    )
    .unwrap()
}

/// Total error RMSE, deg, of `filter` on `records` over the moving samples from `from` s on.
fn total_rmse_from(filter: &mut Eskf<f64>, records: &[Record<f64>], from: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for r in records {
        filter.update(&r.sample).unwrap();
        if r.sample.t < from || !is_scored(r.truth.as_ref(), r.moving) {
            continue;
        }
        if let (Some(q), Some(truth)) = (filter.nav_from_body(), r.truth) {
            sum += AttitudeError::between(&q, &truth)
                .total
                .to_degrees()
                .powi(2);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

fn eskf(hard_iron: bool) -> Eskf<f64> {
    let mut c = Variant::Eskf.eskf_config::<f64>().unwrap();
    c.hard_iron = hard_iron.then(HardIronConfig::default);
    Eskf::new(c).unwrap()
}

/// The hard iron injected on trial 05: `eskf` with the online estimate comes back to the
/// clean file's figure, over the samples from 10 s after it is applied, within 0.2 deg (the
/// tolerance the offline calibration is held to, `calibration.rs`).
#[test]
fn injected_hard_iron_is_learned_online_on_broad() {
    let clean = trial_05();
    let hard = hard_iron_module();
    let mut injected = clean.clone();
    for r in &mut injected {
        if let Some(m) = r.sample.mag.as_mut() {
            *m += hard;
        }
    }
    let t0 = clean[0].sample.t;
    let mut f = eskf(true);
    let mut applied_at = None;
    for r in &injected {
        f.update(&r.sample).unwrap();
        if applied_at.is_none() && f.hard_iron().is_some_and(|h| h.applied) {
            applied_at = Some(r.sample.t);
        }
    }
    let est = f.hard_iron().unwrap();
    let applied_at = applied_at.expect("the estimate is applied");
    let from = applied_at + 10.0;
    let clean_total = total_rmse_from(&mut eskf(false), &clean, from);
    let raw_total = total_rmse_from(&mut eskf(false), &injected, from);
    let online_total = total_rmse_from(&mut eskf(true), &injected, from);
    let online_clean = total_rmse_from(&mut eskf(true), &clean, from);
    let whole = total_rmse_from(&mut eskf(true), &injected, t0);
    eprintln!(
        "trial 05: estimate {:.2?} µT (std {:.2?}), applied at {:.1} s; total RMSE from {:.1} s: \
         clean {clean_total:.3}, injected {raw_total:.3}, injected + online {online_total:.3}, \
         clean + online {online_clean:.3} deg; whole trial, injected + online {whole:.3} deg",
        est.offset.as_slice(),
        est.std.as_slice(),
        applied_at - t0,
        from - t0,
    );
    // The offset itself, within 1 µT per axis (BROAD's magnetometer has about 0.5 µT of iron
    // of its own, which the estimate also finds).
    assert!(
        (est.offset - hard).amax() < 1.0,
        "{:?} vs {hard:?}",
        est.offset
    );
    // Applied within 15 s of the start of the motion (the trial rests for its first 35 s).
    assert!(applied_at - t0 < 50.0, "{applied_at}");
    assert!(raw_total > 10.0, "{raw_total}");
    assert!(
        (online_total - clean_total).abs() <= 0.2,
        "online {online_total} vs clean {clean_total}"
    );
}

/// `hard_iron = false/true/{...}` from a configuration file, as every optional block.
#[test]
fn hard_iron_is_switched_from_toml() {
    use triaid_filter::VariantConfig;
    let on = |text: &str| {
        let VariantConfig::Eskf(c) = Variant::Eskf
            .default_config::<f64>()
            .overlay_toml(text)
            .unwrap()
        else {
            unreachable!()
        };
        c.hard_iron
    };
    assert_eq!(on(""), None, "off by default");
    assert_eq!(on("hard_iron = false"), None);
    assert_eq!(on("hard_iron = true"), Some(HardIronConfig::default()));
    let c = on("[hard_iron]\nconverged_std = 0.005\ngate = false\n").unwrap();
    assert_eq!(c.converged_std, 0.005);
    assert_eq!(c.gate, None);
    assert_eq!(
        c.min_rotation,
        HardIronConfig::<f64>::default().min_rotation
    );
    // Unknown keys and bad values are refused.
    assert!(Variant::Eskf
        .default_config::<f64>()
        .overlay_toml("[hard_iron]\nconverged = 0.1\n")
        .is_err());
    let mut bad = Variant::Eskf.eskf_config::<f64>().unwrap();
    bad.hard_iron = Some(HardIronConfig {
        converged_std: 2.0,
        ..HardIronConfig::default()
    });
    assert!(Eskf::new(bad).is_err());
    let mut triaid = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    triaid.hard_iron = Some(HardIronConfig::default());
    assert!(Eskf::new(triaid).is_err(), "not with TRIAID propagation");
}
