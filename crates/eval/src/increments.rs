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

/// Runs `source` over `records`, pairing each increment with the true one.
pub fn increments_of<S: IncrementSource<f64>>(
    source: &mut S,
    records: &[Record<f64>],
) -> Vec<IncrementPair> {
    let mut out = Vec::new();
    let mut last: Option<usize> = None;
    for (k, r) in records.iter().enumerate() {
        match source.push(&r.sample) {
            Ok(Some(inc)) => {
                if let Some(truth) = last.and_then(|j| true_increment(records, j, k)) {
                    out.push(IncrementPair {
                        t: inc.t,
                        dt: inc.dt,
                        measured: inc.dtheta,
                        truth,
                        variance: inc.covariance.trace(),
                    });
                }
                last = Some(k);
            }
            Ok(None) => {
                // A source that starts (or restarts) here: the next increment begins at k.
                if source_started_here(r) {
                    last = Some(k);
                }
            }
            Err(_) => {}
        }
    }
    out
}

// A sample that yields no increment starts the next span only if the source kept it: TRIAID
// keeps samples with a fresh magnetometer value, the gyro keeps every sample.
fn source_started_here(r: &Record<f64>) -> bool {
    r.sample.mag.is_some()
}

/// Gyro increments (default configuration).
pub fn gyro_increments(records: &[Record<f64>]) -> Result<Vec<IncrementPair>, EvalError> {
    let mut g = GyroIncrements::new(GyroConfig::default())
        .map_err(|e| EvalError::Invalid(format!("gyro source: {e}")))?;
    // The gyro keeps every sample: pair spans by hand.
    let mut out = Vec::new();
    for (k, r) in records.iter().enumerate() {
        if let Ok(Some(inc)) = g.push(&r.sample) {
            if let Some(truth) = (k > 0).then(|| true_increment(records, k - 1, k)).flatten() {
                out.push(IncrementPair {
                    t: inc.t,
                    dt: inc.dt,
                    measured: inc.dtheta,
                    truth,
                    variance: inc.covariance.trace(),
                });
            }
        }
    }
    Ok(out)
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
