//! The demo's phases and its inclination errors per phase.

use triaid_eval::demo::{demo_filter, demo_phases, demo_records, run_demo};
use triaid_eval::filters::filter_names;
use triaid_eval::phases::{combined_rmse, inclination_by_phase, Motion};
use triaid_eval::{run_filter, Run, RunOptions};
use triaid_sensors::recording::Record;

/// Runs filter `name` over `records`, keeping the error series.
fn run_with_series(name: &str, records: &[Record<f64>]) -> Run {
    let mut f = demo_filter(name).unwrap();
    run_filter(
        f.as_mut(),
        records,
        RunOptions {
            keep_series: true,
            keep_estimates: false,
        },
    )
}

#[test]
fn phases_cover_the_flight_and_find_its_turn() {
    let records = demo_records().unwrap();
    let phases = demo_phases(&records);
    assert_eq!(
        phases.iter().map(|p| p.samples).sum::<usize>(),
        records.len()
    );
    for w in phases.windows(2) {
        assert!(w[0].end < w[1].start && w[0].motion != w[1].motion);
    }
    // The built-in flight: at rest, a take-off roll, then one right turn of about 3 deg/s at
    // 45 m/s, so a bank of atan(45 * 0.0524 / 9.8) = 13.5 deg for about 30 s.
    assert_eq!(phases[0].motion, Motion::Steady);
    assert_eq!(phases[1].motion, Motion::Accelerating);
    let turns: Vec<_> = phases
        .iter()
        .filter(|p| p.motion == Motion::Turning)
        .collect();
    assert_eq!(turns.len(), 1, "{phases:?}");
    let turn = turns[0];
    assert!((turn.max_bank_deg - 13.5).abs() < 0.3, "{turn:?}");
    assert!(turn.end - turn.start > 25.0 && turn.end - turn.start < 40.0);
    // In a coordinated turn the specific force tilts with the bank.
    assert!(
        (turn.max_tilt_deg - turn.max_bank_deg).abs() < 0.5,
        "{turn:?}"
    );
}

#[test]
fn inclination_by_phase_adds_up_to_the_overall_rmse() {
    let records = demo_records().unwrap();
    let phases = demo_phases(&records);
    for name in filter_names() {
        let run = run_with_series(name, &records);
        let scores = inclination_by_phase(run.series.as_ref().unwrap(), &phases);
        assert_eq!(scores.len(), phases.len());
        let n: u64 = scores.iter().map(|s| s.samples).sum();
        assert_eq!(n, run.scores.scored_samples, "{name}");
        // Mean of squares weighted by sample counts, by hand and by `combined_rmse`.
        let by_hand = (scores
            .iter()
            .filter(|s| s.samples > 0)
            .map(|s| s.samples as f64 * s.inclination_rmse_deg.powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        let overall = run.scores.inclination_rmse_deg;
        assert!(
            (by_hand - overall).abs() <= 1e-9 * overall,
            "{name}: {by_hand} vs {overall}"
        );
        assert!((combined_rmse(&scores) - overall).abs() <= 1e-9 * overall);
    }
}

#[test]
fn the_demo_explains_its_table_on_screen_and_in_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let report = run_demo(dir.path()).unwrap();
    let text = &report.explanation;
    let turn = report
        .phases
        .iter()
        .find(|p| p.motion == Motion::Turning)
        .unwrap();
    assert!(
        text.contains(&format!("bank up to {:.1} deg", turn.max_bank_deg)),
        "{text}"
    );
    // One row per filter; its last cell is the overall inclination RMSE of the main table.
    for (name, run) in &report.runs {
        let row = text
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no row for {name}:\n{text}"));
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        assert_eq!(cells.len(), report.phases.len() + 2, "{row}");
        let all: f64 = cells.last().unwrap().parse().unwrap();
        assert!(
            (all - run.scores.inclination_rmse_deg).abs() < 0.006,
            "{row}"
        );
        let main_row = report
            .table
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap();
        assert!(main_row.contains(&format!("| {all:.2} |")), "{main_row}");
    }
    let summary = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(summary.starts_with(&report.table));
    assert!(summary.contains(text.as_str()));
}

#[test]
fn the_eskf_holds_its_tilt_through_the_flights_sustained_accelerations_and_recovers() {
    let records = demo_records().unwrap();
    let phases = demo_phases(&records);
    let run = run_with_series("eskf", &records);
    let series = run.series.as_ref().unwrap();
    let scores = inclination_by_phase(series, &phases);
    for (phase, score) in phases.iter().zip(&scores) {
        if phase.motion == Motion::Steady {
            continue;
        }
        // The external-acceleration test: the estimate follows the 3 s low-pass only until
        // the residual through the second low-pass (2 s) passes the 0.5 deg floor. For a step
        // of A deg that takes t = sqrt(2 * 3 s * 2 s * 0.5 deg / A), when the first low-pass's
        // residual is A (1 - exp(-t / 3 s)): 2.7 deg for this flight's largest tilt of the
        // specific force (13.8 deg); afterwards the gyro alone carries the tilt (its drift
        // over the whole flight, dead reckoning from the rest bias, is under 2 deg). Without
        // the test the estimate tilts with the specific force (RMSE 9-13 deg in these phases).
        let bound = 2.7 + 2.0;
        assert!(
            score.inclination_rmse_deg < bound,
            "{:?} phase at {:.1}-{:.1} s: inclination RMSE {:.2} deg",
            phase.motion,
            phase.start,
            phase.end,
            score.inclination_rmse_deg
        );
    }
    // Recovery: the last 5 s lie 11 s after the turn; the 3 s low-pass has forgotten all but
    // exp(-11 / 3) = 2.5 % of the turn's specific-force tilt (0.3 deg) and the gravity
    // observation is fused again, so the tilt error carried out of the turn (about 2 deg) is
    // corrected: below 1 deg, where the estimate stayed tilted by 12.5 deg before the test
    // existed and gyro dead reckoning has drifted by 1.8 deg.
    let end = *series.t.last().unwrap();
    let last: Vec<f64> = series
        .t
        .iter()
        .zip(&series.error_deg)
        .filter(|(t, _)| **t > end - 5.0)
        .map(|(_, e)| e.inclination)
        .collect();
    let rmse = (last.iter().map(|e| e * e).sum::<f64>() / last.len() as f64).sqrt();
    assert!(
        rmse < 1.0,
        "inclination RMSE over the last 5 s: {rmse:.2} deg"
    );
}
