//! Gyro faults on simulated data: a frozen output register and clipped axes are detected
//! from the gyro's own output, with a stated latency and no detection on a clean run, and the
//! ESKF bridges them (TRIAID frames for a frozen gyro, the range with its unknown excess for a
//! clipped axis) with a smaller error than propagating the faulty rates. A missing gyro value
//! is a fault from its first sample, bridged like a frozen gyro and handed back when values
//! return; without bridging it is refused.

mod sim;

use nalgebra::Vector3;
use sim::{attitude_error, eskf_config, inclination_error, Sensors, Sim};
use triaid_filter::measurement::MeasurementError;
use triaid_filter::{
    AttitudeFilter, Eskf, EskfConfig, FilterError, FusionOutcome, GyroHealth, RejectReason, Variant,
};

/// Consecutive exact repeats the monitor needs (`gyro_fault::REPEATS`): the detection latency
/// in samples after the first repeated value.
const REPEATS: usize = 5;

struct Outcome {
    /// Health per sample (after the first).
    health: Vec<GyroHealth>,
    /// Per sample (after the first): whether the gyro propagated it, and whether TRIAID
    /// frames were fused (as the propagation while bridging, else as measurements).
    propagated_by: Vec<(bool, bool)>,
    /// Largest attitude error over the run after `from` s, rad.
    worst_after: f64,
}

/// Clips each axis of the rate `w` to `±range` (a gyro at its full scale); whether any axis
/// reached it.
fn clip_axes(w: &mut Vector3<f64>, range: f64) -> bool {
    let reached = w.iter().any(|x| x.abs() >= range);
    *w = w.map(|x| x.clamp(-range, range));
    reached
}

fn run(
    config: EskfConfig<f64>,
    s: Sensors,
    seed: u64,
    duration: f64,
    from: f64,
    fault: &mut dyn FnMut(f64, &mut Option<Vector3<f64>>),
) -> Outcome {
    let mut sim = Sim::new(s, seed);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut health = Vec::new();
    let mut propagated_by = Vec::new();
    let mut worst = 0.0f64;
    while sim.advance_time() < duration {
        let mut st = sim.advance();
        fault(st.sample.t, &mut st.sample.gyro);
        let status = f.update(&st.sample).unwrap();
        health.push(status.gyro_health);
        let fused = |o: Option<FusionOutcome<f64>>| matches!(o, Some(FusionOutcome::Fused { .. }));
        propagated_by.push((fused(status.gyro), fused(status.triaid)));
        if st.sample.t >= from {
            worst = worst.max(attitude_error(&f.nav_from_body().unwrap(), &st.truth).norm());
        }
    }
    Outcome {
        health,
        propagated_by,
        worst_after: worst,
    }
}

#[test]
fn no_fault_is_detected_on_a_clean_run() {
    let s = Sensors::default();
    for seed in 0..5 {
        let o = run(
            eskf_config(Variant::Eskf, &s),
            s,
            40 + seed,
            120.0,
            0.0,
            &mut |_, _| {},
        );
        let n = o.health.iter().filter(|h| h.is_faulted()).count();
        assert_eq!(n, 0, "seed {seed}: {n} false detections");
    }
}

/// The gyro holds its value from 20 s to 22 s. Detected `REPEATS` samples after the first held
/// value, on every held sample after that and nowhere else; bridged by TRIAID frames, the
/// largest attitude error from 20 s on stays within the frames' noise, while propagating the
/// held rate turns the estimate by the rotation it misses.
#[test]
fn a_frozen_gyro_is_detected_and_bridged() {
    let s = Sensors {
        rate_amplitude: 1.0,
        ..Sensors::default()
    };
    let window = 20.0..22.0;
    let freeze = || {
        // As `freeze:P:L`: the value of the sample before the window is held.
        let mut last = None;
        let window = window.clone();
        move |t: f64, w: &mut Option<Vector3<f64>>| {
            if window.contains(&t) {
                *w = last.or(*w);
            } else {
                last = *w;
            }
        }
    };
    let handled = run(
        eskf_config(Variant::Eskf, &s),
        s,
        7,
        40.0,
        20.0,
        &mut freeze(),
    );
    let mut off = eskf_config(Variant::Eskf, &s);
    off.gyro_fault = None;
    let unhandled = run(off, s, 7, 40.0, 20.0, &mut freeze());
    // Sample k (from 0 after the first) is at t = (k + 1) dt.
    let held: Vec<usize> = (0..handled.health.len())
        .filter(|&k| window.contains(&((k + 1) as f64 * s.dt)))
        .collect();
    let first = held[0];
    for (k, h) in handled.health.iter().enumerate() {
        // The first held sample repeats the one before it: the run counts from there.
        let expected = k >= first + REPEATS - 1 && k <= *held.last().unwrap();
        assert_eq!(
            h.is_faulted(),
            expected,
            "sample {k} ({h:?}), held {first}.."
        );
        if expected {
            assert_eq!(*h, GyroHealth::Frozen);
        }
    }
    // The frames' noise per axis: the accelerometer's and the magnetometer's direction
    // noise; the bridged rotation telescopes to the change between two frames (sqrt 2), and
    // 5 sigma of that covers a 2 s window of 200 frames; the undetected samples add at most
    // the rate change over them (amplitude x REPEATS x dt, rad/s per s of the smooth motion
    // taken as 1).
    let sigma = (s.accel_std / s.g).max(s.mag_std / 45.0 / 68f64.to_radians().cos());
    let bound = 5.0 * 2f64.sqrt() * sigma + s.rate_amplitude * REPEATS as f64 * s.dt;
    assert!(
        handled.worst_after < bound,
        "bridged: worst error {:.2} deg > {:.2} deg",
        handled.worst_after.to_degrees(),
        bound.to_degrees()
    );
    assert!(
        unhandled.worst_after > 2.0 * handled.worst_after,
        "the held rate: worst {:.2} deg vs bridged {:.2} deg",
        unhandled.worst_after.to_degrees(),
        handled.worst_after.to_degrees()
    );
}

