//! # triaid-filter
//!
//! Attitude filters behind one trait, [`AttitudeFilter`]: an error-state Kalman filter that
//! fuses any set of increment sources (gyro, TRIAID, both) and vector observations, and the
//! baselines it is compared against (gyro dead reckoning, TRIAD per sample, integrated TRIAID,
//! Madgwick, Mahony). Frames, units and conventions are those of `triaid-measurement`:
//! ENU navigation frame, `nav_from_body` Hamilton quaternions, body-frame attitude errors.
//!
//! `no_std` (enable `libm` without `std`), allocation-free per sample, `f32` and `f64`.
//!
//! Every variant is selectable by name ([`VARIANT_NAMES`], [`Variant`], [`AnyFilter::from_name`])
//! with its default configuration; configurations are plain structs with documented defaults
//! (serde behind the `serde` feature, optional settings written `false` when off: see
//! the `switch` module, there with `serde`), validated by each filter's `new`. With the `toml` feature a
//! partial TOML file is laid over a variant's defaults (`VariantConfig::overlay_toml`).
//!
//! ```
//! use triaid_filter::{AnyFilter, AttitudeFilter};
//! use triaid_filter::measurement::{nalgebra::Vector3, ImuSample};
//!
//! let mut f: AnyFilter<f32> = "eskf".parse().unwrap();
//! let s = ImuSample::new(0.0, Vector3::zeros(), Vector3::new(0.0, 0.0, 9.81),
//!                        Some(Vector3::new(0.0, 20.0, -40.0)));
//! f.update(&s).unwrap();
//! assert!(f.nav_from_body().unwrap().angle() < 1e-5);
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `!(x > y)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod any;
mod baseline;
mod common;
pub mod eskf;
#[cfg(feature = "toml")]
mod overlay;
pub mod presets;
mod sensor;
mod status;
#[cfg(feature = "serde")]
pub use triaid_measurement::switch;
mod traits;

pub use any::{AnyFilter, Variant, VariantConfig, VARIANT_NAMES};
pub use baseline::{
    GyroFilter, GyroFilterConfig, InitConfig, Madgwick, MadgwickConfig, Mahony, MahonyConfig,
    TriadFilter, TriadFilterConfig, TriaidFilter, TriaidFilterConfig,
};
pub use eskf::{
    AccelerationSpectrum, CarriedFieldConfig, CarriedFieldEstimate, ConfiguredSource, Eskf,
    EskfConfig, ExternalAccelerationConfig, FieldReference, FrameComponents, GravityConfig,
    GyroScaleConfig, HardIronConfig, HardIronEstimate, HeadingConfig, MagDisturbanceConfig,
    MagnetometerUse, Propagation, RestConfig, TriaidCorrelation, TriaidFusionConfig,
};
#[cfg(feature = "toml")]
pub use overlay::{overlay, OverlayError};
pub use sensor::{GyroFigures, Sensor};
pub use status::{FilterError, Fusion, FusionOutcome, GyroHealth, RejectReason, StepStatus};
pub use traits::AttitudeFilter;

pub use triaid_measurement as measurement;
