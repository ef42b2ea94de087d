//! Reports of an [`Evaluation`]: a markdown table (files × filters, plus the mean row) and the
//! JSON object of the `triaid eval --json` contract.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::evaluate::{Evaluation, FileReading};
use crate::metric::{mean_scores, Consistency, MeanConsistency};

/// The credit that must accompany results on BROAD files (CC BY 4.0).
pub const BROAD_CREDIT: &str = "Data: BROAD (D. Laidig, M. Caruso, A. Cereatti, T. Seel, \
\"BROAD - A Benchmark for Robust Inertial Orientation Estimation\", Data 6(7):72, 2021, \
https://doi.org/10.3390/data6070072), CC BY 4.0 (https://creativecommons.org/licenses/by/4.0/); \
converted to CSV for this project (format changed, time column added, values rounded, \
positions dropped, subset of trials).";

/// The BROAD credit in one short line, for plots (the full one is [`BROAD_CREDIT`]).
pub const BROAD_CREDIT_SHORT: &str = "Data: BROAD (Laidig et al., Data 6(7):72, 2021, \
doi:10.3390/data6070072), CC BY 4.0; converted to CSV for this project";

/// Whether `path` looks like a BROAD recording: a folder on its path is named `broad`
/// (any case), or its name is one of BROAD's trial names (`NN_undisturbed_...`,
/// `NN_disturbed_...`).
pub fn is_broad_path(path: &Path) -> bool {
    let named_broad = path.components().any(|c| {
        c.as_os_str()
            .to_str()
            .is_some_and(|s| s.eq_ignore_ascii_case("broad"))
    });
    named_broad || is_broad_trial_name(path)
}

/// Whether any file of the evaluation is a BROAD recording (see [`is_broad_path`]).
pub fn mentions_broad(eval: &Evaluation) -> bool {
    eval.results
        .iter()
        .any(|r| is_broad_path(Path::new(&r.file)))
}

/// BROAD's trial groups among `files`: `("undisturbed", files)` and `("disturbed", files)`
/// for the files whose name contains `_undisturbed_` or `_disturbed_`, leaving out empty
/// groups; nothing when no file belongs to either.
pub fn broad_groups<'a>(files: &[&'a str]) -> Vec<(&'static str, Vec<&'a str>)> {
    ["undisturbed", "disturbed"]
        .into_iter()
        .map(|group| {
            let marker = format!("_{group}_");
            let members = files
                .iter()
                .copied()
                .filter(|f| {
                    Path::new(f)
                        .file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.contains(&marker))
                })
                .collect::<Vec<_>>();
            (group, members)
        })
        .filter(|(_, members)| !members.is_empty())
        .collect()
}

/// Whether `path`'s file name is a BROAD trial's (`NN_undisturbed_...`, `NN_disturbed_...`).
fn is_broad_trial_name(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    name.len() > 3
        && name.as_bytes()[..2].iter().all(u8::is_ascii_digit)
        && (name[2..].starts_with("_undisturbed_") || name[2..].starts_with("_disturbed_"))
}

/// BROAD's kinds of motion among `files` ([`crate::crossval::recording_kind`] of the files
/// named as BROAD trials: slow rotation, fast rotation, ..., attached magnet), in the order
/// of their first file, with spaces for underscores; nothing when fewer than two kinds are
/// present.
pub fn broad_kinds<'a>(files: &[&'a str]) -> Vec<(String, Vec<&'a str>)> {
    let mut kinds: Vec<(String, Vec<&'a str>)> = Vec::new();
    for &f in files {
        if !is_broad_trial_name(Path::new(f)) {
            continue;
        }
        let kind = crate::crossval::recording_kind(f).replace('_', " ");
        match kinds.iter_mut().find(|(k, _)| *k == kind) {
            Some((_, members)) => members.push(f),
            None => kinds.push((kind, vec![f])),
        }
    }
    if kinds.len() < 2 {
        kinds.clear();
    }
    kinds
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "n/a".into()
    }
}

