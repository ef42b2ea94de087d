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
use triaid_sensors::{Ah100b, SmoothRandom, SmoothRandomConfig};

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
    // for an honest covariance). The inclination's is not, with the scenario's sustained
    // acceleration undeclared: see `the_reported_tilt_covers_what_the_filter_is_told`.
    let (ch, _) = consistency(&ah100b);
    eprintln!("consistency heading {ch:.2}");
    assert!((0.5..=2.0).contains(&ch), "heading consistency {ch:.2}");
}

/// The mean over runs of each run's consistency (mean of error² over the reported
/// variance), heading and inclination.
fn consistency(runs: &[Run]) -> (f64, f64) {
    let c: Vec<_> = runs.iter().map(|r| r.scores.consistency.unwrap()).collect();
    (
        mean(c.iter().map(|c| c.heading.unwrap())),
        mean(c.iter().map(|c| c.inclination)),
    )
}

/// `eskf` set for the AH100B on the `random` scenario with `motion` for its trajectory, and
/// `overlay` over the sensor's figures.
fn run_motion(motion: SmoothRandomConfig, overlay: Option<&str>, seed: u64) -> Run {
    let mut s = scenario("random", None, seed).unwrap();
    s.trajectory = Box::new(SmoothRandom::new(&SmoothRandomConfig { seed, ..motion }));
    let records: Vec<_> = s.simulation(seed).unwrap().collect();
    let overlay = overlay.map(|text| (text, std::path::Path::new("overlay.toml")));
    let mut f = any_filter_for("eskf", Sensor::Ah100b, overlay).unwrap();
    run_filter(&mut f, &records, RunOptions::default())
}

/// The reported tilt variance covers what the filter can see and what it is told, on the
/// `random` scenario (the mean over runs of error² over the reported variance within
/// [0.5, 2]):
/// - rotation alone (the scenario without its translation): the gyro's scale and the
///   accelerometer's timing in the low-pass (the timing's share follows the motion: a
///   steady rotation about a horizontal axis builds it up, a rotation back and forth does
///   not), measured 1.04; the heading, which the tilt drags, no more confident than
///   that bound allows (measured 0.48: cautious);
/// - with the translation, once the filter is told the scenario's acceleration spectrum
///   (`gravity.sustained_acceleration`: its own standard deviation and bandwidth, 1 m/s² per
///   axis up to 1 Hz, of which a 3 s low-pass keeps 8 %). Its tones reach down to a few mHz:
///   a vehicle's sustained acceleration, which tilts the low-passed specific force while
///   barely changing its norm, so that the norm's share alone reports a fraction of it (the
///   mean ratio is several times higher undeclared).
#[test]
fn the_reported_tilt_covers_what_the_filter_is_told() {
    let motion = SmoothRandomConfig {
        duration: 120.0,
        ..SmoothRandomConfig::default()
    };
    let still = SmoothRandomConfig {
        accel_std: 0.0,
        ..motion
    };
    let rotation: Vec<Run> = SEEDS.map(|s| run_motion(still, None, s)).collect();
    let (ch, ci) = consistency(&rotation);
    eprintln!("rotation only: consistency heading {ch:.2}, inclination {ci:.2}");
    assert!((0.5..=2.0).contains(&ci), "inclination consistency {ci:.2}");
    // The heading is reported a little cautiously there (0.48 on these seeds, 0.52 on
    // 313-324), never too confidently.
    assert!(ch <= 2.0, "heading consistency {ch:.2}");

    // Twice the seeds: a run's few low tones make its sustained acceleration vary
    // several-fold from seed to seed, and the declared spectrum is their mean.
    let seeds = *SEEDS.start()..=SEEDS.end() + 12;
    let declared = format!(
        "[gravity]\nsustained_acceleration = {{ std = {}, bandwidth_hz = {} }}\n",
        motion.accel_std, motion.bandwidth_hz
    );
    let told: Vec<Run> = seeds
        .clone()
        .map(|s| run_motion(motion, Some(&declared), s))
        .collect();
    let untold: Vec<Run> = seeds.map(|s| run_motion(motion, None, s)).collect();
    let (th, ti) = consistency(&told);
    let (_, ui) = consistency(&untold);
    eprintln!("declared: consistency heading {th:.2}, inclination {ti:.2}; undeclared {ui:.2}");
    assert!((0.5..=2.0).contains(&th), "heading consistency {th:.2}");
    assert!((0.5..=2.0).contains(&ti), "inclination consistency {ti:.2}");
    assert!(
        ui > 2.0 * ti,
        "inclination consistency {ui:.2} undeclared, {ti:.2} declared"
    );
    // The estimate is the same: the declaration only reports.
    for (a, b) in told.iter().zip(&untold) {
        assert_eq!(a.scores.total_rmse_deg, b.scores.total_rmse_deg);
    }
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
