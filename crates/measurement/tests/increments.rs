//! TRIAID and gyro increments on noise-free simulated rotation.

mod common;

use common::{normal3, random_rotation, v};
use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use triaid_measurement::{
    so3, EndpointNoise, GyroConfig, GyroIncrements, GyroIntegration, ImuSample, IncrementSource,
    Real, References, Triaid, TriaidConfig, TriaidExtraction,
};

const G: f64 = 9.81;
const F: f64 = 50.0;
const DT: f64 = 0.01;

/// Noise-free sample at `nav_from_body` with rate `omega`.
fn sample<T: Real>(
    k: usize,
    q: &UnitQuaternion<f64>,
    omega: &Vector3<f64>,
    refs: &References<f64>,
) -> ImuSample<T> {
    ImuSample::new(
        k as f64 * DT,
        v::<T>(omega),
        v::<T>(&(q.inverse() * refs.up.into_inner() * G)),
        Some(v::<T>(&(q.inverse() * refs.field.into_inner() * F))),
    )
}

/// Error bound of one exact TRIAID increment in `T`: each frame is exact to a few dozen
/// epsilon divided by sin(angle between the vectors) (see the TRIAD test), and an increment
/// combines two frames.
fn bound<T: Real>(angle: f64) -> f64 {
    2.0 * 64.0 * T::eps_f64() / angle.sin()
}

fn exact_increments_equal_truth<T: Real>(tolerance: f64) {
    let mut rng = StdRng::seed_from_u64(1);
    let refs = References::<f64>::from_inclination_declination(62f64.to_radians(), -0.17);
    let mut q = random_rotation(&mut rng);
    let mut src = Triaid::<T>::new(TriaidConfig::default()).unwrap();
    assert!(src
        .push(&sample(0, &q, &Vector3::zeros(), &refs))
        .unwrap()
        .is_none());
    let mut worst: f64 = 0.0;
    for k in 1..2000 {
        // Random increments up to about 10 deg.
        let d = normal3(&mut rng) * 0.1;
        q *= so3::exp(&d);
        let inc = src.push(&sample(k, &q, &(d / DT), &refs)).unwrap().unwrap();
        let e = (inc.dtheta.map(|x| x.to_f64()) - d).norm();
        worst = worst.max(e);
        assert!((inc.dt.to_f64() - DT).abs() < 1e-6);
    }
    assert!(
        worst < tolerance,
        "worst increment error {worst:e} rad, tolerance {tolerance:e}"
    );
}

#[test]
fn exact_triaid_increments_equal_truth_f64() {
    // The bound; the derived one is far tighter.
    exact_increments_equal_truth::<f64>(1e-9f64.min(bound::<f64>(62f64.to_radians())));
}

#[test]
fn exact_triaid_increments_equal_truth_f32() {
    exact_increments_equal_truth::<f32>(bound::<f32>(62f64.to_radians()));
}

/// The endpoint terms, computed on demand, are those of the two frames the increment joins:
/// `P_{n-1}`, `P_n`, `dA_n = M_n M_{n-1}ᵀ`, and eq. 14 is `P_n + dA_n P_{n-1} dA_nᵀ`.
fn endpoint_terms_are_the_frames<T: Real>() {
    let mut rng = StdRng::seed_from_u64(7);
    let refs = References::<f64>::from_inclination_declination(62f64.to_radians(), -0.17);
    let mut q = random_rotation(&mut rng);
    let mut src = Triaid::<T>::new(TriaidConfig::default()).unwrap();
    src.push(&sample(0, &q, &Vector3::zeros(), &refs)).unwrap();
    let tolerance = T::lit(64.0 * T::eps_f64());
    let close =
        |a: &nalgebra::Matrix3<T>, b: &nalgebra::Matrix3<T>| (a - b).norm() <= tolerance * b.norm();
    for k in 1..200 {
        let d = normal3(&mut rng) * 0.1;
        q *= so3::exp(&d);
        let start = *src.last_frame().unwrap().1;
        let inc = src.push(&sample(k, &q, &(d / DT), &refs)).unwrap().unwrap();
        let end = *src.last_frame().unwrap().1;
        let e = inc.endpoints.unwrap();
        assert_eq!(e, EndpointNoise::new(&start, &end));
        assert_eq!(e.end_covariance(), end.covariance());
        let da = end.matrix * start.matrix.transpose();
        assert!(close(&e.end_from_start(), &da));
        assert!(close(&e.start_covariance(), &start.covariance()), "{k}");
        let eq14 = end.covariance() + da * start.covariance() * da.transpose();
        assert!(close(&inc.covariance, &eq14), "{k}");
        let cross = -(start.covariance() * da.transpose());
        assert!(close(&inc.cross_covariance_with_previous(), &cross), "{k}");
    }
}