/// "1 file" or "N files", for the mean rows.
fn count_files(n: usize) -> String {
    if n == 1 {
        "1 file".into()
    } else {
        format!("{n} files")
    }
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_else(|| "-".into())
}

fn short_name(file: &str) -> String {
    let name = Path::new(file)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or(file);
    name.trim_end_matches(".gz")
        .trim_end_matches(".csv")
        .to_string()
}

/// The markdown report: a table of files × filters with `total / heading / inclination` RMSE
/// (deg) in each cell and the mean row (for BROAD trials also the means of the undisturbed
/// and the disturbed trials, see [`broad_groups`], and of each kind of motion, see
/// [`broad_kinds`]), then a table of cost per sample and rejections per
/// filter, then, for the filters that report a covariance, a table of files × filters with the
/// consistency ratios `heading / inclination` ([`crate::metric::Consistency`]) and their mean
/// and median rows, then a line per file whose reading is worth a note (rows skipped, columns
/// ignored, no magnetometer; see [`FileReading`]), then the BROAD credit where BROAD files
/// were scored.
pub fn markdown(eval: &Evaluation) -> String {
    let filters: Vec<&str> = eval.mean.iter().map(|m| m.filter.as_str()).collect();
    let mut files: Vec<&str> = Vec::new();
    for r in &eval.results {
        if !files.contains(&r.file.as_str()) {
            files.push(&r.file);
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "RMSE over moving samples, deg: total / heading / inclination \
         (heading and total `-` for filters without a magnetometer)\n"
    );
    let _ = write!(s, "| file |");
    for f in &filters {
        let _ = write!(s, " {f} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in &filters {
        let _ = write!(s, "---:|");
    }
    s.push('\n');
    for file in &files {
        let _ = write!(s, "| {} |", short_name(file));
        for f in &filters {
            let cell = eval.get(file, f).map(|r| {
                let total = if r.scores.heading_rmse_deg.is_some() {
                    num(r.scores.total_rmse_deg)
                } else {
                    "-".into()
                };
                format!(
                    "{total} / {} / {}",
                    opt(r.scores.heading_rmse_deg),
                    num(r.scores.inclination_rmse_deg)
                )
            });
            let _ = write!(s, " {} |", cell.unwrap_or_default());
        }
        s.push('\n');
    }
    let _ = write!(s, "| **mean** ({}) |", count_files(files.len()));
    for m in &eval.mean {
        let _ = write!(
            s,
            " **{} / {} / {}** |",
            opt(m.scores.total_rmse_deg),
            opt(m.scores.heading_rmse_deg),
            num(m.scores.inclination_rmse_deg)
        );
    }
    s.push('\n');
    let groups = broad_groups(&files)
        .into_iter()
        .map(|(g, m)| (g.to_string(), m))
        .chain(broad_kinds(&files));
    for (group, members) in groups {
        let _ = write!(s, "| **mean, {group}** ({}) |", count_files(members.len()));
        for f in &filters {
            let scores = eval
                .results
                .iter()
                .filter(|r| &r.filter == f && members.contains(&r.file.as_str()))
                .map(|r| &r.scores);
            match mean_scores(scores) {
                Some(m) => {
                    let _ = write!(
                        s,
                        " **{} / {} / {}** |",
                        opt(m.total_rmse_deg),
                        opt(m.heading_rmse_deg),
                        num(m.inclination_rmse_deg)
                    );
                }
                None => s.push_str(" |"),
            }
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "\n| filter | ns/sample | samples | rejected | rejected % |\n|---|---:|---:|---:|---:|"
    );
    for m in &eval.mean {
        let pct = if m.samples > 0 {
            100.0 * m.rejected as f64 / m.samples as f64
        } else {
            f64::NAN
        };
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {} | {} |",
            m.filter,
            m.ns_per_sample,
            m.samples,
            m.rejected,
            num(pct)
        );
    }
    gyro_fault_table(&mut s, eval);
    consistency_table(&mut s, eval, &files);
    let notable: Vec<&FileReading> = eval.reading.iter().filter(|r| r.is_notable()).collect();
    if !notable.is_empty() {
        let _ = writeln!(
            s,
            "\nReading (skipped rows are bad rows, counted by reason; `--strict` stops at the \
             first):"
        );
        for r in notable {
            let _ = writeln!(s, "- {}: {}", short_name(&r.file), r.notes());
        }
    }
    if mentions_broad(eval) {
        let _ = writeln!(s, "\n{BROAD_CREDIT}");
    }
    s
}

/// The gyro fault table of [`markdown`]: per filter, over all files, the samples its monitor
/// found faulted by kind, their episodes and duration, and the drift test's detections
/// ([`crate::GyroFaultTally`]); nothing when no filter reported a fault or a detection.
fn gyro_fault_table(s: &mut String, eval: &Evaluation) {
    let any = eval
        .mean
        .iter()
        .any(|m| m.gyro.faulted() > 0 || m.gyro_drift_detections.is_some_and(|n| n > 0));
    if !any {
        return;
    }
    let _ = writeln!(
        s,
        "\ngyro faults found, over all files: samples bridged by kind, runs of them, time \
         faulted and the longest run, s; the drift test's detections (`-`: no such test)\n\n\
         | filter | frozen | saturated | missing | episodes | faulted s | longest s | \
         drift detections |\n|---|---:|---:|---:|---:|---:|---:|---:|"
    );
    for m in &eval.mean {
        let g = &m.gyro;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.1} | {:.2} | {} |",
            m.filter,
            g.frozen,
            g.saturated,
            g.missing,
            g.episodes,
            g.faulted_s,
            g.longest_s,
            m.gyro_drift_detections
                .map_or_else(|| "-".into(), |n| n.to_string())
        );
    }
}

