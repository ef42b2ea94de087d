//! The reported attitude covariance covers the errors the ESKF cannot see: an accelerometer
//! bias (`GravityConfig::residual_bias`), the linear acceleration the low-pass leaves
//! (`GravityConfig::report_acceleration`), the gyro's rate error in it
//! (`GravityConfig::rate_error`), the heading error that tilt drags with it, and the spread of
//! the field's direction where the sensor moves
//! (`HeadingConfig::report_field_spread`), and where the TRIAD frames are the only tilt
//! reference, the accelerometer bias in them (`TriaidFusionConfig::residual_bias`); none
//! changes the estimate.

mod sim;

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sim::{
    back_and_forth_accel, eskf_config, heading_and_tilt_variance, inclination_error, lowpass_kept,
    Sensors, Sim, Step, BACK_AND_FORTH_PERIODS,
};
use triaid_filter::{AttitudeFilter, Eskf, EskfConfig, Variant};

/// Heading error, rad: the angle about the nav vertical of `est truth⁻¹`, within [-pi, pi]
/// (of whichever sign of the quaternion has `w >= 0`).
fn heading_error(est: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> f64 {
    let e = est * truth.inverse();
    2.0 * (e.k * e.w.signum()).atan2(e.w.abs())
}

/// The sensor at rest for 10 s with an accelerometer bias drawn per run from N(0, sigma²)
/// per axis (3 mg, the preset): the estimate's tilt follows the biased specific force, so its
/// inclination error is the bias across the vertical over g, which no update can see. With
/// the residual bias (`residual` sets it on `config`) at sigma, the reported tilt variance
/// covers it: over the runs the mean of `error² / tilt variance` is 1 (each term is about
/// chi-square(2) / 2, variance 1, so the mean of K runs has standard deviation 1 / sqrt(K):
/// bound 5 / sqrt(K)). Without it the covariance claims far more (the noise alone, about 30
/// times less variance).
fn accelerometer_bias_covered(variant: Variant, residual: fn(&mut EskfConfig<f64>, f64)) {
    const RUNS: usize = 300;
    let sigma = triaid_filter::presets::ACCEL_RESIDUAL_BIAS;
    let draw = Normal::new(0.0, sigma).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let run = |s: Sensors, config: EskfConfig<f64>, seed: u64| {
        let mut sim = Sim::new(s, seed);
        sim.envelope = |_| 0.0;
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let mut truth = UnitQuaternion::identity();
        while sim.advance_time() < 10.0 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
            truth = st.truth;
        }
        let q = f.nav_from_body().unwrap();
        let (_, tilt) = heading_and_tilt_variance(&q, &f.attitude_covariance().unwrap());
        inclination_error(&q, &truth).powi(2) / tilt
    };
    let (mut covered, mut alone) = (0.0, 0.0);
    for k in 0..RUNS {
        let s = Sensors {
            accel_bias: Vector3::from_fn(|_, _| draw.sample(&mut rng)),
            ..Sensors::default()
        };
        let mut config = eskf_config(variant, &s);
        residual(&mut config, sigma);
        covered += run(s, config, 100 + k as u64);
        if k < 20 {
            residual(&mut config, 0.0);
            alone += run(s, config, 100 + k as u64);
        }
    }
    let (covered, alone) = (covered / RUNS as f64, alone / 20.0);
    let bound = 5.0 / (RUNS as f64).sqrt();
    eprintln!(
        "{}: mean error² / tilt variance: {covered:.3} (bound 1 ± {bound:.3}); without the bias {alone:.1}",
        variant.name()
    );
    assert!((covered - 1.0).abs() < bound, "{covered}");
    assert!(alone > 5.0, "{alone}");
}

/// [`accelerometer_bias_covered`] for the gravity observation (`GravityConfig::residual_bias`).
#[test]
fn an_accelerometer_bias_is_covered_by_the_reported_tilt_variance() {
    accelerometer_bias_covered(Variant::Eskf, |c, b| {
        c.gravity.as_mut().unwrap().residual_bias = b;
    });
}

