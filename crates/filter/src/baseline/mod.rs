//! The baseline filters the ESKF is compared against, one file each: gyro dead reckoning
//! ([`gyro`]), TRIAD per sample ([`triad`]), integrated TRIAID ([`triaid`]), Madgwick
//! ([`madgwick`]) and Mahony ([`mahony`]). This file holds what they share: the
//! initialisation ([`InitConfig`]), the status helpers and the magnetic reference direction
//! of Madgwick and Mahony.

mod gyro;
mod madgwick;
mod mahony;
mod triad;
mod triaid;

pub use gyro::{GyroFilter, GyroFilterConfig};
pub use madgwick::{Madgwick, MadgwickConfig};
pub use mahony::{Mahony, MahonyConfig};
pub use triad::{TriadFilter, TriadFilterConfig};
pub use triaid::{TriaidFilter, TriaidFilterConfig};

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{tilt_angles, ImuSample, Real, TriadConfig};

use crate::common::initial_triad;
use crate::{FilterError, FusionOutcome, StepStatus};

fn fused_zero<T: Real>() -> FusionOutcome<T> {
    FusionOutcome::Fused {
        innovation: Vector3::zeros(),
        innovation_variance: Vector3::zeros(),
        test_ratio: T::zero(),
    }
}

fn fresh_status<T: Real>(t: f64) -> StepStatus<T> {
    StepStatus {
        t,
        initialised: true,
        ..StepStatus::default()
    }
}

/// Initialisation shared by the baselines: TRIAD from the first sample with a fresh
/// magnetometer value, or the accelerometer tilt with zero yaw without a magnetometer.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct InitConfig<T> {
    /// TRIAD settings (anchor, minimum angle, noise models). Default [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Magnetic declination, rad, positive east (0: `+y` is magnetic north). Default 0.
    pub declination: T,
    /// Whether the magnetometer is used (for the initial heading). Default true.
    pub use_magnetometer: bool,
}

impl<T: Real> Default for InitConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            declination: T::zero(),
            use_magnetometer: true,
        }
    }
}

impl<T: Real> InitConfig<T> {
    fn validate(&self) -> Result<(), FilterError> {
        self.triad.validate()?;
        if !self.declination.is_finite() {
            return Err(crate::common::invalid("declination", "must be finite"));
        }
        Ok(())
    }

    fn initial(&self, sample: &ImuSample<T>) -> Result<UnitQuaternion<T>, FilterError> {
        if self.use_magnetometer {
            Ok(initial_triad(sample, &self.triad, self.declination)?.nav_from_body)
        } else {
            Ok(tilt_angles(&sample.accel).to_rotation())
        }
    }
}

/// The magnetic reference direction (unit, nav frame) that Madgwick and Mahony use: the
/// measured field rotated into the nav frame, with its horizontal part turned onto north:
/// `(0, |h_xy|, h_z)` (ENU). Written from the definition, so without the original C code's
/// factor-2 error.
#[inline]
fn mag_reference<T: Real>(q: &UnitQuaternion<T>, m_unit: &Vector3<T>) -> Vector3<T> {
    let h = q.transform_vector(m_unit);
    Vector3::new(T::zero(), (h.x * h.x + h.y * h.y).sqrt(), h.z)
}
