//! A magnetometer late against the gyro, measured and compensated: on the simulated
//! AH100B's `random` motion with every magnetometer value moved three rows (30 ms) later,
//! `triaid_sensors::calibration::mag_delay` measures the delay from the recording alone, and
//! `eskf` told it (`mag_delay`) turns each value forward to its row's time and recovers the
//! accuracy of the recording without the delay.

use triaid_eval::filters::any_filter_for;
use triaid_eval::scenario::scenario;
use triaid_eval::{run_filter, RunOptions};
use triaid_filter::Sensor;
use triaid_sensors::calibration::mag_delay;
use triaid_sensors::Record;

/// Seeds of the `random` scenario no setting was chosen on.
const SEEDS: std::ops::RangeInclusive<u64> = 301..=306;

/// Rows the magnetometer is moved later.
const LATE_ROWS: usize = 3;

fn total(records: &[Record<f64>], overlay: Option<&str>) -> f64 {
    let overlay = overlay.map(|text| (text, std::path::Path::new("overlay.toml")));
    let mut f = any_filter_for("eskf", Sensor::Ah100b, overlay).unwrap();
    run_filter(&mut f, records, RunOptions::default())
        .scores
        .total_rmse_deg
}

/// The estimate is the model's own delay (-4.4 ms: its gyro behind its 40 Hz one-pole) plus
/// the 30 ms, within the fits' error bound; told it, the filter is nearer the recording
/// without the delay than the one with it (mean total RMSE over seeds 301-306: 2.894 deg on
/// time, 3.328 late, 2.963 compensated, 84 % of the loss recovered; what is left is the
/// value's age: it is turned by the rate of its row, not by the rotation it missed).
#[test]
fn a_late_magnetometer_is_measured_and_turned_forward() {
    let (mut on_time, mut late, mut compensated) = (0.0, 0.0, 0.0);
    for seed in SEEDS {
        let records: Vec<Record<f64>> = scenario("random", None, seed)
            .unwrap()
            .simulation(seed)
            .unwrap()
            .collect();
        let mut delayed = records.clone();
        for i in (0..delayed.len()).rev() {
            delayed[i].sample.mag = if i >= LATE_ROWS {
                delayed[i - LATE_ROWS].sample.mag
            } else {
                None
            };
        }
        let samples: Vec<_> = delayed.iter().map(|r| r.sample).collect();
        let base: Vec<_> = records.iter().map(|r| r.sample).collect();
        let d = mag_delay(&samples).unwrap();
        let d0 = mag_delay(&base).unwrap();
        let moved = d.delay - d0.delay;
        let bound = 5.41 * (d.std.powi(2) + d0.std.powi(2)).sqrt();
        assert!(
            (moved - LATE_ROWS as f64 * 0.01).abs() < bound,
            "seed {seed}: {d:?} against {d0:?}"
        );
        on_time += total(&records, None) / SEEDS.clone().count() as f64;
        late += total(&delayed, None) / SEEDS.clone().count() as f64;
        let told = format!("mag_delay = {}\n", d.delay);
        compensated += total(&delayed, Some(&told)) / SEEDS.clone().count() as f64;
    }
    eprintln!("mean total: on time {on_time:.3}, late {late:.3}, compensated {compensated:.3}");
    assert!(late > on_time, "{late} late, {on_time} on time");
    assert!(
        late - compensated > compensated - on_time,
        "compensated {compensated}, late {late}, on time {on_time}"
    );
}
