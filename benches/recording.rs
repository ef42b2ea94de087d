//! Cost of reading a recording, per row: the vendored BROAD trial 05 (59 212 rows, 15 columns)
//! read whole from its gzip file, the same text already decompressed in memory (parsing
//! alone), and, where `../shared/data/broad` exists, its 15 trials one after the other.

use std::io::Read;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use triaid::sensors::recording::{read_recording, read_recording_from, Record};

const TRIAL: &str = "tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz";

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(TRIAL);
    let mut text = Vec::new();
    flate2::read::MultiGzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_end(&mut text)
        .unwrap();
    let rows = read_recording::<f64>(&path).unwrap().len() as u64;

    let mut group = c.benchmark_group("recording");
    group.sample_size(20);
    group.throughput(Throughput::Elements(rows));
    group.bench_function("gzip_file", |b| {
        b.iter(|| {
            let r: Vec<Record<f64>> = read_recording(black_box(&path)).unwrap();
            black_box(r.len())
        })
    });
    group.bench_function("text_in_memory", |b| {
        b.iter(|| {
            let r: Vec<Record<f64>> = read_recording_from(black_box(&text[..]), None).unwrap();
            black_box(r.len())
        })
    });
    let broad = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/broad");
    let mut trials: Vec<_> = std::fs::read_dir(&broad)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.to_string_lossy().ends_with(".csv.gz"))
                .collect()
        })
        .unwrap_or_default();
    trials.sort();
    if !trials.is_empty() {
        let rows: u64 = trials
            .iter()
            .map(|p| read_recording::<f64>(p).unwrap().len() as u64)
            .sum();
        group.throughput(Throughput::Elements(rows));
        group.sample_size(10);
        group.bench_function("broad_15_files", |b| {
            b.iter(|| {
                let n: usize = trials
                    .iter()
                    .map(|p| read_recording::<f64>(black_box(p)).unwrap().len())
                    .sum();
                black_box(n)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
