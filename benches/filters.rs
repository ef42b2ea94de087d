//! Cost of one update of every filter variant (and of `eskf` and `eskf-gyro-vector` with the
//! optional gyro scale-factor states, `+gyro-scale`), f32 and f64, measured in the same run as the
//! Rust peers: the `ahrs` crate's Madgwick and Mahony, and `vqf-rs` (VQF 9D, and 6D next to
//! `eskf-6d`). Filters without a magnetometer get the samples without it, as `eval` feeds
//! them.
//!
//! Input: 60 s of the simulated AH100B (100 Hz, magnetometer fresh at 75 Hz) on the built-in
//! flight. Each filter is first run over its first 2 s (untimed), then each iteration is one
//! sample of the rest, in order; a measurement longer than the recording replays it from that
//! warmed filter again (restored untimed), so that every timed update continues the motion
//! the filter has seen (replaying it with shifted timestamps instead would turn the attitude
//! back by the flight's whole change at each wrap, a jump the ESKF's gates and recovery meet
//! thousands of times per measurement).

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

/// Samples the filters are run over before timing starts (2 s at 100 Hz).
const WARM_UP: usize = 200;

/// Runs `step` over `iters` samples of `data` in order, each pass over `data` from a filter
/// `start` gives (untimed), and returns the time of the steps.
fn timed<F, T: Real>(
    data: &[ImuSample<T>],
    iters: u64,
    start: impl Fn() -> F,
    mut step: impl FnMut(&mut F, &ImuSample<T>),
) -> Duration {
    let mut left = iters as usize;
    let mut time = Duration::ZERO;
    while left > 0 {
        let mut f = start();
        let len = left.min(data.len());
        let t0 = Instant::now();
        for s in &data[..len] {
            step(&mut f, black_box(s));
        }
        time += t0.elapsed();
        left -= len;
    }
    time
}

