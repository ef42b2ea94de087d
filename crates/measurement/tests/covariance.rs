//! The TRIAD covariance (eq. 15 with `|w1 x w2|²`) and the TRIAID covariance (eq. 14, plus the
//! cross-covariance of consecutive increments) against Monte-Carlo estimates.
//!
//! With N draws the sample covariance has a relative standard error of about sqrt(2/N) per
//! entry (1 % at N = 20 000); the first-order formulas neglect terms of relative size sigma
//! (< 1 % at the noise used here). The 5 % bound therefore has a wide margin, while a
//! wrong denominator (`|w1 + w2|²`) misses it by far, as the last test shows.

mod common;

use common::{
    normal3, q64, random_rotation, rel_frobenius, sample_cov, sample_cross_cov, v, vector_at_angle,
};
use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use triaid_measurement::{
    so3, triad_covariance, Anchor, ImuSample, IncrementSource, Real, References, Triad,
    TriadConfig, Triaid, TriaidConfig, VectorNoise,
};

const DRAWS: usize = 20_000;
const TOLERANCE: f64 = 0.05;
/// Angular noise of the accelerometer and magnetometer directions, rad per axis.
const SIGMA_ACCEL: f64 = 2e-3;
const SIGMA_MAG: f64 = 5e-3;
const G: f64 = 9.81;
const F: f64 = 50.0;

fn config<T: Real>(anchor: Anchor) -> TriadConfig<T> {
    TriadConfig {
        anchor,
        min_angle: T::lit(1f64.to_radians()),
        accel_noise: VectorNoise::white(T::lit(SIGMA_ACCEL * G)),
        mag_noise: VectorNoise::white(T::lit(SIGMA_MAG * F)),
    }
}

/// Adds isotropic noise whose angular std per perpendicular axis is `sigma`.
fn noisy(rng: &mut StdRng, x: &Vector3<f64>, sigma: f64) -> Vector3<f64> {
    x + normal3(rng) * (sigma * x.norm())
}

fn formula(anchor: Anchor, a: &Vector3<f64>, m: &Vector3<f64>) -> Matrix3<f64> {
    let (ua, um) = (Unit::new_normalize(*a), Unit::new_normalize(*m));
    match anchor {
        Anchor::Accelerometer => triad_covariance(&ua, &um, SIGMA_ACCEL, SIGMA_MAG),
        Anchor::Magnetometer => triad_covariance(&um, &ua, SIGMA_MAG, SIGMA_ACCEL),
    }
}

/// Body-frame readings for an attitude, with the field at `angle` from up.
fn scene(rng: &mut StdRng, angle: f64) -> (References<f64>, UnitQuaternion<f64>) {
    let field = vector_at_angle(rng, &Vector3::z(), angle);
    (References::from_field(field).unwrap(), random_rotation(rng))
}

/// In `T`: the rounding error of f32 (about 1e-6 rad per TRIAD) is far below the noise
/// (2e-3 rad), so the same tolerance applies to both types.
fn triad_case<T: Real>(anchor: Anchor, angle_deg: f64, seed: u64) -> f64 {
    let mut rng = StdRng::seed_from_u64(seed);
    let (refs, q) = scene(&mut rng, angle_deg.to_radians());
    let refs_t = References::<T> {
        up: Unit::new_normalize(v::<T>(&refs.up)),
        field: Unit::new_normalize(v::<T>(&refs.field)),
    };
    let triad = Triad::new(config::<T>(anchor), refs_t).unwrap();
    let a = q.inverse() * refs.up.into_inner() * G;
    let m = q.inverse() * refs.field.into_inner() * F;
    let errors: Vec<_> = (0..DRAWS)
        .map(|_| {
            let (na, nm) = (
                noisy(&mut rng, &a, SIGMA_ACCEL),
                noisy(&mut rng, &m, SIGMA_MAG),
            );
            let s = triad.solve(&v::<T>(&na), &v::<T>(&nm), 0.0).unwrap();
            // q_est = q_true Exp(delta)
            so3::log(&(q.inverse() * q64(&s.nav_from_body)))
        })
        .collect();
    rel_frobenius(&sample_cov(&errors), &formula(anchor, &a, &m))
}

#[test]
fn triad_covariance_matches_monte_carlo() {
    for (i, angle) in [30.0, 90.0, 150.0, 62.0].into_iter().enumerate() {
        for anchor in [Anchor::Accelerometer, Anchor::Magnetometer] {
            let e = triad_case::<f64>(anchor, angle, 100 + i as u64);
            assert!(
                e < TOLERANCE,
                "{anchor:?} at {angle} deg: relative error {e:.4}"
            );
            let e = triad_case::<f32>(anchor, angle, 300 + i as u64);
            assert!(
                e < TOLERANCE,
                "f32, {anchor:?} at {angle} deg: relative error {e:.4}"
            );
        }
    }
}

