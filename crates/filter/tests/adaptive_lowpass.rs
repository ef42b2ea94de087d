//! The accelerometer low-pass's time constant following the motion
//! (`GravityConfig::adapt_tau`): shortened where the gyro's rate error in the turned samples
//! outweighs the linear acceleration the low-pass averages, kept where the acceleration
//! dominates. Simulated: a gyro with a 2/3 % scale error on every axis (the L3G4200D's
//! sensitivity spread, which the ESKF's `rate_error` is given), turning in smooth random
//! directions, with or without a back-and-forth acceleration along every nav axis.

mod sim;

use nalgebra::Vector3;
use sim::{back_and_forth_accel, eskf_config, inclination_error, Sensors, Sim};
use triaid_filter::{AttitudeFilter, Eskf, EskfConfig, Variant};

/// The gyro's relative scale error, and the rate error the ESKF is given.
const SCALE_ERROR: f64 = 0.02 / 3.0;
/// Runs per case (simulation seeds).
const RUNS: u64 = 6;
/// The fixed time constants the adaptive one is compared with, s.
const FIXED: [f64; 5] = [0.5, 1.0, 1.5, 2.0, 3.0];

/// What a case measured from 20 s to 80 s, averaged over the runs.
#[derive(Default)]
struct Measured {
    /// Inclination RMSE, rad.
    inclination: f64,
    /// The low-pass's time constant in use, s.
    tau: f64,
    /// Squared rate the gyro measured, (rad/s)².
    rate2: f64,
}

fn sensors(rate: f64) -> Sensors {
    Sensors {
        rate_amplitude: rate,
        scale: Vector3::repeat(SCALE_ERROR),
        ..Sensors::default()
    }
}

/// `eskf` on [`sensors`]`(rate)`, moved back and forth by `amplitude` m/s² per nav axis; the
/// time constant fixed at `fixed` (s), or following the motion.
fn case(rate: f64, amplitude: f64, fixed: Option<f64>) -> (Measured, EskfConfig<f64>) {
    let s = sensors(rate);
    let mut config = eskf_config(Variant::Eskf, &s);
    let gravity = config.gravity.as_mut().unwrap();
    assert_eq!(gravity.rate_error, SCALE_ERROR);
    assert!(gravity.adapt_tau, "on by default");
    if let Some(tau) = fixed {
        gravity.tau = Some(tau);
        gravity.adapt_tau = false;
    }
    let mut m = Measured::default();
    for seed in 0..RUNS {
        let mut sim = Sim::new(s, 700 + seed);
        let mut f = Eskf::new(config).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (mut e2, mut tau, mut rate2, mut n) = (0.0, 0.0, 0.0, 0.0);
        while sim.advance_time() < 80.0 {
            let mut st = sim.advance();
            let t = st.sample.t;
            let a = back_and_forth_accel(t, seed, amplitude);
            st.sample.accel += st.truth.inverse() * a;
            f.update(&st.sample).unwrap();
            if t >= 20.0 {
                e2 += inclination_error(&f.nav_from_body().unwrap(), &st.truth).powi(2);
                tau += f.lowpass_tau().unwrap();
                rate2 += st.sample.gyro.unwrap().norm_squared();
                n += 1.0;
            }
        }
        let runs = RUNS as f64;
        m.inclination += (e2 / n).sqrt() / runs;
        m.tau += tau / n / runs;
        m.rate2 += rate2 / n / runs;
    }
    (m, config)
}

/// Without linear acceleration the low-passed direction errs by the rate error's share
/// alone, `(e t)² w²`, and by the white sensor noise's, `s² dt / (2 t)` (`s` the gravity
/// noise per sample): their sum is least at `t* = (s² dt / (4 e² w²))^(1/3)`, below the
/// update period at these rates, so the time constant settles at the period (within 10 %:
/// `w²` low-passed over 3 s ripples with the sinusoidal rates, the cube root takes a third of
/// that). Shorter than every fixed time constant tried, it is more accurate than each of
/// them, the configured 3 s most of all (1-2 rad/s per axis: measured 0.41 / 1.10 deg
/// against 0.45-0.54 / 1.20-1.73).
#[test]
fn without_acceleration_the_time_constant_shortens_below_every_fixed_one() {
    for rate in [1.0, 2.0] {
        let (adaptive, config) = case(rate, 0.0, None);
        let gravity = config.gravity.unwrap();
        let s = gravity.noise_std;
        let dt = sensors(rate).dt;
        let best = (s * s * dt / (4.0 * SCALE_ERROR.powi(2) * adaptive.rate2)).cbrt();
        let expected = best.max(gravity.period);
        assert!(
            (adaptive.tau / expected - 1.0).abs() < 0.1,
            "rate {rate}: time constant {:.3} s, expected {expected:.3}",
            adaptive.tau
        );
        for tau in FIXED {
            let (fixed, _) = case(rate, 0.0, Some(tau));
            eprintln!(
                "rate {rate}: adaptive {:.3} deg (time constant {:.3} s), fixed {tau} s {:.3}",
                adaptive.inclination.to_degrees(),
                adaptive.tau,
                fixed.inclination.to_degrees()
            );
            assert!(
                adaptive.inclination < fixed.inclination,
                "rate {rate}: adaptive {:.3} deg, fixed {tau} s {:.3}",
                adaptive.inclination.to_degrees(),
                fixed.inclination.to_degrees()
            );
        }
    }
}

/// Turning slowly (0.5 rad/s per axis) while moved back and forth by 1 m/s² per nav axis,
/// the acceleration the low-pass leaves outweighs the rate error's share: the time constant
/// stays within 10 % of the configured 3 s on average, and so the inclination error within
/// 11 % of the fixed 3 s's (the share of each sinusoid the low-pass keeps goes as `1 / t` at
/// these periods; measured 0.571 against 0.575 deg). Shortened regardless, the low-pass lets
/// through twice the acceleration (that `1 / t`): a fixed 1.5 s must err at least 1.5 times
/// as much, which is checked, so that the case tests something (measured 1.39 deg; with the
/// gravity update's optimal gain, before `GravityConfig::tilt_only`, the estimate locked out
/// at 16 deg).
#[test]
fn under_a_back_and_forth_acceleration_the_configured_time_constant_is_kept() {
    let (adaptive, config) = case(0.5, 1.0, None);
    let configured = config.gravity.unwrap().tau.unwrap();
    let (fixed, _) = case(0.5, 1.0, Some(configured));
    let (short, _) = case(0.5, 1.0, Some(1.5));
    eprintln!(
        "adaptive {:.3} deg (time constant {:.3} s), fixed {configured} s {:.3}, fixed 1.5 s {:.3}",
        adaptive.inclination.to_degrees(),
        adaptive.tau,
        fixed.inclination.to_degrees(),
        short.inclination.to_degrees()
    );
    assert!(
        adaptive.tau > 0.9 * configured,
        "time constant {:.3} s",
        adaptive.tau
    );
    assert!(
        adaptive.inclination < fixed.inclination / 0.9,
        "adaptive {:.3} deg, fixed {:.3}",
        adaptive.inclination.to_degrees(),
        fixed.inclination.to_degrees()
    );
    assert!(
        short.inclination > 1.5 * fixed.inclination,
        "a shorter fixed time constant must lose here: {:.3} deg",
        short.inclination.to_degrees()
    );
}
