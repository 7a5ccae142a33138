//! `spinoff bench --vs-allantools`: the Allan deviation timed side by side
//! with allantools (`benches/allantools_peer.py`) on the same files, in the
//! same run.
//!
//! Two workloads:
//! - **octave**: a static G-gyro × N-sample f32 angle recording (a random
//!   walk: white rate noise, plus a bias ramp), gyro-major; spinoff's
//!   [`of_recording`](super::of_recording) at octave τ (phase, sums, noise
//!   identification, EDF and intervals, the IEEE 952 fit) against
//!   allantools `oadev(x, rate, taus="octave")` looped over the channels
//!   (deviations only: allantools computes no interval there).
//! - **all τ**: one channel of `all_samples` f64 angle samples;
//!   [`curve`](super::curve) with [`Taus::All`] against
//!   `oadev(x, taus="all")`; and spinoff alone on `large_samples` (the
//!   O(N²) peer would take days there).
//!
//! Timings are medians (min–max) over `runs` for spinoff; the peer runs
//! once per workload (it takes tens of seconds).

use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use serde::Serialize;

use super::{Kind, Taus, curve, of_recording};
use crate::error::{Error, Result};
use crate::manifest::{GyroEntry, Layout, Manifest, Quantity, Unit};
use crate::npy::{self, Dtype};
use crate::recording::Recording;

/// What to time.
#[derive(Clone, Debug)]
pub struct AllanBenchOptions {
    /// Gyros of the octave recording.
    pub gyros: usize,
    /// Samples per gyro of the octave recording.
    pub samples: usize,
    /// Samples of the all-τ series compared with allantools.
    pub all_samples: usize,
    /// Samples of the all-τ series timed alone (0: skip).
    pub large_samples: usize,
    /// Timed runs of spinoff per workload.
    pub runs: usize,
    /// Where the generated files go (cached by their parameters).
    pub work_dir: PathBuf,
    /// The peer script (`benches/allantools_peer.py`).
    pub peer: PathBuf,
}

/// One timing: median and range over the runs, s.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Timing {
    /// Median.
    pub median_s: f64,
    /// Fastest.
    pub min_s: f64,
    /// Slowest.
    pub max_s: f64,
}

/// The report.
#[derive(Clone, Debug, Serialize)]
pub struct AllanBenchReport {
    /// Gyros × samples of the octave workload.
    pub octave_shape: [usize; 2],
    /// spinoff at octave τ, all gyros.
    pub octave_spinoff: Timing,
    /// allantools `oadev` looped over the gyros (None: peer failed, see `peer_error`).
    pub octave_allantools_s: Option<f64>,
    /// Samples of the all-τ comparison.
    pub all_samples: usize,
    /// spinoff, all τ.
    pub all_spinoff: Timing,
    /// allantools `oadev(taus="all")`.
    pub all_allantools_s: Option<f64>,
    /// Samples of the large all-τ run.
    pub large_samples: usize,
    /// spinoff, all τ on the large series (one run).
    pub large_spinoff_s: Option<f64>,
    /// Why the peer gave no number.
    pub peer_error: Option<String>,
}

impl fmt::Display for AllanBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = |t: &Timing| format!("{:.3} s ({:.3}–{:.3})", t.median_s, t.min_s, t.max_s);
        let ratio = |peer: Option<f64>, ours: f64| {
            peer.map_or("—".to_string(), |p| format!("{:.0}× faster", p / ours))
        };
        writeln!(
            f,
            "octave τ, {} gyros × {} f32 samples:",
            self.octave_shape[0], self.octave_shape[1]
        )?;
        writeln!(
            f,
            "  spinoff allan (oadev + EDF intervals + fit)  {}",
            t(&self.octave_spinoff)
        )?;
        match self.octave_allantools_s {
            Some(p) => writeln!(f, "  allantools oadev, looped over the gyros     {p:.3} s")?,
            None => writeln!(f, "  allantools                                  —")?,
        }
        writeln!(
            f,
            "  ratio                                       {}",
            ratio(self.octave_allantools_s, self.octave_spinoff.median_s)
        )?;
        writeln!(f, "all τ, {} samples:", self.all_samples)?;
        writeln!(
            f,
            "  spinoff (FFT path + EDF intervals)          {}",
            t(&self.all_spinoff)
        )?;
        match self.all_allantools_s {
            Some(p) => writeln!(f, "  allantools oadev(taus='all')                {p:.3} s")?,
            None => writeln!(f, "  allantools                                  —")?,
        }
        writeln!(
            f,
            "  ratio                                       {}",
            ratio(self.all_allantools_s, self.all_spinoff.median_s)
        )?;
        if let Some(s) = self.large_spinoff_s {
            writeln!(
                f,
                "all τ, {} samples: spinoff {s:.2} s (one run)",
                self.large_samples
            )?;
        }
        if let Some(e) = &self.peer_error {
            writeln!(f, "allantools peer: {e}")?;
        }
        Ok(())
    }
}

fn timing(mut v: Vec<f64>) -> Timing {
    v.sort_by(f64::total_cmp);
    Timing {
        median_s: v[v.len() / 2],
        min_s: v[0],
        max_s: v[v.len() - 1],
    }
}

