//! A user's own recordings through the `triaid` command: other column names and order, other
//! units, blank magnetometer cells, bad rows, a byte-order mark and CRLF, 6-axis files, files
//! that are not recordings, and the commands of the root README's "Bring your own data".

mod common;
use common::{ok, p, triaid, triaid_in};

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Output;

use triaid_sensors::recording::{read_recording_with, ReaderOptions, Record};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const TRIAL: &str = "../../tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz";

fn trial() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(TRIAL)
}

/// The vendored trial's text, decompressed.
fn trial_text() -> String {
    let mut text = String::new();
    flate2::read::MultiGzDecoder::new(std::fs::File::open(trial()).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    text
}

/// The units the messy file is written in.
const MESSY_UNITS: &str = "time=ms,gyro=deg/s,accel=g,mag=gauss";

/// Writes the trial as another logger might: other names in another order, an extra column,
/// time in ms, gyro in deg/s, accelerometer in g, magnetometer in gauss and blank on the rows
/// whose value was not fresh, `moving` as `1.0`/`0.0`, one row with a NaN gyro value (line
/// `nan_line`), CRLF line ends, a byte-order mark, gzip. Values are written with Rust's
/// shortest round-trip formatting.
fn write_messy(path: &Path, clean: &[Record<f64>], nan_line: u64) {
    let text = trial_text();
    let mut out = String::from(
        "\u{feff}Time,Temp,ACC_X,acc_y,acc_z,Gyr_X,Gyr_Y,Gyr_Z,quat_w,quat_x,quat_y,quat_z,\
         Magn_X,Magn_Y,Magn_Z,Movement\r\n",
    );
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving"
    );
    for (line, rec) in lines.zip(clean) {
        let f: Vec<&str> = line.split(',').collect();
        let x = |i: usize| f[i].parse::<f64>().unwrap();
        let t_ms = x(0) * 1e3;
        let deg = |i: usize| x(i).to_degrees();
        let g = |i: usize| x(i) / 9.80665;
        let gauss = |i: usize| x(i) / 100.0;
        let mut row = format!("{t_ms},21.5,{},{},{},", g(4), g(5), g(6));
        if rec.line == nan_line {
            row.push_str(&format!("{},NaN,{},", deg(1), deg(3)));
        } else {
            row.push_str(&format!("{},{},{},", deg(1), deg(2), deg(3)));
        }
        row.push_str(&format!("{},{},{},{},", f[10], f[11], f[12], f[13]));
        if rec.sample.mag.is_some() {
            row.push_str(&format!("{},{},{},", gauss(7), gauss(8), gauss(9)));
        } else {
            row.push_str(",,,");
        }
        row.push_str(if f[14] == "1" { "1.0" } else { "0.0" });
        row.push_str("\r\n");
        out.push_str(&row);
    }
    let mut gz = flate2::write::GzEncoder::new(
        std::fs::File::create(path).unwrap(),
        flate2::Compression::fast(),
    );
    gz.write_all(out.as_bytes()).unwrap();
    gz.finish().unwrap();
}

fn eskf_total(json: &serde_json::Value) -> f64 {
    json["results"][0]["total_rmse_deg"].as_f64().unwrap()
}

