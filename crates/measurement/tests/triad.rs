//! TRIAD and the tilt compass recover known rotations (property tests, f64 and f32).

mod common;

use common::{angle_between, q64, v};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use triaid_measurement::{
    Anchor, AttitudeObserver, ImuSample, Real, References, TiltCompass, Triad, TriadConfig,
};

/// Error bound for an attitude rebuilt from two vectors `angle` rad apart: each of the few
/// dozen rounding steps contributes about one epsilon, and the frame's second axis is divided
/// by `sin(angle)`, so 64 eps / sin(angle) bounds it with margin.
fn bound<T: Real>(angle: f64) -> f64 {
    64.0 * T::eps_f64() / angle.sin()
}

fn quat(w: f64, x: f64, y: f64, z: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(w, x, y, z))
}

/// Body-frame accelerometer and magnetometer readings at `nav_from_body` for the references.
fn readings(
    q: &UnitQuaternion<f64>,
    inclination: f64,
    declination: f64,
    g: f64,
    f: f64,
) -> (Vector3<f64>, Vector3<f64>, f64) {
    let r = References::<f64>::from_inclination_declination(inclination, declination);
    let a = q.inverse() * r.up.into_inner() * g;
    let m = q.inverse() * r.field.into_inner() * f;
    (a, m, r.up.angle(&r.field))
}

fn check_triad<T: Real>(
    q: UnitQuaternion<f64>,
    inclination: f64,
    declination: f64,
    anchor: Anchor,
) -> Result<(), TestCaseError> {
    let (a, m, angle) = readings(&q, inclination, declination, 9.81, 48.0);
    let config = TriadConfig::<T> {
        anchor,
        ..TriadConfig::default()
    };
    let refs = References::from_inclination_declination(T::lit(inclination), T::lit(declination));
    let triad = Triad::new(config, refs).unwrap();
    let s = triad.solve(&v::<T>(&a), &v::<T>(&m), 0.0).unwrap();
    let err = angle_between(&q64(&s.nav_from_body), &q);
    prop_assert!(
        err < bound::<T>(angle),
        "error {err} rad, bound {}",
        bound::<T>(angle)
    );
    // The observer interface gives the same attitude.
    let sample = ImuSample::new(0.0, Vector3::zeros(), v::<T>(&a), Some(v::<T>(&m)));
    let o = triad.observe(&sample).unwrap();
    prop_assert_eq!(o.nav_from_body, s.nav_from_body);
    Ok(())
}

fn check_compass<T: Real>(
    q: UnitQuaternion<f64>,
    inclination: f64,
    declination: f64,
) -> Result<(), TestCaseError> {
    let (a, m, angle) = readings(&q, inclination, declination, 9.81, 48.0);
    // Gimbal lock makes roll and yaw individually ill-defined (the rotation is still fine, but
    // the rounding error of the angles grows as 1/cos(pitch)).
    let pitch = triaid_measurement::EulerZyx::from_rotation(&q).pitch;
    prop_assume!(pitch.cos() > 0.05);
    let compass = TiltCompass::new(TriadConfig::<T>::default(), T::lit(declination)).unwrap();
    let sample = ImuSample::new(0.0, Vector3::zeros(), v::<T>(&a), Some(v::<T>(&m)));
    let o = compass.observe(&sample).unwrap();
    let err = angle_between(&q64(&o.nav_from_body), &q);
    let b = bound::<T>(angle) / pitch.cos();
    prop_assert!(err < b, "compass error {err} rad, bound {b}");
    // It equals the accelerometer-anchored TRIAD attitude, with the same covariance.
    let refs = References::from_inclination_declination(T::lit(inclination), T::lit(declination));
    let triad = Triad::new(TriadConfig::<T>::default(), refs).unwrap();
    let t = triad.observe(&sample).unwrap();
    prop_assert!(angle_between(&q64(&t.nav_from_body), &q64(&o.nav_from_body)) < 2.0 * b);
    prop_assert_eq!(t.covariance, o.covariance);
    Ok(())
}

fn unit_quat() -> impl Strategy<Value = UnitQuaternion<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-degenerate", |(w, x, y, z)| {
            w * w + x * x + y * y + z * z > 0.01
        })
        .prop_map(|(w, x, y, z)| quat(w, x, y, z))
}

/// Inclinations keep the field at least 10 deg from vertical (TRIAD needs two directions).
fn geometry() -> impl Strategy<Value = (f64, f64)> {
    (-80.0..80.0f64, -180.0..180.0f64).prop_map(|(i, d)| (i.to_radians(), d.to_radians()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn triad_recovers_rotation_f64(q in unit_quat(), (i, d) in geometry(), mag_anchor in any::<bool>()) {
        let anchor = if mag_anchor { Anchor::Magnetometer } else { Anchor::Accelerometer };
        check_triad::<f64>(q, i, d, anchor)?;
    }

    #[test]
    fn triad_recovers_rotation_f32(q in unit_quat(), (i, d) in geometry(), mag_anchor in any::<bool>()) {
        let anchor = if mag_anchor { Anchor::Magnetometer } else { Anchor::Accelerometer };
        check_triad::<f32>(q, i, d, anchor)?;
    }

    #[test]
    fn tilt_compass_recovers_rotation_f64(q in unit_quat(), (i, d) in geometry()) {
        check_compass::<f64>(q, i, d)?;
    }

    #[test]
    fn tilt_compass_recovers_rotation_f32(q in unit_quat(), (i, d) in geometry()) {
        check_compass::<f32>(q, i, d)?;
    }
}

#[test]
fn level_and_north_is_identity_and_angles_are_enu() {
    // Level, x east, y north: accel up, field north and down.
    let compass = TiltCompass::new(TriadConfig::<f64>::default(), 0.0).unwrap();
    let a = Vector3::new(0.0, 0.0, 9.81);
    let m = Vector3::new(0.0, 20.0, -40.0);
    let e = compass.angles(&a, &m, 0.0).unwrap();
    assert!(e.roll.abs() < 1e-15 && e.pitch.abs() < 1e-15 && e.yaw.abs() < 1e-15);
    // Body x pointing north (yaw +90 deg in ENU): the field is seen along body +x.
    let e = compass
        .angles(&a, &Vector3::new(20.0, 0.0, -40.0), 0.0)
        .unwrap();
    assert!((e.yaw - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
    // Upside down (roll 180 deg): eq. 2's atan(A_y/A_z) would say 0, atan2 says pi.
    let e = compass
        .angles(
            &Vector3::new(0.0, 0.0, -9.81),
            &Vector3::new(0.0, -20.0, 40.0),
            0.0,
        )
        .unwrap();
    assert!((e.roll.abs() - core::f64::consts::PI).abs() < 1e-12);
}
