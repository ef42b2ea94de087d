//! A simulated AH100B moving along a trajectory in an environment.
//!
//! Each output sample `n` (at `t_n = n / output_rate_hz`, s):
//! 1. the truth is evaluated at `sub_steps` equally spaced instants over `(t_{n-1}, t_n]`
//!    (only one, at `t_n`, when neither gyro nor accelerometer has a bandwidth model);
//! 2. angular rate and specific force (from the environment's gravity, the trajectory's
//!    acceleration and any vibration) are rotated into the *module* frame
//!    (`module_from_body = body_from_module⁻¹`), where the error models act;
//! 3. the magnetometer samples at its own rate: when a magnetometer instant `m / odr` falls in
//!    `(t_{n-1}, t_n]`, a fresh value is measured from the field at that instant; otherwise the
//!    module holds its last value;
//! 4. the measured values are rotated back to the body frame.
//!
//! The result is a [`Record`]: gyro rad/s, accel m/s², mag µT (`Some` only when fresh), truth
//! `nav_from_body`, `moving` = the truth rate or acceleration is non-zero, and the
//! [`Ah100bFrame`] the module would send at that instant (module frame, module units; the
//! magnetometer in module units = µT × `mag_units_per_ut`, held values repeated; the Euler
//! angles from the truth, since the module's own filter is not modelled).

use std::io::Write;
use std::marker::PhantomData;

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

use crate::environment::Environment;
use crate::error_model::{Magnetometer, ParamsError, TriadSensor};
use crate::params::Ah100b;
use crate::protocol::Ah100bFrame;
use crate::recording::{convert_record, Layout, Record, RecordingError, RecordingWriter};
use crate::trajectory::Trajectory;

/// Random stream numbers of the three sensors (with the seed, they fix every draw).
const GYRO_STREAM: u64 = 1;
const ACCEL_STREAM: u64 = 2;
const MAG_STREAM: u64 = 3;

/// A simulated AH100B: an iterator of `Record<T>` (see the module doc).
pub struct Simulation<Tr, T: Real = f64> {
    trajectory: Tr,
    environment: Environment,
    model: Ah100b,
    gyro: TriadSensor,
    accel: TriadSensor,
    mag: Magnetometer,
    sub_steps: usize,
    n: u64,
    count: Option<u64>,
    last_mag_index: Option<u64>,
    /// Last magnetometer output, module frame, µT.
    held_mag: Vector3<f64>,
    last_frame: Option<Ah100bFrame>,
    _t: PhantomData<T>,
}

impl<Tr: Trajectory, T: Real> Simulation<Tr, T> {
    /// A simulation of `model` along `trajectory` in `environment`, seeded by `seed`, with 8
    /// sub-steps per output sample (800 Hz inside at 100 Hz out, well above the 37-40 Hz
    /// filters). The number of samples is `floor(duration * rate) + 1` (from t = 0 to the
    /// duration), unbounded for an infinite duration.
    pub fn new(
        trajectory: Tr,
        environment: Environment,
        model: Ah100b,
        seed: u64,
    ) -> Result<Self, ParamsError> {
        model.validate()?;
        let d = trajectory.duration();
        let count = match d {
            d if d.is_nan() || d < 0.0 => {
                return Err(ParamsError::Invalid {
                    field: "trajectory duration",
                    reason: "must be non-negative",
                })
            }
            d if d.is_infinite() => None,
            d => {
                let n = (d * model.output_rate_hz + 1e-9).floor();
                // Beyond 2^53 samples the count is no longer exact in f64 (and the cast would
                // saturate): refuse rather than silently truncate.
                if n >= 9_007_199_254_740_992.0 {
                    return Err(ParamsError::Invalid {
                        field: "trajectory duration",
                        reason: "gives more than 2^53 samples",
                    });
                }
                Some(n as u64 + 1)
            }
        };
        Ok(Self {
            gyro: TriadSensor::new(model.gyro, seed, GYRO_STREAM)?,
            accel: TriadSensor::new(model.accel, seed, ACCEL_STREAM)?,
            mag: Magnetometer::new(model.mag, seed, MAG_STREAM)?,
            trajectory,
            environment,
            model,
            sub_steps: 8,
            n: 0,
            count,
            last_mag_index: None,
            held_mag: Vector3::zeros(),
            last_frame: None,
            _t: PhantomData,
        })
    }

    /// Sets the number of sub-steps per output sample (at least 1).
    pub fn with_sub_steps(mut self, sub_steps: usize) -> Self {
        self.sub_steps = sub_steps.max(1);
        self
    }

    /// Limits the number of samples.
    pub fn take_samples(mut self, n: u64) -> Self {
        self.count = Some(self.count.map_or(n, |c| c.min(n)));
        self
    }

    /// The module parameters.
    pub fn model(&self) -> &Ah100b {
        &self.model
    }

    /// The environment.
    pub fn environment(&self) -> &Environment {
        &self.environment
    }

    /// The gyro's error state (turn-on draws, current bias).
    pub fn gyro_sensor(&self) -> &TriadSensor {
        &self.gyro
    }

