//! The one float trait of the project.

use nalgebra::RealField;

/// The scalar type of every filter and measurement: `f32` or `f64`.
///
/// An alias over nalgebra's [`RealField`] (plus `Copy`), so that bounds do not spread through
/// signatures. Implemented for every type that satisfies it.
pub trait Real: RealField + Copy {
    /// Converts an `f64` constant into this type (rounding to nearest for `f32`).
    #[inline]
    fn lit(x: f64) -> Self {
        nalgebra::convert(x)
    }

    /// Converts this value to `f64` (exact for `f32` and `f64`).
    #[inline]
    fn to_f64(self) -> f64 {
        nalgebra::try_convert(self).unwrap_or(f64::NAN)
    }

    /// Machine epsilon of this type, as `f64`.
    #[inline]
    fn eps_f64() -> f64 {
        Self::default_epsilon().to_f64()
    }
}

impl<T: RealField + Copy> Real for T {}
