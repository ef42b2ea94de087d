//! A gyro frozen for 2 s on the simulated AH100B flight (seed 2018): in steady flight (30,
//! 50 s) and in the coordinated turn (71-104 s; windows at 90 and 100 s), the ESKF stays
//! within 1.5 times its healthy error (the goal of issue 11). In the turn the specific force
//! stays along the body's vertical, 13 deg from the true up: the TRIAD frames would carry that
//! tilt's change over the window, while the rate held at the freeze's start errs by the slow
//! rate change only; measured so against the gyro before the freeze, the held rate
//! propagates (`GyroFaultConfig::hold_rate`).
//!
//! Not covered, because nothing the module measures can bridge it: a freeze at the turn's
//! entry (70 s, `freeze:140:2`, 6.4 times the healthy error). The bank is rolled in during
//! the window; the held rate has none of the roll rate, and the frames none of the bank (the
//! specific force turns with the body).

use triaid_eval::faults::GyroFault;
use triaid_eval::scenario::scenario;
use triaid_eval::{run_filter, RunOptions};
use triaid_filter::{presets, Eskf, Fusion};

fn run(fault: Option<&str>, hold_rate: bool) -> triaid_eval::Run {
    let seed = 2018;
    let mut records: Vec<_> = scenario("flight", None, seed)
        .unwrap()
        .simulation(seed)
        .unwrap()
        .collect();
    if let Some(f) = fault {
        let fault: GyroFault = f.parse().unwrap();
        assert!(fault.apply(&mut records) > 0, "{f}: nothing changed");
    }
    let mut config = presets::eskf::<f64>();
    config.gyro_fault.as_mut().unwrap().hold_rate = hold_rate;
    let mut f = Eskf::new(config).unwrap();
    let run = run_filter(&mut f, &records, RunOptions::default());
    assert_eq!(run.unestimated, 0);
    run
}

fn total_rmse(fault: Option<&str>, hold_rate: bool) -> f64 {
    run(fault, hold_rate).scores.total_rmse_deg
}

/// The clean flight: no sample is flagged (frozen, clipped or missing) in 12 000, and the
/// freeze at 100 s is flagged on its 2 s but for the five samples detection takes.
#[test]
fn nothing_is_flagged_on_the_clean_flight() {
    let flagged = |r: &triaid_eval::Run| -> u64 {
        r.tally
            .rejected
            .iter()
            .filter(|(kind, _, _)| *kind == Fusion::Gyro)
            .map(|(_, _, n)| n)
            .sum()
    };
    let clean = run(None, true);
    assert_eq!(flagged(&clean), 0, "{:?}", clean.tally.rejected);
    // 200 held samples at 100 Hz; the first repeats the one before, and the run of five
    // repeats is complete at the fourth held sample.
    let frozen = run(Some("freeze:200:2"), true);
    let n = flagged(&frozen);
    assert!((195..=197).contains(&n), "{n} samples flagged");
}

#[test]
fn a_two_second_freeze_costs_little_in_level_flight_climb_and_turn() {
    let healthy = total_rmse(None, true);
    // Windows at 30 and 90 s; at 50 s; at 90 s; at 100 s.
    for fault in [
        "freeze:60:2",
        "freeze:100:2",
        "freeze:180:2",
        "freeze:200:2",
    ] {
        let frozen = total_rmse(Some(fault), true);
        assert!(
            frozen < 1.5 * healthy,
            "{fault}: {frozen:.2} deg vs healthy {healthy:.2}"
        );
    }
    // In the turn the frames alone carry the acceleration's tilt change.
    let frames = total_rmse(Some("freeze:200:2"), false);
    assert!(
        frames > 1.5 * healthy,
        "freeze:200:2 bridged by the frames: {frames:.2} deg vs healthy {healthy:.2}"
    );
}
