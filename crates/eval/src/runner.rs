//! Runs a filter over recorded or simulated samples: what it fused and rejected, its cost per
//! sample, and its error against the ground truth.

use std::time::Instant;

use nalgebra::{Matrix3, UnitQuaternion};
use serde::Serialize;
use triaid_filter::{
    AttitudeFilter, FilterError, Fusion, FusionOutcome, GyroHealth, RejectReason, StepStatus,
};
use triaid_measurement::{ImuSample, MeasurementError, Real};

use crate::metric::{
    is_scored, to_f64, AttitudeError, ConsistencyAccumulator, ErrorAccumulator, Scores,
};
use crate::Record;

/// Short, stable name of a fusion kind (as used in reports).
pub fn fusion_name(kind: Fusion) -> &'static str {
    match kind {
        Fusion::Gyro => "gyro",
        Fusion::Triaid => "triaid",
        Fusion::Gravity => "gravity",
        Fusion::Heading => "heading",
        Fusion::Attitude => "attitude",
        Fusion::ZeroRate => "zero-rate",
        Fusion::HardIron => "hard-iron",
        _ => "other",
    }
}

/// Short, stable name of a rejection reason (as used in reports).
pub fn reason_name(reason: RejectReason) -> &'static str {
    match reason {
        RejectReason::InnovationGate => "innovation-gate",
        RejectReason::AccelerationNorm => "acceleration-norm",
        RejectReason::ExternalAcceleration => "external-acceleration",
        RejectReason::FieldNorm => "field-norm",
        RejectReason::FieldDip => "field-dip",
        RejectReason::Degenerate => "degenerate",
        RejectReason::Stale => "stale",
        RejectReason::GyroFrozen => "gyro-frozen",
        RejectReason::GyroSaturated => "gyro-saturated",
        RejectReason::GyroMissing => "gyro-missing",
        _ => "other",
    }
}

/// Short, stable name of the error that made a filter reject a whole sample.
pub fn error_name(error: &FilterError) -> &'static str {
    match error {
        FilterError::Measurement(m) => match m {
            MeasurementError::NonFinite { .. } => "non-finite",
            MeasurementError::ZeroVector { .. } => "zero-vector",
            MeasurementError::OutOfRange { .. } => "out-of-range",
            MeasurementError::NearlyParallel { .. } => "nearly-parallel",
            MeasurementError::NonIncreasingTime { .. } => "non-increasing-time",
            MeasurementError::TimeJump { .. } => "time-jump",
            MeasurementError::MissingMagnetometer { .. } => "missing-magnetometer",
            MeasurementError::MissingGyro { .. } => "missing-gyro",
            MeasurementError::InvalidConfig { .. } => "invalid-config",
            _ => "measurement",
        },
        FilterError::InvalidConfig { .. } => "invalid-config",
        FilterError::NotInitialised(_) => "not-initialised",
        _ => "other",
    }
}

/// The gyro faults a filter's monitor reported over a run ([`StepStatus::gyro_health`]): the
/// samples it found faulted by kind (each such sample was propagated by the bridge, not by
/// the gyro's value as read: TRIAID frames or the held rate for all axes when frozen or
/// missing, the unsaturated axes and the bridge for the rest when saturated), how many
/// separate episodes they formed and how long those lasted. A sample's duration is the time
/// since the sample before it that the filter accepted; samples refused as a whole are not
/// counted here (they are in [`Tally::errors`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct GyroFaultTally {
    /// Samples with a frozen gyro (bit-identical values while the accelerometer changes).
    pub frozen: u64,
    /// Samples with at least one gyro axis at its full-scale range.
    pub saturated: u64,
    /// Samples without a gyro value.
    pub missing: u64,
    /// Runs of consecutive faulted samples (of any kind).
    pub episodes: u64,
    /// Time spent faulted, s.
    pub faulted_s: f64,
    /// The longest episode, s.
    pub longest_s: f64,
    /// The current episode's length so far, s (0 when the last sample was healthy).
    #[serde(skip)]
    current_s: f64,
    /// Whether the last accepted sample was faulted.
    #[serde(skip)]
    in_fault: bool,
    /// Time of the last accepted sample, s.
    #[serde(skip)]
    last_t: Option<f64>,
}

