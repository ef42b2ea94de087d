//! Cost of one update of every filter variant (and of `eskf` and `eskf-gyro-vector` with the
//! optional gyro scale-factor states, `+gyro-scale`), f32 and f64, measured in the same run as the
//! Rust peers: the `ahrs` crate's Madgwick and Mahony, and `vqf-rs` (VQF 9D, and 6D next to
//! `eskf-6d`). Filters without a magnetometer get the samples without it, as `eval` feeds
//! them.
//!
//! Input: 60 s of the simulated AH100B (100 Hz, magnetometer fresh at 75 Hz) on the built-in
//! flight, replayed cyclically with timestamps shifted so time keeps increasing. Each
//! iteration is one sample; the filter is initialised before timing starts.

use std::hint::black_box;
use std::time::{Duration, Instant};

use ahrs::Ahrs;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::Vector3;
use triaid::filter::{AttitudeFilter, GyroScaleConfig, Variant, VariantConfig};
use triaid::measurement::{ImuSample, Real};
use triaid::sensors::{Ah100b, Environment, Flight, Simulation};

const SECONDS: f64 = 60.0;

fn data<T: Real>() -> Vec<ImuSample<T>> {
    Simulation::<_, T>::new(
        Flight::default(),
        Environment::changchun(),
        Ah100b::default(),
        7,
    )
    .expect("default simulation")
    .take_samples((SECONDS * 100.0) as u64)
    .map(|r| r.sample)
    .collect()
}

/// Runs `step` over `iters` samples, cycling through `data` with shifted timestamps.
fn cycle<T: Real>(
    data: &[ImuSample<T>],
    iters: u64,
    mut step: impl FnMut(&ImuSample<T>),
) -> Duration {
    let n = data.len();
    let span = data[n - 1].t - data[0].t + 0.01;
    let start = Instant::now();
    for i in 0..iters as usize {
        let mut s = data[i % n];
        s.t += (i / n) as f64 * span;
        step(black_box(&s));
    }
    start.elapsed()
}

fn ours<T: Real>(c: &mut Criterion, ty: &str) {
    let data = data::<T>();
    let mut group = c.benchmark_group("filter_update");
    // Every variant, then the ESKF variants' optional gyro scale-factor states switched on
    // (`+gyro-scale`), to compare with the same variant without them.
    let scaled = [Variant::Eskf, Variant::EskfGyroVector].map(|v| {
        let mut c = v.eskf_config::<T>().expect("an ESKF variant");
        c.gyro_scale = Some(GyroScaleConfig::default());
        (
            format!("{}+gyro-scale", v.name()),
            VariantConfig::Eskf(c).build().expect("valid config"),
        )
    });
    let filters = Variant::ALL
        .into_iter()
        .map(|v| {
            (
                v.name().to_string(),
                v.build::<T>().expect("default config"),
            )
        })
        .chain(scaled);
    for (name, mut warm) in filters {
        let with_mag = warm.uses_magnetometer();
        let fed = |s: &ImuSample<T>| ImuSample {
            mag: s.mag.filter(|_| with_mag),
            ..*s
        };
        for s in data.iter().take(200) {
            let _ = warm.update(&fed(s));
        }
        let offset = data[199].t + 0.01;
        let rest: Vec<_> = data
            .iter()
            .map(|s| ImuSample {
                t: s.t + offset,
                ..fed(s)
            })
            .collect();
        group.bench_function(BenchmarkId::new(name, ty), |b| {
            b.iter_custom(|iters| {
                let mut f = warm;
                cycle(&rest, iters, |s| {
                    let _ = black_box(f.update(s));
                })
            })
        });
    }
    group.finish();
}

/// The `eskf` configuration without the gyro drift test (the rest of the monitor kept).
fn no_drift_test<T: Real>(c: &mut triaid::filter::EskfConfig<T>) {
    if let Some(g) = c.gyro_fault.as_mut() {
        g.drift = None;
    }
}

