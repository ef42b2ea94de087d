//! The recording reader on a recording whose data rows are damaged at random (a cell
//! replaced by text, blank, `nan`, `inf` or a huge number; a cell dropped or added; a row cut
//! short; the time set back; stray bytes, invalid UTF-8 among them) never panics, and loses no
//! row silently: every data row is yielded or counted as skipped, by reason; every record
//! yielded has a finite time later than the one before and a finite accelerometer value; and
//! the strict reader stops exactly when a row was skipped, naming a line of the file.

use proptest::prelude::*;
use triaid_sensors::recording::{ReaderOptions, Record, RecordingError, RecordingReader};

const HEAD: &str = "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving";
const FIELDS: usize = 15;

/// A clean data row `k` (100 Hz, a slow rotation, unit truth).
fn clean_row(k: usize) -> Vec<String> {
    let t = k as f64 * 0.01;
    let a = 0.3 * t;
    let (s, c) = (a.sin(), a.cos());
    [
        t,
        0.01,
        -0.02,
        0.3,
        0.1 * s,
        0.1 * c,
        9.8,
        20.0 * c,
        20.0 * s,
        -40.0,
        (a / 2.0).cos(),
        0.0,
        0.0,
        (a / 2.0).sin(),
        1.0,
    ]
    .iter()
    .enumerate()
    .map(|(i, v)| {
        if i == FIELDS - 1 {
            format!("{v:.0}")
        } else {
            format!("{v}")
        }
    })
    .collect()
}

/// What is done to one data row.
#[derive(Debug, Clone)]
enum Damage {
    Cell(usize, String),
    Drop(usize),
    Extra(String),
    Cut(usize),
    TimeBack(f64),
    Bytes(Vec<u8>),
}

fn cell_text() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e400".to_string()),
        Just("1e30".to_string()),
        Just("0".to_string()),
        Just(" 1.5 ".to_string()),
        Just("0x10".to_string()),
        Just("\"2\"".to_string()),
        "[a-z.+-]{1,4}",
        (-1e6..1e6f64).prop_map(|v| v.to_string()),
    ]
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => (0..FIELDS, cell_text()).prop_map(|(i, s)| Damage::Cell(i, s)),
        1 => (0..FIELDS).prop_map(Damage::Drop),
        1 => cell_text().prop_map(Damage::Extra),
        1 => (1..FIELDS).prop_map(Damage::Cut),
        1 => prop_oneof![Just(0.005), Just(0.01), Just(1.0)].prop_map(Damage::TimeBack),
        1 => prop::collection::vec(
            prop_oneof![Just(0xffu8), Just(0xc3), Just(b'\r'), Just(b'"'), Just(0u8), any::<u8>()],
            1..4
        )
        .prop_map(Damage::Bytes),
    ]
}

/// The file's bytes and its number of data rows (one per line).
fn recording(rows: &[Option<Damage>]) -> (Vec<u8>, usize) {
    let mut out = format!("{HEAD}\n").into_bytes();
    for (k, d) in rows.iter().enumerate() {
        let mut cells = clean_row(k);
        let mut bytes = None;
        match d {
            None => {}
            Some(Damage::Cell(i, s)) => cells[*i] = s.clone(),
            Some(Damage::Drop(i)) => {
                cells.remove(*i);
            }
            Some(Damage::Extra(s)) => cells.push(s.clone()),
            Some(Damage::Cut(n)) => cells.truncate(*n),
            Some(Damage::TimeBack(d)) => cells[0] = format!("{}", k as f64 * 0.01 - d),
            Some(Damage::Bytes(b)) => bytes = Some(b.clone()),
        }
        let mut line = cells.join(",").into_bytes();
        if let Some(b) = bytes {
            // Stray bytes inside a cell (never a newline: one data row per line).
            let at = line.len() / 2;
            let b: Vec<u8> = b.into_iter().filter(|&c| c != b'\n').collect();
            line.splice(at..at, b);
        }
        out.extend_from_slice(&line);
        out.push(b'\n');
    }
    (out, rows.len())
}

fn read(bytes: &[u8], strict: bool) -> Result<(Vec<Record<f64>>, u64), RecordingError> {
    let options = ReaderOptions {
        strict,
        ..ReaderOptions::default()
    };
    let mut reader = RecordingReader::<_, f64>::with_options(bytes, None, options);
    let mut records = Vec::new();
    for r in reader.by_ref() {
        records.push(r?);
    }
    Ok((records, reader.summary().skipped_rows()))
}

/// The seed of this file's cases.
const SEED: u64 = 26003;

/// 2000 cases (or `PROPTEST_CASES`) from `SEED` (or `PROPTEST_RNG_SEED`): the same verdict
/// on every run.
fn seeded(cases: u32) -> ProptestConfig {
    use proptest::test_runner::RngSeed;
    let env = |name| std::env::var_os(name).is_none();
    ProptestConfig {
        cases: if env("PROPTEST_CASES") {
            cases
        } else {
            ProptestConfig::default().cases
        },
        rng_seed: if env("PROPTEST_RNG_SEED") {
            RngSeed::Fixed(SEED)
        } else {
            ProptestConfig::default().rng_seed
        },
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(seeded(2000))]

    #[test]
    fn damaged_rows_are_yielded_or_counted_never_lost(
        rows in prop::collection::vec(prop_oneof![3 => Just(None), 1 => damage().prop_map(Some)], 1..60)
    ) {
        let (bytes, n) = recording(&rows);
        let (records, skipped) = read(&bytes, false).map_err(|e| {
            TestCaseError::fail(format!("the lenient reader failed: {e}"))
        })?;
        prop_assert_eq!(records.len() as u64 + skipped, n as u64, "rows lost");
        let mut last_t = f64::NEG_INFINITY;
        for r in &records {
            prop_assert!(r.sample.t.is_finite() && r.sample.t > last_t, "time {} after {}", r.sample.t, last_t);
            last_t = r.sample.t;
            prop_assert!(r.sample.accel.iter().all(|x| x.is_finite()));
            prop_assert!((2..=n as u64 + 1).contains(&r.line), "line {}", r.line);
        }
        match read(&bytes, true) {
            Ok((strict, _)) => {
                prop_assert_eq!(skipped, 0, "strict read what the lenient one skipped");
                prop_assert_eq!(strict.len(), records.len());
            }
            Err(e) => {
                prop_assert!(skipped > 0, "strict refused a file the lenient reader read whole: {}", e);
                prop_assert!(e.to_string().contains("line "), "no line in {}", e);
            }
        }
    }
}