impl GyroFaultTally {
    /// Records the gyro health of an accepted sample at time `t`, s.
    pub fn record(&mut self, health: GyroHealth, t: f64) {
        let dt = self.last_t.map_or(0.0, |last| (t - last).max(0.0));
        self.last_t = Some(t);
        match health {
            GyroHealth::Healthy => {
                self.in_fault = false;
                return;
            }
            GyroHealth::Frozen => self.frozen += 1,
            GyroHealth::Saturated(_) => self.saturated += 1,
            GyroHealth::Missing => self.missing += 1,
        }
        if !self.in_fault {
            self.episodes += 1;
            self.current_s = 0.0;
            self.in_fault = true;
        }
        self.faulted_s += dt;
        self.current_s += dt;
        self.longest_s = self.longest_s.max(self.current_s);
    }

    /// Faulted samples of any kind.
    pub fn faulted(&self) -> u64 {
        self.frozen + self.saturated + self.missing
    }

    /// The counts of several runs added (episodes as separate ones; the longest of them).
    pub fn add(&mut self, other: &GyroFaultTally) {
        self.frozen += other.frozen;
        self.saturated += other.saturated;
        self.missing += other.missing;
        self.episodes += other.episodes;
        self.faulted_s += other.faulted_s;
        self.longest_s = self.longest_s.max(other.longest_s);
    }
}

/// Counts of what a filter did with the samples it was fed.
///
/// A sample counts as *rejected* when the filter refused it as a whole (`update` returned an
/// error) or when at least one of its observations was rejected for a reason other than
/// [`RejectReason::Stale`] (no fresh value is not a rejection).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally {
    /// Samples fed.
    pub samples: u64,
    /// Samples with at least one fused observation or increment.
    pub fused_samples: u64,
    /// Samples rejected as a whole or with at least one observation rejected (see above).
    pub rejected_samples: u64,
    /// Fusions by kind: (kind, count).
    pub fused: Vec<(Fusion, u64)>,
    /// Rejected observations by kind and reason: (kind, reason, count).
    pub rejected: Vec<(Fusion, RejectReason, u64)>,
    /// Samples refused as a whole, by the error's name ([`error_name`]): (name, count).
    pub errors: Vec<(&'static str, u64)>,
    /// The gyro faults the filter's monitor reported.
    pub gyro: GyroFaultTally,
}

fn bump<K: PartialEq>(list: &mut Vec<(K, u64)>, key: K) {
    match list.iter_mut().find(|(k, _)| *k == key) {
        Some((_, n)) => *n += 1,
        None => list.push((key, 1)),
    }
}

impl Tally {
    /// An empty tally.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the result of one `update`.
    pub fn record<T: Real>(&mut self, result: Result<&StepStatus<T>, FilterError>) {
        self.samples += 1;
        match result {
            Err(e) => {
                self.rejected_samples += 1;
                bump(&mut self.errors, error_name(&e));
            }
            Ok(status) => {
                self.gyro.record(status.gyro_health, status.t);
                let (mut any_fused, mut any_rejected) = (false, false);
                for (kind, outcome) in status.outcomes() {
                    match outcome {
                        FusionOutcome::Fused { .. } => {
                            any_fused = true;
                            bump(&mut self.fused, kind);
                        }
                        FusionOutcome::Rejected { reason, .. } => {
                            any_rejected |= reason != RejectReason::Stale;
                            match self
                                .rejected
                                .iter_mut()
                                .find(|(k, r, _)| *k == kind && *r == reason)
                            {
                                Some((_, _, n)) => *n += 1,
                                None => self.rejected.push((kind, reason, 1)),
                            }
                        }
                    }
                }
                self.fused_samples += u64::from(any_fused);
                self.rejected_samples += u64::from(any_rejected);
            }
        }
    }

