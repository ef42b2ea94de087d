//! End-to-end tests of `triaid eval --inject` and `triaid eval --cross-validate` on the
//! vendored BROAD trials (tests/data of the workspace; BROAD, CC BY 4.0, see its README).

mod common;
use common::triaid;

use std::path::{Path, PathBuf};

fn trial() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz")
}

fn total(json: &str, filter: &str) -> f64 {
    let v: serde_json::Value = serde_json::from_str(json).expect("one JSON object");
    v["mean"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["filter"] == filter)
        .unwrap()["total_rmse_deg"]
        .as_f64()
        .unwrap()
}

/// A frozen gyro makes gyro dead reckoning worse than the healthy gyro does, a scale of one
/// changes nothing, and a bad model is one error line naming the model.
#[test]
fn injected_faults_change_the_scores_and_bad_models_are_refused() {
    let t = trial();
    let run = |inject: Option<&str>| {
        let mut args = vec!["eval", "--json", "--filters", "gyro"];
        if let Some(m) = inject {
            args.extend(["--inject", m]);
        }
        args.push(t.to_str().unwrap());
        let o = triaid(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        total(&String::from_utf8(o.stdout).unwrap(), "gyro")
    };
    let healthy = run(None);
    assert_eq!(run(Some("scale:1")), healthy);
    let frozen = run(Some("freeze:10:1"));
    assert!(
        frozen > 2.0 * healthy,
        "frozen {frozen} vs healthy {healthy}"
    );
    let o = triaid(&["eval", "--inject", "saturate:-5", t.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("saturate:-5") && err.lines().count() == 1,
        "{err}"
    );
}

/// Cross-validation over two kinds of recordings: each kind is scored with the candidate
/// chosen on the other.
#[test]
fn cross_validation_reports_in_sample_and_cross_validated_means() {
    let dir = tempfile::tempdir().unwrap();
    let cands = dir.path().join("c.toml");
    std::fs::write(
        &cands,
        "[default]\n[no-heading]\nheading = { noise_floor = 1.0 }\n",
    )
    .unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    let o = triaid(&[
        "eval",
        "--filters",
        "eskf",
        "--cross-validate",
        cands.to_str().unwrap(),
        data.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(out.contains("| slow_rotation | 1 |"), "{out}");
    assert!(out.contains("| stationary_magnet | 1 |"), "{out}");
    assert!(out.contains("cross-validated:"), "{out}");
    let o = triaid(&[
        "eval",
        "--cross-validate",
        cands.to_str().unwrap(),
        data.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "needs exactly one filter");
}

/// With `--inject` the candidates are scored on the faulted recordings: the default
/// candidate's mean is the mean `eval --inject` gives with the same fault (both printed to
/// three decimals / two), and differs from the unfaulted one.
#[test]
fn cross_validation_scores_the_injected_fault() {
    let dir = tempfile::tempdir().unwrap();
    let cands = dir.path().join("c.toml");
    std::fs::write(
        &cands,
        "[default]\n[floor]\nheading = { noise_floor = 0.05 }\n",
    )
    .unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    let data = data.to_str().unwrap();
    let default_mean = |inject: Option<&str>| {
        let mut args = vec!["eval", "--filters", "eskf", "--cross-validate"];
        args.push(cands.to_str().unwrap());
        if let Some(m) = inject {
            args.extend(["--inject", m]);
        }
        args.push(data);
        let o = triaid(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8(o.stdout).unwrap();
        let row = out
            .lines()
            .find(|l| l.starts_with("| default |"))
            .unwrap_or_else(|| panic!("{out}"))
            .to_string();
        let mean = row.rsplit('|').nth(1).unwrap().trim().trim_matches('*');
        mean.parse::<f64>().unwrap()
    };
    let faulted = default_mean(Some("freeze:10:1"));
    let clean = default_mean(None);
    let o = triaid(&[
        "eval",
        "--json",
        "--filters",
        "eskf",
        "--inject",
        "freeze:10:1",
        data,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let evaluated = total(&String::from_utf8(o.stdout).unwrap(), "eskf");
    assert!(
        (faulted - evaluated).abs() < 6e-4,
        "cv {faulted} vs eval {evaluated}"
    );
    assert!(faulted > clean + 1.0, "faulted {faulted} vs clean {clean}");
}

/// `drop:10:1` on the vendored trial: TRIAD per sample, which does not read the gyro, scores
/// exactly as on the clean trial; `gyro` refuses every sample without a gyro value (its
/// rejected count covers the rows in the windows, counted from the file with the same fault
/// model, plus at most the two samples after each window that the 1 s gap costs it); `eskf`
/// bridges them and ends closer to the truth than `gyro` and than `eskf-gyro-vector`, which
/// cannot bridge.
#[test]
fn dropped_gyro_values_are_refused_or_bridged() {
    let t = trial();
    let filters = "triad,gyro,eskf,eskf-gyro-vector";
    let eval = |inject: Option<&str>| -> serde_json::Value {
        let mut args = vec!["eval", "--json", "--filters", filters];
        if let Some(m) = inject {
            args.extend(["--inject", m]);
        }
        args.push(t.to_str().unwrap());
        let o = triaid(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let clean = eval(None).to_string();
    let dropped = eval(Some("drop:10:1"));
    let d = dropped.to_string();
    assert_eq!(total(&clean, "triad"), total(&d, "triad"));
    let mut records = triaid_sensors::recording::read_recording::<f64>(&t).unwrap();
    let fault: triaid_eval::faults::GyroFault = "drop:10:1".parse().unwrap();
    let n = fault.apply(&mut records) as u64;
    let duration = records.last().unwrap().sample.t - records[0].sample.t;
    let windows = ((duration - 5.0) / 10.0).floor() as u64 + 1;
    assert!(n > 100 * windows, "{n} rows dropped in {windows} windows");
    let rejected = |filter: &str| {
        dropped["results"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["filter"] == filter)
            .unwrap()["rejected"]
            .as_u64()
            .unwrap()
    };
    let g = rejected("gyro");
    assert!(
        n <= g && g <= n + 2 * windows,
        "gyro rejected {g}, {n} dropped"
    );
    let eskf = total(&d, "eskf");
    assert!(eskf < total(&d, "gyro"), "{d}");
    assert!(eskf < total(&d, "eskf-gyro-vector"), "{d}");
}

/// `eval --json` reports the gyro faults the ESKF's monitor found, per file and in the mean:
/// every dropped row as missing, every window as one episode lasting the window, and a frozen
/// window found within the monitor's evidence of five repeats (`REPEATS` in the filter's
/// `gyro_fault.rs`) of its start. Dead reckoning has no monitor and no drift test.
#[test]
fn the_json_counts_the_gyro_faults_found() {
    let t = trial();
    let clean = triaid_sensors::recording::read_recording::<f64>(&t).unwrap();
    let duration = clean.last().unwrap().sample.t - clean[0].sample.t;
    let windows = ((duration - 5.0) / 10.0).floor() as u64 + 1;
    let dt_max = clean
        .windows(2)
        .map(|w| w[1].sample.t - w[0].sample.t)
        .fold(0.0, f64::max);
    for (model, kind) in [("drop:10:1", "missing"), ("freeze:10:1", "frozen")] {
        let mut records = clean.clone();
        let fault: triaid_eval::faults::GyroFault = model.parse().unwrap();
        let n = fault.apply(&mut records) as u64;
        let o = triaid(&[
            "eval",
            "--json",
            "--filters",
            "gyro,eskf",
            "--inject",
            model,
            t.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let find = |list: &str, filter: &str| {
            v[list]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["filter"] == filter)
                .unwrap()["gyro"]
                .clone()
        };
        let g = find("results", "eskf");
        assert_eq!(g, find("mean", "eskf"), "one file: the mean is the file's");
        let found = g[kind].as_u64().unwrap();
        let lo = if kind == "missing" {
            n
        } else {
            n - 5 * windows
        };
        assert!(
            lo <= found && found <= n,
            "{model}: {found} of {n} found: {g}"
        );
        assert_eq!(g["episodes"].as_u64(), Some(windows), "{model}: {g}");
        let (faulted, longest) = (
            g["faulted_s"].as_f64().unwrap(),
            g["longest_s"].as_f64().unwrap(),
        );
        let slack = (n - lo) as f64 / windows as f64 * dt_max + 2.0 * dt_max;
        assert!(
            (faulted / windows as f64 - 1.0).abs() <= slack && (longest - 1.0).abs() <= slack,
            "{model}: {faulted} s in {windows} windows of 1 s, longest {longest}: {g}"
        );
        assert!(g["drift_detections"].is_u64(), "{g}");
        let d = find("results", "gyro");
        assert_eq!(d["episodes"].as_u64(), Some(0), "{d}");
        assert!(d["drift_detections"].is_null(), "{d}");
    }
}
