//! criterion benches of the Allan deviation: one group per workload, with
//! `Throughput::Bytes` of f64 phase and one `BenchmarkId` per path.
//!
//! - `allan-octave`: one channel of `SPINOFF_BENCH_SAMPLES` (default 1 Mi)
//!   at octave τ: the sums alone (`sums`) and the whole curve with noise
//!   identification and intervals (`curve`), for oadev and mdev.
//! - `allan-all`: 10⁵ samples, every τ: the FFT path (`fft`) and the curve.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

use spinoff::allan::{self, Kind, Taus};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A random walk phase (white rate noise), deterministic.
fn phase(n: usize) -> Vec<f64> {
    let mut s = 0x1234_5678_9ABC_DEF0u64;
    let mut x = 0.0;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            x += (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            x
        })
        .collect()
}

fn workloads(c: &mut Criterion) {
    let n = env("SPINOFF_BENCH_SAMPLES", 1 << 20);
    let x = phase(n);
    let mut g = c.benchmark_group("allan-octave");
    g.throughput(Throughput::Bytes(8 * n as u64));
    g.sample_size(10);
    for kind in [Kind::Oadev, Kind::Mdev] {
        let ms = allan::factors(Taus::Octave, n, kind);
        g.bench_function(BenchmarkId::new("sums", kind.name()), |b| {
            b.iter(|| {
                ms.iter()
                    .map(|&m| allan::octave::sum_of_squares(kind, &x, m))
                    .sum::<f64>()
            })
        });
        g.bench_function(BenchmarkId::new("curve", kind.name()), |b| {
            b.iter(|| allan::curve(&x, 0.01, kind, Taus::Octave).unwrap())
        });
    }
    g.finish();

    let n = 100_000;
    let x = phase(n);
    let mut g = c.benchmark_group("allan-all");
    g.throughput(Throughput::Bytes(8 * n as u64));
    g.sample_size(10);
    let m_max = (n - 1) / 2;
    g.bench_function(BenchmarkId::new("fft", "oadev"), |b| {
        b.iter(|| allan::fft::overlapping_all(&x, m_max))
    });
    g.bench_function(BenchmarkId::new("curve", "oadev"), |b| {
        b.iter(|| allan::curve(&x, 0.01, Kind::Oadev, Taus::All).unwrap())
    });
    g.finish();
}

criterion_group!(benches, workloads);
criterion_main!(benches);