/// A filter warmed over the first [`WARM_UP`] samples of `data` by `step`.
fn warmed<F, T: Real>(
    data: &[ImuSample<T>],
    mut f: F,
    mut step: impl FnMut(&mut F, &ImuSample<T>),
) -> F {
    for s in &data[..WARM_UP] {
        step(&mut f, s);
    }
    f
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
    for (name, warm) in filters {
        let with_mag = warm.uses_magnetometer();
        let fed = |s: &ImuSample<T>| ImuSample {
            mag: s.mag.filter(|_| with_mag),
            ..*s
        };
        let fed: Vec<_> = data.iter().map(fed).collect();
        let warm = warmed(&fed, warm, |f, s| {
            let _ = f.update(s);
        });
        let rest = &fed[WARM_UP..];
        group.bench_function(BenchmarkId::new(name, ty), |b| {
            b.iter_custom(|iters| {
                timed(
                    rest,
                    iters,
                    || warm,
                    |f, s| {
                        let _ = black_box(f.update(s));
                    },
                )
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
/// with the part switched off run [`interleaved`] over the same samples, and the bench
/// reports the time of the first less that of the second (ns per sample): the part costs
/// less than the machine's changes of speed between two runs timed apart. `gyro-monitor`
/// (`gyro_fault` off): detecting and preparing to bridge a fault; `carried-field`
/// (`carried_field` off): following a field that rides with the sensor; `gyro-drift`
/// (`gyro_fault.drift` off): the gyro drift test (inside `gyro-monitor`'s figure too). (A
/// difference that comes out zero or negative in one measurement, where the part's cost is
/// below the timer's noise over that measurement's few chunks, counts as 1 ns there; the
/// slope criterion fits is led by the long measurements.)
fn eskf_part_cost<T: Real>(
    c: &mut Criterion,
    ty: &str,
    name: &str,
    off: fn(&mut triaid::filter::EskfConfig<T>),
) {
    let data = data::<T>();
    let full = triaid::filter::presets::eskf::<T>();
    let mut without = full;
    off(&mut without);
    // Built as `ours` builds `eskf` (the same dispatch), so the two differ by the part only.
    let warm = |config| {
        let f = VariantConfig::Eskf(config)
            .build()
            .expect("the eskf preset");
        warmed(&data, f, |f, s| {
            let _ = f.update(s);
        })
    };
    let (warm_full, warm_without) = (warm(full), warm(without));
    let rest = &data[WARM_UP..];
    let step = |f: &mut triaid::filter::AnyFilter<T>, s: &ImuSample<T>| {
        let _ = black_box(f.update(s));
    };
    let mut group = c.benchmark_group("eskf_part_cost");
    group.bench_function(BenchmarkId::new(name, ty), |b| {
        b.iter_custom(|iters| {
            interleaved(rest, iters, (|| warm_full, step), (|| warm_without, step))
        })
    });
    group.finish();
}

/// Samples per chunk of [`interleaved`]: long against the two clock readings around it (tens
/// of ns), short against the machine's changes of speed.
const CHUNK: usize = 64;

/// Runs two filters (each its start, untimed, and its step) over `iters` samples of `data`
/// interleaved, [`CHUNK`] samples each in turn, both restarted at the end of `data`; returns
/// the first one's time less the second's (at least 1 ns: criterion refuses a measurement of
/// no time). Timed apart, two runs of the same build differ by up to 10 % with the machine's
/// speed; interleaved, both see the same machine.
fn interleaved<T: Real, A, B>(
    data: &[ImuSample<T>],
    iters: u64,
    (start_a, mut step_a): (impl Fn() -> A, impl FnMut(&mut A, &ImuSample<T>)),
    (start_b, mut step_b): (impl Fn() -> B, impl FnMut(&mut B, &ImuSample<T>)),
) -> Duration {
    let n = data.len();
    let (mut a, mut b) = (start_a(), start_b());
    let (mut ta, mut tb) = (Duration::ZERO, Duration::ZERO);
    let mut i = 0usize;
    while i < iters as usize {
        let k0 = i % n;
        if k0 == 0 && i > 0 {
            (a, b) = (start_a(), start_b());
        }
        let chunk = &data[k0..k0 + CHUNK.min(iters as usize - i).min(n - k0)];
        let t0 = Instant::now();
        for s in chunk {
            step_a(&mut a, black_box(s));
        }
        ta += t0.elapsed();
        let t0 = Instant::now();
        for s in chunk {
            step_b(&mut b, black_box(s));
        }
        tb += t0.elapsed();
        i += chunk.len();
    }
    ta.saturating_sub(tb).max(Duration::from_nanos(1))
}

/// How much more `eskf` and `eskf-6d` cost per sample than VQF 9D and 6D (`vqf-rs`), run
/// interleaved with it as [`eskf_part_cost`] runs a part (the figure issues #10 and #12 set
/// goals on; 1 ns where the ESKF is the cheaper).
fn eskf_over_vqf(c: &mut Criterion) {
    let data = data::<f64>();
    let mut group = c.benchmark_group("eskf_over_vqf");
    for (variant, with_mag) in [(Variant::Eskf, true), (Variant::Eskf6d, false)] {
        let fed: Vec<_> = data
            .iter()
            .map(|s| ImuSample {
                mag: s.mag.filter(|_| with_mag),
                ..*s
            })
            .collect();
        let ours = warmed(&fed, variant.build::<f64>().expect("default"), |f, s| {
            let _ = f.update(s);
        });
        let vqf = || {
            warmed(&fed, vqf_rs::VQF::new(0.01, None, None, None), |f, s| {
                vqf_step(f, s, with_mag)
            })
        };
        let rest = &fed[WARM_UP..];
        group.bench_function(BenchmarkId::new(variant.name(), "f64"), |b| {
            b.iter_custom(|iters| {
                interleaved(
                    rest,
                    iters,
                    (
                        || ours,
                        |f: &mut triaid::filter::AnyFilter<f64>, s: &ImuSample<f64>| {
                            let _ = black_box(f.update(s));
                        },
                    ),
                    (vqf, |f: &mut vqf_rs::VQF, s: &ImuSample<f64>| {
                        vqf_step(f, s, with_mag);
                        black_box(if with_mag { f.quat_9d() } else { f.quat_6d() });
                    }),
                )
            })
        });
    }
    group.finish();
}

/// One step of an `ahrs` filter, which takes a magnetometer value at every sample: the last
/// fresh one, kept beside it.
fn ahrs_step<T: Real, F: Ahrs<T>>((f, mag): &mut (F, Vector3<T>), s: &ImuSample<T>) {
    *mag = s.mag.unwrap_or(*mag);
    let g = s.gyro.unwrap_or_else(Vector3::zeros);
    let _ = black_box(f.update(&g, &s.accel, mag));
}

fn peers_ahrs<T: Real>(c: &mut Criterion, ty: &str) {
    let data = data::<T>();
    let dt = T::lit(0.01);
    let mag0 = data[0].mag.unwrap_or_else(Vector3::x);
    let rest = &data[WARM_UP..];
    let mut group = c.benchmark_group("filter_update");
    // (The peers are not `Copy`: each pass builds and warms one, untimed.)
    group.bench_function(BenchmarkId::new("peer-ahrs-madgwick", ty), |b| {
        let start = || {
            warmed(
                &data,
                (ahrs::Madgwick::new(dt, T::lit(0.041)), mag0),
                ahrs_step,
            )
        };
        b.iter_custom(|iters| timed(rest, iters, start, ahrs_step))
    });
    group.bench_function(BenchmarkId::new("peer-ahrs-mahony", ty), |b| {
        let start = || {
            warmed(
                &data,
                (ahrs::Mahony::new(dt, T::lit(0.5), T::zero()), mag0),
                ahrs_step,
            )
        };
        b.iter_custom(|iters| timed(rest, iters, start, ahrs_step))
    });
    group.finish();
}

/// One VQF update with the sample's gyro, accelerometer and, `with_mag`, its fresh
/// magnetometer value.
fn vqf_step(f: &mut vqf_rs::VQF, s: &ImuSample<f64>, with_mag: bool) {
    let v = |x: &Vector3<f64>| [x.x, x.y, x.z];
    let g = s.gyro.unwrap_or_else(Vector3::zeros);
    f.update(
        v(&g),
        v(&s.accel),
        s.mag.as_ref().filter(|_| with_mag).map(v),
    );
}

fn peer_vqf(c: &mut Criterion) {
    // vqf-rs computes in one type per build (f64 unless its `f32` feature is on).
    let data = data::<f64>();
    let rest = &data[WARM_UP..];
    let mut group = c.benchmark_group("filter_update");
    for (name, with_mag) in [("peer-vqf-rs", true), ("peer-vqf-rs-6d", false)] {
        let start = || {
            warmed(&data, vqf_rs::VQF::new(0.01, None, None, None), |f, s| {
                vqf_step(f, s, with_mag)
            })
        };
        group.bench_function(BenchmarkId::new(name, "f64"), |b| {
            b.iter_custom(|iters| {
                timed(rest, iters, start, |f, s| {
                    vqf_step(f, s, with_mag);
                    black_box(if with_mag { f.quat_9d() } else { f.quat_6d() });
                })
            })
        });
    }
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
    eskf_over_vqf(c);
}

criterion_group!(filters, benches);
criterion_main!(filters);
