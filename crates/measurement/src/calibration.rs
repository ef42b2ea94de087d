//! Sensor calibration applied to samples: the magnetometer's hard and soft iron
//! ([`MagCalibration`]) and a gyro bias, together as [`ImuCalibration`].

use nalgebra::{Matrix3, Vector3};

use crate::{ImuSample, MeasurementError, Real};

/// The hard- and soft-iron calibration of a magnetometer: `soft_iron * (raw - hard_iron)`.
///
/// ## The model
///
/// Everything is in the **body frame** (the axes of [`ImuSample::mag`]) and in the
/// **magnetometer's own units** (µT, or the sensor's unitless scale). A magnetometer near iron
/// does not measure the local field `m` but
///
/// ```text
/// raw = D * m + hard_iron
/// ```
///
/// with `hard_iron` a constant offset (magnetised parts, the sensor's own offset) and `D` the
/// soft-iron distortion (induced magnetisation, gain and cross-axis errors). As the sensor
/// turns, `raw` sweeps an ellipsoid centred on `hard_iron` instead of a sphere about zero. The
/// calibration undoes it:
///
/// ```text
/// calibrated = soft_iron * (raw - hard_iron)
/// ```
///
/// so `soft_iron` stands for `D⁻¹`. From the samples alone `D` is known only up to a rotation
/// and an overall scale: the ellipsoid fit of `triaid-sensors` returns the *symmetric*
/// `soft_iron` with **unit determinant** (a pure shape, no volume change), and reports the
/// field norm separately; calibrated values then have the geometric mean of the ellipsoid's
/// semi-axes as their norm. A rotation left in `D` would be a mounting rotation, which belongs
/// in the source's explicit mounting, not here. Only the field's direction enters TRIAD and the
/// filters' headings, and their disturbance tests compare the norm with a reference learned on
/// the fly, so the scale convention barely changes an attitude (only the noise figures, given
/// in µT, see the few per cent of scale).
///
/// [`MagCalibration::new`] accepts any finite `soft_iron` with a positive determinant and a
/// condition number (largest over smallest singular value) up to
/// [`MagCalibration::MAX_CONDITION`].
///
/// ## Use
///
/// Built by [`MagCalibration::new`], which validates; with the `serde` feature it reads and
/// writes `hard_iron = [x, y, z]` and `soft_iron = [[row 0], [row 1], [row 2]]` (row-major) and
/// validates when deserialised.
///
/// ```
/// use triaid_measurement::nalgebra::{Matrix3, Vector3};
/// use triaid_measurement::MagCalibration;
///
/// // 15/-8/22 µT of hard iron, and the x axis reading 10 % high.
/// let soft = Matrix3::from_diagonal(&Vector3::new(1.0 / 1.1, 1.0, 1.0));
/// let cal = MagCalibration::new(Vector3::new(15.0, -8.0, 22.0), soft)?;
/// let field = cal.apply(&Vector3::new(37.0, 10.0, -18.0));
/// assert!((field - Vector3::new(20.0, 18.0, -40.0)).norm() < 1e-12);
/// // A singular or non-finite soft iron is refused.
/// assert!(MagCalibration::new(Vector3::zeros(), Matrix3::<f64>::zeros()).is_err());
/// # Ok::<(), triaid_measurement::MeasurementError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(
        try_from = "MagCalibrationRows<T>",
        into = "MagCalibrationRows<T>",
        bound(
            serialize = "T: Real + serde::Serialize",
            deserialize = "T: Real + serde::Deserialize<'de>"
        )
    )
)]
pub struct MagCalibration<T: Real> {
    /// Hard iron: the ellipsoid's centre, body frame, magnetometer units (µT).
    hard_iron: Vector3<T>,
    /// Soft iron: the matrix taking the centred raw value onto the sphere, unitless.
    soft_iron: Matrix3<T>,
}

impl<T: Real> MagCalibration<T> {
    /// Largest accepted condition number of `soft_iron` (largest over smallest singular
    /// value). A real soft-iron distortion stays well below 2; a matrix beyond 10 squeezes one
    /// direction of the field to a tenth of another and is a failed fit or a typo.
    pub const MAX_CONDITION: f64 = 10.0;

    /// The calibration that changes nothing (no hard iron, identity soft iron).
    pub fn identity() -> Self {
        Self {
            hard_iron: Vector3::zeros(),
            soft_iron: Matrix3::identity(),
        }
    }

