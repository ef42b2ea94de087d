//! End-to-end tests of the `triaid` command on small generated data.

mod common;
use common::{ok, p, triaid};

use std::path::{Path, PathBuf};
use std::process::Command;

fn simulate(dir: &Path, scenario: &str, duration: &str) -> PathBuf {
    simulate_as(dir, scenario, duration, "csv")
}

/// The first 10 s of the flight as the AH100B's byte stream (`flight.ah100b`).
fn simulate_stream(dir: &Path) -> PathBuf {
    simulate_as(dir, "flight", "10", "ah100b")
}

/// `triaid simulate` of `scenario` for `duration` s (seed 7) in `format`, to
/// `SCENARIO.FORMAT` in `dir`.
fn simulate_as(dir: &Path, scenario: &str, duration: &str, format: &str) -> PathBuf {
    let out = dir.join(format!("{scenario}.{format}"));
    ok(&[
        "simulate",
        "--scenario",
        scenario,
        "--duration",
        duration,
        "--seed",
        "7",
        "--format",
        format,
        "--out",
        p(&out),
    ]);
    out
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["eval", "--json"];
    a.extend_from_slice(args);
    let o = ok(&a);
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(text.trim().lines().count(), 1, "exactly one JSON line");
    serde_json::from_str(&text).expect("valid JSON")
}

fn result<'a>(json: &'a serde_json::Value, filter: &str) -> &'a serde_json::Value {
    json["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["filter"] == filter)
        .unwrap()
}

#[test]
fn eval_json_scores_eskf_better_than_gyro_on_a_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "random", "30");
    let json = eval_json(&["--filters", "gyro,eskf", p(&file)]);
    let obj = json.as_object().unwrap();
    assert_eq!(obj.keys().collect::<Vec<_>>(), ["mean", "results"]);
    let results = json["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    let keys = [
        "consistency",
        "file",
        "filter",
        "gyro",
        "heading_rmse_deg",
        "inclination_rmse_deg",
        "ns_per_sample",
        "rejected",
        "samples",
        "total_rmse_deg",
    ];
    for r in results {
        let mut k: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort();
        assert_eq!(k, keys);
        assert_eq!(r["samples"], 3001);
        assert!(r["ns_per_sample"].as_f64().unwrap() > 0.0);
    }
    let eskf = result(&json, "eskf")["total_rmse_deg"].as_f64().unwrap();
    let gyro = result(&json, "gyro")["total_rmse_deg"].as_f64().unwrap();
    assert!(eskf < gyro, "eskf {eskf} vs gyro {gyro}");
    assert!(eskf < 20.0, "eskf {eskf}");
    let mean = json["mean"].as_array().unwrap();
    assert_eq!(mean.len(), 2);
    assert_eq!(mean[1]["filter"], "eskf");
    assert!((mean[1]["total_rmse_deg"].as_f64().unwrap() - eskf).abs() < 1e-12);
}

/// `eval --json` checks the errors against the covariance a filter reports: on the vendored
/// BROAD trial 05 (BROAD, CC BY 4.0, see tests/data/README.md of the workspace) the ESKF gets
/// both ratios, the six-axis ESKF the inclination ratio only, Madgwick (no covariance) none;
/// the markdown report has the table for the first two only.
#[test]
fn eval_reports_covariance_consistency_for_filters_with_a_covariance() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let filters = "eskf,eskf-6d,madgwick";
    let json = eval_json(&["--filters", filters, p(&trial)]);
    let positive = |v: &serde_json::Value| v.as_f64().is_some_and(|x| x.is_finite() && x > 0.0);
    let eskf = &result(&json, "eskf")["consistency"];
    assert!(
        positive(&eskf["heading"]) && positive(&eskf["inclination"]),
        "{eskf}"
    );
    let used = eskf["samples"].as_u64().unwrap();
    let skipped = eskf["skipped"].as_u64().unwrap();
    assert!(used > 10_000, "{eskf}");
    // Scored samples only: no more than the samples read.
    let read = result(&json, "eskf")["samples"].as_u64().unwrap();
    assert!(used + skipped <= read, "{eskf}");
    let six = &result(&json, "eskf-6d")["consistency"];
    assert!(
        six["heading"].is_null() && positive(&six["inclination"]),
        "{six}"
    );
    assert!(result(&json, "madgwick")["consistency"].is_null());
    // The means: one file, so mean and median are that file's figure.
    let mean = |f: &str| {
        json["mean"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["filter"] == f)
            .unwrap()["consistency"]
            .clone()
    };
    let m = mean("eskf");
    assert_eq!(m["files"], 1);
    for (k, per_file) in [
        ("heading_mean", "heading"),
        ("heading_median", "heading"),
        ("inclination_mean", "inclination"),
        ("inclination_median", "inclination"),
    ] {
        assert_eq!(m[k], eskf[per_file], "{k}");
    }
    assert!(mean("eskf-6d")["heading_mean"].is_null());
    assert!(mean("madgwick").is_null());

    let md = String::from_utf8(ok(&["eval", "--filters", filters, p(&trial)]).stdout).unwrap();
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("covariance consistency: "))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(
        table.len(),
        5,
        "header, rule, one file, mean, median:\n{md}"
    );
    assert_eq!(table[0], "| file | eskf | eskf-6d |");
    assert!(table[2].starts_with("| 05_undisturbed_slow_rotation_with_breaks_B | "));
    assert!(table[4].starts_with("| **median** (1 file) | "));
}

