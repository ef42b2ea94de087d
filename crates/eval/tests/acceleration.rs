//! The body's acceleration, gravity removed, from an attitude filter: on the demo's simulated
//! AH100B flight (a take-off run and a coordinated turn), `eskf`'s earth acceleration
//! (`triaid_measurement::earth_acceleration` with its attitude and the site's normal gravity)
//! against the flight's true acceleration, and its covariance
//! (`earth_acceleration_covariance` with the reported attitude covariance) against those
//! errors.

use nalgebra::Vector3;
use triaid_eval::demo::{demo_filter, demo_records, demo_scenario};
use triaid_filter::presets::ACCEL_RESIDUAL_BIAS;
use triaid_measurement::{earth_acceleration, earth_acceleration_covariance};
use triaid_sensors::params::Adxl345;

/// Root mean square of a sum of squares over `n` samples.
fn rms(sum_sq: f64, n: usize) -> f64 {
    (sum_sq / n as f64).sqrt()
}

#[test]
fn the_earth_acceleration_of_the_demo_flight_matches_its_truth_and_its_covariance() {
    let scenario = demo_scenario();
    let g = scenario.environment.gravity;
    let records = demo_records().unwrap();
    let mut f = demo_filter("eskf").unwrap();
    // The accelerometer's error per axis: its white noise at the module's 100 Hz (the
    // ADXL345's density over the ODR/2 bandwidth, the larger z figure) and the residual bias
    // of the module's calibration (3 mg, which the filter's reported tilt holds too).
    let density = Adxl345::accel().noise_density.unwrap().max();
    let accel_var = density * density * 50.0 + ACCEL_RESIDUAL_BIAS * ACCEL_RESIDUAL_BIAS;
    let (mut n, mut nees) = (0usize, 0.0);
    // Sums of squares: the error, the error with the true attitude (the sensor's share), the
    // attitude error's bound |f| θ, and the truth.
    let (mut err, mut sensor, mut attitude, mut truth_sq) = (0.0, 0.0, 0.0, 0.0);
    let mut per_axis = Vector3::zeros();
    for r in &records {
        f.update(&r.sample).unwrap();
        let (Some(q), Some(p), Some(qt), Some(true)) = (
            f.nav_from_body(),
            f.attitude_covariance(),
            r.truth,
            r.moving,
        ) else {
            continue;
        };
        let truth = scenario.trajectory.state(r.sample.t).linear_accel;
        let e = earth_acceleration(&q, &r.sample.accel, g) - truth;
        let c = earth_acceleration_covariance(&q, &r.sample.accel, &p, accel_var);
        nees += (e.transpose() * c.try_inverse().unwrap() * e)[(0, 0)] / 3.0;
        err += e.norm_squared();
        per_axis += e.component_mul(&e);
        sensor += (earth_acceleration(&qt, &r.sample.accel, g) - truth).norm_squared();
        attitude += (r.sample.accel.norm() * qt.angle_to(&q)).powi(2);
        truth_sq += truth.norm_squared();
        n += 1;
    }
    let ratio = nees / n as f64;
    let (err, sensor, attitude) = (rms(err, n), rms(sensor, n), rms(attitude, n));
    eprintln!(
        "{n} moving samples: error rms {err:.3} m/s² (per axis {:.3?}; the true acceleration's \
         rms {:.2}), with the true attitude {sensor:.3}, |f| x attitude error {attitude:.3}; \
         error² / covariance {ratio:.2}",
        (per_axis / n as f64).map(f64::sqrt),
        rms(truth_sq, n)
    );
    assert!(n > 5000);
    // The error is the sensor's (the same with the true attitude) plus `(R - R_true) f`,
    // whose length is at most |f| times the attitude error angle: so its rms is within the
    // sum of the two rms (the triangle inequality), whatever their correlation.
    assert!(err <= sensor + attitude, "{err} > {sensor} + {attitude}");
    // Errors and reported covariance agree: the mean normalised squared error per axis is
    // within [0.5, 2] (the bound issue #10 sets for an honest covariance).
    assert!(
        (0.5..=2.0).contains(&ratio),
        "error² / covariance {ratio:.2}"
    );
}
