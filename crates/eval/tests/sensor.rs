//! Told its sensor, the ESKF fits that sensor's errors ([`Sensor`]): on the simulated
//! AH100B's random motion, over seeds no setting was chosen on, `eskf` set for the AH100B
//! errs less in heading than with the defaults (the BROAD IMU's figures), and its reported
//! heading variance covers its heading error. Also: the figures it takes are the ones the
//! `triaid-sensors` model of the module simulates.

use triaid_eval::filters::any_filter_for;
use triaid_eval::scenario::scenario;
use triaid_eval::{run_filter, Run, RunOptions};
use triaid_filter::{presets, Sensor};
use triaid_sensors::error_model::Bandwidth;
use triaid_sensors::Ah100b;

/// Seeds of the `random` scenario (120 s of smooth random rotation and translation at
/// 100 Hz). The figures of the AH100B were measured on seeds 201-219 while it was built,
/// none of these.
const SEEDS: std::ops::RangeInclusive<u64> = 301..=312;

fn run(sensor: Sensor, seed: u64) -> Run {
    run_with(sensor, None, seed)
}

/// [`run`] with a TOML overlay over the sensor's figures.
fn run_with(sensor: Sensor, overlay: Option<&str>, seed: u64) -> Run {
    let records: Vec<_> = scenario("random", None, seed)
        .unwrap()
        .simulation(seed)
        .unwrap()
        .collect();
    let overlay = overlay.map(|text| (text, std::path::Path::new("overlay.toml")));
    let mut f = any_filter_for("eskf", sensor, overlay).unwrap();
    let run = run_filter(&mut f, &records, RunOptions::default());
    assert_eq!(run.unestimated, 0, "{sensor} seed {seed}");
    run
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn the_ah100b_figures_fit_the_simulated_ah100b() {
    let broad: Vec<Run> = SEEDS.map(|s| run(Sensor::Broad, s)).collect();
    let ah100b: Vec<Run> = SEEDS.map(|s| run(Sensor::Ah100b, s)).collect();
    let heading = |runs: &[Run]| mean(runs.iter().map(|r| r.scores.heading_rmse_deg.unwrap()));
    let total = |runs: &[Run]| mean(runs.iter().map(|r| r.scores.total_rmse_deg));
    let (hb, ha) = (heading(&broad), heading(&ah100b));
    let (tb, ta) = (total(&broad), total(&ah100b));
    eprintln!("heading RMSE {hb:.2} -> {ha:.2} deg, total {tb:.2} -> {ta:.2} deg");
    // With the BROAD IMU's rate error (1e-3) the filter trusts the gyro's heading seven times
    // too much for the L3G4200D's 2/3 % sensitivity spread, and its 0.5 deg/s bias prior lets
    // the gravity updates pull the bias to several deg/s in sustained acceleration.
    assert!(
        ha < hb,
        "heading RMSE {ha:.2} deg, {hb:.2} with the defaults"
    );
    assert!(ta < tb, "total RMSE {ta:.2} deg, {tb:.2} with the defaults");

    // The reported covariance against the errors: the mean over runs of each run's mean of
    // heading error² over the reported heading variance, within [0.5, 2] (issue #10's bound
    // for an honest covariance).
    let consistency = |runs: &[Run]| {
        let c: Vec<_> = runs.iter().map(|r| r.scores.consistency.unwrap()).collect();
        (
            mean(c.iter().map(|c| c.heading.unwrap())),
            mean(c.iter().map(|c| c.inclination)),
        )
    };
    let (ch, ci) = consistency(&ah100b);
    eprintln!("consistency heading {ch:.2}, inclination {ci:.2}");
    assert!((0.5..=2.0).contains(&ch), "heading consistency {ch:.2}");
    // Inclination: not within the bound in general (2.09 on these seeds, 1.2-3.8 over sets of
    // 9-12 seeds from 201 to 324). A sustained horizontal acceleration tilts the low-passed
    // specific force while its norm barely changes (by 1 / cos - 1: 0.4 % for 0.9 m/s²), so
    // the acceleration share the reported covariance measures from the norm misses it. This
    // bound, one and a half times the figure on these seeds, only catches a regression.
    assert!(ci < 3.2, "inclination consistency {ci:.2}");
}

/// The module's gyro lags the motion by its low-pass's group delay (the model's one-pole
/// filter at the specified 40 Hz, 4.0 ms); its accelerometer (37 Hz) alike, so the
/// filter's state lags the body by about that much. Carried forward over the delay, the
/// reported attitude is nearer the truth at the sample's time: the mean total RMSE over the
/// seeds is lower than without it (0.7 % on these seeds: 3.455 against 3.479 deg; the rates
/// of this scenario, about 1 rad/s, turn the body by 0.2 deg in 4 ms).
#[test]
fn the_ah100b_gyro_delay_brings_the_estimate_to_the_sample_time() {
    let total = |overlay: Option<&str>| {
        mean(SEEDS.map(|s| run_with(Sensor::Ah100b, overlay, s).scores.total_rmse_deg))
    };
    let (with, without) = (total(None), total(Some("gyro_delay = 0.0")));
    eprintln!("total RMSE {with:.3} deg with the delay, {without:.3} without");
    assert!(
        with < without,
        "{with:.3} with the delay, {without:.3} without"
    );
}

#[test]
fn the_ah100b_figures_are_those_the_module_model_simulates() {
    let module = Ah100b::default();
    let gyro = module.gyro;
    let bias_std = gyro.turn_on_bias_std.expect("a residual bias");
    let scale_std = gyro.scale_factor_std.expect("a sensitivity spread");
    for i in 0..3 {
        assert!((bias_std[i] - presets::AH100B_GYRO_BIAS_STD).abs() < 1e-12);
        assert!((scale_std[i] - presets::AH100B_GYRO_RATE_ERROR).abs() < 1e-12);
    }
    assert!((1.0 / module.output_rate_hz - presets::AH100B_SAMPLE_PERIOD).abs() < 1e-12);
    let Some(Bandwidth::OnePole { cutoff_hz }) = gyro.bandwidth else {
        panic!(
            "the model's gyro has a one-pole bandwidth: {:?}",
            gyro.bandwidth
        );
    };
    assert_eq!(cutoff_hz, presets::AH100B_GYRO_BANDWIDTH);
    let delay = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    let g = Sensor::Ah100b.gyro();
    assert!((g.delay - delay).abs() < 1e-15);
    assert_eq!(Sensor::Broad.gyro().delay, 0.0);
    assert_eq!(g.bias_std, presets::AH100B_GYRO_BIAS_STD);
    assert_eq!(
        g.rate_noise,
        presets::AH100B_GYRO_RATE_ERROR * presets::AH100B_SAMPLE_PERIOD.sqrt()
    );
}