/// A frozen gyro while the accelerometer repeats its exact value now and then (a quantised
/// accelerometer in steady motion): an unchanged accelerometer value is no evidence for a
/// dropped packet or against a frozen register, so the detection neither waits for it to
/// change nor ends. Here every third sample of the window repeats the accelerometer value
/// before it; once detected, the freeze is flagged on every held sample to the end of the
/// window (the flagged run is unbroken), and detected within `REPEATS` changed values
/// (`3/2 REPEATS` samples).
#[test]
fn a_freeze_stays_detected_while_the_accelerometer_repeats() {
    let s = Sensors {
        rate_amplitude: 1.0,
        ..Sensors::default()
    };
    let window = 20.0..22.0;
    let mut sim = Sim::new(s, 7);
    let mut f = Eskf::new(eskf_config(Variant::Eskf, &s)).unwrap();
    f.update(&sim.first().sample).unwrap();
    let (mut held, mut last_accel) = (None, None);
    // Per held sample: whether it was flagged frozen.
    let mut flagged = Vec::new();
    let mut k = 0usize;
    while sim.advance_time() < 30.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        if window.contains(&t) {
            st.sample.gyro = held.or(st.sample.gyro);
            if k % 3 == 2 {
                st.sample.accel = last_accel.unwrap();
            }
            k += 1;
        } else {
            held = st.sample.gyro;
        }
        last_accel = Some(st.sample.accel);
        let status = f.update(&st.sample).unwrap();
        if window.contains(&t) {
            flagged.push(status.gyro_health == GyroHealth::Frozen);
        } else {
            assert!(
                !status.gyro_health.is_faulted(),
                "{t} s: {:?}",
                status.gyro_health
            );
        }
    }
    let first = flagged
        .iter()
        .position(|&b| b)
        .expect("the freeze is detected");
    // The first held sample repeats the one before it; REPEATS changed accelerometer values
    // take at most 3/2 REPEATS samples.
    assert!(
        first <= 3 * REPEATS / 2,
        "detected {first} samples into the freeze"
    );
    let gaps = flagged[first..].iter().filter(|&&b| !b).count();
    assert_eq!(
        gaps, 0,
        "{gaps} held samples after the detection not flagged"
    );
}

/// Each axis clipped at 2 rad/s (above the 100 deg/s at which a repeat counts as clipping)
/// of a motion with 3 rad/s amplitude: the range is learned from the first clipped run, after
/// which every clipped value is flagged at once; handled, the error is smaller than when the
/// clipped rates are propagated as exact.
#[test]
fn clipped_axes_are_detected_and_handled() {
    let s = Sensors {
        rate_amplitude: 3.0,
        ..Sensors::default()
    };
    let r = 2.0;
    let clipped = std::cell::Cell::new(0usize);
    let mut clip = |_: f64, w: &mut Option<Vector3<f64>>| {
        if clip_axes(w.as_mut().unwrap(), r) {
            clipped.set(clipped.get() + 1);
        }
    };
    let handled = run(eskf_config(Variant::Eskf, &s), s, 11, 60.0, 0.0, &mut clip);
    let c = clipped.replace(0);
    let mut off = eskf_config(Variant::Eskf, &s);
    off.gyro_fault = None;
    let unhandled = run(off, s, 11, 60.0, 0.0, &mut clip);
    let flagged = handled
        .health
        .iter()
        .filter(|h| matches!(h, GyroHealth::Saturated(_)))
        .count();
    // Every clipped sample once the range is learnt: all but the first REPEATS of the first
    // clipped run (its first value and the repeats before the count is reached); nothing
    // else.
    assert!(
        flagged <= c && flagged + REPEATS >= c,
        "{flagged} samples flagged, {c} clipped"
    );
    assert!(c > 500, "the motion must clip: {c} samples");
    assert!(
        handled.worst_after < unhandled.worst_after,
        "handled {:.2} deg vs unhandled {:.2} deg",
        handled.worst_after.to_degrees(),
        unhandled.worst_after.to_degrees()
    );
}

