//! The magnetometer's delay against the gyro, from the kinematics of a field fixed in the
//! world: in the body frame such a field turns against the body, `dm/dt = -w x m`, so a
//! magnetometer whose values show the field `d` later than the gyro's rows matches
//! `-w(t - d) x m(t)` best. The delay is the shift of the gyro that fits the field's change
//! best (least squares over the recording), with its standard deviation.
//!
//! Why it matters: a heading taken from a value `d` old while the body turns at `w` about the
//! vertical is `w d` behind (1.4 deg at 2.4 rad/s and 10 ms), and the field the value shows
//! turned by `|w| d` against the attitude the gyro carried. The filters do not estimate the
//! delay; `triaid calibrate` reports it, and a user sets the filter's timing uncertainty of
//! the magnetometer from it (`carried_field.timing`).
//!
//! The fit needs a magnetometer without hard or soft iron (the samples calibrated first:
//! [`calibrate`](super::calibrate) does), a field without disturbances, and rotation (it
//! refuses to tell when the field's change does not single out a shift).

use nalgebra::Vector3;
use triaid_measurement::ImuSample;

use super::still::{median_step, Prefix};

/// The estimated delay of the magnetometer against the gyro.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagDelay {
    /// Delay, s: positive when the magnetometer's values show the field later than the
    /// gyro's rows (the magnetometer lags), negative when earlier.
    pub delay: f64,
    /// Its standard deviation, s (the jackknife over eight stretches of the recording's
    /// time).
    pub std: f64,
    /// Rows the fit used.
    pub rows: usize,
}

/// Largest delay searched, s, each way.
pub const MAX_MAG_DELAY: f64 = 0.05;

/// Time over which the rates and the field are averaged before their changes are compared, s
/// (a centred moving mean, the same for both, which leaves their relative delay as it is
/// and averages the magnetometer's noise out of its differences).
pub const DELAY_SMOOTHING: f64 = 0.05;

/// The delay must lie at least this many of its standard deviations inside the range
/// searched, or the fit says nothing.
const MIN_SEPARATION: f64 = 3.0;

/// Estimates the magnetometer's delay against the gyro from `samples` (in time order, body
/// frame, the magnetometer calibrated). Rows without a gyro value end a stretch; between two
/// fresh magnetometer values the field is interpolated to the rows (each fresh value taken at
/// its own row). `None` when the samples do not tell: fewer than a few seconds of stretches,
/// no rotation, or a best shift at the end of the range searched ([`MAX_MAG_DELAY`]).
pub fn mag_delay(samples: &[ImuSample<f64>]) -> Option<MagDelay> {
    let dt = median_step(samples)?;
    let half_window = ((DELAY_SMOOTHING / dt / 2.0).round() as usize).max(1);
    let max_shift = ((MAX_MAG_DELAY / dt).round() as usize).max(2);
    let stretches = stretches(samples);
    let (t0, t1) = (samples.first()?.t, samples.last()?.t);
    let span = (t1 - t0) / BLOCKS as f64;
    // Per block of the recording's time and per shift s (rows, the gyro at row k + s against
    // the field's change at row k): the sum of squared residuals, and the rows.
    let shifts = 2 * max_shift + 1;
    let mut cost = vec![vec![0.0; shifts]; BLOCKS];
    let mut rows = [0usize; BLOCKS];
    for stretch in &stretches {
        let n = stretch.t.len();
        if n < 2 * (half_window + max_shift) + 3 {
            continue;
        }
        let w = smooth(&stretch.w, half_window);
        let m = smooth(&stretch.m, half_window);
        for k in half_window + max_shift + 1..n - half_window - max_shift - 1 {
            let block = (((stretch.t[k] - t0) / span) as usize).min(BLOCKS - 1);
            let dm = (m[k + 1] - m[k - 1]) / (stretch.t[k + 1] - stretch.t[k - 1]);
            for (i, c) in cost[block].iter_mut().enumerate() {
                let g = w[k + i - max_shift];
                *c += (dm + g.cross(&m[k])).norm_squared();
            }
            rows[block] += 1;
        }
    }
    let total: Vec<f64> = (0..shifts)
        .map(|i| cost.iter().map(|c| c[i]).sum())
        .collect();
    let shift = best_shift(&total, max_shift)?;
    // The standard deviation by the jackknife over the blocks (the fit without each block in
    // turn): the residuals are correlated over the smoothing and carry the model's own error
    // (the smoothed product against the product smoothed), which a formula from the residual
    // would take for noise, and a block without rotation, which cannot be fitted alone, is
    // only left out.
    let without: Vec<f64> = (0..BLOCKS)
        .filter(|&b| rows[b] > 0)
        .filter_map(|b| {
            let rest: Vec<f64> = (0..shifts).map(|i| total[i] - cost[b][i]).collect();
            best_shift(&rest, max_shift)
        })
        .collect();
    if without.len() < BLOCKS / 2 {
        return None;
    }
    let nb = without.len() as f64;
    let mean = without.iter().sum::<f64>() / nb;
    let var = without.iter().map(|s| (s - mean).powi(2)).sum::<f64>() * (nb - 1.0) / nb;
    let std_rows = var.sqrt();
    let separation = (max_shift as f64 - shift.abs()) / std_rows.max(f64::MIN_POSITIVE);
    if !(separation >= MIN_SEPARATION) {
        return None;
    }
    // The gyro at row k + s fits the field of row k: the field is -s rows behind.
    Some(MagDelay {
        delay: -shift * dt,
        std: std_rows * dt,
        rows: rows.iter().sum(),
    })
}

