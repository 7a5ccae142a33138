//! `spinoff bench`: the backends timed side by side against this machine's
//! read bandwidth, measured in the same run (DESIGN §7).
//!
//! It makes (or takes) a recording, then per run: a plain rayon parallel sum
//! over the mapped input (the floor: reading it once), and each backend's
//! statistics over every gyro. Optionally the end-to-end `spinoff process`
//! (start, mmap, kernel, solve, outputs without the CSV and plot) and
//! `benches/numpy_peer.py`, a vectorised numpy implementation of the same
//! products, on the same file. Every timing is reported as median and
//! min–max over the runs; GB/s are 10⁹ bytes of input per second.
//!
//! The generated recording is deterministic: a wrapped f32 (or f64, or
//! counts) angle in radians with a slow rate offset that winds through ±π,
//! a sinusoidal tilt of tens of µrad and ±1 µrad of pseudo-random noise,
//! gyros alternately forward and reverse. It is cached in `work_dir` by its
//! parameters, so repeated benches time page-cached reads.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::backend::cpu::{CpuBackend, SimdPath};
use crate::backend::{Backend, BackendKind, Engine};
use crate::error::{Error, Result};
use crate::manifest::{GyroEntry, Layout, Manifest, Quantity, Unit};
use crate::npy::{self, Dtype};
use crate::progress::Progress;
use crate::recording::Recording;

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
    /// Also run `benches/numpy_peer.py` on the same file.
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

/// Median and spread of a set of measurements.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Measurements.
    pub runs: usize,
}

impl Spread {
    /// The spread of `v` (NaN when empty).
    pub fn of(v: &[f64]) -> Spread {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        if n == 0 {
            return Spread {
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                runs: 0,
            };
        }
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        };
        Spread {
            median,
            min: s[0],
            max: s[n - 1],
            runs: n,
        }
    }
}

/// The machine the bench ran on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// `model name` from /proc/cpuinfo.
    pub cpu_model: String,
    /// rayon's worker threads.
    pub threads: usize,
    /// The SIMD-relevant CPU flags found.
    pub simd_flags: Vec<String>,
    /// The CPU backend's instruction-set path.
    pub simd_path: SimdPath,
}

/// The recording benched.
#[derive(Clone, Debug, Serialize)]
pub struct BenchInput {
    /// Its manifest.
    pub manifest: PathBuf,
    /// Gyros.
    pub gyros: usize,
    /// Samples per gyro.
    pub samples: usize,
    /// Element type.
    pub dtype: Dtype,
    /// Memory layout.
    pub layout: Layout,
    /// Bytes of sample data.
    pub bytes: u64,
    /// The first gyro's samples per revolution `n = 2h`.
    pub samples_per_revolution: f64,
    /// Revolutions over all gyros (rows of the output).
    pub revolutions: usize,
}

/// One backend's kernel timing.
#[derive(Clone, Debug, Serialize)]
pub struct BackendTiming {
    /// `reference`, `cpu`, `gpu`.
    pub backend: String,
    /// What ran (SIMD path, threads).
    pub detail: String,
    /// Seconds for every gyro's statistics.
    pub seconds: Spread,
    /// CPU seconds (all threads, from /proc/self/stat; NaN elsewhere) for the
    /// same work: wall seconds × threads when nothing else competes for the cores.
    pub cpu_seconds: Spread,
    /// Input GB/s (median, and the spread).
    pub gb_per_s: Spread,
    /// Median GB/s over the median read bandwidth of the same run.
    pub fraction_of_read_bandwidth: f64,
    /// Median speed-up over the reference (when it ran).
    pub speedup_vs_reference: Option<f64>,
}

/// The end-to-end `process` timing.
#[derive(Clone, Debug, Serialize)]
pub struct EndToEnd {
    /// Backend used.
    pub backend: String,
    /// How it was timed (`spinoff process` subprocess, or in-process).
    pub how: String,
    /// Wall seconds: start (when a subprocess), open, mmap, plan, kernel, solve, outputs.
    pub seconds: Spread,
    /// Median end-to-end over the backend's median kernel time.
    pub over_kernel: f64,
}

