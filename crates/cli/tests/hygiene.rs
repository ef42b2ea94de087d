//! Limits and outputs of the `triaid` command: `simulate --duration` bounded, an interrupted
//! `simulate` leaving no partial file, file outputs into a missing folder, `calibrate` with
//! `--columns`/`--units`, and crates/cli/README.md against each command's `--help`.

mod common;
use common::{ok, p, triaid};

use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn simulate_duration_is_bounded_and_the_error_names_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.csv");
    for d in ["1e9", "86400.5", "inf"] {
        let o = triaid(&[
            "simulate",
            "--scenario",
            "static",
            "--duration",
            d,
            "--out",
            p(&out),
        ]);
        assert_eq!(o.status.code(), Some(2), "{d}");
        let e = stderr(&o);
        assert_eq!(e.lines().count(), 1, "{e}");
        if d == "inf" {
            assert!(e.contains("positive number of seconds"), "{e}");
        } else {
            assert!(
                e.contains("86400 s (one day)") && e.contains("GB of CSV"),
                "{e}"
            );
        }
    }
    assert!(!out.exists());
    // The limit itself is accepted (checked on a short run: the parser is the same).
    ok(&[
        "simulate",
        "--scenario",
        "static",
        "--duration",
        "0.5",
        "--out",
        p(&out),
    ]);
}

/// The names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[cfg(unix)]
#[test]
fn an_interrupted_simulate_removes_its_partial_file() {
    for signal in ["-INT", "-TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("big.csv");
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_triaid"))
            .args([
                "simulate",
                "--scenario",
                "random",
                "--duration",
                "86400",
                "--out",
                p(&out),
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait for the visible temporary file beside the output to grow.
        let deadline = Instant::now() + Duration::from_secs(60);
        let part = loop {
            let found = names(dir.path())
                .into_iter()
                .find(|n| n.starts_with("big.csv.") && n.ends_with(".part"));
            if let Some(n) = found {
                let path = dir.path().join(&n);
                if std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) > 100_000 {
                    break n;
                }
            }
            assert!(
                Instant::now() < deadline,
                "no partial file: {:?}",
                names(dir.path())
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        let pid = child.id().to_string();
        let kill = std::process::Command::new("kill")
            .args([signal, &pid])
            .status()
            .unwrap();
        assert!(kill.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("interrupted; removed the partial output") && e.contains(&part),
            "{e}"
        );
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
    }
}

#[test]
fn file_outputs_into_a_missing_folder_are_errors_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("r.csv");
    ok(&[
        "simulate",
        "--scenario",
        "static",
        "--duration",
        "2",
        "--out",
        p(&rec),
    ]);
    let missing = dir.path().join("no-such-folder");
    let target = missing.join("out.csv");
    let target_toml = missing.join("cal.toml");
    for args in [
        vec![
            "simulate",
            "--scenario",
            "static",
            "--duration",
            "1",
            "--out",
            p(&target),
        ],
        vec![
            "run",
            "--filter",
            "eskf",
            "--input",
            p(&rec),
            "--out",
            p(&target),
        ],
        vec!["calibrate", "--input", p(&rec), "--out", p(&target_toml)],
    ] {
        let o = triaid(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!(
                "the folder `{}` does not exist",
                missing.display()
            )),
            "{args:?}: {e}"
        );
        assert!(!missing.exists(), "{args:?} created the folder");
    }
    // `demo` and `paper` name folders, which they create (figure 6 is quick).
    let figs = dir.path().join("a/b");
    ok(&["paper", "--figure", "6", "--out", p(&figs)]);
    assert!(figs.join("fig6.csv").exists());
}

#[test]
fn paper_help_names_every_file_a_figure_writes() {
    let dir = tempfile::tempdir().unwrap();
    ok(&["paper", "--figure", "6", "--out", p(dir.path())]);
    let written = names(dir.path());
    assert!(
        written.contains(&"fig6-error.png".to_string()),
        "{written:?}"
    );
    let help = String::from_utf8(ok(&["paper", "--help"]).stdout).unwrap();
    for n in &written {
        let generic = n.replace('6', "N");
        assert!(
            help.contains(n.as_str()) || help.contains(&generic),
            "`paper --help` does not name {n}:\n{help}"
        );
    }
}

/// The CSV at `path` rewritten as another logger might: other column names, the truth and
/// `moving` left out, time in ms, gyro in deg/s, accelerometer in g, and the magnetometer in
/// gauss if `gauss` (else µT, its cells as written).
fn foreign_copy(path: &Path, to: &Path, gauss: bool) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..10],
        ["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"]
    );
    let deg = 180.0 / std::f64::consts::PI;
    let g = 1.0 / 9.80665;
    let m = if gauss { 0.01 } else { 1.0 };
    let scale = [1e3, deg, deg, deg, g, g, g, m, m, m];
    let mut out = String::from("Zeit,rate_x,rate_y,rate_z,f_x,f_y,f_z,feld_x,feld_y,feld_z\n");
    for l in lines {
        let cells: Vec<String> = l
            .split(',')
            .take(10)
            .zip(scale)
            .map(|(c, k)| match c.parse::<f64>() {
                Ok(v) if k != 1.0 => format!("{}", v * k),
                _ => c.to_string(),
            })
            .collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(to, out).unwrap();
}

