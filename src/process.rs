//! The pipeline: recording → plans → backend statistics → solve → [`Results`].

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::manifest::Manifest;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Recording;
use crate::solve::{self, PairRow, RevolutionRow, Stat};
use crate::timestamps::{self, TimingReport};

/// Everything a run produces, ready to be written.
#[derive(Clone, Debug)]
pub struct Results {
    /// Gyro names, in manifest order.
    pub gyro_names: Vec<String>,
    /// The plan of each gyro.
    pub plans: Vec<Plan>,
    /// One row per gyro per revolution, gyro-major.
    pub rows: Vec<RevolutionRow>,
    /// One row per pair per matched revolution.
    pub pairs: Vec<PairRow>,
    /// The summary (`summary.json`).
    pub summary: Summary,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// spinoff's version.
    pub spinoff_version: &'static str,
    /// The manifest processed.
    pub manifest_path: PathBuf,
    /// Its data file.
    pub data_path: PathBuf,
    /// The manifest's content.
    pub manifest: Manifest,
    /// FNV-1a 64 of the manifest text, the data file's size and modification
    /// time (hex): identifies the inputs so a re-run can be skipped.
    pub input_identity: String,
    /// Backend that ran.
    pub backend: String,
    /// What exactly ran (SIMD path, adapter).
    pub backend_detail: String,
    /// Why that backend was chosen.
    pub backend_selection: String,
    /// The GPU adapter (name, API, device type, driver) when the gpu backend ran.
    pub adapter: Option<crate::gpu::AdapterSummary>,
    /// Bytes of sample data processed.
    pub bytes_processed: u64,
    /// Wall time of the backend's statistics and their solve into rows
    /// ([`crate::backend::Backend::all_revolution_rows`]; the cpu backend
    /// solves each revolution as it is made), s. Mapping the recording's
    /// pages in ([`crate::memory::populate_read`]) comes before it.
    pub kernel_s: f64,
    /// Wall time of the whole processing (plan, mapping in, kernel, solve,
    /// summaries), s.
    pub wall_s: f64,
    /// `bytes_processed / kernel_s`, GB/s.
    pub kernel_gb_per_s: f64,
    /// Whether the single-gyro tilts carry the Earth correction.
    pub earth_corrected: bool,
    /// The timestamp check, when the manifest names timestamps.
    pub timing: Option<TimingReport>,
    /// Per gyro.
    pub gyros: Vec<GyroSummary>,
    /// Per pair.
    pub pairs: Vec<PairSummary>,
}

/// Per-gyro summary over its complete, valid revolutions.
#[derive(Clone, Debug, Serialize)]
pub struct GyroSummary {
    /// Name.
    pub name: String,
    /// Signed rotation rate, rotations/s.
    pub rotation_hz: f64,
    /// Samples per revolution (may be fractional).
    pub samples_per_revolution: f64,
    /// Whether h or 2h falls between samples (cubic interpolation used).
    pub fractional_lag: bool,
    /// Complete revolutions.
    pub revolutions_complete: usize,
    /// Leading/trailing partial revolutions (reported with `complete = 0`).
    pub revolutions_partial: usize,
    /// Revolutions flagged invalid (non-finite samples, a timing fault or an ill-conditioned fit).
    pub revolutions_invalid: usize,
    /// Revolutions whose windows span a timestamp gap, duplicate or jitter.
    pub revolutions_timing_flagged: usize,
    /// θz (Earth-corrected when a site is given), µrad.
    pub tilt_z_urad: Stat,
    /// θx (Earth-corrected when a site is given), µrad.
    pub tilt_x_urad: Stat,
    /// θz without the Earth correction, µrad.
    pub tilt_z_uncorrected_urad: Stat,
    /// θx without the Earth correction, µrad.
    pub tilt_x_uncorrected_urad: Stat,
    /// Rate offset, °/h.
    pub rate_offset_deg_h: Stat,
    /// Fit residual, µrad.
    pub residual_urad: Stat,
}

/// Per-pair summary over its valid revolutions.
#[derive(Clone, Debug, Serialize)]
pub struct PairSummary {
    /// Forward gyro name.
    pub forward: String,
    /// Reverse gyro name.
    pub reverse: String,
    /// θz, µrad.
    pub tilt_z_urad: Stat,
    /// θx, µrad.
    pub tilt_x_urad: Stat,
    /// ωx, °/h.
    pub omega_x_deg_h: Stat,
    /// ωz, °/h.
    pub omega_z_deg_h: Stat,
    /// Latitude from the mean ωz, deg.
    pub latitude_deg: f64,
    /// Azimuth candidates α and 180° − α from the mean ωx, deg.
    pub azimuth_candidates_deg: [f64; 2],
}

