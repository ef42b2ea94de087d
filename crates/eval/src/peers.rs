//! Peer filters from other crates behind [`AttitudeFilter`] (the `peers` feature):
//! VQF (`vqf-rs`, 9D, and 6D: `vqf-6d`, never given the magnetometer), and Madgwick and Mahony from the `ahrs` crate, each with its crate's
//! default parameters.
//!
//! Frames: VQF's earth frame is ENU already, and its 9D quaternion rotates sensor coordinates
//! into earth coordinates, so it is `nav_from_body` as it is. The `ahrs` filters use an
//! x-north, y-west, z-up earth frame (their magnetic reference is `[b_h, 0, b_z]`), so their
//! quaternion is `nwu_from_body`; `enu_from_nwu` is a +90° rotation about z.
//!
//! Timing: VQF takes one fixed sample period, taken from the first two samples; the `ahrs`
//! filters are given each sample's own period. VQF expects the magnetometer at that period,
//! so a held value is passed between fresh ones (as the sensor delivers it); the `ahrs`
//! filters do their 6D update between fresh values. The `ahrs` filters start from the
//! attitude of the first sample with a magnetometer value (accelerometer up,
//! magnetometer north), as the BROAD authors start their filters.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use triaid_filter::{AttitudeFilter, FilterError, StepStatus};
use triaid_measurement::{ImuSample, MeasurementError};

use crate::evaluate::DynFilter;

/// Builds the peer `name` (without its `peer-` prefix): `vqf`, `vqf-6d`, `madgwick` or
/// `mahony`.
pub fn build(name: &str) -> Option<DynFilter> {
    match name {
        "vqf" => Some(Box::new(PeerVqf::new())),
        "vqf-6d" => Some(Box::new(PeerVqf::six_d())),
        "madgwick" => Some(Box::new(AhrsPeer::new(AhrsKind::Madgwick))),
        "mahony" => Some(Box::new(AhrsPeer::new(AhrsKind::Mahony))),
        _ => None,
    }
}

fn status(t: f64, initialised: bool) -> StepStatus<f64> {
    StepStatus {
        t,
        initialised,
        ..StepStatus::default()
    }
}

/// Checks the sample and that its time follows `last_t` (NaN before the first sample). The
/// peers need a gyro value at every sample (none of them can bridge a missing one): a sample
/// without one is refused ([`MeasurementError::MissingGyro`]), the peer unchanged.
fn check(s: &ImuSample<f64>, last_t: f64) -> Result<(), FilterError> {
    s.check_gyro()?;
    s.check_all()?;
    if last_t.is_finite() && !(s.t > last_t) {
        return Err(MeasurementError::NonIncreasingTime {
            t: s.t,
            previous: last_t,
        }
        .into());
    }
    Ok(())
}

/// VQF (Laidig and Seel 2023) from `vqf-rs`, default parameters: 9D output, or 6D (no
/// magnetometer, scored on inclination).
pub struct PeerVqf {
    six_d: bool,
    vqf: Option<vqf_rs::VQF>,
    first: Option<ImuSample<f64>>,
    last_t: f64,
    last_mag: Option<[f64; 3]>,
    status: StepStatus<f64>,
}

impl PeerVqf {
    /// A VQF (9D) that will be created on the second sample (it needs the sample period).
    pub fn new() -> Self {
        Self {
            six_d: false,
            vqf: None,
            first: None,
            last_t: f64::NAN,
            last_mag: None,
            status: StepStatus::default(),
        }
    }

    /// As [`Self::new`], 6D: the magnetometer is never passed to VQF, the output is its 6D
    /// quaternion.
    pub fn six_d() -> Self {
        Self {
            six_d: true,
            ..Self::new()
        }
    }

    fn feed(&mut self, s: &ImuSample<f64>) {
        if let (Some(m), false) = (s.mag, self.six_d) {
            self.last_mag = Some([m.x, m.y, m.z]);
        }
        // `check` saw the gyro value.
        let g = s.gyro.unwrap_or_default();
        if let Some(v) = self.vqf.as_mut() {
            v.update(
                [g.x, g.y, g.z],
                [s.accel.x, s.accel.y, s.accel.z],
                self.last_mag,
            );
        }
    }
}

impl Default for PeerVqf {
    fn default() -> Self {
        Self::new()
    }
}

impl AttitudeFilter<f64> for PeerVqf {
    fn update(&mut self, s: &ImuSample<f64>) -> Result<&StepStatus<f64>, FilterError> {
        check(s, self.last_t)?;
        match (self.vqf.is_some(), self.first) {
            (true, _) => self.feed(s),
            (false, None) => self.first = Some(*s),
            (false, Some(first)) => {
                self.vqf = Some(vqf_rs::VQF::new(s.t - first.t, None, None, None));
                self.feed(&first);
                self.feed(s);
            }
        }
        self.last_t = s.t;
        self.status = status(s.t, self.vqf.is_some());
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<f64>> {
        let v = self.vqf.as_ref()?;
        let q = if self.six_d { v.quat_6d() } else { v.quat_9d() };
        Some(UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q.0, q.1, q.2, q.3,
        )))
    }

    fn gyro_bias(&self) -> Option<Vector3<f64>> {
        let (b, _) = self.vqf.as_ref()?.bias_estimate();
        Some(Vector3::new(b[0], b[1], b[2]))
    }

    fn status(&self) -> &StepStatus<f64> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        !self.six_d
    }

    fn reset(&mut self) {
        *self = if self.six_d {
            Self::six_d()
        } else {
            Self::new()
        };
    }
}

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
