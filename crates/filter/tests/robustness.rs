//! Bad input is rejected without touching the state; long runs stay finite and unit.

mod sim;

use nalgebra::Vector3;
use sim::{Sensors, Sim};
use triaid_filter::measurement::{ImuSample, MeasurementError};
use triaid_filter::{AnyFilter, AttitudeFilter, FilterError, Variant, VARIANT_NAMES};

#[test]
fn names_round_trip() {
    assert_eq!(VARIANT_NAMES.len(), Variant::ALL.len());
    for (name, v) in VARIANT_NAMES.iter().zip(Variant::ALL) {
        assert_eq!(name.parse::<Variant>().unwrap(), v);
        assert_eq!(v.name(), *name);
        assert_eq!(v.to_string(), *name);
        let f = AnyFilter::<f32>::from_name(name).unwrap();
        assert!(f.nav_from_body().is_none());
        let g: AnyFilter<f64> = name.parse().unwrap();
        assert!(g.status().gyro.is_none());
    }
    assert_eq!(
        "kalman".parse::<Variant>().unwrap_err(),
        FilterError::UnknownVariant
    );
}

#[test]
fn invalid_configurations_are_refused() {
    let mut c = Variant::Eskf.eskf_config::<f64>().unwrap();
    c.bias_random_walk = -1.0;
    assert!(matches!(
        triaid_filter::Eskf::new(c),
        Err(FilterError::InvalidConfig { .. })
    ));
    let mut c = Variant::EskfGyroVector.eskf_config::<f64>().unwrap();
    c.gravity.as_mut().unwrap().noise_std = f64::NAN;
    assert!(triaid_filter::Eskf::new(c).is_err());
    // What only the reported covariance reads is checked too (a NaN there would make it NaN).
    for bad in [f64::NAN, -1e-3, f64::INFINITY] {
        for field in 0..3 {
            let mut c = Variant::Eskf.eskf_config::<f64>().unwrap();
            let g = c.gravity.as_mut().unwrap();
            *[&mut g.residual_bias, &mut g.rate_error, &mut g.timing][field] = bad;
            let e = triaid_filter::Eskf::new(c).unwrap_err();
            let name = [
                "gravity.residual_bias",
                "gravity.rate_error",
                "gravity.timing",
            ][field];
            assert!(e.to_string().contains(name), "{bad}: {e}");
        }
    }
    let mut c = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    c.triaid = None;
    assert!(triaid_filter::Eskf::new(c).is_err());
    let c = triaid_filter::MadgwickConfig {
        beta: -0.1,
        ..Default::default()
    };
    assert!(triaid_filter::Madgwick::<f64>::new(c).is_err());
}

fn bad_samples(good: &ImuSample<f64>) -> Vec<(&'static str, ImuSample<f64>)> {
    let t = good.t;
    let with = |f: &dyn Fn(&mut ImuSample<f64>)| {
        let mut s = *good;
        f(&mut s);
        s
    };
    vec![
        ("nan gyro", with(&|s| s.gyro.as_mut().unwrap().x = f64::NAN)),
        // Finite, but beyond any gyro (MAX_GYRO_RATE).
        ("huge gyro", with(&|s| s.gyro.as_mut().unwrap().y = -1e30)),
        ("accel length overflows", with(&|s| s.accel.x = f64::MAX)),
        ("inf accel", with(&|s| s.accel.z = f64::INFINITY)),
        (
            "nan mag",
            with(&|s| s.mag = Some(Vector3::new(f64::NAN, 1.0, 1.0))),
        ),
        ("zero accel", with(&|s| s.accel = Vector3::zeros())),
        ("zero mag", with(&|s| s.mag = Some(Vector3::zeros()))),
        ("nan time", with(&|s| s.t = f64::NAN)),
        ("time backwards", with(&|s| s.t = t - 0.5)),
        ("time repeated", with(&|s| s.t = t - 0.01)),
    ]
}

