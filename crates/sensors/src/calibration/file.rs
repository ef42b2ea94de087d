//! The calibration file: TOML, written by `triaid calibrate`, read by `run` and `eval`
//! (`--calibration FILE.toml`).
//!
//! ```toml
//! input = "still-and-turns.csv.gz"     # the recording it was computed from
//! samples = 24001                      # rows read
//!
//! [mag]                                # calibrated = soft_iron * (raw - hard_iron), body frame
//! hard_iron = [15.02, -7.98, 21.97]    # magnetometer units (µT)
//! soft_iron = [[1.01, 0.02, 0.0], [0.02, 0.99, 0.0], [0.0, 0.0, 1.0]]   # rows, det 1
//! field_norm = 54.9                    # norm of calibrated values, magnetometer units
//! residual = 0.0042                    # rms of |calibrated| / field_norm - 1
//! samples = 18000                      # magnetometer values fitted
//! constraint = 0.41                    # coverage (1 = the whole sphere), see Coverage
//! bins = 0.74                          # fraction of the sphere's directions seen
//! coverage = "good"
//!
//! [gyro]
//! bias = [0.0012, -0.0031, 0.0004]     # rad/s, subtracted from every gyro value
//! still_start = 0.0                    # the still period it is the mean over, s
//! still_end = 9.99
//! samples = 1000
//! ```
//!
//! Only `hard_iron`, `soft_iron` and `bias` are used; the other keys record where the values
//! came from and may be left out of a file written by hand, as may either section. Unknown
//! keys are errors, and the values are validated as
//! [`MagCalibration::new`](triaid_measurement::MagCalibration::new) does.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use triaid_measurement::{ImuCalibration, MagCalibration, Real};

use super::{Calibration, CalibrationError};

/// The calibration file (see the [module documentation](self) for the layout and units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// The recording the calibration was computed from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<String>,
    /// Rows read from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<u64>,
    /// The magnetometer's hard and soft iron.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mag: Option<MagSection>,
    /// The gyro bias.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro: Option<GyroSection>,
}

/// `[mag]`: `calibrated = soft_iron * (raw - hard_iron)`, body frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MagSection {
    /// Hard iron, magnetometer units (µT).
    pub hard_iron: [f64; 3],
    /// Soft iron, rows, unitless (symmetric with unit determinant when fitted).
    pub soft_iron: [[f64; 3]; 3],
    /// Norm of the calibrated field, magnetometer units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field_norm: Option<f64>,
    /// Rms of `|calibrated| / field_norm - 1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual: Option<f64>,
    /// Magnetometer values fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<u64>,
    /// [`Coverage::constraint`](super::Coverage::constraint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraint: Option<f64>,
    /// [`Coverage::bins`](super::Coverage::bins).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bins: Option<f64>,
    /// The coverage verdict (`good`, `marginal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<String>,
}

/// `[gyro]`: the bias subtracted from every gyro value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroSection {
    /// Gyro bias, rad/s, body frame.
    pub bias: [f64; 3],
    /// Start of the still period it was measured over, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub still_start: Option<f64>,
    /// End of that period, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub still_end: Option<f64>,
    /// Samples in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<u64>,
}

const HEADER: &str = "\
# triaid calibration (`triaid calibrate`), body frame.
# mag: calibrated = soft_iron * (raw - hard_iron); hard_iron and field_norm in the
#      magnetometer's units (µT); soft_iron by rows, unitless, symmetric, determinant 1;
#      residual = rms of |calibrated| / field_norm - 1.
# gyro: bias in rad/s, subtracted from every gyro value.
";

impl CalibrationFile {
    /// The file for a calibration computed from the recording `input`.
    pub fn from_calibration(c: &Calibration, input: &str) -> Self {
        let m = &c.mag;
        let s = m.calibration.soft_iron();
        let h = m.calibration.hard_iron();
        Self {
            input: Some(input.to_string()),
            samples: Some(c.samples as u64),
            mag: Some(MagSection {
                hard_iron: [h.x, h.y, h.z],
                soft_iron: [0, 1, 2].map(|i| [s[(i, 0)], s[(i, 1)], s[(i, 2)]]),
                field_norm: Some(m.field_norm),
                residual: Some(m.residual),
                samples: Some(m.samples as u64),
                constraint: Some(m.coverage.constraint),
                bins: Some(m.coverage.bins),
                coverage: Some(m.coverage.verdict.to_string()),
            }),
            gyro: c.still.map(|p| GyroSection {
                bias: [p.gyro_mean.x, p.gyro_mean.y, p.gyro_mean.z],
                still_start: Some(p.start),
                still_end: Some(p.end),
                samples: Some(p.samples as u64),
            }),
        }
    }

    /// The file as TOML, with a header comment giving the model and the units.
    pub fn to_toml(&self) -> Result<String, CalibrationError> {
        let body = toml::to_string(self).map_err(|e| CalibrationError::File(e.to_string()))?;
        Ok(format!("{HEADER}{body}"))
    }

    /// Parses and validates a file (see [`CalibrationFile::imu_calibration`]); a file with
    /// neither `[mag]` nor `[gyro]` is an error.
    pub fn from_toml(text: &str) -> Result<Self, CalibrationError> {
        let file: Self = toml::from_str(text)
            .map_err(|e| CalibrationError::File(e.to_string().trim_end().replace('\n', " ")))?;
        if file.mag.is_none() && file.gyro.is_none() {
            return Err(CalibrationError::File(
                "neither a [mag] nor a [gyro] section".into(),
            ));
        }
        file.imu_calibration::<f64>()?;
        Ok(file)
    }

    /// What the filters apply, in `T`: the magnetometer calibration (validated) and the gyro
    /// bias (finite).
    pub fn imu_calibration<T: Real>(&self) -> Result<ImuCalibration<T>, CalibrationError> {
        let invalid =
            |e: triaid_measurement::MeasurementError| CalibrationError::File(e.to_string());
        let mag = self
            .mag
            .as_ref()
            .map(|m| {
                let [a, b, c] = m.soft_iron.map(|r| r.map(T::lit));
                MagCalibration::new(
                    Vector3::from(m.hard_iron.map(T::lit)),
                    Matrix3::new(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]),
                )
            })
            .transpose()
            .map_err(invalid)?;
        let cal = ImuCalibration {
            mag,
            gyro_bias: self
                .gyro
                .as_ref()
                .map(|g| Vector3::from(g.bias.map(T::lit))),
        };
        cal.validate().map_err(invalid)?;
        Ok(cal)
    }
}