#[test]
fn printed_denominator_fails_monte_carlo() {
    // The paper's |w1 + w2|² denominator, at 30 deg between the vectors (near 150 deg the two
    // denominators happen to be close: 2 + 2 cos 150° = 0.27 against sin² 150° = 0.25).
    let mut rng = StdRng::seed_from_u64(7);
    let (refs, q) = scene(&mut rng, 30f64.to_radians());
    let a = (q.inverse() * refs.up.into_inner()).normalize();
    let m = (q.inverse() * refs.field.into_inner()).normalize();
    let right = formula(Anchor::Accelerometer, &a, &m);
    let wrong_k = 1.0 / (a + m).norm_squared();
    let (v1, v2) = (SIGMA_ACCEL * SIGMA_ACCEL, SIGMA_MAG * SIGMA_MAG);
    let sym = a * m.transpose() + m * a.transpose();
    let wrong = Matrix3::identity() * v1
        + (sym * (v1 * a.dot(&m)) + a * a.transpose() * (v2 - v1)) * wrong_k;
    let e = rel_frobenius(&wrong, &right);
    assert!(e > 10.0 * TOLERANCE, "printed form off by only {e}");
    // ... while the corrected form passes at this geometry.
    assert!(triad_case::<f64>(Anchor::Accelerometer, 30.0, 7) < TOLERANCE);
}

/// Three consecutive attitudes with increments of a few degrees; noisy frames at each.
fn triaid_case(anchor: Anchor, angle_deg: f64, seed: u64) -> (f64, f64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let (refs, q0) = scene(&mut rng, angle_deg.to_radians());
    let d1 = Vector3::new(0.03, -0.05, 0.04);
    let d2 = Vector3::new(-0.02, 0.06, 0.01);
    let q1 = q0 * so3::exp(&d1);
    let q2 = q1 * so3::exp(&d2);
    let body = |q: &UnitQuaternion<f64>| {
        (
            q.inverse() * refs.up.into_inner() * G,
            q.inverse() * refs.field.into_inner() * F,
        )
    };
    let frames = [body(&q0), body(&q1), body(&q2)];
    let cfg = TriaidConfig {
        triad: config(anchor),
        ..TriaidConfig::default()
    };
    let mut e1s = Vec::with_capacity(DRAWS);
    let mut e2s = Vec::with_capacity(DRAWS);
    let mut nominal = None;
    for _ in 0..DRAWS {
        let mut src = Triaid::new(cfg).unwrap();
        let mut incs = Vec::new();
        for (k, (a, m)) in frames.iter().enumerate() {
            let s = ImuSample::new(
                0.01 * k as f64,
                Vector3::zeros(),
                noisy(&mut rng, a, SIGMA_ACCEL),
                Some(noisy(&mut rng, m, SIGMA_MAG)),
            );
            if let Some(inc) = src.push(&s).unwrap() {
                incs.push(inc);
            }
        }
        // Exp(measured) = Exp(true) Exp(eps)
        e1s.push(so3::log(
            &(so3::exp(&d1).inverse() * so3::exp(&incs[0].dtheta)),
        ));
        e2s.push(so3::log(
            &(so3::exp(&d2).inverse() * so3::exp(&incs[1].dtheta)),
        ));
        nominal.get_or_insert(incs);
    }
    // The formulas evaluated at the true vectors.
    let p = |k: usize| formula(anchor, &frames[k].0, &frames[k].1);
    let da1 = so3::exp(&d1).to_rotation_matrix().into_inner().transpose();
    let da2 = so3::exp(&d2).to_rotation_matrix().into_inner().transpose();
    let cov1 = p(1) + da1 * p(0) * da1.transpose();
    let cross = -(p(1) * da2.transpose());
    // The increments themselves report (at their noisy vectors) nearly the same matrices.
    let incs = nominal.unwrap();
    assert!(rel_frobenius(&incs[0].covariance, &cov1) < 0.05);
    assert!(rel_frobenius(&incs[1].cross_covariance_with_previous(), &cross) < 0.05);
    (
        rel_frobenius(&sample_cov(&e1s), &cov1),
        rel_frobenius(&sample_cross_cov(&e1s, &e2s), &cross),
    )
}

#[test]
fn triaid_covariance_and_cross_covariance_match_monte_carlo() {
    for (i, angle) in [30.0, 90.0, 150.0].into_iter().enumerate() {
        for anchor in [Anchor::Accelerometer, Anchor::Magnetometer] {
            let (cov, cross) = triaid_case(anchor, angle, 200 + i as u64);
            assert!(
                cov < TOLERANCE,
                "{anchor:?} at {angle} deg: covariance error {cov:.4}"
            );
            assert!(
                cross < TOLERANCE,
                "{anchor:?} at {angle} deg: cross-covariance error {cross:.4}"
            );
        }
    }
}
