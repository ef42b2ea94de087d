//! Magnetometer calibration on a real recording with injected iron errors: the vendored BROAD
//! trial 05 (undisturbed, slow rotation with breaks; BROAD, CC BY 4.0, see
//! tests/data/README.md of the workspace).
//!
//! The injection follows the simulator's model, `raw = D m + h`, on every fresh magnetometer
//! value, with the hard iron `h = (15, -8, 22)` µT and two soft irons `D`: the issue's
//! uniform 1.2, and a symmetric 1.2 / 1.0 / 0.9 on tilted axes. The calibration is fitted on
//! the injected file itself (hard and soft iron, and the gyro bias of its still period) and
//! applied before the filter.

use std::path::Path;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_eval::evaluate::{evaluate_records, load_recording};
use triaid_eval::filters::build_filter;
use triaid_eval::Record;
use triaid_sensors::calibration::{apply_calibration, calibrate, CoverageVerdict, StillOptions};

fn trial_05() -> Vec<Record<f64>> {
    load_recording(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz"),
    )
    .unwrap()
}

fn inject(records: &[Record<f64>], soft: &Matrix3<f64>, hard: &Vector3<f64>) -> Vec<Record<f64>> {
    let mut out = records.to_vec();
    for r in &mut out {
        if let Some(m) = r.sample.mag.as_mut() {
            *m = soft * *m + hard;
        }
    }
    out
}

fn total(name: &str, records: &[Record<f64>]) -> f64 {
    let mut f = build_filter(name).unwrap();
    evaluate_records("05", name, f.as_mut(), records)
        .scores
        .total_rmse_deg
}

fn calibrated(records: &[Record<f64>]) -> Vec<Record<f64>> {
    let samples: Vec<_> = records.iter().map(|r| r.sample).collect();
    let c = calibrate(&samples, &StillOptions::default()).unwrap();
    assert_eq!(c.mag.coverage.verdict, CoverageVerdict::Good);
    assert!(c.still.is_some(), "trial 05 starts with 35 s at rest");
    eprintln!(
        "  fit: hard iron {:.3?} µT, norm {:.3} µT, residual {:.2} %, constraint {:.3}, \
         gyro bias {:.5?} rad/s",
        c.mag.calibration.hard_iron().as_slice(),
        c.mag.field_norm,
        c.mag.residual * 100.0,
        c.mag.coverage.constraint,
        c.still.map(|s| s.gyro_mean).unwrap_or_default().as_slice()
    );
    let mut out = records.to_vec();
    apply_calibration(&mut out, &c.imu_calibration());
    out
}

/// Within 0.2 deg of the clean file's total RMSE once calibrated from the injected file.
const TOLERANCE_DEG: f64 = 0.2;

#[test]
fn injected_iron_is_calibrated_away_on_broad() {
    let clean = trial_05();
    let hard = Vector3::new(15.0, -8.0, 22.0);
    let r = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5)
        .to_rotation_matrix()
        .into_inner();
    let tilted = r * Matrix3::from_diagonal(&Vector3::new(1.2, 1.0, 0.9)) * r.transpose();
    let mut filters = vec!["eskf", "eskf-gyro-vector"];
    if cfg!(feature = "peers") {
        filters.push("peer-vqf");
    }
    let reference: Vec<f64> = filters.iter().map(|f| total(f, &clean)).collect();
    eprintln!("clean file, calibrated from itself:");
    let self_calibrated = calibrated(&clean);
    for (f, clean_total) in filters.iter().zip(&reference) {
        eprintln!(
            "  {f}: clean {clean_total:.3} deg, calibrated {:.3} deg",
            total(f, &self_calibrated)
        );
    }
    for (label, soft) in [
        ("uniform 1.2", Matrix3::identity() * 1.2),
        ("tilted 1.2/1.0/0.9", tilted),
    ] {
        let injected = inject(&clean, &soft, &hard);
        eprintln!("injected {label}:");
        let fixed = calibrated(&injected);
        for (f, clean_total) in filters.iter().zip(&reference) {
            let before = total(f, &injected);
            let after = total(f, &fixed);
            eprintln!(
                "  {f}: clean {clean_total:.3}, injected {before:.3}, calibrated {after:.3} deg"
            );
            // The iron errors break the heading (tens of degrees)...
            assert!(before > 10.0, "{f}: {before}");
            // ...and the calibration brings it back.
            assert!(
                (after - clean_total).abs() <= TOLERANCE_DEG,
                "{f}: calibrated {after} vs clean {clean_total}"
            );
        }
    }
}

/// `MagCalibration` with the `serde` feature (which this crate turns on): row-major arrays,
/// validated when read.
#[test]
fn mag_calibration_serde_is_row_major_and_validated() {
    use triaid_measurement::MagCalibration;
    let soft = Matrix3::new(1.1, 0.02, 0.0, 0.03, 0.9, 0.0, 0.0, 0.0, 1.0);
    let c = MagCalibration::new(Vector3::new(1.0, 2.0, 3.0), soft).unwrap();
    let text = toml::to_string(&c).unwrap();
    assert!(
        text.contains("soft_iron = [[1.1, 0.02, 0.0], [0.03, 0.9, 0.0], [0.0, 0.0, 1.0]]"),
        "{text}"
    );
    assert_eq!(toml::from_str::<MagCalibration<f64>>(&text).unwrap(), c);
    let f32_back: MagCalibration<f32> = toml::from_str(&text).unwrap();
    assert_eq!(f32_back.soft_iron()[(1, 0)], 0.03f32);
    for bad in [
        "hard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]",
        "hard_iron = [nan, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        "hard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[20.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        "hard_iron = [1.0, 2.0, 3.0]\nsoft_iron = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nextra = 1",
    ] {
        assert!(toml::from_str::<MagCalibration<f64>>(bad).is_err(), "{bad}");
    }
}
