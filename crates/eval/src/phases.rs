//! Flight phases from the ground truth, and inclination errors per phase.
//!
//! A filter that takes the accelerometer as its vertical reference sees the *specific force*,
//! which equals gravity only without acceleration. On a take-off roll it leans backwards; in
//! a coordinated turn it points along the body's vertical axis, so such a filter tilts with
//! the bank. This module cuts a trajectory into phases by what the specific force does there,
//! so that reports can show where an inclination error was made.

use std::fmt::Write as _;

use nalgebra::Vector3;
use triaid_sensors::trajectory::{Trajectory, TruthState};

use crate::runner::ErrorSeries;

/// Bank (deg) from which a sample counts as turning, and tilt of the specific force from the
/// vertical (deg) from which a straight sample counts as accelerating.
pub const PHASE_THRESHOLD_DEG: f64 = 2.0;

/// What the truth does in a phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Specific force within [`PHASE_THRESHOLD_DEG`] of the vertical (at rest, or straight
    /// flight at constant velocity): the accelerometer measures gravity.
    Steady,
    /// Not banked, but the specific force is tilted (speed or pitch changing).
    Accelerating,
    /// Banked by [`PHASE_THRESHOLD_DEG`] or more.
    Turning,
}

impl Motion {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Motion::Steady => "steady",
            Motion::Accelerating => "accelerating",
            Motion::Turning => "turning",
        }
    }
}

/// Bank angle of a truth state, deg, in `[0, 180]`: the rotation about the body's forward (x)
/// axis that separates the body's vertical (z) from the upward vertical.
pub fn bank_deg(state: &TruthState) -> f64 {
    let up = state
        .nav_from_body
        .inverse_transform_vector(&Vector3::z_axis());
    up.y.atan2(up.z).abs().to_degrees()
}

/// Angle between the specific force and the upward vertical, deg (the tilt a filter that
/// trusts the accelerometer as the vertical would take on).
pub fn specific_force_tilt_deg(state: &TruthState, gravity: f64) -> f64 {
    let f = state.linear_accel + Vector3::new(0.0, 0.0, gravity);
    f.xy().norm().atan2(f.z).to_degrees()
}

/// The motion of one truth state (see [`Motion`]).
pub fn classify(state: &TruthState, gravity: f64) -> Motion {
    if bank_deg(state) >= PHASE_THRESHOLD_DEG {
        Motion::Turning
    } else if specific_force_tilt_deg(state, gravity) >= PHASE_THRESHOLD_DEG {
        Motion::Accelerating
    } else {
        Motion::Steady
    }
}

/// A run of consecutive samples of one [`Motion`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// What the truth does.
    pub motion: Motion,
    /// Time of the first sample, s.
    pub start: f64,
    /// Time of the last sample, s.
    pub end: f64,
    /// Samples in the phase.
    pub samples: usize,
    /// Largest bank in the phase, deg.
    pub max_bank_deg: f64,
    /// Largest tilt of the specific force from the vertical in the phase, deg.
    pub max_tilt_deg: f64,
}

/// Cuts the sample times `times` (increasing) into phases of `trajectory`.
pub fn phases(trajectory: &dyn Trajectory, gravity: f64, times: &[f64]) -> Vec<Phase> {
    let mut out: Vec<Phase> = Vec::new();
    for &t in times {
        let state = trajectory.state(t);
        let motion = classify(&state, gravity);
        let (bank, tilt) = (bank_deg(&state), specific_force_tilt_deg(&state, gravity));
        match out.last_mut() {
            Some(p) if p.motion == motion => {
                p.end = t;
                p.samples += 1;
                p.max_bank_deg = p.max_bank_deg.max(bank);
                p.max_tilt_deg = p.max_tilt_deg.max(tilt);
            }
            _ => out.push(Phase {
                motion,
                start: t,
                end: t,
                samples: 1,
                max_bank_deg: bank,
                max_tilt_deg: tilt,
            }),
        }
    }
    out
}

/// Inclination error of one run in one phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseScore {
    /// Scored samples of the phase (moving, with truth and estimate).
    pub samples: u64,
    /// Inclination RMSE over them, deg (NaN without samples).
    pub inclination_rmse_deg: f64,
}

/// The inclination RMSE of `series` in each phase (same order), over the scored samples
/// only, so that the phases' mean squares weighted by their sample counts give the run's
/// RMSE. Samples before the first phase count to it, after the last to the last.
pub fn inclination_by_phase(series: &ErrorSeries, phases: &[Phase]) -> Vec<PhaseScore> {
    let mut sums = vec![(0.0f64, 0u64); phases.len()];
    if phases.is_empty() {
        return Vec::new();
    }
    for ((t, e), scored) in series.t.iter().zip(&series.error_deg).zip(&series.moving) {
        if !scored {
            continue;
        }
        // The last phase starting at or before t.
        let k = phases.partition_point(|p| p.start <= *t).saturating_sub(1);
        sums[k].0 += e.inclination * e.inclination;
        sums[k].1 += 1;
    }
    sums.into_iter()
        .map(|(sum, n)| PhaseScore {
            samples: n,
            inclination_rmse_deg: if n == 0 {
                f64::NAN
            } else {
                (sum / n as f64).sqrt()
            },
        })
        .collect()
}

