//! AH100B protocol: property tests on random and corrupted streams, and the simulated module's
//! stream against its records.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use triaid_sensors::protocol::{Ah100bFrame, FrameDecoder, FrameToSample, FRAME_LEN};
use triaid_sensors::recording::{
    read_recording_from, MagFreshness, ReaderOptions, RecordingReader,
};
use triaid_sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
use triaid_sensors::{Ah100b, Environment, Record, Simulation};

fn frame_strategy() -> impl Strategy<Value = Ah100bFrame> {
    (any::<u8>(), prop::array::uniform12(any::<u32>())).prop_map(|(flags, v)| {
        let f = |i: usize| f32::from_bits(v[i]);
        Ah100bFrame {
            flags,
            euler_deg: [f(0), f(1), f(2)],
            gyro_dps: [f(3), f(4), f(5)],
            accel_g: [f(6), f(7), f(8)],
            mag: [f(9), f(10), f(11)],
        }
    })
}

/// What happens to one frame of the stream.
#[derive(Debug, Clone)]
enum Damage {
    None,
    /// XOR a non-zero value into one byte.
    Flip(usize, u8),
    /// Remove `n` bytes starting at `at`.
    Cut(usize, usize),
    /// Insert garbage before the frame.
    Garbage(Vec<u8>),
}

fn damage_strategy() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => Just(Damage::None),
        1 => (0..FRAME_LEN, 1u8..=255).prop_map(|(i, x)| Damage::Flip(i, x)),
        1 => (0..FRAME_LEN, 1usize..20).prop_map(|(i, n)| Damage::Cut(i, n)),
        1 => prop::collection::vec(any::<u8>(), 1..80).prop_map(Damage::Garbage),
    ]
}

