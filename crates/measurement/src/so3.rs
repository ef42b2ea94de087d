//! Exponential and logarithm on SO(3), written for accuracy near the identity.
//!
//! nalgebra's `scaled_axis` goes through `acos` of the quaternion's scalar part, which loses
//! about half the digits for small angles (1e-8 rad in f64); these keep full precision.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use crate::Real;

/// `Exp(theta)`: the rotation by `|theta|` rad about `theta`'s direction.
#[inline]
pub fn exp<T: Real>(theta: &Vector3<T>) -> UnitQuaternion<T> {
    let half = T::lit(0.5);
    let a2 = theta.norm_squared();
    // cos(a/2) and sin(a/2)/a, a = |theta|. Below a = 0.05 rad (one sample of a 290 deg/s
    // rotation at 100 Hz) their Taylor series to a^6 are exact to f64 rounding (the first
    // omitted terms, a^8 / 10321920 and a^8 / 185794560, are below 4e-18), much cheaper than
    // `sin_cos`, and free of the division by a small `a`.
    // (Multiplications by the reciprocals: no division, which the compiler would otherwise
    // pack into one vector division with unused lanes.)
    let (w, s) = if a2 < T::lit(0.0025) {
        let w = T::one()
            - a2 * (T::lit(1.0 / 8.0) - a2 * (T::lit(1.0 / 384.0) - a2 * T::lit(1.0 / 46080.0)));
        let s = half
            - a2 * (T::lit(1.0 / 48.0) - a2 * (T::lit(1.0 / 3840.0) - a2 * T::lit(1.0 / 645120.0)));
        (w, s)
    } else {
        exp_factors(a2)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(w, theta.x * s, theta.y * s, theta.z * s))
}

/// `(cos(a/2), sin(a/2)/a)` for `a² = a2` beyond the series' range. Kept out of line: the
/// compiler treats `sin` and `cos` as free of side effects and, inlined, evaluated them (and
/// the division) on every call, whichever branch was taken; besides the wasted work, the
/// division by a zero `a` raised floating-point flags and, in `f32`, the speculative
/// arithmetic on tiny angles ran into subnormal-number slow paths (a 3x slower ESKF step).
#[cold]
#[inline(never)]
fn exp_factors<T: Real>(a2: T) -> (T, T) {
    let a = a2.sqrt();
    let (sn, cs) = (a * T::lit(0.5)).sin_cos();
    (cs, sn / a)
}

/// `Log(q)`: the rotation vector (rad) of `q`, with angle in `[0, pi]`.
#[inline]
pub fn log<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let w = q.w;
    let v = q.imag();
    let n = v.norm();
    // Choose the representative with w >= 0 so the angle is at most pi.
    let (w, v) = if w < T::zero() { (-w, -v) } else { (w, v) };
    if n < T::lit(1e-4) * w {
        // angle/n = 2 atan(n/w)/n = (2/w) (1 - (n/w)^2/3 + ...)
        let r2 = (n / w) * (n / w);
        v * (T::lit(2.0) / w * (T::one() - r2 / T::lit(3.0)))
    } else {
        v * (T::lit(2.0) * n.atan2(w) / n)
    }
}

/// The rotation vector (rad) of a rotation matrix (assumed orthonormal).
///
/// For angles below 120 deg (positive trace) it reads the axis from the antisymmetric part,
/// `a = (m32 - m23, m13 - m31, m21 - m12) = 2 sin(angle) axis`, which keeps full absolute
/// precision near the identity and needs no quaternion; beyond, it goes through the
/// quaternion.
#[inline(always)]
pub fn log_matrix<T: Real>(m: &Matrix3<T>) -> Vector3<T> {
    let trace = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
    if trace > T::zero() {
        let a = Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
        let half = T::lit(0.5);
        // sin²(angle) = |a|² / 4: the common path needs no square root.
        let s2 = a.norm_squared() * T::lit(0.25);
        // angle / (2 sin(angle)) = asin(s) / (2 s), s = sin(angle), here (cos(angle) > 0).
        // Below s = 0.1 (about 5.7 deg: one increment at 100 Hz up to 10 rad/s) its Taylor
        // series to s^14 is exact to f64 rounding (the first omitted term,
        // 6435 s^16 / 557056, is below 1.2e-18) and cheaper than atan2. The polynomial in s²,
        // 1/6 + 3/40 s² + ... + 143/10240 s^12, is evaluated in pairs (Estrin's scheme) for
        // a shorter chain of dependent operations than Horner's.
        let k = if s2 < T::lit(0.01) {
            let s4 = s2 * s2;
            let s8 = s4 * s4;
            let low = T::lit(1.0 / 6.0) + T::lit(3.0 / 40.0) * s2;
            let low = low + (T::lit(5.0 / 112.0) + T::lit(35.0 / 1152.0) * s2) * s4;
            let high = T::lit(63.0 / 2816.0) + T::lit(231.0 / 13312.0) * s2;
            let high = high + T::lit(143.0 / 10240.0) * s4;
            half * (T::one() + s2 * (low + high * s8))
        } else {
            let s = s2.sqrt();
            let c = (trace - T::one()) * half; // cos(angle)
            s.atan2(c) / (s + s)
        };
        return a * k;
    }
    log(&UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(*m),
    ))
}

/// The skew-symmetric matrix `[v]x` with `[v]x u = v x u`.
#[inline]
pub fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    v.cross_matrix()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp_on_both_matrix_paths() {
        // Angles from 1e-9 rad to just below pi, on an oblique axis: below 120 deg the matrix
        // path is taken, above it the quaternion path.
        let axis = Vector3::new(0.3, -0.5, 0.81).normalize();
        for k in 0..=400 {
            let angle = 1e-9 * (3.14e9f64).powf(k as f64 / 400.0);
            let theta = axis * angle;
            let q = exp(&theta);
            let m = q.to_rotation_matrix().into_inner();
            for back in [log(&q), log_matrix(&m)] {
                // Absolute error of a few epsilon (the matrix entries are rounded).
                assert!(
                    (back - theta).norm() < 8.0 * f64::EPSILON * (1.0 + angle),
                    "angle {angle}: {}",
                    (back - theta).norm()
                );
            }
        }
    }

    #[test]
    fn log_matrix_series_matches_atan2_across_its_range() {
        // The series branch (s < 0.1) against the closed form, densely, on both sides of the
        // switch: the factor angle / (2 sin(angle)) agrees to rounding.
        for k in 1..=4000 {
            let angle = 0.12 * k as f64 / 4000.0;
            let (s, c) = angle.sin_cos();
            let reference = s.atan2(c) / (2.0 * s);
            let axis = Vector3::new(0.3, -0.5, 0.81).normalize();
            let m = Rotation3::from_scaled_axis(axis * angle).into_inner();
            let back = log_matrix(&m);
            let sin_from_matrix = Vector3::new(
                m[(2, 1)] - m[(1, 2)],
                m[(0, 2)] - m[(2, 0)],
                m[(1, 0)] - m[(0, 1)],
            ) * 0.5;
            let factor = back.norm() / (2.0 * sin_from_matrix.norm());
            assert!(
                (factor - reference).abs() <= 4.0 * f64::EPSILON * reference,
                "angle {angle}: {factor} vs {reference}"
            );
            assert!(
                (back - axis * angle).norm() < 8.0 * f64::EPSILON,
                "angle {angle}"
            );
        }
    }
}
