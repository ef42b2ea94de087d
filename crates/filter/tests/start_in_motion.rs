//! A start in motion: the first sample's specific force is taken as the vertical, so a body
//! that accelerates then starts tilted by its horizontal acceleration over g. The start's
//! covariance holds that tilt (`Eskf::initialise`, `Eskf::initialise_tilt`): each horizontal
//! axis gets the square of the sample's relative norm deviation (the acceleration's vertical
//! part, taken as isotropic), less what the noise and the residual bias explain; at rest it
//! is TRIAD's alone.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{presets, AttitudeFilter, Eskf, Variant};

/// Gravity of the start samples, m/s² (the filter's own figure, so that a sample without
/// acceleration has no norm deviation).
const G: f64 = presets::STANDARD_GRAVITY;

/// The nav-frame field, µT (ENU: north and down, a 45 deg dip, far from the vertical whatever
/// the start tilt).
fn field() -> Vector3<f64> {
    Vector3::new(0.0, 30.0, -30.0)
}

/// The first sample of a body at `truth` with linear acceleration `a` (nav frame, m/s²).
fn first_sample(truth: &UnitQuaternion<f64>, a: &Vector3<f64>) -> ImuSample<f64> {
    ImuSample {
        t: 0.0,
        gyro: Some(Vector3::zeros()),
        accel: truth.inverse_transform_vector(&(Vector3::z() * G + a)),
        mag: Some(truth.inverse_transform_vector(&field())),
    }
}

/// The filter `variant` started on `sample`: its tilt error, rad² (both horizontal axes),
/// and the tilt variance it reports, rad² (both axes).
fn start(variant: Variant, sample: &ImuSample<f64>, truth: &UnitQuaternion<f64>) -> (f64, f64) {
    let mut f = Eskf::new(variant.eskf_config::<f64>().unwrap()).unwrap();
    f.update(sample).unwrap();
    let q = f.nav_from_body().unwrap();
    let p = f.attitude_covariance().unwrap();
    let up = q.inverse_transform_vector(&Vector3::z());
    let tilt = Matrix3::identity() - up * up.transpose();
    // Body-frame error `q_true = q_est Exp(e)`; its tilt part.
    let e = (q.inverse() * truth).scaled_axis();
    ((tilt * e).norm_squared(), (tilt * p * tilt).trace())
}

/// Started on random attitudes with an acceleration drawn from N(0, 1 m/s²) per nav axis:
/// over the runs the mean reported tilt variance matches the mean squared tilt error. (Per
/// run the ratio is an F(2, 1) variable, which has no mean: one sample's norm tells the
/// acceleration's size only on average.) The squared tilt error of a run, (a_h / g)² over
/// both axes, is a chi-square(2) of relative standard deviation 1 and the reported variance
/// a chi-square(1) of relative standard deviation sqrt(2) (twice its axis' share): over K
/// runs their means' ratio has a relative standard deviation of about sqrt(3 / K) (0.087
/// for 400), bound 1 ± 4 of it. Without the term the start reports the white noise alone
/// (0.1 m/s² per axis, 30 times less variance here). Both the 9-axis and the 6-axis start.
#[test]
fn a_start_in_motion_reports_the_tilt_its_acceleration_holds() {
    const RUNS: usize = 400;
    let sigma = 1.0;
    let draw = Normal::new(0.0, sigma).unwrap();
    let mut rng = StdRng::seed_from_u64(11);
    let bound = 4.0 * (3.0 / RUNS as f64).sqrt();
    for variant in [Variant::Eskf, Variant::Eskf6d] {
        let (mut err, mut var) = (0.0, 0.0);
        for _ in 0..RUNS {
            let axis = Vector3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            let truth = UnitQuaternion::from_scaled_axis(axis * 1.5);
            let a = Vector3::from_fn(|_, _| draw.sample(&mut rng));
            let (e, v) = start(variant, &first_sample(&truth, &a), &truth);
            err += e;
            var += v;
        }
        let ratio = var / err;
        eprintln!("{variant}: mean reported / mean squared tilt error at the start {ratio:.3}");
        assert!((ratio - 1.0).abs() < bound, "{variant}: ratio {ratio:.3}");
    }
}

/// At rest the norm deviation is the sensor's own error: a specific force longer than g by
/// the noise and the residual bias (here 1 %, under the 1 % noise of the start's 0.1 m/s²)
/// adds nothing, and the start is TRIAD's (the covariance at exactly g, whose tilt part is
/// the noise over the norm squared).
#[test]
fn at_rest_the_start_covariance_is_the_noise_alone() {
    let truth = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 1.0));
    let (_, exact) = start(
        Variant::Eskf,
        &first_sample(&truth, &Vector3::zeros()),
        &truth,
    );
    let mut longer = first_sample(&truth, &Vector3::zeros());
    longer.accel *= 1.01;
    let (_, at_rest) = start(Variant::Eskf, &longer, &truth);
    assert!(
        (at_rest * 1.01f64.powi(2) / exact - 1.0).abs() < 1e-9,
        "{at_rest:e} against {exact:e} / 1.01²"
    );
    // Beyond the noise it grows: 5 % longer adds about (0.05)² - (0.0102)² - (0.003)² per axis.
    let mut moving = first_sample(&truth, &Vector3::zeros());
    moving.accel *= 1.05;
    let (_, var) = start(Variant::Eskf, &moving, &truth);
    let exact = exact / 1.05f64.powi(2);
    let added =
        0.05f64.powi(2) - (0.1 / (1.05 * G)).powi(2) - (presets::ACCEL_RESIDUAL_BIAS / G).powi(2);
    assert!(
        ((var - exact) / (2.0 * added) - 1.0).abs() < 0.02,
        "{var:e} - {exact:e} against 2 x {added:e}"
    );
}
