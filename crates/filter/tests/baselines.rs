//! Every variant holds a noise-free, static, non-identity attitude exactly (an observation
//! equal to the prediction changes nothing), and tracks a noisy moving simulation.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use sim::{inclination_error, Sensors, Sim};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{AttitudeFilter, Variant};

#[test]
fn every_variant_holds_a_consistent_static_attitude() {
    // With the factor-2 error of the original Madgwick code the magnetic reference would be
    // wrong, the gradient would not vanish here and the estimate would move.
    let q = UnitQuaternion::from_euler_angles(-0.6, 0.3, -2.4);
    let dip = 68f64.to_radians();
    let field = Vector3::new(0.0, dip.cos(), -dip.sin()) * 45.0;
    for v in Variant::ALL {
        let mut f = v.build::<f64>().unwrap();
        for k in 0..2000 {
            let s = ImuSample::new(
                k as f64 * 0.01,
                Vector3::zeros(),
                q.inverse_transform_vector(&Vector3::z()) * 9.81,
                Some(q.inverse_transform_vector(&field)),
            );
            f.update(&s).unwrap();
        }
        // A filter without a magnetometer holds its tilt (its heading is its own): the angle
        // between the body-frame up directions (by atan2, exact near 0 where the acos of the
        // inclination metric is not).
        let est = f.nav_from_body().unwrap();
        let err = if f.uses_magnetometer() {
            est.angle_to(&q)
        } else {
            let (a, b) = (
                est.inverse_transform_vector(&Vector3::z()),
                q.inverse_transform_vector(&Vector3::z()),
            );
            a.cross(&b).norm().atan2(a.dot(&b))
        };
        assert!(err < 1e-9, "{v}: moved by {err} rad");
    }
}

#[test]
fn gyro_aided_variants_track_a_moving_simulation() {
    // Inclination RMS over 60 s of smooth motion. The bound is three times the error of TRIAD's
    // tilt per sample (accelerometer noise 0.05 m/s² over 9.81 m/s², per axis, two axes),
    // which any filter that uses the gyro must beat.
    let s = Sensors {
        bias: Vector3::new(0.2, -0.1, 0.15) * 1f64.to_radians(),
        ..Sensors::default()
    };
    let triad_tilt = (2.0f64).sqrt() * s.accel_std / s.g;
    for v in [
        Variant::Gyro,
        Variant::Madgwick,
        Variant::Mahony,
        Variant::Eskf,
        Variant::EskfGyroTriaid,
        Variant::EskfGyroVector,
        Variant::Eskf6d,
    ] {
        let mut sim = Sim::new(s, 21);
        let mut f = v.build::<f64>().unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut sum, mut n) = (0.0, 0);
        while sim.advance_time() < 60.0 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
            if v != Variant::Gyro || st.sample.t < 10.0 {
                sum += inclination_error(&f.nav_from_body().unwrap(), &st.truth).powi(2);
                n += 1;
            }
        }
        let rms = (sum / n as f64).sqrt();
        assert!(
            rms < 3.0 * triad_tilt,
            "{v}: inclination RMS {} deg",
            rms.to_degrees()
        );
    }
}
