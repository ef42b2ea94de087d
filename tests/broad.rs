//! Every filter variant on real recordings with optical ground truth (BROAD, CC BY 4.0: D.
//! Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD—A Benchmark for Robust Inertial
//! Orientation Estimation", Data 6(7):72, 2021, https://doi.org/10.3390/data6070072; files
//! converted to CSV, see tests/data/README.md).
//!
//! Two kinds of bound:
//! - **Against the best peer, measured in the same run:** `eskf` must score a lower total RMSE
//!   than VQF (`vqf-rs` with its default parameters) on every vendored trial and, over the 15
//!   public trials, also below VQF's published 2.84 deg.
//! - **Regression bounds for every variant:** the figures the README reports, plus 10 %.
//!   They catch a change that makes a filter worse; they are not a claim of quality.
//!
//! The two vendored trials (one undisturbed, one disturbed) run always; the check over all
//! 15 trials needs `../shared/data/broad` and is run by `.ci/run` with `--ignored`.

// `!(x <= bound)` is used on purpose: a NaN score must fail.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;

use common::{public_trials, shared_broad};

use std::path::{Path, PathBuf};

use triaid::filter::VARIANT_NAMES;
use triaid_eval::evaluate::{evaluate_files, find_recordings, Evaluation};
use triaid_eval::filters::build_filter;

/// Headroom of the regression bounds over the reported figures.
const HEADROOM: f64 = 1.10;