/// Runs `triad` on a simulation, writes a recording whose truth is that estimate, and
/// checks that `eval` scores it zero.
#[test]
fn a_file_whose_estimate_equals_its_truth_scores_zero() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "constant-rate", "5");
    let est = dir.path().join("est.csv");
    ok(&[
        "run",
        "--filter",
        "triad",
        "--input",
        p(&file),
        "--out",
        p(&est),
    ]);
    let est_text = std::fs::read_to_string(&est).unwrap();
    let mut est_lines = est_text.lines();
    assert!(est_lines.next().unwrap().starts_with("t,qw,qx,qy,qz"));
    let sim = std::fs::read_to_string(&file).unwrap();
    let mut out = String::new();
    let mut lines = sim.lines();
    out.push_str(lines.next().unwrap());
    out.push('\n');
    let mut est_rows = est_lines.map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    let mut rows = 0;
    for (line, e) in lines.zip(&mut est_rows) {
        let mut f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[0], e[0], "same time stamps");
        f[10..14].copy_from_slice(&[&e[1], &e[2], &e[3], &e[4]]);
        out.push_str(&f.join(","));
        out.push('\n');
        rows += 1;
    }
    assert!(rows > 400);
    let same = dir.path().join("same.csv");
    std::fs::write(&same, out).unwrap();
    let json = eval_json(&["--filters", "triad", p(&same)]);
    let r = result(&json, "triad");
    assert_eq!(r["samples"], rows);
    for k in ["total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"] {
        assert!(r[k].as_f64().unwrap() < 1e-5, "{k}: {}", r[k]);
    }
    // And the markdown report shows the zero row and the mean row.
    let md = String::from_utf8(ok(&["eval", "--filters", "triad", p(&same)]).stdout).unwrap();
    assert!(md.contains("| same | 0.00 / 0.00 / 0.00 |"), "{md}");
    assert!(md.contains("**mean** (1 file)"));
}

#[test]
fn run_writes_estimates_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "flight", "10");
    let est = dir.path().join("eskf.csv");
    let o = ok(&[
        "run",
        "--filter",
        "eskf",
        "--input",
        p(&file),
        "--out",
        p(&est),
    ]);
    let text = std::fs::read_to_string(&est).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,qw,qx,qy,qz,bx,by,bz,sx,sy,sz");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 990 && rows.len() <= 1001);
    for r in &rows {
        let n = (r[1] * r[1] + r[2] * r[2] + r[3] * r[3] + r[4] * r[4]).sqrt();
        assert!((n - 1.0).abs() < 1e-9);
        assert!(r[8..11].iter().all(|s| *s > 0.0 && *s < 0.5), "std in rad");
    }
    let summary = String::from_utf8(o.stderr).unwrap();
    assert!(
        summary.contains("eskf: read 1001 samples, fused "),
        "{summary}"
    );
    // The low-pass's time constant over the run, within what `adapt_tau` allows: between the
    // update period and the configured time constant.
    let span = summary
        .lines()
        .find_map(|l| l.strip_prefix("eskf: accelerometer low-pass time constant "))
        .unwrap_or_else(|| panic!("no time constant in {summary}"));
    let (lo, rest) = span.split_once('-').unwrap();
    let hi = rest.split_once(' ').unwrap().0;
    let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
    let gravity = triaid_filter::presets::ACCEL_LOWPASS_TAU;
    assert!(
        triaid_filter::presets::UPDATE_PERIOD <= lo && lo <= hi && hi <= gravity,
        "{span}"
    );
    // To stdout without --out; AH100B stream input gives the same number of samples.
    let stream = simulate_stream(dir.path());
    assert_eq!(std::fs::metadata(&stream).unwrap().len(), 57 * 1001);
    let o = ok(&["run", "--filter", "madgwick", "--input", p(&stream)]);
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(stdout.starts_with("t,qw,qx,qy,qz\n"));
    let summary = String::from_utf8(o.stderr).unwrap();
    assert!(summary.contains("read 1001 samples"));
    assert!(!summary.contains("low-pass time constant"), "{summary}");
}