/// `heading / inclination` of a consistency (`-` for no heading ratio).
fn ratios(heading: Option<f64>, inclination: f64) -> String {
    format!("{} / {}", opt(heading), num(inclination))
}

/// The consistency table of [`markdown`]: files × the filters that report a covariance, then
/// the mean and median rows; nothing when no filter reports one.
fn consistency_table(s: &mut String, eval: &Evaluation, files: &[&str]) {
    let filters: Vec<(&str, MeanConsistency)> = eval
        .mean
        .iter()
        .filter_map(|m| Some((m.filter.as_str(), m.scores.consistency?)))
        .collect();
    if filters.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\ncovariance consistency: mean of squared error over the reported variance, \
         heading / inclination (1 = honest; larger = the filter claims more accuracy than it \
         has)\n"
    );
    let _ = write!(s, "| file |");
    for (f, _) in &filters {
        let _ = write!(s, " {f} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in &filters {
        let _ = write!(s, "---:|");
    }
    s.push('\n');
    for file in files {
        let _ = write!(s, "| {} |", short_name(file));
        for (f, _) in &filters {
            let cell = eval
                .get(file, f)
                .and_then(|r| r.scores.consistency)
                .map(|c: Consistency| ratios(c.heading, c.inclination));
            let _ = write!(s, " {} |", cell.unwrap_or_else(|| "-".into()));
        }
        s.push('\n');
    }
    // A filter averaged over fewer files than the table has (no covariance on some) says so.
    let fewer = |m: &MeanConsistency| {
        if m.files < files.len() {
            format!(" ({})", count_files(m.files))
        } else {
            String::new()
        }
    };
    let _ = write!(s, "| **mean** ({}) |", count_files(files.len()));
    for (_, m) in &filters {
        let _ = write!(
            s,
            " **{}**{} |",
            ratios(m.heading_mean, m.inclination_mean),
            fewer(m)
        );
    }
    let _ = write!(s, "\n| **median** ({}) |", count_files(files.len()));
    for (_, m) in &filters {
        let _ = write!(
            s,
            " **{}**{} |",
            ratios(m.heading_median, m.inclination_median),
            fewer(m)
        );
    }
    s.push('\n');
}