#[test]
fn bad_samples_are_rejected_and_leave_the_state_unchanged() {
    let s = Sensors::default();
    for v in Variant::ALL {
        let mut sim = Sim::new(s, 11);
        let mut f = v.build::<f64>().unwrap();
        // Before initialisation too.
        let first = sim.first().sample;
        for (what, bad) in bad_samples(&ImuSample { t: 0.0, ..first }) {
            if what.starts_with("time") {
                continue;
            }
            // Debug text, since the status of an uninitialised filter holds t = NaN.
            let before = format!("{f:?}");
            assert!(f.update(&bad).is_err(), "{v}: {what} accepted before init");
            assert_eq!(
                format!("{f:?}"),
                before,
                "{v}: {what} changed the state before init"
            );
        }
        f.update(&first).unwrap();
        for _ in 0..300 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
        }
        let last = sim.advance().sample;
        f.update(&last).unwrap();
        let next = sim.advance().sample;
        for (what, bad) in bad_samples(&ImuSample { t: next.t, ..next }) {
            let bad = if what.starts_with("time") {
                ImuSample {
                    t: bad.t.min(last.t),
                    ..bad
                }
            } else {
                bad
            };
            let before = f;
            let q = f.nav_from_body();
            assert!(f.update(&bad).is_err(), "{v}: {what} accepted");
            assert!(f == before, "{v}: {what} changed the state");
            assert_eq!(f.nav_from_body(), q);
        }
        // And the filter carries on.
        f.update(&next).unwrap();
    }
}

/// A sample without a gyro value. The filters that propagate with the gyro and cannot bridge
/// it refuse it with `MissingGyro` at its time, before initialisation and after, with the
/// state exactly as before; the ESKF variants with the gyro monitor and TRIAD frames bridge it
/// once initialised (the first sample's increment source still needs a rate); the filters
/// that do not use the gyro take it as any sample.
#[test]
fn a_missing_gyro_is_refused_where_it_is_needed() {
    let s = Sensors::default();
    for v in Variant::ALL {
        let uses_gyro = !matches!(v, Variant::Triad | Variant::Triaid | Variant::EskfTriaid);
        let bridges = matches!(v, Variant::Eskf | Variant::EskfGyroTriaid);
        let mut sim = Sim::new(s, 5);
        let mut f = v.build::<f64>().unwrap();
        let first = sim.first().sample;
        let missing = |x: &ImuSample<f64>| ImuSample::without_gyro(x.t, x.accel, x.mag);
        let expected = FilterError::Measurement(MeasurementError::MissingGyro { t: first.t });
        let before = format!("{f:?}");
        match f.update(&missing(&first)) {
            Ok(_) => assert!(!uses_gyro, "{v}: accepted before init"),
            Err(e) => {
                assert!(uses_gyro, "{v}: {e}");
                assert_eq!(e, expected, "{v}");
                assert_eq!(format!("{f:?}"), before, "{v}: changed before init");
                f.update(&first).unwrap();
            }
        }
        for _ in 0..300 {
            f.update(&sim.advance().sample).unwrap();
        }
        let next = missing(&sim.advance().sample);
        let before = f;
        match f.update(&next) {
            Ok(st) => {
                assert!(!uses_gyro || bridges, "{v}: accepted");
                assert!(st.initialised);
            }
            Err(e) => {
                assert!(uses_gyro && !bridges, "{v}: {e}");
                assert_eq!(
                    e,
                    FilterError::Measurement(MeasurementError::MissingGyro { t: next.t }),
                    "{v}"
                );
                assert!(f == before, "{v}: state changed");
            }
        }
        assert!(f
            .nav_from_body()
            .unwrap()
            .coords
            .iter()
            .all(|x| x.is_finite()));
    }
}

fn check_state(f: &AnyFilter<f32>, v: Variant, k: usize) {
    let q = f.nav_from_body().expect("initialised");
    assert!(
        q.coords.iter().all(|x| x.is_finite()),
        "{v}: non-finite quaternion at step {k}"
    );
    let n = q.coords.norm();
    assert!((n - 1.0).abs() < 1e-5, "{v}: |q| = {n} at step {k}");
    if let Some(p) = f.attitude_covariance() {
        assert!(
            p.iter().all(|x| x.is_finite()),
            "{v}: covariance at step {k}"
        );
        assert!(
            p.diagonal().iter().all(|&x| x > 0.0),
            "{v}: covariance diagonal at step {k}"
        );
    }
    if let Some(b) = f.gyro_bias() {
        assert!(b.iter().all(|x| x.is_finite()), "{v}: bias at step {k}");
    }
}

