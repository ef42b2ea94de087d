//! # triaid-sensors
//!
//! Where samples come from, all through the same [`ImuSample`](triaid_measurement::ImuSample):
//! - [`recording`]: recording CSV files (optionally gzip), reader and writer;
//! - [`simulation`]: a simulated RION AH100B ([`params::Ah100b`], built from the
//!   [`error_model`] of each sensor) moving along a [`trajectory`] in an [`environment`]
//!   (gravity, World Magnetic Model field, disturbances);
//! - [`calibration`]: the magnetometer's hard and soft iron (an ellipsoid fit) and the gyro
//!   bias (a still period) from a recording, the TOML calibration file, and its application
//!   to records;
//! - [`protocol`]: the AH100B's own serial protocol (57-byte 'TM' frames): decoder, encoder,
//!   captured files and (feature `serial`) a real serial port.
//!
//! ## Conventions
//!
//! The project's conventions, stated here (they hold for every crate of the workspace):
//! - SI units: s, rad, rad/s, m/s²; magnetometer in µT (the AH100B wire format is unitless,
//!   about 200 for the Earth's field, see [`params::Ah100b::mag_units_per_ut`]).
//! - Navigation frame ENU (x east, y magnetic north unless stated, z up).
//! - Body frame: the IMU's axes as delivered. The AH100B's module frame is z-down; it is mapped
//!   to the body frame by the explicit rotation [`params::Ah100b::body_from_module`]
//!   (default π about x).
//! - Orientation: Hamilton `nav_from_body`, `v_nav = q * v_body`.
//! - Noise figures say whether they are a density (per √Hz) or a standard deviation.
//! - Randomness: seeded ChaCha8 streams ([`error_model::SensorRng`]), the same on every
//!   machine.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod allan;
pub mod calibration;
pub mod environment;
pub mod error_model;
pub mod params;
pub mod protocol;
pub mod recording;
pub mod simulation;
pub mod trajectory;

pub use calibration::{
    apply_calibration, calibrate, fit_magnetometer, Calibration, CalibrationError, CalibrationFile,
    MagFit,
};
pub use environment::{Disturbance, EarthField, Environment, NorthReference, Site};
pub use error_model::{MagneticErrorParams, TriadErrorParams};
pub use params::{Adxl345, Ah100b, GyroFullScale, Hmc5883l, L3g4200d};
pub use protocol::{Ah100bFrame, DecoderStats, FrameDecoder, FrameReader};
pub use recording::{
    open_recording, read_recording, BadRowReason, ColumnMap, MagFreshness, ReadSummary,
    ReaderOptions, Record, RecordingError, RecordingReader, RecordingWriter, SensorAxes, Units,
};
/// The serial port crate (feature `serial`), for callers that open or fake ports themselves
/// (the CLI's tests make pseudo-terminal pairs with `serialport::TTYPort::pair`).
#[cfg(feature = "serial")]
pub use serialport;
pub use simulation::Simulation;
pub use trajectory::{
    ConstantRate, Flight, Ramp, Replay, SmoothRandom, SmoothRandomConfig, Static, Trajectory,
    TruthState,
};
