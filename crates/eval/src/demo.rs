//! The demo: the AH100B model on the built-in flight, every filter, a table and plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use triaid_filter::Sensor;
use triaid_measurement::TriaidConfig;

use crate::evaluate::DynFilter;
use crate::filters::{build_filter_for, filter_names};
use crate::increments::{gyro_increments, triaid_increments};
use crate::output::write_atomically;
use crate::phases::{
    combined_rmse, inclination_by_phase, phase_report, phases, seconds_in, Motion, Phase,
};
use crate::plot::{self, Chart, Line};
use crate::runner::{run_filter, Run, RunOptions};
use crate::scenario::{demo_flight, Scenario};
use crate::{EvalError, Record};

/// The demo's fixed seed.
pub const DEMO_SEED: u64 = 2018;

/// What the demo produced.
pub struct DemoReport {
    /// Filter name and its run, in [`filter_names`] order.
    pub runs: Vec<(String, Run)>,
    /// The table printed by the CLI (markdown).
    pub table: String,
    /// The flight's phases, from the truth ([`crate::phases`]).
    pub phases: Vec<Phase>,
    /// What the table does not show (markdown, printed under it): where the specific force
    /// leaves the vertical, and each filter's inclination RMSE per phase.
    pub explanation: String,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Samples simulated.
    pub samples: usize,
    /// Wall-clock time of the whole demo, s.
    pub seconds: f64,
}

/// The demo's scenario: the AH100B model with its defaults on [`demo_flight`] at Changchun.
pub fn demo_scenario() -> Scenario {
    Scenario {
        trajectory: Box::new(demo_flight()),
        environment: triaid_sensors::Environment::changchun(),
        model: triaid_sensors::Ah100b::default(),
    }
}

/// Simulates the demo flight (AH100B defaults, [`DEMO_SEED`]).
pub fn demo_records() -> Result<Vec<Record<f64>>, EvalError> {
    Ok(demo_scenario().simulation(DEMO_SEED)?.collect())
}

/// The phases of the demo flight at the times of `records` (see [`crate::phases`]).
pub fn demo_phases(records: &[Record<f64>]) -> Vec<Phase> {
    let scenario = demo_scenario();
    let times: Vec<f64> = records.iter().map(|r| r.sample.t).collect();
    phases(
        scenario.trajectory.as_ref(),
        scenario.environment.gravity,
        &times,
    )
}

/// The filter `name` as the demo runs it: set for the AH100B it simulates
/// ([`Sensor::Ah100b`]).
pub fn demo_filter(name: &str) -> Result<DynFilter, EvalError> {
    build_filter_for(name, Sensor::Ah100b, None)
}

