//! Peer filters from other crates behind [`AttitudeFilter`]: VQF (`vqf-rs`, 9D, and 6D:
//! `vqf-6d`, never given the magnetometer; the `peer-vqf` feature), and Madgwick and Mahony
//! from the `ahrs` crate (`ahrs_peer.rs`; the `peers` feature, which includes `peer-vqf`),
//! each with its crate's default parameters. `ahrs` turns on nalgebra's `libm-force`, so a
//! build with it computes every filter's transcendental functions (ours too) with the
//! `libm` crate instead of the platform's: for timing ours against VQF, `peer-vqf` alone.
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

use nalgebra::{UnitQuaternion, Vector3};
use triaid_filter::{AttitudeFilter, FilterError, StepStatus};
use triaid_measurement::{ImuSample, MeasurementError};

use crate::evaluate::DynFilter;

#[cfg(feature = "peers")]
mod ahrs_peer;
#[cfg(feature = "peers")]
pub use ahrs_peer::{enu_from_body_of, AhrsKind, AhrsPeer};

/// Builds the peer `name` (without its `peer-` prefix): `vqf`, `vqf-6d`, `madgwick` or
/// `mahony`.
pub fn build(name: &str) -> Option<DynFilter> {
    match name {
        "vqf" => Some(Box::new(PeerVqf::new())),
        "vqf-6d" => Some(Box::new(PeerVqf::six_d())),
        #[cfg(feature = "peers")]
        "madgwick" => Some(Box::new(AhrsPeer::new(AhrsKind::Madgwick))),
        #[cfg(feature = "peers")]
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
