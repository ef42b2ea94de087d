//! Runs a filter over recorded or simulated samples: what it fused and rejected, its cost per
//! sample, and its error against the ground truth.

use std::time::Instant;

use nalgebra::UnitQuaternion;
use serde::Serialize;
use triaid_filter::{AttitudeFilter, FilterError, Fusion, FusionOutcome, RejectReason, StepStatus};
use triaid_measurement::{ImuSample, MeasurementError, Real};

use crate::metric::{is_scored, AttitudeError, ErrorAccumulator, Scores};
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

/// Counts of what a filter did with the samples it was fed.
///
/// A sample counts as *rejected* when the filter refused it as a whole (`update` returned an
/// error) or when at least one of its observations was rejected for a reason other than
/// [`RejectReason::Stale`] (no fresh value is not a rejection).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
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
    /// RMSEs over the scored samples, deg.
    pub scores: Scores,
    /// Scored samples (moving, finite truth) for which the filter had no estimate yet; they
    /// are not in [`Run::scores`].
    pub unestimated: u64,
    /// Wall-clock time of the update loop divided by the number of samples, ns.
    pub ns_per_sample: f64,
    /// Whether the filter uses the magnetometer (so heading is scored).
    pub uses_magnetometer: bool,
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
/// The cost per sample is the wall-clock time of the loop that calls `update` and reads
/// `nav_from_body` (it includes tallying the status, a few ns); scoring happens afterwards.
pub fn run_filter<T: Real, F: AttitudeFilter<T> + ?Sized>(
    filter: &mut F,
    records: &[Record<T>],
    options: RunOptions,
) -> Run {
    let mut tally = Tally::new();
    let mut estimates: Vec<Option<UnitQuaternion<T>>> = Vec::with_capacity(records.len());
    let without_mag = !filter.uses_magnetometer();
    let start = Instant::now();
    for r in records {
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
    }
    let elapsed = start.elapsed();
    let ns_per_sample = if records.is_empty() {
        f64::NAN
    } else {
        elapsed.as_nanos() as f64 / records.len() as f64
    };

    let mut acc = ErrorAccumulator::new();
    let mut unestimated = 0;
    let mut series = options.keep_series.then(ErrorSeries::default);
    for (r, est) in records.iter().zip(&estimates) {
        let scored = is_scored(r.truth.as_ref(), r.moving);
        let truth = r.truth.filter(|q| q.coords.iter().all(|c| c.is_finite()));
        match (est, truth) {
            (Some(est), Some(truth)) => {
                let e = AttitudeError::between(est, &truth);
                if scored {
                    acc.add(&e);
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
    let uses_magnetometer = filter.uses_magnetometer();
    Run {
        tally,
        scores: acc.scores(uses_magnetometer),
        unestimated,
        ns_per_sample,
        uses_magnetometer,
        series,
        estimates: options.keep_estimates.then(|| {
            estimates
                .iter()
                .map(|q| q.map(|q| UnitQuaternion::new_unchecked(crate::metric::to_f64(&q))))
                .collect()
        }),
    }
}
