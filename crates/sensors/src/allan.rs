//! Overlapping Allan deviation, for checking sensor models against their parameters.

/// Overlapping Allan deviation of the rate samples `y` (any unit u, sample period `dt` s) at
/// cluster size `m` samples (`tau = m dt`); u. `None` if the series is shorter than `2m + 1`.
///
/// Computed from the integrated series `x_k = dt * sum_{i<k} y_i`:
/// `AVAR(tau) = sum_k (x_{k+2m} - 2 x_{k+m} + x_k)² / (2 tau² (N - 2m))`.
pub fn allan_deviation(y: &[f64], dt: f64, m: usize) -> Option<f64> {
    let n = y.len();
    if m == 0 || n < 2 * m + 1 {
        return None;
    }
    let mut x = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    x.push(0.0);
    for v in y {
        acc += v * dt;
        x.push(acc);
    }
    let tau = m as f64 * dt;
    let terms = n + 1 - 2 * m;
    let mut s = 0.0;
    for k in 0..terms {
        let d = x[k + 2 * m] - 2.0 * x[k + m] + x[k];
        s += d * d;
    }
    Some((s / (2.0 * tau * tau * terms as f64)).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error_model::SensorRng;

    #[test]
    fn white_noise_allan_is_density_over_sqrt_tau() {
        // White noise of std s at dt: density N = s sqrt(dt), ADEV(tau) = N / sqrt(tau).
        let mut r = SensorRng::new(3, 0);
        let dt: f64 = 0.01;
        let y: Vec<f64> = (0..200_000).map(|_| r.normal()).collect();
        let n = dt.sqrt();
        for m in [1usize, 10, 100] {
            let a = allan_deviation(&y, dt, m).unwrap();
            let expect = n / (m as f64 * dt).sqrt();
            // Relative std of the estimate <= 1/sqrt(2 (N/m - 1)) <= 1.6 % at m = 100; 5 sigma.
            assert!((a / expect - 1.0).abs() < 0.08, "m {m}: {a} vs {expect}");
        }
        assert!(allan_deviation(&y[..10], dt, 5).is_none());
    }
}