    /// Rejections and errors as `("kind: reason", count)` lines, sorted by name, for reports.
    pub fn rejection_lines(&self) -> Vec<(String, u64)> {
        let mut v: Vec<(String, u64)> = self
            .rejected
            .iter()
            .map(|(k, r, n)| (format!("{}: {}", fusion_name(*k), reason_name(*r)), *n))
            .chain(
                self.errors
                    .iter()
                    .map(|(e, n)| (format!("sample: {e}"), *n)),
            )
            .collect();
        v.sort();
        v
    }

    /// Fusions as `(kind, count)`, sorted by name.
    pub fn fused_lines(&self) -> Vec<(&'static str, u64)> {
        let mut v: Vec<_> = self
            .fused
            .iter()
            .map(|(k, n)| (fusion_name(*k), *n))
            .collect();
        v.sort();
        v
    }
}

/// The error over time of one run, for plots: one entry per sample with a finite truth and an
/// estimate.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ErrorSeries {
    /// Sample time, s.
    pub t: Vec<f64>,
    /// Error angles at that time, deg.
    pub error_deg: Vec<AttitudeError>,
    /// Whether the sample is in a scored movement phase.
    pub moving: Vec<bool>,
}

/// Options of [`run_filter`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Keep the error time series ([`Run::series`]).
    pub keep_series: bool,
    /// Keep every estimate ([`Run::estimates`]).
    pub keep_estimates: bool,
}

/// The result of running one filter over one sequence of records.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// What the filter fused and rejected.
    pub tally: Tally,
    /// RMSEs over the scored samples, deg, and whether the errors match the reported
    /// covariance ([`Scores::consistency`]).
    pub scores: Scores,
    /// Scored samples (moving, finite truth) for which the filter had no estimate yet; they
    /// are not in [`Run::scores`].
    pub unestimated: u64,
    /// Wall-clock time of the update loop divided by the number of samples, ns.
    pub ns_per_sample: f64,
    /// Whether the filter uses the magnetometer (so heading is scored).
    pub uses_magnetometer: bool,
    /// How often the filter's gyro drift test fired over the run, where it has one
    /// ([`AttitudeFilter::gyro_drift_detections`], read at the end: the run's when the filter
    /// started it fresh).
    pub gyro_drift_detections: Option<u32>,
    /// The error time series, if asked for.
    pub series: Option<ErrorSeries>,
    /// The estimate after each record, if asked for.
    pub estimates: Option<Vec<Option<UnitQuaternion<f64>>>>,
}

