//! The gyro drift test on simulated data (`eskf`, whose default has it): a bias that steps
//! while the sensor turns about the vertical (no rest to learn it at, and the gravity
//! observation blind to it) is found by the heading the gyro carries against the
//! magnetometer's, and the filter learns the new bias from it; while the sensor tumbles, where
//! the gravity observation sees the step, the test leaves it alone; on clean runs it finds
//! nothing.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use sim::{attitude_error, eskf_config, Sensors, Sim};
use triaid_filter::eskf::{block, DriftTestConfig, EskfConfig, BIAS};
use triaid_filter::{AttitudeFilter, Eskf, Variant};

/// The `eskf` variant with the drift test on (its defaults).
fn with_drift(s: &Sensors) -> EskfConfig<f64> {
    let mut c = eskf_config(Variant::Eskf, s);
    c.gyro_fault.as_mut().unwrap().drift = Some(DriftTestConfig::default());
    c
}

fn without_drift(s: &Sensors) -> EskfConfig<f64> {
    let mut c = eskf_config(Variant::Eskf, s);
    c.gyro_fault.as_mut().unwrap().drift = None;
    c
}

/// At rest for the first 10 s (the filter learns the bias), then moving.
fn rest_then_moving(t: f64) -> f64 {
    ((t - 10.0) / 2.0).clamp(0.0, 1.0)
}

/// Turns about the vertical (up to 0.6 rad/s) with a little tilting, starting level: the
/// body's up stays within a few degrees of its z axis, so a bias about z is one about the
/// vertical, which the gravity observation does not see.
fn turning(t: f64) -> Vector3<f64> {
    Vector3::new(
        0.05 * (0.7 * t).sin(),
        0.05 * (0.9 * t + 1.0).sin(),
        0.6 * (0.35 * t + 0.5).sin(),
    )
}

struct Outcome {
    /// Time of the first detection, s.
    first_detection: Option<f64>,
    detections: u32,
    /// The bias error about the body z axis at the end, and its reported standard
    /// deviation, rad/s.
    bias_error: f64,
    bias_sd: f64,
    /// RMS heading error (about the nav vertical) over the last `TAIL` s, rad.
    heading_rms: f64,
}

const TAIL: f64 = 20.0;

fn run(
    config: EskfConfig<f64>,
    s: Sensors,
    seed: u64,
    turn: bool,
    duration: f64,
    step_at: f64,
) -> Outcome {
    let step = Vector3::new(0.0, 0.0, 1f64.to_radians());
    let mut sim = Sim::new(s, seed);
    sim.envelope = rest_then_moving;
    if turn {
        sim = sim.starting_at(UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0));
        sim.rate = Some(turning);
    }
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut first_detection = None;
    let (mut sum, mut n) = (0.0, 0usize);
    while sim.advance_time() < duration {
        let mut st = sim.advance();
        if st.sample.t >= step_at {
            st.sample.gyro = st.sample.gyro.map(|w| w + step);
        }
        f.update(&st.sample).unwrap();
        if first_detection.is_none() && f.gyro_drift_detections().unwrap_or(0) > 0 {
            first_detection = Some(st.sample.t);
        }
        if st.sample.t >= duration - TAIL {
            // The error's vertical component in the nav frame.
            let e = attitude_error(&f.nav_from_body().unwrap(), &st.truth);
            let up = st.truth.transform_vector(&e).z;
            sum += up * up;
            n += 1;
        }
    }
    let truth = s.bias
        + if step_at < duration {
            step
        } else {
            Vector3::zeros()
        };
    let pb = block(f.covariance(), BIAS, BIAS);
    Outcome {
        first_detection,
        detections: f.gyro_drift_detections().unwrap_or(0),
        bias_error: (f.gyro_bias().unwrap() - truth).z.abs(),
        bias_sd: pb[(2, 2)].sqrt(),
        heading_rms: (sum / n as f64).sqrt(),
    }
}

fn report(name: &str, seed: u64, on: &Outcome, off: &Outcome) {
    let deg = f64::to_degrees;
    eprintln!(
        "{name} seed {seed}: found at {:?} s ({} times); bias error {:.3} deg/s (sd {:.3}) against {:.3} without; heading rms {:.3} deg against {:.3}",
        on.first_detection,
        on.detections,
        deg(on.bias_error),
        deg(on.bias_sd),
        deg(off.bias_error),
        deg(on.heading_rms),
        deg(off.heading_rms)
    );
}

/// Clean runs of two minutes, turning and tumbling: no detection (eight runs, about 800
/// tests at the threshold's 1e-4 false-alarm rate per test, and two failed tests in a row
/// needed).
#[test]
fn no_drift_is_found_on_clean_runs() {
    let s = Sensors::default();
    for seed in 0..4 {
        for turn in [true, false] {
            let o = run(with_drift(&s), s, 60 + seed, turn, 120.0, f64::INFINITY);
            assert_eq!(
                o.detections, 0,
                "seed {seed}, turning {turn}: {} detections",
                o.detections
            );
        }
    }
}

/// A step of 1 deg/s about the body z axis at 30 s while turning about the vertical (the body
/// level within a few degrees). Found within three spans (12 s): a detection needs the tested
/// window (4 s) beyond the threshold and the window before it (not overlapping) drifting the
/// same way beyond twice its deviation, so both must hold enough of the step, and the block
/// noise measured from the motion grows for a while as the drift sets in (measured: 7-10 s).
/// By the end (30 s after the step) the bias about z is within five of its reported standard
/// deviations, where without the test most of the step is still in the estimate, and the
/// heading error over the last 20 s is at most half the error without it (which settles
/// where the heading updates balance the drift).
#[test]
fn a_bias_step_while_turning_is_found_and_learnt() {
    let s = Sensors::default();
    let at = 30.0;
    for seed in 0..3 {
        let on = run(with_drift(&s), s, 70 + seed, true, 60.0, at);
        let off = run(without_drift(&s), s, 70 + seed, true, 60.0, at);
        report("turning", seed, &on, &off);
        let found = on.first_detection.expect("the step is found");
        assert!(found > at && found <= at + 12.0, "found at {found} s");
        assert!(
            on.bias_error < 5.0 * on.bias_sd,
            "bias error {} against sd {}",
            on.bias_error,
            on.bias_sd
        );
        assert!(off.bias_error > 0.5f64.to_radians(), "{}", off.bias_error);
        assert!(
            on.heading_rms < 0.5 * off.heading_rms,
            "heading {} against {}",
            on.heading_rms,
            off.heading_rms
        );
    }
}

/// The same step while tumbling (0.3 rad/s per axis): the body's z axis is far from the
/// vertical, the step is mostly a tilt drift, which the gravity observation corrects, and
/// it drifts the heading innovations through the tilt; the test must not take that for a
/// heading drift (the heading error over the last 20 s within 10 % of the error without it;
/// measured: none of the three runs finds the step, heading 6.99, 8.96 and 2.12 deg with and
/// without; over seeds 80-99 half find it and mostly gain, see the design notes, "The drift
/// test while tumbling").
#[test]
fn a_bias_step_while_tumbling_is_no_worse() {
    let s = Sensors {
        rate_amplitude: 0.3,
        ..Sensors::default()
    };
    let at = 30.0;
    for seed in 0..3 {
        let on = run(with_drift(&s), s, 80 + seed, false, 60.0, at);
        let off = run(without_drift(&s), s, 80 + seed, false, 60.0, at);
        report("tumbling", seed, &on, &off);
        assert!(
            on.heading_rms <= off.heading_rms * 1.1,
            "heading {} against {}",
            on.heading_rms,
            off.heading_rms
        );
    }
}