/// Plans every gyro of `recording`, refusing gyros with no complete revolution.
pub fn plan_recording(recording: &Recording) -> Result<Vec<Plan>> {
    let m = &recording.manifest;
    m.gyro
        .iter()
        .map(|g| {
            if g.rotation_hz == 0.0 {
                return Err(Error::Manifest {
                    path: recording.manifest_path.clone(),
                    reason: format!(
                        "gyro `{}`: `rotation_hz` must be a non-zero rate for `process` (rotations per second, signed), got 0: a static gyro has no revolutions (its Allan deviation: `spinoff allan`)",
                        g.name
                    ),
                });
            }
            let plan = Plan::new(g, m.sample_rate_hz, recording.samples_per_gyro, m.quantity)
                .map_err(|e| Error::recording(&recording.manifest_path, format!("gyro `{}`: {e}", g.name)))?;
            if plan.complete_revolutions() == 0 {
                let have = recording.samples_per_gyro as f64 / m.sample_rate_hz;
                let need = 2.0 / g.rotation_hz.abs();
                return Err(Error::recording(
                    recording.data_path(),
                    format!(
                        "gyro `{}`: no complete revolution: the recording holds {} samples ({have:.3} s) but one revolution of the second difference needs at least {need:.3} s (two rotation periods at {} rotations/s)",
                        g.name, recording.samples_per_gyro, g.rotation_hz
                    ),
                ));
            }
            Ok(plan)
        })
        .collect()
}

/// Processes a recording with `engine`.
pub fn process(
    recording: &Recording,
    engine: &Engine,
    selection: &str,
    progress: &Progress,
) -> Result<Results> {
    let wall = Instant::now();
    let m = &recording.manifest;
    let plans = plan_recording(recording)?;
    let channels = (0..recording.gyros())
        .map(|g| recording.channel(g))
        .collect::<Result<Vec<_>>>()?;
    let backend = engine.backend();
    crate::memory::populate_read(recording.npy.data_bytes());
    let kernel = Instant::now();
    let site = m.site.as_ref();
    let (mut rows, per_gyro) = backend.all_revolution_rows(&channels, &plans, site, progress)?;
    let kernel_s = kernel.elapsed().as_secs_f64();
    progress.finish();

    let mut timing = match &m.timestamps {
        Some(t) => {
            let path = recording
                .manifest_path
                .parent()
                .unwrap_or(std::path::Path::new("."))
                .join(t);
            Some(timestamps::check(
                &path,
                recording.samples_per_gyro,
                m.sample_rate_hz,
                m.timestamp_tolerance_s,
            )?)
        }
        None => None,
    };
    if let Some(t) = timing.as_mut() {
        for (plan, range) in plans.iter().zip(&per_gyro) {
            for (row, rev) in rows[range.clone()].iter_mut().zip(&plan.revolutions) {
                if t.spans_bad_interval(rev.footprint.0, rev.footprint.1) {
                    row.flag_timing();
                    t.revolutions_flagged += 1;
                }
            }
        }
    }
    let index_of = |name: &str| m.gyro.iter().position(|g| g.name == name);
    let mut pairs = Vec::new();
    let mut pair_summaries = Vec::new();
    for (p, entry) in m.pair.iter().enumerate() {
        // Manifest::validate guarantees both names exist.
        let (Some(f), Some(r)) = (index_of(&entry.forward), index_of(&entry.reverse)) else {
            return Err(Error::recording(
                &recording.manifest_path,
                format!("pair {p}: unknown gyro"),
            ));
        };
        let prs = solve::pair_rows(
            p as u32,
            (&plans[f], &rows[per_gyro[f].clone()]),
            (&plans[r], &rows[per_gyro[r].clone()]),
        );
        let [tilt_z, tilt_x, omega_x, omega_z] = solve::column_stats(
            &prs,
            |r| r.valid,
            |r| {
                [
                    r.tilt_z_urad,
                    r.tilt_x_urad,
                    r.omega_x_deg_h,
                    r.omega_z_deg_h,
                ]
            },
        );
        let lat = crate::earth::latitude_deg(omega_z.mean / crate::earth::RAD_S_TO_DEG_H);
        pair_summaries.push(PairSummary {
            forward: entry.forward.clone(),
            reverse: entry.reverse.clone(),
            tilt_z_urad: tilt_z,
            tilt_x_urad: tilt_x,
            omega_x_deg_h: omega_x,
            omega_z_deg_h: omega_z,
            latitude_deg: lat,
            azimuth_candidates_deg: crate::earth::azimuth_candidates_deg(
                omega_x.mean / crate::earth::RAD_S_TO_DEG_H,
                lat,
            ),
        });
        pairs.extend(prs);
    }

    let gyros = m
        .gyro
        .par_iter()
        .zip(&plans)
        .zip(&per_gyro)
        .map(|((g, plan), range)| gyro_summary(g, plan, &rows[range.clone()]))
        .collect();

    let bytes_processed: u64 = channels.iter().map(|c| c.bytes()).sum();
    let summary = Summary {
        spinoff_version: env!("CARGO_PKG_VERSION"),
        manifest_path: recording.manifest_path.clone(),
        data_path: recording.data_path().to_path_buf(),
        manifest: m.clone(),
        input_identity: input_identity(recording)?,
        backend: backend.name().to_string(),
        backend_detail: backend.describe(),
        backend_selection: selection.to_string(),
        adapter: backend.adapter(),
        bytes_processed,
        kernel_s,
        wall_s: wall.elapsed().as_secs_f64(),
        kernel_gb_per_s: bytes_processed as f64 / kernel_s.max(1e-12) / 1e9,
        earth_corrected: site.is_some(),
        timing,
        gyros,
        pairs: pair_summaries,
    };
    Ok(Results {
        gyro_names: m.gyro.iter().map(|g| g.name.clone()).collect(),
        plans,
        rows,
        pairs,
        summary,
    })
}

