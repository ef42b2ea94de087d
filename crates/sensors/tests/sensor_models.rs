//! Statistical checks of the sensor models. Every tolerance is derived from the number of
//! draws (stated at each assertion), not tuned.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{so3, References, Triad, TriadConfig, VectorNoise};
use triaid_sensors::allan::allan_deviation;
use triaid_sensors::error_model::{Bandwidth, BiasInstability, TriadErrorParams, TriadSensor};
use triaid_sensors::trajectory::{ConstantRate, Static, Trajectory, TruthState};
use triaid_sensors::{Ah100b, Environment, Simulation};

const DEG: f64 = std::f64::consts::PI / 180.0;

#[test]
fn allan_deviation_recovers_arw_and_bias_instability() {
    // AH100B-like gyro: ARW N = 0.03 deg/s/√Hz, B = 50 deg/h with T = 20 s (a short
    // correlation time keeps the run short), one-pole 40 Hz at 4 sub-steps.
    let n = 0.03 * DEG;
    let b = 50.0 / 3600.0 * DEG;
    let t_corr = 20.0;
    let params = TriadErrorParams {
        noise_density: Some(Vector3::repeat(n)),
        bias_instability: Some(BiasInstability {
            instability: Vector3::repeat(b),
            correlation_time: t_corr,
        }),
        bandwidth: Some(Bandwidth::OnePole { cutoff_hz: 40.0 }),
        ..Default::default()
    };
    let dt = 0.01;
    let mut s = TriadSensor::new(params, 42, 1).unwrap();
    let zero = [Vector3::zeros(); 4];
    // Length: at tau_p = 1.893 T = 37.9 s a record of L s has K = L / tau_p clusters, and an
    // Allan deviation estimate has relative std <= 1/sqrt(2 (K - 1)) (non-overlapping bound;
    // the overlapping estimator does better). With L = 25 000 s, K = 660: 2.8 %. B comes from
    // sqrt(A - N²/tau) with A/(A - N²/tau) = 1.28, so its relative std is <= 1.28 * 2.8 % =
    // 3.5 % per axis, 2.0 % for the mean of three axes: the 10 % tolerance is 5 sigma.
    let samples = 2_500_000usize;
    let mut axes = [
        Vec::with_capacity(samples),
        Vec::with_capacity(samples),
        Vec::with_capacity(samples),
    ];
    for _ in 0..samples {
        let v = s.sample(&zero, dt);
        for k in 0..3 {
            axes[k].push(v[k]);
        }
    }
    let (peak, x_peak) = triaid_sensors::error_model::gauss_markov_allan_peak();
    let m_peak = (x_peak * t_corr / dt).round() as usize;
    let tau_p = m_peak as f64 * dt;
    let mut arw = 0.0;
    let mut bi = 0.0;
    for y in &axes {
        let a1 = allan_deviation(y, dt, 100).unwrap();
        let ap = allan_deviation(y, dt, m_peak).unwrap();
        // ARW read at tau = 1 s (the GM part adds 0.4 % there).
        let n_est = a1;
        let gm_peak = (ap * ap - n_est * n_est / tau_p).sqrt();
        arw += n_est / 3.0;
        bi += gm_peak / 0.664 / 3.0;
    }
    eprintln!(
        "ARW {:.5} deg/s/√Hz (configured {:.5}), B {:.2} deg/h (configured {:.2}), GM peak factor {peak:.4}",
        arw / DEG,
        n / DEG,
        bi / DEG * 3600.0,
        b / DEG * 3600.0
    );
    assert!((arw / n - 1.0).abs() < 0.10, "ARW {arw} vs {n}");
    assert!((bi / b - 1.0).abs() < 0.10, "B {bi} vs {b}");
}

