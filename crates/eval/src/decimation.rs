//! Recordings at a lower sample rate: more test data from the same motions, as a slower sensor
//! would have recorded them.
//!
//! Every `n` consecutive rows become one, at the time of the last of them (its truth, its
//! `moving` flag, its accelerometer value and its file line): the sensor samples at `1/n` of
//! the rate. Its gyro value is the mean rate of the `n` rows, so that the rate times the new
//! interval is the rotation the original rows integrate to (each row's rate stands for the
//! interval that ends at it, as the filters take it; keeping one raw rate in `n` would alias
//! the motion's fast part into the increments). The accelerometer is sampled, not averaged:
//! the mean of the `n` rows would lag the row's time by `(n - 1) / 2` rows (3.5 ms for BROAD
//! with 3, which took every filter's inclination from 0.68-0.70 to 0.79 deg). The
//! magnetometer's value is the newest fresh value among the `n` rows, as a sensor read at
//! the lower rate delivers its magnetometer's latest value (up to `n - 1` rows old), and
//! none when no row has one. A group with a missing gyro value has none (a fault counts for
//! its whole interval). Rows after the last whole group are dropped.
//!
//! The defaults of a filter are meant to hold at any sample rate (noise per unit time, time
//! constants in seconds): its figures at a lower rate are a check of what they were not
//! tuned on, as the recordings played backwards are (see [`crate::reversal`]).

use nalgebra::Vector3;
use triaid_sensors::recording::Record;

/// Makes one row of every `n` (see the module documentation); `n` of 0 or 1 leaves the
/// records as they are.
pub fn decimate(records: &mut Vec<Record<f64>>, n: usize) {
    if n < 2 {
        return;
    }
    let groups = records.len() / n;
    let scale = 1.0 / n as f64;
    for g in 0..groups {
        let rows = &records[g * n..(g + 1) * n];
        let mut merged = rows[n - 1];
        merged.sample.gyro = rows
            .iter()
            .map(|r| r.sample.gyro)
            .sum::<Option<Vector3<f64>>>()
            .map(|w| w * scale);
        merged.sample.mag = rows.iter().rev().find_map(|r| r.sample.mag);
        records[g] = merged;
    }
    records.truncate(groups);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use triaid_measurement::ImuSample;

    fn record(i: usize, fresh: bool) -> Record<f64> {
        let x = i as f64;
        Record {
            sample: ImuSample {
                t: 0.5 * x,
                gyro: Some(Vector3::new(x, -2.0 * x, 1.0)),
                accel: Vector3::new(0.0, x, 9.81),
                mag: fresh.then(|| Vector3::new(x, 0.0, -40.0)),
            },
            truth: Some(UnitQuaternion::from_euler_angles(0.0, 0.0, x)),
            moving: Some(i % 2 == 0),
            line: i as u64 + 2,
        }
    }

    #[test]
    fn each_group_keeps_its_last_row_with_mean_rates_and_the_newest_field() {
        // Rows 0..7: freshness on 0, 1, 4; groups of three are (0 1 2), (3 4 5), and row 6 is
        // dropped.
        let original: Vec<_> = (0..7).map(|i| record(i, matches!(i, 0 | 1 | 4))).collect();
        let mut r = original.clone();
        decimate(&mut r, 3);
        assert_eq!(r.len(), 2);
        for (k, x) in r.iter().enumerate() {
            let last = &original[3 * k + 2];
            assert_eq!(x.sample.t, last.sample.t);
            assert_eq!(
                (x.truth, x.moving, x.line),
                (last.truth, last.moving, last.line)
            );
            // The mean rate of rows 3k, 3k + 1, 3k + 2 is row 3k + 1's (linear in the row);
            // the accelerometer is the last row's.
            let mid = &original[3 * k + 1];
            assert!((x.sample.gyro.unwrap() - mid.sample.gyro.unwrap()).norm() < 1e-12);
            assert_eq!(x.sample.accel, last.sample.accel);
        }
        assert_eq!(
            r[0].sample.mag, original[1].sample.mag,
            "the newest of 0 and 1"
        );
        assert_eq!(r[1].sample.mag, original[4].sample.mag);
        // The rotation over the new interval is the one the rows integrate to: the mean rate
        // times the group's time (rectangular rule, each row's rate over the row before).
        let w: Vector3<f64> = original[4..7].iter().map(|x| x.sample.gyro.unwrap()).sum();
        let mut r2 = original[1..7].to_vec();
        decimate(&mut r2, 3);
        let dt = r2[1].sample.t - r2[0].sample.t;
        assert!((r2[1].sample.gyro.unwrap() * dt - w * 0.5).norm() < 1e-12);
    }

    #[test]
    fn a_group_without_a_field_or_a_gyro_value_has_none() {
        let mut r: Vec<_> = (0..4).map(|i| record(i, false)).collect();
        r[3].sample.gyro = None;
        decimate(&mut r, 2);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].sample.mag, None);
        assert!(r[0].sample.gyro.is_some());
        assert_eq!(
            r[1].sample.gyro, None,
            "a missing value counts for its group"
        );
        let mut same: Vec<_> = (0..3).map(|i| record(i, true)).collect();
        let before = same.clone();
        decimate(&mut same, 1);
        assert_eq!(same, before);
        let mut empty: Vec<Record<f64>> = Vec::new();
        decimate(&mut empty, 3);
        assert!(empty.is_empty());
    }
}