/// Runs the demo and writes into `out`: `errors.png` (total attitude error over time per
/// filter), `inclination.png`, `increments.png` (TRIAID against gyro increments, about the
/// body z axis, during the first turn), `errors.csv`, `increments.csv` and `summary.md`.
pub fn run_demo(out: &Path) -> Result<DemoReport, EvalError> {
    let start = Instant::now();
    let records = demo_records()?;
    let mut runs = Vec::new();
    for name in filter_names() {
        let mut f = demo_filter(name)?;
        let run = run_filter(
            f.as_mut(),
            &records,
            RunOptions {
                keep_series: true,
                keep_estimates: false,
            },
        );
        runs.push((name.to_string(), run));
    }
    let mut files = Vec::new();

    // Table.
    let mut table = String::new();
    let _ = writeln!(
        table,
        "Simulated RION AH100B, built-in flight ({:.0} s, {} samples at 100 Hz, seed {DEMO_SEED}); \
         RMSE over moving samples, deg",
        records.last().map_or(0.0, |r| r.sample.t),
        records.len()
    );
    let _ = writeln!(
        table,
        "\n| filter | total | heading | inclination | ns/sample | rejected |\n|---|---:|---:|---:|---:|---:|"
    );
    for (name, run) in &runs {
        let s = &run.scores;
        let h = s.heading_rmse_deg;
        let _ = writeln!(
            table,
            "| {name} | {} | {} | {:.2} | {:.0} | {} |",
            if h.is_some() {
                format!("{:.2}", s.total_rmse_deg)
            } else {
                "-".into()
            },
            h.map_or("-".into(), |h| format!("{h:.2}")),
            s.inclination_rmse_deg,
            run.ns_per_sample,
            run.tally.rejected_samples
        );
    }

    // Where the errors were made.
    let phases = demo_phases(&records);
    let explanation = explain(&records, &phases, &runs);

    // Error plots.
    let series_lines = |pick: fn(&crate::AttitudeError) -> f64| -> Vec<Line> {
        runs.iter()
            .filter_map(|(name, run)| {
                let s = run.series.as_ref()?;
                Some(Line::new(
                    name.clone(),
                    s.t.iter()
                        .zip(&s.error_deg)
                        .map(|(t, e)| (*t, pick(e)))
                        .collect(),
                ))
            })
            .collect()
    };
    let errors = out.join("errors.png");
    plot::save(
        &Chart {
            title: "Total attitude error, simulated AH100B flight".into(),
            x_label: "time (s)".into(),
            y_label: "total error (deg)".into(),
            lines: series_lines(|e| e.total),
            y_range: Some((0.0, 10.0)),
            note: None,
            shading: None,
            line_width: None,
        },
        &errors,
        (1200, 700),
    )?;
    files.push(errors);
    let incl = out.join("inclination.png");
    plot::save(
        &Chart {
            title: "Inclination (tilt) error, simulated AH100B flight".into(),
            x_label: "time (s)".into(),
            y_label: "inclination error (deg)".into(),
            lines: series_lines(|e| e.inclination),
            y_range: Some((0.0, 5.0)),
            note: None,
            shading: None,
            line_width: None,
        },
        &incl,
        (1200, 700),
    )?;
    files.push(incl);
    let csv = out.join("errors.csv");
    write_atomically(&csv, |w| {
        write!(w, "t")?;
        for (name, _) in &runs {
            write!(w, ",{name}_total_deg,{name}_inclination_deg")?;
        }
        writeln!(w)?;
        for (k, r) in records.iter().enumerate() {
            write!(w, "{}", r.sample.t)?;
            for (_, run) in &runs {
                let e = run.series.as_ref().and_then(|s| {
                    // Series entries exist for every record with truth and estimate.
                    let off = records.len() - s.t.len();
                    (k >= off).then(|| s.error_deg[k - off])
                });
                match e {
                    Some(e) => write!(w, ",{:.5},{:.5}", e.total, e.inclination)?,
                    None => write!(w, ",,")?,
                }
            }
            writeln!(w)?;
        }
        Ok(())
    })?;
    files.push(csv);

    // Increments: TRIAID vs gyro, z rate, during the first turn.
    let gyro = gyro_increments(&records)?;
    let triaid = triaid_increments(&records, TriaidConfig::default())?;
    let window = |t: f64| (65.0..=110.0).contains(&t);
    let rate = |p: &crate::increments::IncrementPair, truth: bool| {
        let v = if truth { p.truth } else { p.measured };
        (p.t, (v.z / p.dt).to_degrees())
    };
    let inc_png = out.join("increments.png");
    plot::save(
        &Chart {
            title: "Angular increments about body z as rates: TRIAID vs gyro (first turn)".into(),
            x_label: "time (s)".into(),
            y_label: "increment / span (deg/s)".into(),
            lines: vec![
                Line::new(
                    "truth",
                    gyro.iter()
                        .filter(|p| window(p.t))
                        .map(|p| rate(p, true))
                        .collect(),
                ),
                Line::new(
                    "gyro",
                    gyro.iter()
                        .filter(|p| window(p.t))
                        .map(|p| rate(p, false))
                        .collect(),
                ),
                Line::new(
                    "TRIAID",
                    triaid
                        .iter()
                        .filter(|p| window(p.t))
                        .map(|p| rate(p, false))
                        .collect(),
                ),
            ],
            y_range: None,
            note: None,
            shading: None,
            line_width: None,
        },
        &inc_png,
        (1200, 700),
    )?;
    files.push(inc_png);
    let inc_csv = out.join("increments.csv");
    write_atomically(&inc_csv, |w| {
        writeln!(w, "source,t,dt,dx,dy,dz,true_dx,true_dy,true_dz")?;
        for (name, list) in [("gyro", &gyro), ("triaid", &triaid)] {
            for p in list.iter() {
                writeln!(
                    w,
                    "{name},{},{},{},{},{},{},{},{}",
                    p.t,
                    p.dt,
                    p.measured.x,
                    p.measured.y,
                    p.measured.z,
                    p.truth.x,
                    p.truth.y,
                    p.truth.z
                )?;
            }
        }
        Ok(())
    })?;
    files.push(inc_csv);
    let summary = out.join("summary.md");
    crate::output::write_bytes(&summary, format!("{table}\n{explanation}").as_bytes())?;
    files.push(summary);
    Ok(DemoReport {
        runs,
        table,
        phases,
        explanation,
        files,
        samples: records.len(),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The text under the demo's table: where the specific force leaves the vertical on this
/// flight, the spread of the filters' inclination RMSE while turning against the steady
/// start, and the inclination RMSE per phase. Every number comes from the truth or the runs.
fn explain(records: &[Record<f64>], phases: &[Phase], runs: &[(String, Run)]) -> String {
    use crate::phases::PHASE_THRESHOLD_DEG as THRESHOLD;
    let mut s = String::new();
    let largest = |m: Motion, f: fn(&Phase) -> f64| {
        phases
            .iter()
            .filter(|p| p.motion == m)
            .map(f)
            .fold(0.0, f64::max)
    };
    let (turning, accelerating) = (
        seconds_in(phases, Motion::Turning),
        seconds_in(phases, Motion::Accelerating),
    );
    let total = match (records.first(), records.last()) {
        (Some(a), Some(b)) => b.sample.t - a.sample.t,
        _ => 0.0,
    };
    let _ = write!(
        s,
        "Reading the table: an accelerometer measures the specific force, which is gravity \
         only while the body does not accelerate. In this flight's truth the specific force is \
         {THRESHOLD:.0} deg or more off the vertical for {:.1} s of {total:.1} s: {turning:.1} s \
         turning (bank up to {:.1} deg; in a coordinated turn the specific force lies along the \
         body's vertical axis) and {accelerating:.1} s accelerating on a straight path (up to \
         {:.1} deg). A filter that takes the accelerometer as its vertical tilts with it there.",
        turning + accelerating,
        largest(Motion::Turning, |p| p.max_bank_deg),
        largest(Motion::Accelerating, |p| p.max_tilt_deg),
    );
    // The spread over the filters, turning against the first steady phase.
    let spread = |keep: &dyn Fn(usize, &Phase) -> bool| -> Option<(f64, f64)> {
        let per_run: Vec<f64> = runs
            .iter()
            .filter_map(|(_, run)| {
                let scores = inclination_by_phase(run.series.as_ref()?, phases);
                let kept: Vec<_> = scores
                    .into_iter()
                    .enumerate()
                    .filter(|(i, _)| keep(*i, &phases[*i]))
                    .map(|(_, sc)| sc)
                    .collect();
                Some(combined_rmse(&kept)).filter(|x| x.is_finite())
            })
            .collect();
        let lo = per_run.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = per_run.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (!per_run.is_empty()).then_some((lo, hi))
    };
    if let (Some(turn), Some(first)) = (
        spread(&|_, p| p.motion == Motion::Turning),
        spread(&|i, p| i == 0 && p.motion == Motion::Steady),
    ) {
        let _ = write!(
            s,
            " Inclination RMSE over the {} filters: {:.1}–{:.1} deg while turning, against \
             {:.1}–{:.1} deg in P1 (steady, before any acceleration).",
            runs.len(),
            turn.0,
            turn.1,
            first.0,
            first.1
        );
    }
    let mut s = wrap(&s, 96);
    s.push_str("\n\n");
    let table: Vec<(&str, &crate::ErrorSeries, f64)> = runs
        .iter()
        .filter_map(|(name, run)| {
            Some((
                name.as_str(),
                run.series.as_ref()?,
                run.scores.inclination_rmse_deg,
            ))
        })
        .collect();
    s.push_str(&phase_report(phases, &table));
    s
}

/// `text` with its spaces turned into line breaks so that lines stay within `width` characters
/// where the words allow (for the terminal; markdown reads it as one paragraph).
fn wrap(text: &str, width: usize) -> String {
    let mut out = String::with_capacity(text.len() + text.len() / width);
    let mut line = 0;
    for word in text.split(' ').filter(|w| !w.is_empty()) {
        let n = word.chars().count();
        if line > 0 && line + 1 + n > width {
            out.push('\n');
            line = 0;
        } else if line > 0 {
            out.push(' ');
            line += 1;
        }
        out.push_str(word);
        line += n;
    }
    out
}