#[derive(Serialize)]
struct JsonResult<'a> {
    file: &'a str,
    filter: &'a str,
    total_rmse_deg: f64,
    heading_rmse_deg: Option<f64>,
    inclination_rmse_deg: f64,
    samples: u64,
    rejected: u64,
    ns_per_sample: f64,
    consistency: Option<Consistency>,
    gyro: JsonGyro<'a>,
}

#[derive(Serialize)]
struct JsonMean<'a> {
    filter: &'a str,
    total_rmse_deg: Option<f64>,
    heading_rmse_deg: Option<f64>,
    inclination_rmse_deg: f64,
    consistency: Option<MeanConsistency>,
    gyro: JsonGyro<'a>,
}

#[derive(Serialize)]
struct JsonGyro<'a> {
    #[serde(flatten)]
    faults: &'a crate::GyroFaultTally,
    drift_detections: Option<u64>,
}

#[derive(Serialize)]
struct JsonReading<'a> {
    file: &'a str,
    records: u64,
    skipped_rows: u64,
    skipped: std::collections::BTreeMap<&'static str, u64>,
    ignored_columns: &'a [String],
    notes: &'a [String],
    magnetometer: bool,
}

#[derive(Serialize)]
struct JsonReport<'a> {
    results: Vec<JsonResult<'a>>,
    mean: Vec<JsonMean<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    reading: Vec<JsonReading<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    sensor: Option<&'a str>,
}

/// The JSON object of the `eval --json` contract (one line):
/// `{"results":[{"file","filter","total_rmse_deg","heading_rmse_deg"|null,
/// "inclination_rmse_deg","samples","rejected","ns_per_sample","consistency","gyro"}...],
/// "mean":[{"filter","total_rmse_deg"|null,"heading_rmse_deg"|null,"inclination_rmse_deg",
/// "consistency","gyro"}...]}`.
/// `"gyro"` is what the filter's gyro monitor reported ([`crate::GyroFaultTally`]; in a
/// mean, summed over the files, the longest of their episodes):
/// `{"frozen","saturated","missing","episodes","faulted_s","longest_s","drift_detections"|null}`
/// (samples found faulted by kind, runs of them, time faulted and the longest run in s, and
/// the gyro drift test's detections, `null` for a filter without the test).
/// `"consistency"` is `null` for a filter that reports no covariance; else, in a result,
/// `{"heading"|null,"inclination","samples","skipped"}` (mean squared error over reported
/// variance, see [`Consistency`]; heading `null` for a filter without a magnetometer) and, in
/// a mean, `{"heading_mean"|null,"heading_median"|null,"inclination_mean",
/// "inclination_median","files"}` over the files (see [`MeanConsistency`]).
/// A value that could not be computed (no scored sample) is `null`. When a file's reading is
/// worth a note (see [`FileReading::is_notable`]) a third key, `"reading"`, lists those files:
/// `[{"file","records","skipped_rows","skipped":{REASON:COUNT},"ignored_columns":[...],
/// "notes":[...],"magnetometer"}...]`. `triaid eval --sensor NAME` adds `"sensor":NAME` when
/// it is not `broad` ([`json_for`]).
pub fn json(eval: &Evaluation) -> String {
    json_for(eval, None)
}

