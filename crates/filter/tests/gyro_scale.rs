//! The per-axis gyro scale-factor error states (`EskfConfig::gyro_scale`) on simulated data:
//! a known scale error is learned within the filter's own standard deviation, which is
//! itself as small as the motion allows; the errors are consistent with the reported
//! covariance; with no scale error the block costs little attitude; f32 runs stay finite;
//! the scale is held while the gyro is faulted; the configuration block is switched and
//! round-tripped like the other optional blocks.

mod sim;

use nalgebra::{Matrix3, Vector3};
use sim::{attitude_error, eskf_config, Sensors, Sim};
use triaid_filter::eskf::{block, EskfConfig, GyroScaleConfig, BIAS, SCALE};
use triaid_filter::measurement::ImuSample;
use triaid_filter::{AttitudeFilter, Eskf, Propagation, Variant};

/// Seeds per consistency test.
const RUNS: u64 = 30;

/// Wilson-Hilferty approximation of the chi-square quantile with `k` degrees of freedom at
/// the standard normal quantile `z`.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The 95 % interval of the mean of `RUNS` independent chi-square(3) values.
fn nees_interval() -> (f64, f64) {
    let n = RUNS as f64;
    (
        chi2_quantile(3.0 * n, -1.959964) / n,
        chi2_quantile(3.0 * n, 1.959964) / n,
    )
}

/// The scale error: +1 % on x, -0.5 % on y, +0.3 % on z, with a bias and jittered
/// timestamps.
fn scaled_sensors() -> Sensors {
    Sensors {
        scale: Vector3::new(0.01, -0.005, 0.003),
        bias: Vector3::new(0.3, -0.2, 0.4) * 1f64.to_radians(),
        jitter: 0.3,
        ..Sensors::default()
    }
}

/// The variant's simulation configuration (see `sim::eskf_config`), with the scale block
/// when `scale`, and with the gravity observation fused raw (every sample, no low-pass)
/// when `raw_gravity`.
fn config(v: Variant, s: &Sensors, scale: bool, raw_gravity: bool) -> EskfConfig<f64> {
    let mut c = eskf_config(v, s);
    if scale {
        c.gyro_scale = Some(GyroScaleConfig::default());
    }
    if raw_gravity {
        if let Some(g) = c.gravity.as_mut() {
            g.tau = None;
        }
    }
    c
}

/// What a run ends with.
struct End {
    /// True minus estimated scale error, and its reported standard deviation, per axis.
    scale_error: Vector3<f64>,
    scale_std: Vector3<f64>,
    /// Squared Mahalanobis distances of the final scale and attitude errors.
    scale_nees: f64,
    attitude_nees: f64,
    /// Attitude RMSE over the run, deg (total with a magnetometer, else inclination).
    rmse_deg: f64,
}

fn run(c: EskfConfig<f64>, s: Sensors, seed: u64, t_end: f64) -> End {
    let mut sim = Sim::new(s, seed);
    let mut f = Eskf::new(c).unwrap();
    f.update(&sim.first().sample).unwrap();
    let (mut sum2, mut n) = (0.0, 0.0);
    let mut truth = None;
    while sim.advance_time() < t_end {
        let st = sim.advance();
        f.update(&st.sample).unwrap();
        let q = f.nav_from_body().unwrap();
        let e = if f.uses_magnetometer() {
            q.angle_to(&st.truth)
        } else {
            sim::inclination_error(&q, &st.truth)
        };
        sum2 += e * e;
        n += 1.0;
        truth = Some(st.truth);
    }
    let e = attitude_error(&f.nav_from_body().unwrap(), &truth.unwrap());
    let pa: Matrix3<f64> = f.attitude_covariance().unwrap();
    let (scale_error, scale_std, scale_nees) = match f.gyro_scale() {
        Some(est) => {
            let ps: Matrix3<f64> = block(f.covariance(), SCALE, SCALE).into_owned();
            let d = s.scale - est;
            let nees = (d.transpose() * ps.try_inverse().unwrap() * d)[(0, 0)];
            (d, ps.diagonal().map(f64::sqrt), nees)
        }
        None => (Vector3::zeros(), Vector3::zeros(), 0.0),
    };
    End {
        scale_error,
        scale_std,
        scale_nees,
        attitude_nees: (e.transpose() * pa.try_inverse().unwrap() * e)[(0, 0)],
        rmse_deg: (sum2 / n).sqrt().to_degrees(),
    }
}

