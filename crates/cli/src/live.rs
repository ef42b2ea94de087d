//! `triaid run --serial PORT`: a live AH100B (feature `serial`).
//!
//! The port is read in chunks with a 100 ms timeout; each chunk goes through the incremental
//! frame decoder, each frame becomes a sample (time stamps `k / 100 Hz`, frames lost to a bad
//! CRC counted in, see [`FrameToSample::frames_in_run`]), and each estimate is written and
//! flushed as soon as its frame is decoded, so an estimate leaves the program within one read
//! of its frame's last byte. Memory is bounded: the decoder holds at most one read chunk plus
//! one partial frame, and nothing else is kept (rows go straight to their destination).
//!
//! Resynchronisations (rejected runs: bad CRC, bad header, stray bytes) are reported on
//! stderr as they happen, at most once a second, with the totals; the end of the stream
//! (the device gone: a read error or the end of the input) is reported with every count,
//! and is an error (exit status 1), as the stream of a connected module never ends by
//! itself. Ctrl-C stops it cleanly (the counts, exit status 0); a second Ctrl-C exits at once.
//!
//! Without the `serial` feature only the error saying so is used (the loop, generic over
//! any byte source, is still built and unit-tested).
#![cfg_attr(not(feature = "serial"), allow(dead_code, unused_imports))]

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use triaid_eval::evaluate::DynFilter;
use triaid_eval::{EvalError, Tally};
use triaid_sensors::protocol::{DecoderStats, FrameDecoder, FrameToSample, BAUD};

use crate::commands::Result;
use crate::run::{end_of_run_lines, EstimateRows, LowpassSpan, Preparation};

/// The AH100B's output rate in output mode 1, Hz (research/sensors.md §1.3).
const RATE_HZ: f64 = 100.0;
/// Read timeout: how often the loop looks at Ctrl-C and at silence when no byte comes.
const READ_TIMEOUT: Duration = Duration::from_millis(100);
/// Silence after which a warning says so (the module sends a frame every 10 ms).
const SILENCE: Duration = Duration::from_secs(2);
/// Least time between two resynchronisation notes.
const NOTE_INTERVAL: Duration = Duration::from_secs(1);

/// Why a live stream ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum End {
    /// The device went away (read error or end of input), with the reason.
    Disconnected(String),
    /// Stopped on request (Ctrl-C).
    Stopped,
}

/// What a live stream gave.
#[derive(Debug, Clone)]
pub struct Live {
    /// The filter's tally.
    pub tally: Tally,
    /// The accelerometer low-pass's time constant over the run.
    pub lowpass: LowpassSpan,
    /// The decoder's counts (after the end of the stream: an incomplete last frame counted
    /// as rejected).
    pub stats: DecoderStats,
    /// Frames lost in rejected runs (see [`FrameToSample::frames_in_run`]).
    pub lost_frames: u64,
    /// Rows written.
    pub rows: u64,
    /// How it ended.
    pub end: End,
}

/// What turns samples into rows: the preparation, the filter, one row per `every` estimates.
pub struct Estimator<'a> {
    /// The fault model and calibration applied first.
    pub preparation: &'a mut Preparation,
    /// The filter.
    pub filter: &'a mut DynFilter,
    /// One row per this many estimates (from 1).
    pub every: u64,
}

