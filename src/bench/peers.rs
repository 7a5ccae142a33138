//! What the kernels are set against: `spinoff process` end to end, and
//! `benches/numpy_peer.py`, a vectorised numpy implementation of the same
//! products, cross-checked against the CPU backend's tilts.

use std::path::Path;
use std::time::Instant;

use super::{EndToEnd, NumpyTiming, Spread};
use crate::backend::cpu::CpuBackend;
use crate::backend::{Backend, BackendKind};
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::recording::Recording;

/// Times `spinoff process --backend cpu --no-csv --no-plot` on the manifest:
/// as a subprocess when this is the `spinoff` binary, else in-process.
pub(super) fn end_to_end(
    manifest: &Path,
    work_dir: &Path,
    runs: usize,
    kernel_s: f64,
) -> Result<EndToEnd> {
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

/// Runs the numpy peer `runs` times on `manifest`, and on the last run
/// compares its tilts with the CPU backend's over complete revolutions.
#[allow(clippy::too_many_arguments)]
pub(super) fn numpy(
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