/// [`accelerometer_bias_covered`] where the TRIAD frames are the only tilt reference
/// (`eskf-gyro-triaid`, `TriaidFusionConfig::residual_bias`): a bias tilts every frame's
/// anchor alike.
#[test]
fn an_accelerometer_bias_in_the_frames_is_covered_by_the_reported_tilt_variance() {
    accelerometer_bias_covered(Variant::EskfGyroTriaid, |c, b| {
        c.triaid.as_mut().unwrap().residual_bias = b;
    });
}

/// The field's direction at the sensor, a unit vector `u` (the default field: north, 68 deg
/// down), turned by small rotations about two axes across it: `x` (east, which moves the dip)
/// and `u x x` (which moves the direction east, turning its azimuth by the angle over
/// cos(dip)), each by 3 deg with periods of 12 and 17 s: a field whose direction wanders alike
/// in every direction on the sphere, as it does from place to place indoors.
fn wandering(t: f64) -> Vector3<f64> {
    let s = Sensors::default();
    let u = s.field.normalize();
    let across = u.cross(&Vector3::x());
    let a = 3f64.to_radians();
    let w = Vector3::x() * (a * (std::f64::consts::TAU * t / 12.0).sin())
        + across * (a * (std::f64::consts::TAU * t / 17.0 + 1.0).sin());
    UnitQuaternion::from_scaled_axis(w).transform_vector(&s.field) - s.field
}

/// A sensor turning in the field of [`wandering`]: the magnetometer's heading reference errs
/// by up to 3 deg / cos(68 deg) = 8 deg, correlated over seconds, which the filter follows
/// with its gain. The reported heading variance adds the spread it learns from the accepted
/// values' dip: the dip's wander low-passed over 1 s, mean square 3² / 2 deg² times the
/// low-pass's 1 / (1 + (2 pi 1 s / 12 s)²) = 0.785, over cos²(dip), within 20 % (the mean
/// square's ripple over its 20 s averaging, about 5 %, and the estimate's own dip errors).
/// Taken as alike in azimuth, the spread covers the heading error: the mean of `error² /
/// heading variance` from 60 s on is below 1, while without it the covariance claims
/// far more. The estimate is the same with and without.
#[test]
fn a_wandering_field_direction_is_covered_by_the_reported_heading_variance() {
    let s = Sensors::default();
    let run = |report: bool| {
        let mut config = eskf_config(Variant::Eskf, &s);
        config.heading.as_mut().unwrap().report_field_spread = report;
        // The carried-field tracker would take part of the wander for a carried field and
        // report its heading share too: off, so that the spread's share is seen alone.
        config.carried_field = None;
        let mut sim = Sim::new(s, 21);
        sim.disturbance = wandering;
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut ratio, mut n, mut estimates, mut last) = (0.0, 0usize, Vec::new(), (0.0, 0.0));
        while sim.advance_time() < 120.0 {
            let st = sim.advance();
            f.update(&st.sample).unwrap();
            let q = f.nav_from_body().unwrap();
            estimates.push(q);
            if st.sample.t >= 60.0 {
                let (h, tilt) = heading_and_tilt_variance(&q, &f.attitude_covariance().unwrap());
                ratio += heading_error(&q, &st.truth).powi(2) / h;
                n += 1;
                last = (h, tilt);
            }
        }
        (ratio / n as f64, estimates, last)
    };
    let (with, est_with, (h_with, _)) = run(true);
    let (without, est_without, (h_without, _)) = run(false);
    assert_eq!(
        est_with, est_without,
        "the estimate must not depend on what is reported"
    );
    let dip = -(s.field.z / s.field.norm()).asin();
    let lowpass = 1.0 / (1.0 + (std::f64::consts::TAU / 12.0).powi(2));
    let expected = 3f64.to_radians().powi(2) / 2.0 * lowpass / dip.cos().powi(2);
    let learnt = h_with - h_without;
    eprintln!(
        "heading variance added {:.2} deg² (expected {:.2}); mean error² / variance {with:.3} \
         with it, {without:.1} without",
        learnt.to_degrees().to_degrees(),
        expected.to_degrees().to_degrees()
    );
    assert!(
        (learnt / expected - 1.0).abs() < 0.2,
        "{learnt} vs {expected}"
    );
    assert!(with < 1.0, "{with}");
    assert!(without > 10.0, "{without}");
}