/// Streams a byte source through the decoder and the estimator, writing its rows to `out`
/// (flushed per row). `stop` is looked at between reads; `note` gets the lines for stderr
/// while the stream runs. `name` names the source in notes.
pub fn stream<R: Read + ?Sized>(
    input: &mut R,
    name: &str,
    estimator: Estimator<'_>,
    out: &mut dyn Write,
    stop: &dyn Fn() -> bool,
    note: &mut dyn FnMut(String),
) -> std::io::Result<Live> {
    let Estimator {
        preparation,
        filter,
        every,
    } = estimator;
    let mut decoder = FrameDecoder::new();
    let mut conv = FrameToSample::new(RATE_HZ);
    let mut chunk = vec![0u8; 4096];
    let mut tally = Tally::new();
    let mut lowpass = LowpassSpan::default();
    let mut rows = EstimateRows::default();
    let mut line = String::new();
    let (mut estimates, mut written, mut lost) = (0u64, 0u64, 0u64);
    let mut rejected_seen = 0u64;
    let mut runs_noted = 0u64;
    let mut last_note: Option<Instant> = None;
    let mut last_data = Instant::now();
    let mut silence_noted = false;
    let end = loop {
        if stop() {
            break End::Stopped;
        }
        let n = match input.read(&mut chunk) {
            Ok(0) => break End::Disconnected("end of input".into()),
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                if !silence_noted && last_data.elapsed() >= SILENCE {
                    note(format!(
                        "{name}: no data for {} s (is the module powered, at {BAUD} baud 8N1, \
                         in output mode 1?)",
                        SILENCE.as_secs()
                    ));
                    silence_noted = true;
                }
                continue;
            }
            Err(e) => break End::Disconnected(e.to_string()),
        };
        last_data = Instant::now();
        silence_noted = false;
        decoder.feed(&chunk[..n]);
        while let Some(frame) = decoder.next_frame() {
            let rejected = decoder.stats().rejected_bytes;
            let missed = FrameToSample::frames_in_run(rejected - rejected_seen);
            rejected_seen = rejected;
            conv.skip(missed);
            lost += missed;
            let s = preparation.apply(conv.convert::<f64>(&frame));
            tally.record(filter.update(&s));
            lowpass.follow(filter);
            if filter.nav_from_body().is_none() {
                continue;
            }
            estimates += 1;
            if (estimates - 1) % every != 0 {
                continue;
            }
            line.clear();
            rows.push(&mut line, s.t, filter);
            out.write_all(line.as_bytes())?;
            out.flush()?;
            written += 1;
        }
        let st = *decoder.stats();
        if st.rejected_runs > runs_noted && last_note.is_none_or(|t| t.elapsed() >= NOTE_INTERVAL) {
            // The frames of a run not yet ended by a good frame are counted in.
            let pending = FrameToSample::frames_in_run(st.rejected_bytes - rejected_seen);
            note(format!(
                "{name}: resynchronised after {} frames: {}",
                st.frames,
                counts(&st, lost + pending)
            ));
            runs_noted = st.rejected_runs;
            last_note = Some(Instant::now());
        }
    };
    decoder.finish();
    if !rows.started() {
        out.write_all(EstimateRows::BARE_HEADER.as_bytes())?;
        out.flush()?;
    }
    Ok(Live {
        tally,
        lowpass,
        stats: *decoder.stats(),
        lost_frames: lost,
        rows: written,
        end,
    })
}

/// The decoder's counts in words.
fn counts(st: &DecoderStats, lost: u64) -> String {
    format!(
        "{} bytes discarded in {} runs ({} bad CRC, {} bad header), {} frames lost",
        st.rejected_bytes, st.rejected_runs, st.bad_crc, st.bad_header, lost
    )
}

/// `triaid run --serial PORT`: rows to `out` (a file, written as they come, or stdout);
/// `said`: the line naming the sensor the filter was set for, printed once the port is open.
#[cfg(feature = "serial")]
pub fn run_serial(
    port: &str,
    filter_name: &str,
    filter: &mut DynFilter,
    preparation: &mut Preparation,
    every: u64,
    out: Option<&Path>,
    said: Option<String>,
) -> Result<()> {
    let mut input = triaid_sensors::protocol::open_serial_port(port, READ_TIMEOUT)
        .map_err(|e| EvalError::Invalid(format!("{port}: cannot open the serial port: {e}")))?;
    let mut sink: Box<dyn Write> = match out {
        Some(path) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|source| EvalError::Io {
                path: path.to_path_buf(),
                source,
            })?,
        )),
        None => Box::new(std::io::stdout().lock()),
    };
    let out_name = out.map_or_else(|| PathBuf::from("<stdout>"), Path::to_path_buf);
    eprintln!(
        "{port}: reading AH100B frames at {BAUD} baud 8N1 ({RATE_HZ} Hz, output mode 1); \
         Ctrl-C stops"
    );
    if let Some(line) = said {
        eprintln!("{line}");
    }
    crate::interrupt::stop_gracefully();
    let live = stream(
        &mut input,
        port,
        Estimator {
            preparation,
            filter: &mut *filter,
            every,
        },
        &mut sink,
        &crate::interrupt::stop_requested,
        &mut |line| eprintln!("{line}"),
    )
    .map_err(|source| EvalError::Io {
        path: out_name,
        source,
    })?;
    drop(sink);
    report(port, filter_name, filter, &live)
}

/// Without the `serial` feature: an error that says how to get it.
#[cfg(not(feature = "serial"))]
pub fn run_serial(
    port: &str,
    _filter_name: &str,
    _filter: &mut DynFilter,
    _preparation: &mut Preparation,
    _every: u64,
    _out: Option<&Path>,
    _said: Option<String>,
) -> Result<()> {
    Err(EvalError::Invalid(format!(
        "{port}: this build cannot read serial ports (build triaid-cli with `--features serial`)"
    )))
}