/// A deterministic random walk (splitmix64 → uniform → sum of 4, ≈ Gaussian).
fn walk(len: usize, seed: u64, step: f64, ramp: f64) -> impl Iterator<Item = f64> {
    let mut s = seed;
    let mut x = 0.0;
    (0..len).map(move |i| {
        let mut u = 0.0;
        for _ in 0..4 {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            u += (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
        x += step * u * 3f64.sqrt();
        x + ramp * i as f64
    })
}

/// Writes (or reuses) a static angle recording; returns its manifest.
fn make_recording(dir: &Path, gyros: usize, samples: usize, dtype: Dtype) -> Result<PathBuf> {
    let name = format!("allan-{gyros}x{samples}-{}", dtype.descr().replace('<', ""));
    let d = dir.join(name);
    let manifest = d.join("manifest.toml");
    if manifest.is_file() {
        return Ok(manifest);
    }
    std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    let path = d.join("data.npy");
    let mut f =
        std::io::BufWriter::new(std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?);
    use std::io::Write as _;
    f.write_all(&npy::header_bytes(
        &format!("'{}'", dtype.descr()),
        &[gyros, samples],
    ))
    .map_err(|e| Error::io(&path, e))?;
    for g in 0..gyros {
        // 1e-4 rad per √sample of white rate noise, a bias of 1e-6 rad/sample.
        for v in walk(samples, g as u64 + 1, 1e-4, 1e-6) {
            let r = match dtype {
                Dtype::F32 => f.write_all(&(v as f32).to_le_bytes()),
                _ => f.write_all(&v.to_le_bytes()),
            };
            r.map_err(|e| Error::io(&path, e))?;
        }
    }
    f.flush().map_err(|e| Error::io(&path, e))?;
    let m = Manifest {
        data: "data.npy".into(),
        layout: Layout::GyroMajor,
        timestamps: None,
        timestamp_tolerance_s: None,
        sample_rate_hz: 100.0,
        quantity: Quantity::Angle,
        unit: Unit::Rad,
        counts_scale: None,
        wrap: false,
        site: None,
        gyro: (0..gyros)
            .map(|g| GyroEntry {
                name: format!("g{g}"),
                rotation_hz: 0.0,
                phase0_deg: 0.0,
            })
            .collect(),
        pair: Vec::new(),
    };
    std::fs::write(&manifest, m.to_toml()).map_err(|e| Error::io(&manifest, e))?;
    Ok(manifest)
}

/// Runs the peer; its stdout's last line is `{"seconds": …}`.
fn peer(script: &Path, npy: &Path, taus: &str) -> std::result::Result<f64, String> {
    let out = Command::new("python3")
        .arg(script)
        .arg(npy)
        .args(["--rate", "100", "--taus", taus])
        .output()
        .map_err(|e| format!("python3: {e}"))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.lines().last().unwrap_or(""))
        .map_err(|e| format!("peer output: {e}: {text}"))?;
    v["seconds"]
        .as_f64()
        .ok_or_else(|| format!("peer output: {text}"))
}

/// Runs the comparison.
pub fn run(o: &AllanBenchOptions) -> Result<AllanBenchReport> {
    let runs = o.runs.max(1);
    let manifest = make_recording(&o.work_dir, o.gyros, o.samples, Dtype::F32)?;
    let rec = Recording::open(&manifest)?;
    crate::memory::populate_read(rec.npy.data_bytes());
    let mut t = Vec::new();
    for _ in 0..runs {
        let s = Instant::now();
        let r = of_recording(&rec, Kind::Oadev, Taus::Octave)?;
        t.push(s.elapsed().as_secs_f64());
        std::hint::black_box(r);
    }
    let octave_spinoff = timing(t);
    let mut peer_error = None;
    let octave_allantools_s = peer(&o.peer, rec.data_path(), "octave")
        .map_err(|e| peer_error = Some(e))
        .ok();

    let all_manifest = make_recording(&o.work_dir, 1, o.all_samples, Dtype::F64)?;
    let all_rec = Recording::open(&all_manifest)?;
    let x = super::series::phase_rad(&all_rec.channel(0)?, 100.0)
        .map_err(|_| Error::Usage("non-finite bench data".into()))?;
    let mut t = Vec::new();
    for _ in 0..runs {
        let s = Instant::now();
        let c = curve(&x, 0.01, Kind::Oadev, Taus::All).map_err(|e| Error::Usage(e.to_string()))?;
        t.push(s.elapsed().as_secs_f64());
        std::hint::black_box(c);
    }
    let all_spinoff = timing(t);
    let all_allantools_s = peer(&o.peer, all_rec.data_path(), "all")
        .map_err(|e| peer_error = Some(e))
        .ok();

    let large_spinoff_s = if o.large_samples > 0 {
        let x: Vec<f64> = walk(o.large_samples, 7, 1e-4, 1e-6).collect();
        let s = Instant::now();
        let c = curve(&x, 0.01, Kind::Oadev, Taus::All).map_err(|e| Error::Usage(e.to_string()))?;
        let el = s.elapsed().as_secs_f64();
        std::hint::black_box(c);
        Some(el)
    } else {
        None
    };
    Ok(AllanBenchReport {
        octave_shape: [o.gyros, o.samples],
        octave_spinoff,
        octave_allantools_s,
        all_samples: o.all_samples,
        all_spinoff,
        all_allantools_s,
        large_samples: o.large_samples,
        large_spinoff_s,
        peer_error,
    })
}
