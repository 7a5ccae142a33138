//! `spinoff bench`: the backends timed side by side against this machine's
//! read bandwidth, measured in the same run (DESIGN §7).
//!
//! It makes (or takes) a recording, then per run: a plain rayon parallel sum
//! over the mapped input (the floor: reading it once), and each backend's
//! statistics over every gyro, streamed into a sink that keeps none
//! ([`crate::backend::Digest`]). Optionally the end-to-end `spinoff process`
//! (start, mmap, kernel, solve, outputs without the CSV and plot) and, with
//! `--vs-numpy`, `process` with its default outputs and the two numpy peers
//! on the same file: `benches/numpy_peer.py` (careful, f64, every product)
//! and `benches/numpy_lean_peer.py` (lean, f32, tilt, picks and rate offset),
//! each with its per-revolution agreement with the cpu backend. Every timing is reported as median and
//! min–max over the runs; GB/s are 10⁹ bytes of input per second.
//!
//! The generated recording is deterministic: a wrapped f32 (or f64, or
//! counts) angle in radians with a slow rate offset that winds through ±π,
//! a sinusoidal tilt of tens of µrad and ±1 µrad of pseudo-random noise,
//! gyros alternately forward and reverse. It is cached in `work_dir` by its
//! parameters, so repeated benches time page-cached reads.

mod machine;
mod peers;
mod recording;
mod report;

use std::path::PathBuf;
use std::time::Instant;

use crate::backend::cpu::CpuBackend;
use crate::backend::{BackendKind, Engine};
use crate::error::{Error, Result};
use crate::manifest::Layout;
use crate::npy::Dtype;
use crate::progress::Progress;
use crate::recording::Recording;

pub use machine::{Machine, process_cpu_seconds, read_sum};
pub use peers::{PEER_COLUMNS, Peer};
pub use recording::{Synthetic, SyntheticData, generate, synthesize};
pub use report::{
    BackendTiming, BenchInput, BenchReport, ColumnAgreement, EndToEnd, NumpyTiming, Spread,
};

/// What to bench.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Gyros of the generated recording.
    pub gyros: usize,
    /// Samples per gyro of the generated recording.
    pub samples: usize,
    /// |rotation rate| of the generated recording, rotations/s (100 Hz sampling).
    pub rotation_hz: f64,
    /// Layout of the generated recording.
    pub layout: Layout,
    /// Dtype of the generated recording.
    pub dtype: Dtype,
    /// An existing manifest to bench instead of generating one.
    pub input: Option<PathBuf>,
    /// Timed runs per measurement.
    pub runs: usize,
    /// Backends to time (`auto` resolves as `--backend auto` does).
    pub backends: Vec<BackendKind>,
    /// Also run both numpy peers (`benches/numpy_peer.py`,
    /// `benches/numpy_lean_peer.py`) and `process` with its default
    /// outputs on the same file.
    pub vs_numpy: bool,
    /// Also time `spinoff process --backend cpu` end to end.
    pub end_to_end: bool,
    /// Print JSON instead of the table (the caller prints; recorded here for it).
    pub json: bool,
    /// Where generated recordings and scratch outputs go.
    pub work_dir: PathBuf,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            gyros: 64,
            samples: 4_194_304,
            rotation_hz: 2.0,
            layout: Layout::GyroMajor,
            dtype: Dtype::F32,
            input: None,
            runs: 5,
            backends: default_backends(),
            vs_numpy: false,
            end_to_end: true,
            json: false,
            work_dir: std::env::temp_dir().join("spinoff-bench"),
        }
    }
}

