//! `triaid calibrate` and `--calibration` of `run` and `eval`, end to end: a simulated AH100B
//! with hard and soft iron, a recording turned about one axis only, bad calibration files, and
//! the vendored BROAD trial 05 (BROAD, CC BY 4.0, see tests/data/README.md of the workspace).

mod common;
use common::{ok, p, triaid};

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
use triaid_sensors::{Ah100b, Environment, Simulation};

/// 60 s of the AH100B turning richly (the `random` motion with 1 rad of tilt per axis), with
/// 15/-8/22 µT hard iron and a 1.2/1.0/0.9 soft iron (module frame) if `iron`; the same
/// motion and noise either way.
fn recording(dir: &Path, iron: bool) -> PathBuf {
    let (hard, soft) = if iron {
        let r = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5)
            .to_rotation_matrix()
            .into_inner();
        (
            HARD_IRON,
            r * Matrix3::from_diagonal(&Vector3::new(1.2, 1.0, 0.9)) * r.transpose(),
        )
    } else {
        (Vector3::zeros(), Matrix3::identity())
    };
    let name = if iron { "iron.csv" } else { "clean.csv" };
    simulated(dir, name, hard, soft)
}

/// The hard iron of [`recording`], µT, module frame.
const HARD_IRON: Vector3<f64> = Vector3::new(15.0, -8.0, 22.0);

/// The motion and noise of [`recording`] with the given hard iron (µT) and soft iron, module
/// frame, written to `dir/name`.
fn simulated(dir: &Path, name: &str, hard: Vector3<f64>, soft: Matrix3<f64>) -> PathBuf {
    let mut model = Ah100b::default();
    model.mag.hard_iron = hard;
    model.mag.soft_iron = soft;
    let motion = SmoothRandom::new(&SmoothRandomConfig {
        duration: 60.0,
        angle_std: 1.0,
        seed: 4,
        ..SmoothRandomConfig::default()
    });
    let mut sim = Simulation::<_, f64>::new(motion, Environment::changchun(), model, 4).unwrap();
    let path = dir.join(name);
    sim.write_recording(std::fs::File::create(&path).unwrap())
        .unwrap();
    path
}

fn eskf_total(args: &[&str]) -> f64 {
    let mut a = vec!["eval", "--json", "--filters", "eskf"];
    a.extend_from_slice(args);
    let o = ok(&a);
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    json["results"][0]["total_rmse_deg"].as_f64().unwrap()
}

#[test]
fn calibrate_writes_a_file_that_run_and_eval_apply() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), true);
    let cal = dir.path().join("cal.toml");
    let o = ok(&["calibrate", "--input", p(&rec), "--out", p(&cal)]);
    let text = String::from_utf8(o.stdout).unwrap();
    eprintln!("{text}");
    for expected in [
        "hard iron:",
        "soft iron:",
        "field norm:",
        "residual:",
        "coverage:   good",
        // No still period in this motion: said, and no [gyro] section.
        "gyro bias:  not calibrated",
        // The simulated magnetometer is ahead of the gyro, which lags behind its 40 Hz
        // one-pole (`crates/sensors/tests/calibration.rs`).
        "ms ahead of the gyro",
        "wrote",
    ] {
        assert!(text.contains(expected), "missing {expected:?} in\n{text}");
    }
    let file = std::fs::read_to_string(&cal).unwrap();
    assert!(
        file.contains("\n[mag]\n") && !file.contains("\n[gyro]\n"),
        "{file}"
    );
    let parsed = triaid_sensors::CalibrationFile::from_toml(&file).unwrap();
    let h = parsed.mag.unwrap().hard_iron;
    // The body frame is the module frame turned by pi about x: (15, 8, -22) µT.
    assert!(
        (Vector3::from(h) - Vector3::new(HARD_IRON.x, -HARD_IRON.y, -HARD_IRON.z)).norm() < 0.5,
        "{h:?}"
    );

    // The iron errors ruin the heading (at least three times the error without them, so that
    // the calibration has something to mend: 9.9 deg against 2.8 since the carried-field
    // tracker learns a field present from the start, 27.5 before); the calibration brings
    // the result back to that of the same motion and noise without iron, within 0.2 deg (the
    // issue's tolerance).
    let clean = eskf_total(&[p(&recording(dir.path(), false))]);
    let raw = eskf_total(&[p(&rec)]);
    let fixed = eskf_total(&["--calibration", p(&cal), p(&rec)]);
    eprintln!("eskf total: no iron {clean:.3}, iron {raw:.3}, calibrated {fixed:.3} deg");
    assert!(raw > 3.0 * clean, "{raw} vs {clean}");
    assert!((fixed - clean).abs() < 0.2, "{fixed} vs {clean}");

    // `run` applies it too (same estimates as eval's, so just that it runs and says so).
    let est = dir.path().join("est.csv");
    let o = ok(&[
        "run",
        "--filter",
        "eskf",
        "--input",
        p(&rec),
        "--calibration",
        p(&cal),
        "--out",
        p(&est),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("eskf: read 6001 samples"));
    assert!(std::fs::read_to_string(&est)
        .unwrap()
        .starts_with("t,qw,qx,qy,qz"));
}

