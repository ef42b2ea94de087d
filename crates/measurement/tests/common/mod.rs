//! Helpers shared by the measurement tests.
#![allow(dead_code)]

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use triaid_measurement::{so3, Real};

/// A uniformly distributed random rotation (normalised 4-D Gaussian).
pub fn random_rotation<R: Rng>(rng: &mut R) -> UnitQuaternion<f64> {
    let g = |rng: &mut R| rng.sample::<f64, _>(StandardNormal);
    UnitQuaternion::new_normalize(Quaternion::new(g(rng), g(rng), g(rng), g(rng)))
}

/// A standard normal 3-vector.
pub fn normal3<R: Rng>(rng: &mut R) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// Converts an f64 vector into `T`.
pub fn v<T: Real>(x: &Vector3<f64>) -> Vector3<T> {
    x.map(T::lit)
}

/// Converts a `T` quaternion into f64.
pub fn q64<T: Real>(q: &UnitQuaternion<T>) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(
        q.w.to_f64(),
        q.i.to_f64(),
        q.j.to_f64(),
        q.k.to_f64(),
    ))
}

/// Angle (rad) of the rotation between two orientations.
pub fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    so3::log(&(a.inverse() * b)).norm()
}

/// Sample covariance of zero-mean-assumed vectors (mean removed).
pub fn sample_cov(xs: &[Vector3<f64>]) -> Matrix3<f64> {
    sample_cross_cov(xs, xs)
}

/// Sample cross-covariance `E[(x - mx)(y - my)^T]`.
pub fn sample_cross_cov(xs: &[Vector3<f64>], ys: &[Vector3<f64>]) -> Matrix3<f64> {
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<Vector3<f64>>() / n;
    let my = ys.iter().sum::<Vector3<f64>>() / n;
    xs.iter()
        .zip(ys)
        .map(|(x, y)| (x - mx) * (y - my).transpose())
        .sum::<Matrix3<f64>>()
        / (n - 1.0)
}

/// Relative Frobenius error `|a - b| / |b|`.
pub fn rel_frobenius(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

/// A unit vector at `angle` (rad) from `w1`, in a random direction around it.
pub fn vector_at_angle<R: Rng>(rng: &mut R, w1: &Vector3<f64>, angle: f64) -> Vector3<f64> {
    let mut p = normal3(rng);
    p -= w1 * w1.dot(&p);
    let p = p.normalize();
    w1 * angle.cos() + p * angle.sin()
}
