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
    let a = a2.sqrt();
    // sin(a/2)/a, with its series where the division would lose precision.
    let (w, s) = if a < T::lit(1e-4) {
        (T::one() - a2 / T::lit(8.0), half - a2 / T::lit(48.0))
    } else {
        let (sn, cs) = (a * half).sin_cos();
        (cs, sn / a)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(w, theta.x * s, theta.y * s, theta.z * s))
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

/// The rotation vector of a rotation matrix (assumed orthonormal).
#[inline]
pub fn log_matrix<T: Real>(m: &Matrix3<T>) -> Vector3<T> {
    log(&UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(*m),
    ))
}

/// The skew-symmetric matrix `[v]x` with `[v]x u = v x u`.
#[inline]
pub fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    v.cross_matrix()
}
