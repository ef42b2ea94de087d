//! The figures of Zhu et al. (2018) reproduced on the AH100B model. Each writes a CSV of its
//! data and a PNG plot into the output folder.
//!
//! - Fig. 3: TRIAID increment error against the size of the increment, on noise-free sensors
//!   along the paper's ramp (the increment grows by 0.01° per sample up to 5°), about a
//!   tilted axis so that the rotation order matters: the paper's small-angle (Euler)
//!   extraction against the exact logarithm.
//! - Fig. 4: TRIAID increment error against the noise level at rest, the same relative noise
//!   on the accelerometer and the magnetometer (noise std over field magnitude), measured
//!   and as predicted by the increment covariance (eq. 14).
//! - Fig. 5: TRIAID increments against gyro increments on the default AH100B in smooth
//!   random motion, as rates, with the true rate and the delay of each against the truth
//!   (the sensors' bandwidth and the magnetometer's sample-and-hold).
//! - Fig. 6: attitude from integrated gyro increments and from integrated TRIAID increments
//!   against the truth, on the same motion (both start from the true attitude).

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{so3, TriaidConfig, TriaidExtraction, VectorNoise};
use triaid_sensors::simulation::{level, Simulation};
use triaid_sensors::trajectory::{Ramp, SmoothRandom, SmoothRandomConfig, Static};
use triaid_sensors::{Ah100b, Environment};

use crate::increments::{gyro_increments, triaid_increments, IncrementPair};
use crate::metric::AttitudeError;
use crate::output::write_atomically;
use crate::plot::{self, Chart, Line};
use crate::{EvalError, Record};

fn sim_err(e: impl std::fmt::Display) -> EvalError {
    EvalError::Invalid(format!("simulation: {e}"))
}

/// Draws figure `n` (3 to 6) into `out`; returns the files written.
pub fn figure(n: u8, out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    match n {
        3 => figure3(out),
        4 => figure4(out),
        5 => figure5(out),
        6 => figure6(out),
        _ => Err(EvalError::Invalid(format!(
            "--figure: the paper's simulated and experimental figures are 3, 4, 5 and 6, not {n}"
        ))),
    }
}

