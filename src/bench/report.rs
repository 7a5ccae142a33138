//! What a bench measured: the report, its parts, the median-and-spread of a
//! set of runs, and the table it prints as.

use std::fmt;
use std::path::PathBuf;

use serde::Serialize;

use super::Machine;
use crate::manifest::Layout;
use crate::npy::Dtype;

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