/// One gyro's summary over its rows.
fn gyro_summary(g: &crate::manifest::GyroEntry, plan: &Plan, rs: &[RevolutionRow]) -> GyroSummary {
    let [tz, tx, tzu, txu, rate, residual] = solve::column_stats(
        rs,
        |r| r.complete && r.valid,
        |r| {
            [
                r.tilt_z_urad,
                r.tilt_x_urad,
                r.tilt_z_uncorrected_urad,
                r.tilt_x_uncorrected_urad,
                r.rate_offset_deg_h,
                r.residual_urad,
            ]
        },
    );
    let (mut complete, mut invalid, mut timing_flagged) = (0, 0, 0);
    for r in rs {
        complete += usize::from(r.complete);
        invalid += usize::from(!r.valid);
        timing_flagged += usize::from(!r.timing_ok);
    }
    GyroSummary {
        name: g.name.clone(),
        rotation_hz: g.rotation_hz,
        samples_per_revolution: plan.samples_per_revolution,
        fractional_lag: plan.half.is_fractional() || plan.full.is_fractional(),
        revolutions_complete: complete,
        revolutions_partial: rs.len() - complete,
        revolutions_invalid: invalid,
        revolutions_timing_flagged: timing_flagged,
        tilt_z_urad: tz,
        tilt_x_urad: tx,
        tilt_z_uncorrected_urad: tzu,
        tilt_x_uncorrected_urad: txu,
        rate_offset_deg_h: rate,
        residual_urad: residual,
    }
}

/// FNV-1a 64 over the manifest text and the data file's size and mtime.
fn input_identity(recording: &Recording) -> Result<String> {
    let text = std::fs::read(&recording.manifest_path)
        .map_err(|e| Error::io(&recording.manifest_path, e))?;
    let meta = std::fs::metadata(recording.data_path())
        .map_err(|e| Error::io(recording.data_path(), e))?;
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let mut h = Fnv64::new();
    h.write(&text);
    h.write(&meta.len().to_le_bytes());
    h.write(&mtime.to_le_bytes());
    Ok(format!("{:016x}", h.0))
}

/// FNV-1a, 64 bits: an identity, not a cryptographic hash.
pub struct Fnv64(pub u64);

impl Fnv64 {
    /// The FNV-1a offset basis.
    pub fn new() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

impl Default for Fnv64 {
    fn default() -> Self {
        Self::new()
    }
}