/// The ESKF's online hard-iron estimate (`hard_iron = true`) on the recording's motion with
/// hard iron only: the `run` summary lists the values fused into it and prints the estimate,
/// applied, within three of its reported std per axis (plus the print's rounding) of the
/// simulated offset in the body frame (the module frame turned by pi about x).
#[test]
fn run_reports_the_online_hard_iron_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulated(dir.path(), "hard.csv", HARD_IRON, Matrix3::identity());
    let config = dir.path().join("on.toml");
    std::fs::write(&config, "hard_iron = true\n").unwrap();
    let o = ok(&[
        "run",
        "--filter",
        "eskf",
        "--config",
        p(&config),
        "--input",
        p(&rec),
        "--out",
        p(&dir.path().join("est.csv")),
    ]);
    let summary = String::from_utf8(o.stderr).unwrap();
    assert!(
        summary.contains("; fusions: ") && summary.contains("hard-iron "),
        "{summary}"
    );
    let line = summary_estimate(&summary, "eskf: online hard iron [");
    assert!(line.ends_with(", applied"), "{line}");
    assert_body_hard_iron(line, "eskf: online hard iron [");
}

#[test]
fn rotation_about_one_axis_is_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("turn.csv");
    ok(&[
        "simulate",
        "--scenario",
        "constant-rate",
        "--duration",
        "30",
        "--out",
        p(&rec),
    ]);
    let cal = dir.path().join("cal.toml");
    let o = triaid(&["calibrate", "--input", p(&rec), "--out", p(&cal)]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.starts_with("triaid: error: ")
            && err.contains("insufficient coverage")
            && err.contains("Rotate the sensor about all three axes"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!cal.exists());
}

#[test]
fn bad_calibration_files_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("still.csv");
    ok(&[
        "simulate",
        "--scenario",
        "static",
        "--duration",
        "5",
        "--out",
        p(&rec),
    ]);
    let missing = dir.path().join("missing.toml");
    let singular = dir.path().join("singular.toml");
    std::fs::write(
        &singular,
        "[mag]\nhard_iron = [0.0, 0.0, 0.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], \
         [0.0, 0.0, 0.0]]\n",
    )
    .unwrap();
    let typo = dir.path().join("typo.toml");
    std::fs::write(&typo, "[gyro]\nbias = [0.0, 0.0, 0.0]\nbais = 1\n").unwrap();
    for file in [&missing, &singular, &typo] {
        for args in [
            vec!["run", "--filter", "eskf", "--input", p(&rec)],
            vec!["eval", "--filters", "eskf", p(&rec)],
        ] {
            let mut a = args.clone();
            a.extend_from_slice(&["--calibration", p(file)]);
            let o = triaid(&a);
            assert_eq!(o.status.code(), Some(1), "{a:?}");
            let err = String::from_utf8(o.stderr).unwrap();
            assert!(
                err.starts_with(&format!("triaid: error: {}", p(file))),
                "{err}"
            );
            assert_eq!(err.lines().count(), 1, "{err}");
        }
    }
}

#[test]
fn calibrate_on_the_vendored_broad_trial_finds_its_still_period() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("cal.toml");
    let o = ok(&["calibrate", "--input", p(&trial), "--out", p(&cal)]);
    let text = String::from_utf8(o.stdout).unwrap();
    eprintln!("{text}");
    // The trial starts at rest for 35 s.
    assert!(text.contains("still period 0.00-35.2"), "{text}");
    let file = triaid_sensors::CalibrationFile::from_toml(&std::fs::read_to_string(&cal).unwrap())
        .unwrap();
    assert!(file.gyro.is_some());
    // Calibrated from itself, `eskf` stays within 0.2 deg of the uncalibrated trial's score.
    let raw = eskf_total(&[p(&trial)]);
    let fixed = eskf_total(&["--calibration", p(&cal), p(&trial)]);
    eprintln!("eskf total: {raw:.3} -> {fixed:.3} deg");
    assert!((fixed - raw).abs() < 0.2);
}

/// The default `eskf` on the recording's motion with hard iron only and no calibration: the
/// iron rides with the sensor from the first value on, so the carried-field tracker learns it
/// as the sensor turns (the values then disagree with a field that turns with the world) and
/// subtracts it; the `run` summary prints it within
/// three of its reported std per axis (plus the print's rounding) of the simulated offset in
/// the body frame (the module frame turned by pi about x).
#[test]
fn run_reports_the_carried_field_a_hard_iron_offset_becomes() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulated(dir.path(), "hard.csv", HARD_IRON, Matrix3::identity());
    let o = ok(&[
        "run",
        "--filter",
        "eskf",
        "--input",
        p(&rec),
        "--out",
        p(&dir.path().join("est.csv")),
    ]);
    let summary = String::from_utf8(o.stderr).unwrap();
    let line = summary_estimate(&summary, "eskf: carried field [");
    assert!(line.contains("), subtracted, opened "), "{line}");
    assert_body_hard_iron(line, "eskf: carried field [");
}

/// The line of a `run` summary that starts with `prefix` (printed, for the test's log).
fn summary_estimate<'a>(summary: &'a str, prefix: &str) -> &'a str {
    let line = summary
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("{summary}"));
    eprintln!("{line}");
    line
}

/// The summary line's estimate, the `[x, y, z]` right after `prefix`, lies within three of its
/// `std [..]` per axis (plus the print's rounding) of [`HARD_IRON`] in the body frame (the
/// module frame turned by pi about x).
fn assert_body_hard_iron(line: &str, prefix: &str) {
    let numbers = |after: &str| -> Vec<f64> {
        let rest = &line[line.find(after).unwrap() + after.len()..];
        rest[..rest.find(']').unwrap()]
            .split(", ")
            .map(|x| x.parse().unwrap())
            .collect()
    };
    let (est, std) = (numbers(prefix), numbers("std ["));
    let body = Vector3::new(HARD_IRON.x, -HARD_IRON.y, -HARD_IRON.z);
    for k in 0..3 {
        assert!(
            (est[k] - body[k]).abs() <= 3.0 * std[k] + 0.01,
            "axis {k}: {line}"
        );
    }
}