/// The gyro delivers no value from 20 s to 22 s (as `drop:P:L`). Flagged `Missing` on exactly
/// those samples (no detection delay), which TRIAID frames propagate (the gyro's propagation
/// rejected); the gyro propagates every other sample, so it is handed back at the first value
/// after the window. The bound: while
/// bridged, the rotation over the window telescopes to the TRIAID increment between its first
/// and last frames, whose eq. 14 covariance is `P_first + dA P_last dAᵀ`, per axis at most
/// `2 sigma²` with `sigma` the larger of the accelerometer's and the magnetometer's direction
/// noise (the frozen test's figure); 5 of its standard deviations (`5 sqrt(2) sigma`) bound the
/// error from 20 s on, over the window and after the hand-back. Nothing is detected before the
/// window (the clean run's property).
#[test]
fn a_dropped_gyro_is_bridged_and_handed_back() {
    let s = Sensors {
        rate_amplitude: 1.0,
        ..Sensors::default()
    };
    let window = 20.0..22.0;
    let mut drop = |t: f64, w: &mut Option<Vector3<f64>>| {
        if window.contains(&t) {
            *w = None;
        }
    };
    let o = run(eskf_config(Variant::Eskf, &s), s, 7, 40.0, 20.0, &mut drop);
    let (mut missing, mut held) = (0, 0);
    for (k, (h, by)) in o.health.iter().zip(&o.propagated_by).enumerate() {
        // Sample k (from 0 after the first) is at t = (k + 1) dt.
        let t = (k + 1) as f64 * s.dt;
        if window.contains(&t) {
            missing += 1;
            assert_eq!(*h, GyroHealth::Missing, "sample {k} at {t} s");
            // A held rate first, while its error is below the frames' (a prefix of the
            // window), then the frames.
            if *by == (false, false) && held == missing - 1 {
                held += 1;
            } else {
                assert_eq!(
                    *by,
                    (false, true),
                    "sample {k} at {t} s: bridged by the frames"
                );
            }
        } else {
            assert_eq!(*h, GyroHealth::Healthy, "sample {k} at {t} s");
            // (The frames are fused as measurements then.)
            assert!(by.0, "sample {k} at {t} s: the gyro's");
        }
    }
    assert!((199..=201).contains(&missing), "{missing} samples dropped");
    // The last rate errs by the rate's change, up to pi rad/s² here (1 rad/s at 0.5 Hz):
    // 1.4 deg after 0.125 s (the shortest horizon measured), several times the frames' noise,
    // so the frames take over within it.
    eprintln!("held for {held} samples");
    assert!(held <= 13, "held for {held} samples");
    let sigma = (s.accel_std / s.g).max(s.mag_std / 45.0 / 68f64.to_radians().cos());
    let bound = 5.0 * 2f64.sqrt() * sigma;
    assert!(
        o.worst_after < bound,
        "bridged: worst error {:.2} deg > {:.2} deg",
        o.worst_after.to_degrees(),
        bound.to_degrees()
    );
}

/// A gyro that drops out while the body accelerates: the bridging frames (and the restarted
/// low-pass) carry the acceleration, so the tilt is wrong by about `atan(a / g)` at the
/// hand-back. The accelerometer must then correct it once the acceleration has passed: the
/// external-acceleration test, which would take the disagreement of the low-pass with the
/// bridged prediction for a sustained acceleration (and reject it for up to a minute), waits
/// three low-pass time constants after the hand-back.
#[test]
fn after_a_dropout_under_acceleration_the_tilt_is_corrected() {
    let s = Sensors {
        rate_amplitude: 0.3,
        ..Sensors::default()
    };
    let config = eskf_config(Variant::Eskf, &s);
    let tau = config.gravity.as_ref().and_then(|g| g.tau).unwrap();
    let (window, pushed) = (20.0..22.0, 19.5..22.5);
    // A horizontal push (nav frame), 2 m/s²: tilts the specific force by 11.5 deg.
    let push = Vector3::new(2.0, 0.0, 0.0);
    let mut sim = Sim::new(s, 11);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut worst_in = 0.0f64;
    let mut worst_after = 0.0f64;
    let settled = pushed.end + 3.0 * tau;
    while sim.advance_time() < settled + 10.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        if window.contains(&t) {
            st.sample.gyro = None;
        }
        if pushed.contains(&t) {
            st.sample.accel += st.truth.inverse() * push;
        }
        f.update(&st.sample).unwrap();
        let e = inclination_error(&f.nav_from_body().unwrap(), &st.truth);
        if (window.start..pushed.end).contains(&t) {
            worst_in = worst_in.max(e);
        }
        if t >= settled {
            worst_after = worst_after.max(e);
        }
    }
    let tilt = (push.norm() / s.g).atan();
    // The push did tilt the bridged estimate (else this tests nothing).
    assert!(
        worst_in > 0.5 * tilt,
        "worst inclination error in the push {:.2} deg",
        worst_in.to_degrees()
    );
    // Three time constants after the push the low-pass keeps e^-3 of it; on top of it five
    // standard deviations of the tilt error of the frames at both ends of the dropout (the
    // accelerometer noise over g). Measured without the suspension: 7.2 deg, the tilt held
    // until the test's allowance for unmodelled drift has grown to it.
    let sigma = s.accel_std / s.g;
    let bound = tilt * (-3.0f64).exp() + 5.0 * 2f64.sqrt() * sigma;
    assert!(
        worst_after < bound,
        "inclination error {:.2} deg from {settled} s on > {:.2} deg",
        worst_after.to_degrees(),
        bound.to_degrees()
    );
}