/// What one part of `eskf` costs per sample when nothing calls for it: `eskf` and `eskf`
/// with the part switched off run interleaved over the same samples, chunk by chunk, and the
/// bench reports the time of the first less that of the second (ns per sample). Timed apart,
/// two runs of about 850 ns differ by up to 5 % with the machine's speed, more than such a
/// part costs; interleaved, both see the same machine. `gyro-monitor` (`gyro_fault` off):
/// detecting and preparing to bridge a fault; `carried-field` (`carried_field` off):
/// following a field that rides with the sensor; `gyro-drift` (`gyro_fault.drift` off): the
/// gyro drift test (inside `gyro-monitor`'s figure too). (A difference that comes out zero or
/// negative in one measurement, where the part's cost is below the timer's noise over that
/// measurement's few chunks, counts as 1 ns there: criterion refuses a measurement of no time,
/// and the slope it fits is led by the long measurements.)
fn eskf_part_cost<T: Real>(
    c: &mut Criterion,
    ty: &str,
    name: &str,
    off: fn(&mut triaid::filter::EskfConfig<T>),
) {
    /// Samples per chunk: long against the two clock readings around it (tens of ns),
    /// short against the machine's changes of speed.
    const CHUNK: usize = 64;
    let data = data::<T>();
    let full = triaid::filter::presets::eskf::<T>();
    let mut without = full;
    off(&mut without);
    // Built as `ours` builds `eskf` (the same dispatch), so the two differ by the part only.
    let warm = |config| {
        let mut f = VariantConfig::Eskf(config)
            .build()
            .expect("the eskf preset");
        for s in data.iter().take(200) {
            let _ = f.update(s);
        }
        f
    };
    let (warm_full, warm_without) = (warm(full), warm(without));
    let offset = data[199].t + 0.01;
    let rest: Vec<_> = data
        .iter()
        .map(|s| ImuSample {
            t: s.t + offset,
            ..*s
        })
        .collect();
    let n = rest.len();
    let span = rest[n - 1].t - rest[0].t + 0.01;
    let mut group = c.benchmark_group("eskf_part_cost");
    group.bench_function(BenchmarkId::new(name, ty), |b| {
        b.iter_custom(|iters| {
            let (mut a, mut z) = (warm_full, warm_without);
            let (mut ta, mut tz) = (Duration::ZERO, Duration::ZERO);
            let mut i = 0usize;
            while i < iters as usize {
                let len = CHUNK.min(iters as usize - i);
                for (f, t) in [(&mut a, &mut ta), (&mut z, &mut tz)] {
                    let start = Instant::now();
                    for k in i..i + len {
                        let mut s = rest[k % n];
                        s.t += (k / n) as f64 * span;
                        let _ = black_box(f.update(black_box(&s)));
                    }
                    *t += start.elapsed();
                }
                i += len;
            }
            ta.saturating_sub(tz).max(Duration::from_nanos(1))
        })
    });
    group.finish();
}

fn peers_ahrs<T: Real>(c: &mut Criterion, ty: &str) {
    let data = data::<T>();
    let dt = T::lit(0.01);
    let mut group = c.benchmark_group("filter_update");
    group.bench_function(BenchmarkId::new("peer-ahrs-madgwick", ty), |b| {
        b.iter_custom(|iters| {
            let mut f = ahrs::Madgwick::new(dt, T::lit(0.041));
            let mut mag = data[0].mag.unwrap_or_else(Vector3::x);
            cycle(&data, iters, |s| {
                mag = s.mag.unwrap_or(mag);
                let g = s.gyro.unwrap_or_else(Vector3::zeros);
                let _ = black_box(f.update(&g, &s.accel, &mag));
            })
        })
    });
    group.bench_function(BenchmarkId::new("peer-ahrs-mahony", ty), |b| {
        b.iter_custom(|iters| {
            let mut f = ahrs::Mahony::new(dt, T::lit(0.5), T::zero());
            let mut mag = data[0].mag.unwrap_or_else(Vector3::x);
            cycle(&data, iters, |s| {
                mag = s.mag.unwrap_or(mag);
                let g = s.gyro.unwrap_or_else(Vector3::zeros);
                let _ = black_box(f.update(&g, &s.accel, &mag));
            })
        })
    });
    group.finish();
}

fn peer_vqf(c: &mut Criterion) {
    // vqf-rs computes in one type per build (f64 unless its `f32` feature is on).
    let data = data::<f64>();
    let mut group = c.benchmark_group("filter_update");
    group.bench_function(BenchmarkId::new("peer-vqf-rs", "f64"), |b| {
        b.iter_custom(|iters| {
            let mut f = vqf_rs::VQF::new(0.01, None, None, None);
            cycle(&data, iters, |s| {
                let v = |x: &Vector3<f64>| [x.x, x.y, x.z];
                let g = s.gyro.unwrap_or_else(Vector3::zeros);
                f.update(v(&g), v(&s.accel), s.mag.as_ref().map(v));
                black_box(f.quat_9d());
            })
        })
    });
    group.bench_function(BenchmarkId::new("peer-vqf-rs-6d", "f64"), |b| {
        b.iter_custom(|iters| {
            let mut f = vqf_rs::VQF::new(0.01, None, None, None);
            cycle(&data, iters, |s| {
                let v = |x: &Vector3<f64>| [x.x, x.y, x.z];
                let g = s.gyro.unwrap_or_else(Vector3::zeros);
                f.update(v(&g), v(&s.accel), None);
                black_box(f.quat_6d());
            })
        })
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    peer_vqf(c);
    peers_ahrs::<f64>(c, "f64");
    peers_ahrs::<f32>(c, "f32");
    ours::<f64>(c, "f64");
    ours::<f32>(c, "f32");
    eskf_part_cost::<f64>(c, "f64", "gyro-monitor", |c| c.gyro_fault = None);
    eskf_part_cost::<f32>(c, "f32", "gyro-monitor", |c| c.gyro_fault = None);
    eskf_part_cost::<f64>(c, "f64", "carried-field", |c| c.carried_field = None);
    eskf_part_cost::<f32>(c, "f32", "carried-field", |c| c.carried_field = None);
    eskf_part_cost::<f64>(c, "f64", "gyro-drift", no_drift_test);
    eskf_part_cost::<f32>(c, "f32", "gyro-drift", no_drift_test);
}

criterion_group!(filters, benches);
criterion_main!(filters);
