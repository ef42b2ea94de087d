//! Every bad input returns its error and leaves the source unchanged.

use nalgebra::Vector3;
use triaid_measurement::{
    Anchor, AttitudeObserver, GyroConfig, GyroIncrements, ImuSample, IncrementSource,
    MeasurementError, References, SampleField, TiltCompass, Triad, TriadConfig, Triaid,
    TriaidConfig, VectorNoise,
};

fn good(t: f64) -> ImuSample<f64> {
    ImuSample::new(
        t,
        Vector3::new(0.1, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 9.81),
        Some(Vector3::new(0.0, 20.0, -40.0)),
    )
}

fn triaid() -> Triaid<f64> {
    Triaid::new(TriaidConfig::default()).unwrap()
}

/// Feeds `bad` between two good samples and checks that the error is `expected` and that
/// the following increment is the one the source gives without the bad sample.
fn assert_rejected<S: IncrementSource<f64> + Clone>(
    src: &S,
    bad: ImuSample<f64>,
    expected: impl Fn(&MeasurementError) -> bool,
) {
    let mut clean = src.clone();
    let mut dirty = src.clone();
    clean.push(&good(0.0)).unwrap();
    dirty.push(&good(0.0)).unwrap();
    let err = dirty.push(&bad).unwrap_err();
    assert!(expected(&err), "unexpected error {err:?}");
    assert!(!format!("{err}").is_empty());
    let mut next = good(0.02);
    next.accel = Vector3::new(0.0, 0.3, 9.8);
    assert_eq!(clean.push(&next).unwrap(), dirty.push(&next).unwrap());
}

#[test]
fn non_finite_values_are_rejected() {
    let mut s = good(0.01);
    s.accel.x = f64::NAN;
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::NonFinite {
                field: SampleField::Accel,
                ..
            }
        )
    });
    let mut s = good(0.01);
    s.mag = Some(Vector3::new(f64::INFINITY, 0.0, 1.0));
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::NonFinite {
                field: SampleField::Mag,
                ..
            }
        )
    });
    let mut s = good(0.01);
    s.t = f64::NAN;
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::NonFinite {
                field: SampleField::Time,
                ..
            }
        )
    });
    let gyro = GyroIncrements::new(GyroConfig::<f64>::default()).unwrap();
    let mut s = good(0.01);
    s.gyro.as_mut().unwrap().z = f64::NEG_INFINITY;
    assert_rejected(&gyro, s, |e| {
        matches!(
            e,
            MeasurementError::NonFinite {
                field: SampleField::Gyro,
                ..
            }
        )
    });
    // Even a sample without a fresh magnetometer value has its accelerometer checked.
    let mut s = good(0.01);
    s.mag = None;
    s.accel.y = f64::NAN;
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::NonFinite {
                field: SampleField::Accel,
                ..
            }
        )
    });
}

#[test]
fn zero_vectors_are_rejected() {
    let mut s = good(0.01);
    s.accel = Vector3::zeros();
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::ZeroVector {
                field: SampleField::Accel,
                ..
            }
        )
    });
    let mut s = good(0.01);
    s.mag = Some(Vector3::new(1e-300, 0.0, 0.0));
    assert_rejected(&triaid(), s, |e| {
        matches!(
            e,
            MeasurementError::ZeroVector {
                field: SampleField::Mag,
                ..
            }
        )
    });
}

#[test]
fn out_of_range_values_are_rejected() {
    use triaid_measurement::MAX_GYRO_RATE;
    let gyro = GyroIncrements::new(GyroConfig::default()).unwrap();
    let out_of_range = |field: SampleField| move |e: &MeasurementError| matches!(e, MeasurementError::OutOfRange { field: f, .. } if *f == field);
    // A rate above MAX_GYRO_RATE on one axis, either sign; at the limit it is taken.
    for v in [MAX_GYRO_RATE * 1.01, -1e30, f64::MAX] {
        let mut s = good(0.01);
        s.gyro = Some(Vector3::new(0.0, v, 0.0));
        assert_rejected(&gyro, s, out_of_range(SampleField::Gyro));
        assert!(s.check_all().is_err());
    }
    let mut s = good(0.01);
    s.gyro = Some(Vector3::new(MAX_GYRO_RATE, 0.0, -MAX_GYRO_RATE));
    assert!(s.check_gyro().is_ok());
    // A vector whose length overflows (each component finite).
    let mut s = good(0.01);
    s.accel = Vector3::new(f64::MAX, f64::MAX, 0.0);
    assert_rejected(&triaid(), s, out_of_range(SampleField::Accel));
    // A magnetometer value no longer than its noise's standard deviation (0.2 µT by
    // default): no direction. Just above it, a frame is made.
    let std = TriadConfig::<f64>::default()
        .mag_noise
        .axis_variance()
        .sqrt();
    let mut s = good(0.01);
    s.mag = Some(Vector3::new(0.0, 0.5, -0.8).normalize() * std * 0.99);
    assert_rejected(&triaid(), s, out_of_range(SampleField::Mag));
    let mut s = good(0.01);
    s.mag = Some(Vector3::new(0.0, 0.5, -0.8).normalize() * std * 1.01);
    let mut src = triaid();
    src.push(&good(0.0)).unwrap();
    assert!(src.push(&s).is_ok());
}

