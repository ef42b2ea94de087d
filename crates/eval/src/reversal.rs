//! Recordings played backwards in time: more test data from the same motions.
//!
//! Played backwards, a recording is one of the reversed motion. The sensor passes through the
//! same attitudes in the opposite order, so the angular rate changes sign; the specific force
//! and the field are the same vectors at the same attitudes (the acceleration, the second
//! derivative of the position, does not change sign when time runs backwards). The result
//! keeps the recording's clock: its first row is at the original first row's time and the
//! intervals between rows are the original ones in reverse order. A magnetometer value stays
//! fresh at the row where it was measured; the truth and `moving` go with their rows, and so
//! does the file line that errors name.
//!
//! What is not symmetric in time stays with the sensors and the filters: a channel that lags
//! another leads it when played back (BROAD's accelerometer, about one row ahead of the
//! gyro, is then one behind), a low-pass sees the motion from its other end, and a recording
//! that starts at rest and ends in motion becomes one that starts in motion. A filter's
//! figures on reversed recordings are a check of what its defaults were not tuned on, not
//! the same figures again.

use triaid_sensors::recording::Record;

/// Plays `records` backwards in place (see the module documentation): row `k` of the result
/// is row `n - 1 - k` of the original, at time `t_0 + (t_{n-1} - t_{n-1-k})`, with its gyro
/// rate negated.
pub fn reverse_in_time(records: &mut [Record<f64>]) {
    let (Some(first), Some(last)) = (records.first(), records.last()) else {
        return;
    };
    let (t0, t_end) = (first.sample.t, last.sample.t);
    records.reverse();
    for r in records.iter_mut() {
        r.sample.t = t0 + (t_end - r.sample.t);
        if let Some(w) = r.sample.gyro.as_mut() {
            *w = -*w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};
    use triaid_measurement::ImuSample;

    fn record(t: f64, w: f64, fresh: bool, line: u64) -> Record<f64> {
        Record {
            sample: ImuSample {
                t,
                gyro: Some(Vector3::new(w, 2.0 * w, -w)),
                accel: Vector3::new(0.0, t, 9.81),
                mag: fresh.then(|| Vector3::new(t, 0.0, -40.0)),
            },
            truth: Some(UnitQuaternion::from_euler_angles(0.0, 0.0, t)),
            moving: Some(line % 2 == 0),
            line,
        }
    }

    #[test]
    fn rows_run_backwards_on_the_same_clock_with_the_rates_negated() {
        // An uneven time base: the intervals must come back in reverse order.
        let times = [1.0, 1.25, 1.75, 2.0, 3.0];
        let original: Vec<_> = times
            .iter()
            .enumerate()
            .map(|(i, &t)| record(t, 0.1 * (i as f64 + 1.0), i % 2 == 0, i as u64 + 2))
            .collect();
        let mut r = original.clone();
        reverse_in_time(&mut r);
        let got: Vec<f64> = r.iter().map(|x| x.sample.t).collect();
        assert_eq!(got, [1.0, 2.0, 2.25, 2.75, 3.0]);
        for (k, x) in r.iter().enumerate() {
            let o = &original[times.len() - 1 - k];
            assert_eq!(x.sample.gyro, o.sample.gyro.map(|w| -w));
            assert_eq!(x.sample.accel, o.sample.accel);
            assert_eq!(x.sample.mag, o.sample.mag, "freshness stays with its row");
            assert_eq!((x.truth, x.moving, x.line), (o.truth, o.moving, o.line));
        }
        // Twice is the original (these times are exact in binary).
        reverse_in_time(&mut r);
        assert_eq!(r, original);
    }

    #[test]
    fn a_missing_gyro_value_stays_missing_and_nothing_is_nothing() {
        let mut r = vec![record(0.0, 1.0, true, 2), record(0.5, 1.0, false, 3)];
        r[0].sample.gyro = None;
        reverse_in_time(&mut r);
        assert_eq!(r[1].sample.gyro, None);
        assert_eq!(r[0].sample.gyro, Some(-Vector3::new(1.0, 2.0, -1.0)));
        let mut empty: Vec<Record<f64>> = Vec::new();
        reverse_in_time(&mut empty);
        assert!(empty.is_empty());
    }
}