fn write_csv(path: &Path, header: &str, rows: &[Vec<f64>]) -> Result<(), EvalError> {
    write_atomically(path, |w| {
        writeln!(w, "{header}")?;
        for r in rows {
            let line: Vec<String> = r.iter().map(|x| format!("{x}")).collect();
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    })
}

/// The data of Fig. 3: per ramp sample, the true increment angle and the error of each
/// extraction, deg.
pub fn figure3_data() -> Result<Vec<[f64; 3]>, EvalError> {
    let model = Ah100b::ideal();
    let mut ramp = Ramp::paper(model.output_rate_hz);
    ramp.axis = Vector3::new(1.0, 1.0, 1.0).normalize();
    let records: Vec<Record<f64>> = Simulation::new(ramp, Environment::changchun(), model, 3)
        .map_err(sim_err)?
        .collect();
    let exact = triaid_increments(&records, TriaidConfig::default())?;
    let paper = triaid_increments(
        &records,
        TriaidConfig {
            extraction: TriaidExtraction::PaperSmallAngle,
            ..TriaidConfig::default()
        },
    )?;
    Ok(exact
        .iter()
        .zip(&paper)
        .map(|(e, p)| {
            [
                e.truth.norm().to_degrees(),
                (e.measured - e.truth).norm().to_degrees(),
                (p.measured - p.truth).norm().to_degrees(),
            ]
        })
        .collect())
}

fn figure3(out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let data = figure3_data()?;
    let csv = out.join("fig3.csv");
    let rows: Vec<Vec<f64>> = data.iter().map(|r| r.to_vec()).collect();
    write_csv(
        &csv,
        "true_increment_deg,error_exact_deg,error_paper_deg",
        &rows,
    )?;
    let png = out.join("fig3.png");
    plot::save(
        &Chart {
            title: "Fig. 3: TRIAID increment error vs increment size (noise-free AH100B)".into(),
            x_label: "true increment per sample (deg)".into(),
            y_label: "increment error (deg)".into(),
            lines: vec![
                Line::new(
                    "paper's small-angle extraction (eqs. 9-10)",
                    data.iter().map(|r| (r[0], r[2])).collect(),
                ),
                Line::new(
                    "exact extraction (log map)",
                    data.iter().map(|r| (r[0], r[1])).collect(),
                ),
            ],
            ..Chart::default()
        },
        &png,
        (1000, 650),
    )?;
    Ok(vec![csv, png])
}

/// The data of Fig. 4: per relative noise level (noise std over field magnitude, %), the
/// measured RMS increment error and the one predicted by the increment covariance, deg.
pub fn figure4_data() -> Result<Vec<[f64; 3]>, EvalError> {
    let env = Environment::changchun();
    let (g, b) = (env.gravity, env.field.norm());
    let mut rows = Vec::new();
    for i in 0..=10 {
        let rel = 0.002 * i as f64; // 0 to 2 % of the field magnitude
        let mut model = Ah100b::ideal();
        let rate = model.output_rate_hz;
        model.accel.noise_density = Some(Vector3::repeat(rel * g / rate.sqrt()));
        model.mag.sensor.noise_density = Some(Vector3::repeat(rel * b / rate.sqrt()));
        let traj = Static {
            nav_from_body: level(0.5),
            duration: 20.0,
        };
        let records: Vec<Record<f64>> = Simulation::new(traj, env.clone(), model, 40 + i)
            .map_err(sim_err)?
            .collect();
        let mut cfg = TriaidConfig::default();
        cfg.triad.accel_noise = VectorNoise::white(rel * g);
        cfg.triad.mag_noise = VectorNoise::white(rel * b);
        let inc = triaid_increments(&records, cfg)?;
        let n = inc.len().max(1) as f64;
        let measured = (inc
            .iter()
            .map(|p| (p.measured - p.truth).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt();
        let predicted = (inc.iter().map(|p| p.variance).sum::<f64>() / n).sqrt();
        rows.push([100.0 * rel, measured.to_degrees(), predicted.to_degrees()]);
    }
    Ok(rows)
}

fn figure4(out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let data = figure4_data()?;
    let csv = out.join("fig4.csv");
    let rows: Vec<Vec<f64>> = data.iter().map(|r| r.to_vec()).collect();
    write_csv(
        &csv,
        "noise_percent_of_field,rms_error_deg,predicted_rms_deg",
        &rows,
    )?;
    let png = out.join("fig4.png");
    plot::save(
        &Chart {
            title: "Fig. 4: TRIAID increment error vs noise level (at rest)".into(),
            x_label:
                "noise std per axis, % of the field magnitude (accelerometer and magnetometer)"
                    .into(),
            y_label: "RMS increment error (deg)".into(),
            lines: vec![
                Line::new("measured", data.iter().map(|r| (r[0], r[1])).collect()),
                Line::new(
                    "predicted by the covariance (eq. 14)",
                    data.iter().map(|r| (r[0], r[2])).collect(),
                ),
            ],
            ..Chart::default()
        },
        &png,
        (1000, 650),
    )?;
    Ok(vec![csv, png])
}

/// The motion of Figs. 5 and 6: 60 s of smooth random rotation (1 Hz band) with small
/// accelerations, on the default AH100B.
pub fn experiment_records() -> Result<Vec<Record<f64>>, EvalError> {
    let traj = SmoothRandom::new(&SmoothRandomConfig {
        duration: 60.0,
        accel_std: 0.2,
        seed: 2018,
        ..SmoothRandomConfig::default()
    });
    Ok(
        Simulation::new(traj, Environment::changchun(), Ah100b::default(), 2018)
            .map_err(sim_err)?
            .collect(),
    )
}

/// Delay of `signal` against `reference` (both `(t, value)`, sampled anywhere), s: the shift
/// that maximises their correlation, searched in 0.5 ms steps up to 50 ms, with `reference`
/// interpolated linearly.
pub fn delay(reference: &[(f64, f64)], signal: &[(f64, f64)]) -> f64 {
    let interp = |t: f64| -> Option<f64> {
        let i = reference.partition_point(|p| p.0 < t);
        if i == 0 || i >= reference.len() {
            return None;
        }
        let (a, b) = (reference[i - 1], reference[i]);
        Some(a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0))
    };
    let mut best = (f64::NEG_INFINITY, 0.0);
    for k in -100..=100 {
        let shift = k as f64 * 0.0005;
        let mut sum = 0.0;
        for &(t, v) in signal {
            if let Some(r) = interp(t - shift) {
                sum += r * v;
            }
        }
        if sum > best.0 {
            best = (sum, shift);
        }
    }
    best.1
}

/// Rates of increments, deg/s, about `axis`: the truth and TRIAID (rotations over a span)
/// at the span's middle, the gyro (`omega_k dt`, the rate sampled at the span's end) at the
/// end.
fn rates(list: &[IncrementPair], truth: bool, at_end: bool, axis: usize) -> Vec<(f64, f64)> {
    list.iter()
        .map(|p| {
            let v = if truth { p.truth } else { p.measured };
            let t = if at_end { p.t } else { p.t - 0.5 * p.dt };
            (t, (v[axis] / p.dt).to_degrees())
        })
        .collect()
}

fn figure5(out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let records = experiment_records()?;
    let gyro = gyro_increments(&records)?;
    let triaid = triaid_increments(&records, TriaidConfig::default())?;
    let truth_rate = rates(&gyro, true, false, 2);
    let gyro_rate = rates(&gyro, false, true, 2);
    let triaid_rate = rates(&triaid, false, false, 2);
    let lag_gyro = delay(&truth_rate, &gyro_rate);
    let lag_triaid = delay(&truth_rate, &triaid_rate);
    let csv = out.join("fig5.csv");
    write_atomically(&csv, |w| {
        writeln!(
            w,
            "# delay against the truth: gyro {:.1} ms, TRIAID {:.1} ms",
            lag_gyro * 1e3,
            lag_triaid * 1e3
        )?;
        writeln!(
            w,
            "source,t_mid,dt,rate_x_dps,rate_y_dps,rate_z_dps,true_x_dps,true_y_dps,true_z_dps"
        )?;
        for (name, list) in [("gyro", &gyro), ("triaid", &triaid)] {
            for p in list.iter() {
                let m = p.measured / p.dt;
                let t = p.truth / p.dt;
                writeln!(
                    w,
                    "{name},{},{},{},{},{},{},{},{}",
                    p.t - 0.5 * p.dt,
                    p.dt,
                    m.x.to_degrees(),
                    m.y.to_degrees(),
                    m.z.to_degrees(),
                    t.x.to_degrees(),
                    t.y.to_degrees(),
                    t.z.to_degrees()
                )?;
            }
        }
        Ok(())
    })?;
    let window = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        v.iter()
            .copied()
            .filter(|p| (10.0..=20.0).contains(&p.0))
            .collect()
    };
    let png = out.join("fig5.png");
    plot::save(
        &Chart {
            title: "Fig. 5: TRIAID vs gyro increments (AH100B model), body z".into(),
            x_label: "time (s)".into(),
            y_label: "increment / span (deg/s)".into(),
            lines: vec![
                Line::new(format!("TRIAID (delay {:.1} ms)", lag_triaid * 1e3), window(&triaid_rate)),
                Line::new(format!("gyro (delay {:.1} ms)", lag_gyro * 1e3), window(&gyro_rate)),
                Line::new("truth", window(&truth_rate)),
            ],
            note: Some("delay: shift that best aligns each with the truth (sensor bandwidth, magnetometer sample-and-hold)".into()),
            ..Chart::default()
        },
        &png,
        (1100, 650),
    )?;
    Ok(vec![csv, png])
}

/// Integrates increments from `q0`: the attitude after each increment, with its time.
pub fn integrate(
    q0: UnitQuaternion<f64>,
    list: &[IncrementPair],
) -> Vec<(f64, UnitQuaternion<f64>)> {
    let mut q = q0;
    list.iter()
        .map(|p| {
            q *= so3::exp(&p.measured);
            (p.t, q)
        })
        .collect()
}

/// The data of Fig. 6: per TRIAID increment time, the total error (deg) of the integrated
/// gyro and of the integrated TRIAID attitude against the truth.
pub fn figure6_data(records: &[Record<f64>]) -> Result<Vec<[f64; 3]>, EvalError> {
    let gyro = gyro_increments(records)?;
    let triaid = triaid_increments(records, TriaidConfig::default())?;
    let truth_at = |t: f64| -> Option<UnitQuaternion<f64>> {
        let i = records.partition_point(|r| r.sample.t < t - 1e-9);
        records.get(i).and_then(|r| r.truth)
    };
    // Both start from the truth at the start of their first increment.
    let start = |list: &[IncrementPair]| list.first().and_then(|p| truth_at(p.t - p.dt));
    let (Some(g0), Some(t0)) = (start(&gyro), start(&triaid)) else {
        return Ok(Vec::new());
    };
    let g = integrate(g0, &gyro);
    let tr = integrate(t0, &triaid);
    let mut rows = Vec::new();
    for (t, q) in tr {
        let k = g.partition_point(|p| p.0 < t - 1e-9);
        let (Some(truth), Some((_, qg))) = (truth_at(t), g.get(k)) else {
            continue;
        };
        rows.push([
            t,
            AttitudeError::between(qg, &truth).total.to_degrees(),
            AttitudeError::between(&q, &truth).total.to_degrees(),
        ]);
    }
    Ok(rows)
}

fn figure6(out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let records = experiment_records()?;
    let data = figure6_data(&records)?;
    let gyro = gyro_increments(&records)?;
    let triaid = triaid_increments(&records, TriaidConfig::default())?;
    let yaw = |q: &UnitQuaternion<f64>| q.euler_angles().2.to_degrees();
    let truth: Vec<(f64, f64)> = records
        .iter()
        .filter_map(|r| r.truth.map(|q| (r.sample.t, yaw(&q))))
        .collect();
    let q0 = records.first().and_then(|r| r.truth).unwrap_or_default();
    let g: Vec<(f64, f64)> = integrate(q0, &gyro)
        .iter()
        .map(|(t, q)| (*t, yaw(q)))
        .collect();
    let q0t = triaid
        .first()
        .and_then(|p| {
            let i = records.partition_point(|r| r.sample.t < p.t - p.dt - 1e-9);
            records.get(i).and_then(|r| r.truth)
        })
        .unwrap_or(q0);
    let tr: Vec<(f64, f64)> = integrate(q0t, &triaid)
        .iter()
        .map(|(t, q)| (*t, yaw(q)))
        .collect();
    let csv = out.join("fig6.csv");
    let rows: Vec<Vec<f64>> = data.iter().map(|r| r.to_vec()).collect();
    write_csv(&csv, "t,gyro_total_error_deg,triaid_total_error_deg", &rows)?;
    let png = out.join("fig6.png");
    plot::save(
        &Chart {
            title: "Fig. 6: yaw from integrated increments (AH100B model)".into(),
            x_label: "time (s)".into(),
            y_label: "yaw, ZYX of nav_from_body (deg)".into(),
            lines: vec![
                Line::new("truth", truth),
                Line::new("integrated gyro", g),
                Line::new("integrated TRIAID", tr),
            ],
            ..Chart::default()
        },
        &png,
        (1100, 650),
    )?;
    let png_err = out.join("fig6-error.png");
    plot::save(
        &Chart {
            title: "Fig. 6: attitude error of integrated gyro vs integrated TRIAID".into(),
            x_label: "time (s)".into(),
            y_label: "total error (deg)".into(),
            lines: vec![
                Line::new(
                    "integrated gyro",
                    data.iter().map(|r| (r[0], r[1])).collect(),
                ),
                Line::new(
                    "integrated TRIAID",
                    data.iter().map(|r| (r[0], r[2])).collect(),
                ),
            ],
            ..Chart::default()
        },
        &png_err,
        (1100, 650),
    )?;
    Ok(vec![csv, png, png_err])
}