/// The numpy peer's timing.
#[derive(Clone, Debug, Serialize)]
pub struct NumpyTiming {
    /// The peer's own wall seconds (load, compute, solve), per run.
    pub seconds: Spread,
    /// Its input GB/s.
    pub gb_per_s: f64,
    /// numpy seconds over the end-to-end seconds (median): how many times faster spinoff is.
    pub end_to_end_speedup: Option<f64>,
    /// numpy seconds over the CPU kernel's seconds.
    pub kernel_speedup: Option<f64>,
    /// Largest |tilt difference| against spinoff's cpu backend over complete revolutions, µrad.
    pub max_tilt_difference_urad: Option<f64>,
}

/// What `spinoff bench` measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The machine.
    pub machine: Machine,
    /// The recording.
    pub input: BenchInput,
    /// Parallel sum over the mapped input, GB/s, one per run.
    pub read_bandwidth_gb_per_s: Spread,
    /// Each backend's kernel.
    pub backends: Vec<BackendTiming>,
    /// `spinoff process --backend cpu`, when timed.
    pub end_to_end: Option<EndToEnd>,
    /// The numpy peer, when asked for.
    pub numpy: Option<NumpyTiming>,
    /// The GPU's kernel-only (data resident), end-to-end (from the mmap) and
    /// upload timings, measured in the same run, when the gpu backend ran.
    pub gpu: Option<crate::backend::gpu::GpuBenchTimes>,
    /// Backends asked for that could not run, with the reason.
    pub skipped: Vec<String>,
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
            let c = process_cpu_seconds();
            let t = Instant::now();
            let stats = b
                .backend()
                .all_revolution_stats(&channels, &plans, &Progress::hidden())?;
            times[k].push(t.elapsed().as_secs_f64());
            cpu_times[k].push(process_cpu_seconds() - c);
            std::hint::black_box(stats);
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
        Some(k) if opts.end_to_end => Some(end_to_end(&manifest_path, &opts.work_dir, runs, k)?),
        _ => None,
    };
    let numpy = if opts.vs_numpy {
        Some(numpy_peer(
            &manifest_path,
            runs,
            gb,
            &end_to_end,
            cpu_kernel_s,
            &recording,
            &plans,
            &cpu,
        )?)
    } else {
        None
    };
    let gpu = if timings.iter().any(|t| t.backend == "gpu") {
        Some(crate::backend::gpu::bench_gpu(&channels, &plans)?)
    } else {
        None
    };
    Ok(BenchReport {
        machine: machine(cpu.path()),
        input,
        read_bandwidth_gb_per_s: read_bw,
        backends: timings,
        end_to_end,
        numpy,
        gpu,
        skipped,
    })
}

/// User + system CPU seconds of this process so far (Linux; NaN elsewhere).
pub fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are 14 and 15.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // Fields 14, 15 are at 11, 12 after the state (field 3 is index 0 here).
    (ticks(11) + ticks(12)) / 100.0
}

/// The floor: a plain rayon parallel sum over the mapped bytes (as u64 words).
pub fn read_sum(bytes: &[u8]) -> u64 {
    let (head, body, tail) = bytemuck::pod_align_to::<u8, u64>(bytes);
    let edge: u64 = head.iter().chain(tail).map(|&b| u64::from(b)).sum();
    body.par_chunks(1 << 15)
        .map(|c| c.iter().fold(0u64, |a, &b| a.wrapping_add(b)))
        .reduce(|| 0, u64::wrapping_add)
        .wrapping_add(edge)
}

fn machine(path: SimdPath) -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        info.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let flags = field("flags").unwrap_or_default();
    let simd_flags = flags
        .split_whitespace()
        .filter(|f| {
            matches!(
                *f,
                "sse4_2"
                    | "avx"
                    | "avx2"
                    | "fma"
                    | "avx512f"
                    | "avx512vl"
                    | "avx512dq"
                    | "avx512bw"
            )
        })
        .map(String::from)
        .collect();
    Machine {
        cpu_model: field("model name").unwrap_or_else(|| std::env::consts::ARCH.to_string()),
        threads: rayon::current_num_threads(),
        simd_flags,
        simd_path: path,
    }
}

