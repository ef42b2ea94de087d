//! `triaid run --serial PORT` end to end through a real pseudo-terminal pair: a thread writes
//! the simulated AH100B's byte stream at 100 Hz (with corrupted frames and stray bytes), then
//! closes its end; the binary reads the other end as a serial port.
//!
//! Needs the `serial` feature (`cargo test -p triaid-cli --features serial --test serial`).
#![cfg(all(feature = "serial", unix))]

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use nalgebra::{Quaternion, UnitQuaternion};
use triaid_eval::AttitudeError;
use triaid_sensors::protocol::FrameToSample;
use triaid_sensors::serialport::{SerialPort, TTYPort};

/// Frames written: 12 s at 100 Hz.
const FRAMES: usize = 1200;
/// Frames whose payload gets one flipped bit (a CRC failure each).
fn corrupted(k: usize) -> bool {
    k % 97 == 50
}
/// Frames preceded by 3 stray bytes (a resynchronisation each, no frame lost).
fn stray_before(k: usize) -> bool {
    k % 131 == 90
}

fn number_before(text: &str, what: &str) -> u64 {
    let i = text
        .find(what)
        .unwrap_or_else(|| panic!("`{what}` in {text}"));
    text[..i]
        .split_whitespace()
        .last()
        .and_then(|w| w.trim_start_matches('(').parse().ok())
        .unwrap_or_else(|| panic!("a number before `{what}` in {text}"))
}