/// Mean, standard deviation and lag-1 correlation of each axis.
fn stats(v: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<Vector3<f64>>() / n;
    let var = v
        .iter()
        .map(|x| (x - mean).component_mul(&(x - mean)))
        .sum::<Vector3<f64>>()
        / (n - 1.0);
    let mut c1 = Vector3::zeros();
    for w in v.windows(2) {
        c1 += (w[0] - mean).component_mul(&(w[1] - mean));
    }
    let rho = (c1 / (n - 1.0)).component_div(&var);
    (mean, var.map(f64::sqrt), rho)
}

/// Checks sample mean and spread against the model with 5-sigma tolerances for n samples
/// of an AR(1)-like series with lag-1 correlation rho: the mean's std is
/// `sigma sqrt((1 + rho) / ((1 - rho) n))`, the sample std's relative std
/// `sqrt((1 + rho²) / (2 (1 - rho²) n))`.
fn check_moments(
    name: &str,
    v: &[Vector3<f64>],
    mean_model: Vector3<f64>,
    std_model: Vector3<f64>,
    rho_model: f64,
) {
    let n = v.len() as f64;
    let (mean, std, rho) = stats(v);
    eprintln!("{name}: n {n}, mean {mean:?} (model {mean_model:?}), std {std:?} (model {std_model:?}), lag-1 rho {rho:?} (model {rho_model:.3})");
    for k in 0..3 {
        let r = rho_model.max(0.0);
        let tol_mean = 5.0 * std_model[k] * ((1.0 + r) / ((1.0 - r) * n)).sqrt();
        assert!(
            (mean[k] - mean_model[k]).abs() < tol_mean,
            "{name} axis {k}: mean {} vs {} (tol {tol_mean})",
            mean[k],
            mean_model[k]
        );
        let tol_std = 5.0 * ((1.0 + r * r) / (2.0 * (1.0 - r * r) * n)).sqrt();
        assert!(
            (std[k] / std_model[k] - 1.0).abs() < tol_std,
            "{name} axis {k}: std {} vs {} (tol {tol_std})",
            std[k],
            std_model[k]
        );
    }
}

#[test]
fn accel_and_mag_at_rest_match_the_model() {
    let mut model = Ah100b::default();
    // Keep the turn-on bias (known from the sensor), drop the slow Gauss-Markov wander so the
    // mean is a fixed number; add hard and soft iron to check them too.
    model.accel.bias_instability = None;
    model.mag.hard_iron = Vector3::new(5.0, -3.0, 2.0);
    model.mag.soft_iron = Matrix3::new(1.02, 0.01, 0.0, 0.01, 0.97, -0.02, 0.0, -0.02, 1.01);
    let q = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.8);
    let env = Environment::changchun();
    let sub = 8;
    let sim = Simulation::<_, f64>::new(
        Static {
            nav_from_body: q,
            duration: 300.0,
        },
        env.clone(),
        model,
        7,
    )
    .unwrap()
    .with_sub_steps(sub);
    let mounting = model.body_from_module;
    let mut sim = sim;
    let mut acc = Vec::new();
    let mut mag = Vec::new();
    while let Some((r, _)) = sim.step() {
        acc.push(mounting.inverse_transform_vector(&r.sample.accel));
        if let Some(m) = r.sample.mag {
            mag.push(mounting.inverse_transform_vector(&m));
        }
    }
    // Accelerometer (module frame): mean = R^T g + turn-on bias; std = one-pole output noise
    // combined with quantisation step²/12 (uniform rounding noise; Sheppard's correction is
    // accurate here as the noise std is about the step). Lag-1 correlation from the model.
    let truth_acc =
        mounting.inverse_transform_vector(&TruthState::at_rest(q).specific_force(env.gravity));
    let bias = sim.accel_sensor().bias();
    let q_a = model.accel.resolution.unwrap();
    let std_a = model
        .accel
        .output_noise_std(model.period(), sub)
        .map(|s| (s * s + q_a * q_a / 12.0).sqrt());
    let rho = model.accel.output_correlation(model.period(), sub, 1);
    check_moments("accel", &acc, truth_acc + bias, std_a, rho);
    // Magnetometer (module frame): fresh samples at 75 Hz, independent; mean = S B + h;
    // std = 0.2 µT combined with the quantisation.
    let b_mod = mounting.inverse_transform_vector(&env.field_body(0.0, &q));
    let mean_m = model.mag.soft_iron * b_mod + model.mag.hard_iron;
    let q_m = model.mag.sensor.resolution.unwrap();
    let s_m = model.mag.sensor.noise_density.unwrap() * model.mag.output_rate_hz.unwrap().sqrt();
    let std_m = s_m.map(|s| (s * s + q_m * q_m / 12.0).sqrt());
    assert!(
        (mag.len() as f64 - 300.0 * 75.0).abs() <= 1.0,
        "{} fresh mags",
        mag.len()
    );
    check_moments("mag", &mag, mean_m, std_m, 0.0);
}

