//! `simulate --gyro-range`: the gyro's full-scale setting on the simulated AH100B.

mod common;

use common::{ok, p, triaid};
use triaid_sensors::recording::read_recording;

#[test]
fn a_small_gyro_range_clips_the_roll_and_a_bad_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let peak = |range: &str| {
        let out = dir.path().join(format!("roll-{range}.csv"));
        ok(&[
            "simulate",
            "--scenario",
            "flight-roll",
            "--duration",
            "112",
            "--gyro-range",
            range,
            "--out",
            p(&out),
        ]);
        read_recording::<f64>(&out)
            .unwrap()
            .iter()
            .map(|r| r.sample.gyro.unwrap().x.abs().to_degrees())
            .fold(0.0, f64::max)
    };
    // The roll peaks at 360 deg/s about body x (the module's x as well).
    assert!((peak("250") - 250.0).abs() < 1e-6);
    let p500 = peak("500");
    assert!(p500 > 340.0 && p500 < 380.0, "{p500}");
    let bad = triaid(&[
        "simulate",
        "--scenario",
        "flight",
        "--gyro-range",
        "1000",
        "--out",
        p(&dir.path().join("x.csv")),
    ]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("250, 500 or 2000"), "{err}");
}