fn long_run(v: Variant, steps: usize, s: Sensors) {
    let mut sim = Sim::new(s, 5);
    let mut f = v.build::<f32>().unwrap();
    let to32 = |x: ImuSample<f64>| ImuSample {
        t: x.t,
        gyro: x.gyro.map(|w| w.cast::<f32>()),
        accel: x.accel.cast::<f32>(),
        mag: x.mag.map(|m| m.cast::<f32>()),
    };
    f.update(&to32(sim.first().sample)).unwrap();
    for k in 0..steps {
        let st = sim.advance();
        // Degenerate TRIAD frames and similar are reported in the status, never as NaN.
        f.update(&to32(st.sample)).unwrap();
        if k % 97 == 0 || k + 1 == steps {
            check_state(&f, v, k);
        }
    }
    check_state(&f, v, steps);
}

#[test]
fn ten_million_f32_steps_of_eskf_stay_finite_and_unit() {
    long_run(Variant::Eskf, 10_000_000, Sensors::default());
}

#[test]
fn a_million_f32_steps_of_every_variant_stay_finite_and_unit() {
    for v in Variant::ALL {
        long_run(v, 1_000_000, Sensors::default());
        // At rest too (zero-rate updates, rest detection).
        long_run(
            v,
            200_000,
            Sensors {
                rate_amplitude: 0.0,
                ..Sensors::default()
            },
        );
    }
}

/// A gap in the data longer than a filter's longest step: the first sample after it is
/// refused as a time jump, the next one (continuing the new time base) restarts the filter,
/// and every later sample is taken. A single wild timestamp is refused and forgotten: the
/// samples after it continue the old time base with the estimate the wild sample left
/// untouched.
#[test]
fn a_gap_restarts_the_filter_and_a_wild_timestamp_is_forgotten() {
    let s = Sensors::default();
    for v in Variant::ALL {
        let mut sim = Sim::new(s, 5);
        let mut f = v.build::<f64>().unwrap();
        f.update(&sim.first().sample).unwrap();
        for _ in 0..300 {
            f.update(&sim.advance().sample).unwrap();
        }
        // A wild timestamp (100 s ahead), then the data as before.
        let next = sim.advance().sample;
        let wild = ImuSample {
            t: next.t + 100.0,
            ..next
        };
        let before = (f.nav_from_body(), f.attitude_covariance(), f.gyro_bias());
        let jumped = f.update(&wild).is_err();
        // TRIAD per sample takes any step (it has no longest step).
        let bounded = v != Variant::Triad;
        assert_eq!(jumped, bounded, "{v}: wild timestamp");
        if !bounded {
            // It took the wild sample as a step: the rest does not apply.
            continue;
        }
        // The estimate is untouched (the filter only notes the jump's time).
        let after = (f.nav_from_body(), f.attitude_covariance(), f.gyro_bias());
        assert!(after == before, "{v}: the wild sample changed the estimate");
        f.update(&next)
            .unwrap_or_else(|e| panic!("{v}: after a wild sample: {e}"));
        assert!(f.status().initialised);
        // A 5 s gap: the data go on from later.
        let mut after: Vec<ImuSample<f64>> = (0..100)
            .map(|_| sim.advance().sample)
            .map(|x| ImuSample { t: x.t + 5.0, ..x })
            .collect();
        let first = after.remove(0);
        let r = f.update(&first).map(|_| ()).map_err(|e| e.to_string());
        assert!(r.is_err(), "{v}: the sample after the gap was taken");
        for (k, x) in after.iter().enumerate() {
            f.update(x)
                .unwrap_or_else(|e| panic!("{v}: sample {k} after the gap refused: {e}"));
        }
        assert!(f.nav_from_body().is_some(), "{v}: estimate after the gap");
    }
}