/// A fast rotation (3 rad/s per axis) clipped at a configured 2 rad/s range from 10 s to
/// 20 s, then rest from 21 s: the rotation lost to clipping tilts the estimate, and at rest
/// the accelerometer disagrees with the tilted prediction for as long as it takes to correct
/// it, with no rotation to widen the external-acceleration test's allowance for drift. The
/// clipped prediction is handed back like a bridged one (the test suspended while the young
/// disagreement is the bridge's error, the tilt variance raised to it), and neither the
/// clipped samples nor the recovery teach the bias, so the tilt is corrected at rest. Bound:
/// from three low-pass time constants after the rest began, five standard deviations of a
/// frame's tilt error (the accelerometer noise over g, two axes) plus the floor of the test
/// (the angle it always accepts): 2.56 deg. Measured: 1.16 deg; with the test kept at the
/// hand-back 148 deg (the clipped samples taught 25-45 deg/s of bias, and the estimate
/// turned at rest); handed back with the bias learnt 42 deg; without the variance raised
/// 2.6 deg, corrected over minutes.
#[test]
fn after_clipping_the_tilt_is_corrected_at_rest() {
    let s = Sensors {
        rate_amplitude: 3.0,
        ..Sensors::default()
    };
    let range = 2.0;
    let mut config = eskf_config(Variant::Eskf, &s);
    config.gyro_fault.as_mut().unwrap().range = Some(range);
    let gravity = config.gravity.unwrap();
    let tau = gravity.tau.unwrap();
    let floor = gravity.external_acceleration.unwrap().floor;
    const REST: f64 = 21.0;
    let window = 10.0..20.0;
    let rest = REST;
    let mut sim = Sim::new(s, 11);
    // Slowing down over the last second before the rest.
    sim.envelope = |t| (REST - t).clamp(0.0, 1.0);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let (mut clipped, mut at_rest, mut worst_after) = (0usize, 0.0f64, 0.0f64);
    let settled = rest + 3.0 * tau;
    while sim.advance_time() < settled + 20.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        if window.contains(&t) && clip_axes(st.sample.gyro.as_mut().unwrap(), range) {
            clipped += 1;
        }
        f.update(&st.sample).unwrap();
        let e = inclination_error(&f.nav_from_body().unwrap(), &st.truth);
        if (rest..rest + 0.5).contains(&t) {
            at_rest = at_rest.max(e);
        }
        if t >= settled {
            worst_after = worst_after.max(e);
        }
    }
    assert!(clipped > 300, "the motion must clip: {clipped} samples");
    let sigma = s.accel_std / s.g;
    let bound = floor + 5.0 * 2f64.sqrt() * sigma;
    // The clipping did tilt the estimate beyond the bound (else this tests nothing).
    assert!(
        at_rest > 2.0 * bound,
        "inclination error when the rest began {:.2} deg",
        at_rest.to_degrees()
    );
    assert!(
        worst_after < bound,
        "inclination error {:.2} deg from {settled} s on > {:.2} deg",
        worst_after.to_degrees(),
        bound.to_degrees()
    );
}

/// A gyro that drops out for 2 s while the accelerometer is shaken (white vibration of
/// 2 m/s² per axis, a fifth of g, on a sensor that barely turns): each TRIAD frame is tilted
/// by the vibration, so the frames' rotation over the window errs by about two frames' tilt,
/// while the rate held at the dropout's start errs by the slow motion's rate change only. The
/// held rate propagates (the errors measured against the gyro before the dropout say so for
/// the whole window). Bound: the error at
/// the dropout's start, plus that of integrating the held rate from the true attitude over
/// the window (computed here), plus the vibration's tilt of the estimate at a healthy gyro
/// (the largest error over the 2 s before the dropout). With the frames instead (`hold_rate`
/// off) the error is larger. The gyro drift test is off: here, with no rest to start from
/// (bias prior 1 deg/s), the gravity observation learns a bias from the vibration that turns
/// the heading by degrees per second, which the drift test finds at 20 s and fuses; the
/// estimate before the dropout is then better (the bound's two measured terms 2.03 -> 1.09
/// deg) and the held rate's worst error 1.04 -> 1.24 deg. This bounds the bridge alone.
#[test]
fn a_dropout_in_vibration_holds_the_rate() {
    let s = Sensors {
        rate_amplitude: 0.02,
        ..Sensors::default()
    };
    let window = 25.0..27.0;
    let vibration = 2.0;
    let run = |hold: bool| {
        let mut config = eskf_config(Variant::Eskf, &s);
        config.gyro_fault.as_mut().unwrap().hold_rate = hold;
        config.gyro_fault.as_mut().unwrap().drift = None;
        let mut sim = Sim::new(s, 12);
        let mut shake = Sim::new(s, 99);
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut at_start, mut before, mut worst, mut dead_worst) = (None, 0.0f64, 0.0f64, 0.0f64);
        let (mut held, mut dead) = (Vector3::zeros(), None::<nalgebra::UnitQuaternion<f64>>);
        let mut last_t = 0.0;
        while sim.advance_time() < window.end + 1.0 {
            let mut st = sim.advance();
            let t = st.sample.t;
            // Vibration: white, from an independent noise stream.
            let v = shake.advance().sample.accel - shake.first().sample.accel;
            st.sample.accel += v * (vibration / (2f64.sqrt() * s.accel_std));
            if window.contains(&t) {
                // The held rate integrated from the true attitude at the dropout's start.
                let d = dead.get_or_insert(st.truth);
                *d *= nalgebra::UnitQuaternion::from_scaled_axis(held * (t - last_t));
                dead_worst = dead_worst.max(inclination_error(d, &st.truth));
                st.sample.gyro = None;
            } else {
                held = st.sample.gyro.unwrap();
            }
            last_t = t;
            f.update(&st.sample).unwrap();
            let e = inclination_error(&f.nav_from_body().unwrap(), &st.truth);
            if (window.start - 2.0..window.start).contains(&t) {
                before = before.max(e);
            }
            if t >= window.start {
                at_start.get_or_insert(e);
                worst = worst.max(e);
            }
        }
        (at_start.unwrap(), before, worst, dead_worst)
    };
    let (e0, before, held, dead) = run(true);
    let (_, _, frames, _) = run(false);
    let bound = e0 + dead + before;
    eprintln!(
        "worst inclination error: held rate {:.2} deg (bound {:.2}), frames {:.2} deg",
        held.to_degrees(),
        bound.to_degrees(),
        frames.to_degrees()
    );
    assert!(
        held < bound,
        "held rate: worst inclination error {:.2} deg > {:.2} deg",
        held.to_degrees(),
        bound.to_degrees()
    );
    assert!(
        frames > 2.0 * held,
        "frames: worst inclination error {:.2} deg vs held rate {:.2}",
        frames.to_degrees(),
        held.to_degrees()
    );
}