#[test]
fn quantisation_steps_equal_the_resolution() {
    let model = Ah100b::default();
    let sim = Simulation::<_, f64>::new(
        ConstantRate {
            initial: UnitQuaternion::identity(),
            rate: Vector3::new(0.01, -0.02, 0.3),
            duration: 20.0,
        },
        Environment::changchun(),
        model,
        3,
    )
    .unwrap();
    let mounting = model.body_from_module;
    let res_g = model.gyro.resolution.unwrap();
    let res_a = model.accel.resolution.unwrap();
    let res_m = model.mag.sensor.resolution.unwrap();
    let mut gz = Vec::new();
    for r in sim {
        let g = mounting.inverse_transform_vector(&r.sample.gyro.unwrap());
        let a = mounting.inverse_transform_vector(&r.sample.accel);
        for (v, res) in [(g, res_g), (a, res_a)].into_iter().chain(
            r.sample
                .mag
                .map(|m| (mounting.inverse_transform_vector(&m), res_m)),
        ) {
            for x in v.iter() {
                let k = x / res;
                // Multiples of the step, up to the rounding of the rotation (1e-12 relative).
                assert!(
                    (k - k.round()).abs() < 1e-6,
                    "{x} is not a multiple of {res}"
                );
            }
        }
        gz.push(g.z);
    }
    // The smallest non-zero difference between distinct outputs is one step.
    let mut vals: Vec<f64> = gz.iter().map(|x| (x / res_g).round()).collect();
    vals.sort_by(f64::total_cmp);
    vals.dedup();
    let min_gap = vals
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    assert_eq!(min_gap, 1.0);
}

/// A motion with a constant linear acceleration along nav x, at rest orientation.
struct Push(f64);

impl Trajectory for Push {
    fn state(&self, _t: f64) -> TruthState {
        TruthState {
            nav_from_body: UnitQuaternion::identity(),
            angular_rate: Vector3::new(0.0, 0.0, 3000.0 * DEG),
            linear_accel: Vector3::new(self.0, 0.0, 0.0),
        }
    }
    fn duration(&self) -> f64 {
        1.0
    }
}

#[test]
fn saturation_clips_at_the_range() {
    // 3000 deg/s (range 2000) and 3 g along x (range 2 g). The orientation is held at the
    // identity on purpose (the rate is inconsistent, but only clipping is checked here).
    let model = Ah100b::default();
    let sim =
        Simulation::<_, f64>::new(Push(3.0 * 9.80665), Environment::changchun(), model, 5).unwrap();
    let range_g = model.gyro.range.unwrap();
    let range_a = model.accel.range.unwrap();
    let mut n = 0;
    for r in sim.skip(5) {
        // Module z = -body z, module x = body x; the mounting rotation (pi about x, whose
        // quaternion has w = cos(pi/2) = 6e-17, not 0) adds rounding of 1e-15 relative.
        let tol = 1e-12;
        assert!(
            (r.sample.gyro.unwrap().z.abs() / range_g - 1.0).abs() < tol,
            "{}",
            r.sample.gyro.unwrap().z
        );
        assert!(
            (r.sample.accel.x / range_a - 1.0).abs() < tol,
            "{}",
            r.sample.accel.x
        );
        assert!(r
            .sample
            .gyro
            .unwrap()
            .iter()
            .all(|x| x.abs() <= range_g * (1.0 + tol)));
        n += 1;
    }
    assert!(n > 90);
}

