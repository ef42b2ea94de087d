//! Leave-one-kind-out cross-validation of filter configurations over recordings.
//!
//! The recordings are grouped by their kind of motion (BROAD's file names say it: slow or fast
//! rotation, slow or fast translation, tapping, vibration, stationary or attached magnet).
//! Given a set of candidate configurations, the *in-sample* figure is that of the candidate
//! best on all recordings (what tuning on every trial gives); the *cross-validated* figure
//! scores each kind with the candidate chosen on the other kinds only, which estimates what
//! the choice gives on recordings it never saw. A choice whose cross-validated figure is much
//! worse than its in-sample one is fitted to the trials rather than to the physics.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::evaluate::{evaluate_records, load_recording_with, EvalOptions, FileReading};
use crate::filters::{build_filter_set, Setup};
use crate::{EvalError, Scores};

/// Which score the cross-validation minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Criterion {
    /// Total error RMSE (the BROAD headline figure).
    #[default]
    Total,
    /// Inclination RMSE (for filters without a magnetometer).
    Inclination,
}

impl Criterion {
    /// The criterion for the filter `name`: inclination for a filter without a magnetometer
    /// (scored on inclination only, as BROAD does), total otherwise.
    pub fn for_filter(name: &str) -> Result<Self, EvalError> {
        let f = crate::filters::build_filter(name)?;
        Ok(if f.uses_magnetometer() {
            Criterion::Total
        } else {
            Criterion::Inclination
        })
    }

    fn of(self, s: &Scores) -> f64 {
        match self {
            Criterion::Total => s.total_rmse_deg,
            Criterion::Inclination => s.inclination_rmse_deg,
        }
    }
}

/// A named configuration overlay (TOML text laid over a variant's defaults).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    /// The candidate's name (its table's key).
    pub label: String,
    /// The overlay, TOML.
    pub overlay: String,
}

/// Reads candidates from TOML text: one table per candidate, its key the label, its keys
/// those of the variant's configuration (`[default]` with no keys is the default itself).
pub fn parse_candidates(text: &str, path: &Path) -> Result<Vec<Candidate>, EvalError> {
    let err = |message: String| EvalError::Config {
        path: path.to_path_buf(),
        message,
    };
    let table: toml::Table = toml::from_str(text).map_err(|e| err(e.to_string()))?;
    let mut out = Vec::with_capacity(table.len());
    for (label, value) in table {
        let Some(t) = value.as_table() else {
            return Err(err(format!(
                "`{label}` must be a table (one table per candidate)"
            )));
        };
        let overlay = toml::to_string(t).map_err(|e| err(e.to_string()))?;
        out.push(Candidate { label, overlay });
    }
    if out.is_empty() {
        return Err(err("no candidates (one table per candidate)".into()));
    }
    Ok(out)
}

/// Runs `filter` with every candidate overlay on every file (files and candidates in
/// parallel) and tabulates the criterion.
pub fn score_candidates(
    files: &[PathBuf],
    filter: &str,
    candidates: &[Candidate],
    criterion: Criterion,
    progress: impl Fn() + Sync,
) -> Result<ScoreTable, EvalError> {
    let options = EvalOptions::default();
    Ok(score_candidates_with(files, filter, candidates, criterion, &options, progress)?.0)
}

