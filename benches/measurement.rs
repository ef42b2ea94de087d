//! Cost of the measurement steps: TRIAD with its covariance, and one TRIAID step with its
//! covariance, in f32 and f64.
//!
//! Inputs cycle through a table of precomputed samples along a rotating trajectory, so the
//! compiler cannot fold them and the branch pattern is realistic.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{UnitQuaternion, Vector3};
use std::hint::black_box;
use triaid::measurement::{
    so3, ImuSample, IncrementSource, Real, References, Triad, TriadConfig, Triaid, TriaidConfig,
};

const N: usize = 1024;

fn samples<T: Real>() -> Vec<ImuSample<T>> {
    let refs = References::<f64>::from_inclination_declination(1.08, -0.17);
    let mut q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    (0..N)
        .map(|k| {
            let d = Vector3::new(0.01, -0.02, 0.015) * (1.0 + (k as f64 * 0.1).sin());
            q *= so3::exp(&d);
            let a = q.inverse() * refs.up.into_inner() * 9.81;
            let m = q.inverse() * refs.field.into_inner() * 48.0;
            ImuSample::new(
                k as f64 * 0.01,
                (d / 0.01).map(T::lit),
                a.map(T::lit),
                Some(m.map(T::lit)),
            )
        })
        .collect()
}

fn bench_type<T: Real>(c: &mut Criterion, name: &str) {
    let data = samples::<T>();
    let refs = References::from_inclination_declination(T::lit(1.08), T::lit(-0.17));
    let triad = Triad::new(TriadConfig::default(), refs).unwrap();
    let mut group = c.benchmark_group("measurement");
    group.bench_function(BenchmarkId::new("triad_with_covariance", name), |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % N;
            let s = &data[k];
            black_box(triad.solve(black_box(&s.accel), black_box(s.mag.as_ref().unwrap()), s.t))
        })
    });
    group.bench_function(BenchmarkId::new("triaid_step_with_covariance", name), |b| {
        let mut src = Triaid::<T>::new(TriaidConfig {
            max_dt: None,
            ..TriaidConfig::default()
        })
        .unwrap();
        let mut k = 0;
        let mut t = 0.0;
        b.iter(|| {
            k = (k + 1) % N;
            t += 0.01;
            let s = ImuSample { t, ..data[k] };
            black_box(src.push(black_box(&s)).unwrap())
        })
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_type::<f64>(c, "f64");
    bench_type::<f32>(c, "f32");
}

criterion_group!(measurement, benches);
criterion_main!(measurement);
