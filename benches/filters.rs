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

/// `eskf` without one of its parts, next to `eskf`: what the part costs when nothing calls
/// for it. `eskf-without-gyro-monitor` (`gyro_fault` off): detecting and preparing to
/// bridge a fault; `eskf-without-carried-field` (`carried_field` off): following a field that
/// rides with the sensor.
fn eskf_without<T: Real>(
    c: &mut Criterion,
    ty: &str,
    name: &str,
    off: fn(&mut triaid::filter::EskfConfig<T>),
) {
    let data = data::<T>();
    let mut config = triaid::filter::presets::eskf::<T>();
    off(&mut config);
    // Built as `ours` builds `eskf` (the same dispatch), so the two differ by the part only.
    let mut warm = VariantConfig::Eskf(config)
        .build()
        .expect("the eskf preset");
    for s in data.iter().take(200) {
        let _ = warm.update(s);
    }
    let offset = data[199].t + 0.01;
    let rest: Vec<_> = data
        .iter()
        .map(|s| ImuSample {
            t: s.t + offset,
            ..*s
        })
        .collect();
    let mut group = c.benchmark_group("filter_update");
    group.bench_function(BenchmarkId::new(name, ty), |b| {
        b.iter_custom(|iters| {
            let mut f = warm;
            cycle(&rest, iters, |s| {
                let _ = black_box(f.update(s));
            })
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
    let monitor = "eskf-without-gyro-monitor";
    eskf_without::<f64>(c, "f64", monitor, |c| c.gyro_fault = None);
    eskf_without::<f32>(c, "f32", monitor, |c| c.gyro_fault = None);
    let carried = "eskf-without-carried-field";
    eskf_without::<f64>(c, "f64", carried, |c| c.carried_field = None);
    eskf_without::<f32>(c, "f32", carried, |c| c.carried_field = None);
}

criterion_group!(filters, benches);
criterion_main!(filters);
