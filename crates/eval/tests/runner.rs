//! The runner and the evaluation on hand-made records, with a test filter that outputs a
//! given attitude sequence.

use nalgebra::{UnitQuaternion, Vector3};
use triaid_eval::evaluate::{evaluate_records, Evaluation};
use triaid_eval::filters::{build_filter, parse_filter_list};
use triaid_eval::{report, run_filter, AttitudeFilter, Record, RunOptions};
use triaid_filter::{FilterError, FusionOutcome, RejectReason, StepStatus};
use triaid_measurement::{ImuSample, MeasurementError, SampleField};

/// Outputs `output[k]` after the k-th sample; refuses samples with a non-finite
/// accelerometer and rejects the gravity observation when |a| is more than 1 m/s² off g.
struct Scripted {
    output: Vec<UnitQuaternion<f64>>,
    k: usize,
    status: StepStatus<f64>,
    mag: bool,
}

impl Scripted {
    fn new(output: Vec<UnitQuaternion<f64>>, mag: bool) -> Self {
        Self {
            output,
            k: 0,
            status: StepStatus::default(),
            mag,
        }
    }
}

impl AttitudeFilter<f64> for Scripted {
    fn update(&mut self, s: &ImuSample<f64>) -> Result<&StepStatus<f64>, FilterError> {
        if !s.accel.iter().all(|a| a.is_finite()) {
            return Err(MeasurementError::NonFinite {
                field: SampleField::Accel,
                t: s.t,
            }
            .into());
        }
        self.k += 1;
        let gravity = if (s.accel.norm() - 9.81).abs() > 1.0 {
            FusionOutcome::Rejected {
                reason: RejectReason::AccelerationNorm,
                test_ratio: None,
            }
        } else {
            FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: Vector3::zeros(),
                test_ratio: 0.0,
            }
        };
        self.status = StepStatus {
            t: s.t,
            initialised: true,
            gravity: Some(gravity),
            heading: s.mag.is_none().then_some(FusionOutcome::Rejected {
                reason: RejectReason::Stale,
                test_ratio: None,
            }),
            ..StepStatus::default()
        };
        Ok(&self.status)
    }
    fn nav_from_body(&self) -> Option<UnitQuaternion<f64>> {
        (self.k > 0).then(|| self.output[self.k - 1])
    }
    fn status(&self) -> &StepStatus<f64> {
        &self.status
    }
    fn uses_magnetometer(&self) -> bool {
        self.mag
    }
    fn reset(&mut self) {
        self.k = 0;
    }
}

fn truth(k: usize) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(0.01 * k as f64, -0.02 * k as f64, 0.03 * k as f64)
}

fn records(n: usize) -> Vec<Record<f64>> {
    (0..n)
        .map(|k| Record {
            sample: ImuSample::new(
                k as f64 * 0.01,
                Vector3::zeros(),
                Vector3::new(0.0, 0.0, 9.81),
                Some(Vector3::new(0.0, 20.0, -40.0)),
            ),
            truth: Some(truth(k)),
            moving: Some(k >= n / 2),
            line: k as u64 + 2,
        })
        .collect()
}

#[test]
fn estimate_equal_to_truth_scores_zero() {
    let recs = records(200);
    let mut f = Scripted::new((0..200).map(truth).collect(), true);
    let run = run_filter(&mut f, &recs, RunOptions::default());
    assert_eq!(run.scores.scored_samples, 100);
    assert!(run.scores.total_rmse_deg < 1e-6);
    assert!(run.scores.heading_rmse_deg.unwrap() < 1e-6);
    assert!(run.scores.inclination_rmse_deg < 1e-6);
    assert_eq!(run.tally.rejected_samples, 0);
    assert!(run.ns_per_sample.is_finite());
}

#[test]
fn only_moving_samples_with_finite_truth_are_scored() {
    let mut recs = records(100);
    // A 10 deg heading error on every sample, truth missing on 10 moving samples, and a
    // huge error on the rest samples (not scored).
    let err = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 10f64.to_radians());
    let mut out: Vec<_> = (0..100).map(|k| err * truth(k)).collect();
    for (k, q) in out.iter_mut().enumerate().take(50) {
        *q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 2.0) * truth(k);
    }
    for r in recs.iter_mut().skip(60).take(10) {
        r.truth = None;
    }
    let mut f = Scripted::new(out, true);
    let run = run_filter(
        &mut f,
        &recs,
        RunOptions {
            keep_series: true,
            keep_estimates: true,
        },
    );
    assert_eq!(run.scores.scored_samples, 40);
    assert!((run.scores.heading_rmse_deg.unwrap() - 10.0).abs() < 1e-9);
    assert!((run.scores.total_rmse_deg - 10.0).abs() < 1e-9);
    assert!(run.scores.inclination_rmse_deg < 1e-9);
    let series = run.series.unwrap();
    assert_eq!(series.t.len(), 90);
    assert_eq!(series.moving.iter().filter(|m| **m).count(), 40);
    assert_eq!(run.estimates.unwrap().len(), 100);
}