/// The means over a run, from 20 s on, of `error² / variance` and of the variance, rad², of
/// the tilt (both axes) and of the heading, and of the measured squared rate, (rad/s)².
#[derive(Default)]
struct Covered {
    tilt_ratio: f64,
    tilt_variance: f64,
    heading_ratio: f64,
    heading_variance: f64,
    rate2: f64,
}

/// One 80 s run of an ESKF with `config` on `s` (simulation seed `sim_seed`), the linear
/// acceleration `accel(t)` (nav frame, m/s²) added to the accelerometer: what the reported
/// covariance covers from 20 s on, and the estimates.
fn covered(
    config: EskfConfig<f64>,
    s: Sensors,
    sim_seed: u64,
    accel: impl Fn(f64) -> Vector3<f64>,
) -> (Covered, Vec<UnitQuaternion<f64>>) {
    covered_with(config, s, sim_seed, |st| {
        st.sample.accel += st.truth.inverse() * accel(st.sample.t);
    })
}

/// [`covered`] with each simulated step changed by `change` before the filter sees it.
fn covered_with(
    config: EskfConfig<f64>,
    s: Sensors,
    sim_seed: u64,
    mut change: impl FnMut(&mut Step),
) -> (Covered, Vec<UnitQuaternion<f64>>) {
    let mut sim = Sim::new(s, sim_seed);
    let mut f = Eskf::new(config).unwrap();
    f.update(&sim.first().sample).unwrap();
    let mut c = Covered::default();
    let (mut n, mut estimates) = (0usize, Vec::new());
    while sim.advance_time() < 80.0 {
        let mut st = sim.advance();
        let t = st.sample.t;
        change(&mut st);
        f.update(&st.sample).unwrap();
        let q = f.nav_from_body().unwrap();
        estimates.push(q);
        if t >= 20.0 {
            let (heading, tilt) = heading_and_tilt_variance(&q, &f.attitude_covariance().unwrap());
            c.tilt_ratio += inclination_error(&q, &st.truth).powi(2) / tilt;
            c.tilt_variance += tilt;
            c.heading_ratio += heading_error(&q, &st.truth).powi(2) / heading;
            c.heading_variance += heading;
            c.rate2 += st.sample.gyro.unwrap().norm_squared();
            n += 1;
        }
    }
    let n = n as f64;
    for v in [
        &mut c.tilt_ratio,
        &mut c.tilt_variance,
        &mut c.heading_ratio,
        &mut c.heading_variance,
        &mut c.rate2,
    ] {
        *v /= n;
    }
    (c, estimates)
}

/// The sensors of the back-and-forth runs: turning slowly (0.3 rad/s per component).
fn back_and_forth_sensors() -> Sensors {
    Sensors {
        rate_amplitude: 0.3,
        ..Sensors::default()
    }
}

/// One 80 s run of `variant` on [`back_and_forth_sensors`], moved back and forth by a
/// sinusoid of 1 m/s² per nav axis ([`BACK_AND_FORTH_PERIODS`], a phase per `seed`), with
/// `report_acceleration` as given: what the reported covariance covers, and the estimates.
fn back_and_forth(
    variant: Variant,
    seed: u64,
    report: bool,
) -> (Covered, Vec<UnitQuaternion<f64>>) {
    let s = back_and_forth_sensors();
    let mut config = eskf_config(variant, &s);
    config.gravity.as_mut().unwrap().report_acceleration = report;
    covered(config, s, 300 + seed, |t| {
        back_and_forth_accel(t, seed, 1.0)
    })
}