    /// A calibration with hard iron `hard_iron` (body frame, magnetometer units) and soft iron
    /// `soft_iron` (unitless); see [`MagCalibration::validate`] for what is rejected.
    pub fn new(hard_iron: Vector3<T>, soft_iron: Matrix3<T>) -> Result<Self, MeasurementError> {
        let c = Self {
            hard_iron,
            soft_iron,
        };
        c.validate()?;
        Ok(c)
    }

    /// Checks that every value is finite and that `soft_iron` is invertible, keeps handedness
    /// (positive determinant: an axis swap is a mounting, not a calibration) and has a
    /// condition number up to [`MagCalibration::MAX_CONDITION`].
    pub fn validate(&self) -> Result<(), MeasurementError> {
        if !self.hard_iron.iter().all(|x| x.is_finite()) {
            return Err(MeasurementError::InvalidConfig {
                field: "hard_iron",
                reason: "must be finite",
            });
        }
        if !self.soft_iron.iter().all(|x| x.is_finite()) {
            return Err(MeasurementError::InvalidConfig {
                field: "soft_iron",
                reason: "must be finite",
            });
        }
        if !(self.soft_iron.determinant() > T::zero()) {
            return Err(MeasurementError::InvalidConfig {
                field: "soft_iron",
                reason: "must have a positive determinant (invertible, no reflection)",
            });
        }
        match self.condition_number() {
            Some(c) if c <= T::lit(Self::MAX_CONDITION) => Ok(()),
            _ => Err(MeasurementError::InvalidConfig {
                field: "soft_iron",
                reason: "is ill-conditioned (condition number above 10)",
            }),
        }
    }

    /// The hard iron, body frame, magnetometer units.
    pub fn hard_iron(&self) -> &Vector3<T> {
        &self.hard_iron
    }

    /// The soft-iron matrix, unitless.
    pub fn soft_iron(&self) -> &Matrix3<T> {
        &self.soft_iron
    }

    /// The condition number of `soft_iron` (largest over smallest singular value), `None` if
    /// it cannot be computed (non-finite entries, a singular matrix).
    pub fn condition_number(&self) -> Option<T> {
        if !self.soft_iron.iter().all(|x| x.is_finite()) {
            return None;
        }
        let svd = self
            .soft_iron
            .try_svd_unordered(false, false, T::default_epsilon(), 200)?;
        let s = svd.singular_values;
        let (lo, hi) = (s.min(), s.max());
        (lo > T::zero()).then(|| hi / lo)
    }

    /// The calibrated field, `soft_iron * (raw - hard_iron)`, body frame.
    #[inline]
    pub fn apply(&self, raw: &Vector3<T>) -> Vector3<T> {
        self.soft_iron * (raw - self.hard_iron)
    }

    /// The raw value the sensor would read for the calibrated field `calibrated`:
    /// `soft_iron⁻¹ * calibrated + hard_iron` (the model's forward direction, for simulations
    /// and tests). `None` only if `soft_iron` is singular, which [`MagCalibration::new`]
    /// rules out.
    pub fn distort(&self, calibrated: &Vector3<T>) -> Option<Vector3<T>> {
        let inv = self.soft_iron.try_inverse()?;
        Some(inv * calibrated + self.hard_iron)
    }
}

impl<T: Real> Default for MagCalibration<T> {
    fn default() -> Self {
        Self::identity()
    }
}

/// The serialised form of a [`MagCalibration`]: row-major arrays.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MagCalibrationRows<T> {
    /// Hard iron, body frame, magnetometer units.
    hard_iron: [T; 3],
    /// Soft iron, rows.
    soft_iron: [[T; 3]; 3],
}

#[cfg(feature = "serde")]
impl<T: Real> From<MagCalibration<T>> for MagCalibrationRows<T> {
    fn from(c: MagCalibration<T>) -> Self {
        let s = &c.soft_iron;
        Self {
            hard_iron: [c.hard_iron.x, c.hard_iron.y, c.hard_iron.z],
            soft_iron: [
                [s[(0, 0)], s[(0, 1)], s[(0, 2)]],
                [s[(1, 0)], s[(1, 1)], s[(1, 2)]],
                [s[(2, 0)], s[(2, 1)], s[(2, 2)]],
            ],
        }
    }
}

#[cfg(feature = "serde")]
impl<T: Real> TryFrom<MagCalibrationRows<T>> for MagCalibration<T> {
    type Error = MeasurementError;
    fn try_from(r: MagCalibrationRows<T>) -> Result<Self, MeasurementError> {
        let [a, b, c] = r.soft_iron;
        MagCalibration::new(
            Vector3::from(r.hard_iron),
            Matrix3::new(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]),
        )
    }
}