    /// The accelerometer's error state.
    pub fn accel_sensor(&self) -> &TriadSensor {
        &self.accel
    }

    /// The frame the module sent with the last record.
    pub fn last_frame(&self) -> Option<&Ah100bFrame> {
        self.last_frame.as_ref()
    }

    /// The next record and the module's frame for it.
    pub fn step(&mut self) -> Option<(Record<f64>, Ah100bFrame)> {
        if self.count.is_some_and(|c| self.n >= c) {
            return None;
        }
        let dt = self.model.period();
        let t = self.n as f64 * dt;
        let mounting = self.model.body_from_module;
        let needs_sub = self.model.gyro.bandwidth.is_some() || self.model.accel.bandwidth.is_some();
        let k = if needs_sub { self.sub_steps } else { 1 };
        let mut w = Vec::with_capacity(k);
        let mut f = Vec::with_capacity(k);
        let mut truth = self.trajectory.state(t);
        for j in 0..k {
            let ts = t - (k - 1 - j) as f64 * dt / k as f64;
            let s = if j + 1 == k {
                truth
            } else {
                self.trajectory.state(ts)
            };
            let sf = self
                .environment
                .specific_force_body(ts, &s.nav_from_body, &s.linear_accel);
            w.push(mounting.inverse_transform_vector(&s.angular_rate));
            f.push(mounting.inverse_transform_vector(&sf));
            if j + 1 == k {
                truth = s;
            }
        }
        let gyro = mounting.transform_vector(&self.gyro.sample(&w, dt));
        let accel = mounting.transform_vector(&self.accel.sample(&f, dt));
        // Magnetometer at its own rate.
        let (fresh, mag_t, mag_dt) = match self.model.mag.output_rate_hz {
            None => (true, t, dt),
            Some(odr) => {
                let m = (t * odr + 1e-9).floor().max(0.0) as u64;
                let fresh = self.last_mag_index.is_none_or(|l| m > l);
                if fresh {
                    self.last_mag_index = Some(m);
                }
                (fresh, m as f64 / odr, 1.0 / odr)
            }
        };
        if fresh {
            let q = if mag_t == t {
                truth.nav_from_body
            } else {
                self.trajectory.state(mag_t).nav_from_body
            };
            let b = self.environment.field_body(mag_t, &q);
            self.held_mag = self
                .mag
                .sample(&mounting.inverse_transform_vector(&b), mag_dt);
        }
        let mag_body = mounting.transform_vector(&self.held_mag);
        let moving = truth.angular_rate.norm() > 0.0 || truth.linear_accel.norm() > 0.0;
        let record = Record {
            sample: ImuSample {
                t,
                gyro: Some(gyro),
                accel,
                mag: fresh.then_some(mag_body),
            },
            truth: Some(truth.nav_from_body),
            moving: Some(moving),
            line: 0,
        };
        let frame = Ah100bFrame::from_body(
            &gyro,
            &accel,
            &(mag_body * self.model.mag_units_per_ut),
            &truth.nav_from_body,
            &mounting,
        );
        self.last_frame = Some(frame);
        self.n += 1;
        Some((record, frame))
    }

    /// Writes all remaining records as a recording (all columns, like the BROAD files).
    pub fn write_recording<W: Write>(&mut self, out: W) -> Result<W, RecordingError> {
        let mut w = RecordingWriter::new(
            out,
            Layout {
                truth: true,
                moving: true,
            },
        )?;
        while let Some((r, _)) = self.step() {
            w.write(&r)?;
        }
        w.finish()
    }

    /// Writes all remaining frames as the module's byte stream.
    pub fn write_stream<W: Write>(&mut self, mut out: W) -> std::io::Result<W> {
        while let Some((_, f)) = self.step() {
            out.write_all(&f.encode())?;
        }
        Ok(out)
    }
}

impl<Tr: Trajectory, T: Real> Iterator for Simulation<Tr, T> {
    type Item = Record<T>;
    fn next(&mut self) -> Option<Record<T>> {
        self.step().map(|(r, _)| convert_record(&r))
    }
}

/// The orientation at which a static simulated module is level with heading `yaw` (rad,
/// counter-clockwise from east about ENU z) — a convenience for tests and examples.
pub fn level(yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
}

#[cfg(test)]
mod duration_tests {
    use super::*;
    use crate::trajectory::Static;

    #[test]
    fn absurd_durations_are_errors_not_wrapped_counts() {
        let env = Environment::changchun();
        let at = |d: f64| {
            let traj = Static {
                nav_from_body: UnitQuaternion::identity(),
                duration: d,
            };
            Simulation::<_, f64>::new(traj, env.clone(), Ah100b::default(), 1).map(|s| s.count)
        };
        assert_eq!(at(1.0).unwrap(), Some(101));
        assert_eq!(at(f64::INFINITY).unwrap(), None);
        assert!(at(1e308).is_err());
        assert!(at(-1.0).is_err());
        assert!(at(f64::NAN).is_err());
    }
}
