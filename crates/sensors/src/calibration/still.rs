//! The gyro bias from a still period: the mean gyro over the longest stretch in which the
//! gyro and the accelerometer hardly vary.
//!
//! A sample is still when it lies in a window of [`StillOptions::window`] seconds (counted in
//! samples at the median step) whose per-axis standard deviations of the gyro and of the
//! accelerometer stay below their limits and whose mean rate is small
//! ([`StillOptions::max_rate`], which keeps a constant rotation out, as on a turntable). The
//! longest run of consecutive still samples (a gap in time longer than five median steps
//! breaks a run) that lasts at least [`StillOptions::min_duration`] gives the bias. Rows with a
//! non-finite gyro or accelerometer are never still.

use nalgebra::Vector3;
use triaid_measurement::ImuSample;

/// Limits of the still-period detection. `Default` is documented per field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillOptions {
    /// Window over which the variation is measured, s. Default 0.5.
    pub window: f64,
    /// Shortest still stretch accepted, s. Default 2.
    pub min_duration: f64,
    /// Largest standard deviation of each gyro axis over a window, rad/s. Default 0.02
    /// (1.1 deg/s: several times the white noise of MEMS gyros at 100-300 Hz, which is
    /// 0.1-0.3 deg/s per sample, below a hand's tremor).
    pub max_gyro_std: f64,
    /// Largest standard deviation of each accelerometer axis over a window, m/s². Default
    /// 0.1 (about 10 mg; MEMS noise is 1-4 mg per sample).
    pub max_accel_std: f64,
    /// Largest norm of the mean rate over a window, rad/s. Default 0.1 (5.7 deg/s, above the
    /// turn-on bias of uncalibrated MEMS gyros, which is a few deg/s).
    pub max_rate: f64,
}

impl Default for StillOptions {
    fn default() -> Self {
        Self {
            window: 0.5,
            min_duration: 2.0,
            max_gyro_std: 0.02,
            max_accel_std: 0.1,
            max_rate: 0.1,
        }
    }
}

/// The longest still stretch and the gyro's statistics over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillPeriod {
    /// Time of its first sample, s.
    pub start: f64,
    /// Time of its last sample, s.
    pub end: f64,
    /// Samples in it.
    pub samples: usize,
    /// Mean gyro over it: the bias, rad/s, body frame.
    pub gyro_mean: Vector3<f64>,
    /// Standard deviation of each gyro axis over it, rad/s.
    pub gyro_std: Vector3<f64>,
}

impl StillPeriod {
    /// Its length, s.
    pub fn duration(&self) -> f64 {
        self.end - self.start
    }
}

/// Prefix sums of a vector signal and its squares, relative to a reference value (for
/// accuracy when the mean is large, as the accelerometer's is).
pub(super) struct Prefix {
    sum: Vec<Vector3<f64>>,
    sum_sq: Vec<Vector3<f64>>,
}

impl Prefix {
    pub(super) fn new(values: impl Iterator<Item = Vector3<f64>>, reference: Vector3<f64>) -> Self {
        let mut sum = vec![Vector3::zeros()];
        let mut sum_sq = vec![Vector3::zeros()];
        for v in values {
            let d = v - reference;
            let (s, q) = (sum[sum.len() - 1], sum_sq[sum_sq.len() - 1]);
            sum.push(s + d);
            sum_sq.push(q + d.component_mul(&d));
        }
        Self { sum, sum_sq }
    }

    /// Mean (relative to the reference) and per-axis standard deviation over `i..j`.
    pub(super) fn stats(&self, i: usize, j: usize) -> (Vector3<f64>, Vector3<f64>) {
        let n = (j - i) as f64;
        let mean = (self.sum[j] - self.sum[i]) / n;
        let sq = (self.sum_sq[j] - self.sum_sq[i]) / n;
        let var = sq - mean.component_mul(&mean);
        (mean, var.map(|v| v.max(0.0).sqrt()))
    }
}

/// The median of the positive time steps of `samples`, s; `None` without one.
pub(super) fn median_step(samples: &[ImuSample<f64>]) -> Option<f64> {
    let mut steps: Vec<f64> = samples
        .windows(2)
        .map(|w| w[1].t - w[0].t)
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    Some(steps[steps.len() / 2])
}

/// The longest still stretch of `samples` (in time order), `None` if none lasts
/// [`StillOptions::min_duration`]. Never panics (non-finite values are never still).
pub fn longest_still_period(
    samples: &[ImuSample<f64>],
    options: &StillOptions,
) -> Option<StillPeriod> {
    let n = samples.len();
    if n < 2 {
        return None;
    }
    let dt = median_step(samples)?;
    let w = ((options.window / dt).round() as usize).clamp(2, n);
    let finite = |s: &ImuSample<f64>| {
        s.t.is_finite()
            && s.gyro.is_some_and(|w| w.iter().all(|x| x.is_finite()))
            && s.accel.iter().all(|x| x.is_finite())
    };
    let clean = |v: Vector3<f64>, ok: bool| if ok { v } else { Vector3::zeros() };
    let ok: Vec<bool> = samples.iter().map(finite).collect();
    let reference = samples
        .iter()
        .find(|s| finite(s))
        .map_or(Vector3::zeros(), |s| s.accel);
    let gyro = Prefix::new(
        samples
            .iter()
            .zip(&ok)
            .map(|(s, &k)| clean(s.gyro.unwrap_or_else(Vector3::zeros), k)),
        Vector3::zeros(),
    );
    let accel = Prefix::new(
        samples.iter().zip(&ok).map(|(s, &k)| clean(s.accel, k)),
        reference,
    );
    let bad = Prefix::new(
        ok.iter().map(|&k| Vector3::repeat(f64::from(u8::from(!k)))),
        Vector3::zeros(),
    );
    // Cover every sample of every quiet window.
    let mut cover = vec![0i64; n + 1];
    for i in 0..=(n - w) {
        let j = i + w;
        if bad.sum[j].x - bad.sum[i].x > 0.0 {
            continue;
        }
        if !(samples[j - 1].t - samples[i].t <= 5.0 * dt * w as f64) {
            continue;
        }
        let (gm, gs) = gyro.stats(i, j);
        let (_, a_s) = accel.stats(i, j);
        if gs.max() <= options.max_gyro_std
            && a_s.max() <= options.max_accel_std
            && gm.norm() <= options.max_rate
        {
            cover[i] += 1;
            cover[j] -= 1;
        }
    }
    let mut best: Option<(usize, usize)> = None;
    let mut run_start: Option<usize> = None;
    let mut depth = 0i64;
    for k in 0..=n {
        let still = k < n && {
            depth += cover[k];
            depth > 0
        };
        let gap = k > 0 && k < n && !(samples[k].t - samples[k - 1].t <= 5.0 * dt);
        if let Some(s) = run_start {
            if !still || gap {
                let len = samples[k - 1].t - samples[s].t;
                if best.is_none_or(|(bs, be)| len > samples[be - 1].t - samples[bs].t) {
                    best = Some((s, k));
                }
                run_start = None;
            }
        }
        if still && run_start.is_none() {
            run_start = Some(k);
        }
    }
    let (s, e) = best?;
    let start = samples[s].t;
    let end = samples[e - 1].t;
    if !(end - start >= options.min_duration) {
        return None;
    }
    let (mean, std) = gyro.stats(s, e);
    Some(StillPeriod {
        start,
        end,
        samples: e - s,
        gyro_mean: mean,
        gyro_std: std,
    })
}
