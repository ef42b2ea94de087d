//! Reads the 15 BROAD recordings of `shared/data/broad`. The tests are `#[ignore]`d, since a
//! fresh clone has no `shared/`; `.ci/run` runs them with `--ignored`, and they fail (never
//! pass silently) when the folder is missing.

use std::path::PathBuf;
use std::time::Instant;

use triaid_sensors::recording::{open_recording, open_recording_with, MagFreshness, ReaderOptions};

/// The folder of the BROAD files: `$TRIAID_SHARED/data/broad`, else
/// `<workspace>/../shared/data/broad`; panics when it has no `trials.csv`.
fn broad_dir() -> PathBuf {
    let base = match std::env::var_os("TRIAID_SHARED") {
        Some(s) => PathBuf::from(s),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    let dir = base.join("data/broad");
    assert!(
        dir.join("trials.csv").is_file(),
        "BROAD data not found: {} has no trials.csv (this ignored test needs ../shared, or \
         TRIAID_SHARED set to a folder with data/broad)",
        dir.display()
    );
    dir
}

/// Row counts counted once with `zcat | wc -l` (minus the header).
const EXPECTED: [(&str, u64); 15] = [
    ("01_undisturbed_slow_rotation_A.csv.gz", 56940),
    ("03_undisturbed_slow_rotation_C.csv.gz", 58412),
    ("05_undisturbed_slow_rotation_with_breaks_B.csv.gz", 59212),
    ("06_undisturbed_fast_rotation_A.csv.gz", 56380),
    ("09_undisturbed_fast_rotation_with_breaks_B.csv.gz", 53711),
    ("11_undisturbed_slow_translation_B.csv.gz", 54214),
    (
        "14_undisturbed_slow_translation_with_breaks_B.csv.gz",
        55402,
    ),
    ("15_undisturbed_fast_translation_A.csv.gz", 52556),
    ("24_disturbed_tapping_A.csv.gz", 57746),
    ("27_disturbed_phone_vibration_B.csv.gz", 54952),
    ("28_disturbed_stationary_magnet_A.csv.gz", 52628),
    ("30_disturbed_stationary_magnet_C.csv.gz", 50059),
    ("32_disturbed_attached_magnet_1cm.csv.gz", 47639),
    ("34_disturbed_attached_magnet_3cm.csv.gz", 48305),
    ("36_disturbed_attached_magnet_5cm.csv.gz", 46647),
];

#[test]
#[ignore = "needs ../shared"]
fn all_broad_files_read_with_expected_row_counts() {
    let dir = broad_dir();
    // The index gives duration and rate; rows = duration * rate, to within one row of rounding
    // of the printed duration (2 decimals = 0.005 s = 1.4 rows).
    let index = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    let mut from_index = std::collections::HashMap::new();
    for line in index.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let rows = f[2].parse::<f64>().unwrap() * f[3].parse::<f64>().unwrap();
        from_index.insert(f[0].to_string(), rows);
    }
    let mut total_ms = 0.0;
    for (name, expected) in EXPECTED {
        let path = dir.join(name);
        let start = Instant::now();
        let mut n = 0u64;
        let mut fresh = 0u64;
        let mut nan_truth = 0u64;
        let mut moving = 0u64;
        let mut last_t = -1.0;
        for r in open_recording::<f64>(&path).unwrap() {
            let r = r.unwrap_or_else(|e| panic!("{e}"));
            n += 1;
            assert_eq!(r.line, n + 1);
            assert!(r.sample.t > last_t);
            last_t = r.sample.t;
            fresh += u64::from(r.sample.mag.is_some());
            nan_truth += u64::from(r.truth.is_none());
            moving += u64::from(r.moving == Some(true));
        }
        let ms = start.elapsed().as_secs_f64() * 1e3;
        total_ms += ms;
        assert_eq!(n, expected, "{name}");
        let idx = from_index[name];
        assert!(
            (n as f64 - idx).abs() <= 1.5,
            "{name}: {n} rows vs {idx} from trials.csv"
        );
        // Fresh magnetometer values: about 101 Hz of 285.714 Hz, i.e. 35 % of the rows.
        let share = fresh as f64 / n as f64;
        assert!((0.33..0.37).contains(&share), "{name}: fresh share {share}");
        assert!(nan_truth < n / 10 && moving > n / 3, "{name}");
        eprintln!(
            "{name}: {n} rows in {ms:.1} ms, fresh mag {:.1} %, nan truth {:.1} %",
            100.0 * share,
            100.0 * nan_truth as f64 / n as f64
        );
    }
    eprintln!("total read time {total_ms:.0} ms");
}