const FOREIGN_COLUMNS: &str =
    "t=Zeit,gx=rate_x,gy=rate_y,gz=rate_z,ax=f_x,ay=f_y,az=f_z,mx=feld_x,my=feld_y,mz=feld_z";

fn read_calibration(path: &Path) -> triaid_measurement::ImuCalibration<f64> {
    triaid_sensors::CalibrationFile::from_toml(&std::fs::read_to_string(path).unwrap())
        .unwrap()
        .imu_calibration::<f64>()
        .unwrap()
}

#[test]
fn calibrate_reads_other_layouts_with_columns_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("random.csv");
    ok(&["simulate", "--scenario", "random", "--out", p(&rec)]);
    let a = dir.path().join("a.toml");
    let oa = ok(&["calibrate", "--input", p(&rec), "--out", p(&a)]);
    let ca = read_calibration(&a);
    let ha = *ca.mag.as_ref().unwrap().hard_iron();
    let fitted = |o: &std::process::Output| {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.lines()
            .next()
            .unwrap()
            .split(", ")
            .nth(1)
            .unwrap()
            .to_string()
    };
    for gauss in [false, true] {
        let foreign = dir.path().join(format!("foreign-{gauss}.csv"));
        foreign_copy(&rec, &foreign, gauss);
        let b = dir.path().join(format!("b-{gauss}.toml"));
        // Without the map the foreign file is not a recording.
        let o = triaid(&["calibrate", "--input", p(&foreign), "--out", p(&b)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let units = format!(
            "time=ms,gyro=deg/s,accel=g,mag={}",
            if gauss { "gauss" } else { "uT" }
        );
        let ob = ok(&[
            "calibrate",
            "--input",
            p(&foreign),
            "--columns",
            FOREIGN_COLUMNS,
            "--units",
            &units,
            "--out",
            p(&b),
        ]);
        let cb = read_calibration(&b);
        let hb = *cb.mag.as_ref().unwrap().hard_iron();
        if !gauss {
            // The magnetometer cells as written: the same values fitted, the same fit (to
            // the rounding of the other units' conversions, which the fit never sees).
            assert_eq!(fitted(&oa), fitted(&ob));
            assert!((ha - hb).norm() < 1e-12, "{ha} vs {hb}");
            let (sa, sb) = (ca.mag.unwrap(), cb.mag.unwrap());
            assert!((sa.soft_iron() - sb.soft_iron()).norm() < 1e-12);
        } else {
            // In gauss the cells carry other decimals, and the reader's test for
            // interpolated magnetometer rows allows 1.5 units of the finest written decimal:
            // a few rows more count as fresh (8972 for 8965 on this file), the fit moves by
            // far less than its printed 0.001 µT.
            assert!((ha - hb).norm() < 1e-3, "{ha} vs {hb}");
        }
    }
}

/// The options (`--name`) in `text`, without cargo's and clap's own.
fn options(text: &str) -> BTreeSet<String> {
    let mut set = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        rest = &rest[i + 2..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_lowercase() || *c == '-')
            .collect();
        if !name.is_empty()
            && !["help", "version", "features", "release", "ignored"].contains(&name.as_str())
        {
            set.insert(format!("--{name}"));
        }
        rest = &rest[name.len()..];
    }
    set
}

#[test]
fn the_readme_names_every_option_of_each_command_and_no_other() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    // The first cells of the commands table.
    let cells: Vec<&str> = readme
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| l[2..].split(" | ").next())
        .collect();
    for cmd in ["demo", "simulate", "run", "eval", "calibrate", "paper"] {
        let ours: BTreeSet<String> = cells
            .iter()
            .filter(|c| c.contains(&format!("triaid {cmd} ")) || c.contains(&format!("`{cmd}`")))
            .flat_map(|c| options(c))
            .collect();
        let help = String::from_utf8(ok(&[cmd, "--help"]).stdout).unwrap();
        // The options of the help's option list (lines starting with `-`).
        let theirs: BTreeSet<String> = help
            .lines()
            .filter(|l| l.trim_start().starts_with('-'))
            .flat_map(|l| options(l.split("  ").find(|s| !s.is_empty()).unwrap_or("")))
            .collect();
        assert!(!theirs.is_empty(), "{cmd}: {help}");
        assert_eq!(ours, theirs, "README vs `triaid {cmd} --help`");
    }
}