#[test]
fn run_sets_the_eskf_for_the_ah100b_for_its_stream_and_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let stream = simulate_stream(dir.path());
    let csv = simulate(dir.path(), "flight", "10");
    let estimates = |input: &Path, extra: &[&str]| {
        let mut args = vec!["run", "--filter", "eskf", "--input", p(input)];
        args.extend_from_slice(extra);
        String::from_utf8(ok(&args).stdout).unwrap()
    };
    // The module's own stream: set for it without being told; a CSV: the defaults.
    let from_stream = estimates(&stream, &[]);
    let o = ok(&["run", "--filter", "eskf", "--input", p(&stream)]);
    let said = String::from_utf8(o.stderr).unwrap();
    assert!(
        said.contains("eskf: set for the ah100b gyro: bias prior 0.10 deg/s"),
        "{said}"
    );
    let o = ok(&["run", "--filter", "eskf", "--input", p(&csv)]);
    assert!(!String::from_utf8(o.stderr).unwrap().contains("set for"));
    assert_eq!(from_stream, estimates(&stream, &["--sensor", "ah100b"]));
    assert_ne!(from_stream, estimates(&stream, &["--sensor", "broad"]));
    let from_csv = estimates(&csv, &[]);
    assert_eq!(from_csv, estimates(&csv, &["--sensor", "broad"]));
    assert_ne!(from_csv, estimates(&csv, &["--sensor", "ah100b"]));
    // A `--config` file is laid over the sensor's figures: the AH100B's rate noise, bias prior,
    // gyro delay and magnetometer delay set back to the defaults' is the default filter.
    let config = dir.path().join("c.toml");
    std::fs::write(
        &config,
        format!(
            "gyro_rate_noise = {:e}\ninitial_bias_std = {:e}\ngyro_delay = {:e}\nmag_delay = {:e}\n",
            triaid_filter::presets::GYRO_RATE_NOISE,
            triaid_filter::presets::INITIAL_BIAS_STD,
            triaid_filter::presets::GYRO_DELAY,
            triaid_filter::presets::MAG_DELAY
        ),
    )
    .unwrap();
    assert_eq!(
        from_csv,
        estimates(&csv, &["--sensor", "ah100b", "--config", p(&config)])
    );
    let o = triaid(&[
        "run",
        "--filter",
        "eskf",
        "--input",
        p(&csv),
        "--sensor",
        "mpu6050",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("mpu6050") && err.contains("broad, ah100b"),
        "{err}"
    );
    // `eval` says it under its table, for the ESKF variants only.
    let o = ok(&[
        "eval",
        "--filters",
        "eskf,madgwick",
        "--sensor",
        "ah100b",
        p(&csv),
    ]);
    let table = String::from_utf8(o.stdout).unwrap();
    assert!(table.contains("\neskf: set for the ah100b gyro"), "{table}");
    assert!(!table.contains("madgwick: set for"), "{table}");
    let o = ok(&["eval", "--filters", "eskf", p(&csv)]);
    assert!(!String::from_utf8(o.stdout).unwrap().contains("set for"));
    // And `--json` under `"sensor"`, only when it is not the defaults'.
    let v = eval_json(&["--filters", "eskf", "--sensor", "ah100b", p(&csv)]);
    assert_eq!(v["sensor"], "ah100b");
    let v = eval_json(&["--filters", "eskf", "--sensor", "broad", p(&csv)]);
    assert!(v.get("sensor").is_none(), "{v}");
}

#[test]
fn run_every_n_writes_every_nth_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "static", "2");
    let rows = |extra: &[&str]| {
        let mut args = vec!["run", "--filter", "madgwick", "--input", p(&file)];
        args.extend_from_slice(extra);
        let o = ok(&args);
        let text = String::from_utf8(o.stdout).unwrap();
        text.lines().skip(1).map(str::to_string).collect::<Vec<_>>()
    };
    let all = rows(&[]);
    let tenth = rows(&["--every", "10"]);
    // 201 samples, an estimate from the first: rows 0, 10, ..., 200.
    assert_eq!(all.len(), 201);
    let want: Vec<String> = all.iter().step_by(10).cloned().collect();
    assert_eq!(tenth, want);
    let o = triaid(&[
        "run",
        "--filter",
        "madgwick",
        "--input",
        p(&file),
        "--every",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn run_config_switches_optional_blocks_off_and_on() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "constant-rate", "5");
    let run = |filter: &str, config: Option<&str>| {
        let mut args = vec!["run", "--filter", filter, "--input", p(&file)];
        let path = dir.path().join("c.toml");
        if let Some(text) = config {
            std::fs::write(&path, text).unwrap();
            args.extend(["--config", p(&path)]);
        }
        triaid(&args)
    };
    let stdout = |o: std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let default = stdout(run("eskf", None));
    assert!(stdout(run("eskf", Some(""))) == default, "an empty file");
    // The heading observation off: other estimates.
    assert!(stdout(run("eskf", Some("heading = false\n"))) != default);
    // Blocks that never act on this motion (no rest, no gyro fault) off: the same estimates
    // (attitude and bias; the reported std can differ: the gyro monitor's chance repeats of a
    // quantised value keep those samples from the carried-field tracker, whose estimate the
    // reported heading variance includes).
    let estimates = |text: &str| -> Vec<String> {
        text.lines()
            .map(|l| l.split(',').take(8).collect::<Vec<_>>().join(","))
            .collect()
    };
    let off = stdout(run("eskf", Some("zero_rate = false\ngyro_fault = false\n")));
    assert!(
        estimates(&off) == estimates(&default),
        "zero_rate and gyro_fault off"
    );
    // A block the variant leaves out, switched on with its defaults.
    let frames_only = stdout(run("eskf-gyro-triaid", None));
    assert!(stdout(run("eskf-gyro-triaid", Some("heading = true\n"))) != frames_only);
    // Anything else is a one-line error naming the file, the key and what it takes.
    let o = run("eskf", Some("# no magnetometer\nheading = 3\n"));
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(
        e.contains("c.toml") && e.contains("heading") && e.contains("false (off)"),
        "{e}"
    );
}

