//! # triaid-filter
//!
//! Attitude filters behind one trait, [`AttitudeFilter`]: an error-state Kalman filter that
//! fuses any set of increment sources (gyro, TRIAID, both) and vector observations, and the
//! baselines it is compared against (gyro dead reckoning, TRIAD per sample, integrated TRIAID,
//! Madgwick, Mahony). Frames, units and conventions are those of `triaid-measurement`:
//! ENU navigation frame, `nav_from_body` Hamilton quaternions, body-frame attitude errors.
//!
//! `no_std` (enable `libm` without `std`), allocation-free per sample, `f32` and `f64`.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `!(x > y)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod any;
mod baseline;
mod common;
pub mod eskf;
mod status;
mod traits;

pub use any::{AnyFilter, Variant, VARIANT_NAMES};
pub use baseline::{
    GyroFilter, GyroFilterConfig, InitConfig, Madgwick, MadgwickConfig, Mahony, MahonyConfig,
    TriadFilter, TriadFilterConfig, TriaidFilter, TriaidFilterConfig,
};
pub use common::{FieldReference, MagDisturbanceConfig, RestConfig};
pub use eskf::{
    Eskf, EskfConfig, GravityConfig, HeadingConfig, Propagation, TriaidCorrelation,
    TriaidFusionConfig,
};
pub use status::{FilterError, Fusion, FusionOutcome, RejectReason, StepStatus};
pub use traits::AttitudeFilter;

pub use triaid_measurement as measurement;