/// What a calibration file holds for the filters: the magnetometer's hard and soft iron and a
/// gyro bias, each optional (`None` = not calibrated, the values pass unchanged).
///
/// [`ImuCalibration::apply`] turns a raw sample into a calibrated one, so any filter runs on
/// calibrated samples unchanged. Allocation-free; `Copy`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuCalibration<T: Real> {
    /// The magnetometer calibration, applied to every fresh magnetometer value.
    pub mag: Option<MagCalibration<T>>,
    /// Gyro bias, rad/s, body frame, subtracted from every gyro value.
    pub gyro_bias: Option<Vector3<T>>,
}

impl<T: Real> ImuCalibration<T> {
    /// Checks the magnetometer calibration (see [`MagCalibration::validate`]) and that the gyro
    /// bias is finite.
    pub fn validate(&self) -> Result<(), MeasurementError> {
        if let Some(m) = &self.mag {
            m.validate()?;
        }
        if let Some(b) = &self.gyro_bias {
            if !b.iter().all(|x| x.is_finite()) {
                return Err(MeasurementError::InvalidConfig {
                    field: "gyro_bias",
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }

    /// The calibrated sample: `mag` through [`MagCalibration::apply`] (when both are
    /// present), the gyro bias subtracted; time and accelerometer unchanged. Non-finite
    /// values stay non-finite, so the filter still rejects them.
    #[inline]
    pub fn apply(&self, sample: &ImuSample<T>) -> ImuSample<T> {
        let mut s = *sample;
        if let (Some(c), Some(m)) = (&self.mag, &sample.mag) {
            s.mag = Some(c.apply(m));
        }
        if let (Some(b), Some(w)) = (&self.gyro_bias, &mut s.gyro) {
            *w -= b;
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_inverts_distort() {
        let soft = Matrix3::new(1.1, 0.05, -0.02, 0.05, 0.9, 0.03, -0.02, 0.03, 1.0);
        let c = MagCalibration::new(Vector3::new(15.0, -8.0, 22.0), soft).unwrap();
        let m = Vector3::new(20.0, 30.0, -40.0);
        let raw = c.distort(&m).unwrap();
        assert!((c.apply(&raw) - m).norm() < 1e-12);
        let id = MagCalibration::<f32>::identity();
        assert_eq!(
            id.apply(&Vector3::new(1.0, 2.0, 3.0)),
            Vector3::new(1.0, 2.0, 3.0)
        );
    }

    #[test]
    fn bad_calibrations_are_errors() {
        let h = Vector3::new(1.0, 2.0, 3.0);
        assert!(
            MagCalibration::new(Vector3::new(f64::NAN, 0.0, 0.0), Matrix3::identity()).is_err()
        );
        let mut s = Matrix3::<f64>::identity();
        s[(1, 2)] = f64::INFINITY;
        assert!(MagCalibration::new(h, s).is_err());
        // Singular, reflecting, ill-conditioned.
        assert!(
            MagCalibration::new(h, Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0))).is_err()
        );
        assert!(
            MagCalibration::new(h, Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))).is_err()
        );
        assert!(
            MagCalibration::new(h, Matrix3::from_diagonal(&Vector3::new(11.0, 1.0, 1.0))).is_err()
        );
        assert!(
            MagCalibration::new(h, Matrix3::from_diagonal(&Vector3::new(9.0, 1.0, 1.0))).is_ok()
        );
        let cal = ImuCalibration {
            mag: None,
            gyro_bias: Some(Vector3::new(0.0, f32::NAN, 0.0)),
        };
        assert!(cal.validate().is_err());
    }

    #[test]
    fn imu_calibration_applies_both_and_keeps_the_rest() {
        let cal = ImuCalibration {
            mag: Some(
                MagCalibration::new(Vector3::new(1.0, 0.0, 0.0), Matrix3::identity() * 2.0)
                    .unwrap(),
            ),
            gyro_bias: Some(Vector3::new(0.01, 0.0, -0.02)),
        };
        let s = ImuSample::new(
            3.0,
            Vector3::new(0.11, 0.2, 0.28),
            Vector3::new(0.0, 0.0, 9.8),
            Some(Vector3::new(2.0, 3.0, 4.0)),
        );
        let c = cal.apply(&s);
        assert_eq!(c.t, 3.0);
        assert_eq!(c.accel, s.accel);
        assert!((c.gyro.unwrap() - Vector3::new(0.10, 0.2, 0.30)).norm() < 1e-15);
        assert_eq!(c.mag, Some(Vector3::new(2.0, 6.0, 8.0)));
        let held = ImuSample { mag: None, ..s };
        assert_eq!(cal.apply(&held).mag, None);
        assert_eq!(ImuCalibration::default().apply(&s), s);
    }
}