/// Blocks of the recording whose fits give the estimate's spread.
const BLOCKS: usize = 8;

/// The shift (rows, from `-max_shift`) at the least of `cost` (one value per shift), refined
/// by the parabola through it and its neighbours; `None` at an end of the range or where the
/// costs do not curve up.
fn best_shift(cost: &[f64], max_shift: usize) -> Option<f64> {
    let best = (0..cost.len()).min_by(|&a, &b| cost[a].total_cmp(&cost[b]))?;
    if best == 0 || best == cost.len() - 1 {
        return None;
    }
    let (a, b, c) = (cost[best - 1], cost[best], cost[best + 1]);
    let curvature = a - 2.0 * b + c;
    if !(curvature > 0.0) {
        return None;
    }
    Some(best as f64 - max_shift as f64 + (a - c) / (2.0 * curvature))
}

/// Rows with a gyro value between fresh magnetometer values, the field interpolated to them.
struct Stretch {
    t: Vec<f64>,
    w: Vec<Vector3<f64>>,
    m: Vec<Vector3<f64>>,
}

/// The stretches of `samples`: a row without a gyro value, or one not after the previous,
/// ends one; each runs from a fresh magnetometer value to the last fresh value before it
/// ends.
fn stretches(samples: &[ImuSample<f64>]) -> Vec<Stretch> {
    let mut out = Vec::new();
    let mut current: Vec<&ImuSample<f64>> = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    for s in samples {
        let usable = s.gyro.is_some() && s.t > last_t && s.t.is_finite();
        if !usable {
            out.extend(interpolated(&current));
            current.clear();
        }
        if s.gyro.is_some() && s.t.is_finite() {
            current.push(s);
        }
        last_t = s.t;
    }
    out.extend(interpolated(&current));
    out
}

/// The rows of `rows` from its first fresh magnetometer value to its last, the field linearly
/// interpolated between fresh values.
fn interpolated(rows: &[&ImuSample<f64>]) -> Option<Stretch> {
    let fresh: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].mag.is_some()).collect();
    let (&first, &last) = (fresh.first()?, fresh.last()?);
    let mut st = Stretch {
        t: Vec::with_capacity(last - first + 1),
        w: Vec::with_capacity(last - first + 1),
        m: Vec::with_capacity(last - first + 1),
    };
    for pair in fresh.windows(2) {
        let (i, j) = (pair[0], pair[1]);
        let (ma, mb) = (rows[i].mag?, rows[j].mag?);
        let (ta, tb) = (rows[i].t, rows[j].t);
        for r in &rows[i..j] {
            let f = (r.t - ta) / (tb - ta);
            st.t.push(r.t);
            st.w.push(r.gyro?);
            st.m.push(ma + (mb - ma) * f);
        }
    }
    st.t.push(rows[last].t);
    st.w.push(rows[last].gyro?);
    st.m.push(rows[last].mag?);
    Some(st)
}

