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

/// Whether every value is finite: `0 x` is zero for a finite `x` and NaN for an infinity
/// or a NaN, so the sum of `0 x` over the values is zero exactly when all are finite (no
/// sum of finite values can overflow it). Branch-free, unlike a test per value; it runs on
/// every sample.
#[inline]
pub fn all_finite<'a, T: Real + 'a>(values: impl IntoIterator<Item = &'a T>) -> bool {
    values
        .into_iter()
        .fold(T::zero(), |acc, &x| acc + x * T::zero())
        == T::zero()
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_tells_each_kind_of_value() {
        assert!(all_finite(&[
            0.0,
            -1.0,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-310
        ]));
        // Finite values whose sum would overflow are still finite.
        assert!(all_finite(&[f64::MAX, f64::MAX]));
        assert!(all_finite::<f64>(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!all_finite(&[1.0, bad, 2.0]));
            assert!(!all_finite(&[bad]));
        }
        assert!(!all_finite(&[f32::INFINITY, 0.0f32]));
        assert!(all_finite(&[-0.0f32, 3.0]));
    }
}