#[test]
fn near_parallel_vectors_are_rejected() {
    for anchor in [Anchor::Accelerometer, Anchor::Magnetometer] {
        let cfg = TriaidConfig {
            triad: TriadConfig {
                anchor,
                ..TriadConfig::default()
            },
            ..TriaidConfig::default()
        };
        let src = Triaid::new(cfg).unwrap();
        // 2 deg apart, below the default 5 deg; and anti-parallel at 178 deg.
        for angle in [2f64, 178.0] {
            let mut s = good(0.01);
            let a = angle.to_radians();
            s.mag = Some(Vector3::new(a.sin(), 0.0, a.cos()) * 45.0);
            assert_rejected(
                &src,
                s,
                |e| matches!(e, MeasurementError::NearlyParallel { angle_deg, .. } if (angle_deg - 2.0).abs() < 1e-6),
            );
        }
    }
}

#[test]
fn time_must_increase_and_not_jump() {
    for t in [0.0, -0.01] {
        assert_rejected(&triaid(), good(t), |e| {
            matches!(e, MeasurementError::NonIncreasingTime { .. })
        });
        let gyro = GyroIncrements::new(GyroConfig::<f64>::default()).unwrap();
        assert_rejected(&gyro, good(t), |e| {
            matches!(e, MeasurementError::NonIncreasingTime { .. })
        });
    }
    assert_rejected(
        &triaid(),
        good(5.0),
        |e| matches!(e, MeasurementError::TimeJump { max_dt, .. } if *max_dt == 1.0),
    );
}

#[test]
fn observers_need_a_magnetometer_value() {
    let refs = References::from_inclination_declination(1.0, 0.0);
    let triad = Triad::new(TriadConfig::<f64>::default(), refs).unwrap();
    let compass = TiltCompass::new(TriadConfig::<f64>::default(), 0.0).unwrap();
    let mut s = good(0.0);
    s.mag = None;
    assert!(matches!(
        triad.observe(&s),
        Err(MeasurementError::MissingMagnetometer { .. })
    ));
    assert!(matches!(
        compass.observe(&s),
        Err(MeasurementError::MissingMagnetometer { .. })
    ));
}

#[test]
fn invalid_configurations_are_rejected() {
    let bad_angle = TriadConfig {
        min_angle: 0.0,
        ..TriadConfig::<f64>::default()
    };
    assert!(matches!(
        Triad::new(
            bad_angle,
            References::from_inclination_declination(1.0, 0.0)
        ),
        Err(MeasurementError::InvalidConfig {
            field: "min_angle",
            ..
        })
    ));
    let bad_noise = TriadConfig {
        accel_noise: VectorNoise::white(f64::NAN),
        ..TriadConfig::default()
    };
    assert!(Triaid::new(TriaidConfig {
        triad: bad_noise,
        ..TriaidConfig::default()
    })
    .is_err());
    assert!(Triaid::new(TriaidConfig::<f64> {
        max_dt: Some(-1.0),
        ..TriaidConfig::default()
    })
    .is_err());
    assert!(GyroIncrements::new(GyroConfig::<f64> {
        noise_density: -1.0,
        ..GyroConfig::default()
    })
    .is_err());
    // References closer to parallel than the minimum angle.
    let vertical_field = References::from_field(Vector3::new(0.0, 0.01, -1.0)).unwrap();
    assert!(Triad::new(TriadConfig::<f64>::default(), vertical_field).is_err());
    assert!(References::<f64>::from_field(Vector3::zeros()).is_err());
}

/// A sample without a gyro value: the gyro source refuses it with `MissingGyro` at its time
/// and is unchanged; TRIAID (which does not use the gyro) takes it as it takes any other;
/// `check_all` accepts it (a missing value is not a bad one) but not a NaN present value.
#[test]
fn a_missing_gyro_is_refused_by_the_gyro_source_only() {
    let gyro = GyroIncrements::new(GyroConfig::<f64>::default()).unwrap();
    let g = good(0.01);
    let s = ImuSample::without_gyro(g.t, g.accel, g.mag);
    assert_rejected(
        &gyro,
        s,
        |e| matches!(e, MeasurementError::MissingGyro { t } if *t == 0.01),
    );
    assert_eq!(s.check_all(), Ok(()));
    assert_eq!(
        s.check_gyro(),
        Err(MeasurementError::MissingGyro { t: 0.01 })
    );
    let mut with = triaid();
    let mut without = triaid();
    with.push(&good(0.0)).unwrap();
    without.push(&good(0.0)).unwrap();
    assert_eq!(with.push(&g).unwrap(), without.push(&s).unwrap());
}