/// Without the monitor (`gyro_fault` off) nothing can bridge a missing gyro value: the
/// sample is refused with `MissingGyro` at its time and the filter is exactly as before it.
#[test]
fn a_missing_gyro_is_refused_without_bridging() {
    let s = Sensors::default();
    let mut variants = vec![(
        Variant::EskfGyroVector,
        eskf_config(Variant::EskfGyroVector, &s),
    )];
    let mut off = eskf_config(Variant::Eskf, &s);
    off.gyro_fault = None;
    variants.push((Variant::Eskf, off));
    for (v, config) in variants {
        let mut sim = Sim::new(s, 3);
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        for _ in 0..100 {
            f.update(&sim.advance().sample).unwrap();
        }
        let before = f;
        let mut st = sim.advance();
        st.sample.gyro = None;
        let err = f.update(&st.sample).unwrap_err();
        assert_eq!(
            err,
            FilterError::Measurement(MeasurementError::MissingGyro { t: st.sample.t }),
            "{v:?}"
        );
        assert_eq!(f, before, "{v:?}: state changed");
    }
    // With the monitor the same sample is bridged, and says so.
    let mut sim = Sim::new(s, 3);
    let mut f = Eskf::new(eskf_config(Variant::Eskf, &s)).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut st = sim.advance();
    st.sample.gyro = None;
    let status = f.update(&st.sample).unwrap();
    assert_eq!(status.gyro_health, GyroHealth::Missing);
    assert!(matches!(
        status.gyro,
        Some(FusionOutcome::Rejected {
            reason: RejectReason::GyroMissing,
            ..
        })
    ));
}