/// Times `spinoff process --backend cpu --no-csv --no-plot` on the manifest:
/// as a subprocess when this is the `spinoff` binary, else in-process.
fn end_to_end(manifest: &Path, work_dir: &Path, runs: usize, kernel_s: f64) -> Result<EndToEnd> {
    let out = work_dir.join("bench-results");
    let exe = std::env::current_exe()
        .ok()
        .filter(|p| p.file_stem().and_then(|s| s.to_str()) == Some("spinoff"));
    let mut t = Vec::new();
    let how;
    if let Some(exe) = exe {
        how = format!(
            "{} process --backend cpu --no-csv --no-plot --quiet (subprocess)",
            exe.display()
        );
        for _ in 0..runs {
            let start = Instant::now();
            let status = std::process::Command::new(&exe)
                .arg("--quiet")
                .arg("process")
                .arg(manifest)
                .arg("-o")
                .arg(&out)
                .args(["--backend", "cpu", "--no-csv", "--no-plot"])
                .stdout(std::process::Stdio::null())
                .status()
                .map_err(|e| Error::io(&exe, e))?;
            t.push(start.elapsed().as_secs_f64());
            if !status.success() {
                return Err(Error::Usage(format!(
                    "bench: `spinoff process` failed ({status})"
                )));
            }
        }
    } else {
        how = "in-process: open, mmap, plan, kernel, solve, write_results without CSV and plot"
            .into();
        for _ in 0..runs {
            let start = Instant::now();
            let rec = Recording::open(manifest)?;
            let (engine, why) = crate::backend::Engine::select(BackendKind::Cpu)?;
            let results = crate::process::process(&rec, &engine, &why, &Progress::hidden())?;
            let opts = crate::output::OutputOptions {
                revolutions_csv: false,
                plot: false,
                durable: false,
            };
            crate::output::write_results(&results, &out, &opts)?;
            t.push(start.elapsed().as_secs_f64());
        }
    }
    let seconds = Spread::of(&t);
    Ok(EndToEnd {
        backend: "cpu".into(),
        how,
        seconds,
        over_kernel: seconds.median / kernel_s,
    })
}

/// The numpy peer's JSON line.
#[derive(serde::Deserialize)]
struct PeerOutput {
    seconds: f64,
    /// Per gyro, per complete revolution: least-squares θz, θx in µrad.
    #[serde(default)]
    tilt_urad: Vec<Vec<[f64; 2]>>,
}

