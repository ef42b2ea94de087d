//! Samples and absolute attitude observations.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::{MeasurementError, Real, SampleField};

/// One IMU sample, in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ImuSample<T: Real> {
    /// Timestamp, s (`f64` whatever `T` is, so that long runs keep their resolution).
    pub t: f64,
    /// Angular rate, rad/s, body frame; `None` when the gyroscope delivered no value at this
    /// sample (a dropped reading: a filter that needs the rate refuses the sample with
    /// [`MeasurementError::MissingGyro`], the ESKF's gyro monitor bridges it).
    pub gyro: Option<Vector3<T>>,
    /// Specific force, m/s², body frame (points up at rest).
    pub accel: Vector3<T>,
    /// Magnetic field, body frame, µT or the sensor's unitless scale; `Some` only when the
    /// magnetometer delivered a fresh value at this sample (a held or interpolated value
    /// should be passed as `None`).
    pub mag: Option<Vector3<T>>,
}

fn check_finite<T: Real>(
    v: &Vector3<T>,
    field: SampleField,
    t: f64,
) -> Result<(), MeasurementError> {
    if crate::all_finite(v.iter()) {
        Ok(())
    } else {
        Err(MeasurementError::NonFinite { field, t })
    }
}

/// The largest gyro rate a sample may carry, rad/s, on any axis: 1e4 rad/s (573 000 deg/s),
/// more than a hundred times the widest full-scale range of attitude gyros (2000-4000 deg/s,
/// 35-70 rad/s). A larger finite value is a corrupt one (a misread frame, a unit error);
/// propagated, it would turn the attitude by an arbitrary angle and grow the rate-proportional
/// noise beyond what the covariance can carry (`f32` overflows from about 1e19 rad/s).
pub const MAX_GYRO_RATE: f64 = 1e4;

/// Checks that the gyro rate `w` is finite and within [`MAX_GYRO_RATE`] on every axis.
fn check_rate<T: Real>(w: &Vector3<T>, t: f64) -> Result<(), MeasurementError> {
    check_finite(w, SampleField::Gyro, t)?;
    let limit = T::lit(MAX_GYRO_RATE);
    if w.iter().all(|x| x.abs() <= limit) {
        Ok(())
    } else {
        Err(MeasurementError::OutOfRange {
            field: SampleField::Gyro,
            t,
            reason: "a rate above 1e4 rad/s (MAX_GYRO_RATE)",
        })
    }
}

/// Checks that `v` is finite and has a usable (normal, non-zero) length; returns the length.
pub(crate) fn check_direction<T: Real>(
    v: &Vector3<T>,
    field: SampleField,
    t: f64,
) -> Result<T, MeasurementError> {
    check_finite(v, field, t)?;
    let n = v.norm();
    if !n.is_finite() {
        return Err(MeasurementError::OutOfRange {
            field,
            t,
            reason: "its length overflows",
        });
    }
    // Below sqrt(f32::MIN_POSITIVE) ~ 1.1e-19 the squared norm underflows in f32 and the
    // direction is unreliable; no physical reading is that small in either type.
    if !(n > T::lit(1.1e-19)) {
        return Err(MeasurementError::ZeroVector { field, t });
    }
    Ok(n)
}

impl<T: Real> ImuSample<T> {
    /// A sample with a gyro value (rad/s), an accelerometer value (m/s²) and an optional
    /// fresh magnetometer value.
    pub fn new(t: f64, gyro: Vector3<T>, accel: Vector3<T>, mag: Option<Vector3<T>>) -> Self {
        Self {
            t,
            gyro: Some(gyro),
            accel,
            mag,
        }
    }

    /// A sample whose gyroscope delivered no value (`gyro` is `None`).
    pub fn without_gyro(t: f64, accel: Vector3<T>, mag: Option<Vector3<T>>) -> Self {
        Self {
            t,
            gyro: None,
            accel,
            mag,
        }
    }

    /// Checks the timestamp and that a finite gyro value within [`MAX_GYRO_RATE`] is present;
    /// returns it (rad/s). A missing value is [`MeasurementError::MissingGyro`].
    pub fn check_gyro(&self) -> Result<Vector3<T>, MeasurementError> {
        self.check_time()?;
        let w = self
            .gyro
            .ok_or(MeasurementError::MissingGyro { t: self.t })?;
        check_rate(&w, self.t)?;
        Ok(w)
    }

    /// Checks that the timestamp is finite.
    pub fn check_time(&self) -> Result<(), MeasurementError> {
        if self.t.is_finite() {
            Ok(())
        } else {
            Err(MeasurementError::NonFinite {
                field: SampleField::Time,
                t: self.t,
            })
        }
    }

    /// Checks that the accelerometer is finite and non-zero; returns its norm (m/s²).
    pub fn check_accel(&self) -> Result<T, MeasurementError> {
        check_direction(&self.accel, SampleField::Accel, self.t)
    }

    /// Checks that a fresh magnetometer value is present, finite and non-zero; returns it and
    /// its norm.
    pub fn check_mag(&self) -> Result<(Vector3<T>, T), MeasurementError> {
        let m = self
            .mag
            .ok_or(MeasurementError::MissingMagnetometer { t: self.t })?;
        let n = check_direction(&m, SampleField::Mag, self.t)?;
        Ok((m, n))
    }

    /// Checks every field that is present (time, accel, and gyro and mag if `Some`): a missing
    /// gyro or magnetometer is not an error here (see [`Self::check_gyro`]).
    pub fn check_all(&self) -> Result<(), MeasurementError> {
        self.check_time()?;
        if let Some(w) = &self.gyro {
            check_rate(w, self.t)?;
        }
        self.check_accel()?;
        if self.mag.is_some() {
            self.check_mag()?;
        }
        Ok(())
    }
}

/// An absolute attitude from one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeObservation<T: Real> {
    /// Sample time, s.
    pub t: f64,
    /// Observed orientation, body to navigation frame.
    pub nav_from_body: UnitQuaternion<T>,
    /// Covariance of the body-frame error `delta` (`q_true = q_obs * Exp(delta)`), rad².
    pub covariance: Matrix3<T>,
}

/// Anything that turns one sample into an absolute attitude observation with its covariance
/// (TRIAD, the tilt compass).
pub trait AttitudeObserver<T: Real> {
    /// Observes the attitude from `sample`.
    fn observe(&self, sample: &ImuSample<T>) -> Result<AttitudeObservation<T>, MeasurementError>;
}