#[test]
fn a_live_ah100b_is_estimated_with_bounded_latency_and_its_errors_are_counted() {
    // The simulation: records (with truth) and the module's frames.
    let mut sim = triaid_eval::scenario::scenario("constant-rate", Some(12.0), 7)
        .unwrap()
        .simulation(7)
        .unwrap();
    let mut truth = Vec::new();
    let mut frames = Vec::new();
    while let Some((r, f)) = sim.step() {
        truth.push(r.truth.expect("simulated truth"));
        frames.push(f);
    }
    // 12 s from t = 0 to t = 12 inclusive; the last one dropped.
    assert_eq!(frames.len(), FRAMES + 1);
    frames.truncate(FRAMES);
    let n_bad = (0..FRAMES).filter(|&k| corrupted(k)).count() as u64;
    let n_stray = (0..FRAMES).filter(|&k| stray_before(k)).count() as u64;
    assert!(n_bad >= 10 && n_stray >= 8);
    // Each a run of its own: no stray bytes next to a corrupted frame.
    assert!((0..FRAMES).all(|k| !(corrupted(k) && (stray_before(k) || stray_before(k + 1)))));

    // The reference: the same filter on the frames that arrive, through the library (the
    // time stamps of the lost frames skipped, as the live path does), set for the AH100B as
    // `run --serial` sets it without `--sensor`.
    let mut reference =
        triaid_eval::filters::build_filter_for("eskf", triaid_filter::Sensor::Ah100b, None)
            .unwrap();
    let mut conv = FrameToSample::new(100.0);
    let mut ref_sq = (0.0, 0u64);
    for (k, f) in frames.iter().enumerate() {
        if corrupted(k) {
            conv.skip(1);
            continue;
        }
        let _ = reference.update(&conv.convert::<f64>(f));
        if let Some(q) = reference.nav_from_body() {
            ref_sq.0 += AttitudeError::between(&q, &truth[k]).total.powi(2);
            ref_sq.1 += 1;
        }
    }
    let ref_rmse = (ref_sq.0 / ref_sq.1 as f64).sqrt().to_degrees();

    let (master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    // `pair` opens both ends without close-on-exec: the child would inherit the master, and
    // closing ours would then disconnect nothing. Copies with close-on-exec replace them.
    let cloexec = |p: TTYPort| p.try_clone_native().expect("a close-on-exec copy");
    let (mut master, slave) = (cloexec(master), cloexec(slave));
    let port = slave.name().expect("the slave's path");
    master.set_timeout(Duration::from_secs(1)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_triaid"))
        .args(["run", "--filter", "eskf", "--serial", &port])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let stderr = child.stderr.take().unwrap();
    // Rows with their arrival times.
    let rows = std::thread::spawn(move || {
        let mut rows = Vec::new();
        for line in BufReader::new(stdout).lines() {
            rows.push((Instant::now(), line.unwrap()));
        }
        rows
    });
    let (ready_tx, ready_rx) = mpsc::channel();
    let errors = std::thread::spawn(move || {
        let mut lines = Vec::new();
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap();
            if line.contains("reading AH100B frames") {
                let _ = ready_tx.send(());
            }
            lines.push(line);
        }
        lines
    });
    ready_rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the port opened");

    // The module: one frame every 10 ms, then the cable is pulled.
    let writer = std::thread::spawn(move || {
        let start = Instant::now();
        let mut written = Vec::with_capacity(FRAMES);
        for (k, f) in frames.iter().enumerate() {
            let due = start + Duration::from_millis(10 * k as u64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            let mut bytes = f.encode();
            if corrupted(k) {
                bytes[7 + 4 * 4 + 2] ^= 0x08; // a bit of gyro y
            }
            if stray_before(k) {
                master.write_all(&[0x01, 0x4D, 0x00]).unwrap();
            }
            master.write_all(&bytes).unwrap();
            written.push(Instant::now());
        }
        // Let the last frame through, then disconnect.
        std::thread::sleep(Duration::from_millis(300));
        drop(master);
        written
    });
    let written = writer.join().unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    drop(slave);
    let rows = rows.join().unwrap();
    let stderr = errors.join().unwrap().join("\n");

    // The disconnect ends the run, reported with the counts, as an error.
    let status = status.unwrap_or_else(|| panic!("no end after the disconnect: {stderr}"));
    assert_eq!(status.code(), Some(1), "{stderr}");
    let good = FRAMES as u64 - n_bad;
    assert!(
        stderr.contains(&format!("disconnected after {good} frames")),
        "{stderr}"
    );
    // Every corrupted frame is a CRC failure and a lost frame; stray bytes lose none.
    let report = stderr
        .lines()
        .find(|l| l.contains(": AH100B: "))
        .unwrap_or_else(|| panic!("the counts: {stderr}"));
    assert_eq!(number_before(report, "frames ("), good, "{report}");
    assert_eq!(number_before(report, "bad CRC"), n_bad, "{report}");
    assert_eq!(number_before(report, "bad header"), 0, "{report}");
    assert_eq!(number_before(report, "frames lost"), n_bad, "{report}");
    assert_eq!(
        number_before(report, "bytes discarded"),
        57 * n_bad + 3 * n_stray,
        "{report}"
    );
    assert_eq!(number_before(report, "runs"), n_bad + n_stray, "{report}");
    assert!(stderr.contains("resynchronised after"), "{stderr}");

    // One row per estimate, each stamped with its frame's time.
    let (header, rows) = rows.split_first().expect("a header");
    assert_eq!(header.1, "t,qw,qx,qy,qz,bx,by,bz,sx,sy,sz");
    assert_eq!(number_before(report, "rows written"), rows.len() as u64);
    assert!(rows.len() as u64 >= good - 10, "{} rows", rows.len());
    let mut latencies = Vec::new();
    let mut sq = 0.0;
    for (arrived, row) in rows {
        let v: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        let k = (v[0] * 100.0).round() as usize;
        assert!(k < FRAMES && !corrupted(k), "row {row}");
        latencies.push(arrived.duration_since(written[k]).as_secs_f64());
        let q = UnitQuaternion::new_normalize(Quaternion::new(v[1], v[2], v[3], v[4]));
        sq += AttitudeError::between(&q, &truth[k]).total.powi(2);
    }
    let rmse = (sq / rows.len() as f64).sqrt().to_degrees();
    latencies.sort_by(f64::total_cmp);
    let pct = |p: f64| latencies[((latencies.len() - 1) as f64 * p) as usize] * 1e3;
    eprintln!(
        "latency ms: median {:.2}, 99th percentile {:.2}, max {:.2}; RMSE {rmse:.3} deg \
         (reference {ref_rmse:.3} deg)",
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    // Latency: each row leaves the program as soon as its frame is decoded (its work is a
    // decode and one filter update, microseconds), so a row waits for no later frame: the
    // median is below one frame period (10 ms). The maximum allows for the scheduler of a
    // busy 2-core machine (a 25-frame hiccup) and is still far below what any buffering of
    // rows gives (the file path's 64 KiB chunks hold about 400 rows, 4 s).
    assert!(pct(0.5) < 10.0, "median latency {} ms", pct(0.5));
    assert!(pct(1.0) < 250.0, "max latency {} ms", pct(1.0));
    // Attitude: the same estimates as the library on the same frames (up to the filter's
    // first estimate, nothing differs in the data), so the error is the reference's; the
    // absolute bound is what `eval` gives for this simulation from a file (0.87 deg) with
    // room for the lost frames' 20 ms steps.
    assert!((rmse - ref_rmse).abs() < 1e-9, "{rmse} vs {ref_rmse}");
    assert!(rmse < 1.5, "RMSE {rmse} deg");
}

#[test]
fn a_missing_port_is_an_error_naming_it() {
    let o = Command::new(env!("CARGO_BIN_EXE_triaid"))
        .args(["run", "--filter", "eskf", "--serial", "/dev/no-such-port"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.starts_with("triaid: error: /dev/no-such-port: cannot open the serial port"),
        "{e}"
    );
}