/// In f32 too: the gyro is dropped for 0.5 s of every 2 s over 20 s; the variants that bridge
/// take every sample, the others refuse exactly the dropped ones (with `MissingGyro`), and
/// every state stays finite, unit and positive definite (`check_state`).
#[test]
fn f32_runs_with_dropped_gyro_values_stay_finite() {
    let s = Sensors::default();
    for v in Variant::ALL {
        let uses_gyro = !matches!(v, Variant::Triad | Variant::Triaid | Variant::EskfTriaid);
        let bridges = matches!(v, Variant::Eskf | Variant::EskfGyroTriaid);
        let mut sim = Sim::new(s, 8);
        let mut f = v.build::<f32>().unwrap();
        let first = sim.first().sample;
        f.update(&ImuSample {
            t: first.t,
            gyro: first.gyro.map(|w| w.cast::<f32>()),
            accel: first.accel.cast::<f32>(),
            mag: first.mag.map(|m| m.cast::<f32>()),
        })
        .unwrap();
        let (mut dropped, mut refused) = (0, 0);
        for k in 0..2000 {
            let x = sim.advance().sample;
            let missing = (x.t % 2.0) >= 1.5;
            let sample = ImuSample {
                t: x.t,
                gyro: x.gyro.filter(|_| !missing).map(|w| w.cast::<f32>()),
                accel: x.accel.cast::<f32>(),
                mag: x.mag.map(|m| m.cast::<f32>()),
            };
            dropped += usize::from(missing);
            match f.update(&sample) {
                Ok(_) => {}
                Err(e) => {
                    assert!(missing, "{v}: sample {k} refused: {e}");
                    let expected = MeasurementError::MissingGyro { t: x.t };
                    assert_eq!(e, FilterError::Measurement(expected), "{v}");
                    refused += 1;
                }
            }
            if k % 97 == 0 {
                check_state(&f, v, k);
            }
        }
        assert!(dropped > 400, "{dropped}");
        let want = if uses_gyro && !bridges { dropped } else { 0 };
        assert_eq!(refused, want, "{v}");
    }
}

/// After a gap, the sample that resumes the data restarts the filter; when the filter cannot
/// start from it (the accelerometer and magnetometer parallel, so no TRIAD frame), it is
/// refused with the estimate left exactly as it was before the gap, and the next usable
/// sample restarts the filter.
#[test]
fn a_sample_that_cannot_restart_after_a_gap_leaves_the_estimate_as_it_was() {
    let s = Sensors::default();
    for v in Variant::ALL {
        if v == Variant::Triad {
            // TRIAD per sample has no longest step: no gap.
            continue;
        }
        let mut sim = Sim::new(s, 6);
        let mut f = v.build::<f64>().unwrap();
        f.update(&sim.first().sample).unwrap();
        for _ in 0..300 {
            f.update(&sim.advance().sample).unwrap();
        }
        let estimate = |f: &AnyFilter<f64>| (f.nav_from_body(), f.attitude_covariance());
        let before = estimate(&f);
        let gap = |x: ImuSample<f64>| ImuSample { t: x.t + 5.0, ..x };
        // The first sample after the gap is refused as a jump.
        assert!(f.update(&gap(sim.advance().sample)).is_err(), "{v}");
        assert!(estimate(&f) == before, "{v}: the jump changed the estimate");
        // The second would restart the filter, but no frame can be made from it.
        let x = gap(sim.advance().sample);
        let parallel = ImuSample {
            mag: Some(x.accel * 4.0),
            ..x
        };
        match f.update(&parallel) {
            Err(e) => {
                assert!(
                    estimate(&f) == before,
                    "{v}: the refused restart ({e}) changed the estimate"
                );
                // The next usable sample restarts the filter.
                f.update(&gap(sim.advance().sample))
                    .unwrap_or_else(|e| panic!("{v}: no restart after a refused one: {e}"));
                assert!(f.status().initialised);
            }
            // Only the 6-axis ESKF starts from the accelerometer alone; every other variant
            // starts from a TRIAD frame.
            Ok(_) => assert_eq!(v, Variant::Eskf6d, "{v} started without a frame"),
        }
        for _ in 0..50 {
            f.update(&gap(sim.advance().sample))
                .unwrap_or_else(|e| panic!("{v}: after the restart: {e}"));
        }
        let q = f.nav_from_body().unwrap();
        assert!((q.coords.norm() - 1.0).abs() < 1e-9);
    }
}
