//! `triaid eval --plot`: a plot of one recording's errors with the fault windows shaded, on a
//! simulated flight (no ../shared needed).

mod common;
use common::{ok, p, triaid};

use std::path::{Path, PathBuf};

fn flight(dir: &Path) -> PathBuf {
    let out = dir.join("flight.csv");
    ok(&[
        "simulate",
        "--scenario",
        "flight",
        "--duration",
        "30",
        "--seed",
        "7",
        "--out",
        p(&out),
    ]);
    out
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// The results without the cost, which differs between runs.
fn scores(v: &serde_json::Value) -> Vec<serde_json::Value> {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().unwrap().remove("ns_per_sample");
            r
        })
        .collect()
}

fn score(v: &serde_json::Value, filter: &str, key: &str) -> f64 {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["filter"] == filter)
        .unwrap()[key]
        .as_f64()
        .unwrap()
}

/// The SVG plot of `freeze:10:1` over 30 s: three shaded windows (5-6 s, 15-16 s, 25-26 s of
/// the 0-30 s axis) plus the legend's swatch, one legend entry per filter with the RMSE the
/// evaluation prints (total for `eskf`, inclination for `eskf-6d`, which uses no
/// magnetometer),
/// and the same scores as `eval` without `--plot`.
#[test]
fn eval_plot_writes_an_svg_with_the_windows_and_the_printed_scores() {
    let dir = tempfile::tempdir().unwrap();
    let rec = flight(dir.path());
    let svg = dir.path().join("errors.svg");
    let base = ["eval", "--json", "--filters", "eskf,eskf-6d"];
    let with_plot = json(&triaid(
        &[
            &base[..],
            &["--inject", "freeze:10:1", "--plot", p(&svg), p(&rec)],
        ]
        .concat(),
    ));
    let without = json(&triaid(
        &[&base[..], &["--inject", "freeze:10:1", p(&rec)]].concat(),
    ));
    assert_eq!(scores(&with_plot), scores(&without));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..80.min(text.len())]);
    assert!(text.trim_end().ends_with("</svg>"));
    assert!(text.contains("flight: attitude error, gyro fault freeze:10:1"));
    assert!(text.contains("gyro frozen (freeze:10:1)"));
    let eskf = score(&with_plot, "eskf", "total_rmse_deg");
    let six = score(&with_plot, "eskf-6d", "inclination_rmse_deg");
    assert!(
        text.contains(&format!("eskf: total, RMSE {eskf:.2} deg")),
        "{eskf}"
    );
    assert!(
        text.contains(&format!("eskf-6d: inclination, RMSE {six:.2} deg")),
        "{six}"
    );
    // The shaded stretches: `x` and `width` of the rectangles in the fault colour.
    let rects: Vec<(f64, f64, f64)> = text
        .split("<rect ")
        .skip(1)
        .map(|r| format!(" {}", r.split('>').next().unwrap()))
        .filter(|r| r.contains(" fill=\"#E6550D\""))
        .map(|r| {
            let attr = |name: &str| -> f64 {
                let start = r.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
                r[start..].split('"').next().unwrap().parse().unwrap()
            };
            (attr("x"), attr("width"), attr("height"))
        })
        .collect();
    let windows: Vec<&(f64, f64, f64)> = rects.iter().filter(|r| r.2 > 100.0).collect();
    assert_eq!(windows.len(), 3, "{rects:?}");
    assert_eq!(rects.len(), 4, "and one legend swatch: {rects:?}");
    // Equal widths, evenly spaced: 1 s windows every 10 s.
    let (w0, gap) = (windows[0].1, windows[1].0 - windows[0].0);
    assert!(w0 > 5.0, "{windows:?}");
    for w in &windows {
        assert!((w.1 - w0).abs() <= 1.0, "{windows:?}");
    }
    assert!((windows[2].0 - windows[1].0 - gap).abs() <= 1.0);
    assert!((gap / w0 - 10.0).abs() < 1.0, "{windows:?}");
    // Nothing else was left in the folder.
    assert_eq!(names(dir.path()), ["errors.svg", "flight.csv"]);
}