fn config() -> Config {
    // A fixed seed: the one way a corrupted frame could cost a good one is a CRC-16 collision
    // (probability 2^-16 per damaged frame), which must not make CI flaky.
    Config {
        cases: 256,
        rng_seed: RngSeed::Fixed(0x54_4d),
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_bytes_never_panic_and_account_for_every_byte(
        bytes in prop::collection::vec(any::<u8>(), 0..2000),
        chunk in 1usize..100,
    ) {
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        for c in bytes.chunks(chunk) {
            d.feed_into(c, &mut out);
        }
        let s = *d.stats();
        prop_assert_eq!(s.bytes, bytes.len() as u64);
        prop_assert_eq!(s.bytes, 57 * s.frames + s.rejected_bytes + d.buffered() as u64);
        prop_assert!(d.buffered() < FRAME_LEN);
    }

    #[test]
    fn corrupted_frames_lose_only_themselves(
        items in prop::collection::vec((frame_strategy(), damage_strategy()), 1..30),
        chunk in 1usize..200,
    ) {
        let mut stream = Vec::new();
        let mut intact = Vec::new();
        let mut damaged = 0u64;
        for (f, dmg) in &items {
            let mut b = f.encode().to_vec();
            match dmg {
                Damage::None => intact.push(*f),
                Damage::Flip(i, x) => { b[*i] ^= x; damaged += 1; }
                Damage::Cut(i, n) => { let e = (*i + *n).min(b.len()); b.drain(*i..e); damaged += 1; }
                Damage::Garbage(g) => { stream.extend_from_slice(g); intact.push(*f); }
            }
            stream.extend_from_slice(&b);
        }
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        for c in stream.chunks(chunk) {
            d.feed_into(c, &mut out);
        }
        d.finish();
        prop_assert_eq!(d.buffered(), 0);
        // Every intact frame comes out, in order, bit-exact; nothing else does (garbage could
        // in principle hold a valid frame, with probability about 2^-64 here).
        prop_assert_eq!(out.len(), intact.len());
        for (a, b) in out.iter().zip(&intact) {
            prop_assert!(a.bits_eq(b));
        }
        let s = *d.stats();
        prop_assert_eq!(s.frames, intact.len() as u64);
        // Each damaged frame is rejected; flips and cuts show as a CRC or header failure
        // unless they hit a sync byte (then the frame is never a candidate).
        prop_assert!(s.bad_crc + s.bad_header <= s.rejected_bytes);
        prop_assert!(damaged == 0 || s.rejected_runs >= 1);
        prop_assert_eq!(s.bytes, 57 * s.frames + s.rejected_bytes + d.buffered() as u64);
    }

    #[test]
    fn encode_decode_is_exact(f in frame_strategy()) {
        let b = f.encode();
        let mut d = FrameDecoder::new();
        d.feed(&b);
        let g = d.next_frame().unwrap();
        prop_assert!(g.bits_eq(&f));
        prop_assert_eq!(g.encode(), b);
    }
}

fn sim() -> Simulation<SmoothRandom, f64> {
    let tr = SmoothRandom::new(&SmoothRandomConfig {
        duration: 20.0,
        accel_std: 0.5,
        ..Default::default()
    });
    Simulation::new(tr, Environment::changchun(), Ah100b::default(), 99).unwrap()
}

#[test]
fn simulated_stream_decodes_to_the_simulated_frames_and_samples() {
    let mut s = sim();
    let mut bytes = Vec::new();
    let mut frames = Vec::new();
    let mut records = Vec::new();
    while let Some((r, f)) = s.step() {
        bytes.extend_from_slice(&f.encode());
        frames.push(f);
        records.push(r);
    }
    assert_eq!(bytes.len(), 57 * records.len());
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    for c in bytes.chunks(1000) {
        d.feed_into(c, &mut out);
    }
    assert_eq!(out.len(), frames.len());
    let mut conv = FrameToSample::new(100.0);
    let units = Ah100b::default().mag_units_per_ut;
    for ((a, b), r) in out.iter().zip(&frames).zip(&records) {
        assert!(a.bits_eq(b));
        let smp = conv.convert::<f64>(a);
        assert!((smp.t - r.sample.t).abs() < 1e-12);
        // f32 on the wire: relative rounding 6e-8.
        let g = r.sample.gyro.unwrap();
        assert!((smp.gyro.unwrap() - g).norm() <= 1e-6 * (1.0 + g.norm()));
        assert!((smp.accel - r.sample.accel).norm() <= 1e-6 * (1.0 + r.sample.accel.norm()));
        if let (Some(m), Some(rm)) = (smp.mag, r.sample.mag) {
            assert!((m / units - rm).norm() < 1e-5 * rm.norm());
        }
        // Attitude from the frame's Euler angles equals the truth (f32 degrees: ~1e-5 deg).
        let q = a.nav_from_body(&Ah100b::default().body_from_module);
        assert!(
            q.angle_to(&r.truth.unwrap()) < 1e-6,
            "{}",
            q.angle_to(&r.truth.unwrap())
        );
    }
}

#[test]
fn simulation_writes_a_readable_recording() {
    let mut s = sim();
    let expect: Vec<Record<f64>> = sim().collect();
    let bytes = s.write_recording(Vec::new()).unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(text.starts_with("t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving\n"));
    let every: Vec<Record<f64>> = RecordingReader::<_, f64>::with_options(
        &bytes[..],
        None,
        ReaderOptions {
            mag_freshness: MagFreshness::EveryRow,
            ..Default::default()
        },
    )
    .collect::<Result<_, _>>()
    .unwrap();
    assert_eq!(every.len(), expect.len());
    let mut held = None;
    for (a, b) in every.iter().zip(&expect) {
        assert_eq!(a.sample.t, b.sample.t);
        assert_eq!(a.sample.gyro, b.sample.gyro);
        assert_eq!(a.sample.accel, b.sample.accel);
        if b.sample.mag.is_some() {
            held = b.sample.mag;
        }
        assert_eq!(a.sample.mag, held);
        assert!(a.truth.unwrap().angle_to(&b.truth.unwrap()) < 1e-12);
    }
    // With the default rule, the rows taken as fresh are a subset of the truly fresh ones (a
    // fresh value equal to the last one after quantisation is missed).
    let dflt: Vec<Record<f64>> = read_recording_from(&bytes[..], None).unwrap();
    let mut missed = 0;
    for (a, b) in dflt.iter().zip(&expect) {
        assert!(a.sample.mag.is_none() || b.sample.mag.is_some());
        missed += usize::from(a.sample.mag.is_none() && b.sample.mag.is_some());
    }
    let fresh = expect.iter().filter(|r| r.sample.mag.is_some()).count();
    eprintln!("fresh {fresh}, missed by the reader {missed}");
    assert!(missed * 20 < fresh);
}

#[test]
fn captured_byte_file_reads_back() {
    let mut s = sim().take_samples(300);
    let mut bytes = vec![0xAA, 0x54, 0x4D, 0x00];
    bytes = s.write_stream(bytes).unwrap();
    bytes.extend_from_slice(&[0x54, 0x4D, 0x0F]); // a cut-off frame at the end
    let path = std::env::temp_dir().join(format!("triaid-capture-{}.bin", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let mut reader = triaid_sensors::protocol::open_capture(&path).unwrap();
    let frames: Vec<_> = reader.by_ref().collect::<Result<_, _>>().unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(frames.len(), 300);
    let st = *reader.stats();
    assert_eq!(st.rejected_runs, 2);
    assert_eq!(st.rejected_bytes, 7);
}
