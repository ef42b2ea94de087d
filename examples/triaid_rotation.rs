//! TRIAID on a built-in rotation: angular increments from consecutive accelerometer and
//! magnetometer frames, printed against the true body-frame increments and against the gyro.
//!
//! Run: `cargo run --release --example triaid_rotation`
//!
//! The rotation is the paper's Fig. 3 ramp (the increment grows by 0.01 deg per sample, here
//! about a fixed oblique body axis), noise-free, at 100 Hz, in Changchun's field
//! (inclination 61.8 deg, declination -10.0 deg). It shows that the exact extraction recovers
//! the increment to rounding error while the paper's small-angle extraction (eqs. 9-10)
//! errs by an amount that grows with the square of the increment.

use nalgebra::{UnitQuaternion, Vector3};
use triaid::measurement::{
    so3, GyroConfig, GyroIncrements, ImuSample, IncrementSource, References, Triaid, TriaidConfig,
    TriaidExtraction,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dt = 0.01;
    let refs =
        References::<f64>::from_inclination_declination(61.8f64.to_radians(), -10f64.to_radians());
    let axis = Vector3::new(1.0, 2.0, -1.5).normalize();
    let mut q = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7);
    let mut exact = Triaid::new(TriaidConfig::default())?;
    let mut paper = Triaid::new(TriaidConfig {
        extraction: TriaidExtraction::PaperSmallAngle,
        ..TriaidConfig::default()
    })?;
    let mut gyro = GyroIncrements::new(GyroConfig::default())?;

    println!(
        "{:>6} {:>10} {:>14} {:>14} {:>14}",
        "sample", "true deg", "exact err deg", "paper err deg", "gyro err deg"
    );
    let mut omega = Vector3::zeros();
    for k in 0..=500usize {
        let truth = axis * (0.01 * k as f64).to_radians();
        if k > 0 {
            q *= so3::exp(&truth);
            omega = truth / dt;
        }
        let sample = ImuSample::new(
            k as f64 * dt,
            omega,
            q.inverse() * refs.up.into_inner() * 9.81,
            Some(q.inverse() * refs.field.into_inner() * 54.7),
        );
        let (e, p, g) = (
            exact.push(&sample)?,
            paper.push(&sample)?,
            gyro.push(&sample)?,
        );
        if let (Some(e), Some(p), Some(g)) = (e, p, g) {
            if k % 50 == 0 {
                println!(
                    "{k:>6} {:>10.3} {:>14.3e} {:>14.3e} {:>14.3e}",
                    truth.norm().to_degrees(),
                    (e.dtheta - truth).norm().to_degrees(),
                    (p.dtheta - truth).norm().to_degrees(),
                    (g.dtheta - truth).norm().to_degrees(),
                );
            }
        }
    }
    Ok(())
}