/// Heading error, rad: the angle about the nav vertical of `est truth⁻¹`, in (-pi, pi].
fn signed_heading_error(
    est: &nalgebra::UnitQuaternion<f64>,
    truth: &nalgebra::UnitQuaternion<f64>,
) -> f64 {
    let e = est * truth.inverse();
    let a = 2.0 * e.k.atan2(e.w);
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Heading error, rad, in [0, pi].
fn heading_error(
    est: &nalgebra::UnitQuaternion<f64>,
    truth: &nalgebra::UnitQuaternion<f64>,
) -> f64 {
    signed_heading_error(est, truth).abs()
}

/// The dropout of [`during_a_held_rate_the_magnetometer_keeps_the_heading`], s.
const HELD_WINDOW: std::ops::Range<f64> = 25.0..27.0;

/// A level body turning about the vertical at 0.1 rad/s, and at 0.6 rad/s from the start of
/// [`HELD_WINDOW`] on.
fn turn_speeding_up(t: f64) -> Vector3<f64> {
    Vector3::z() * if t < HELD_WINDOW.start { 0.1 } else { 0.6 }
}

/// A gyro that drops out for 2 s just as a steady turn about the vertical speeds up, while
/// the accelerometer is shaken (white vibration of 0.5 m/s² per axis: each frame tilted by
/// about 3 deg, so that the rate held at the dropout's start, whose error measured on the
/// steady turn before is about nil, propagates throughout). The held rate misses the turn's
/// change, 0.5 rad/s x 2 s = 57 deg of heading, which its covariance does not foresee
/// (tested: it stayed at 0.4 deg while the error grew to 13 deg). The magnetometer, clean
/// throughout, must hold the heading: its innovations, larger than their spread and agreeing
/// with each other from one update to the next, raise the heading variance to their size.
/// Bound, from half a second into the dropout to 2 s after it: the worst heading error over
/// the 2 s before the dropout (the vibration's tilt seen through the dip), plus 5 sigma of
/// one heading update (a period's mean of the values), plus the heading the held rate loses
/// between two updates (0.5 rad/s x 0.1 s). Measured: 8.1 deg against 11.1; 16.1 without
/// the raise.
#[test]
fn during_a_held_rate_the_magnetometer_keeps_the_heading() {
    let s = Sensors::default();
    let window = HELD_WINDOW;
    let vibration = 0.5;
    let config = eskf_config(Variant::Eskf, &s);
    let heading = config.heading.unwrap();
    let mut sim = Sim::new(s, 12).starting_at(nalgebra::UnitQuaternion::identity());
    sim.rate = Some(turn_speeding_up);
    let mut shake = Sim::new(s, 99);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let (mut before, mut worst, mut held) = (0.0f64, 0.0f64, 0usize);
    while sim.advance_time() < window.end + 2.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        if t < window.end {
            let v = shake.advance().sample.accel - shake.first().sample.accel;
            st.sample.accel += v * (vibration / (2f64.sqrt() * s.accel_std));
        }
        if window.contains(&t) {
            st.sample.gyro = None;
        }
        let status = *f.update(&st.sample).unwrap();
        if window.contains(&t) && status.triaid.is_none() {
            held += 1;
        }
        let e = heading_error(&f.nav_from_body().unwrap(), &st.truth);
        if (window.start - 2.0..window.start).contains(&t) {
            before = before.max(e);
        }
        if t >= window.start + 0.5 {
            worst = worst.max(e);
        }
    }
    // One value's heading variance (the filter's own formula, the body level) over a
    // period's values.
    let values = (heading.period / s.dt).round();
    let rel = heading.mag_noise_relative;
    let horizontal = s.field.xy().norm() / s.field.norm();
    let sigma = (rel * rel / (horizontal * horizontal) / values).sqrt();
    let ramp = (turn_speeding_up(window.start) - turn_speeding_up(0.0)).norm() * heading.period;
    let bound = before + 5.0 * sigma + ramp;
    eprintln!(
        "held {held} samples; heading error: before {:.2} deg, from 0.5 s into the dropout \
         {:.2} deg (bound {:.2})",
        before.to_degrees(),
        worst.to_degrees(),
        bound.to_degrees()
    );
    assert!(
        held >= 199,
        "the held rate must bridge the dropout: {held} samples"
    );
    assert!(
        worst < bound,
        "heading error {:.2} deg > {:.2} deg",
        worst.to_degrees(),
        bound.to_degrees()
    );
}

/// A level body at rest for 10 s, then turning back and forth about the vertical,
/// `3 sin(pi (t - 10))` rad/s.
/// The largest change of the signed heading error from a clipping's first sample to the
/// second sample after it (when the slopes' estimate has been added), and the clippings.
#[derive(Default)]
struct ClipJumps {
    jump: f64,
    clips: usize,
    at_start: Option<f64>,
    since_end: Option<usize>,
}

impl ClipJumps {
    /// Follows one sample: whether it was clipped, and its signed heading error `e` (rad).
    fn follow(&mut self, clipped: bool, e: f64) {
        if clipped {
            self.at_start.get_or_insert(e);
            self.since_end = Some(0);
        } else if let Some(n) = self.since_end.as_mut() {
            *n += 1;
            if *n == 2 {
                let start = self.at_start.take().expect("set at the clipping's start");
                self.jump = self.jump.max((e - start).abs());
                self.clips += 1;
                self.since_end = None;
            }
        }
    }
}

fn swinging(t: f64) -> Vector3<f64> {
    let swing = (t - 10.0).max(0.0);
    Vector3::z() * (3.0 * (std::f64::consts::PI * swing).sin())
}