#[test]
fn filter_without_magnetometer_is_scored_on_inclination() {
    let recs = records(100);
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 3f64.to_radians());
    let mut f = Scripted::new((0..100).map(|k| tilt * truth(k)).collect(), false);
    let run = run_filter(&mut f, &recs, RunOptions::default());
    assert_eq!(run.scores.heading_rmse_deg, None);
    assert!((run.scores.inclination_rmse_deg - 3.0).abs() < 1e-9);
    let r = evaluate_records(
        "a.csv",
        "six-axis",
        &mut Scripted::new((0..100).map(|k| tilt * truth(k)).collect(), false),
        &recs,
    );
    let eval = Evaluation::from_results(vec![r], &["six-axis".to_string()]);
    let m = &eval.mean[0].scores;
    assert_eq!((m.total_rmse_deg, m.heading_rmse_deg), (None, None));
    let json: serde_json::Value = serde_json::from_str(&report::json(&eval)).unwrap();
    assert!(json["results"][0]["heading_rmse_deg"].is_null());
    assert!(json["results"][0]["total_rmse_deg"].is_number());
    assert!(json["mean"][0]["total_rmse_deg"].is_null());
    assert!((json["mean"][0]["inclination_rmse_deg"].as_f64().unwrap() - 3.0).abs() < 1e-9);
}

#[test]
fn runner_counts_rejections_by_reason() {
    let mut recs = records(100);
    // 7 samples with a bad accelerometer norm (gravity rejected), 3 refused outright.
    for r in recs.iter_mut().skip(10).take(7) {
        r.sample.accel = Vector3::new(0.0, 0.0, 20.0);
    }
    for r in recs.iter_mut().skip(30).take(3) {
        r.sample.accel = Vector3::new(f64::NAN, 0.0, 9.81);
    }
    // 5 samples without a fresh magnetometer value: "stale" is counted but is no rejection.
    for r in recs.iter_mut().skip(40).take(5) {
        r.sample.mag = None;
    }
    let mut f = Scripted::new((0..100).map(truth).collect(), true);
    let run = run_filter(&mut f, &recs, RunOptions::default());
    assert_eq!(run.tally.samples, 100);
    assert_eq!(run.tally.rejected_samples, 10);
    assert_eq!(run.tally.fused_samples, 90);
    let lines = run.tally.rejection_lines();
    assert!(
        lines.contains(&("gravity: acceleration-norm".to_string(), 7)),
        "{lines:?}"
    );
    assert!(
        lines.contains(&("sample: non-finite".to_string(), 3)),
        "{lines:?}"
    );
    assert!(
        lines.contains(&("heading: stale".to_string(), 5)),
        "{lines:?}"
    );
    assert_eq!(run.tally.fused_lines(), vec![("gravity", 90)]);
}

#[test]
fn filter_names_are_checked() {
    assert!(build_filter("eskf").is_ok());
    let e = build_filter("kalman").err().unwrap().to_string();
    assert!(
        e.contains("unknown filter `kalman`") && e.contains("eskf"),
        "{e}"
    );
    assert_eq!(
        parse_filter_list(None).unwrap().len(),
        triaid_eval::filters::filter_names().len()
    );
    assert_eq!(
        parse_filter_list(Some("gyro, eskf")).unwrap(),
        vec!["gyro", "eskf"]
    );
    assert!(parse_filter_list(Some("gyro,nope")).is_err());
}

#[test]
fn markdown_report_credits_broad() {
    let recs = records(50);
    let r = evaluate_records(
        "data/broad/01_undisturbed_slow_rotation_A.csv.gz",
        "x",
        &mut Scripted::new((0..50).map(truth).collect(), true),
        &recs,
    );
    let eval = Evaluation::from_results(vec![r], &["x".to_string()]);
    let md = report::markdown(&eval);
    assert!(
        md.contains("| 01_undisturbed_slow_rotation_A | 0.00 / 0.00 / 0.00 |"),
        "{md}"
    );
    assert!(md.contains("CC BY 4.0"));
    let r = evaluate_records(
        "sim.csv",
        "x",
        &mut Scripted::new((0..50).map(truth).collect(), true),
        &recs,
    );
    let md = report::markdown(&Evaluation::from_results(vec![r], &["x".to_string()]));
    assert!(!md.contains("CC BY"));
}
