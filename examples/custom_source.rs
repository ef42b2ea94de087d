//! Writing a custom increment source and driving the ESKF with it: anything that implements
//! `IncrementSource` propagates the ESKF (`Eskf::with_source`), and through it `AnyFilter`.
//!
//! This source corrects the gyro's scale-factor and misalignment errors with a calibration
//! (here the simulated sensor's own sensitivity matrix, as a turntable calibration would
//! measure it). Each increment says what it is, so the filter needs nothing else: white
//! noise (no shared endpoints, unlike TRIAID's) that still carries the gyro's bias (the
//! filter estimates and subtracts it). A source whose increments do not match the
//! configured propagation is refused with a clear error.
//!
//! Run: `cargo run --release --example custom_source`

use nalgebra::{Matrix3, Vector3};
use triaid::filter::{AnyFilter, AttitudeFilter, Eskf, EskfConfig, FilterError, Variant};
use triaid::measurement::{
    AngularIncrement, GyroConfig, GyroIncrements, ImuSample, IncrementSource, MeasurementError,
    Triaid, TriaidConfig,
};
use triaid::sensors::simulation::Simulation;
use triaid::sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
use triaid::sensors::{Ah100b, Environment, Record};

/// Gyro increments corrected by a calibration: the gyro measures `S omega + b` (`S` its
/// sensitivity matrix), so `C = S⁻¹` gives `omega + C b`, a constant bias again.
#[derive(Debug, Clone)]
struct CalibratedGyro {
    inner: GyroIncrements<f64>,
    correction: Matrix3<f64>,
}

impl CalibratedGyro {
    fn new(
        config: GyroConfig<f64>,
        sensitivity: &Matrix3<f64>,
    ) -> Result<Self, Box<dyn std::error::Error>> {
        Ok(Self {
            inner: GyroIncrements::new(config)?,
            correction: sensitivity.try_inverse().ok_or("singular sensitivity")?,
        })
    }
}

impl IncrementSource<f64> for CalibratedGyro {
    fn push(
        &mut self,
        sample: &ImuSample<f64>,
    ) -> Result<Option<AngularIncrement<f64>>, MeasurementError> {
        let Some(inc) = self.inner.push(sample)? else {
            return Ok(None);
        };
        let c = &self.correction;
        Ok(Some(AngularIncrement {
            dtheta: c * inc.dtheta,
            covariance: c * inc.covariance * c.transpose(),
            // What the increment is: white noise, and the gyro's (corrected) bias in it.
            endpoints: None,
            carries_gyro_bias: true,
            ..inc
        }))
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// RMS attitude error of `filter` over `records`, deg.
fn rms_error(filter: &mut impl AttitudeFilter<f64>, records: &[Record<f64>]) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for r in records {
        let _ = filter.update(&r.sample);
        if let (Some(q), Some(t)) = (filter.nav_from_body(), r.truth) {
            sum += q.angle_to(&t).to_degrees().powi(2);
            n += 1;
        }
    }
    (sum / f64::from(n.max(1))).sqrt()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // An AH100B whose gyro is not calibrated: 3, -2 and 4 % scale errors.
    let mut model = Ah100b::default();
    model.gyro.scale_factor = Vector3::new(0.03, -0.02, 0.04);
    model.gyro.scale_factor_std = None;
    let motion = SmoothRandom::new(&SmoothRandomConfig {
        duration: 60.0,
        accel_std: 0.2,
        ..SmoothRandomConfig::default()
    });
    let sim = Simulation::new(motion, Environment::changchun(), model, 7)?;
    let sensitivity = *sim.gyro_sensor().sensitivity();
    let records: Vec<Record<f64>> = sim.collect();

    // The classic AHRS, once with its own gyro source and once with the calibrated one.
    let config: EskfConfig<f64> = Variant::EskfGyroVector
        .eskf_config()
        .ok_or("an ESKF variant")?;
    let mut plain = AnyFilter::<f64>::from_name("eskf-gyro-vector")?;
    let mut calibrated = AnyFilter::Eskf(Eskf::with_source(
        config,
        CalibratedGyro::new(config.gyro, &sensitivity)?,
    )?);
    println!(
        "eskf-gyro-vector over 60 s: RMS error {:.2} deg with the raw gyro, {:.2} deg with the \
         calibrated source",
        rms_error(&mut plain, &records),
        rms_error(&mut calibrated, &records),
    );

    // TRIAID increments share their frames with their neighbours: a filter configured for
    // white (gyro) increments refuses them instead of treating them as white.
    let mut mismatched = Eskf::with_source(config, Triaid::new(TriaidConfig::default())?)?;
    mismatched.update(&records[0].sample)?;
    // The first increment comes with the next fresh magnetometer value.
    let refused = records[1..]
        .iter()
        .find_map(|r| mismatched.update(&r.sample).err());
    match refused {
        Some(e @ FilterError::IncompatibleIncrement { .. }) => println!("refused: {e}"),
        other => println!("unexpected: {other:?}"),
    }
    Ok(())
}