/// Prints the end of a live stream (counts, how it ended, the filter's summary); a
/// disconnect is the error returned.
fn report(port: &str, filter_name: &str, filter: &DynFilter, live: &Live) -> Result<()> {
    let st = &live.stats;
    let seconds = (st.frames + live.lost_frames) as f64 / RATE_HZ;
    eprintln!(
        "{port}: AH100B: {} frames ({seconds:.2} s), {} rows written, {}",
        st.frames,
        live.rows,
        counts(st, live.lost_frames)
    );
    for line in end_of_run_lines(filter_name, &live.tally, filter, &live.lowpass) {
        eprintln!("{line}");
    }
    match &live.end {
        End::Stopped => {
            eprintln!("{port}: stopped (Ctrl-C) after {} frames", st.frames);
            Ok(())
        }
        End::Disconnected(why) => Err(EvalError::Invalid(format!(
            "{port}: disconnected after {} frames ({seconds:.2} s): {why}",
            st.frames
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use triaid_sensors::protocol::Ah100bFrame;

    fn still_frame(i: usize) -> Ah100bFrame {
        Ah100bFrame {
            flags: 0,
            euler_deg: [0.0, 0.0, 0.0],
            gyro_dps: [0.01 * (i % 3) as f32, 0.0, 0.0],
            accel_g: [0.0, 0.0, -1.0],
            mag: [20.0 + (i % 2) as f32, 0.0, 40.0],
        }
    }

    #[test]
    fn a_byte_stream_gives_one_row_per_estimate_and_counts_what_it_lost() {
        let mut bytes = Vec::new();
        for i in 0..300 {
            let mut b = still_frame(i).encode();
            if i % 50 == 7 {
                b[30] ^= 0x10; // 6 corrupted frames
            }
            bytes.extend_from_slice(&b);
            if i == 100 {
                bytes.extend_from_slice(&[1, 2, 3]); // stray bytes: a run, no frame
            }
        }
        bytes.extend_from_slice(&still_frame(0).encode()[..20]); // cut off
        let mut f = triaid_eval::filters::build_filter("madgwick").unwrap();
        let mut prep = Preparation::new(&crate::run::Prepare {
            reader: &Default::default(),
            inject: None,
            calibration: None,
        })
        .unwrap();
        let mut out = Vec::new();
        let mut notes = Vec::new();
        let live = stream(
            &mut bytes.as_slice(),
            "test",
            Estimator {
                preparation: &mut prep,
                filter: &mut f,
                every: 1,
            },
            &mut out,
            &|| false,
            &mut |l| notes.push(l),
        )
        .unwrap();
        assert_eq!(live.end, End::Disconnected("end of input".into()));
        assert_eq!(live.stats.frames, 294);
        assert_eq!(live.stats.bad_crc, 6);
        assert_eq!(live.lost_frames, 6);
        assert_eq!(live.stats.rejected_bytes, 6 * 57 + 3 + 20);
        assert_eq!(live.stats.rejected_runs, 8);
        // Every row's time is its frame's: the frames after a lost one keep theirs.
        let text = String::from_utf8(out).unwrap();
        let times: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(times.len() as u64, live.rows);
        assert_eq!(live.rows, 294, "madgwick estimates from the first sample");
        let want: Vec<f64> = (0..300)
            .filter(|i| i % 50 != 7)
            .map(|i| i as f64 / RATE_HZ)
            .collect();
        assert_eq!(times, want);
        // Read in a few milliseconds: one note (they are at most one a second).
        assert_eq!(notes.len(), 1, "{notes:?}");
        // Every 10th estimate.
        let mut f = triaid_eval::filters::build_filter("madgwick").unwrap();
        let mut out = Vec::new();
        let live = stream(
            &mut bytes.as_slice(),
            "test",
            Estimator {
                preparation: &mut prep,
                filter: &mut f,
                every: 10,
            },
            &mut out,
            &|| false,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(live.rows, 30);
        assert_eq!(String::from_utf8(out).unwrap().lines().count(), 31);
    }

    #[test]
    fn a_stop_request_ends_the_stream_without_an_error() {
        let mut f = triaid_eval::filters::build_filter("madgwick").unwrap();
        let mut prep = Preparation::new(&crate::run::Prepare {
            reader: &Default::default(),
            inject: None,
            calibration: None,
        })
        .unwrap();
        let mut out = Vec::new();
        let live = stream(
            &mut std::io::repeat(0),
            "test",
            Estimator {
                preparation: &mut prep,
                filter: &mut f,
                every: 1,
            },
            &mut out,
            &|| true,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(live.end, End::Stopped);
        assert_eq!(String::from_utf8(out).unwrap(), EstimateRows::BARE_HEADER);
    }
}