/// The swinging body of [`swinging`] with its gyro clipped at 2 rad/s: each swing's peak
/// loses `(2 A / w) (sin p - p cos p)` rad, `cos p = R / A` (A = 3 rad/s, w = pi rad/s: 0.35
/// rad, 20 deg, of alternating sign), all of it heading. The rotation lost is estimated from
/// the rate's slopes into and out of each clipping (`clip_slopes`): for a sinusoid's peak
/// the cubic through those slopes gives `s D² / 6` with `s = A w sin p` and `D = 2 p / w`,
/// 0.34 rad, added at the second sample back within range. Bound on the change of the
/// (signed) heading error from a clipping's first sample to the second after it: that model
/// error plus two samples' share of the rotation lost (the slopes and the duration are taken
/// from whole samples) plus the largest change over as long at rest before the swinging
/// (noise). Measured: 1.55 deg against 1.79 (2.77 when what the updates took back during
/// the clipping was added again). Without the estimate (the excess as white noise, which
/// lets the magnetometer take part of the loss back during the clipping) the change is a
/// large part of the rotation lost and beyond the bound (4.18 deg; 5.3 while the `eskf`
/// variant fused the frames' heading too).
#[test]
fn the_rotation_lost_to_clipping_is_estimated_from_the_slopes() {
    let s = Sensors::default();
    let (amplitude, w, range) = (3.0f64, std::f64::consts::PI, 2.0);
    let p = (range / amplitude).acos();
    let lost = 2.0 * amplitude / w * (p.sin() - p * p.cos());
    let cubic = amplitude * w * p.sin() * (2.0 * p / w).powi(2) / 6.0;
    let duration = 2.0 * p / w;
    let run = |slopes: bool| {
        let mut config = eskf_config(Variant::Eskf, &s);
        let monitor = config.gyro_fault.as_mut().unwrap();
        monitor.range = Some(range);
        monitor.clip_slopes = slopes;
        // The slopes alone (the frames' take-over has a test of its own, below).
        monitor.clip_frames = false;
        let mut sim = Sim::new(s, 4).starting_at(nalgebra::UnitQuaternion::identity());
        sim.rate = Some(swinging);
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut rest, mut jumps) = (Vec::new(), ClipJumps::default());
        while sim.advance_time() < 30.0 {
            let mut st = sim.advance();
            let t = st.sample.t;
            let clipped = clip_axes(st.sample.gyro.as_mut().unwrap(), range);
            f.update(&st.sample).unwrap();
            let e = signed_heading_error(&f.nav_from_body().unwrap(), &st.truth);
            if (5.0..10.0).contains(&t) {
                rest.push(e);
            }
            jumps.follow(clipped, e);
        }
        let steps = (duration / s.dt).ceil() as usize + 2;
        let noise = rest
            .windows(steps)
            .map(|w| (w[w.len() - 1] - w[0]).abs())
            .fold(0.0, f64::max);
        (jumps.jump, noise, jumps.clips)
    };
    let (with, noise, clips) = run(true);
    let (without, _, _) = run(false);
    let bound = (lost - cubic).abs() + 2.0 * lost * s.dt / duration + noise;
    eprintln!(
        "{clips} clippings losing {:.1} deg each: heading change over them {:.2} deg (bound \
         {:.2}), {:.2} without the estimate",
        lost.to_degrees(),
        with.to_degrees(),
        bound.to_degrees(),
        without.to_degrees()
    );
    assert!(clips >= 19, "{clips} clippings");
    assert!(with < bound, "{:.2} deg", with.to_degrees());
    assert!(without > bound, "{:.2} deg", without.to_degrees());
}

/// A dropout (2 s) in shaking that outlasts it by 0.25 s: 3 Hz, 2 g horizontal (nav frame),
/// at its peak when the gyro returns, so the sample the accelerometer low-pass restarts from
/// is tilted by atan(2) = 63 deg. The restarted low-pass is the mean of its samples until its
/// time constant holds as many, so what is left of the shaking in it after `n` samples is the
/// shaken samples' sum over `n`, which bounds the inclination error from one second after the
/// shaking on (plus five standard deviations of a frame's tilt noise, as above). Measured
/// per second from 1 s: 2.7, 1.5, 1.1, 0.8, 0.6 deg against bounds of 6.4, 4.5, 3.7, 3.4, 3.1.
/// An exponential low-pass started from that one sample would keep it with weight
/// exp(-t / tau): 57 deg of error 1 s after the shaking, 19 deg 5 s after.
#[test]
fn a_dropout_ending_in_shaking_is_recovered_from_within_seconds() {
    let s = Sensors {
        rate_amplitude: 0.3,
        ..Sensors::default()
    };
    let config = eskf_config(Variant::Eskf, &s);
    let (window, shaken) = (20.0..22.0, 19.5..22.25);
    let (amplitude, freq) = (2.0 * s.g, 3.0);
    let mut sim = Sim::new(s, 12);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    // Per second after the shaking: the worst inclination error, and the samples in the
    // restarted low-pass at the second's start.
    let mut worst = [0.0f64; 5];
    let mut held = [0usize; 5];
    // The shaken samples' acceleration summed since the gyro returned (nav x, m/s²), and the
    // samples since.
    let (mut shaking_sum, mut since) = (0.0, 0usize);
    while sim.advance_time() < shaken.end + 6.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        if window.contains(&t) {
            st.sample.gyro = None;
        }
        if t >= window.end {
            since += 1;
        }
        if shaken.contains(&t) {
            let a = amplitude * (std::f64::consts::TAU * freq * (t - window.end)).cos();
            st.sample.accel += st.truth.inverse() * Vector3::new(a, 0.0, 0.0);
            if t >= window.end {
                shaking_sum += a;
            }
        }
        f.update(&st.sample).unwrap();
        let e = inclination_error(&f.nav_from_body().unwrap(), &st.truth);
        let after = t - shaken.end;
        if after >= 1.0 {
            let k = (after as usize - 1).min(4);
            if held[k] == 0 {
                held[k] = since;
            }
            worst[k] = worst[k].max(e);
        }
    }
    let sigma = s.accel_std / s.g;
    for k in 0..5 {
        let left = (shaking_sum.abs() / held[k] as f64 / s.g).atan();
        let bound = left + 5.0 * 2f64.sqrt() * sigma;
        assert!(
            worst[k] < bound,
            "inclination error {:.2} deg {} s after the shaking > {:.2} deg",
            worst[k].to_degrees(),
            k + 1,
            bound.to_degrees()
        );
    }
}