#[test]
fn run_config_switches_the_online_hard_iron_estimate_on() {
    // Off by default (`EskfConfig::hard_iron`); a file turns it on like any other block.
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "random", "15");
    let run = |config: Option<&str>| {
        let mut args = vec!["run", "--filter", "eskf", "--input", p(&file)];
        let path = dir.path().join("hard_iron.toml");
        if let Some(text) = config {
            std::fs::write(&path, text).unwrap();
            args.extend(["--config", p(&path)]);
        }
        let o = ok(&args);
        (
            String::from_utf8(o.stdout).unwrap(),
            String::from_utf8(o.stderr).unwrap(),
        )
    };
    let (default, summary) = run(None);
    assert!(!summary.contains("hard-iron"), "{summary}");
    assert!(
        run(Some("hard_iron = false\n")).0 == default,
        "off is the default"
    );
    // On with its defaults: the estimate converges on this rotation and is applied, which
    // changes the estimates (the recording has no hard iron: only slightly).
    let (on, summary) = run(Some("hard_iron = true\n"));
    assert!(on != default, "hard_iron = true changed nothing");
    assert!(summary.starts_with("eskf: read 1501 samples"), "{summary}");
    assert!(summary.contains("online hard iron ["), "{summary}");
    // Its keys are read: with a gate that refuses nearly every value, the summary counts
    // the hard-iron rejections.
    let (_, summary) = run(Some("[hard_iron]\ngate = 0.001\n"));
    assert!(summary.contains("hard-iron: innovation-gate"), "{summary}");
    // And checked: an estimate that would count as converged from its prior is refused.
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[hard_iron]\nconverged_std = 1.0\n").unwrap();
    let o = triaid(&[
        "run",
        "--filter",
        "eskf",
        "--config",
        p(&path),
        "--input",
        p(&file),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("hard_iron.converged_std"), "{e}");
}