/// A sensor turning while it is moved back and forth along every axis
/// ([`back_and_forth`]). The 3 s low-pass (inertial in effect, see the ESKF's module
/// documentation) keeps `1 / sqrt(1 + (2 pi tau / P)²)` of each sinusoid: 0.19-0.27, a tilt
/// of 0.8-1.1 deg rms that the gravity updates take for gravity. The reported tilt variance
/// adds, per axis, the low-passed mean square of the low-passed vector's relative norm
/// deviation, here the up axis's share: `(0.23 m/s² / g)² / 2` (0.94 deg rms). Time-averaged
/// over 60 s it is within 25 % of that (measured 0.976-1.006 times it; the 3 s average of the
/// squared sinusoid ripples by 12 %, the 10 s mean it is taken about removes 7 % of its
/// amplitude). The estimate follows the low-passed vector only through its gains, which
/// smooth it further: the reported variance covers its error (mean of `error² / tilt
/// variance` from 20 s on, over the runs, below 1: measured 0.22), while without the added
/// share the covariance claims hundreds of times less (301). The estimate is the same with
/// and without.
#[test]
fn an_unaveraged_linear_acceleration_is_covered_by_the_reported_tilt_variance() {
    const RUNS: u64 = 10;
    let s = back_and_forth_sensors();
    let tau = triaid_filter::presets::ACCEL_LOWPASS_TAU;
    let expected = (lowpass_kept(tau, BACK_AND_FORTH_PERIODS[2]) / s.g).powi(2) / 2.0;
    let (mut with, mut without) = (0.0, 0.0);
    for seed in 0..RUNS {
        let (c_with, e_with) = back_and_forth(Variant::Eskf, seed, true);
        let (c_without, e_without) = back_and_forth(Variant::Eskf, seed, false);
        assert_eq!(
            e_with, e_without,
            "the estimate must not depend on what is reported"
        );
        // Both tilt axes: twice the per-axis share.
        let added = (c_with.tilt_variance - c_without.tilt_variance) / 2.0;
        assert!(
            (added / expected - 1.0).abs() < 0.25,
            "seed {seed}: added {:.3} deg rms per axis, expected {:.3}",
            added.sqrt().to_degrees(),
            expected.sqrt().to_degrees()
        );
        eprintln!("seed {seed}: added / expected {:.3}", added / expected);
        with += c_with.tilt_ratio / RUNS as f64;
        without += c_without.tilt_ratio / RUNS as f64;
    }
    eprintln!(
        "mean error² / tilt variance {with:.3}; without the acceleration's share {without:.1}"
    );
    assert!(with < 1.0, "{with}");
    assert!(without > 100.0, "{without}");
}

/// The tilt error the acceleration leaves ([`back_and_forth`]) drags the heading with it: the
/// heading observation turns the estimate until the field's horizontal part points north
/// again, so a tilt `a` about magnetic north comes with a heading error of `-tan(dip) a`
/// (the estimate turned about the field), while a tilt about east only moves the dip. The
/// reported covariance adds to the heading `tan²(dip)` times the tilt variance it adds per
/// axis: within 15 % (measured 0.98-1.07; the filter's `tan` is that of the dip it learnt,
/// whose error of up to the 1 deg tilt error moves `tan²(68 deg)` by up to 11 %). It covers
/// the heading error of `eskf-gyro-vector` (mean `error² / heading variance` below 1:
/// measured 0.31), which without the acceleration's share it does not (above 1: measured
/// 1.9; 5.7 before the gravity updates learnt the bias more slowly in acceleration,
/// `GravityConfig::acceleration_weighted_bias`: the bias they learnt from it turned the
/// heading too). In `eskf` the TRIAD frames' heading
/// is measured with the raw accelerometer's tilt, which carries the whole sinusoid, so its
/// heading error (1.4, 9.1 without) is covered by less: weighing the frames by that tilt
/// was tried, and costs BROAD 0.012 deg.
#[test]
fn the_heading_a_tilt_error_drags_is_covered_by_the_reported_heading_variance() {
    const RUNS: u64 = 10;
    let s = back_and_forth_sensors();
    let dip = (-s.field.z / s.field.norm()).asin();
    let (mut with, mut without) = (0.0, 0.0);
    for seed in 0..RUNS {
        let (c_with, _) = back_and_forth(Variant::EskfGyroVector, seed, true);
        let (c_without, _) = back_and_forth(Variant::EskfGyroVector, seed, false);
        let tilt_added = (c_with.tilt_variance - c_without.tilt_variance) / 2.0;
        let heading_added = c_with.heading_variance - c_without.heading_variance;
        let r = heading_added / (dip.tan().powi(2) * tilt_added);
        eprintln!(
            "seed {seed}: heading added / (tan² dip x tilt added) {r:.3}; error² / variance \
             {:.3} ({:.3} without)",
            c_with.heading_ratio, c_without.heading_ratio
        );
        assert!((r - 1.0).abs() < 0.15, "seed {seed}: {r}");
        with += c_with.heading_ratio / RUNS as f64;
        without += c_without.heading_ratio / RUNS as f64;
    }
    eprintln!(
        "mean error² / heading variance {with:.3}; without the acceleration's share {without:.1}"
    );
    assert!(with < 1.0, "{with}");
    assert!(without > 1.0, "{without}");
}