/// The bound on the scale's standard deviation after 120 s. A scale error `ds` on an axis
/// turns the attitude by `ds θ(t)`, `θ(t)` the angle turned about it; the tilt observations
/// see it against a free attitude, so the information is `n var(θ) (2/3) / σ_g²` (`n`
/// samples, two of three attitude axes, `σ_g` the tilt noise per sample). The simulation
/// turns each axis at 1 rad/s amplitude at 0.1-0.5 Hz (`var(θ) = (1 / 2πf)² / 2`, 0.05 to
/// 1.27 rad²), with `σ_g = 0.05 / 9.81 = 0.0051` rad, 12 000 samples in 120 s: a standard
/// deviation of 5e-5 to 2.6e-4. With the gravity observation fused raw the filter reports
/// 0.9e-4 to 2.3e-4 (bound: twice the derived largest); the default low-pass counts its
/// correlated noise conservatively (its white-equivalent variance, see the ESKF's module
/// documentation) and reports up to four times that, 9.7e-4 (bound: six times).
const RAW_STD_BOUND: f64 = 2.0 * 2.6e-4;
const LOWPASS_STD_BOUND: f64 = 6.0 * 2.6e-4;

/// The variants that observe the scale: every gyro-propagated one (the 6-axis one through
/// gravity alone).
const VARIANTS: [Variant; 4] = [
    Variant::Eskf,
    Variant::EskfGyroVector,
    Variant::EskfGyroTriaid,
    Variant::Eskf6d,
];

