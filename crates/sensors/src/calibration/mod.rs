//! Calibration from a recording: the magnetometer's hard and soft iron (an ellipsoid fit) and
//! the gyro bias (a still period), written to and read from a TOML calibration file, and
//! applied to samples before any filter sees them.
//!
//! The model and its frames are those of
//! [`MagCalibration`](triaid_measurement::MagCalibration): body frame, magnetometer units,
//! `calibrated = soft_iron * (raw - hard_iron)`, the soft iron symmetric with **unit
//! determinant** and the field norm reported apart. The gyro bias (rad/s, body frame) is
//! subtracted.
//!
//! - [`calibrate`]: both fits from a batch of samples ([`Calibration`]);
//! - [`fit_magnetometer`]: the ellipsoid fit alone ([`MagFit`], with its residual, field norm
//!   and [`Coverage`]);
//! - [`longest_still_period`]: the still period and its mean gyro ([`StillPeriod`]);
//! - [`mag_delay`]: the magnetometer's delay against the gyro ([`MagDelay`]), from the
//!   kinematics of a field fixed in the world;
//! - [`CalibrationFile`]: the TOML file (`triaid calibrate` writes it, `run` and `eval` read
//!   it with `--calibration`);
//! - [`apply_calibration`]: a calibration applied to records.
//!
//! ```
//! use triaid_sensors::calibration::{apply_calibration, calibrate, StillOptions};
//! use triaid_sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
//! use triaid_sensors::{Ah100b, Environment, Record, Simulation};
//!
//! // A simulated AH100B with 20 µT of hard iron on x, turning richly for a minute (in
//! // practice: `triaid_sensors::read_recording::<f64>(path)?`).
//! let mut model = Ah100b::default();
//! model.mag.hard_iron.x = 20.0;
//! let motion = SmoothRandom::new(&SmoothRandomConfig { angle_std: 1.0, ..Default::default() });
//! let mut records: Vec<Record<f64>> =
//!     Simulation::new(motion, Environment::changchun(), model, 1)?.collect();
//! let samples: Vec<_> = records.iter().map(|r| r.sample).collect();
//!
//! let result = calibrate(&samples, &StillOptions::default())?;
//! // The module frame's x is the body frame's x.
//! assert!((result.mag.calibration.hard_iron().x - 20.0).abs() < 0.5);
//! println!("{}", result.to_file("sim").to_toml()?);
//! apply_calibration(&mut records, &result.imu_calibration());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ellipsoid;
pub mod file;
pub mod still;
pub mod timing;

pub use ellipsoid::{
    fit_magnetometer, Coverage, CoverageVerdict, MagFit, COVERAGE_BINS, INSUFFICIENT_CONSTRAINT,
    MARGINAL_CONSTRAINT, MAX_RESIDUAL, MIN_MAG_SAMPLES,
};
pub use file::{CalibrationFile, GyroSection, MagSection};
pub use still::{longest_still_period, StillOptions, StillPeriod};
pub use timing::{mag_delay, MagDelay, MAX_MAG_DELAY};

use nalgebra::Vector3;
use triaid_measurement::{ImuCalibration, ImuSample, Real};

use crate::recording::Record;

/// Why a calibration could not be computed or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// A magnetometer sample is NaN or infinite.
    #[error("magnetometer sample {index} is not finite")]
    NonFinite {
        /// Index among the fitted samples (0-based).
        index: usize,
    },
    /// Too few magnetometer samples.
    #[error("{found} magnetometer samples, at least {needed} are needed for a fit")]
    TooFewSamples {
        /// Samples given.
        found: usize,
        /// Fewest accepted.
        needed: usize,
    },
    /// The samples are all (nearly) the same: the sensor did not turn.
    #[error(
        "the magnetometer samples are all the same: rotate the sensor through many \
         orientations while recording"
    )]
    NoSpread,
    /// The samples do not constrain the fit.
    #[error("{}", insufficient_message(*constraint, *bins))]
    InsufficientCoverage {
        /// [`Coverage::constraint`] (0 when the samples lie in a plane, or no ellipsoid is
        /// singled out).
        constraint: f64,
        /// [`Coverage::bins`] of the fitted directions; `None` when no ellipsoid was fitted.
        bins: Option<f64>,
    },
    /// The fitted ellipsoid is degenerate: flattened beyond the condition number
    /// [`MagCalibration::MAX_CONDITION`](triaid_measurement::MagCalibration::MAX_CONDITION)
    /// allows.
    #[error(
        "the fitted ellipsoid is degenerate (one axis more than ten times another): the \
         samples do not come from one magnetometer in one field; record again away from iron \
         and magnets, rotating the sensor through many orientations"
    )]
    NotAnEllipsoid,
    /// The ellipsoid fits badly.
    #[error(
        "the samples do not lie on one ellipsoid (a residual of {pct:.1} % rms, at most {max:.0} \
         % accepted): either the field changed while recording (iron or magnets nearby, a \
         moving cable) or the sensor turned too little; record again away from iron, rotating \
         the sensor about all three axes",
        pct = residual * 100.0,
        max = MAX_RESIDUAL * 100.0
    )]
    PoorFit {
        /// Rms relative residual.
        residual: f64,
    },
    /// A calibration file could not be parsed or holds invalid values.
    #[error("calibration file: {0}")]
    File(String),
}