/// [`json`], with `"sensor"`: the name of the sensor the ESKF variants were set for
/// (`triaid eval --sensor`) when it is not the defaults'.
pub fn json_for(eval: &Evaluation, sensor: Option<&str>) -> String {
    let report = JsonReport {
        results: eval
            .results
            .iter()
            .map(|r| JsonResult {
                file: &r.file,
                filter: &r.filter,
                total_rmse_deg: r.scores.total_rmse_deg,
                heading_rmse_deg: r.scores.heading_rmse_deg,
                inclination_rmse_deg: r.scores.inclination_rmse_deg,
                samples: r.samples,
                rejected: r.rejected,
                ns_per_sample: r.ns_per_sample,
                consistency: r.scores.consistency,
                gyro: JsonGyro {
                    faults: &r.tally.gyro,
                    drift_detections: r.gyro_drift_detections.map(u64::from),
                },
            })
            .collect(),
        mean: eval
            .mean
            .iter()
            .map(|m| JsonMean {
                filter: &m.filter,
                total_rmse_deg: m.scores.total_rmse_deg,
                heading_rmse_deg: m.scores.heading_rmse_deg,
                inclination_rmse_deg: m.scores.inclination_rmse_deg,
                consistency: m.scores.consistency,
                gyro: JsonGyro {
                    faults: &m.gyro,
                    drift_detections: m.gyro_drift_detections,
                },
            })
            .collect(),
        reading: eval
            .reading
            .iter()
            .filter(|r| r.is_notable())
            .map(|r| JsonReading {
                file: &r.file,
                records: r.summary.records,
                skipped_rows: r.summary.skipped_rows(),
                skipped: r
                    .summary
                    .skipped
                    .iter()
                    .map(|k| (k.reason.name(), k.count))
                    .collect(),
                ignored_columns: &r.summary.ignored_columns,
                notes: &r.summary.notes,
                magnetometer: r.magnetometer,
            })
            .collect(),
        sensor,
    };
    // serde_json writes NaN and infinities as null.
    serde_json::to_string(&report).unwrap_or_else(|_| "{}".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::FileResult;
    use crate::metric::Scores;
    use crate::runner::Tally;

    fn result(file: &str, filter: &str, total: f64, heading: Option<f64>, incl: f64) -> FileResult {
        FileResult {
            file: file.into(),
            filter: filter.into(),
            scores: Scores {
                total_rmse_deg: total,
                heading_rmse_deg: heading,
                inclination_rmse_deg: incl,
                scored_samples: 100,
                consistency: None,
            },
            samples: 120,
            rejected: 0,
            ns_per_sample: 50.0,
            tally: Tally::new(),
            unestimated: 0,
            gyro_drift_detections: None,
        }
    }

    fn broad_evaluation() -> Evaluation {
        let files = [
            "broad/01_undisturbed_slow_rotation_A.csv.gz",
            "broad/02_undisturbed_fast_rotation_B.csv.gz",
            "broad/30_disturbed_magnet_A.csv.gz",
        ];
        let mut results = Vec::new();
        for (k, f) in files.iter().enumerate() {
            let x = k as f64 + 1.0; // 1, 2, 3
            results.push(result(f, "eskf", 2.0 * x, Some(x), 0.5 * x));
            results.push(result(f, "gyro", 4.0 * x, None, x));
        }
        Evaluation::from_results(results, &["eskf".into(), "gyro".into()])
    }

    /// The gyro fault table appears when a filter found a fault, with the sums over files
    /// and the longest episode of any; a filter without the drift test shows `-`.
    #[test]
    fn found_gyro_faults_get_a_table() {
        use triaid_filter::GyroHealth;
        assert!(!markdown(&broad_evaluation()).contains("gyro faults found"));
        let mut results = Vec::new();
        for (k, f) in ["a.csv", "b.csv"].iter().enumerate() {
            let mut r = result(f, "eskf", 1.0, Some(1.0), 1.0);
            // File k: k + 1 episodes of two samples 0.01 s apart, 0.01 s each.
            for i in 0..=k {
                let t0 = i as f64;
                r.tally.gyro.record(GyroHealth::Healthy, t0);
                r.tally.gyro.record(GyroHealth::Frozen, t0 + 0.01);
                r.tally.gyro.record(GyroHealth::Missing, t0 + 0.02);
            }
            r.gyro_drift_detections = Some(k as u32);
            results.push(r);
            results.push(result(f, "gyro", 1.0, None, 1.0));
        }
        let eval = Evaluation::from_results(results, &["eskf".into(), "gyro".into()]);
        let md = markdown(&eval);
        assert!(
            md.contains("| eskf | 3 | 0 | 3 | 3 | 0.1 | 0.02 | 1 |"),
            "{md}"
        );
        assert!(
            md.contains("| gyro | 0 | 0 | 0 | 0 | 0.0 | 0.00 | - |"),
            "{md}"
        );
        let v: serde_json::Value = serde_json::from_str(&json(&eval)).unwrap();
        assert_eq!(v["mean"][0]["gyro"]["episodes"], 3);
        assert_eq!(v["results"][0]["gyro"]["frozen"], 1);
        assert_eq!(v["results"][0]["gyro"]["drift_detections"], 0);
        assert!(v["mean"][1]["gyro"]["drift_detections"].is_null());
    }

    #[test]
    fn broad_trials_get_group_means_after_the_mean_row() {
        let md = markdown(&broad_evaluation());
        let lines: Vec<&str> = md.lines().collect();
        let at = |prefix: &str| {
            lines
                .iter()
                .position(|l| l.starts_with(prefix))
                .unwrap_or_else(|| panic!("no {prefix:?} in\n{md}"))
        };
        let mean = at("| **mean** (3 files) |");
        assert_eq!(
            lines[mean],
            "| **mean** (3 files) | **4.00 / 2.00 / 1.00** | **- / - / 2.00** |"
        );
        // Undisturbed: files 1 and 2; disturbed: file 3 (`_undisturbed_` is not `_disturbed_`).
        assert_eq!(at("| **mean, undisturbed**"), mean + 1);
        assert_eq!(
            lines[mean + 1],
            "| **mean, undisturbed** (2 files) | **3.00 / 1.50 / 0.75** | **- / - / 1.50** |"
        );
        assert_eq!(
            lines[mean + 2],
            "| **mean, disturbed** (1 file) | **6.00 / 3.00 / 1.50** | **- / - / 3.00** |"
        );
        // Then one row per kind of motion, in the order of the files.
        assert_eq!(
            lines[mean + 3],
            "| **mean, slow rotation** (1 file) | **2.00 / 1.00 / 0.50** | **- / - / 1.00** |"
        );
        assert!(lines[mean + 4].starts_with("| **mean, fast rotation** (1 file) |"));
        assert_eq!(
            lines[mean + 5],
            "| **mean, magnet** (1 file) | **6.00 / 3.00 / 1.50** | **- / - / 3.00** |"
        );
        assert!(lines[mean + 6].is_empty());
        // Not for other files.
        let plain = Evaluation::from_results(
            vec![result("sim/flight.csv", "eskf", 1.0, Some(1.0), 1.0)],
            &["eskf".into()],
        );
        assert!(!markdown(&plain).contains("mean, "));
    }

    /// Kinds group the trials of one kind of motion (runs and breaks alike); files not named
    /// as BROAD trials, and a single kind, give no kind rows.
    #[test]
    fn kinds_of_motion_group_broad_trials() {
        let files = [
            "d/01_undisturbed_slow_rotation_A.csv.gz",
            "d/05_undisturbed_slow_rotation_with_breaks_B.csv.gz",
            "d/32_disturbed_attached_magnet_1cm.csv.gz",
            "d/36_disturbed_attached_magnet_5cm.csv.gz",
            "d/flight.csv",
        ];
        let kinds = broad_kinds(&files);
        assert_eq!(
            kinds,
            vec![
                ("slow rotation".to_string(), vec![files[0], files[1]]),
                ("attached magnet".to_string(), vec![files[2], files[3]]),
            ]
        );
        assert!(broad_kinds(&files[..2]).is_empty());
        assert!(broad_kinds(&["a.csv", "b.csv"]).is_empty());
    }

    #[test]
    fn json_keeps_the_contract_shape_for_broad_trials() {
        let v: serde_json::Value = serde_json::from_str(&json(&broad_evaluation())).unwrap();
        let keys = |v: &serde_json::Value| -> Vec<String> {
            v.as_object().unwrap().keys().cloned().collect()
        };
        assert_eq!(keys(&v), ["mean", "results"]);
        assert_eq!(v["results"].as_array().unwrap().len(), 6);
        for r in v["results"].as_array().unwrap() {
            assert_eq!(
                keys(r),
                [
                    "consistency",
                    "file",
                    "filter",
                    "gyro",
                    "heading_rmse_deg",
                    "inclination_rmse_deg",
                    "ns_per_sample",
                    "rejected",
                    "samples",
                    "total_rmse_deg"
                ]
            );
        }
        let mean = v["mean"].as_array().unwrap();
        assert_eq!(mean.len(), 2, "one mean per filter, no group entries");
        for m in mean {
            assert_eq!(
                keys(m),
                [
                    "consistency",
                    "filter",
                    "gyro",
                    "heading_rmse_deg",
                    "inclination_rmse_deg",
                    "total_rmse_deg"
                ]
            );
            assert!(m["consistency"].is_null(), "no covariance reported");
        }
        assert_eq!(mean[1]["total_rmse_deg"], serde_json::Value::Null);
    }

    fn consistency(heading: Option<f64>, inclination: f64) -> Option<Consistency> {
        Some(Consistency {
            heading,
            inclination,
            samples: 90,
            skipped: 10,
        })
    }

    /// Filters with a covariance get a table of their ratios after the cost table, with mean
    /// and median rows; filters without one are left out of it, and without any there is no
    /// table.
    #[test]
    fn consistency_table_follows_the_cost_table() {
        let files = ["a.csv", "b.csv", "c.csv"];
        let mut results = Vec::new();
        for (k, f) in files.iter().enumerate() {
            let x = k as f64 + 1.0; // 1, 2, 3
            let mut eskf = result(f, "eskf", 2.0, Some(1.0), 1.0);
            eskf.scores.consistency = consistency(Some(x * x), x);
            let mut six = result(f, "eskf-6d", 2.0, None, 1.0);
            six.scores.consistency = consistency(None, 10.0 * x);
            results.push(eskf);
            results.push(six);
            results.push(result(f, "gyro", 4.0, None, 2.0));
        }
        let names = ["eskf".into(), "eskf-6d".into(), "gyro".into()];
        let eval = Evaluation::from_results(results, &names);
        let md = markdown(&eval);
        let lines: Vec<&str> = md.lines().collect();
        let cost = lines
            .iter()
            .position(|l| l.starts_with("| filter | ns/sample"))
            .unwrap();
        let title = lines
            .iter()
            .position(|l| l.starts_with("covariance consistency: "))
            .unwrap_or_else(|| panic!("no consistency table in\n{md}"));
        assert_eq!(
            title,
            cost + 2 + names.len() + 1,
            "after the cost table and a blank"
        );
        assert!(lines[title].contains("heading / inclination (1 = honest"));
        assert_eq!(
            &lines[title + 2..title + 9],
            [
                "| file | eskf | eskf-6d |",
                "|---|---:|---:|",
                "| a | 1.00 / 1.00 | - / 10.00 |",
                "| b | 4.00 / 2.00 | - / 20.00 |",
                "| c | 9.00 / 3.00 | - / 30.00 |",
                "| **mean** (3 files) | **4.67 / 2.00** | **- / 20.00** |",
                "| **median** (3 files) | **4.00 / 2.00** | **- / 20.00** |",
            ]
        );
        let v: serde_json::Value = serde_json::from_str(&json(&eval)).unwrap();
        let r = &v["results"][0]["consistency"];
        assert_eq!(r["heading"], 1.0);
        assert_eq!((&r["samples"], &r["skipped"]), (&90.into(), &10.into()));
        assert!(v["results"][1]["consistency"]["heading"].is_null());
        assert!(v["results"][2]["consistency"].is_null());
        let m = &v["mean"][0]["consistency"];
        assert_eq!(
            (&m["heading_median"], &m["inclination_mean"]),
            (&4.0.into(), &2.0.into())
        );
        assert_eq!(m["files"], 3);
        assert!(v["mean"][2]["consistency"].is_null());
        // The RMSE table is as before, and no table without a covariance.
        assert!(md.starts_with("RMSE over moving samples"));
        assert!(!markdown(&broad_evaluation()).contains("covariance consistency"));
    }
}