/// The test: the messy file gives the clean file's `eskf` result within 0.1 deg
/// total RMSE, and the counts say one row was skipped (the NaN one).
///
/// Why it holds, value by value: each messy value is the clean one converted and written in
/// shortest round-trip form, so reading it back parses exactly the converted `f64`; converting
/// back costs one rounding per operation and the constants' own rounding (180/π and π/180
/// are each within half an ulp), so every value is within 8 ulps (8 × 2⁻⁵³ relative) of the
/// clean one, and the fresh rows are the same rows. The only other difference is the skipped
/// row: one gyro sample of 3.5 ms and, if it was fresh, one magnetometer sample fewer. The
/// 0.1 deg is the requirement for the whole result.
#[test]
fn a_messy_copy_of_a_trial_gives_the_clean_result() {
    let dir = tempfile::tempdir().unwrap();
    let clean = read_recording_with::<f64>(&trial(), ReaderOptions::default()).unwrap();
    assert_eq!(clean.summary.skipped_rows(), 0);
    // The NaN row: the first still row after line 20 000 (a gyro sample at rest).
    let nan_line = clean
        .records
        .iter()
        .find(|r| r.line > 20_000 && r.moving == Some(false))
        .unwrap()
        .line;
    let messy = dir.path().join("messy.csv.gz");
    write_messy(&messy, &clean.records, nan_line);

    // Record by record, through the library.
    let options = ReaderOptions {
        units: MESSY_UNITS.parse().unwrap(),
        ..Default::default()
    };
    let read = read_recording_with::<f64>(&messy, options.clone()).unwrap();
    assert_eq!(read.summary.skipped_rows(), 1);
    assert_eq!(read.summary.skipped[0].first_line, nan_line);
    assert_eq!(read.summary.skipped[0].reason.name(), "gyro-partly-missing");
    assert_eq!(read.summary.ignored_columns, ["Temp"]);
    let kept: Vec<&Record<f64>> = clean
        .records
        .iter()
        .filter(|r| r.line != nan_line)
        .collect();
    assert_eq!(read.records.len(), kept.len());
    let tol = |v: f64| 8.0 * f64::EPSILON / 2.0 * v.abs();
    for (a, b) in kept.iter().zip(&read.records) {
        assert_eq!(a.line, b.line);
        assert!(
            (a.sample.t - b.sample.t).abs() <= tol(a.sample.t),
            "t at {}",
            a.line
        );
        for (x, y) in a
            .sample
            .gyro
            .unwrap()
            .iter()
            .zip(b.sample.gyro.unwrap().iter())
        {
            assert!((x - y).abs() <= tol(*x), "gyro at line {}: {x} {y}", a.line);
        }
        for (x, y) in a.sample.accel.iter().zip(b.sample.accel.iter()) {
            assert!((x - y).abs() <= tol(*x), "accel at line {}", a.line);
        }
        match (a.sample.mag, b.sample.mag) {
            (None, None) => {}
            (Some(m), Some(n)) => {
                for (x, y) in m.iter().zip(n.iter()) {
                    assert!((x - y).abs() <= tol(*x), "mag at line {}", a.line);
                }
            }
            _ => panic!("freshness differs at line {}", a.line),
        }
        assert_eq!(a.truth, b.truth);
        assert_eq!(a.moving, b.moving);
    }

    // The whole result, through the command.
    let json = |args: &[&str]| -> serde_json::Value {
        let o = ok(args);
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let want = json(&["eval", "--json", "--filters", "eskf", p(&trial())]);
    assert!(
        want.get("reading").is_none(),
        "nothing to say on the clean file"
    );
    let got = json(&[
        "eval",
        "--json",
        "--filters",
        "eskf",
        "--units",
        MESSY_UNITS,
        p(&messy),
    ]);
    let (a, b) = (eskf_total(&want), eskf_total(&got));
    println!("eskf total RMSE: clean {a} deg, messy {b} deg");
    assert!((a - b).abs() <= 0.1, "eskf total {a} clean, {b} messy");
    let reading = &got["reading"][0];
    assert_eq!(reading["skipped_rows"], 1);
    assert_eq!(reading["skipped"]["gyro-partly-missing"], 1);
    assert_eq!(reading["ignored_columns"][0], "Temp");
    // The markdown report has a line for the file; `run` says it in its summary.
    let md = String::from_utf8(
        ok(&[
            "eval",
            "--filters",
            "eskf",
            "--units",
            MESSY_UNITS,
            p(&messy),
        ])
        .stdout,
    )
    .unwrap();
    let note = format!(
        "- messy: skipped 1 of {} rows (gyro-partly-missing 1 from line {nan_line}); ignored 1 column `Temp`",
        clean.records.len()
    );
    assert!(md.contains(&note), "{md}");
    let o = ok(&[
        "run",
        "--filter",
        "eskf",
        "--units",
        MESSY_UNITS,
        "--input",
        p(&messy),
        "--out",
        p(&dir.path().join("est.csv")),
    ]);
    let e = stderr(&o);
    assert!(
        e.contains(&format!("gyro-partly-missing 1 from line {nan_line}")),
        "{e}"
    );
    assert!(
        e.contains(&format!("eskf: read {} samples", kept.len())),
        "{e}"
    );
    // The declared units are said back.
    assert!(e.contains(&format!("read as {MESSY_UNITS}")), "{e}");
    // Strict: the NaN row stops the run, naming file, line, column and field.
    let o = triaid(&[
        "run",
        "--filter",
        "eskf",
        "--strict",
        "--units",
        MESSY_UNITS,
        "--input",
        p(&messy),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("messy.csv.gz")
            && e.contains(&format!("line {nan_line}, column 7 (gy): missing")),
        "{e}"
    );
    // Without the units the same file gives a different answer, but not silently: the
    // reading notes say which values look like undeclared units.
    let raw = json(&["eval", "--json", "--filters", "eskf", p(&messy)]);
    let c = raw["results"][0]["total_rmse_deg"].as_f64();
    assert!(c.is_none_or(|c| (c - a).abs() > 1.0), "{c:?}");
    let notes = raw["reading"][0]["notes"].to_string();
    for hint in ["declare accel=g", "declare mag=gauss", "declare time=ms"] {
        assert!(notes.contains(hint), "{notes}");
    }
    assert!(!notes.contains("gyro"), "{notes}");
}

/// The column's text negated exactly (a blank or `nan` cell stays as it is).
fn negated(text: &str) -> String {
    match text.strip_prefix('-') {
        Some(rest) => rest.to_string(),
        None if text.is_empty() || text.eq_ignore_ascii_case("nan") => text.to_string(),
        None => format!("-{text}"),
    }
}

/// A logger whose sensors are turned against the body: the gyro written as (-gy, gx, gz), a
/// quarter turn about z, and the magnetometer as (my, mx, -mz), a half turn about x = y (the
/// usual way a magnetometer chip sits against its accelerometer). Read with `--axes
/// gyro=y,-x,z,mag=y,x,-z` every sample is the trial's, to the bit (each value is the same
/// text, moved and its sign flipped), so `run` writes the same estimates; read without it,
/// the samples differ. A map that names an axis twice is refused, naming it.
#[test]
fn sensors_turned_against_the_body_read_back_with_their_axes() {
    let dir = tempfile::tempdir().unwrap();
    let text = trial_text();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
        (g[1], g[2]) = (negated(f[2]), f[1].to_string());
        (g[7], g[8], g[9]) = (f[8].to_string(), f[7].to_string(), negated(f[9]));
        out.push_str(&g.join(","));
        out.push('\n');
    }
    let turned = dir.path().join("turned.csv");
    std::fs::write(&turned, out).unwrap();
    let axes = "gyro=y,-x,z,mag=y,x,-z";

    let clean = read_recording_with::<f64>(&trial(), ReaderOptions::default()).unwrap();
    let options = ReaderOptions {
        axes: axes.parse().unwrap(),
        ..Default::default()
    };
    let read = read_recording_with::<f64>(&turned, options).unwrap();
    assert_eq!(read.records, clean.records);
    let unturned = read_recording_with::<f64>(&turned, ReaderOptions::default()).unwrap();
    assert_eq!(unturned.records.len(), clean.records.len());
    assert_ne!(unturned.records, clean.records);

    // `run --filter eskf` on `input`, with `extra` arguments.
    let run = |input: &Path, extra: &[&str]| {
        let mut args = vec!["run", "--filter", "eskf", "--input", p(input)];
        args.extend_from_slice(extra);
        triaid(&args)
    };
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    assert!(run(&trial(), &["--out", p(&a)]).status.success());
    let o = run(&turned, &["--axes", axes, "--out", p(&b)]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // The axes applied are said back (the turned sensors only); the clean run says none.
    assert!(
        stderr(&o).contains(": axes gyro=y,-x,z,mag=y,x,-z"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&run(&trial(), &["--out", p(&a)])).contains("axes"));

    let o = run(&turned, &["--axes", "mag=x,x,z"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("axis x is named twice"),
        "{}",
        stderr(&o)
    );
}

/// A small file in the canonical layout with one row changed.
fn small_file(dir: &Path, name: &str, change: Option<(usize, &str)>) -> PathBuf {
    let mut text = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving\n");
    for i in 0..200 {
        let row = format!(
            "{},0.01,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,1",
            f64::from(i) * 0.01
        );
        match change {
            Some((k, r)) if k == i as usize => text.push_str(r),
            _ => text.push_str(&row),
        }
        text.push('\n');
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Each bad row: counted by its reason by default, an error naming its line, column and field
/// with `--strict`.
#[test]
fn bad_rows_are_skipped_and_counted_or_stop_a_strict_read() {
    let dir = tempfile::tempdir().unwrap();
    // Row 100 is on line 102.
    let cases = [
        (
            "0.995,0.01,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0",
            "field-count",
            "line 102: expected 15 fields, found 13",
        ),
        (
            "0.995,0.01,abc,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,1",
            "not-a-number",
            "line 102, column 3 (gy): not a number",
        ),
        (
            "0.995,0.01,-0.02,0.005,0.1,0.2,nan,20,5,-40,1,0,0,0,1",
            "accel-missing",
            "line 102, column 7 (az): missing",
        ),
        (
            ",0.01,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,1",
            "time-missing",
            "line 102, column 1 (t): missing",
        ),
        (
            "0.5,0.01,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,1",
            "time-not-increasing",
            "line 102, column 1 (t): time must increase",
        ),
        (
            "0.995,inf,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,1",
            "non-finite",
            "line 102, column 2 (gx): must be finite",
        ),
        (
            "0.995,0.01,-0.02,0.005,0.1,0.2,9.8,20,5,-40,1,0,0,0,2",
            "moving",
            "line 102, column 15 (moving)",
        ),
    ];
    for (k, (row, reason, error)) in cases.into_iter().enumerate() {
        let file = small_file(dir.path(), &format!("bad{k}.csv"), Some((100, row)));
        let o = ok(&["run", "--filter", "gyro", "--input", p(&file)]);
        let e = stderr(&o);
        assert!(
            e.contains(&format!("skipped 1 of 200 rows ({reason} 1 from line 102)")),
            "{reason}: {e}"
        );
        assert!(e.contains("gyro: read 199 samples"), "{e}");
        let o = triaid(&["run", "--filter", "gyro", "--strict", "--input", p(&file)]);
        assert!(!o.status.success(), "{reason}");
        let e = stderr(&o);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.contains(&format!("bad{k}.csv")) && e.contains(error),
            "{reason}: {e}"
        );
    }
    // A blank magnetometer is no bad row: that row is just not fresh.
    let file = small_file(
        dir.path(),
        "blank_mag.csv",
        Some((100, "0.995,0.01,-0.02,0.005,0.1,0.2,9.8,,,,1,0,0,0,1")),
    );
    let e = stderr(&ok(&[
        "run",
        "--filter",
        "gyro",
        "--strict",
        "--input",
        p(&file),
    ]));
    assert!(
        e.contains("read 200 samples") && !e.contains("skipped"),
        "{e}"
    );
}

/// Files that are not recordings are errors saying why, not "read 0 samples".
#[test]
fn what_is_not_a_recording_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let random = dir.path().join("random.csv");
    // Bytes from a fixed linear congruential sequence.
    let mut x = 12345u32;
    let bytes: Vec<u8> = (0..4096)
        .map(|_| {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (x >> 16) as u8
        })
        .collect();
    std::fs::write(&random, &bytes).unwrap();
    let csv = small_file(dir.path(), "good.csv", None);
    let only_t = dir.path().join("estimates.csv");
    std::fs::write(&only_t, "t,qw,qx,qy,qz\n0,1,0,0,0\n").unwrap();
    let header_only = dir.path().join("header_only.csv");
    std::fs::write(&header_only, "t,gx,gy,gz,ax,ay,az\n").unwrap();
    let cases: [(Vec<&str>, &str); 5] = [
        (
            vec!["run", "--filter", "gyro", "--input", p(&random)],
            "not a recording: binary data",
        ),
        (vec!["eval", p(&random)], "not a recording: binary data"),
        (
            vec![
                "run",
                "--filter",
                "gyro",
                "--format",
                "ah100b",
                "--input",
                p(&csv),
            ],
            "no valid AH100B frame in",
        ),
        (
            vec!["run", "--filter", "gyro", "--input", p(&only_t)],
            "not a recording: no gyro columns (gx, gyro_x, gyr_x, wx, omega_x, ...), no \
             accelerometer columns",
        ),
        (
            vec!["run", "--filter", "gyro", "--input", p(&header_only)],
            "no valid samples",
        ),
    ];
    for (args, want) in cases {
        let o = triaid(&args);
        assert!(!o.status.success(), "{args:?}");
        let e = stderr(&o);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(e.contains(args.last().unwrap()), "names the file: {e}");
        assert!(o.stdout.is_empty());
    }
}

/// A 7-column file (time, gyro, accelerometer) is a 6-axis recording: no magnetometer on any
/// row, and the filters that need none run on it.
#[test]
fn a_seven_column_file_reads_as_six_axis() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("six.csv");
    let mut text = String::from("time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n");
    for i in 0..500 {
        text.push_str(&format!("{},0.01,0,0,0,0,9.81\n", f64::from(i) * 0.01));
    }
    std::fs::write(&file, text).unwrap();
    let r = read_recording_with::<f64>(&file, ReaderOptions::default()).unwrap();
    assert!(!r.columns.has_mag());
    assert_eq!(r.records.len(), 500);
    assert!(r.records.iter().all(|r| r.sample.mag.is_none()));
    let o = ok(&["run", "--filter", "gyro", "--input", p(&file)]);
    let e = stderr(&o);
    assert!(
        e.contains("6-axis (no magnetometer columns)") && e.contains("read 500 samples"),
        "{e}"
    );
}

/// The commands of the root README's "Bring your own data" section, run as they are written
/// on files made like the ones it describes.
#[test]
fn the_readme_commands_for_your_own_data_run() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"))
            .unwrap();
    let start = readme
        .find("## Bring your own data")
        .expect("the section exists");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    let commands: Vec<&str> = section
        .lines()
        .filter_map(|l| l.trim().strip_prefix("triaid "))
        .collect();
    assert!(commands.len() >= 4, "{commands:?}");

    // The files the section talks about: `my_imu.csv` (a simulated flight written as a
    // logger might: its own names, deg/s, g, gauss, ms, the magnetometer blank between its
    // samples) and `my_imu_6axis.csv` (the same without a magnetometer).
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim.csv");
    ok(&[
        "simulate",
        "--scenario",
        "flight",
        "--duration",
        "20",
        "--seed",
        "3",
        "--out",
        p(&sim),
    ]);
    let recs = read_recording_with::<f64>(&sim, ReaderOptions::default())
        .unwrap()
        .records;
    let mut mine = String::from("timestamp_ms,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,qw,qx,qy,qz,moving\n");
    let mut six = String::from("Zeit,Drehrate X,Drehrate Y,Drehrate Z,ax,ay,az\n");
    for r in &recs {
        let s = &r.sample;
        let g = s.gyro.unwrap();
        let q = r.truth.unwrap();
        mine.push_str(&format!(
            "{},{},{},{},{},{},{},",
            s.t * 1e3,
            g.x.to_degrees(),
            g.y.to_degrees(),
            g.z.to_degrees(),
            s.accel.x / 9.80665,
            s.accel.y / 9.80665,
            s.accel.z / 9.80665
        ));
        match s.mag {
            Some(m) => mine.push_str(&format!("{},{},{},", m.x / 100.0, m.y / 100.0, m.z / 100.0)),
            None => mine.push_str(",,,"),
        }
        mine.push_str(&format!(
            "{},{},{},{},{}\n",
            q.w,
            q.i,
            q.j,
            q.k,
            u8::from(r.moving == Some(true))
        ));
        six.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            s.t, g.x, g.y, g.z, s.accel.x, s.accel.y, s.accel.z
        ));
    }
    std::fs::write(dir.path().join("my_imu.csv"), mine).unwrap();
    std::fs::write(dir.path().join("my_imu_6axis.csv"), six).unwrap();
    for c in commands {
        let args: Vec<&str> = c.split_whitespace().collect();
        let o = triaid_in(Some(dir.path()), &args);
        assert!(o.status.success(), "triaid {c}: {}", stderr(&o));
    }
}
