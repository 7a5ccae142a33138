//! criterion benches of the backends' statistics (simd-json's `benches/parse.rs`
//! shape): one group per workload — layout × h ∈ {25, 1000} × dtype — with
//! `Throughput::Bytes` of input and one `BenchmarkId` per backend
//! (`reference`, `cpu` on the detected SIMD path, `cpu-portable` forced).
//!
//! Size: `SPINOFF_BENCH_GYROS` × `SPINOFF_BENCH_SAMPLES` (default 8 × 1 Mi,
//! 32 MB of f32: beyond the caches, small enough for the reference).
//! `SPINOFF_BENCH_REFERENCE=0` leaves the reference out.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

use spinoff::backend::cpu::{CpuBackend, SimdPath};
use spinoff::backend::{Backend, ReferenceBackend};
use spinoff::bench::{BenchOptions, synthesize};
use spinoff::manifest::Layout;
use spinoff::npy::Dtype;
use spinoff::progress::Progress;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn workloads(c: &mut Criterion) {
    let gyros = env("SPINOFF_BENCH_GYROS", 8);
    let samples = env("SPINOFF_BENCH_SAMPLES", 1 << 20);
    let with_reference = env("SPINOFF_BENCH_REFERENCE", 1) != 0;
    let mut backends: Vec<(String, Box<dyn Backend>)> = Vec::new();
    if with_reference {
        backends.push(("reference".into(), Box::new(ReferenceBackend::new())));
    }
    let cpu = CpuBackend::new();
    backends.push(("cpu".into(), Box::new(cpu)));
    if cpu.path() != SimdPath::Portable {
        let portable =
            CpuBackend::with_path(SimdPath::Portable).expect("the portable path always runs");
        backends.push(("cpu-portable".into(), Box::new(portable)));
    }
    // Generating a workload's data takes longer than timing it: skip those a
    // name filter on the command line excludes.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    for layout in [Layout::GyroMajor, Layout::SampleMajor] {
        for (h, rotation_hz) in [(25, 2.0), (1000, 0.05)] {
            for dtype in [Dtype::F32, Dtype::F64, Dtype::I32, Dtype::I16] {
                let opts = BenchOptions {
                    gyros,
                    samples,
                    rotation_hz,
                    layout,
                    dtype,
                    ..BenchOptions::default()
                };
                let name = format!(
                    "{}/h{h}/{}",
                    match layout {
                        Layout::GyroMajor => "gyro-major",
                        Layout::SampleMajor => "sample-major",
                    },
                    dtype.descr().trim_start_matches('<')
                );
                if let Some(f) = &filter
                    && !(f.starts_with(&name) || name.contains(f.as_str()))
                {
                    continue;
                }
                let syn = synthesize(&opts);
                let channels = syn.channels();
                let plans = syn.plans();
                let mut group = c.benchmark_group(name);
                group.throughput(Throughput::Bytes(syn.data.bytes().len() as u64));
                group.sample_size(10);
                for (id, backend) in &backends {
                    group.bench_function(BenchmarkId::from_parameter(id), |b| {
                        b.iter(|| {
                            backend
                                .all_revolution_stats(&channels, &plans, &Progress::hidden())
                                .expect("statistics")
                        })
                    });
                }
                group.finish();
            }
        }
    }
}

criterion_group!(benches, workloads);
criterion_main!(benches);