/// [`score_candidates`] with the files read with the options' reader settings and their gyro
/// fault model applied to every recording after it is read (so that a fault-handling default
/// is cross-validated as any other); also says how each file was read (rows skipped, columns
/// ignored).
pub fn score_candidates_with(
    files: &[PathBuf],
    filter: &str,
    candidates: &[Candidate],
    criterion: Criterion,
    options: &EvalOptions,
    progress: impl Fn() + Sync,
) -> Result<(ScoreTable, Vec<FileReading>), EvalError> {
    // Candidates are laid over the defaults for the recordings as replayed (backwards:
    // the sensor's delays are leads). Every candidate must build before any file is read.
    let setup = Setup {
        backwards: options.reverse,
        ..Setup::default()
    };
    let build = |c: &Candidate| {
        build_filter_set(
            filter,
            setup,
            Some((c.overlay.as_str(), Path::new(&c.label))),
        )
    };
    for c in candidates {
        build(c)?;
    }
    let loaded = files
        .par_iter()
        .map(|f| load_recording_with(f, &options.reader))
        .collect::<Result<Vec<_>, _>>()?;
    let reading = files
        .iter()
        .zip(&loaded)
        .map(|(f, r)| FileReading {
            file: f.display().to_string(),
            summary: r.summary.clone(),
            magnetometer: r.columns.has_mag(),
        })
        .collect();
    let records: Vec<_> = loaded
        .into_iter()
        .map(|r| {
            let mut records = r.records;
            options.prepare(&mut records, false);
            records
        })
        .collect();
    let jobs: Vec<(usize, usize)> = (0..files.len())
        .flat_map(|f| (0..candidates.len()).map(move |c| (f, c)))
        .collect();
    let results = jobs
        .par_iter()
        .map(|&(f, c)| {
            let cand = &candidates[c];
            let mut filt = build(cand)?;
            let r = evaluate_records("", filter, filt.as_mut(), &records[f]);
            progress();
            Ok((f, c, criterion.of(&r.scores)))
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    let mut scores = vec![vec![f64::NAN; candidates.len()]; files.len()];
    for (f, c, s) in results {
        scores[f][c] = s;
    }
    let table = ScoreTable {
        candidates: candidates.iter().map(|c| c.label.clone()).collect(),
        recordings: files.iter().map(|f| f.display().to_string()).collect(),
        scores,
    };
    Ok((table, reading))
}

/// The kind of motion of a recording, from its file name: the leading trial number, the
/// `undisturbed_` / `disturbed_` prefix, `_with_breaks` and the final run label (`_A`, `_B`,
/// `_1cm`, ...) are dropped, so `05_undisturbed_slow_rotation_with_breaks_B.csv.gz` is
/// `slow_rotation` and `32_disturbed_attached_magnet_1cm.csv.gz` is `attached_magnet`.
pub fn recording_kind(path: &str) -> String {
    let name = path.rsplit(['/', '\\']).next().unwrap_or(path);
    let stem = name.split('.').next().unwrap_or(name);
    let mut parts: Vec<&str> = stem.split('_').collect();
    if parts
        .first()
        .is_some_and(|p| p.chars().all(|c| c.is_ascii_digit()))
    {
        parts.remove(0);
    }
    if parts
        .first()
        .is_some_and(|p| *p == "undisturbed" || *p == "disturbed")
    {
        parts.remove(0);
    }
    if parts.len() > 1 {
        let last = parts[parts.len() - 1];
        let is_label = (last.len() == 1 && last.chars().all(|c| c.is_ascii_uppercase()))
            || (last.ends_with("cm") && last[..last.len() - 2].chars().all(|c| c.is_ascii_digit()));
        if is_label {
            parts.pop();
        }
    }
    let joined = parts.join("_");
    joined.replace("_with_breaks", "")
}

/// The score of every candidate on every recording (lower is better).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreTable {
    /// Candidate labels, one per column.
    pub candidates: Vec<String>,
    /// Recording labels, one per row.
    pub recordings: Vec<String>,
    /// `scores[recording][candidate]`.
    pub scores: Vec<Vec<f64>>,
}

/// The result of leave-one-kind-out cross-validation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossValidation {
    /// The candidate best on all recordings, and its mean (equal weight per recording).
    pub in_sample_best: String,
    /// Mean of the in-sample best candidate over all recordings.
    pub in_sample_mean: f64,
    /// Mean over all recordings, each scored with the candidate chosen without its kind.
    pub cross_validated_mean: f64,
    /// Per held-out kind: the candidate chosen on the other kinds, and the held-out mean.
    pub folds: Vec<Fold>,
}

/// One held-out kind.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fold {
    /// The kind held out.
    pub kind: String,
    /// Recordings of that kind.
    pub recordings: usize,
    /// The candidate best on the other kinds.
    pub chosen: String,
    /// Mean score of the chosen candidate on the held-out kind.
    pub held_out_mean: f64,
}

fn mean_of(table: &ScoreTable, rows: &[usize], candidate: usize) -> f64 {
    rows.iter()
        .map(|&r| table.scores[r][candidate])
        .sum::<f64>()
        / rows.len() as f64
}

fn best_on(table: &ScoreTable, rows: &[usize]) -> usize {
    (0..table.candidates.len())
        .min_by(|&a, &b| mean_of(table, rows, a).total_cmp(&mean_of(table, rows, b)))
        .unwrap_or(0)
}

