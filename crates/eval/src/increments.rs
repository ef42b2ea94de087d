//! Gyro and TRIAID increments side by side on the same records, with the true increments,
//! as rates (the increment over its own span divided by the span), for plots and the paper's
//! figures.

use nalgebra::Vector3;
use triaid_measurement::{so3, GyroConfig, GyroIncrements, IncrementSource, Triaid, TriaidConfig};

use crate::{EvalError, Record};

/// One increment of a source with the true increment over the same span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IncrementPair {
    /// End of the span, s.
    pub t: f64,
    /// Span, s.
    pub dt: f64,
    /// Measured increment, rad, body frame.
    pub measured: Vector3<f64>,
    /// True increment `Log(q(t - dt)⁻¹ q(t))`, rad.
    pub truth: Vector3<f64>,
    /// Trace of the increment's covariance, rad².
    pub variance: f64,
}

fn true_increment(records: &[Record<f64>], from: usize, to: usize) -> Option<Vector3<f64>> {
    let (a, b) = (records[from].truth?, records[to].truth?);
    Some(so3::log(&(a.inverse() * b)))
}

/// Runs `source` over `records`, pairing each increment with the true one over its own span
/// `(t - dt, t]`: it starts at the record at time `t - dt`, whatever the source (the gyro
/// spans one sample; TRIAID the samples since its last frame; a custom source its own).
pub fn increments_of<S: IncrementSource<f64>>(
    source: &mut S,
    records: &[Record<f64>],
) -> Vec<IncrementPair> {
    let mut out = Vec::new();
    for (k, r) in records.iter().enumerate() {
        let Ok(Some(inc)) = source.push(&r.sample) else {
            continue;
        };
        let truth =
            span_start(&records[..k], inc.t, inc.dt).and_then(|j| true_increment(records, j, k));
        if let Some(truth) = truth {
            out.push(IncrementPair {
                t: inc.t,
                dt: inc.dt,
                measured: inc.dtheta,
                truth,
                variance: inc.covariance.trace(),
            });
        }
    }
    out
}

/// The index of the record of `before` at time `t - dt` (s), to rounding: the difference
/// `t - dt` is within a few units in the last place of `t`, far below a millionth of the
/// span `dt`.
fn span_start(before: &[Record<f64>], t: f64, dt: f64) -> Option<usize> {
    let start = t - dt;
    let tolerance = (1e-6 * dt).max(8.0 * f64::EPSILON * t.abs());
    let j = before.partition_point(|r| r.sample.t < start - tolerance);
    let r = before.get(j)?;
    ((r.sample.t - start).abs() <= tolerance).then_some(j)
}

/// Gyro increments (default configuration).
pub fn gyro_increments(records: &[Record<f64>]) -> Result<Vec<IncrementPair>, EvalError> {
    let mut g = GyroIncrements::new(GyroConfig::default())
        .map_err(|e| EvalError::Invalid(format!("gyro source: {e}")))?;
    Ok(increments_of(&mut g, records))
}

/// TRIAID increments with `config`.
pub fn triaid_increments(
    records: &[Record<f64>],
    config: TriaidConfig<f64>,
) -> Result<Vec<IncrementPair>, EvalError> {
    let mut s =
        Triaid::new(config).map_err(|e| EvalError::Invalid(format!("TRIAID source: {e}")))?;
    Ok(increments_of(&mut s, records))
}
