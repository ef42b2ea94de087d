//! The gyro's delay ([`EskfConfig::gyro_delay`]): the reported attitude is the estimate
//! carried forward over the delay by the last bias-corrected rate, and nothing else changes.
//! Run beside the same filter without a delay on the same samples, every step's attitude is
//! the undelayed one times `Exp((w - b) delay)`, with the same bias and covariance; the first
//! sample and a sample without a gyro value carry nothing. A negative delay (a lead: a lagging
//! gyro's recording played backwards, `EskfConfig::play_backwards`) carries it back alike.

mod sim;

use nalgebra::Vector3;
use sim::{eskf_config, Sensors, Sim};
use triaid_filter::measurement::{so3, ImuSample};
use triaid_filter::{presets, AttitudeFilter, Eskf, EskfConfig, Variant};

#[test]
fn the_reported_attitude_is_the_estimate_carried_over_the_delay() {
    carried_over(presets::AH100B_GYRO_DELAY);
}

#[test]
fn a_lead_carries_the_estimate_back() {
    carried_over(-presets::AH100B_GYRO_DELAY);
}

fn carried_over(delay: f64) {
    let s = Sensors::default();
    let plain = eskf_config(Variant::Eskf, &s);
    let delayed = EskfConfig {
        gyro_delay: delay,
        ..plain
    };
    let (mut a, mut b) = (Eskf::new(plain).unwrap(), Eskf::new(delayed).unwrap());
    let mut sim = Sim::new(s, 7);
    let mut carried = 0;
    for k in 0..3000 {
        let mut sample = sim.advance().sample;
        // Every 500th sample without its gyro value (as a logger's missing row).
        if k % 500 == 499 {
            sample = ImuSample {
                gyro: None,
                ..sample
            };
        }
        // The first sample starts the filter: there is no rate before it to carry with.
        let started = b.nav_from_body().is_some();
        let (ra, rb) = (a.update(&sample).is_ok(), b.update(&sample).is_ok());
        assert_eq!(ra, rb, "step {k}");
        let (Some(qa), Some(qb)) = (a.nav_from_body(), b.nav_from_body()) else {
            continue;
        };
        // The state is the same: bias and covariance bit for bit.
        assert_eq!(a.gyro_bias(), b.gyro_bias(), "step {k}");
        assert_eq!(a.attitude_covariance(), b.attitude_covariance(), "step {k}");
        let w = match (sample.gyro, b.status().gyro_health.is_faulted(), started) {
            (Some(w), false, true) => w - b.gyro_bias().unwrap(),
            _ => Vector3::zeros(),
        };
        let want = qa * so3::exp(&(w * delay));
        assert!(
            want.angle_to(&qb) < 1e-12,
            "step {k}: {}",
            want.angle_to(&qb)
        );
        if w != Vector3::zeros() {
            carried += 1;
            assert!(qa.angle_to(&qb) > 0.0, "step {k}");
        } else {
            assert_eq!(qa, qb, "step {k}");
        }
    }
    assert!(carried > 2900, "{carried}");
}

#[test]
fn a_gyro_delay_beyond_a_second_either_way_is_refused() {
    for d in [-1.5, 1.5, f64::NAN, f64::INFINITY] {
        let c = EskfConfig {
            gyro_delay: d,
            ..presets::eskf::<f64>()
        };
        assert!(Eskf::new(c).is_err(), "{d}");
    }
}

#[test]
fn a_magnetometer_delay_beyond_a_second_either_way_is_refused() {
    for d in [-1.5, 1.5, f64::NAN, f64::INFINITY] {
        let c = EskfConfig {
            mag_delay: d,
            ..presets::eskf::<f64>()
        };
        let err = Eskf::new(c).unwrap_err().to_string();
        assert!(err.contains("mag_delay"), "{d}: {err}");
    }
    for d in [-0.02, 0.0, 0.0096] {
        let c = EskfConfig {
            mag_delay: d,
            ..presets::eskf::<f64>()
        };
        assert!(Eskf::new(c).is_ok(), "{d}");
    }
}
