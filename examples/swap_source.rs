//! Swapping the gyro source for TRIAID: the same dead-reckoning loop, written once over any
//! `IncrementSource`, runs with gyro increments and with TRIAID increments (rotations between
//! consecutive TRIAD frames of accelerometer and magnetometer). Then the same swap inside the
//! ESKF: the `eskf-triaid` variant propagates with TRIAID instead of the gyro.
//!
//! Run: `cargo run --release --example swap_source`

use nalgebra::UnitQuaternion;
use triaid::filter::{AnyFilter, AttitudeFilter};
use triaid::measurement::{so3, GyroConfig, GyroIncrements, IncrementSource, Triaid, TriaidConfig};
use triaid::sensors::simulation::Simulation;
use triaid::sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
use triaid::sensors::{Ah100b, Environment, Record};

/// Integrates the increments of `source` from the true initial attitude; returns the final
/// attitude error against the truth, deg.
fn dead_reckon<S: IncrementSource<f64>>(mut source: S, records: &[Record<f64>]) -> f64 {
    let mut q: UnitQuaternion<f64> = records[0].truth.expect("simulated truth");
    for r in records {
        if let Ok(Some(inc)) = source.push(&r.sample) {
            q *= so3::exp(&inc.dtheta);
        }
    }
    let truth = records
        .last()
        .and_then(|r| r.truth)
        .expect("simulated truth");
    q.angle_to(&truth).to_degrees()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let motion = SmoothRandom::new(&SmoothRandomConfig {
        duration: 60.0,
        accel_std: 0.2,
        ..SmoothRandomConfig::default()
    });
    let records: Vec<Record<f64>> =
        Simulation::new(motion, Environment::changchun(), Ah100b::default(), 5)?.collect();

    let gyro = dead_reckon(GyroIncrements::new(GyroConfig::default())?, &records);
    let triaid = dead_reckon(Triaid::new(TriaidConfig::default())?, &records);
    println!("after 60 s: integrated gyro is {gyro:.2} deg off, integrated TRIAID {triaid:.2} deg");

    for name in ["eskf-gyro-vector", "eskf-triaid"] {
        let mut f = AnyFilter::<f64>::from_name(name)?;
        let mut sum = 0.0;
        for r in &records {
            let _ = f.update(&r.sample);
            if let (Some(q), Some(t)) = (f.nav_from_body(), r.truth) {
                sum += q.angle_to(&t).to_degrees().powi(2);
            }
        }
        println!(
            "{name:>17}: RMS error {:.2} deg",
            (sum / records.len() as f64).sqrt()
        );
    }
    Ok(())
}