fn insufficient_message(constraint: f64, bins: Option<f64>) -> String {
    let seen = bins.map_or(String::new(), |b| {
        format!("; {:.0} % of the sphere's directions seen", b * 100.0)
    });
    format!(
        "insufficient coverage (constraint {constraint:.3}, at least {INSUFFICIENT_CONSTRAINT} \
         needed{seen}): the samples do not pin the hard and soft iron down. Rotate the sensor \
         about all three axes, through as many orientations as you can (upside down too), and \
         record again"
    )
}

/// The result of [`calibrate`]: the magnetometer fit and, when the recording has a still
/// period, the gyro bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// The magnetometer fit.
    pub mag: MagFit,
    /// The longest still period, whose mean gyro is the bias; `None` if the recording has
    /// none (the gyro is then left uncalibrated).
    pub still: Option<StillPeriod>,
    /// Samples read (rows), of which [`MagFit::samples`] had a fresh magnetometer value.
    pub samples: usize,
    /// The magnetometer's delay against the gyro, fitted on the calibrated values
    /// ([`mag_delay`]); `None` when the recording does not tell (too little rotation). Not
    /// part of the file: it is reported, for the filter's magnetometer timing uncertainty.
    pub mag_delay: Option<MagDelay>,
}

impl Calibration {
    /// What the filters need: the magnetometer calibration and the gyro bias.
    pub fn imu_calibration(&self) -> ImuCalibration<f64> {
        ImuCalibration {
            mag: Some(self.mag.calibration),
            gyro_bias: self.still.map(|s| s.gyro_mean),
        }
    }

    /// The calibration file for this result, computed from `input`.
    pub fn to_file(&self, input: &str) -> CalibrationFile {
        CalibrationFile::from_calibration(self, input)
    }
}

/// Calibrates from a batch of samples (in time order, body frame): the ellipsoid fit over the
/// fresh magnetometer values ([`fit_magnetometer`]) and the gyro bias over the longest still
/// period ([`longest_still_period`] with `still`), and the magnetometer's delay against the
/// gyro on the calibrated values ([`mag_delay`]). Fails when the magnetometer fit does; never
/// panics.
pub fn calibrate(
    samples: &[ImuSample<f64>],
    still: &StillOptions,
) -> Result<Calibration, CalibrationError> {
    let mags: Vec<Vector3<f64>> = samples.iter().filter_map(|s| s.mag).collect();
    let mag = fit_magnetometer(&mags)?;
    let magnetometer = ImuCalibration {
        mag: Some(mag.calibration),
        gyro_bias: None,
    };
    let calibrated: Vec<ImuSample<f64>> = samples.iter().map(|s| magnetometer.apply(s)).collect();
    Ok(Calibration {
        mag,
        still: longest_still_period(samples, still),
        samples: samples.len(),
        mag_delay: mag_delay(&calibrated),
    })
}

/// Applies `calibration` to every record's sample (see [`ImuCalibration::apply`]); truth,
/// `moving` and line numbers are kept.
pub fn apply_calibration<T: Real>(records: &mut [Record<T>], calibration: &ImuCalibration<T>) {
    for r in records {
        r.sample = calibration.apply(&r.sample);
    }
}