#[allow(clippy::too_many_arguments)]
fn numpy_peer(
    manifest: &Path,
    runs: usize,
    gb: f64,
    e2e: &Option<EndToEnd>,
    kernel_s: Option<f64>,
    recording: &Recording,
    plans: &[crate::plan::Plan],
    cpu: &CpuBackend,
) -> Result<NumpyTiming> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches")
        .join("numpy_peer.py");
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let mut secs = Vec::new();
    let mut last: Option<PeerOutput> = None;
    for run in 0..runs {
        let mut cmd = std::process::Command::new(&python);
        cmd.arg(&script).arg(manifest);
        if run + 1 == runs {
            cmd.arg("--tilts");
        }
        let out = cmd.output().map_err(|e| Error::io(&script, e))?;
        if !out.status.success() {
            return Err(Error::Usage(format!(
                "bench: {} {} failed: {}",
                python,
                script.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text.lines().last().unwrap_or("");
        let parsed: PeerOutput = serde_json::from_str(line)
            .map_err(|e| Error::Usage(format!("bench: numpy peer printed `{line}`: {e}")))?;
        secs.push(parsed.seconds);
        last = Some(parsed);
    }
    let seconds = Spread::of(&secs);
    // Cross-check the peer's products against ours.
    let max_diff = match last {
        Some(p) if !p.tilt_urad.is_empty() => {
            let channels = (0..recording.gyros())
                .map(|g| recording.channel(g))
                .collect::<Result<Vec<_>>>()?;
            let stats = cpu.all_revolution_stats(&channels, plans, &Progress::hidden())?;
            let mut worst = 0.0f64;
            for (g, (plan, st)) in plans.iter().zip(&stats).enumerate() {
                let rows = crate::solve::gyro_rows(g as u32, plan, st, None);
                let ours = rows
                    .iter()
                    .filter(|r| r.complete && r.revolution >= 0 && r.valid);
                for (r, theirs) in ours.zip(p.tilt_urad.get(g).into_iter().flatten()) {
                    worst = worst
                        .max((r.tilt_z_uncorrected_urad - theirs[0]).abs())
                        .max((r.tilt_x_uncorrected_urad - theirs[1]).abs());
                }
            }
            Some(worst)
        }
        _ => None,
    };
    Ok(NumpyTiming {
        seconds,
        gb_per_s: gb / seconds.median,
        end_to_end_speedup: e2e.as_ref().map(|e| seconds.median / e.seconds.median),
        kernel_speedup: kernel_s.map(|k| seconds.median / k),
        max_tilt_difference_urad: max_diff,
    })
}

/// A generated recording held in memory: the manifest (its `data` names the
/// file [`generate`] writes) and the typed array.
pub struct Synthetic {
    /// The manifest.
    pub manifest: Manifest,
    /// The array, in the manifest's layout.
    pub data: SyntheticData,
    /// Samples per gyro.
    pub samples: usize,
}

/// A typed array.
pub enum SyntheticData {
    /// `<f4`.
    F32(Vec<f32>),
    /// `<f8`.
    F64(Vec<f64>),
    /// `<i4`.
    I32(Vec<i32>),
    /// `<i2`.
    I16(Vec<i16>),
}

impl SyntheticData {
    /// The typed view.
    pub fn samples(&self) -> crate::npy::Samples<'_> {
        use crate::npy::Samples;
        match self {
            SyntheticData::F32(v) => Samples::F32(v),
            SyntheticData::F64(v) => Samples::F64(v),
            SyntheticData::I32(v) => Samples::I32(v),
            SyntheticData::I16(v) => Samples::I16(v),
        }
    }

    /// The little-endian bytes.
    pub fn bytes(&self) -> &[u8] {
        match self {
            SyntheticData::F32(v) => bytemuck::cast_slice(v),
            SyntheticData::F64(v) => bytemuck::cast_slice(v),
            SyntheticData::I32(v) => bytemuck::cast_slice(v),
            SyntheticData::I16(v) => bytemuck::cast_slice(v),
        }
    }
}

impl Synthetic {
    /// The channels of gyro `0..gyros` over the array (what [`Recording::channel`] would give).
    pub fn channels(&self) -> Vec<crate::recording::Channel<'_>> {
        let g = self.manifest.gyro.len();
        (0..g)
            .map(|k| {
                let (offset, stride) = match self.manifest.layout {
                    Layout::GyroMajor => (k * self.samples, 1),
                    Layout::SampleMajor => (k, g),
                };
                crate::recording::Channel {
                    index: k,
                    samples: self.data.samples(),
                    offset,
                    stride,
                    len: self.samples,
                    quantity: self.manifest.quantity,
                    scale_to_rad: self.manifest.scale_to_rad(),
                    wrap: self.manifest.wrap,
                }
            })
            .collect()
    }

    /// The plans of every gyro.
    pub fn plans(&self) -> Vec<crate::plan::Plan> {
        let m = &self.manifest;
        m.gyro
            .iter()
            .map(|g| {
                crate::plan::Plan::new(g, m.sample_rate_hz, self.samples, m.quantity)
                    .expect("bench recordings rotate at a plannable rate")
            })
            .collect()
    }
}

/// The file stem of the recording `opts` describes.
fn stem(opts: &BenchOptions) -> String {
    let layout = match opts.layout {
        Layout::GyroMajor => "gm",
        Layout::SampleMajor => "sm",
    };
    format!(
        "bench-v1-{}x{}-{}-{layout}-{}hz",
        opts.gyros.max(1),
        opts.samples.max(16),
        opts.dtype.descr().trim_start_matches('<'),
        opts.rotation_hz
    )
}

/// The deterministic bench recording of `opts` (gyros, samples, rotation,
/// layout, dtype), in memory.
pub fn synthesize(opts: &BenchOptions) -> Synthetic {
    let (g, n) = (opts.gyros.max(1), opts.samples.max(16));
    let (unit, counts_scale) = match opts.dtype {
        Dtype::F32 | Dtype::F64 => (Unit::Rad, None),
        Dtype::I32 => (Unit::Counts, Some(1e-9)),
        Dtype::I16 => (Unit::Counts, Some(1e-4)),
    };
    let fs = 100.0;
    let manifest = Manifest {
        data: PathBuf::from(format!("{}.npy", stem(opts))),
        timestamps: None,
        timestamp_tolerance_s: None,
        layout: opts.layout,
        sample_rate_hz: fs,
        quantity: Quantity::Angle,
        unit,
        counts_scale,
        wrap: true,
        site: None,
        gyro: (0..g)
            .map(|k| GyroEntry {
                name: format!("g{k}"),
                rotation_hz: if k % 2 == 0 {
                    opts.rotation_hz
                } else {
                    -opts.rotation_hz
                },
                phase0_deg: (k * 37 % 360) as f64,
            })
            .collect(),
        pair: Vec::new(),
    };
    let scale = counts_scale.unwrap_or(1.0);
    let gyros = &manifest.gyro;
    // One gyro's wrapped angle in radians at sample i.
    let angle = |k: usize, i: usize| {
        let t = i as f64 / fs;
        let w = std::f64::consts::TAU * gyros[k].rotation_hz;
        let phi = w * t + gyros[k].phase0_deg.to_radians();
        let drift = 2e-3 * (1.0 + k as f64 * 0.1);
        // splitmix64 of (gyro, sample): ±1 µrad, deterministic and order-free.
        let mut z = ((k as u64) << 40 ^ i as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        let noise = ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-6;
        let v = 0.3 + drift * t + 50e-6 * phi.cos() - 30e-6 * phi.sin() + noise;
        ((v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI)
            / scale
    };
    macro_rules! fill {
        ($t:ty, $conv:expr) => {{
            let mut v: Vec<$t> = vec![Default::default(); g * n];
            let conv = $conv;
            match opts.layout {
                Layout::GyroMajor => v.par_chunks_mut(n).enumerate().for_each(|(k, row)| {
                    for (i, x) in row.iter_mut().enumerate() {
                        *x = conv(angle(k, i));
                    }
                }),
                Layout::SampleMajor => v.par_chunks_mut(g).enumerate().for_each(|(i, row)| {
                    for (k, x) in row.iter_mut().enumerate() {
                        *x = conv(angle(k, i));
                    }
                }),
            }
            v
        }};
    }
    let data = match opts.dtype {
        Dtype::F32 => SyntheticData::F32(fill!(f32, |x: f64| x as f32)),
        Dtype::F64 => SyntheticData::F64(fill!(f64, |x: f64| x)),
        Dtype::I32 => SyntheticData::I32(fill!(i32, |x: f64| x.round() as i32)),
        Dtype::I16 => SyntheticData::I16(fill!(i16, |x: f64| x.round() as i16)),
    };
    Synthetic {
        manifest,
        data,
        samples: n,
    }
}

/// Writes the deterministic bench recording into `opts.work_dir` (or reuses
/// one with the same parameters); returns its manifest.
pub fn generate(opts: &BenchOptions) -> Result<PathBuf> {
    let stem = stem(opts);
    let manifest_path = opts.work_dir.join(format!("{stem}.toml"));
    let data_path = opts.work_dir.join(format!("{stem}.npy"));
    let (g, n) = (opts.gyros.max(1), opts.samples.max(16));
    let size = opts.dtype.size() as u64 * (g * n) as u64;
    // The manifest text depends only on the parameters: compare it to reuse.
    let probe = BenchOptions {
        samples: 16,
        gyros: g,
        ..opts.clone()
    };
    let mut manifest = synthesize_manifest_only(&probe);
    manifest.data = PathBuf::from(format!("{stem}.npy"));
    let toml = manifest.to_toml();
    let fresh = std::fs::read_to_string(&manifest_path).ok().as_deref() == Some(toml.as_str())
        && std::fs::metadata(&data_path)
            .map(|m| m.len() > size)
            .unwrap_or(false);
    if fresh {
        return Ok(manifest_path);
    }
    let syn = synthesize(opts);
    let shape = match opts.layout {
        Layout::GyroMajor => [g, n],
        Layout::SampleMajor => [n, g],
    };
    let tmp = data_path.with_extension("npy.tmp-bench");
    {
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 22, file);
        npy::write_array(&mut w, opts.dtype, &shape, syn.data.bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        w.flush().map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, &data_path).map_err(|e| Error::io(&data_path, e))?;
    std::fs::write(&manifest_path, toml).map_err(|e| Error::io(&manifest_path, e))?;
    Ok(manifest_path)
}

fn synthesize_manifest_only(opts: &BenchOptions) -> Manifest {
    synthesize(opts).manifest
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.machine;
        let i = &self.input;
        writeln!(
            f,
            "machine: {} ({} threads; flags {}); cpu path: {}",
            m.cpu_model,
            m.threads,
            m.simd_flags.join(" "),
            m.simd_path.detail()
        )?;
        writeln!(
            f,
            "input:   {} gyros × {} samples {} {:?}, {:.3} GB, n = {} samples/rev (h = {}), {} revolution rows",
            i.gyros,
            i.samples,
            i.dtype.descr(),
            i.layout,
            i.bytes as f64 / 1e9,
            i.samples_per_revolution,
            i.samples_per_revolution / 2.0,
            i.revolutions
        )?;
        let r = &self.read_bandwidth_gb_per_s;
        writeln!(f)?;
        writeln!(
            f,
            "{:<26} {:>9} {:>17} {:>10} {:>9} {:>8} {:>9}",
            "what", "GB/s", "(min–max)", "seconds", "of read", "speedup", "cpu-s"
        )?;
        writeln!(
            f,
            "{:<26} {:>9.2} {:>17} {:>10} {:>8.0}% {:>8}",
            "read (parallel sum)",
            r.median,
            format!("({:.2}–{:.2})", r.min, r.max),
            "",
            100.0,
            ""
        )?;
        for b in &self.backends {
            writeln!(
                f,
                "{:<26} {:>9.2} {:>17} {:>10.4} {:>8.0}% {:>8} {:>9.2}",
                format!("{} kernel", b.backend),
                b.gb_per_s.median,
                format!("({:.2}–{:.2})", b.gb_per_s.min, b.gb_per_s.max),
                b.seconds.median,
                100.0 * b.fraction_of_read_bandwidth,
                b.speedup_vs_reference
                    .map(|x| format!("{x:.1}×"))
                    .unwrap_or_default(),
                b.cpu_seconds.median
            )?;
        }
        if let Some(e) = &self.end_to_end {
            let gb = i.bytes as f64 / 1e9;
            writeln!(
                f,
                "{:<26} {:>9.2} {:>17} {:>10.4} {:>8.0}% {:>8}",
                "cpu end-to-end (process)",
                gb / e.seconds.median,
                format!("({:.3}–{:.3} s)", e.seconds.min, e.seconds.max),
                e.seconds.median,
                100.0 * gb / e.seconds.median / r.median,
                format!("{:.2}×k", e.over_kernel)
            )?;
        }
        if let Some(n) = &self.numpy {
            writeln!(
                f,
                "{:<26} {:>9.2} {:>17} {:>10.3} {:>8.0}% {:>8}",
                "numpy peer",
                n.gb_per_s,
                format!("({:.2}–{:.2} s)", n.seconds.min, n.seconds.max),
                n.seconds.median,
                100.0 * n.gb_per_s / r.median,
                ""
            )?;
            writeln!(f)?;
            if let Some(x) = n.end_to_end_speedup {
                writeln!(
                    f,
                    "spinoff process (cpu) is {x:.1}× faster than the numpy peer end to end"
                )?;
            }
            if let Some(x) = n.kernel_speedup {
                writeln!(f, "the cpu kernel is {x:.1}× faster than the numpy peer")?;
            }
            if let Some(d) = n.max_tilt_difference_urad {
                writeln!(
                    f,
                    "numpy vs cpu: largest per-revolution tilt difference {d:.2e} µrad"
                )?;
            }
        }
        if let Some(g) = &self.gpu {
            writeln!(f)?;
            writeln!(f, "gpu on {}", g.adapter)?;
            let gbs = |s: f64| g.input_bytes as f64 / s.max(1e-12) / 1e9;
            writeln!(
                f,
                "  kernel only (data resident) {:.3} s = {:.2} GB/s of input",
                g.kernel_s,
                gbs(g.kernel_s)
            )?;
            writeln!(
                f,
                "  end to end (from the mmap)  {:.3} s = {:.2} GB/s of input",
                g.end_to_end_s,
                gbs(g.end_to_end_s)
            )?;
            writeln!(
                f,
                "  upload alone                {:.3} s = {:.2} GB/s ({} bytes uploaded); end to end streams at {:.0}% of that bandwidth",
                g.upload_s,
                g.upload_gb_per_s,
                g.uploaded_bytes,
                100.0 * g.upload_s / g.end_to_end_s.max(1e-12)
            )?;
        }
        if let Some(e) = &self.end_to_end {
            writeln!(f, "end-to-end: {}", e.how)?;
        }
        for s in &self.skipped {
            writeln!(f, "skipped {s}")?;
        }
        Ok(())
    }
}
