//! The increment seam: the ESKF propagates from any `IncrementSource`, by what each increment
//! says it is (white or with shared endpoints; with or without the gyro's bias); a source
//! that wraps a built-in one gives the built-in results bit for bit; increments that do not
//! match the configured propagation are refused, and TRIAID's errors are named TRIAID's.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use sim::{Sensors, Sim};
use triaid_filter::measurement::{
    AngularIncrement, GyroIncrements, ImuSample, IncrementSource, MeasurementError, SampleField,
    Triaid, TriaidConfig,
};
use triaid_filter::{AnyFilter, AttitudeFilter, Eskf, FilterError, Variant};

/// A custom source that forwards another's increments (a user's own type, not a built-in).
#[derive(Debug, Clone)]
struct Forward<S>(S);

impl<S: IncrementSource<f64>> IncrementSource<f64> for Forward<S> {
    fn push(
        &mut self,
        sample: &ImuSample<f64>,
    ) -> Result<Option<AngularIncrement<f64>>, MeasurementError> {
        self.0.push(sample)
    }

    fn reset(&mut self) {
        self.0.reset();
    }
}

fn samples(seconds: f64) -> Vec<ImuSample<f64>> {
    let s = Sensors {
        bias: Vector3::new(0.3, -0.2, 0.1) * 1f64.to_radians(),
        ..Sensors::default()
    };
    let mut sim = Sim::new(s, 11);
    let mut out = vec![sim.first().sample];
    while sim.advance_time() < seconds {
        out.push(sim.advance().sample);
    }
    out
}

/// Runs both filters over `samples`; asserts that every step agrees exactly.
fn assert_same_run(
    a: &mut impl AttitudeFilter<f64>,
    b: &mut impl AttitudeFilter<f64>,
    samples: &[ImuSample<f64>],
) {
    for s in samples {
        let (sa, sb) = (a.update(s).copied(), b.update(s).copied());
        assert_eq!(format!("{sa:?}"), format!("{sb:?}"), "t = {}", s.t);
        assert_eq!(a.nav_from_body(), b.nav_from_body(), "t = {}", s.t);
        assert_eq!(a.attitude_covariance(), b.attitude_covariance());
        assert_eq!(a.gyro_bias(), b.gyro_bias());
    }
}

#[test]
fn a_custom_source_gives_the_built_in_results_bit_for_bit() {
    let samples = samples(20.0);
    for v in [
        Variant::Eskf,
        Variant::EskfGyroVector,
        Variant::EskfGyroTriaid,
    ] {
        let c = v.eskf_config::<f64>().unwrap();
        let source = Forward(GyroIncrements::new(c.gyro).unwrap());
        let mut custom = Eskf::with_source(c, source).unwrap();
        assert_same_run(&mut Eskf::new(c).unwrap(), &mut custom, &samples);
    }
    // TRIAID propagation, with the frames' shared noise, through a user's type as well; and
    // through `AnyFilter`.
    let c = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    let triaid = c.triaid.unwrap();
    let source = Forward(
        Triaid::new(TriaidConfig {
            triad: triaid.triad,
            max_dt: c.gyro.max_dt,
            ..TriaidConfig::default()
        })
        .unwrap(),
    );
    let mut custom = AnyFilter::Eskf(Eskf::with_source(c, source).unwrap());
    assert_same_run(
        &mut Variant::EskfTriaid.build().unwrap(),
        &mut custom,
        &samples,
    );
}

#[test]
fn increments_that_do_not_match_the_propagation_are_refused_without_a_change() {
    let samples = samples(1.0);
    // TRIAID increments in a filter configured for white (gyro) increments.
    let c = Variant::EskfGyroVector.eskf_config::<f64>().unwrap();
    let mut f = Eskf::with_source(c, Triaid::new(TriaidConfig::default()).unwrap()).unwrap();
    f.update(&samples[0]).unwrap();
    let before = f;
    let err = f.update(&samples[1]).unwrap_err();
    assert!(
        matches!(
            err,
            FilterError::IncompatibleIncrement {
                increment: SampleField::Triaid,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(format!("{f:?}"), format!("{before:?}"), "the state changed");
    // Gyro increments in a filter configured for TRIAID propagation.
    let c = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    let mut f = Eskf::with_source(c, GyroIncrements::new(c.gyro).unwrap()).unwrap();
    f.update(&samples[0]).unwrap();
    let err = f.update(&samples[1]).unwrap_err();
    assert!(
        matches!(
            err,
            FilterError::IncompatibleIncrement {
                increment: SampleField::Gyro,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_bad_triaid_increment_is_named_as_triaid() {
    let samples = samples(1.0);
    let c = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    let mut f = Eskf::new(c).unwrap();
    f.update(&samples[0]).unwrap();
    let mut source = Triaid::new(TriaidConfig::default()).unwrap();
    let mut inc = None;
    for s in &samples {
        if let Some(i) = source.push(s).unwrap() {
            inc = Some(i);
            break;
        }
    }
    let mut inc = inc.expect("a TRIAID increment");
    inc.dtheta.x = f64::NAN;
    let err = f.predict(&inc).unwrap_err();
    assert_eq!(
        err,
        FilterError::Measurement(MeasurementError::NonFinite {
            field: SampleField::Triaid,
            t: inc.t
        })
    );
    assert!(err.to_string().contains("TRIAID increment"), "{err}");
}

#[test]
fn the_bias_estimate_is_subtracted_only_from_increments_that_carry_it() {
    let samples = samples(1.0);
    let c = Variant::EskfGyroVector.eskf_config::<f64>().unwrap();
    let mut f = Eskf::new(c).unwrap();
    f.update(&samples[0]).unwrap();
    // A bias estimate far from zero.
    f.correct_zero_rate(&Vector3::new(0.02, -0.01, 0.03), 10.0);
    let bias = f.gyro_bias().unwrap();
    assert!(bias.norm() > 1e-3, "{bias}");
    let white = |carries_gyro_bias| AngularIncrement {
        t: 1.0,
        dt: 0.01,
        dtheta: Vector3::new(0.01, 0.02, -0.01),
        covariance: nalgebra::Matrix3::identity() * 1e-8,
        endpoints: None,
        carries_gyro_bias,
    };
    for carries in [false, true] {
        let mut g = f;
        let q0 = g.nav_from_body().unwrap();
        let inc = white(carries);
        g.predict(&inc).unwrap();
        let turn = if carries {
            inc.dtheta - bias * inc.dt
        } else {
            inc.dtheta
        };
        let want = q0 * UnitQuaternion::from_scaled_axis(turn);
        let got = g.nav_from_body().unwrap();
        assert!(
            got.angle_to(&want) < 1e-12,
            "carries {carries}: {}",
            got.angle_to(&want)
        );
        // The attitude-bias cross-covariance is zero here (only the bias was observed); an
        // increment that carries the bias couples them (`-dt P_bb`), a bias-free one does not.
        let cross = |p: &nalgebra::SMatrix<f64, 10, 10>| {
            triaid_filter::eskf::block(p, triaid_filter::eskf::ATT, triaid_filter::eskf::BIAS)
                .norm()
        };
        assert_eq!(cross(f.covariance()), 0.0);
        assert_eq!(cross(g.covariance()) > 0.0, carries, "carries {carries}");
    }
}