/// The swinging body of [`swinging`], clipped at 2 rad/s as above, with the TRIAD frames
/// allowed to take a clipping over (`clip_frames`, the default, beside the slopes' estimate),
/// and a magnetometer clean enough (0.1 µT) for the frames to measure the clipped axis better
/// than the clipped gyro's bound. With the sensor on the swing's axis its specific force is
/// gravity and the frames take every clipping over: the heading then changes, from each
/// clipping's first sample to the second after it, by no more than the noise of the two
/// frames whose rotation the bridge telescopes to allows (five standard deviations of their
/// difference, `5 sqrt(2) sigma`, `sigma` a frame's heading noise: the magnetometer's across
/// the horizontal field and the accelerometer's tilt noise times tan(dip)). Measured: 2.55
/// deg against 5.6 (the slopes alone 1.55: their cubic is nearly exact for a sinusoid's peak,
/// which the frames do not assume). Carried 0.3 m off a horizontal swing axis (centripetal
/// `w² r` from 1.2 m/s² at the range to 2.7 m/s² at the peak, mostly vertical) the frames'
/// specific force is not gravity: they never take over (they would, without
/// `clip_frames_tolerance`), and the run is bit for bit the one without them.
#[test]
fn frames_take_a_clipping_over_only_while_they_see_gravity() {
    let s = Sensors {
        mag_std: 0.1,
        ..Sensors::default()
    };
    let range = 2.0;
    let lever = Vector3::new(0.0, 0.3, 0.0);
    let run = |frames: bool, off_axis: bool, gated: bool| {
        let mut config = eskf_config(Variant::Eskf, &s);
        let monitor = config.gyro_fault.as_mut().unwrap();
        monitor.range = Some(range);
        monitor.clip_frames = frames;
        if !gated {
            // As good as none: the share stays below 30 % here.
            monitor.clip_frames_tolerance = 1.0;
        }
        // The simulated magnetometer has no delay.
        config.mag_delay = 0.0;
        // Off the axis, the swing's axis (body z) is horizontal, centred on the body's y axis
        // up, and the lever arm along body y: the centripetal acceleration is then mostly
        // vertical, which the specific force's norm shows. (About a vertical axis it is
        // horizontal and leaves the norm as it is: what the norm cannot tell.)
        let start = if off_axis {
            nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0)
                * nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, -3.0 / std::f64::consts::PI)
        } else {
            nalgebra::UnitQuaternion::identity()
        };
        let mut sim = Sim::new(s, 4).starting_at(start);
        sim.rate = Some(swinging);
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut jumps, mut taken, mut estimates) = (ClipJumps::default(), 0usize, Vec::new());
        while sim.advance_time() < 30.0 {
            let mut st = sim.advance();
            let t = st.sample.t;
            if off_axis {
                // Body rate about z and its derivative: a = w x (w x r) + dw x r.
                let w = swinging(t);
                let dw = (swinging(t + 1e-6) - swinging(t - 1e-6)) / 2e-6;
                st.sample.accel += w.cross(&w.cross(&lever)) + dw.cross(&lever);
            }
            let clipped = clip_axes(st.sample.gyro.as_mut().unwrap(), range);
            let status = f.update(&st.sample).unwrap();
            if clipped && matches!(status.triaid, Some(FusionOutcome::Fused { .. })) {
                taken += 1;
            }
            let est = f.nav_from_body().unwrap();
            estimates.push(est);
            jumps.follow(clipped, signed_heading_error(&est, &st.truth));
        }
        (jumps.jump, taken, jumps.clips, estimates)
    };
    let (on_axis, taken, clips, _) = run(true, false, true);
    let (slopes_only, ..) = run(false, false, true);
    // A frame's heading noise: the magnetometer's across the horizontal field, and the
    // accelerometer's tilt noise turned into heading by tan(dip).
    let horizontal = (s.field.x.powi(2) + s.field.y.powi(2)).sqrt();
    let tan_dip = s.field.z.abs() / horizontal;
    let sigma = ((s.mag_std / horizontal).powi(2) + (tan_dip * s.accel_std / s.g).powi(2)).sqrt();
    let frames_bound = 5.0 * std::f64::consts::SQRT_2 * sigma;
    eprintln!(
        "on the axis: {clips} clippings, {taken} clipped samples propagated by the frames, \
         heading change {:.2} deg (bound {:.2}; the slopes alone {:.2})",
        on_axis.to_degrees(),
        frames_bound.to_degrees(),
        slopes_only.to_degrees()
    );
    assert!(clips >= 19, "{clips} clippings");
    assert!(
        taken >= clips,
        "the frames took over {taken} samples in {clips} clippings"
    );
    assert!(on_axis < frames_bound, "{:.2} deg", on_axis.to_degrees());
    let (_, taken_off, clips_off, with_frames) = run(true, true, true);
    let (.., without) = run(false, true, true);
    let (_, taken_ungated, ..) = run(true, true, false);
    eprintln!(
        "off the axis: {clips_off} clippings, {taken_off} clipped samples propagated by the \
         frames ({taken_ungated} without the tolerance)"
    );
    assert!(clips_off >= 19, "{clips_off} clippings off the axis");
    assert!(
        taken_ungated > 0,
        "without the tolerance the frames would take over"
    );
    assert_eq!(
        taken_off, 0,
        "the frames took over in centripetal acceleration"
    );
    assert!(
        with_frames == without,
        "off the axis the frames changed the estimate"
    );
}