/// The whole-run RMSE from per-phase scores: the root of the mean of squares weighted by
/// sample count (NaN without samples).
pub fn combined_rmse(scores: &[PhaseScore]) -> f64 {
    let n: u64 = scores.iter().map(|s| s.samples).sum();
    let sum: f64 = scores
        .iter()
        .filter(|s| s.samples > 0)
        .map(|s| s.inclination_rmse_deg.powi(2) * s.samples as f64)
        .sum();
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Seconds spent in phases of `motion` (from first to last sample of each phase).
pub fn seconds_in(phases: &[Phase], motion: Motion) -> f64 {
    phases
        .iter()
        .filter(|p| p.motion == motion)
        .map(|p| p.end - p.start)
        .sum()
}

/// A markdown section on where inclination errors were made: a legend of the phases (time,
/// motion, largest tilt of the specific force and bank) and a table of each run's inclination
/// RMSE per phase and overall. `runs` holds each run's name, error series and overall
/// inclination RMSE (deg).
pub fn phase_report(phases: &[Phase], runs: &[(&str, &ErrorSeries, f64)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Phases of the truth (turning: bank of {PHASE_THRESHOLD_DEG:.0} deg or more; \
         accelerating: specific force\n{PHASE_THRESHOLD_DEG:.0} deg or more off the vertical; \
         tilt of the specific force and bank: largest in the phase, deg):\n"
    );
    let _ = writeln!(
        s,
        "| phase | time, s | motion | tilt | bank |\n|---|---|---|---:|---:|"
    );
    for (i, p) in phases.iter().enumerate() {
        let _ = writeln!(
            s,
            "| P{} | {:.1}–{:.1} | {} | {:.2} | {:.2} |",
            i + 1,
            p.start,
            p.end,
            p.motion.name(),
            p.max_tilt_deg,
            p.max_bank_deg
        );
    }
    let _ = writeln!(
        s,
        "\nInclination RMSE by phase, deg (errors made in one phase can last into the next):\n"
    );
    let _ = write!(s, "| filter |");
    for (i, p) in phases.iter().enumerate() {
        let _ = write!(s, " P{} {} |", i + 1, p.motion.name());
    }
    let _ = write!(s, " all |\n|---|");
    for _ in phases {
        let _ = write!(s, "---:|");
    }
    s.push_str("---:|\n");
    for (name, series, overall) in runs {
        let scores = inclination_by_phase(series, phases);
        let _ = write!(s, "| {name} |");
        for sc in &scores {
            if sc.samples == 0 {
                s.push_str(" - |");
            } else {
                let _ = write!(s, " {:.2} |", sc.inclination_rmse_deg);
            }
        }
        let _ = writeln!(s, " {overall:.2} |");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AttitudeError;
    use nalgebra::UnitQuaternion;

    #[test]
    fn bank_and_tilt_of_known_states() {
        let g = 9.8;
        // Level, nose east; banked 20 deg about the forward axis.
        let level = TruthState::at_rest(UnitQuaternion::identity());
        assert!(bank_deg(&level) < 1e-12 && specific_force_tilt_deg(&level, g) < 1e-12);
        assert_eq!(classify(&level, g), Motion::Steady);
        let banked = TruthState::at_rest(UnitQuaternion::from_euler_angles(
            20f64.to_radians(),
            0.0,
            1.0,
        ));
        assert!((bank_deg(&banked) - 20.0).abs() < 1e-9);
        assert_eq!(classify(&banked, g), Motion::Turning);
        // Accelerating forward at g tan(5 deg): specific force 5 deg off the vertical.
        let accel = TruthState {
            linear_accel: Vector3::new(g * 5f64.to_radians().tan(), 0.0, 0.0),
            ..level
        };
        assert!((specific_force_tilt_deg(&accel, g) - 5.0).abs() < 1e-9);
        assert_eq!(classify(&accel, g), Motion::Accelerating);
    }

    #[test]
    fn phase_rmses_combine_to_the_whole() {
        let phases = [
            Phase {
                motion: Motion::Steady,
                start: 0.0,
                end: 0.9,
                samples: 10,
                max_bank_deg: 0.0,
                max_tilt_deg: 0.0,
            },
            Phase {
                motion: Motion::Turning,
                start: 1.0,
                end: 2.9,
                samples: 20,
                max_bank_deg: 10.0,
                max_tilt_deg: 10.0,
            },
        ];
        let mut series = ErrorSeries::default();
        for k in 0..30 {
            let e = if k < 10 { 1.0 } else { 3.0 };
            series.t.push(k as f64 * 0.1);
            series.error_deg.push(AttitudeError {
                total: e,
                heading: 0.0,
                inclination: e,
            });
            // One unscored sample in each phase, with a large error that must not count.
            series.moving.push(k != 5 && k != 25);
            if k == 5 || k == 25 {
                series.error_deg[k].inclination = 100.0;
            }
        }
        let s = inclination_by_phase(&series, &phases);
        assert_eq!((s[0].samples, s[1].samples), (9, 19));
        assert!((s[0].inclination_rmse_deg - 1.0).abs() < 1e-12);
        assert!((s[1].inclination_rmse_deg - 3.0).abs() < 1e-12);
        let whole = ((9.0 * 1.0 + 19.0 * 9.0) / 28.0f64).sqrt();
        assert!((combined_rmse(&s) - whole).abs() < 1e-12);
    }
}