/// (variant, total, inclination) RMSE in deg, as reported in the README.
type Row = (&'static str, f64, f64);

/// Per vendored trial (also in `crates/filter/README.md`): trial 05 (undisturbed, slow rotation with breaks).
const TRIAL_05: &[Row] = &[
    ("gyro", 2.07, 2.01),
    ("triad", 9.96, 4.25),
    ("triaid", 10.06, 4.27),
    ("madgwick", 2.66, 0.57),
    ("mahony", 1.21, 0.53),
    ("eskf", 0.72, 0.34),
    ("eskf-gyro-triaid", 0.63, 0.41),
    ("eskf-gyro-vector", 0.72, 0.34),
    ("eskf-triaid", 10.07, 4.27),
];

/// Trial 28 (disturbed: passes near a stationary magnet).
const TRIAL_28: &[Row] = &[
    ("gyro", 9.72, 7.24),
    ("triad", 76.30, 37.21),
    ("triaid", 76.22, 37.27),
    ("madgwick", 4.57, 2.26),
    ("mahony", 46.23, 15.72),
    ("eskf", 2.80, 1.26),
    ("eskf-gyro-triaid", 9.72, 7.27),
    ("eskf-gyro-vector", 2.80, 1.26),
    ("eskf-triaid", 76.20, 37.19),
];

/// Means over the 15 public trials.
const ALL_TRIALS: &[Row] = &[
    ("gyro", 5.57, 2.97),
    ("triad", 42.36, 18.98),
    ("triaid", 42.26, 19.08),
    ("madgwick", 7.31, 1.88),
    ("mahony", 30.56, 6.74),
    ("eskf", 1.83, 0.65),
    ("eskf-gyro-triaid", 4.32, 1.76),
    ("eskf-gyro-vector", 1.83, 0.65),
    ("eskf-triaid", 42.28, 18.82),
];

/// VQF's published mean total RMSE on these 15 trials (research/peers.md).
const VQF_PUBLISHED_TOTAL: f64 = 2.84;

fn filters() -> Vec<String> {
    VARIANT_NAMES
        .iter()
        .map(|s| s.to_string())
        .chain(["peer-vqf".to_string()])
        .collect()
}

fn evaluate(paths: &[PathBuf]) -> Evaluation {
    let files = find_recordings(paths).expect("recordings");
    evaluate_files(&files, &filters(), build_filter, || {}).expect("evaluation")
}

fn check(label: &str, total: f64, inclination: f64, row: &Row) -> Vec<String> {
    let (name, t, i) = *row;
    let mut failures = Vec::new();
    if !(total <= t * HEADROOM) {
        failures.push(format!(
            "{label} {name}: total {total:.3} deg > bound {:.3}",
            t * HEADROOM
        ));
    }
    if !(inclination <= i * HEADROOM) {
        failures.push(format!(
            "{label} {name}: inclination {inclination:.3} deg > bound {:.3}",
            i * HEADROOM
        ));
    }
    failures
}

/// The trial-to-trial standard deviation of BROAD's magnetometer delay, s: of the 14 public
/// trials whose fit is sharp (all but 32, whose attached magnet blurs it to +-5 ms), 8.6-10.2
/// ms about their mean 9.57.
const MAG_DELAY_SPREAD: f64 = 0.00048;

/// Where `recording`'s magnetometer delay, measured from its samples alone
/// (`triaid_sensors::calibration::mag_delay`), is not the ESKF's default
/// (`presets::MAG_DELAY`) to within three standard deviations of the fit and the recordings'
/// spread: the failure.
fn mag_delay_mismatch(recording: &Path) -> Option<String> {
    let samples: Vec<_> = triaid::sensors::recording::open_recording::<f64>(recording)
        .and_then(|r| r.read_all())
        .expect("recording")
        .records
        .iter()
        .map(|r| r.sample)
        .collect();
    let default = triaid::filter::presets::MAG_DELAY;
    let Some(d) = triaid::sensors::calibration::mag_delay(&samples) else {
        return Some(format!("{}: no delay measured", recording.display()));
    };
    let bound = 3.0 * (d.std * d.std + MAG_DELAY_SPREAD * MAG_DELAY_SPREAD).sqrt();
    println!(
        "{}: magnetometer {:.2} +- {:.2} ms behind the gyro",
        recording.display(),
        d.delay * 1e3,
        d.std * 1e3
    );
    ((d.delay - default).abs() > bound).then(|| {
        format!(
            "{}: measured {:.2} ms, default {:.2} ms, bound {:.2} ms",
            recording.display(),
            d.delay * 1e3,
            default * 1e3,
            bound * 1e3
        )
    })
}

/// The ESKF's default magnetometer delay is the vendored trials' own.
#[test]
fn the_default_magnetometer_delay_is_the_recordings_own() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let files = find_recordings(&[data]).expect("recordings");
    assert_eq!(files.len(), 2);
    let failures: Vec<String> = files.iter().filter_map(|f| mag_delay_mismatch(f)).collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// ... and every public trial's.
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn the_default_magnetometer_delay_is_every_public_trials_own() {
    let files = public_trials();
    assert_eq!(files.len(), 15);
    let failures: Vec<String> = files.iter().filter_map(|f| mag_delay_mismatch(f)).collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn vendored_trials_stay_within_bounds_and_eskf_beats_vqf() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let eval = evaluate(&[data]);
    let mut failures = Vec::new();
    for (stem, rows) in [
        ("05_undisturbed_slow_rotation_with_breaks_B", TRIAL_05),
        ("28_disturbed_stationary_magnet_A", TRIAL_28),
    ] {
        let of = |filter: &str| {
            eval.results
                .iter()
                .find(|r| r.filter == filter && r.file.contains(stem))
                .unwrap_or_else(|| panic!("{filter} on {stem}"))
        };
        for row in rows {
            let r = of(row.0);
            assert!(
                r.scores.scored_samples > 10_000,
                "{stem}: {} scored",
                r.scores.scored_samples
            );
            failures.extend(check(
                stem,
                r.scores.total_rmse_deg,
                r.scores.inclination_rmse_deg,
                row,
            ));
        }
        let (eskf, vqf) = (
            of("eskf").scores.total_rmse_deg,
            of("peer-vqf").scores.total_rmse_deg,
        );
        if !(eskf < vqf) {
            failures.push(format!(
                "{stem}: eskf total {eskf:.3} deg not below VQF's {vqf:.3}"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn all_public_trials_meet_the_reported_figures() {
    let dir = shared_broad().expect("../shared/data/broad must exist for this check");
    let eval = evaluate(&[dir]);
    assert_eq!(
        eval.results.len(),
        15 * filters().len(),
        "15 trials x filters"
    );
    let mut failures = Vec::new();
    for row in ALL_TRIALS {
        let m = eval.mean_of(row.0).expect("mean").scores;
        let total = m.total_rmse_deg.unwrap_or(f64::NAN);
        failures.extend(check("mean of 15", total, m.inclination_rmse_deg, row));
    }
    let eskf = eval.mean_of("eskf").unwrap().scores.total_rmse_deg.unwrap();
    let vqf = eval
        .mean_of("peer-vqf")
        .unwrap()
        .scores
        .total_rmse_deg
        .unwrap();
    println!("mean total RMSE over 15 trials: eskf {eskf:.3} deg, VQF (vqf-rs) {vqf:.3} deg");
    if !(eskf < vqf && eskf <= VQF_PUBLISHED_TOTAL) {
        failures.push(format!(
            "eskf mean total {eskf:.3} deg not below VQF ({vqf:.3} measured, {VQF_PUBLISHED_TOTAL} published)"
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The reported covariance against the errors on the 15 public trials: for each ESKF variant
/// with gyro propagation, the median over the trials of each trial's mean `inclination error²
/// / reported tilt variance` (`eval`'s consistency). None claims much more than it has (at
/// most 2, issue #10's bound for an honest covariance; `eskf`, `eskf-gyro-vector` and
/// `eskf-6d` are cautious, 0.32). `eskf-gyro-triaid`, whose only tilt reference is the TRIAD
/// frames, reports their linear acceleration and the accelerometer's residual bias
/// (`TriaidFusionConfig::report_acceleration`, `residual_bias`) and so lies within [0.5, 2]
/// (measured 0.85; it claimed 49 times too little before they were reported).
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn the_reported_tilt_variance_is_no_more_confident_than_the_errors() {
    let dir = shared_broad().expect("../shared/data/broad must exist for this check");
    let files = find_recordings(&[dir]).expect("recordings");
    let variants = ["eskf", "eskf-gyro-vector", "eskf-6d", "eskf-gyro-triaid"].map(String::from);
    let eval = evaluate_files(&files, &variants, build_filter, || {}).expect("evaluation");
    let mut failures = Vec::new();
    for v in &variants {
        let mut ratios: Vec<f64> = eval
            .results
            .iter()
            .filter(|r| &r.filter == v)
            .map(|r| r.scores.consistency.expect("a covariance").inclination)
            .collect();
        assert_eq!(ratios.len(), 15, "{v}");
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        println!("{v}: median inclination error² / reported variance {median:.3}");
        let low = if v == "eskf-gyro-triaid" { 0.5 } else { 0.0 };
        if !(low..=2.0).contains(&median) {
            failures.push(format!("{v}: median {median:.3} outside [{low}, 2]"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The generalisation protocol (issue #7): leave-one-kind-out cross-validation over the
/// public trials of the candidate settings in `crates/eval/assets/cv-eskf.toml`. For each kind
/// of motion the candidate best on the other kinds is scored on the held-out kind; a default
/// whose cross-validated mean is more than 10 % above its own in-sample mean is fitted to the
/// trials rather than chosen for the sensor.
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn eskf_defaults_hold_under_leave_one_kind_out_cross_validation() {
    use triaid_eval::crossval::{parse_candidates, score_candidates, Criterion};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/eval/assets/cv-eskf.toml");
    let text = std::fs::read_to_string(&path).expect("candidates");
    let candidates = parse_candidates(&text, &path).expect("candidates parse");
    let files = public_trials();
    let table = score_candidates(&files, "eskf", &candidates, Criterion::Total, || {})
        .expect("cross-validation runs");
    println!("{}", table.markdown());
    let cv = table.cross_validate().expect("8 kinds");
    assert_eq!(cv.folds.len(), 8, "kinds: {:?}", cv.folds);
    let default = table
        .candidates
        .iter()
        .position(|c| c == "default")
        .expect("a `default` candidate");
    let in_sample = table.mean(default);
    assert!(
        cv.cross_validated_mean <= 1.10 * in_sample,
        "cross-validated {:.3} deg more than 10 % above the default's in-sample {in_sample:.3}",
        cv.cross_validated_mean
    );
}

/// Gyro faults (issue 11) on the 15 public trials: the README's `eskf` figures plus the
/// headroom as regression bounds (mean total, deg: `drop:10:1` 15.57, `drop:20:2` 13.93,
/// `freeze:10:1` 15.80, `saturate:500` 4.80); on `drop` the bridge must beat what cannot
/// bridge: `eskf-gyro-vector`, which refuses the samples and restarts from TRIAD after each
/// window.
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn gyro_faults_are_bridged_on_the_public_trials() {
    let files = public_trials();
    let filters = ["eskf".to_string(), "eskf-gyro-vector".to_string()];
    for (model, reported) in [
        ("drop:10:1", 15.57),
        ("drop:20:2", 13.93),
        ("freeze:10:1", 15.80),
        ("saturate:500", 4.80),
    ] {
        let fault = model.parse().expect("a fault model");
        let eval = triaid_eval::evaluate::evaluate_files_with_fault(
            &files,
            &filters,
            build_filter,
            Some(fault),
            || {},
        )
        .expect("evaluation");
        let total = |f: &str| eval.mean_of(f).unwrap().scores.total_rmse_deg.unwrap();
        let (eskf, refused) = (total("eskf"), total("eskf-gyro-vector"));
        println!("{model}: eskf {eskf:.2} deg, eskf-gyro-vector {refused:.2} deg mean total");
        let beats = !model.starts_with("drop") || eskf < refused;
        assert!(
            eskf <= reported * HEADROOM && beats,
            "{model}: eskf {eskf:.2} deg (reported {reported}), eskf-gyro-vector {refused:.2}"
        );
    }
}

/// Mean total RMSE of `eskf` over the 15 public trials played backwards (`eval --reverse`,
/// told the reversed timing, `mag_delay = -0.0096`), deg, as the README reports it.
const REVERSED_ESKF_TOTAL: f64 = 2.59;

/// `eskf`'s and VQF's mean total RMSE, deg, over the 15 public trials prepared as `options`
/// asks.
fn eskf_and_vqf_with(options: &triaid_eval::evaluate::EvalOptions) -> (f64, f64) {
    let files = public_trials();
    let filters = ["eskf".to_string(), "peer-vqf".to_string()];
    let eval =
        triaid_eval::evaluate::evaluate_files_with(&files, &filters, build_filter, options, || {})
            .expect("evaluation");
    let total = |f: &str| eval.mean_of(f).unwrap().scores.total_rmse_deg.unwrap();
    (total("eskf"), total("peer-vqf"))
}

/// The 15 public trials played backwards in time (`triaid_eval::reversal`): recordings of
/// motions the defaults were not tuned on, with the sensors' lags turned into leads. `eskf`
/// is told the reversed recordings' magnetometer timing (`mag_delay` negated: what `triaid
/// calibrate` measures on them; `eval --reverse` does so itself) and must stay below VQF measured on the same reversed files,
/// and within the headroom of the figure the README reports.
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn time_reversed_trials_keep_eskf_ahead_of_vqf() {
    let options = triaid_eval::evaluate::EvalOptions {
        reverse: true,
        ..Default::default()
    };
    // What `eval --reverse` builds: the ESKF told its sensor's delays are leads.
    let setup = triaid_eval::filters::Setup {
        backwards: true,
        ..Default::default()
    };
    let build = |name: &str| triaid_eval::filters::build_filter_set(name, setup, None);
    let files = public_trials();
    let filters = ["eskf".to_string(), "peer-vqf".to_string()];
    let eval = triaid_eval::evaluate::evaluate_files_with(&files, &filters, build, &options, || {})
        .expect("evaluation");
    let total = |f: &str| eval.mean_of(f).unwrap().scores.total_rmse_deg.unwrap();
    let (eskf, vqf) = (total("eskf"), total("peer-vqf"));
    println!(
        "15 trials played backwards: eskf {eskf:.3} deg, VQF (vqf-rs) {vqf:.3} deg mean total"
    );
    assert!(
        eskf < vqf && eskf <= REVERSED_ESKF_TOTAL * HEADROOM,
        "reversed: eskf {eskf:.3} deg (reported {REVERSED_ESKF_TOTAL}), VQF {vqf:.3}"
    );
}

/// `eskf`'s mean total on the 15 public trials at a third of their rate (95 Hz), as the README
/// reports it.
const DECIMATED_ESKF_TOTAL: f64 = 1.88;

/// The 15 public trials at a third of their rate (`triaid_eval::decimation`: 95 Hz, about the
/// AH100B's 100 Hz), a sample rate no default was chosen at: `eskf` must stay below VQF
/// measured on the same rows, and within the headroom of the figure the README reports.
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn trials_at_a_third_of_the_rate_keep_eskf_ahead_of_vqf() {
    let (eskf, vqf) = eskf_and_vqf_with(&triaid_eval::evaluate::EvalOptions {
        decimate: Some(3),
        ..Default::default()
    });
    println!("15 trials at a third of the rate: eskf {eskf:.3} deg, VQF (vqf-rs) {vqf:.3} deg");
    assert!(
        eskf < vqf && eskf <= DECIMATED_ESKF_TOTAL * HEADROOM,
        "at a third of the rate: eskf {eskf:.3} deg (reported {DECIMATED_ESKF_TOTAL}), VQF {vqf:.3}"
    );
}

/// With no observation of the heading (the heading observation off, no TRIAD frames) the
/// ESKF's heading is the start's TRIAD heading carried by the bias-corrected gyro: on the
/// vendored trials it errs no more than gyro dead reckoning's (whose start is the mean over
/// the initial rest) plus three standard deviations of the single-sample start the ESKF
/// reports. Before the heading was kept apart from the tilt there (as in 6-axis) and the
/// gravity update corrected the tilt only (`GravityConfig::tilt_only`), the gravity updates
/// turned it about the vertical through the covariance's correlations: 112.9 deg on trial
/// 28 (bound 18.2), 84 deg on trial 15 against the gyro's 3.2.
#[test]
fn without_a_heading_observation_the_heading_is_the_gyros() {
    use triaid::filter::{AttitudeFilter, Eskf, Variant};
    use triaid_eval::{run_filter, RunOptions};
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let files = find_recordings(&[data]).expect("recordings");
    assert_eq!(files.len(), 2);
    let mut failures = Vec::new();
    for file in &files {
        let records = triaid_eval::evaluate::load_recording(file).expect("recording");
        let mut gyro = build_filter("gyro").expect("gyro");
        let gyro_heading = run_filter(gyro.as_mut(), &records, RunOptions::default())
            .scores
            .heading_rmse_deg
            .expect("a heading score");
        let config = triaid::filter::EskfConfig {
            heading: None,
            ..Variant::EskfGyroVector
                .eskf_config::<f64>()
                .expect("an ESKF")
        };
        let mut eskf = Eskf::new(config).expect("config");
        // The start's heading standard deviation, as the filter reports it.
        let first = records
            .iter()
            .find(|r| r.sample.mag.is_some())
            .expect("mag");
        let mut start = Eskf::new(config).expect("config");
        start.update(&first.sample).expect("a TRIAD start");
        let up = start
            .nav_from_body()
            .expect("started")
            .inverse_transform_vector(&nalgebra::Vector3::z());
        let p = start.attitude_covariance().expect("a covariance");
        let start_std = up.dot(&(p * up)).sqrt().to_degrees();
        let run = run_filter(&mut eskf, &records, RunOptions::default());
        let heading = run.scores.heading_rmse_deg.expect("a heading score");
        let bound = gyro_heading + 3.0 * start_std;
        println!(
            "{}: heading {heading:.2} deg, gyro {gyro_heading:.2}, start std {start_std:.2}",
            file.display()
        );
        if !(heading <= bound) {
            failures.push(format!(
                "{}: heading {heading:.2} deg > gyro's {gyro_heading:.2} + 3 x {start_std:.2}",
                file.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A filter started next to the stationary magnet of trial 28 (vendored), half a second
/// before the motion instead of after the initial rest: its first value, 71 µT where the
/// field is 44, is the disturbance test's reference, so every undisturbed value fails the
/// norm test. That reference, not confirmed by values passing against it for
/// `relearn_first_after` (5 s), is replaced once a new field has held for 5 s (tested with the
/// norm and dip low-passed over `current_tau`, so that single values in motion do not restart
/// it), and the heading converges. From 20 s after the start on (the field is steady from about
/// 10 s, 5 s to re-learn it, 5 s to converge) the heading error must be within twice the
/// whole trial's. Before, the reference was never replaced: 41 deg of heading error to the end.
#[test]
fn a_start_in_a_disturbed_field_relearns_the_field() {
    use triaid::filter::{Eskf, Variant};
    use triaid_eval::{run_filter, RunOptions};
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/28_disturbed_stationary_magnet_A.csv.gz");
    let records = triaid_eval::evaluate::load_recording(&file).expect("recording");
    let config = Variant::Eskf.eskf_config::<f64>().expect("an ESKF");
    let whole = run_filter(
        &mut Eskf::new(config).expect("config"),
        &records,
        RunOptions::default(),
    )
    .scores
    .heading_rmse_deg
    .expect("a heading score");
    let first_moving = records
        .iter()
        .position(|r| r.moving == Some(true))
        .expect("motion");
    let t_start = records[first_moving].sample.t - 0.5;
    let late: Vec<_> = records
        .iter()
        .filter(|r| r.sample.t >= t_start)
        .cloned()
        .collect();
    let run = run_filter(
        &mut Eskf::new(config).expect("config"),
        &late,
        RunOptions {
            keep_series: true,
            ..RunOptions::default()
        },
    );
    let series = run.series.expect("series");
    let (mut sum, mut n) = (0.0, 0u32);
    for ((t, e), moving) in series.t.iter().zip(&series.error_deg).zip(&series.moving) {
        if *moving && *t >= t_start + 20.0 {
            sum += e.heading * e.heading;
            n += 1;
        }
    }
    assert!(n > 10_000, "{n} scored samples");
    let settled = (sum / f64::from(n)).sqrt();
    println!("heading {settled:.2} deg from 20 s after a start next to the magnet; whole trial {whole:.2}");
    assert!(
        settled <= 2.0 * whole,
        "heading {settled:.2} deg from 20 s after the start, whole trial {whole:.2}"
    );
}

/// The 15 public trials started 0.5 s before their motion (`eval --start-before-motion 0.5`):
/// without the initial rest, `eskf`'s mean total within the headroom of the README's figure
/// (3.67 deg; 3.64 before the bias was learnt more slowly in acceleration, 3.97 before the magnetometer's delay was compensated, 4.99 before the carried
/// field's start was reworked, 7.38 before the disturbance test re-learnt a field it had
/// seeded from one sample; VQF 4.14).
#[test]
#[ignore = "needs ../shared/data/broad; run by .ci/run"]
fn trials_started_before_the_motion_stay_within_the_reported_figure() {
    const STARTED_BEFORE_MOTION_ESKF_TOTAL: f64 = 3.67;
    let files = public_trials();
    let options = triaid_eval::evaluate::EvalOptions {
        start_before_motion: Some(0.5),
        ..Default::default()
    };
    let eval = triaid_eval::evaluate::evaluate_files_with(
        &files,
        &["eskf".to_string()],
        build_filter,
        &options,
        || {},
    )
    .expect("evaluation");
    let eskf = eval.mean_of("eskf").unwrap().scores.total_rmse_deg.unwrap();
    println!("started 0.5 s before the motion: eskf {eskf:.3} deg");
    assert!(
        eskf <= STARTED_BEFORE_MOTION_ESKF_TOTAL * HEADROOM,
        "eskf {eskf:.3} deg, bound {:.3}",
        STARTED_BEFORE_MOTION_ESKF_TOTAL * HEADROOM
    );
}
