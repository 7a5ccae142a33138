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

/// A numpy peer's timing, and the per-revolution agreement it reaches.
#[derive(Clone, Debug, Serialize)]
pub struct NumpyTiming {
    /// `numpy careful f64` or `numpy lean f32`.
    pub peer: String,
    /// The script that ran.
    pub script: PathBuf,
    /// The peer's own wall seconds (load, compute, solve; not Python's
    /// start and imports, not the saving of its rows), per run.
    pub seconds: Spread,
    /// Its input GB/s (median seconds).
    pub gb_per_s: f64,
    /// Its input GB/s per run.
    pub gb_per_s_spread: Spread,
    /// Seconds the last run took to save its rows (after its clock stopped).
    pub save_seconds: Option<f64>,
    /// numpy seconds over `process --no-csv --no-plot` seconds (medians):
    /// how many times faster spinoff is.
    pub end_to_end_speedup: Option<f64>,
    /// numpy seconds over `process` seconds with its default outputs (medians).
    pub default_process_speedup: Option<f64>,
    /// numpy seconds over the CPU kernel's seconds.
    pub kernel_speedup: Option<f64>,
    /// Largest |tilt difference| (θz, θx) against spinoff's cpu backend over
    /// complete revolutions, µrad.
    pub max_tilt_difference_urad: Option<f64>,
    /// Revolutions compared (tilt finite in both, every column finite in
    /// both or NaN in both; a column's figures are over its finite pairs).
    pub revolutions_compared: usize,
    /// Revolutions without a counterpart, or finite in one only.
    pub revolutions_unmatched: usize,
    /// Per column: |peer − spinoff| over the compared revolutions.
    pub agreement: Vec<ColumnAgreement>,
}

/// |peer − spinoff| of one result column over the compared revolutions.
#[derive(Clone, Debug, Serialize)]
pub struct ColumnAgreement {
    /// spinoff's column name (µrad or deg/h, as the name says).
    pub column: String,
    /// Largest |difference|.
    pub max_abs: f64,
    /// Median |difference|.
    pub median_abs: f64,
    /// RMS of spinoff's column over the same revolutions (the scale of the
    /// relative figures).
    pub spinoff_rms: f64,
    /// `max_abs / spinoff_rms`.
    pub max_relative: f64,
    /// `median_abs / spinoff_rms`.
    pub median_relative: f64,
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
    /// `spinoff process --backend cpu` with its default outputs (CSV and
    /// plot included), timed with the numpy peers.
    pub default_process: Option<EndToEnd>,
    /// The numpy peers that ran, when asked for: careful f64, lean f32.
    pub numpy: Vec<NumpyTiming>,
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
        for (label, e) in [
            ("cpu end-to-end (process)", &self.end_to_end),
            ("cpu process (defaults)", &self.default_process),
        ] {
            let Some(e) = e else { continue };
            let gb = i.bytes as f64 / 1e9;
            writeln!(
                f,
                "{:<26} {:>9.2} {:>17} {:>10.4} {:>8.0}% {:>8}",
                label,
                gb / e.seconds.median,
                format!("({:.3}–{:.3} s)", e.seconds.min, e.seconds.max),
                e.seconds.median,
                100.0 * gb / e.seconds.median / r.median,
                format!("{:.2}×k", e.over_kernel)
            )?;
        }
        for n in &self.numpy {
            writeln!(
                f,
                "{:<26} {:>9.2} {:>17} {:>10.3} {:>8.0}% {:>8}",
                n.peer,
                n.gb_per_s,
                format!("({:.2}–{:.2} s)", n.seconds.min, n.seconds.max),
                n.seconds.median,
                100.0 * n.gb_per_s / r.median,
                n.default_process_speedup
                    .map(|x| format!("{x:.2}×d"))
                    .unwrap_or_default()
            )?;
        }
        for n in &self.numpy {
            writeln!(f)?;
            let vs = |x: Option<f64>, what: &str| x.map(|x| format!("{x:.1}× {what}"));
            let ratios: Vec<String> = [
                vs(n.default_process_speedup, "process (defaults)"),
                vs(n.end_to_end_speedup, "process --no-csv --no-plot"),
                vs(n.kernel_speedup, "the cpu kernel"),
            ]
            .into_iter()
            .flatten()
            .collect();
            writeln!(
                f,
                "{}: {:.3} s median; its seconds over: {}",
                n.peer,
                n.seconds.median,
                if ratios.is_empty() {
                    "—".to_string()
                } else {
                    ratios.join(", ")
                }
            )?;
            writeln!(
                f,
                "  agreement with the cpu backend over {} revolutions ({} unmatched); |peer − spinoff|:",
                n.revolutions_compared, n.revolutions_unmatched
            )?;
            writeln!(
                f,
                "  {:<24} {:>10} {:>10} {:>10} {:>10} {:>10}",
                "column", "max", "median", "max rel", "median rel", "rms"
            )?;
            for c in &n.agreement {
                writeln!(
                    f,
                    "  {:<24} {:>10.2e} {:>10.2e} {:>10.2e} {:>10.2e} {:>10.3}",
                    c.column,
                    c.max_abs,
                    c.median_abs,
                    c.max_relative,
                    c.median_relative,
                    c.spinoff_rms
                )?;
            }
        }
        if !self.numpy.is_empty() {
            writeln!(
                f,
                "(×d: peer seconds over `process` with default outputs; rel: over the rms of spinoff's column)"
            )?;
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