/// Feeds every record's sample to `filter` (from its current state) and scores the estimate
/// after each sample against the record's truth, BROAD's way. A filter that does not use the
/// magnetometer ([`AttitudeFilter::uses_magnetometer`] false before the run) is fed the
/// samples without it, so that it never sees one.
///
/// Where the filter reports a covariance ([`AttitudeFilter::attitude_covariance`], read after
/// each scored sample), the errors are checked against it too ([`Scores::consistency`]; see
/// [`ConsistencyAccumulator`]): `None` for a filter that reported none on any scored sample.
///
/// The cost per sample is the wall-clock time of the loop that calls `update`, reads
/// `nav_from_body` and, on scored samples, `attitude_covariance` (it includes tallying the
/// status, a few ns, and the covariance, which the filter may compute when asked: the ESKF's
/// takes some tens of ns, so the reading shows in its figure); scoring happens afterwards.
pub fn run_filter<T: Real, F: AttitudeFilter<T> + ?Sized>(
    filter: &mut F,
    records: &[Record<T>],
    options: RunOptions,
) -> Run {
    let mut tally = Tally::new();
    let mut estimates: Vec<Option<UnitQuaternion<T>>> = Vec::with_capacity(records.len());
    // Filled before the clock starts, so that its pages are not first touched in the loop.
    let mut covariances: Vec<Option<Matrix3<T>>> = vec![None; records.len()];
    let without_mag = !filter.uses_magnetometer();
    let start = Instant::now();
    for (r, cov) in records.iter().zip(covariances.iter_mut()) {
        let status = if without_mag {
            filter.update(&ImuSample {
                mag: None,
                ..r.sample
            })
        } else {
            filter.update(&r.sample)
        };
        tally.record(status);
        estimates.push(filter.nav_from_body());
        // Only where it is scored: a covariance may cost the filter a good part of an update.
        if is_scored(r.truth.as_ref(), r.moving) {
            *cov = filter.attitude_covariance();
        }
    }
    let elapsed = start.elapsed();
    let ns_per_sample = if records.is_empty() {
        f64::NAN
    } else {
        elapsed.as_nanos() as f64 / records.len() as f64
    };

    let uses_magnetometer = filter.uses_magnetometer();
    let gyro_drift_detections = filter.gyro_drift_detections();
    let mut acc = ErrorAccumulator::new();
    let mut consistency = ConsistencyAccumulator::new();
    let has_covariance = covariances.iter().any(Option::is_some);
    let mut unestimated = 0;
    let mut series = options.keep_series.then(ErrorSeries::default);
    for ((r, est), cov) in records.iter().zip(&estimates).zip(&covariances) {
        let scored = is_scored(r.truth.as_ref(), r.moving);
        let truth = r.truth.filter(|q| q.coords.iter().all(|c| c.is_finite()));
        match (est, truth) {
            (Some(est), Some(truth)) => {
                let e = AttitudeError::between(est, &truth);
                if scored {
                    acc.add(&e);
                    if let Some(p) = cov {
                        consistency.add(
                            &e,
                            &UnitQuaternion::new_normalize(to_f64(est)),
                            &p.map(|x| x.to_f64()),
                            uses_magnetometer,
                        );
                    }
                }
                if let Some(s) = series.as_mut() {
                    s.t.push(r.sample.t);
                    s.error_deg.push(e.to_degrees());
                    s.moving.push(scored);
                }
            }
            (None, Some(_)) if scored => unestimated += 1,
            _ => {}
        }
    }
    Run {
        tally,
        scores: Scores {
            consistency: has_covariance.then(|| consistency.consistency(uses_magnetometer)),
            ..acc.scores(uses_magnetometer)
        },
        unestimated,
        ns_per_sample,
        uses_magnetometer,
        gyro_drift_detections,
        series,
        estimates: options.keep_estimates.then(|| {
            estimates
                .iter()
                .map(|q| q.map(|q| UnitQuaternion::new_unchecked(to_f64(&q))))
                .collect()
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;
    use triaid_sensors::recording::Record;

    /// Outputs `output[k]` (estimate, covariance) after the k-th sample.
    struct Scripted {
        output: Vec<(UnitQuaternion<f64>, Option<Matrix3<f64>>)>,
        k: usize,
        status: StepStatus<f64>,
        mag: bool,
    }

    impl Scripted {
        fn new(output: Vec<(UnitQuaternion<f64>, Option<Matrix3<f64>>)>, mag: bool) -> Self {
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
            self.k += 1;
            self.status = StepStatus {
                t: s.t,
                initialised: true,
                ..StepStatus::default()
            };
            Ok(&self.status)
        }
        fn nav_from_body(&self) -> Option<UnitQuaternion<f64>> {
            (self.k > 0).then(|| self.output[self.k - 1].0)
        }
        fn attitude_covariance(&self) -> Option<Matrix3<f64>> {
            self.output[self.k - 1].1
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

    /// Moving records with the given truths.
    fn records(truths: &[UnitQuaternion<f64>]) -> Vec<Record<f64>> {
        truths
            .iter()
            .enumerate()
            .map(|(k, q)| Record {
                sample: ImuSample::new(
                    k as f64 * 0.01,
                    Vector3::zeros(),
                    Vector3::new(0.0, 0.0, 9.81),
                    Some(Vector3::new(0.0, 20.0, -40.0)),
                ),
                truth: Some(*q),
                moving: Some(true),
                line: k as u64 + 2,
            })
            .collect()
    }

    fn rot(axis: Vector3<f64>, deg: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(axis * deg.to_radians())
    }

    /// A known error and a known covariance: 2 deg heading and 1 deg tilt error, with the
    /// filter claiming (1 deg)² for heading and (1 deg)² for both tilt axes together. The
    /// ratios are 4 and 1 exactly, whichever body axis is vertical.
    #[test]
    fn known_error_and_covariance_give_exact_ratios() {
        let d2 = 1f64.to_radians().powi(2);
        // The navigation-frame error: heading 2 deg, then tilt 1 deg (the metric's tests show
        // this splits into exactly 2 and 1 deg).
        let err = rot(Vector3::z(), 2.0) * rot(Vector3::x(), 1.0);
        // Estimate with body z up, so up_b = z: heading variance P_zz, tilt P_xx + P_yy.
        let est_z = rot(Vector3::z(), 30.0);
        let p_z = Matrix3::from_diagonal(&Vector3::new(d2 / 2.0, d2 / 2.0, d2));
        // Estimate with body x up (up_b = x): heading variance P_xx.
        let est_x = rot(Vector3::z(), -70.0) * rot(Vector3::y(), -90.0);
        assert!((est_x.inverse_transform_vector(&Vector3::z()) - Vector3::x()).norm() < 1e-12);
        let p_x = Matrix3::from_diagonal(&Vector3::new(d2, d2 / 2.0, d2 / 2.0));
        // Unusable: no heading variance (usable without the magnetometer), a zero and a NaN
        // covariance (never), and no covariance at all (not counted).
        let no_heading = Matrix3::from_diagonal(&Vector3::new(d2 / 2.0, d2 / 2.0, 0.0));
        let mut nan = p_z;
        nan[(1, 1)] = f64::NAN;
        let output = vec![
            (est_z, Some(p_z)),
            (est_x, Some(p_x)),
            (est_z, Some(p_z)),
            (est_z, Some(no_heading)),
            (est_x, Some(Matrix3::zeros())),
            (est_z, Some(nan)),
            (est_x, None),
        ];
        let truths: Vec<_> = output.iter().map(|(q, _)| err.inverse() * q).collect();
        let recs = records(&truths);

        let run = run_filter(
            &mut Scripted::new(output.clone(), true),
            &recs,
            RunOptions::default(),
        );
        assert_eq!(run.scores.scored_samples, 7);
        let c = run.scores.consistency.unwrap();
        assert_eq!((c.samples, c.skipped), (3, 3));
        assert!((c.heading.unwrap() - 4.0).abs() < 1e-9, "{c:?}");
        assert!((c.inclination - 1.0).abs() < 1e-9, "{c:?}");

        // Without the magnetometer: no heading ratio, and the zero heading variance is fine.
        let run = run_filter(
            &mut Scripted::new(output.clone(), false),
            &recs,
            RunOptions::default(),
        );
        let c = run.scores.consistency.unwrap();
        assert_eq!(c.heading, None);
        assert_eq!((c.samples, c.skipped), (4, 2));
        assert!((c.inclination - 1.0).abs() < 1e-9, "{c:?}");

        // A filter that never reports a covariance has no consistency; one whose samples are
        // all unusable has NaN ratios.
        let none: Vec<_> = output.iter().map(|(q, _)| (*q, None)).collect();
        let run = run_filter(&mut Scripted::new(none, true), &recs, RunOptions::default());
        assert_eq!(run.scores.consistency, None);
        let zero: Vec<_> = output
            .iter()
            .map(|(q, _)| (*q, Some(Matrix3::zeros())))
            .collect();
        let run = run_filter(&mut Scripted::new(zero, true), &recs, RunOptions::default());
        let c = run.scores.consistency.unwrap();
        assert_eq!((c.samples, c.skipped), (0, 7));
        assert!(c.inclination.is_nan() && c.heading.unwrap().is_nan());
    }

    /// Monte Carlo: estimates are the truth with a Gaussian body-frame error drawn from the
    /// covariance the filter reports (non-diagonal, random attitudes), so the filter is honest
    /// and both mean ratios are 1 to within their sampling error.
    ///
    /// Per sample the heading ratio is χ²(1) (variance 2); the tilt ratio is
    /// `(λ1 x1² + λ2 x2²) / (λ1 + λ2)` with x standard normal, variance
    /// `2 (λ1² + λ2²) / (λ1 + λ2)² <= 2`. So each mean over N independent samples has a
    /// standard deviation of at most sqrt(2 / N); the test allows 5 of them plus the bias of
    /// the metric's exact angles against the linearised error, a relative O(|δ|²): below
    /// the largest variance, (2 deg)² = 1.2e-3 rad².
    #[test]
    fn honest_gaussian_errors_give_ratios_of_one() {
        const N: usize = 20_000;
        let mut rng = StdRng::seed_from_u64(20240607);
        let sigma = Vector3::new(0.5f64, 1.0, 2.0).map(f64::to_radians);
        let frame = UnitQuaternion::from_euler_angles(0.4, -1.1, 2.3).to_rotation_matrix();
        let p = frame.matrix()
            * Matrix3::from_diagonal(&sigma.component_mul(&sigma))
            * frame.matrix().transpose();
        assert!(p[(0, 1)].abs() > 0.1 * p[(0, 0)], "non-diagonal: {p}");
        let chol = p.cholesky().unwrap().l();
        let mut truths = Vec::with_capacity(N);
        let mut output = Vec::with_capacity(N);
        for _ in 0..N {
            let q: nalgebra::Quaternion<f64> = nalgebra::Quaternion::new(
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            );
            let truth = UnitQuaternion::from_quaternion(q);
            let n = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
            // q_true = q_est * Exp(δ), δ ~ N(0, P).
            let est = truth * UnitQuaternion::from_scaled_axis(-(chol * n));
            truths.push(truth);
            output.push((est, Some(p)));
        }
        let recs = records(&truths);
        let run = run_filter(
            &mut Scripted::new(output.clone(), true),
            &recs,
            RunOptions::default(),
        );
        let c = run.scores.consistency.unwrap();
        assert_eq!((c.samples, c.skipped), (N as u64, 0));
        let tol = 5.0 * (2.0 / N as f64).sqrt() + sigma.max().powi(2);
        let (h, i) = (c.heading.unwrap(), c.inclination);
        assert!((h - 1.0).abs() < tol, "heading ratio {h}, tolerance {tol}");
        assert!(
            (i - 1.0).abs() < tol,
            "inclination ratio {i}, tolerance {tol}"
        );
        // The check has teeth: claiming half the standard deviation shows as ratios of 4
        // (the same errors, so the same relative tolerance).
        let overconfident: Vec<_> = output.iter().map(|(q, _)| (*q, Some(p / 4.0))).collect();
        let run = run_filter(
            &mut Scripted::new(overconfident, true),
            &recs,
            RunOptions::default(),
        );
        let c = run.scores.consistency.unwrap();
        let (h, i) = (c.heading.unwrap(), c.inclination);
        assert!((h - 4.0).abs() < 4.0 * tol, "heading ratio {h}");
        assert!((i - 4.0).abs() < 4.0 * tol, "inclination ratio {i}");
    }
}
