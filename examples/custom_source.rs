//! Writing a custom increment source: anything that implements `IncrementSource` can feed
//! code written for the gyro or TRIAID. This one groups the gyro's increments in blocks of
//! `n` samples (as a sensor that delivers coning-compensated delta angles at a lower rate
//! would), composing the rotations exactly and summing their covariances.
//!
//! Run: `cargo run --release --example custom_source`

use nalgebra::{Matrix3, UnitQuaternion};
use triaid::measurement::{
    so3, AngularIncrement, GyroConfig, GyroIncrements, ImuSample, IncrementSource, MeasurementError,
};
use triaid::sensors::simulation::Simulation;
use triaid::sensors::trajectory::ConstantRate;
use triaid::sensors::{Ah100b, Environment};

/// Gyro increments composed over blocks of `n` samples.
struct BlockGyro {
    inner: GyroIncrements<f64>,
    n: usize,
    count: usize,
    rotation: UnitQuaternion<f64>,
    dt: f64,
    covariance: Matrix3<f64>,
}

impl BlockGyro {
    fn new(n: usize) -> Result<Self, MeasurementError> {
        Ok(Self {
            inner: GyroIncrements::new(GyroConfig::default())?,
            n: n.max(1),
            count: 0,
            rotation: UnitQuaternion::identity(),
            dt: 0.0,
            covariance: Matrix3::zeros(),
        })
    }
}

impl IncrementSource<f64> for BlockGyro {
    fn push(
        &mut self,
        sample: &ImuSample<f64>,
    ) -> Result<Option<AngularIncrement<f64>>, MeasurementError> {
        let Some(inc) = self.inner.push(sample)? else {
            return Ok(None);
        };
        // Errors are expressed in the frame at the end of each interval: carry the sum
        // forward into the newest frame before adding the new one.
        let r = inc.rotation().to_rotation_matrix();
        self.covariance = r.transpose() * self.covariance * r.matrix() + inc.covariance;
        self.rotation *= inc.rotation();
        self.dt += inc.dt;
        self.count += 1;
        if self.count < self.n {
            return Ok(None);
        }
        let out = AngularIncrement {
            t: inc.t,
            dt: self.dt,
            dtheta: so3::log(&self.rotation),
            covariance: self.covariance,
            endpoints: None,
        };
        self.count = 0;
        self.rotation = UnitQuaternion::identity();
        self.dt = 0.0;
        self.covariance = Matrix3::zeros();
        Ok(Some(out))
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.count = 0;
        self.rotation = UnitQuaternion::identity();
        self.dt = 0.0;
        self.covariance = Matrix3::zeros();
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let motion = ConstantRate {
        initial: UnitQuaternion::identity(),
        rate: nalgebra::Vector3::new(0.3, -0.2, 0.5),
        duration: 10.0,
    };
    let sim = Simulation::<_, f64>::new(motion, Environment::changchun(), Ah100b::default(), 3)?;
    let mut source = BlockGyro::new(10)?;
    let mut emitted = 0;
    for r in sim {
        if let Some(inc) = source.push(&r.sample)? {
            emitted += 1;
            if emitted <= 3 {
                println!(
                    "t = {:.2} s, dt = {:.3} s, rate = {:.3?} rad/s, 1-sigma = {:.2e} rad",
                    inc.t,
                    inc.dt,
                    inc.dtheta / inc.dt,
                    inc.covariance.trace().sqrt()
                );
            }
        }
    }
    println!("{emitted} increments at 10 Hz from 100 Hz samples (true rate [0.3, -0.2, 0.5])");
    Ok(())
}