#[test]
fn run_takes_a_toml_config_and_rejects_unknown_keys() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "static", "3");
    let good = dir.path().join("good.toml");
    std::fs::write(&good, "beta = 0.05\n").unwrap();
    ok(&[
        "run",
        "--filter",
        "madgwick",
        "--config",
        p(&good),
        "--input",
        p(&file),
        "--out",
        p(&dir.path().join("m.csv")),
    ]);
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "# tuning\nbetta = 0.05\n").unwrap();
    let out = dir.path().join("never.csv");
    let o = triaid(&[
        "run",
        "--filter",
        "madgwick",
        "--config",
        p(&bad),
        "--input",
        p(&file),
        "--out",
        p(&out),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("bad.toml") && err.contains("line 2") && err.contains("betta"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::write(&bad, "beta = -1.0\n").unwrap();
    let o = triaid(&[
        "run",
        "--filter",
        "madgwick",
        "--config",
        p(&bad),
        "--input",
        p(&file),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8(o.stderr).unwrap().contains("beta"));
}

#[test]
fn bad_input_fails_with_one_line_naming_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let file = simulate(dir.path(), "static", "1");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut f: Vec<String> = lines[5].split(',').map(str::to_string).collect();
    f[4] = "abc".into();
    lines[5] = f.join(",");
    let broken = dir.path().join("broken.csv");
    std::fs::write(&broken, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("out.csv");
    // With --strict the bad row is an error naming file, line and field (by default it is
    // skipped and counted: see `bad_rows_are_skipped_and_counted_or_stop_a_strict_read`).
    let o = triaid(&[
        "run",
        "--filter",
        "gyro",
        "--strict",
        "--input",
        p(&broken),
        "--out",
        p(&out),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("broken.csv") && err.contains("line 6") && err.contains("(ax)"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written half-way");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "no temporary file left"
    );
    let o = triaid(&["eval", "--strict", "--json", p(&broken)]);
    assert!(!o.status.success());
    assert!(o.stdout.is_empty());
    // A folder with no recording in it (an index file is not one), a config that is not text.
    let empty = dir.path().join("no-recordings");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("trials.csv"), "name,kind\n").unwrap();
    let not_utf8 = dir.path().join("binary.toml");
    std::fs::write(&not_utf8, [0xff, 0xfe, 0x00, 0x41]).unwrap();
    for args in [
        vec!["eval", "--filters", "kalman", p(&file)],
        vec!["eval", p(&dir.path().join("missing.csv"))],
        vec!["simulate", "--scenario", "moon", "--out", p(&out)],
        vec![
            "simulate",
            "--scenario",
            "static",
            "--duration=-1",
            "--out",
            p(&out),
        ],
        vec![
            "simulate",
            "--scenario",
            "static",
            "--duration",
            "-1",
            "--out",
            p(&out),
        ],
        vec![
            "simulate",
            "--scenario",
            "static",
            "--duration",
            "1e308",
            "--out",
            p(&out),
        ],
        vec![
            "simulate",
            "--scenario",
            "static",
            "--seed",
            "-3",
            "--out",
            p(&out),
        ],
        vec![
            "simulate",
            "--scenario",
            "static",
            "--seed",
            "x",
            "--out",
            p(&out),
        ],
        vec!["paper", "--figure", "7"],
        vec!["eval"],
        vec!["eval", p(&empty)],
        vec!["run", "--filter", "nope", "--input", p(&file)],
        vec![
            "run",
            "--filter",
            "gyro",
            "--input",
            p(&dir.path().join("missing.csv")),
        ],
        vec![
            "run",
            "--filter",
            "gyro",
            "--config",
            p(&dir.path().join("missing.toml")),
            "--input",
            p(&file),
        ],
        vec![
            "run",
            "--filter",
            "gyro",
            "--config",
            p(&empty),
            "--input",
            p(&file),
        ],
        vec![
            "run",
            "--filter",
            "gyro",
            "--config",
            p(&not_utf8),
            "--input",
            p(&file),
        ],
        vec!["demo", "--out", p(&file.join("under-a-file"))],
    ] {
        let o = triaid(&args);
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8(o.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("triaid: error: "), "{err}");
        assert!(o.stdout.is_empty(), "{args:?}");
    }
    assert!(!out.exists());
    // The messages say what is wrong, not how the parser fell over.
    let err = |args: &[&str]| String::from_utf8(triaid(args).stderr).unwrap();
    let sim = ["simulate", "--scenario", "static", "--out", p(&out)];
    let e = err(&[&sim[..], &["--duration", "-1"]].concat());
    assert!(
        e.contains("--duration") && e.contains("positive number of seconds"),
        "{e}"
    );
    let e = err(&[&sim[..], &["--seed", "-3"]].concat());
    assert!(e.contains("--seed") && e.contains("whole number"), "{e}");
    let e = err(&["eval", p(&empty)]);
    assert!(
        e.contains("no-recordings") && e.contains("no recordings found"),
        "{e}"
    );
    let e = err(&[
        "run",
        "--filter",
        "gyro",
        "--input",
        p(&dir.path().join("missing.csv")),
    ]);
    assert!(e.contains("missing.csv") && !e.contains("line 0"), "{e}");
    let e = err(&[
        "run",
        "--filter",
        "gyro",
        "--config",
        p(&not_utf8),
        "--input",
        p(&file),
    ]);
    assert!(e.contains("binary.toml"), "{e}");
}

#[test]
fn simulate_writes_gzip_by_name_and_eval_reads_it_back() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &Path| {
        vec![
            "simulate".to_string(),
            "--scenario".into(),
            "flight".into(),
            "--duration".into(),
            "20".into(),
            "--seed".into(),
            "3".into(),
            "--out".into(),
            p(out).into(),
        ]
    };
    let plain = dir.path().join("flight.csv");
    let gz = dir.path().join("flight.csv.gz");
    for out in [&plain, &gz] {
        let a = args(out);
        ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    }
    let bytes = std::fs::read(&gz).unwrap();
    assert_eq!(&bytes[..2], &[0x1f, 0x8b], "gzip magic");
    let plain_len = std::fs::metadata(&plain).unwrap().len();
    assert!((bytes.len() as u64) < plain_len / 2, "compressed");
    // The same data: the same scores, sample for sample.
    let a = eval_json(&["--filters", "eskf,gyro", p(&plain)]);
    let b = eval_json(&["--filters", "eskf,gyro", p(&gz)]);
    for f in ["eskf", "gyro"] {
        let (ra, rb) = (result(&a, f), result(&b, f));
        assert_eq!(ra["samples"], 2001);
        for k in [
            "samples",
            "rejected",
            "total_rmse_deg",
            "heading_rmse_deg",
            "inclination_rmse_deg",
        ] {
            assert_eq!(ra[k], rb[k], "{f} {k}");
        }
    }
    // A folder with both finds both.
    let both = eval_json(&["--filters", "gyro", p(dir.path())]);
    assert_eq!(both["results"].as_array().unwrap().len(), 2);
    // The AH100B stream is read as plain bytes: no gzip for it.
    let o = triaid(&[
        "simulate",
        "--scenario",
        "static",
        "--format",
        "ah100b",
        "--out",
        p(&dir.path().join("s.ah100b.gz")),
    ]);
    assert!(!o.status.success());
    assert!(!dir.path().join("s.ah100b.gz").exists());
}

/// Outputs get the mode `File::create` gives under the caller's umask, not a temporary
/// file's 0600: run under two umasks through the shell.
#[cfg(unix)]
#[test]
fn outputs_get_the_usual_mode_under_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    for (umask, mode) in [("022", 0o644), ("027", 0o640), ("002", 0o664)] {
        let out = dir.path().join(format!("u{umask}.csv.gz"));
        let demo = dir.path().join(format!("demo{umask}"));
        let script = format!(
            "umask {umask} && \"$0\" simulate --scenario static --duration 1 --out \"$1\" \
             && \"$0\" demo --out \"$2\""
        );
        let o = Command::new("sh")
            .args([
                "-c",
                &script,
                env!("CARGO_BIN_EXE_triaid"),
                p(&out),
                p(&demo),
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = |f: &Path| std::fs::metadata(f).unwrap().permissions().mode() & 0o7777;
        assert_eq!(got(&out), mode, "umask {umask}: {:o}", got(&out));
        for f in ["summary.md", "errors.csv", "errors.png"] {
            assert_eq!(got(&demo.join(f)), mode, "umask {umask}: {f}");
        }
    }
}

#[test]
fn demo_prints_every_variant_and_writes_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = ok(&["demo", "--out", p(&out)]);
    let table = String::from_utf8(o.stdout).unwrap();
    for v in triaid_filter::VARIANT_NAMES {
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {v} |")))
            .unwrap_or_else(|| panic!("no row for {v}:\n{table}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // inclination and ns/sample are numbers
        assert!(cells[4].parse::<f64>().unwrap() >= 0.0, "{row}");
        assert!(cells[5].parse::<f64>().unwrap() > 0.0, "{row}");
    }
    for f in [
        "errors.png",
        "inclination.png",
        "increments.png",
        "errors.csv",
        "increments.csv",
        "summary.md",
    ] {
        let path = out.join(f);
        assert!(std::fs::metadata(&path).unwrap().len() > 100, "{f}");
    }
    let png = std::fs::read(out.join("errors.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Under the table: why the accelerometer-aided filters tilt, with the truth's numbers,
    // and the inclination per phase; the same in summary.md.
    assert!(table.contains("bank up to 13."), "{table}");
    assert!(table.contains("| P1 | 0.0–"), "{table}");
    let phase_rows = table
        .lines()
        .filter(|l| l.starts_with("| eskf |"))
        .collect::<Vec<_>>();
    assert_eq!(phase_rows.len(), 2, "main table and per-phase table");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("Inclination RMSE by phase"));
    assert!(table.contains(summary.lines().last().unwrap()));
    assert!(o.stderr.is_empty(), "no note when stderr is not a terminal");
}

fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').filter_map(|x| x.parse().ok()).collect())
        .collect()
}

#[test]
fn paper_figures_reproduce_their_findings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    for fig in ["3", "4", "5", "6"] {
        ok(&["paper", "--figure", fig, "--out", p(out)]);
        assert!(
            std::fs::metadata(out.join(format!("fig{fig}.png")))
                .unwrap()
                .len()
                > 1000
        );
    }
    // Fig. 3: the paper's extraction error grows with the increment; the exact one does not.
    let f3 = read_csv(&out.join("fig3.csv"));
    let last = f3.last().unwrap();
    assert!((last[0] - 5.0).abs() < 0.02, "ramp ends at 5 deg");
    assert!(last[2] > 0.05 && last[1] < 1e-9, "{last:?}");
    let mid = &f3[f3.len() / 2];
    assert!(mid[2] < last[2] && mid[2] > 1e-4);
    // Fig. 4: error proportional to noise, as the covariance predicts.
    let f4 = read_csv(&out.join("fig4.csv"));
    assert_eq!(f4[0][1], 0.0);
    for r in &f4[1..] {
        assert!(
            (r[1] / r[2] - 1.0).abs() < 0.1,
            "measured vs predicted {r:?}"
        );
    }
    assert!(f4.last().unwrap()[1] > 5.0 * f4[1][1]);
    // Fig. 5: TRIAID lags the gyro (bandwidth, magnetometer hold).
    let head = std::fs::read_to_string(out.join("fig5.csv")).unwrap();
    let delays: Vec<f64> = head
        .lines()
        .next()
        .unwrap()
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter_map(|x| x.parse().ok())
        .collect();
    assert_eq!(delays.len(), 2, "{head:.80}");
    assert!(
        delays[0] > 1.0 && delays[0] < 10.0,
        "gyro delay {delays:?} ms"
    );
    assert!(delays[1] > delays[0], "TRIAID delay {delays:?} ms");
    // Fig. 6: integrated TRIAID does not drift away; the integrated gyro does.
    let f6 = read_csv(&out.join("fig6.csv"));
    assert!(f6.len() > 1000);
    let end = f6.last().unwrap();
    assert!(end[2] < 10.0, "TRIAID stays bounded {end:?}");
}

/// BROAD (`../shared/data/broad`): every file is evaluated and the numbers are those the
/// README states, to within a margin. Ignored (a fresh clone has no `../shared`); `.ci/run`
/// runs it with `--ignored`, and it fails when the folder is missing.
#[test]
#[ignore = "needs ../shared"]
fn eval_on_broad() {
    let broad = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/broad");
    assert!(
        broad.is_dir(),
        "BROAD data not found: {} is missing (this ignored test needs ../shared)",
        broad.display()
    );
    let json = eval_json(&["--filters", "eskf,triad", p(&broad)]);
    assert_eq!(json["results"].as_array().unwrap().len(), 30);
    let mean = |f: &str, k: &str| -> f64 {
        json["mean"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["filter"] == f)
            .unwrap()[k]
            .as_f64()
            .unwrap()
    };
    let eskf = mean("eskf", "total_rmse_deg");
    assert!(eskf.is_finite() && eskf < 4.0, "eskf mean total {eskf}");
    assert!(mean("eskf", "inclination_rmse_deg") < 1.5);
    assert!(mean("triad", "total_rmse_deg") > eskf);
}

/// A capture with one corrupted frame (a byte flipped, so its CRC fails): the frame is lost,
/// the frames after it keep the times the module sent them at (100 Hz from the first), and
/// the note says so.
#[test]
fn a_corrupted_frame_in_a_capture_keeps_the_times_after_it() {
    let dir = tempfile::tempdir().unwrap();
    let stream = dir.path().join("s.ah100b");
    ok(&[
        "simulate",
        "--scenario",
        "static",
        "--duration",
        "1",
        "--format",
        "ah100b",
        "--out",
        p(&stream),
    ]);
    let mut bytes = std::fs::read(&stream).unwrap();
    let frames = bytes.len() / 57;
    bytes[57 * 10 + 20] ^= 0xFF;
    std::fs::write(&stream, &bytes).unwrap();
    let o = ok(&["run", "--filter", "madgwick", "--input", p(&stream)]);
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert!(stderr.contains("taken as 1 lost frame"), "{stderr}");
    let times: Vec<f64> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.len(), frames - 1);
    for (i, t) in times.iter().enumerate() {
        let frame = if i < 10 { i } else { i + 1 };
        assert!((t - frame as f64 * 0.01).abs() < 1e-9, "row {i}: t = {t}");
    }
}

/// `eval --config` lays a filter configuration over the defaults of the filter it scores: on
/// the simulated random motion with the gyro frozen for 2 s of every 20, `eskf` with its gyro
/// monitor switched off (`gyro_fault = false`) propagates the frozen rates and errs more than
/// the default, which bridges them; a key the configuration does not have is an error naming
/// it, and nothing is scored.
#[test]
fn eval_config_scores_a_variant_of_the_filter() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate(dir.path(), "random", "60");
    let total = |extra: &[&str]| -> f64 {
        let mut args = vec![
            "eval",
            "--json",
            "--filters",
            "eskf",
            "--inject",
            "freeze:20:2",
        ];
        args.extend_from_slice(extra);
        args.push(p(&rec));
        let o = ok(&args);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["mean"][0]["total_rmse_deg"].as_f64().unwrap()
    };
    let off = dir.path().join("off.toml");
    std::fs::write(&off, "gyro_fault = false\n").unwrap();
    let (default, unbridged) = (total(&[]), total(&["--config", p(&off)]));
    assert!(
        unbridged > 1.5 * default,
        "monitor off {unbridged:.2} deg, default {default:.2}"
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "gyro_faults = false\n").unwrap();
    let o = triaid(&["eval", "--filters", "eskf", "--config", p(&bad), p(&rec)]);
    assert!(!o.status.success());
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert!(stderr.contains("gyro_faults"), "{stderr}");
    assert!(o.stdout.is_empty());
}

/// `eval --reverse` scores the recording played backwards: on the vendored BROAD trial 05
/// (BROAD, CC BY 4.0, see tests/data/README.md of the workspace) the same samples are read and
/// scored, the figures differ from the forward run's (another motion), and `eskf` stays ahead
/// of gyro dead reckoning as it is forwards. This checks the flag's way through the command;
/// `crates/eval/tests/reversal.rs` checks the reversal itself (the rates carry the truth
/// backwards, and would not if left unnegated).
#[test]
fn eval_reverse_scores_the_recording_played_backwards() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let forward = eval_json(&["--filters", "eskf,gyro", p(&trial)]);
    let backward = eval_json(&["--filters", "eskf,gyro", "--reverse", p(&trial)]);
    let total = |json: &serde_json::Value, f: &str| {
        result(json, f)["total_rmse_deg"]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    for f in ["eskf", "gyro"] {
        assert_eq!(
            result(&forward, f)["samples"],
            result(&backward, f)["samples"]
        );
    }
    let (fe, be) = (total(&forward, "eskf"), total(&backward, "eskf"));
    assert!(fe.is_finite() && be.is_finite() && fe != be, "{fe} {be}");
    for json in [&forward, &backward] {
        assert!(total(json, "eskf") < total(json, "gyro"), "{json}");
    }
}

/// `eval --reverse` tells the ESKF the reversed recordings' timing itself: BROAD's
/// magnetometer, 9.6 ms behind the gyro, is as far ahead played backwards. On the vendored
/// trial 05 (BROAD, CC BY 4.0) `--reverse` alone scores `eskf` exactly as `--reverse` with
/// `mag_delay = -0.0096` spelt out in a `--config` file, and a file saying otherwise (the
/// forward timing) wins and scores differently; the markdown output says what it was told.
#[test]
fn eval_reverse_tells_the_eskf_the_reversed_timing() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let dir = tempfile::tempdir().unwrap();
    let config = |name: &str, delay: f64| {
        let path = dir.path().join(name);
        std::fs::write(&path, format!("mag_delay = {delay}\n")).unwrap();
        path
    };
    let delay = triaid_filter::presets::MAG_DELAY;
    let (reversed, forward) = (config("r.toml", -delay), config("f.toml", delay));
    let total = |extra: &[&str]| {
        let mut args = vec!["--filters", "eskf", "--reverse"];
        args.extend_from_slice(extra);
        args.push(p(&trial));
        result(&eval_json(&args), "eskf")["total_rmse_deg"]
            .as_f64()
            .unwrap()
    };
    let told = total(&[]);
    assert_eq!(told, total(&["--config", p(&reversed)]));
    assert_ne!(told, total(&["--config", p(&forward)]));
    let o = Command::new(env!("CARGO_BIN_EXE_triaid"))
        .args(["eval", "--filters", "eskf", "--reverse", p(&trial)])
        .output()
        .unwrap();
    assert!(o.status.success());
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(
        stdout.contains("magnetometer delay -9.6 ms") && stdout.contains("gyro delay 0.0 ms"),
        "{stdout}"
    );
}

/// `eval --start-before-motion` drops the rows before the motion less the given time: on the
/// vendored trial 05 (286 Hz, about 35 s at rest first) 0.5 s before the motion drops about
/// 35 s of rows and still scores the motion; a negative time is refused.
#[test]
fn eval_start_before_motion_drops_the_initial_rest() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let whole = eval_json(&["--filters", "eskf", p(&trial)]);
    let cut = eval_json(&[
        "--filters",
        "eskf",
        "--start-before-motion",
        "0.5",
        p(&trial),
    ]);
    let field = |json: &serde_json::Value, k: &str| result(json, "eskf")[k].as_u64().unwrap();
    let total = |json: &serde_json::Value| result(json, "eskf")["total_rmse_deg"].as_f64();
    assert!(total(&whole).is_some_and(f64::is_finite) && total(&cut).is_some_and(f64::is_finite));
    let dropped = field(&whole, "samples") - field(&cut, "samples");
    assert!((5_000..15_000).contains(&dropped), "{dropped} rows dropped");
    let refused = triaid(&["eval", "--start-before-motion", "-1", p(&trial)]);
    assert!(!refused.status.success());
}