impl ScoreTable {
    /// Leave-one-kind-out cross-validation (kinds by [`recording_kind`]); `None` when there
    /// are no candidates, no recordings or only one kind.
    pub fn cross_validate(&self) -> Option<CrossValidation> {
        if self.candidates.is_empty() || self.recordings.is_empty() {
            return None;
        }
        let mut kinds: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, r) in self.recordings.iter().enumerate() {
            kinds.entry(recording_kind(r)).or_default().push(i);
        }
        if kinds.len() < 2 {
            return None;
        }
        let all: Vec<usize> = (0..self.recordings.len()).collect();
        let best = best_on(self, &all);
        let mut folds = Vec::new();
        let mut total = 0.0;
        for (kind, rows) in &kinds {
            let others: Vec<usize> = all.iter().copied().filter(|r| !rows.contains(r)).collect();
            let chosen = best_on(self, &others);
            let held = mean_of(self, rows, chosen);
            total += held * rows.len() as f64;
            folds.push(Fold {
                kind: kind.clone(),
                recordings: rows.len(),
                chosen: self.candidates[chosen].clone(),
                held_out_mean: held,
            });
        }
        Some(CrossValidation {
            in_sample_best: self.candidates[best].clone(),
            in_sample_mean: mean_of(self, &all, best),
            cross_validated_mean: total / self.recordings.len() as f64,
            folds,
        })
    }

    /// Mean score of candidate `c` over all recordings.
    pub fn mean(&self, c: usize) -> f64 {
        let all: Vec<usize> = (0..self.recordings.len()).collect();
        mean_of(self, &all, c)
    }

    /// A markdown report: each candidate's mean per kind and overall, then the
    /// cross-validation (the chosen candidate per held-out kind).
    pub fn markdown(&self) -> String {
        use std::fmt::Write;
        let mut kinds: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, r) in self.recordings.iter().enumerate() {
            kinds.entry(recording_kind(r)).or_default().push(i);
        }
        let mut s = String::from("| candidate |");
        for k in kinds.keys() {
            let _ = write!(s, " {k} |");
        }
        s.push_str(" **mean** |\n|---|");
        s.push_str(&"---:|".repeat(kinds.len() + 1));
        s.push('\n');
        for (c, label) in self.candidates.iter().enumerate() {
            let _ = write!(s, "| {label} |");
            for rows in kinds.values() {
                let _ = write!(s, " {:.2} |", mean_of(self, rows, c));
            }
            let _ = writeln!(s, " **{:.3}** |", self.mean(c));
        }
        if let Some(cv) = self.cross_validate() {
            let _ = writeln!(
                s,
                "\nLeave-one-kind-out cross-validation over {} recordings of {} kinds:",
                self.recordings.len(),
                cv.folds.len()
            );
            let _ = writeln!(s, "\n| held-out kind | recordings | chosen on the others | held-out mean |\n|---|---:|---|---:|");
            for f in &cv.folds {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.3} |",
                    f.kind, f.recordings, f.chosen, f.held_out_mean
                );
            }
            let _ = writeln!(
                s,
                "\nin-sample: {} {:.3}; cross-validated: {:.3} ({:+.1} %)",
                cv.in_sample_best,
                cv.in_sample_mean,
                cv.cross_validated_mean,
                (cv.cross_validated_mean / cv.in_sample_mean - 1.0) * 100.0
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_of_broad_names() {
        let k = |s| recording_kind(s);
        assert_eq!(
            k("a/01_undisturbed_slow_rotation_A.csv.gz"),
            "slow_rotation"
        );
        assert_eq!(
            k("05_undisturbed_slow_rotation_with_breaks_B.csv.gz"),
            "slow_rotation"
        );
        assert_eq!(
            k("15_undisturbed_fast_translation_A.csv"),
            "fast_translation"
        );
        assert_eq!(
            k("27_disturbed_phone_vibration_B.csv.gz"),
            "phone_vibration"
        );
        assert_eq!(
            k("32_disturbed_attached_magnet_1cm.csv.gz"),
            "attached_magnet"
        );
        assert_eq!(k("30_disturbed_stationary_magnet_C"), "stationary_magnet");
        assert_eq!(k("flight.csv"), "flight");
    }

    /// A candidate that is best on one kind only is not chosen when that kind is held out:
    /// the cross-validated mean then shows the cost of the choice.
    #[test]
    fn a_choice_fitted_to_one_kind_is_exposed() {
        let table = ScoreTable {
            candidates: vec!["general".into(), "fitted".into()],
            recordings: vec![
                "01_x_slow_rotation_A".into(),
                "02_x_slow_rotation_B".into(),
                "03_x_tapping_A".into(),
            ],
            // "fitted" wins big on tapping, loses a little on rotation: best in-sample.
            scores: vec![vec![1.0, 1.2], vec![1.0, 1.2], vec![3.0, 1.0]],
        };
        let cv = table.cross_validate().unwrap();
        assert_eq!(cv.in_sample_best, "fitted");
        assert!((cv.in_sample_mean - 3.4 / 3.0).abs() < 1e-12);
        // Tapping held out: chosen on rotation = "general" (3.0); rotation held out: chosen on
        // tapping = "fitted" (1.2 each).
        assert!((cv.cross_validated_mean - (3.0 + 2.4) / 3.0).abs() < 1e-12);
        assert_eq!(cv.folds.len(), 2);
    }
}
