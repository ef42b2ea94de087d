//! Magnetometer calibration on a real recording with injected iron errors.

use std::path::Path;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_eval::evaluate::{evaluate_records, load_recording};
use triaid_eval::filters::build_filter;
use triaid_eval::Record;
use triaid_measurement::ImuCalibration;
use triaid_sensors::calibration::{apply_calibration, calibrate, StillOptions};

fn trial_05() -> Vec<Record<f64>> {
    load_recording(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz"),
    )
    .unwrap()
}

fn inject(records: &mut [Record<f64>], soft: &Matrix3<f64>, hard: &Vector3<f64>) {
    for r in records {
        if let Some(m) = r.sample.mag.as_mut() {
            *m = soft * *m + hard;
        }
    }
}

fn total(name: &str, records: &[Record<f64>]) -> f64 {
    let mut f = build_filter(name).unwrap();
    evaluate_records("05", name, f.as_mut(), records).scores.total_rmse_deg
}

#[test]
fn explore() {
    let clean = trial_05();
    let hard = Vector3::new(15.0, -8.0, 22.0);
    let r = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5).to_rotation_matrix().into_inner();
    let aniso = r * Matrix3::from_diagonal(&Vector3::new(1.2, 1.0, 0.9)) * r.transpose();
    let filters = ["eskf", "eskf-gyro-vector"];
    for name in filters {
        eprintln!("{name}: clean {:.3}", total(name, &clean));
        let samples: Vec<_> = clean.iter().map(|r| r.sample).collect();
        let cal = calibrate(&samples, &StillOptions::default()).unwrap();
        let mut c = clean.clone();
        apply_calibration(&mut c, &cal.imu_calibration());
        eprintln!("{name}: clean calibrated {:.3}", total(name, &c));
        let mut c = clean.clone();
        apply_calibration(&mut c, &ImuCalibration { gyro_bias: None, ..cal.imu_calibration() });
        eprintln!("{name}: clean mag-calibrated {:.3}", total(name, &c));
        for (label, soft) in [("diag 1.2", Matrix3::identity() * 1.2), ("aniso", aniso)] {
            let mut inj = clean.clone();
            inject(&mut inj, &soft, &hard);
            eprintln!("{name}: {label} injected {:.3}", total(name, &inj));
            let samples: Vec<_> = inj.iter().map(|r| r.sample).collect();
            let cal = calibrate(&samples, &StillOptions::default()).unwrap();
            eprintln!("  fit h {:.3?} norm {:.3} res {:.4} cons {:.3}", cal.mag.calibration.hard_iron().as_slice(), cal.mag.field_norm, cal.mag.residual, cal.mag.coverage.constraint);
            let mut c = inj.clone();
            apply_calibration(&mut c, &cal.imu_calibration());
            eprintln!("{name}: {label} calibrated {:.3}", total(name, &c));
            let mut c = inj.clone();
            apply_calibration(&mut c, &ImuCalibration { gyro_bias: None, ..cal.imu_calibration() });
            eprintln!("{name}: {label} mag-calibrated {:.3}", total(name, &c));
        }
    }
}