/// `eval --decimate 3` scores the recording at a third of its rate: a third of the rows, and
/// gyro dead reckoning, whose rates are averaged over each three rows so that they integrate
/// to the same rotation, within 0.1 deg of its full-rate error on the vendored trial 05
/// (measured 0.01: what differs is the order in which three rows' rotations compose, about
/// `|dθ_i x dθ_j| / 2` per group with rows of under 0.5 deg, and the dropped last rows).
#[test]
fn eval_decimate_scores_the_recording_at_a_lower_rate() {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz");
    let whole = eval_json(&["--filters", "gyro,eskf", p(&trial)]);
    let third = eval_json(&["--filters", "gyro,eskf", "--decimate", "3", p(&trial)]);
    let samples = |json: &serde_json::Value| result(json, "gyro")["samples"].as_u64().unwrap();
    assert_eq!(samples(&third), samples(&whole) / 3);
    let total =
        |json: &serde_json::Value, f: &str| result(json, f)["total_rmse_deg"].as_f64().unwrap();
    let (full, low) = (total(&whole, "gyro"), total(&third, "gyro"));
    assert!((full - low).abs() < 0.1, "gyro {full:.3} vs {low:.3} deg");
    assert!(total(&third, "eskf").is_finite());
    let refused = triaid(&["eval", "--decimate", "0", p(&trial)]);
    assert!(!refused.status.success());
}
