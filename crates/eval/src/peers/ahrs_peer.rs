//! Madgwick and Mahony from the `ahrs` crate behind [`AttitudeFilter`] (the `peers`
//! feature); frames and timing as the parent module says.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use triaid_filter::{AttitudeFilter, FilterError, StepStatus};
use triaid_measurement::{ImuSample, MeasurementError};

use super::{check, status};

/// Which `ahrs` filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AhrsKind {
    /// `ahrs::Madgwick::default()` (beta 0.1).
    Madgwick,
    /// `ahrs::Mahony::default()` (kp 0.5, ki 0).
    Mahony,
}

enum AhrsInner {
    Madgwick(ahrs::Madgwick<f64>),
    Mahony(ahrs::Mahony<f64>),
}

/// Madgwick or Mahony from the `ahrs` crate, default gains.
pub struct AhrsPeer {
    kind: AhrsKind,
    inner: Option<AhrsInner>,
    last_t: f64,
    status: StepStatus<f64>,
}

/// `enu_from_nwu`: +90° about z (north = ENU y, west = ENU -x).
fn enu_from_nwu() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
}

/// `enu_from_body` from one accelerometer (up) and magnetometer (north and down) sample.
pub fn enu_from_body_of(accel: &Vector3<f64>, mag: &Vector3<f64>) -> Option<UnitQuaternion<f64>> {
    let up = accel.try_normalize(0.0)?;
    let east = mag.cross(&up).try_normalize(1e-9)?;
    let north = up.cross(&east);
    // Columns: the navigation axes in body coordinates, so this is body_from_nav.
    let body_from_nav = Matrix3::from_columns(&[east, north, up]);
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(body_from_nav.transpose()),
    ))
}

impl AhrsPeer {
    /// The filter, not yet initialised.
    pub fn new(kind: AhrsKind) -> Self {
        Self {
            kind,
            inner: None,
            last_t: f64::NAN,
            status: StepStatus::default(),
        }
    }
}

impl AttitudeFilter<f64> for AhrsPeer {
    fn update(&mut self, s: &ImuSample<f64>) -> Result<&StepStatus<f64>, FilterError> {
        use ahrs::Ahrs;
        check(s, self.last_t)?;
        let gyro = s.gyro.unwrap_or_default();
        let dt = s.t - self.last_t;
        match self.inner.as_mut() {
            None => {
                let Some(mag) = s.mag else {
                    return Err(FilterError::NotInitialised("needs a magnetometer value"));
                };
                let q =
                    enu_from_body_of(&s.accel, &mag).ok_or(MeasurementError::NearlyParallel {
                        t: s.t,
                        angle_deg: 0.0,
                        min_angle_deg: 0.0,
                    })?;
                let nwu = enu_from_nwu().inverse() * q;
                // The period is set per sample below; this one is a placeholder.
                self.inner = Some(match self.kind {
                    AhrsKind::Madgwick => {
                        let d = ahrs::Madgwick::default();
                        AhrsInner::Madgwick(ahrs::Madgwick::new_with_quat(
                            d.sample_period(),
                            d.beta(),
                            nwu,
                        ))
                    }
                    AhrsKind::Mahony => {
                        let d = ahrs::Mahony::default();
                        AhrsInner::Mahony(ahrs::Mahony::new_with_quat(
                            d.sample_period(),
                            d.kp(),
                            d.ki(),
                            nwu,
                        ))
                    }
                });
            }
            Some(inner) => {
                // Errors of the `ahrs` filters are zero-norm vectors, already excluded above.
                let _ = match inner {
                    AhrsInner::Madgwick(f) => {
                        *f.sample_period_mut() = dt;
                        match s.mag {
                            Some(m) => f.update(&gyro, &s.accel, &m).map(|_| ()),
                            None => f.update_imu(&gyro, &s.accel).map(|_| ()),
                        }
                    }
                    AhrsInner::Mahony(f) => {
                        *f.sample_period_mut() = dt;
                        match s.mag {
                            Some(m) => f.update(&gyro, &s.accel, &m).map(|_| ()),
                            None => f.update_imu(&gyro, &s.accel).map(|_| ()),
                        }
                    }
                };
            }
        }
        self.last_t = s.t;
        self.status = status(s.t, true);
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<f64>> {
        let q = match self.inner.as_ref()? {
            AhrsInner::Madgwick(f) => f.quat(),
            AhrsInner::Mahony(f) => f.quat(),
        };
        Some(enu_from_nwu() * q)
    }

    fn status(&self) -> &StepStatus<f64> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        *self = Self::new(self.kind);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_attitude_from_accel_and_mag() {
        let truth = UnitQuaternion::from_euler_angles(0.3, -0.4, 1.2);
        let up = truth.inverse() * Vector3::new(0.0, 0.0, 9.81);
        let field = truth.inverse() * Vector3::new(0.0, 20.0, -45.0);
        let q = enu_from_body_of(&up, &field).unwrap();
        assert!(q.angle_to(&truth) < 1e-9);
    }
}