#[test]
#[ignore = "needs ../shared"]
fn broad_freshness_modes_differ_as_documented() {
    let dir = broad_dir();
    let path = dir.join(EXPECTED[0].0);
    let count = |m: MagFreshness| {
        open_recording_with::<f32>(
            &path,
            ReaderOptions {
                mag_freshness: m,
                ..Default::default()
            },
        )
        .unwrap()
        .filter(|r| r.as_ref().unwrap().sample.mag.is_some())
        .count()
    };
    let every = count(MagFreshness::EveryRow);
    let changed = count(MagFreshness::Changed);
    let fresh = count(MagFreshness::ChangedNotInterpolated);
    assert_eq!(every, 56940);
    // Counted with an independent script: 20177 fresh, 20177 interpolated, 16586 held.
    assert_eq!(fresh, 20177);
    assert_eq!(changed, 20177 * 2);
}

#[test]
#[ignore = "needs ../shared"]
fn replayed_broad_truth_matches_the_recorded_gyro() {
    use triaid_sensors::trajectory::{Replay, Trajectory};
    let dir = broad_dir();
    let recs = triaid_sensors::read_recording::<f64>(&dir.join(EXPECTED[0].0)).unwrap();
    let replay = Replay::from_records(&recs).unwrap();
    let t0 = recs.iter().find(|r| r.truth.is_some()).unwrap().sample.t;
    // Over the movement phase, the replayed truth rate (piecewise constant between truth
    // samples) against the gyro: the README reports a lag of 1-1.25 samples, so compare with
    // the rate one sample later and require most of the signal to be explained.
    let (mut err2, mut sig2) = (0.0, 0.0);
    for w in recs.windows(3) {
        if w[1].moving != Some(true) || w[1].truth.is_none() {
            continue;
        }
        let rate = replay.state(w[0].sample.t - t0).angular_rate;
        let g = w[1].sample.gyro.unwrap();
        err2 += (g - rate).norm_squared();
        sig2 += g.norm_squared();
    }
    let ratio = (err2 / sig2).sqrt();
    eprintln!("replay rate vs gyro: relative rms difference {ratio:.3}");
    assert!(ratio < 0.3, "{ratio}");
}

/// The magnetometer's delay against the gyro, fitted on each trial that calibrates (the
/// others turn too little for the ellipsoid fit, or carry a magnet): one sensor, one delay.
/// Each trial's estimate lies within its error bound of the trials' weighted mean (5.41
/// jackknife standard deviations, with the mean's own: the Student t's 99.9 % quantile for
/// seven degrees of freedom), 9-10.5 ms behind the gyro: against the optical truth the gyro
/// lags by about 1.2 rows (4 ms) and the magnetometer by about 4 (14 ms), measured apart from
/// this fit (measured 9.56 ± 0.06 over six trials, each 9.1-10.1 within 0.1-0.6 ms). Played
/// backwards in time (rows reversed on the same clock, rates negated) the magnetometer is as
/// far ahead.
#[test]
#[ignore = "needs ../shared"]
fn broad_magnetometer_lags_its_gyro_by_one_delay() {
    use triaid_sensors::calibration::{calibrate, StillOptions};
    let mut fits = Vec::new();
    for (name, _) in EXPECTED {
        let records =
            triaid_sensors::recording::read_recording::<f64>(&broad_dir().join(name)).unwrap();
        let samples: Vec<_> = records.iter().map(|r| r.sample).collect();
        let Ok(c) = calibrate(&samples, &StillOptions::default()) else {
            continue;
        };
        let d = c.mag_delay.expect("a calibrated trial turns enough");
        let end = samples.last().unwrap().t;
        let backwards: Vec<_> = samples
            .iter()
            .rev()
            .map(|s| triaid_measurement::ImuSample {
                t: end - s.t,
                gyro: s.gyro.map(|w| -w),
                ..*s
            })
            .collect();
        let b = calibrate(&backwards, &StillOptions::default())
            .unwrap()
            .mag_delay
            .unwrap();
        eprintln!(
            "{name}: {:.2} ms (± {:.2}), backwards {:.2} (± {:.2})",
            d.delay * 1e3,
            d.std * 1e3,
            b.delay * 1e3,
            b.std * 1e3
        );
        let bound = 5.41 * (d.std.powi(2) + b.std.powi(2)).sqrt();
        assert!(
            (d.delay + b.delay).abs() < bound,
            "{name}: {d:?} backwards {b:?}"
        );
        fits.push(d);
    }
    assert!(fits.len() >= 5, "{} trials calibrated", fits.len());
    let weight: f64 = fits.iter().map(|d| d.std.powi(-2)).sum();
    let mean = fits.iter().map(|d| d.delay * d.std.powi(-2)).sum::<f64>() / weight;
    let mean_std = weight.powf(-0.5);
    eprintln!(
        "weighted mean {:.2} ms (± {:.2})",
        mean * 1e3,
        mean_std * 1e3
    );
    assert!((0.009..=0.0105).contains(&mean), "{mean}");
    for d in &fits {
        let bound = 5.41 * (d.std.powi(2) + mean_std.powi(2)).sqrt();
        assert!((d.delay - mean).abs() < bound, "{d:?} against {mean}");
    }
}