#[test]
fn same_seed_same_samples() {
    let run = |seed| -> Vec<_> {
        Simulation::<_, f32>::new(
            ConstantRate {
                initial: UnitQuaternion::identity(),
                rate: Vector3::new(0.1, 0.2, -0.3),
                duration: 2.0,
            },
            Environment::changchun(),
            Ah100b::default(),
            seed,
        )
        .unwrap()
        .collect()
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn static_ah100b_triad_scatter_matches_triad_covariance() {
    // Level module with a heading: the accelerometer noise perpendicular to gravity is that of
    // the x/y axes (the z axis, along gravity, only changes the length), the magnetometer's is
    // isotropic. TRIAD's noise model gets the per-sample std and the quantisation step of each.
    let model = Ah100b::default();
    let env = Environment::changchun();
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
    let duration = 200.0;
    let sub = 8;
    let mut sim = Simulation::<_, f64>::new(
        Static {
            nav_from_body: q,
            duration,
        },
        env.clone(),
        model,
        21,
    )
    .unwrap()
    .with_sub_steps(sub);
    let a_std = model.accel.output_noise_std(model.period(), sub).x;
    let m_std =
        model.mag.sensor.noise_density.unwrap().x * model.mag.output_rate_hz.unwrap().sqrt();
    let config = TriadConfig {
        accel_noise: VectorNoise {
            noise_std: a_std,
            quantisation_step: model.accel.resolution,
        },
        mag_noise: VectorNoise {
            noise_std: m_std,
            quantisation_step: model.mag.sensor.resolution,
        },
        ..TriadConfig::default()
    };
    let triad = Triad::new(config, References::from_field(env.field).unwrap()).unwrap();
    let mut errs = Vec::new();
    let mut cov = Matrix3::zeros();
    while let Some((r, _)) = sim.step() {
        let Some(m) = r.sample.mag else { continue };
        let sol = triad.solve(&r.sample.accel, &m, r.sample.t).unwrap();
        // Body-frame error: q_true = q_est * Exp(delta).
        errs.push(so3::log(&(sol.nav_from_body.inverse() * q)));
        cov = sol.covariance;
    }
    let n = errs.len() as f64;
    let mean = errs.iter().sum::<Vector3<f64>>() / n;
    let s = errs
        .iter()
        .map(|e| (e - mean) * (e - mean).transpose())
        .sum::<Matrix3<f64>>()
        / (n - 1.0);
    // Whiten by the predicted covariance: W = L^-1 S L^-T should be I. For Gaussian errors
    // each diagonal element has std sqrt(2/n), each off-diagonal sqrt(1/n). Consecutive
    // accelerometer outputs are correlated (lag-1 rho from the model), which shrinks the
    // effective count of a variance estimate by at most (1 + rho)/(1 - rho).
    let chol = cov
        .cholesky()
        .expect("TRIAD covariance is positive definite");
    let l_inv = chol.l().try_inverse().unwrap();
    let w = l_inv * s * l_inv.transpose();
    let rho = model.accel.output_correlation(model.period(), sub, 1).abs();
    let n_eff = n * (1.0 - rho) / (1.0 + rho);
    eprintln!(
        "TRIAD scatter: n {n}, whitened covariance {w:.4}, predicted sd {:?} deg",
        cov.diagonal().map(|x| x.sqrt().to_degrees())
    );
    for i in 0..3 {
        for j in 0..3 {
            let target = if i == j { 1.0 } else { 0.0 };
            let sd = if i == j {
                (2.0 / n_eff).sqrt()
            } else {
                (1.0 / n_eff).sqrt()
            };
            assert!(
                (w[(i, j)] - target).abs() < 5.0 * sd,
                "W[{i},{j}] = {} (5 sigma = {})",
                w[(i, j)],
                5.0 * sd
            );
        }
    }
}

#[test]
fn disturbances_show_in_the_simulated_field() {
    use triaid_sensors::Disturbance;
    let env = Environment::changchun()
        .with(Disturbance::AttachedMagnet {
            field: Vector3::new(30.0, 0.0, 0.0),
            start: 2.0,
            end: 4.0,
        })
        .with(Disturbance::PassingDipole {
            moment: Vector3::new(0.0, 0.0, 1.0),
            closest: Vector3::new(0.2, 0.0, 0.0),
            velocity: Vector3::new(0.0, 0.5, 0.0),
            t_closest: 6.0,
        });
    let q = UnitQuaternion::identity();
    let undisturbed = Environment::changchun().field.norm();
    let recs: Vec<_> = Simulation::<_, f64>::new(
        Static {
            nav_from_body: q,
            duration: 8.0,
        },
        env,
        Ah100b::ideal(),
        1,
    )
    .unwrap()
    .collect();
    let norm_at = |t: f64| {
        recs.iter()
            .filter(|r| (r.sample.t - t).abs() < 1e-6)
            .find_map(|r| r.sample.mag)
            .unwrap()
            .norm()
    };
    // Ideal sensor: the field itself. At 1 s undisturbed; at 3 s the magnet adds 30 µT east
    // (body x = east at identity); at 6 s the dipole 20 cm away broadside adds -12.5 µT up.
    // Elsewhere the dipole is r = 2.5 m (at 1 s) or 1.5 m (at 3 s) away: at most
    // 1e-7 * 2 * 1 / r³ T = 0.013 µT or 0.06 µT.
    assert!((norm_at(1.0) - undisturbed).abs() < 0.013);
    let e = Environment::changchun().field;
    assert!((norm_at(3.0) - (e + Vector3::new(30.0, 0.0, 0.0)).norm()).abs() < 0.06);
    assert!((norm_at(6.0) - (e + Vector3::new(0.0, 0.0, -12.5)).norm()).abs() < 1e-6);
}

#[test]
fn gyro_full_scale_settings_clip_and_step_as_the_datasheet_says() {
    use triaid_sensors::GyroFullScale;
    // 300 deg/s about body x (= module x): beyond the 250 dps setting, inside 500 and 2000.
    let rate = 300.0 * DEG;
    for (fs, clipped) in [
        (GyroFullScale::Dps250, true),
        (GyroFullScale::Dps500, false),
        (GyroFullScale::Dps2000, false),
    ] {
        assert_eq!(
            GyroFullScale::from_dps((fs.range() / DEG).round() as u32),
            Some(fs)
        );
        let model = Ah100b::default().with_gyro_full_scale(fs);
        let sim = Simulation::<_, f64>::new(
            ConstantRate {
                initial: UnitQuaternion::identity(),
                rate: Vector3::new(rate, 0.0, 0.0),
                duration: 2.0,
            },
            Environment::changchun(),
            model,
            9,
        )
        .unwrap();
        // After the 40 Hz bandwidth has settled (0.1 s = 25 time constants).
        for r in sim.skip(10) {
            let gx = r.sample.gyro.unwrap().x;
            if clipped {
                // Clipped at the nominal range (quantisation comes first, so the clipped value
                // need not be a multiple of the step).
                assert!((gx / fs.range() - 1.0).abs() < 1e-12, "{fs:?}: {gx}");
            } else {
                let k = gx / fs.resolution();
                assert!((k - k.round()).abs() < 1e-6, "{fs:?}: {gx} off the step");
                // Scale factor (2/3 % sigma: 5 sigma = 10 deg/s), bias and noise (< 1 deg/s).
                assert!((gx - rate).abs() < 11.0 * DEG, "{fs:?}: {gx}");
            }
        }
    }
    assert_eq!(GyroFullScale::from_dps(1000), None);
}
