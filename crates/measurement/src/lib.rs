//! # triaid-measurement
//!
//! Measurements for attitude estimation: IMU samples, angular increments, the TRIAD
//! attitude with its error covariance, the tilt compass, and the two interchangeable
//! increment sources: the gyroscope ([`GyroIncrements`]) and TRIAID ([`Triaid`], Zhu et al.
//! 2018), which derives angular increments from consecutive accelerometer/magnetometer frames.
//!
//! ## Conventions (all public items follow them)
//! - **Units:** SI. Time in s (always `f64`, so long runs keep millisecond precision even when
//!   the filter computes in `f32`), angles in rad, rates in rad/s, specific force in m/s².
//!   The magnetometer may be in µT or unitless: TRIAD uses only its direction.
//! - **Navigation frame:** ENU (x east, y magnetic north unless a declination is given, z up).
//! - **Body frame:** the IMU's own axes as delivered by the source.
//! - **Accelerometer:** specific force; at rest it points up (+9.81 m/s² along nav z).
//! - **Orientation:** Hamilton unit quaternion `nav_from_body`, `v_nav = q * v_body`.
//! - **Angular increment** over `(t_{k-1}, t_k]`: the body-frame rotation vector `dtheta` with
//!   `q_k = q_{k-1} * Exp(dtheta)`.
//! - **Attitude error:** local, body frame: `q_true = q_est * Exp(delta)`; every covariance in
//!   this crate is the covariance of such a body-frame error vector, in rad².
//!
//! - **Calibration:** [`MagCalibration`] (hard and soft iron, `soft_iron * (raw - hard_iron)`,
//!   body frame, magnetometer units) and [`ImuCalibration`] (with a gyro bias) turn raw samples
//!   into calibrated ones before any filter sees them.
//!
//! The crate is `no_std` (enable `libm` without `std`), allocation-free, and generic over
//! `f32` and `f64` through the [`Real`] alias trait.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
// `!(x > y)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![warn(missing_docs)]

pub mod acceleration;
mod calibration;
mod compass;
mod error;
pub mod frames;
mod increment;
mod noise;
mod real;
mod sample;
pub mod so3;
#[cfg(feature = "serde")]
pub mod switch;
mod triad;

pub use acceleration::{
    earth_acceleration, earth_acceleration_covariance, linear_acceleration,
    linear_acceleration_covariance, STANDARD_GRAVITY,
};
pub use calibration::{ImuCalibration, MagCalibration};
pub use compass::{tilt_angles, TiltCompass};
pub use error::{MeasurementError, SampleField};
pub use frames::{AxisMap, AxisMapError, EulerZyx};
pub use increment::{
    AngularIncrement, EndpointNoise, GyroConfig, GyroIncrements, GyroIntegration, IncrementSource,
    Triaid, TriaidConfig, TriaidExtraction,
};
pub use noise::VectorNoise;
pub use real::{all_finite, Real};
pub use sample::{AttitudeObservation, AttitudeObserver, ImuSample, MAX_GYRO_RATE};
pub use triad::{
    triad_covariance, Anchor, FrameCovariance, ObservationFrame, References, Triad, TriadConfig,
    TriadSolution,
};

/// Re-export of the linear-algebra crate whose types appear in this crate's API.
pub use nalgebra;
