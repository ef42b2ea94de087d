//! # triaid
//!
//! Attitude and heading estimation from gyroscope, accelerometer and magnetometer samples,
//! built around TRIAID: angular increments measured by the rotation between consecutive
//! TRIAD frames of the accelerometer and magnetometer (Zhu et al. 2018).
//!
//! This facade re-exports the workspace crates:
//! - [`measurement`]: samples, increments, TRIAD and its covariance, TRIAID, gyro increments;
//! - [`filter`]: the error-state Kalman filter and the baseline filters;
//! - [`sensors`]: the AH100B model, trajectories, its serial protocol, recordings.
#![forbid(unsafe_code)]

pub use triaid_filter as filter;
pub use triaid_measurement as measurement;
pub use triaid_sensors as sensors;
