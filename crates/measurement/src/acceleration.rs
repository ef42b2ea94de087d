//! The body's own acceleration, gravity removed, from the specific force and an attitude:
//! what a step counter, a vibration monitor or a position integrator reads from an AHRS.
//!
//! The accelerometer measures the specific force `f = Rᵀ (a + g e_z)` (body frame, up at
//! rest; ENU navigation frame, `R` = `nav_from_body`). So the acceleration in the navigation
//! frame (the "earth acceleration") is `a = R f - g e_z`, and in the body frame (the "linear
//! acceleration") `Rᵀ a = f - g Rᵀ e_z`.
//!
//! Their covariances follow from the attitude's: with the body-frame attitude error `δ`
//! (`R_true = R Exp(δ)`, covariance `P`, rad²) and white accelerometer error of variance `σ²`
//! per axis (m²/s⁴), to first order `a_true = a + R [f]ₓ δ + R n`, so
//! `Cov(a) = R [f]ₓ P [f]ₓᵀ Rᵀ + σ² I`, and `Rᵀ a_true = Rᵀ a - g [u]ₓ δ + n` with
//! `u = Rᵀ e_z` the body-frame up, so `Cov(Rᵀ a) = g² [u]ₓ P [u]ₓᵀ + σ² I`. The body-frame
//! form does not depend on the heading error (`P` along `u` drops out), the navigation-frame
//! one does, through the horizontal part of `f`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::{so3, Real};

/// Standard gravity, m/s² per g: the conventional value (3rd CGPM, 1901). The unit of
/// accelerometers that read in g (the ADXL345, the AH100B), and the gravity an estimator
/// assumes before it has a local figure; the local gravity differs from it by up to ±0.3 %
/// (9.78 at the equator to 9.83 at the poles, `triaid::sensors::environment::normal_gravity`).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// The body's acceleration in the navigation frame (ENU, m/s², zero at rest), from the
/// specific force `specific_force` (body frame, m/s², as the accelerometer reads it), the
/// attitude `nav_from_body` and the local gravity magnitude `gravity` (m/s²).
pub fn earth_acceleration<T: Real>(
    nav_from_body: &UnitQuaternion<T>,
    specific_force: &Vector3<T>,
    gravity: T,
) -> Vector3<T> {
    nav_from_body.transform_vector(specific_force) - Vector3::z() * gravity
}

/// The body's acceleration in the body frame (m/s², zero at rest): [`earth_acceleration`]
/// turned into the body frame.
pub fn linear_acceleration<T: Real>(
    nav_from_body: &UnitQuaternion<T>,
    specific_force: &Vector3<T>,
    gravity: T,
) -> Vector3<T> {
    specific_force - nav_from_body.inverse_transform_vector(&Vector3::z()) * gravity
}

/// The covariance of [`earth_acceleration`], m²/s⁴ (navigation frame), given the attitude's
/// body-frame error covariance `attitude_covariance` (rad², as
/// `AttitudeFilter::attitude_covariance` reports it) and the accelerometer's error variance
/// per axis `accel_variance` (m²/s⁴). First order in the attitude error (module docs).
pub fn earth_acceleration_covariance<T: Real>(
    nav_from_body: &UnitQuaternion<T>,
    specific_force: &Vector3<T>,
    attitude_covariance: &Matrix3<T>,
    accel_variance: T,
) -> Matrix3<T> {
    let r = nav_from_body.to_rotation_matrix().into_inner();
    let j = r * so3::skew(specific_force);
    j * attitude_covariance * j.transpose() + Matrix3::identity() * accel_variance
}

/// The covariance of [`linear_acceleration`], m²/s⁴ (body frame); see
/// [`earth_acceleration_covariance`].
pub fn linear_acceleration_covariance<T: Real>(
    nav_from_body: &UnitQuaternion<T>,
    gravity: T,
    attitude_covariance: &Matrix3<T>,
    accel_variance: T,
) -> Matrix3<T> {
    let up = nav_from_body.inverse_transform_vector(&Vector3::z());
    let j = so3::skew(&up) * gravity;
    j * attitude_covariance * j.transpose() + Matrix3::identity() * accel_variance
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q() -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(0.3, -0.5, 2.0)
    }

    #[test]
    fn at_rest_nothing_is_left_and_an_acceleration_is_recovered_in_both_frames() {
        let (g, r) = (9.79, q());
        let a = Vector3::new(0.4, -1.2, 0.7);
        let f = r.inverse_transform_vector(&(a + Vector3::z() * g));
        let at_rest = r.inverse_transform_vector(&(Vector3::z() * g));
        assert!(earth_acceleration(&r, &at_rest, g).norm() < 1e-14);
        assert!(linear_acceleration(&r, &at_rest, g).norm() < 1e-14);
        assert!((earth_acceleration(&r, &f, g) - a).norm() < 1e-14);
        let body = r.inverse_transform_vector(&a);
        assert!((linear_acceleration(&r, &f, g) - body).norm() < 1e-14);
    }

    /// The first-order covariances against the exact acceleration of attitudes off by small
    /// errors: the finite-difference Jacobian times its transpose, column by column.
    #[test]
    fn the_covariances_are_the_attitude_error_carried_through() {
        let (g, r) = (9.81, q());
        let f = Vector3::new(1.5, -0.8, 9.6);
        // Central differences: their error is of order h² |f| (1e-9 here).
        let h = 1e-5;
        let mut je = Matrix3::zeros();
        let mut jl = Matrix3::zeros();
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = h;
            // The true acceleration given the same specific force, at attitudes off by +-d.
            let at = |d: Vector3<f64>| {
                let truth = r * UnitQuaternion::from_scaled_axis(d);
                let a = earth_acceleration(&truth, &f, g);
                (a, truth.inverse_transform_vector(&a))
            };
            let ((ep, lp), (em, lm)) = (at(d), at(-d));
            je.set_column(k, &((ep - em) / (2.0 * h)));
            jl.set_column(k, &((lp - lm) / (2.0 * h)));
        }
        let p = Matrix3::new(4.0, 1.0, -0.5, 1.0, 3.0, 0.2, -0.5, 0.2, 2.0) * 1e-4;
        let s2 = 2.5e-3;
        let e = earth_acceleration_covariance(&r, &f, &p, s2);
        let l = linear_acceleration_covariance(&r, g, &p, s2);
        let tol = 1e-10;
        assert!(
            (e - (je * p * je.transpose() + Matrix3::identity() * s2))
                .abs()
                .max()
                < tol
        );
        assert!(
            (l - (jl * p * jl.transpose() + Matrix3::identity() * s2))
                .abs()
                .max()
                < tol
        );
        // The body-frame one ignores an error about the vertical.
        let up = r.inverse_transform_vector(&Vector3::z());
        let heading_only = up * up.transpose() * 1e-2;
        let l0 = linear_acceleration_covariance(&r, g, &heading_only, 0.0);
        assert!(l0.abs().max() < 1e-15, "{l0}");
    }
}