#[test]
fn a_known_scale_error_is_learned_within_the_reported_std() {
    let s = scaled_sensors();
    for v in VARIANTS {
        for raw in [false, true] {
            // `eskf-gyro-triaid` has no gravity observation: its frames' tilt is raw.
            let bound = if raw || v == Variant::EskfGyroTriaid {
                RAW_STD_BOUND
            } else {
                LOWPASS_STD_BOUND
            };
            for seed in 0..RUNS {
                let end = run(config(v, &s, true, raw), s, 100 + seed, 120.0);
                for i in 0..3 {
                    let (e, sd) = (end.scale_error[i], end.scale_std[i]);
                    // Four standard deviations: 90 axis-runs, each beyond it with
                    // probability 6e-5 if the covariance is right.
                    assert!(
                        e.abs() <= 4.0 * sd,
                        "{v} raw {raw} seed {seed} axis {i}: error {e:e}, std {sd:e}"
                    );
                    assert!(
                        sd <= bound,
                        "{v} raw {raw} seed {seed} axis {i}: std {sd:e} beyond {bound:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn scale_and_attitude_errors_are_consistent_with_the_covariance() {
    let s = scaled_sensors();
    let (lo, hi) = nees_interval();
    for v in [
        Variant::Eskf,
        Variant::EskfGyroVector,
        Variant::EskfGyroTriaid,
    ] {
        for raw in [true, false] {
            let (mut scale, mut att) = (0.0, 0.0);
            for seed in 0..RUNS {
                let end = run(config(v, &s, true, raw), s, 1000 + seed, 60.0);
                scale += end.scale_nees;
                att += end.attitude_nees;
            }
            let (scale, att) = (scale / RUNS as f64, att / RUNS as f64);
            assert!(
                lo < att && att < hi,
                "{v} raw {raw}: attitude NEES {att} outside [{lo}, {hi}]"
            );
            // With white tilt observations the model is exact: the scale NEES is in the
            // interval. The low-passed gravity (not `eskf-gyro-triaid`, which has none)
            // reports more variance than its errors have (NEES about 1.5), never less.
            if raw || v == Variant::EskfGyroTriaid {
                assert!(
                    lo < scale && scale < hi,
                    "{v} raw {raw}: scale NEES {scale} outside [{lo}, {hi}]"
                );
            } else {
                assert!(
                    scale < hi,
                    "{v}: scale NEES {scale} beyond {hi} (overconfident)"
                );
            }
        }
    }
}

/// With no scale error, the block turns the attitude RMSE by at most 10 % (the issue's
/// threshold for a kind of motion): the scale estimate's own error, a few 1e-4 early on,
/// turns the attitude by that times the angle turned (about 0.02 deg per rad), against an
/// RMSE of 0.1-0.4 deg. Measured: +0.6 % (`eskf-6d`) to +7 % (`eskf-gyro-triaid`) over
/// the seeds.
#[test]
fn with_no_scale_error_the_block_costs_at_most_a_tenth_of_the_attitude_error() {
    let s = Sensors {
        scale: Vector3::zeros(),
        ..scaled_sensors()
    };
    for v in VARIANTS {
        let (mut on, mut off) = (0.0, 0.0);
        for seed in 0..RUNS {
            on += run(config(v, &s, true, false), s, 100 + seed, 120.0).rmse_deg;
            off += run(config(v, &s, false, false), s, 100 + seed, 120.0).rmse_deg;
        }
        assert!(
            on <= 1.1 * off,
            "{v}: mean RMSE {} deg with the block, {} without",
            on / RUNS as f64,
            off / RUNS as f64
        );
    }
}

/// The block off changes nothing (the scale components are zero, `gyro_scale` is `None`),
/// and on, the covariance's scale block starts at the prior and stays symmetric.
#[test]
fn the_block_reports_its_prior_and_nothing_when_off() {
    let s = scaled_sensors();
    let mut sim = Sim::new(s, 3);
    let first = sim.first().sample;
    let mut off = Eskf::new(config(Variant::Eskf, &s, false, false)).unwrap();
    let mut on = Eskf::new(config(Variant::Eskf, &s, true, false)).unwrap();
    assert_eq!(on.gyro_scale(), None, "before the first sample");
    off.update(&first).unwrap();
    on.update(&first).unwrap();
    assert_eq!(off.gyro_scale(), None);
    assert_eq!(on.gyro_scale(), Some(Vector3::zeros()));
    let sd = GyroScaleConfig::<f64>::default().initial_std;
    assert_eq!(
        block(on.covariance(), SCALE, SCALE).into_owned(),
        Matrix3::from_diagonal_element(sd * sd)
    );
    assert!(block(off.covariance(), SCALE, SCALE)
        .iter()
        .all(|x| *x == 0.0));
    for _ in 0..2000 {
        let st = sim.advance();
        off.update(&st.sample).unwrap();
        on.update(&st.sample).unwrap();
    }
    assert!(block(off.covariance(), SCALE, SCALE)
        .iter()
        .all(|x| *x == 0.0));
    let p = on.covariance();
    assert_eq!(*p, p.transpose());
    // The bias is still learned next to the scale.
    let bias_sd = block(p, BIAS, BIAS).diagonal().map(f64::sqrt).amax();
    assert!(bias_sd < 1f64.to_radians() / 2.0, "{bias_sd}");
}

/// While the gyro monitor reports a fault (a frozen value bridged by a held rate or by the
/// TRIAD frames, a missing value), the scale states are held: the estimate is exactly the
/// one of the last healthy sample on every faulted sample (no update moves it, although the
/// gravity and frame updates go on), and it is learnt again once the gyro is back.
#[test]
fn the_scale_is_held_while_the_gyro_is_faulted() {
    let s = scaled_sensors();
    // A missing value is bridged with the TRIAD frames (refused without them).
    for v in [Variant::Eskf, Variant::EskfGyroTriaid] {
        let c = config(v, &s, true, false);
        assert!(c.triaid.is_some() && c.gyro_fault.is_some(), "{v}");
        let mut sim = Sim::new(s, 11);
        let mut f = Eskf::new(c).unwrap();
        f.update(&sim.first().sample).unwrap();
        let (freeze, drop) = (30.0..32.0, 50.0..52.0);
        let (mut last, mut healthy_scale) = (None, None);
        let (mut faulted, mut moved_after) = (0, false);
        while sim.advance_time() < 70.0 {
            let mut st = sim.advance();
            let t = st.sample.t;
            if freeze.contains(&t) {
                st.sample.gyro = last.or(st.sample.gyro);
            } else if drop.contains(&t) {
                st.sample.gyro = None;
            } else {
                last = st.sample.gyro;
            }
            let health = f.update(&st.sample).unwrap().gyro_health;
            let scale = f.gyro_scale().unwrap();
            if health.is_faulted() {
                faulted += 1;
                assert_eq!(Some(scale), healthy_scale, "{v} at {t} s ({health:?})");
            } else {
                if t > drop.end && healthy_scale.is_some_and(|h| h != scale) {
                    moved_after = true;
                }
                healthy_scale = Some(scale);
            }
        }
        // Both windows flagged, but for the samples the detection of a freeze takes.
        assert!(faulted > 380, "{v}: only {faulted} faulted samples");
        assert!(moved_after, "{v}: the scale is not learnt after the faults");
    }
}

#[test]
fn the_block_needs_gyro_propagation_and_valid_figures() {
    let mut c = Variant::EskfTriaid.eskf_config::<f64>().unwrap();
    assert_eq!(c.propagation, Propagation::Triaid);
    c.gyro_scale = Some(GyroScaleConfig::default());
    let err = Eskf::new(c).unwrap_err().to_string();
    assert!(err.contains("gyro_scale"), "{err}");
    for bad in [
        GyroScaleConfig {
            initial_std: 0.0,
            ..GyroScaleConfig::default()
        },
        GyroScaleConfig {
            initial_std: f64::NAN,
            ..GyroScaleConfig::default()
        },
        GyroScaleConfig {
            random_walk: -1e-6,
            ..GyroScaleConfig::default()
        },
    ] {
        let c = EskfConfig {
            gyro_scale: Some(bad),
            ..Variant::Eskf.eskf_config::<f64>().unwrap()
        };
        let err = Eskf::new(c).unwrap_err().to_string();
        assert!(err.contains("gyro_scale."), "{bad:?}: {err}");
    }
}

/// In f32: a million steps with the block stay finite, and the scale is still learned
/// (within a looser bound: f32 rounding over 1e4 steps per period).
#[test]
fn f32_runs_with_the_block_stay_finite_and_learn_the_scale() {
    let s = scaled_sensors();
    let to32 = |x: ImuSample<f64>| ImuSample {
        t: x.t,
        gyro: x.gyro.map(|w| w.cast::<f32>()),
        accel: x.accel.cast::<f32>(),
        mag: x.mag.map(|m| m.cast::<f32>()),
    };
    for v in [Variant::Eskf, Variant::Eskf6d] {
        let mut c = v.eskf_config::<f32>().unwrap();
        c.gyro_scale = Some(GyroScaleConfig::default());
        let mut f = Eskf::new(c).unwrap();
        let mut sim = Sim::new(s, 5);
        f.update(&to32(sim.first().sample)).unwrap();
        for k in 0..1_000_000 {
            f.update(&to32(sim.advance().sample)).unwrap();
            if k % 9973 == 0 {
                let q = f.nav_from_body().unwrap();
                assert!((q.norm() - 1.0).abs() < 1e-5, "{v} step {k}");
                assert!(f.covariance().iter().all(|x| x.is_finite()), "{v} step {k}");
            }
        }
        let err = (s.scale.cast::<f32>() - f.gyro_scale().unwrap()).amax();
        assert!(err < 1e-3, "{v}: f32 scale error {err} after 10^4 s");
    }
}

#[cfg(feature = "toml")]
mod config_file {
    use super::*;
    use triaid_filter::VariantConfig;

    fn eskf(text: &str) -> EskfConfig<f64> {
        match Variant::Eskf
            .default_config::<f64>()
            .overlay_toml(text)
            .unwrap()
        {
            VariantConfig::Eskf(c) => c,
            other => panic!("not an ESKF: {other:?}"),
        }
    }

    #[test]
    fn the_block_is_switched_like_the_other_optional_blocks() {
        assert_eq!(eskf("").gyro_scale, None, "off by default");
        assert_eq!(
            eskf("gyro_scale = true\n").gyro_scale,
            Some(GyroScaleConfig::default())
        );
        let c = eskf("[gyro_scale]\ninitial_std = 1e-3\n")
            .gyro_scale
            .unwrap();
        assert_eq!(c.initial_std, 1e-3);
        assert_eq!(c.random_walk, GyroScaleConfig::<f64>::default().random_walk);
        assert_eq!(eskf("gyro_scale = false\n").gyro_scale, None);
        let err = Variant::Eskf
            .default_config::<f64>()
            .overlay_toml("[gyro_scale]\nstd = 1e-3\n")
            .unwrap_err();
        assert!(err.0.contains("unknown field `std`"), "{err}");
    }

    #[test]
    fn the_block_survives_a_round_trip_through_toml() {
        let on = EskfConfig {
            gyro_scale: Some(GyroScaleConfig {
                initial_std: 2e-3,
                random_walk: 0.0,
            }),
            ..Variant::Eskf.eskf_config::<f64>().unwrap()
        };
        let text = toml::to_string(&on).unwrap();
        assert_eq!(eskf(&text), on, "{text}");
        // Off is written `false`, and reads back over a configuration with it on.
        let off = Variant::Eskf.eskf_config::<f64>().unwrap();
        let text = toml::to_string(&off).unwrap();
        assert!(text.contains("gyro_scale = false"), "{text}");
        let back = match VariantConfig::Eskf(on).overlay_toml(&text).unwrap() {
            VariantConfig::Eskf(c) => c,
            other => panic!("not an ESKF: {other:?}"),
        };
        assert_eq!(back, off);
    }
}
