//! The common face of every filter.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

use crate::{CarriedFieldEstimate, FilterError, HardIronEstimate, StepStatus};

/// The common face of every attitude filter.
///
/// Time steps come from the samples' timestamps (s), so varying `dt` works. A sample that is
/// rejected (`Err`) leaves the filter state unchanged; a sample that is accepted but whose
/// observations were not fused (disturbance, innovation test) returns `Ok` and says so in its
/// [`StepStatus`].
pub trait AttitudeFilter<T: Real> {
    /// Feeds one sample: propagates to its time with whatever increments the filter uses, then
    /// corrects with the observations it uses. Returns the status of this step.
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError>;

    /// Current orientation estimate, body to nav (ENU); `None` until initialised.
    fn nav_from_body(&self) -> Option<UnitQuaternion<T>>;

    /// Covariance of the body-frame attitude error, rad², where the filter has one.
    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        None
    }

    /// Gyro bias estimate, rad/s, body frame, where the filter has one.
    fn gyro_bias(&self) -> Option<Vector3<T>> {
        None
    }

    /// The magnetometer's hard-iron offset as estimated online (magnetometer units, body
    /// frame), where the filter estimates one: the ESKF with
    /// [`EskfConfig::hard_iron`](crate::EskfConfig::hard_iron) on, once a value has entered
    /// it.
    fn hard_iron(&self) -> Option<HardIronEstimate<T>> {
        None
    }

    /// The field riding with the sensor as tracked (magnetometer units, body frame), where
    /// the filter tracks one: the ESKF with
    /// [`EskfConfig::carried_field`](crate::EskfConfig::carried_field) on (every
    /// gyro-propagated variant), once a value has entered it.
    fn carried_field(&self) -> Option<CarriedFieldEstimate<T>> {
        None
    }

    /// How many times the gyro drift test found the gyro drifting about the vertical beyond
    /// the bias covariance (and the bias was learnt again), where the filter has the test:
    /// the ESKF with [`GyroFaultConfig::drift`](crate::eskf::GyroFaultConfig::drift) on (its
    /// gyro-propagated variants with a magnetometer).
    fn gyro_drift_detections(&self) -> Option<u32> {
        None
    }

    /// The accelerometer low-pass's time constant in use, s, where the filter has one: the
    /// ESKF's gravity observation (the configured one, or what it follows with
    /// [`GravityConfig::adapt_tau`](crate::GravityConfig::adapt_tau)).
    fn lowpass_tau(&self) -> Option<f64> {
        None
    }

    /// Status of the last step (the same record `update` returned).
    fn status(&self) -> &StepStatus<T>;

    /// Whether the filter uses the magnetometer (and so estimates absolute heading). A
    /// filter that decides when it starts (the ESKF with
    /// [`MagnetometerUse::Auto`](crate::MagnetometerUse::Auto)) answers true until it has
    /// started without one. A filter that answers false is scored on inclination only, and
    /// `triaid-eval` feeds it the samples without their magnetometer values.
    fn uses_magnetometer(&self) -> bool;

    /// Forgets all state; the next sample initialises the filter again.
    fn reset(&mut self);
}
