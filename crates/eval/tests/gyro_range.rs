//! A gyro set to a small range on a fast manoeuvre: the simulated AH100B flight with an aileron
//! roll (peak 360 deg/s) at the L3G4200D's 250 dps setting, bridged by the TRIAD frames.

use triaid_eval::scenario::scenario;
use triaid_eval::{run_filter, RunOptions};
use triaid_filter::{presets, Eskf};
use triaid_sensors::GyroFullScale;

fn flight(fs: GyroFullScale) -> Vec<triaid_eval::Record<f64>> {
    let seed = 2018;
    scenario("flight-roll", None, seed)
        .unwrap()
        .with_gyro_full_scale(fs)
        .simulation(seed)
        .unwrap()
        .collect()
}

fn total_rmse(fs: GyroFullScale, clip_frames: bool) -> f64 {
    let records = flight(fs);
    let mut config = presets::eskf::<f64>();
    config.gyro_fault.as_mut().unwrap().clip_frames = clip_frames;
    let mut f = Eskf::new(config).unwrap();
    let run = run_filter(&mut f, &records, RunOptions::default());
    assert_eq!(run.unestimated, 0);
    run.scores.total_rmse_deg
}

#[test]
fn frames_bridge_a_gyro_clipped_during_a_roll() {
    let healthy = total_rmse(GyroFullScale::Dps2000, true);
    let clipped = total_rmse(GyroFullScale::Dps250, true);
    let unbridged = total_rmse(GyroFullScale::Dps250, false);
    eprintln!("healthy {healthy:.2} deg, clipped: frames {clipped:.2}, without {unbridged:.2}");
    // The roll spends about 0.8 s beyond 250 deg/s and loses some 60 deg about the forward
    // axis to clipping; the frames (TRIAD error about 0.3 deg per frame in this clean field,
    // telescoped over the bridge so that only its two ends count; the specific force within
    // 1.1 % of gravity throughout, inside `clip_frames_tolerance`) take it back as it is
    // lost. The goal of the issue: within 1.5 times the healthy flight's error. Without the
    // frames the slopes' estimate takes the loss back only when the clipping ends, and
    // only the part the learnt range lets it see (the first clipped samples, before five
    // repeats teach the range, count as unclipped: their slope is zero).
    let default = {
        let records = flight(GyroFullScale::Dps250);
        let mut f = Eskf::new(presets::eskf::<f64>()).unwrap();
        run_filter(&mut f, &records, RunOptions::default())
            .scores
            .total_rmse_deg
    };
    assert_eq!(
        default, clipped,
        "the frames take a clipping over by default"
    );
    assert!(
        clipped < 1.5 * healthy,
        "clipped {clipped:.2} deg vs healthy {healthy:.2}"
    );
    assert!(
        unbridged > 2.0 * healthy,
        "without the frames {unbridged:.2} deg vs healthy {healthy:.2}"
    );
    // The 2000 dps gyro never clips on this flight: the frames change nothing there.
    let healthy_default = total_rmse(GyroFullScale::Dps2000, false);
    assert_eq!(healthy, healthy_default);
}
