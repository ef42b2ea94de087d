//! The ESKF without a magnetometer, and the magnetometer's units, on real recordings with
//! optical ground truth (BROAD, CC BY 4.0: D. Laidig, M. Caruso, A. Cereatti, T. Seel,
//! "BROAD—A Benchmark for Robust Inertial Orientation Estimation", Data 6(7):72, 2021;
//! see tests/data/README.md).
//!
//! - 6-axis filters are scored on inclination (BROAD's rule for filters without a
//!   magnetometer) and never see the magnetometer; `eskf-6d` is compared with VQF's 6D output
//!   (`vqf-rs`, default parameters) in the same run.
//! - The same trial with the magnetometer in gauss instead of µT gives the same attitude.
//!
//! The vendored trials run always; the check over all 15 public trials needs
//! `../shared/data/broad` and is run by `.ci/run` with `--ignored`.

// `!(x <= bound)` is used on purpose: a NaN score must fail.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;

use common::public_trials;

use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;
use triaid::filter::AnyFilter;
use triaid_eval::evaluate::{evaluate_files, load_recording};
use triaid_eval::filters::build_filter;
use triaid_eval::{run_filter, Record, RunOptions};

/// Headroom of the regression bounds over the reported figures.
const HEADROOM: f64 = 1.10;

/// `eskf-6d` inclination RMSE, deg, as reported (crates/filter/README.md): trial 05, trial
/// 28, the mean of the 15 public trials.
const ESKF_6D: [f64; 3] = [0.34, 1.26, 0.65];

fn vendored() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn trial(stem: &str) -> Vec<Record<f64>> {
    load_recording(&vendored().join(format!("{stem}.csv.gz"))).expect("vendored trial")
}

const TRIALS: [&str; 2] = [
    "05_undisturbed_slow_rotation_with_breaks_B",
    "28_disturbed_stationary_magnet_A",
];

fn estimates(name: &str, records: &[Record<f64>]) -> (Vec<Option<UnitQuaternion<f64>>>, f64) {
    let mut f = AnyFilter::<f64>::from_name(name).unwrap();
    let run = run_filter(
        &mut f,
        records,
        RunOptions {
            keep_estimates: true,
            ..RunOptions::default()
        },
    );
    (run.estimates.unwrap(), run.scores.inclination_rmse_deg)
}

/// The largest angle between two runs' estimates, deg (both must have the same samples
/// estimated).
fn largest_difference(a: &[Option<UnitQuaternion<f64>>], b: &[Option<UnitQuaternion<f64>>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| match (x, y) {
            (Some(x), Some(y)) => x.angle_to(y).to_degrees(),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_magnetometer_in_gauss_gives_the_same_attitude_as_in_microtesla() {
    // 1 µT = 0.01 gauss. The ESKF measures the field in units of its first value's norm, so
    // the two runs differ by rounding only; 0.01 deg is the requirement (one rounding in the
    // scaled field is 1e-16 relative; a gate decision flipped by it would show as far more).
    for stem in TRIALS {
        let microtesla = trial(stem);
        let mut gauss = microtesla.clone();
        for r in &mut gauss {
            r.sample.mag = r.sample.mag.map(|m| m * 0.01);
        }
        for name in [
            "eskf",
            "eskf-gyro-vector",
            "eskf-gyro-triaid",
            "eskf-triaid",
        ] {
            let (a, _) = estimates(name, &microtesla);
            let (b, _) = estimates(name, &gauss);
            let d = largest_difference(&a, &b);
            assert!(d < 0.01, "{stem} {name}: gauss and µT differ by {d} deg");
        }
    }
}

#[test]
fn six_axis_filters_never_see_the_magnetometer_and_meet_their_bounds() {
    for (stem, bound) in TRIALS.into_iter().zip(ESKF_6D) {
        let records = trial(stem);
        let mut without = records.clone();
        for r in &mut without {
            r.sample.mag = None;
        }
        // The runner feeds `eskf-6d` the samples without the magnetometer; the filter ignores
        // it anyway: the same estimates either way, exactly.
        let (with_mag, incl) = estimates("eskf-6d", &records);
        let (no_mag, _) = estimates("eskf-6d", &without);
        assert_eq!(with_mag, no_mag, "{stem}: eskf-6d saw the magnetometer");
        // `eskf` (magnetometer `Auto`) on the recording without one runs 6-axis after its
        // wait: scored on inclination, within 0.01 deg of `eskf-6d`'s (it starts `mag_wait`
        // later and carries the unused TRIAD anchor).
        let mut f = AnyFilter::<f64>::from_name("eskf").unwrap();
        let auto = run_filter(&mut f, &without, RunOptions::default());
        assert!(!auto.uses_magnetometer, "{stem}: eskf did not go 6-axis");
        assert!(auto.scores.heading_rmse_deg.is_none());
        let d = (auto.scores.inclination_rmse_deg - incl).abs();
        assert!(
            d < 0.01,
            "{stem}: eskf without magnetometer {d} deg from eskf-6d"
        );
        assert!(
            incl <= bound * HEADROOM,
            "{stem}: eskf-6d inclination {incl:.3} deg > bound {:.3}",
            bound * HEADROOM
        );
    }
}

#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn eskf_6d_meets_its_bound_and_vqf_6d_over_the_public_trials() {
    let files = public_trials();
    let filters = ["eskf-6d".to_string(), "peer-vqf-6d".to_string()];
    let eval = evaluate_files(&files, &filters, build_filter, || {}).expect("evaluation");
    assert_eq!(
        eval.results.len(),
        15 * filters.len(),
        "15 trials x filters"
    );
    let mean = |name: &str| eval.mean_of(name).expect("mean").scores;
    let (ours, vqf) = (mean("eskf-6d"), mean("peer-vqf-6d"));
    // Both without a magnetometer: no heading, no total.
    assert!(ours.heading_rmse_deg.is_none() && vqf.heading_rmse_deg.is_none());
    let (ours, vqf) = (ours.inclination_rmse_deg, vqf.inclination_rmse_deg);
    println!("mean inclination RMSE over 15 trials: eskf-6d {ours:.3} deg, VQF 6D {vqf:.3} deg");
    assert!(
        ours <= ESKF_6D[2] * HEADROOM,
        "eskf-6d mean inclination {ours:.3} deg > bound {:.3}",
        ESKF_6D[2] * HEADROOM
    );
    assert!(
        ours <= vqf,
        "eskf-6d mean inclination {ours:.3} deg above VQF 6D's {vqf:.3}"
    );
}