/// Ten runs of a share of the reported tilt variance that goes with the squared rate, each
/// with the share and without (`run(seed, with)`): the estimate is the same; the variance it
/// adds per tilt axis is within 10 % of `per_rate2` times the mean squared rate (the
/// low-pass's lag over `tau` of the 60 s averaged); with it the mean of `error² / tilt
/// variance` is below 1, without it above 100.
fn rate_share_is_covered(
    name: &str,
    per_rate2: f64,
    run: impl Fn(u64, bool) -> (Covered, Vec<UnitQuaternion<f64>>),
) {
    const RUNS: u64 = 10;
    let (mut with, mut without) = (0.0, 0.0);
    for seed in 0..RUNS {
        let (c_with, e_with) = run(seed, true);
        let (c_without, e_without) = run(seed, false);
        assert_eq!(
            e_with, e_without,
            "the estimate must not depend on what is reported"
        );
        // Both tilt axes: twice the per-axis share.
        let added = (c_with.tilt_variance - c_without.tilt_variance) / 2.0;
        let expected = per_rate2 * c_with.rate2;
        eprintln!("seed {seed}: added / expected {:.4}", added / expected);
        assert!(
            (added / expected - 1.0).abs() < 0.1,
            "seed {seed}: added {added:e}, expected {expected:e}"
        );
        with += c_with.tilt_ratio / RUNS as f64;
        without += c_without.tilt_ratio / RUNS as f64;
    }
    eprintln!("mean error² / tilt variance {with:.3}; without the {name}'s share {without:.0}");
    assert!(with < 1.0, "{with}");
    assert!(without > 100.0, "{without}");
}

/// A gyro whose rates read `1 + e` times the truth on every axis (`e` = 2/3 %, the
/// L3G4200D's sensitivity spread), turning at 2 rad/s per axis in smooth random directions
/// (`Sim`'s sinusoids, ten seeds). The low-pass turns its past samples into the current frame
/// with those rates, so its direction errs by about `e |w| tau`; with `rate_error = e` the
/// reported tilt variance adds `(e tau)²` times the squared rate low-passed over `tau` per
/// axis. Time-averaged from 20 s to 80 s that is the mean of `(e tau)² |w|²` within 10 % (the
/// low-pass's lag over `tau` of the 60 s; measured within 0.9 %). It covers the error (mean
/// of `error² / tilt variance` below 1: measured 0.33; the bias learns part of the error
/// where the rotation stays about one axis for a while), where without it the covariance
/// claims thousands of times less (7 583). The estimate is the same with and without.
#[test]
fn a_gyro_rate_error_in_the_low_pass_is_covered_by_the_reported_tilt_variance() {
    let e = 0.02 / 3.0;
    let s = Sensors {
        rate_amplitude: 2.0,
        scale: Vector3::repeat(e),
        ..Sensors::default()
    };
    let tau = triaid_filter::presets::ACCEL_LOWPASS_TAU;
    let run = |seed: u64, rate_error: f64| {
        let mut config = eskf_config(Variant::Eskf, &s);
        let gravity = config.gravity.as_mut().unwrap();
        gravity.rate_error = rate_error;
        // The time constant fixed at `tau` and the bias's share of the gravity updates
        // unweighted: both would otherwise follow the rate error, which this test gives and
        // takes away (`tests/adaptive_lowpass.rs` and `tests/external_acceleration.rs` cover
        // them).
        gravity.adapt_tau = false;
        gravity.acceleration_weighted_bias = false;
        covered(config, s, 500 + seed, |_| Vector3::zeros())
    };
    rate_share_is_covered("rate error", (e * tau).powi(2), |seed, with| {
        run(seed, if with { e } else { 0.0 })
    });
}