#[test]
fn endpoint_terms_are_the_frames_f64() {
    endpoint_terms_are_the_frames::<f64>();
}

#[test]
fn endpoint_terms_are_the_frames_f32() {
    endpoint_terms_are_the_frames::<f32>();
}

fn same_sign_as_gyro<T: Real>() {
    // Constant body rate about a fixed body axis: q(t) = q0 Exp(omega t), so the true
    // increment is exactly omega dt, which every gyro rule gives (the coning term of
    // parallel increments is zero).
    let refs = References::<f64>::from_inclination_declination(0.9, 0.2);
    let q0 = random_rotation(&mut StdRng::seed_from_u64(2));
    let omega = Vector3::new(0.4, -1.1, 0.7);
    for rule in [
        GyroIntegration::Rectangular,
        GyroIntegration::Trapezoidal,
        GyroIntegration::Coning,
    ] {
        let mut gyro = GyroIncrements::<T>::new(GyroConfig {
            integration: rule,
            ..GyroConfig::default()
        })
        .unwrap();
        let mut triaid = Triaid::<T>::new(TriaidConfig::default()).unwrap();
        for k in 0..200 {
            let q = q0 * so3::exp(&(omega * (k as f64 * DT)));
            let s = sample::<T>(k, &q, &omega, &refs);
            let (g, t) = (gyro.push(&s).unwrap(), triaid.push(&s).unwrap());
            if k == 0 {
                assert!(g.is_none() && t.is_none());
                continue;
            }
            let (g, t) = (g.unwrap(), t.unwrap());
            let diff = (g.dtheta - t.dtheta).map(|x| x.to_f64()).norm();
            let b = bound::<T>(refs.up.angle(&refs.field)) + 4.0 * T::eps_f64() * omega.norm() * DT;
            assert!(diff < b, "gyro and TRIAID differ by {diff:e} at k = {k}");
            assert!(g.dtheta.map(|x| x.to_f64()).dot(&omega) > 0.0);
        }
    }
}

#[test]
fn triaid_has_the_gyro_sign_convention_f64() {
    same_sign_as_gyro::<f64>();
}

#[test]
fn triaid_has_the_gyro_sign_convention_f32() {
    same_sign_as_gyro::<f32>();
}

/// The paper's Fig. 3 scenario: the increment grows by 0.01 deg per sample up to 5 deg,
/// about a fixed body axis off the coordinate axes. Returns (increment, exact error, paper
/// error) per sample, in rad.
fn paper_ramp() -> Vec<(f64, f64, f64)> {
    let refs = References::<f64>::from_inclination_declination(62f64.to_radians(), 0.0);
    let axis = Vector3::new(1.0, 2.0, -1.5).normalize();
    let mut q = random_rotation(&mut StdRng::seed_from_u64(3));
    let cfg = |extraction| TriaidConfig {
        extraction,
        ..TriaidConfig::default()
    };
    let mut exact = Triaid::<f64>::new(cfg(TriaidExtraction::Exact)).unwrap();
    let mut paper = Triaid::<f64>::new(cfg(TriaidExtraction::PaperSmallAngle)).unwrap();
    let s0 = sample(0, &q, &Vector3::zeros(), &refs);
    exact.push(&s0).unwrap();
    paper.push(&s0).unwrap();
    (1..=500)
        .map(|k| {
            let d = axis * (0.01 * k as f64).to_radians();
            q *= so3::exp(&d);
            let s = sample(k, &q, &(d / DT), &refs);
            let e = exact.push(&s).unwrap().unwrap().dtheta;
            let p = paper.push(&s).unwrap().unwrap().dtheta;
            (d.norm(), (e - d).norm(), (p - d).norm())
        })
        .collect()
}

#[test]
fn paper_extraction_error_grows_with_increment_and_exact_has_none() {
    let ramp = paper_ramp();
    assert!(
        ramp.iter().all(|r| r.1 < 1e-12),
        "the exact extraction is exact"
    );
    // Second-order theory: Euler angles of Exp(theta) differ from theta by a term quadratic
    // in |theta|, so doubling the increment multiplies the error by about 4 (the paper
    // describes the growth as proportional).
    let at = |deg: f64| {
        ramp.iter()
            .find(|r| (r.0.to_degrees() - deg).abs() < 1e-9)
            .unwrap()
            .2
    };
    let (e1, e2, e4) = (at(1.25), at(2.5), at(5.0));
    assert!(e1 > 0.0 && e2 > e1 && e4 > e2);
    for ratio in [e2 / e1, e4 / e2] {
        assert!(
            (ratio - 4.0).abs() < 0.2,
            "error ratio for a doubled increment: {ratio}"
        );
    }
    // Monotonic over the whole ramp.
    assert!(ramp.windows(2).all(|w| w[1].2 > w[0].2));
}