/// reference and cpu, plus gpu when a real (non-CPU-emulation) adapter exists:
/// lavapipe streams at a few MB/s, too slow for a default bench.
fn default_backends() -> Vec<BackendKind> {
    let mut kinds = vec![BackendKind::Reference, BackendKind::Cpu];
    if crate::backend::gpu::probe().is_ok_and(|a| !a.is_cpu) {
        kinds.push(BackendKind::Gpu);
    }
    kinds
}
/// Runs the bench.
pub fn run_bench(opts: &BenchOptions) -> Result<BenchReport> {
    let runs = opts.runs.max(1);
    std::fs::create_dir_all(&opts.work_dir).map_err(|e| Error::io(&opts.work_dir, e))?;
    let manifest_path = match &opts.input {
        Some(p) => p.clone(),
        None => generate(opts)?,
    };
    let recording = Recording::open(&manifest_path)?;
    let plans = crate::process::plan_recording(&recording)?;
    let channels = (0..recording.gyros())
        .map(|g| recording.channel(g))
        .collect::<Result<Vec<_>>>()?;
    let bytes = recording.npy.data_bytes().len() as u64;
    let gb = bytes as f64 / 1e9;
    let cpu = CpuBackend::new();
    let input = BenchInput {
        manifest: manifest_path.clone(),
        gyros: recording.gyros(),
        samples: recording.samples_per_gyro,
        dtype: recording.npy.header().dtype,
        layout: recording.memory_layout,
        bytes,
        samples_per_revolution: plans
            .first()
            .map(|p| p.samples_per_revolution())
            .unwrap_or(f64::NAN),
        revolutions: plans.iter().map(|p| p.revolutions().len()).sum(),
    };

    // Backends, made once (through the same selection as `--backend`).
    let mut backends: Vec<(Engine, usize)> = Vec::new();
    let mut skipped = Vec::new();
    for &kind in &opts.backends {
        let engine = match Engine::select(kind) {
            Ok((e, _)) => e,
            Err(e) => {
                skipped.push(format!("{kind:?}: {e}"));
                continue;
            }
        };
        let name = engine.backend().name();
        if backends.iter().any(|(x, _)| x.backend().name() == name) {
            continue;
        }
        // The reference is ~100× slower: one run is enough to place it.
        let n = if name == "reference" { 1 } else { runs };
        backends.push((engine, n));
    }
    let data = recording.npy.data_bytes();
    let mut read = Vec::new();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); backends.len()];
    let mut cpu_times: Vec<Vec<f64>> = vec![Vec::new(); backends.len()];
    // Warm the page cache and the thread pool once, untimed.
    std::hint::black_box(read_sum(data));
    for run in 0..runs {
        let t = Instant::now();
        std::hint::black_box(read_sum(data));
        read.push(gb / t.elapsed().as_secs_f64());
        for (k, (b, n)) in backends.iter().enumerate() {
            if run >= *n {
                continue;
            }
            // The statistics streamed into a sink that keeps none (what a
            // streaming caller pays: no table of them in fresh memory).
            let mut digest = crate::backend::Digest::new(&plans);
            let c = process_cpu_seconds();
            let t = Instant::now();
            b.backend()
                .stream(&channels, &plans, &mut digest, &Progress::hidden())?;
            times[k].push(t.elapsed().as_secs_f64());
            cpu_times[k].push(process_cpu_seconds() - c);
            std::hint::black_box(digest.finish()?);
        }
    }
    let read_bw = Spread::of(&read);
    let reference_s = backends
        .iter()
        .zip(&times)
        .find(|((b, _), _)| b.backend().name() == "reference")
        .map(|(_, t)| Spread::of(t).median);
    let timings: Vec<BackendTiming> = backends
        .iter()
        .zip(&times)
        .zip(&cpu_times)
        .map(|(((b, _), t), c)| {
            let s = Spread::of(t);
            let rates: Vec<f64> = t.iter().map(|x| gb / x).collect();
            let r = Spread::of(&rates);
            BackendTiming {
                backend: b.backend().name().into(),
                detail: b.backend().info().detail,
                seconds: s,
                cpu_seconds: Spread::of(c),
                gb_per_s: r,
                fraction_of_read_bandwidth: r.median / read_bw.median,
                speedup_vs_reference: reference_s.map(|x| x / s.median),
            }
        })
        .collect();
    let cpu_kernel_s = timings
        .iter()
        .find(|t| t.backend == "cpu")
        .map(|t| t.seconds.median);

    let end_to_end = match cpu_kernel_s {
        Some(k) if opts.end_to_end => Some(peers::end_to_end(
            &manifest_path,
            &opts.work_dir,
            runs,
            k,
            false,
        )?),
        _ => None,
    };
    let default_process = match cpu_kernel_s {
        Some(k) if opts.end_to_end && opts.vs_numpy => Some(peers::end_to_end(
            &manifest_path,
            &opts.work_dir,
            runs,
            k,
            true,
        )?),
        _ => None,
    };
    let numpy = if opts.vs_numpy {
        peers::numpy_peers(
            &manifest_path,
            &opts.work_dir,
            runs,
            gb,
            &end_to_end,
            &default_process,
            cpu_kernel_s,
            &recording,
            &plans,
            &cpu,
            &mut skipped,
        )?
    } else {
        Vec::new()
    };
    let gpu = if timings.iter().any(|t| t.backend == "gpu") {
        Some(crate::backend::gpu::bench_gpu(&channels, &plans)?)
    } else {
        None
    };
    Ok(BenchReport {
        machine: machine::detect(cpu.path()),
        input,
        read_bandwidth_gb_per_s: read_bw,
        backends: timings,
        end_to_end,
        default_process,
        numpy,
        gpu,
        skipped,
    })
}