/// An accelerometer one row (10 ms) late against the gyro, turning at 2 rad/s per axis in
/// smooth random directions (ten seeds): each of its samples shows gravity where the body was
/// 10 ms before, `w x f d` off, and the low-pass keeps the part of that its rotation does not
/// average out: `d` times the low-passed `f x w` turned along with it (a steady rotation about a
/// horizontal axis keeps all of `|w| d`, a rotation back and forth little of it). With
/// `timing = d` the reported tilt variance adds that share; per tilt axis at most half of
/// `d²` times the mean squared rate (the steady rotation's), measured 3-17 % of it. The
/// estimate is the same with and without.
/// - With the gyro bias held (known, no walk, no zero-rate update) the tilt error is the
///   low-pass's, and the share covers it honestly: mean of `error² / tilt variance` within
///   [0.5, 2] (measured 1.03), hundreds without it (460).
/// - With the bias learnt the gravity updates take part of the low-pass's rate-correlated
///   error for bias, which the share does not model: measured 1.98 (40 seeds: 2.1), 451
///   without it. The squared rate low-passed, which this share replaced, reported 25 times
///   more and gave 0.08.
#[test]
fn an_accelerometer_late_against_the_gyro_is_covered_by_the_reported_tilt_variance() {
    const RUNS: u64 = 10;
    let s = Sensors {
        rate_amplitude: 2.0,
        ..Sensors::default()
    };
    let late = s.dt;
    let run = |seed: u64, timing: f64, bias_held: bool| {
        let mut config = eskf_config(Variant::Eskf, &s);
        if bias_held {
            config.initial_bias_std = 1e-9;
            config.bias_random_walk = 0.0;
            config.zero_rate = None;
        }
        config.gravity.as_mut().unwrap().timing = timing;
        let mut previous: Option<Vector3<f64>> = None;
        covered_with(config, s, 900 + seed, move |st| {
            let now = st.sample.accel;
            if let Some(p) = previous {
                st.sample.accel = p;
            }
            previous = Some(now);
        })
    };
    for bias_held in [true, false] {
        let (mut with, mut without) = (0.0, 0.0);
        for seed in 0..RUNS {
            let (c_with, e_with) = run(seed, late, bias_held);
            let (c_without, e_without) = run(seed, 0.0, bias_held);
            assert_eq!(
                e_with, e_without,
                "the estimate must not depend on what is reported"
            );
            // Both tilt axes: twice the per-axis share.
            let added = (c_with.tilt_variance - c_without.tilt_variance) / 2.0;
            let steady = late * late * c_with.rate2 / 2.0;
            eprintln!(
                "seed {seed}: added / steady rotation's {:.3}",
                added / steady
            );
            assert!(
                added > 0.0 && added <= steady,
                "seed {seed}: added {added:e}, a steady rotation's {steady:e}"
            );
            with += c_with.tilt_ratio / RUNS as f64;
            without += c_without.tilt_ratio / RUNS as f64;
        }
        eprintln!(
            "bias held {bias_held}: mean error² / tilt variance {with:.3}; without the \
             timing's share {without:.0}"
        );
        if bias_held {
            assert!((0.5..=2.0).contains(&with), "{with}");
        }
        assert!(without > 100.0, "{without}");
    }
}