/// Classic coning: the body's rotation vector has a constant angle `alpha` about an axis that
/// turns in the body's x-y plane at `rate` rad/s: `q(t) = Exp(alpha (cos rate t, sin rate t, 0))`.
fn coning_attitude(t: f64, alpha: f64, rate: f64) -> UnitQuaternion<f64> {
    so3::exp(&(Vector3::new((rate * t).cos(), (rate * t).sin(), 0.0) * alpha))
}

/// The body rate of [`coning_attitude`] at `t`, rad/s: `2 Im(q⁻¹ dq/dt)`, the derivative by
/// central differences (step 1e-5 s: relative error about 1e-10).
fn coning_rate(t: f64, alpha: f64, rate: f64) -> Vector3<f64> {
    let h = 1e-5;
    let q = coning_attitude(t, alpha, rate).into_inner();
    let dq = (coning_attitude(t + h, alpha, rate).into_inner()
        - coning_attitude(t - h, alpha, rate).into_inner())
        / (2.0 * h);
    (q.conjugate() * dq).imag() * 2.0
}

/// Attitude error, rad, after integrating `seconds` of coning at 100 Hz from the true start
/// with `rule`; `integrated`: each sample is the rate's mean over its interval (an
/// integrating gyro, or one whose output is averaged to its rate), else the rate at the
/// interval's end.
fn coning_drift(rule: GyroIntegration, integrated: bool, seconds: f64) -> f64 {
    let (alpha, rate) = (0.1, 2.0 * std::f64::consts::PI * 2.0);
    let mut gyro = GyroIncrements::<f64>::new(GyroConfig {
        integration: rule,
        ..GyroConfig::default()
    })
    .unwrap();
    let refs = References::<f64>::from_inclination_declination(0.9, 0.2);
    let mut q = coning_attitude(0.0, alpha, rate);
    let n = (seconds / DT).round() as usize;
    for k in 0..=n {
        let t = k as f64 * DT;
        let w = if integrated && k > 0 {
            // Simpson's rule over the interval, 64 panels.
            let m = 64;
            let h = DT / m as f64;
            (0..=m)
                .map(|i| {
                    let c = if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    coning_rate(t - DT + i as f64 * h, alpha, rate) * c
                })
                .sum::<Vector3<f64>>()
                * (h / 3.0)
                / DT
        } else {
            coning_rate(t, alpha, rate)
        };
        let s = sample::<f64>(k, &coning_attitude(t, alpha, rate), &w, &refs);
        if let Some(inc) = gyro.push(&s).unwrap() {
            q *= so3::exp(&inc.dtheta);
        }
    }
    q.angle_to(&coning_attitude(n as f64 * DT, alpha, rate))
}

/// The coning drift: without the term, integrating the mean rates of each interval (an
/// integrating gyro, or one whose output is averaged to its rate) drifts as the closed form
/// `W sin²(a) (1 - sin(W dt) / (W dt)) / 2` rad/s says (to 2 %: the rest is of higher order
/// in `W dt` and the non-drifting part of the error); the two-sample term cancels its leading
/// `(W dt)²` part, so what is left is smaller by at least that factor (`W dt` = 0.126 here).
/// With the rate sampled at the interval's end instead, the term costs nothing.
#[test]
fn the_coning_term_takes_out_the_coning_drift() {
    let (alpha, rate, seconds) = (0.1f64, 2.0 * std::f64::consts::PI * 2.0, 10.0);
    let x = rate * DT;
    let closed_form = rate * alpha.sin().powi(2) * (1.0 - x.sin() / x) / 2.0 * seconds;
    let rect = coning_drift(GyroIntegration::Rectangular, true, seconds);
    let con = coning_drift(GyroIntegration::Coning, true, seconds);
    println!("coning drift over {seconds} s: closed form {closed_form:e}, rectangular {rect:e}, with the term {con:e} rad");
    assert!(
        (rect - closed_form).abs() < 0.02 * closed_form,
        "{rect:e} vs {closed_form:e}"
    );
    assert!(con < rect * x * x, "{con:e} vs {rect:e}");
    let rect_end = coning_drift(GyroIntegration::Rectangular, false, seconds);
    let con_end = coning_drift(GyroIntegration::Coning, false, seconds);
    assert!(con_end <= rect_end, "{con_end:e} vs {rect_end:e}");
}
