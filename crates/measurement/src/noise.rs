//! Noise model of a vector sensor, as seen by TRIAD.

use crate::{MeasurementError, Real};

/// White noise and quantisation of one three-axis vector sensor (accelerometer or
/// magnetometer), in the sensor's own units (m/s² for the accelerometer; µT or the sensor's
/// unitless scale for the magnetometer).
///
/// TRIAD needs the angular noise of the unit vector per axis perpendicular to it:
/// `sigma = sqrt(noise_std² + step²/12) / |v|` rad, see [`VectorNoise::angular_std`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: serde::Deserialize<'de>"
    ))
)]
pub struct VectorNoise<T> {
    /// Standard deviation of the white noise of one axis, per sample, sensor units.
    pub noise_std: T,
    /// Quantisation step (one LSB), sensor units; `None` for no quantisation. Modelled as
    /// uniform rounding noise of variance `step²/12`. In a file: `false` (or left out) for
    /// none, or the step.
    #[cfg_attr(feature = "serde", serde(default, with = "crate::switch::value"))]
    pub quantisation_step: Option<T>,
}

impl<T: Real> VectorNoise<T> {
    /// A noise model with the given per-axis standard deviation and no quantisation.
    pub fn white(noise_std: T) -> Self {
        Self {
            noise_std,
            quantisation_step: None,
        }
    }

    /// Variance of one axis, sensor units squared (noise plus quantisation).
    pub fn axis_variance(&self) -> T {
        let q = self.quantisation_step.unwrap_or_else(T::zero);
        self.noise_std * self.noise_std + q * q / T::lit(12.0)
    }

    /// Angular standard deviation (rad) of the direction of a vector of length `magnitude`,
    /// per axis perpendicular to it.
    pub fn angular_std(&self, magnitude: T) -> T {
        self.axis_variance().sqrt() / magnitude
    }

    /// Checks that both figures are finite and non-negative.
    pub fn validate(&self, field: &'static str) -> Result<(), MeasurementError> {
        let ok = |x: T| x.is_finite() && x >= T::zero();
        if !ok(self.noise_std) || !self.quantisation_step.is_none_or(ok) {
            return Err(MeasurementError::InvalidConfig {
                field,
                reason: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}