/// A PNG plot is a PNG of the plot's size; without `--filters` it scores `eskf` (and
/// `peer-vqf` where built); without `--inject` nothing is shaded, and the markdown report is
/// printed as usual.
#[test]
fn eval_plot_writes_a_png_and_defaults_to_eskf_and_vqf() {
    let dir = tempfile::tempdir().unwrap();
    let rec = flight(dir.path());
    let png = dir.path().join("errors.png");
    let v = json(&triaid(&[
        "eval",
        "--json",
        "--inject",
        "drop:10:1",
        "--plot",
        p(&png),
        p(&rec),
    ]));
    let filters: Vec<&str> = v["mean"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["filter"].as_str().unwrap())
        .collect();
    // The peers are built in when any package of the build enables them (cargo unifies the
    // features of `triaid-eval`), not only with this package's `peers`: the binary says.
    let with_peers = triaid(&["eval", "--filters", "peer-vqf", p(&rec)])
        .status
        .success();
    let expected: &[&str] = if with_peers {
        &["eskf", "peer-vqf"]
    } else {
        &["eskf"]
    };
    assert_eq!(filters, expected);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!((be(16), be(20)), (1000, 460), "width, height");
    assert_eq!((bytes[24], bytes[25]), (8, 2), "8-bit RGB");
    assert_eq!(&bytes[bytes.len() - 8..bytes.len() - 4], b"IEND");
    // A clean run: markdown on stdout, no shading in an SVG of it.
    let svg = dir.path().join("clean.svg");
    let o = ok(&["eval", "--filters", "eskf", "--plot", p(&svg), p(&rec)]);
    let md = String::from_utf8(o.stdout).unwrap();
    assert!(md.contains("| flight |"), "{md}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("flight: attitude error\n"),
        "no fault in the title"
    );
    assert!(!text.contains("#E6550D"));
    assert_eq!(names(dir.path()), ["clean.svg", "errors.png", "flight.csv"]);
}

/// Bad names, several recordings, a missing folder, a bad fault model and `--cross-validate`
/// are refused with one error line, and no plot (nor any other file) is written.
#[test]
fn eval_plot_refuses_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let rec = flight(dir.path());
    let second = dir.path().join("second.csv");
    std::fs::copy(&rec, &second).unwrap();
    let cands = dir.path().join("c.toml");
    std::fs::write(&cands, "[default]\n").unwrap();
    let jpg = dir.path().join("errors.jpg");
    let png = dir.path().join("errors.png");
    let missing = dir.path().join("no-such-folder/errors.png");
    let cases: Vec<(Vec<&str>, i32, &str)> = vec![
        (
            vec!["eval", "--plot", p(&jpg), p(&rec)],
            1,
            "must end in .png or .svg",
        ),
        (
            vec!["eval", "--plot", p(&png), p(&rec), p(&second)],
            1,
            "--plot draws one recording, and 2 were given",
        ),
        (
            vec!["eval", "--plot", p(&png), p(dir.path())],
            1,
            "--plot draws one recording, and 2 were given",
        ),
        (
            vec!["eval", "--plot", p(&missing), p(&rec)],
            1,
            "does not exist",
        ),
        (
            vec!["eval", "--inject", "freeze:1:2", "--plot", p(&png), p(&rec)],
            1,
            "freeze:1:2",
        ),
        (
            vec![
                "eval",
                "--filters",
                "eskf",
                "--cross-validate",
                p(&cands),
                "--plot",
                p(&png),
                p(&rec),
            ],
            2,
            "--plot",
        ),
    ];
    for (args, status, message) in cases {
        let o = triaid(&args);
        assert_eq!(o.status.code(), Some(status), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(e.contains(message), "{args:?}: {e}");
        assert!(o.stdout.is_empty(), "{args:?}: nothing printed");
    }
    assert_eq!(names(dir.path()), ["c.toml", "flight.csv", "second.csv"]);
}
