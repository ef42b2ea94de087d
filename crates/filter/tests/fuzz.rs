//! Every filter variant, fed a simulated run into which arbitrary faults are mixed (values
//! that are NaN, infinite, zero, huge, tiny or negated; the magnetometer along the
//! accelerometer; a missing gyro or magnetometer; a gyro stuck at a value or clipped;
//! timestamps that repeat, go back, jump or creep forward by a nanosecond), never panics and
//! never reports NaN: a sample is either refused with an error, the estimate exactly as it
//! was, or taken, the estimate then a finite unit quaternion with a finite covariance whose
//! diagonal is positive and a finite gyro bias. In `f64` and `f32`.

mod sim;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use sim::{Sensors, Sim};
use triaid_filter::measurement::{ImuSample, Real};
use triaid_filter::{AnyFilter, AttitudeFilter, Variant};

/// One vector of a sample.
#[derive(Debug, Clone, Copy)]
enum Field {
    Gyro,
    Accel,
    Mag,
}

/// What is done to one sample of the run.
#[derive(Debug, Clone, Copy)]
enum Fault {
    /// One component set to a value (NaN, an infinity, zero, huge, tiny).
    Value(Field, usize, f64),
    /// The whole vector scaled (0, 1e-30, 1e30, -1, ...).
    Scale(Field, f64),
    /// The magnetometer along the accelerometer (a degenerate TRIAD frame).
    MagAlongAccel(f64),
    /// No gyro value; no magnetometer value.
    NoGyro,
    NoMag,
    /// The gyro's value of the previous sample repeated (a frozen register).
    FrozenGyro,
    /// Each gyro axis clipped to this rate, rad/s.
    Clipped(f64),
    /// The timestamp moved by this much, s (back, repeated, a jump, a creep).
    Time(f64),
    /// The timestamp NaN or infinite.
    BadTime(f64),
}

fn field() -> impl Strategy<Value = Field> {
    prop_oneof![Just(Field::Gyro), Just(Field::Accel), Just(Field::Mag)]
}

fn odd_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(1e30),
        Just(-1e30),
        Just(1e-30),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        -1e4..1e4f64,
    ]
}

fn fault() -> impl Strategy<Value = Fault> {
    prop_oneof![
        (field(), 0..3usize, odd_value()).prop_map(|(f, i, v)| Fault::Value(f, i, v)),
        (
            field(),
            prop_oneof![
                Just(0.0),
                Just(1e-30),
                Just(1e-6),
                Just(1e6),
                Just(1e30),
                Just(-1.0)
            ]
        )
            .prop_map(|(f, k)| Fault::Scale(f, k)),
        prop_oneof![Just(1.0), Just(-1.0), Just(5.0)].prop_map(Fault::MagAlongAccel),
        Just(Fault::NoGyro),
        Just(Fault::NoMag),
        Just(Fault::FrozenGyro),
        prop_oneof![Just(0.0), Just(0.5), Just(4.36)].prop_map(Fault::Clipped),
        prop_oneof![
            Just(-0.5),
            Just(-0.01),
            Just(0.0),
            Just(1e-9),
            Just(0.3),
            Just(1.5),
            Just(100.0),
            Just(1e9)
        ]
        .prop_map(Fault::Time),
        prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]
            .prop_map(Fault::BadTime),
    ]
}

/// A run: the simulation's seed and, per sample, nothing or a fault (about one in four
/// samples faulted, in bursts as the strategy draws them).
fn run() -> impl Strategy<Value = (u64, Vec<Option<Fault>>)> {
    (
        0..1000u64,
        prop::collection::vec(
            prop_oneof![3 => Just(None), 1 => fault().prop_map(Some)],
            200..500,
        ),
    )
}

fn vector(s: &mut ImuSample<f64>, f: Field) -> Option<&mut Vector3<f64>> {
    match f {
        Field::Gyro => s.gyro.as_mut(),
        Field::Accel => Some(&mut s.accel),
        Field::Mag => s.mag.as_mut(),
    }
}

fn apply(fault: Fault, s: &mut ImuSample<f64>, previous_gyro: Option<Vector3<f64>>) {
    match fault {
        Fault::Value(f, i, v) => {
            if let Some(x) = vector(s, f) {
                x[i] = v;
            }
        }
        Fault::Scale(f, k) => {
            if let Some(x) = vector(s, f) {
                *x *= k;
            }
        }
        Fault::MagAlongAccel(k) => s.mag = Some(s.accel * k),
        Fault::NoGyro => s.gyro = None,
        Fault::NoMag => s.mag = None,
        Fault::FrozenGyro => s.gyro = previous_gyro.or(s.gyro),
        Fault::Clipped(r) => s.gyro = s.gyro.map(|w| w.map(|x| x.clamp(-r, r))),
        Fault::Time(d) => s.t += d,
        Fault::BadTime(t) => s.t = t,
    }
}

/// The estimate a refused sample must leave exactly as it was.
type Estimate<T> = (
    Option<UnitQuaternion<T>>,
    Option<Matrix3<T>>,
    Option<Vector3<T>>,
);

fn estimate<T: Real>(f: &AnyFilter<T>) -> Estimate<T> {
    (f.nav_from_body(), f.attitude_covariance(), f.gyro_bias())
}

fn feed<T: Real>(
    v: Variant,
    seed: u64,
    faults: &[Option<Fault>],
    cast: impl Fn(&ImuSample<f64>) -> ImuSample<T>,
) -> Result<(), TestCaseError> {
    let mut sim = Sim::new(Sensors::default(), seed);
    let mut f = v.build::<T>().expect("default configuration");
    // The simulation's clock; a moved timestamp moves one sample only.
    let mut previous_gyro = None;
    for (k, fault) in faults.iter().enumerate() {
        let clean = if k == 0 {
            sim.first().sample
        } else {
            sim.advance().sample
        };
        let mut s = clean;
        if let Some(fault) = fault {
            apply(*fault, &mut s, previous_gyro);
        }
        previous_gyro = clean.gyro;
        let before = estimate(&f);
        match f.update(&cast(&s)) {
            Ok(status) => prop_assert!(status.initialised, "{v}: not initialised at {k}"),
            Err(e) => {
                // The error names a cause (its text is what the user sees).
                prop_assert!(!e.to_string().is_empty());
                let after = estimate(&f);
                prop_assert!(
                    after == before,
                    "{v}: refused sample {k} ({e}) changed the estimate"
                );
            }
        }
        sim::check_estimate(&f, v, k).map_err(TestCaseError::fail)?;
    }
    Ok(())
}

/// The seed of this file's cases.
const SEED: u64 = 26001;

proptest! {
    #![proptest_config(sim::seeded(SEED, 1000))]

    #[test]
    fn faulted_runs_never_panic_nor_report_nan_f64((seed, faults) in run()) {
        for v in Variant::ALL {
            feed::<f64>(v, seed, &faults, |s| *s)?;
        }
    }

    #[test]
    fn faulted_runs_never_panic_nor_report_nan_f32((seed, faults) in run()) {
        let cast = |s: &ImuSample<f64>| ImuSample {
            t: s.t,
            gyro: s.gyro.map(|w| w.cast::<f32>()),
            accel: s.accel.cast::<f32>(),
            mag: s.mag.map(|m| m.cast::<f32>()),
        };
        for v in Variant::ALL {
            feed::<f32>(v, seed, &faults, cast)?;
        }
    }
}