/// The centred moving mean of `v` over `2 h + 1` rows (fewer at the ends), from the still
/// test's prefix sums.
fn smooth(v: &[Vector3<f64>], h: usize) -> Vec<Vector3<f64>> {
    let sums = Prefix::new(v.iter().copied(), Vector3::zeros());
    (0..v.len())
        .map(|k| sums.stats(k.saturating_sub(h), (k + h + 1).min(v.len())).0)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A body turning in smooth random directions at 100 Hz for `seconds` in a field fixed in
    /// the world, its magnetometer `lag` rows behind the gyro, with white noise `noise` (µT)
    /// on the magnetometer; fresh magnetometer values every `every` rows.
    fn turning(
        seconds: f64,
        lag: usize,
        noise: f64,
        every: usize,
        seed: u64,
    ) -> Vec<ImuSample<f64>> {
        let dt = 0.01;
        let n = (seconds / dt) as usize;
        let field = Vector3::new(0.0, 20.0, -45.0);
        let rate = |t: f64| {
            Vector3::new(
                2.0 * (0.7 * t).sin() + 0.8 * (2.3 * t + 1.0).sin(),
                1.5 * (1.1 * t + 2.0).sin(),
                2.5 * (0.5 * t + 0.5).sin() + (3.1 * t).cos(),
            )
        };
        // The attitude integrated finely (the rate at each sub-step's middle); the gyro reads
        // the rate at its row's time.
        let sub = 20;
        let h = dt / sub as f64;
        let mut q = UnitQuaternion::identity();
        let mut fields = Vec::with_capacity(n);
        let mut rates = Vec::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * dt;
            fields.push(q.inverse_transform_vector(&field));
            rates.push(rate(t));
            for j in 0..sub {
                q *= UnitQuaternion::from_scaled_axis(rate(t + (j as f64 + 0.5) * h) * h);
            }
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let normal = Normal::new(0.0, noise.max(f64::MIN_POSITIVE)).unwrap();
        (0..n)
            .map(|k| {
                let fresh = k % every == 0 && k >= lag;
                let mag = fresh.then(|| {
                    let e = Vector3::from_fn(|_, _| normal.sample(&mut rng));
                    fields[k - lag] + if noise > 0.0 { e } else { Vector3::zeros() }
                });
                ImuSample {
                    t: k as f64 * dt,
                    gyro: Some(rates[k]),
                    accel: Vector3::new(0.0, 0.0, 9.8),
                    mag,
                }
            })
            .collect()
    }

    #[test]
    fn a_known_lag_is_recovered_within_its_std() {
        // Noise-free: the lag to a tenth of a row.
        for lag in [0, 1, 3] {
            let d = mag_delay(&turning(60.0, lag, 0.0, 1, 1)).unwrap();
            let want = lag as f64 * 0.01;
            assert!((d.delay - want).abs() < 0.001, "lag {lag}: {d:?}");
        }
        // With the magnetometer's noise (0.2 µT, the HMC5883L's) and a sparse magnetometer
        // (a fresh value every second row): the estimate within its error bound of the truth
        // (the standard deviation is the jackknife's over eight blocks, seven degrees of
        // freedom: 5.41 is the Student t's 99.9 % two-sided quantile), and to better than a
        // millisecond
        // (measured 0.06-0.11 ms, errors -0.06 to +0.21 ms).
        for seed in 0..5 {
            let d = mag_delay(&turning(120.0, 2, 0.2, 2, seed)).unwrap();
            assert!(
                (d.delay - 0.02).abs() < 5.41 * d.std && d.std < 1e-3,
                "seed {seed}: {d:?}"
            );
        }
    }

    #[test]
    fn without_rotation_or_rows_it_says_nothing() {
        let mut still = turning(30.0, 0, 0.2, 1, 1);
        for s in &mut still {
            s.gyro = Some(Vector3::zeros());
            s.mag = s.mag.map(|_| Vector3::new(0.0, 20.0, -45.0));
        }
        assert_eq!(mag_delay(&still), None);
        assert_eq!(mag_delay(&[]), None);
        let short = turning(0.2, 0, 0.0, 1, 1);
        assert_eq!(mag_delay(&short), None);
        // No magnetometer at all.
        let mut none = turning(30.0, 0, 0.0, 1, 1);
        for s in &mut none {
            s.mag = None;
        }
        assert_eq!(mag_delay(&none), None);
    }
}
