//! The pipeline: recording → plans → backend statistics → solve → [`Results`].

use std::ops::Range;
use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::identity;
pub use crate::identity::Fnv64;
use crate::manifest::Manifest;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Recording;
use crate::solve::{self, PairRow, RevolutionRow, Stat};
use crate::timestamps::{self, TimingReport};
use crate::uncertainty;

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
    /// FNV-1a 64 of the manifest text and each input file's size and
    /// modification time, the data file's and, when the manifest names one,
    /// the timestamps file's (hex; [`identity::fnv1a64`]).
    pub input_identity: String,
    /// Backend that ran.
    pub backend: String,
    /// What exactly ran (SIMD path, adapter).
    pub backend_detail: String,
    /// Why that backend was chosen.
    pub backend_selection: String,
    /// The GPU adapter (name, API, device type, driver) when the gpu backend ran.
    pub adapter: Option<crate::backend::gpu::AdapterSummary>,
    /// Bytes of sample data processed.
    pub bytes_processed: u64,
    /// Wall time of the backend's statistics and their solve into rows
    /// ([`crate::solve::solve_all`]: each revolution is solved as the
    /// backend streams its statistics), s. Mapping the recording's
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
    /// Signed rotation rate, rotations/s (the manifest's nominal one).
    pub rotation_hz: f64,
    /// The measured phase and timing convention, when the manifest has a
    /// `[phase]` channel, a `latency_s` or interval-averaged rate.
    pub phase: Option<crate::measured_phase::PhaseReport>,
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
    /// The frame's rate about x (Earth removed when a site is given), °/h.
    pub frame_rate_x_deg_h: Stat,
    /// The frame's rate about z, °/h.
    pub frame_rate_z_deg_h: Stat,
    /// The orientation change about x over the run (the last row's attitude), µrad.
    pub attitude_x_urad: f64,
    /// The orientation change about z over the run, µrad.
    pub attitude_z_urad: f64,
    /// 1σ of `attitude_x_urad`, µrad.
    pub attitude_x_sigma_urad: f64,
    /// 1σ of `attitude_z_urad`, µrad.
    pub attitude_z_sigma_urad: f64,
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
    /// The frame's rate about x, less the Earth rate when a site is given, °/h.
    pub frame_rate_x_deg_h: Stat,
    /// The frame's rate about z, less the Earth rate when a site is given, °/h.
    pub frame_rate_z_deg_h: Stat,
    /// Latitude and azimuth from the mean ωx, ωz, with 1σ.
    pub north: North,
}

/// Plans every gyro of `recording`, refusing gyros with no complete revolution.
pub fn plan_recording(recording: &Recording) -> Result<Vec<Plan>> {
    let m = &recording.manifest;
    m.gyro
        .iter()
        .zip(&recording.phases)
        .map(|(g, phase)| {
            if g.rotation_hz == 0.0 {
                return Err(Error::Manifest {
                    path: recording.manifest_path.clone(),
                    reason: format!(
                        "gyro `{}`: `rotation_hz` must be a non-zero rate for `process` (rotations per second, signed), got 0: a static gyro has no revolutions (its Allan deviation: `spinoff allan`)",
                        g.name
                    ),
                });
            }
            // The measured mean rate and phase when the manifest has `[phase]`.
            let plan = Plan::new(&phase.plan_entry(g), m.sample_rate_hz, recording.samples_per_gyro, m.quantity)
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
    let info = backend.info();
    crate::memory::populate_read(recording.npy.data_bytes());
    let kernel = Instant::now();
    let site = m.site.as_ref();
    let (mut rows, per_gyro) = solve::solve_all_with(
        backend,
        &channels,
        &plans,
        &recording.phases,
        site,
        progress,
    )?;
    let kernel_s = kernel.elapsed().as_secs_f64();
    progress.finish();

    let mut timing = timing_check(recording)?;
    if let Some(t) = timing.as_mut() {
        for (plan, range) in plans.iter().zip(&per_gyro) {
            for (row, rev) in rows[range.clone()].iter_mut().zip(plan.revolutions()) {
                if t.spans_bad_interval(rev.footprint.0, rev.footprint.1) {
                    row.flag_timing();
                    t.revolutions_flagged += 1;
                }
            }
        }
    }
    // The σ and attitude columns need each gyro's neighbouring revolutions
    // (and the validity the timing check decided).
    let gathered: Vec<GyroGathered> = {
        let mut rest: &mut [RevolutionRow] = &mut rows;
        let mut parts = Vec::with_capacity(per_gyro.len());
        for range in &per_gyro {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(range.len());
            parts.push(head);
            rest = tail;
        }
        // Each gyro's summary columns are gathered in the same pass.
        parts
            .into_par_iter()
            .zip(&plans)
            .map(|(part, plan)| {
                let mut gather = GyroGather::new(part.len());
                uncertainty::annotate_gyro_visiting(part, plan, |r| gather.push(r));
                // (finished here, so that the next gyro of this thread reuses
                // the gathered columns' memory)
                gather.finish()
            })
            .collect()
    };
    let members = pair_members(recording)?;
    // The pairs in parallel, each with its summary; then one table, in
    // pair order.
    let per_pair: Vec<(Vec<PairRow>, PairSummary)> = m
        .pair
        .par_iter()
        .zip(&members)
        .enumerate()
        .map(|(p, (entry, &(f, r)))| {
            let prs = solve::pair_rows(
                p as u32,
                (&plans[f], &rows[per_gyro[f].clone()]),
                (&plans[r], &rows[per_gyro[r].clone()]),
                site,
            );
            let summary = pair_summary(entry, &prs);
            (prs, summary)
        })
        .collect();
    let mut pairs = crate::memory::large_vec(per_pair.iter().map(|(prs, _)| prs.len()).sum());
    let mut pair_summaries = Vec::with_capacity(per_pair.len());
    for (prs, summary) in per_pair {
        pairs.extend(prs);
        pair_summaries.push(summary);
    }

    let gyros = m
        .gyro
        .par_iter()
        .zip(&plans)
        .zip(&per_gyro)
        .zip(&recording.phases)
        .zip(&gathered)
        .map(|((((g, plan), range), phase), gathered)| {
            let mut s = gyro_summary(g, plan, &rows[range.clone()], gathered);
            s.phase = (!phase.is_nominal()).then(|| phase.report(g.rotation_hz));
            s
        })
        .collect();

    let bytes_processed: u64 = channels.iter().map(|c| c.bytes()).sum();
    let summary = Summary {
        spinoff_version: env!("CARGO_PKG_VERSION"),
        manifest_path: recording.manifest_path.clone(),
        data_path: recording.data_path().to_path_buf(),
        manifest: m.clone(),
        input_identity: input_identity(recording)?,
        backend: backend.name().to_string(),
        backend_detail: info.detail,
        backend_selection: selection.to_string(),
        adapter: info.adapter,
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

/// The timestamp check of `recording`, when its manifest names timestamps.
pub(crate) fn timing_check(recording: &Recording) -> Result<Option<TimingReport>> {
    let m = &recording.manifest;
    let Some(t) = &m.timestamps else {
        return Ok(None);
    };
    let path = recording
        .manifest_path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(t);
    timestamps::check(
        &path,
        recording.samples_per_gyro,
        m.sample_rate_hz,
        m.timestamp_tolerance_s,
    )
    .map(Some)
}

/// Each pair's forward and reverse gyro indices, in manifest order.
pub(crate) fn pair_members(recording: &Recording) -> Result<Vec<(usize, usize)>> {
    let m = &recording.manifest;
    let index_of = |name: &str| m.gyro.iter().position(|g| g.name == name);
    m.pair
        .iter()
        .enumerate()
        .map(
            |(p, entry)| match (index_of(&entry.forward), index_of(&entry.reverse)) {
                (Some(f), Some(r)) => Ok((f, r)),
                // Manifest::validate guarantees both names exist.
                _ => Err(Error::recording(
                    &recording.manifest_path,
                    format!("pair {p}: unknown gyro"),
                )),
            },
        )
        .collect()
}

/// Each gyro's range of `rows` (gyros `0..gyros`) when the rows are
/// gyro-major — their `gyro` never decreases, as [`process`] makes them —
/// and `None` otherwise (then a caller filters the table by gyro).
pub fn gyro_ranges(rows: &[RevolutionRow], gyros: usize) -> Option<Vec<Range<usize>>> {
    GyroScan::of(rows).ranges(rows, gyros)
}

/// One parallel pass over a table's `gyro` column: its largest value and
/// whether it never decreases.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct GyroScan {
    /// The largest gyro index (`None` for no rows).
    pub max: Option<u32>,
    /// Whether the rows are gyro-major.
    pub gyro_major: bool,
}

impl GyroScan {
    pub(crate) fn of(rows: &[RevolutionRow]) -> GyroScan {
        GyroScan::and_first(rows, |_| false).0
    }

    /// [`GyroScan::of`], and in the same pass the index of the first row
    /// that `find` accepts.
    pub(crate) fn and_first(
        rows: &[RevolutionRow],
        find: impl Fn(&RevolutionRow) -> bool + Sync,
    ) -> (GyroScan, Option<usize>) {
        const CHUNK: usize = 1 << 14;
        // Per chunk: first, last, largest gyro, whether it never decreases,
        // and the first row `find` accepts.
        let chunks: Vec<(u32, u32, u32, bool, Option<usize>)> = rows
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(i, c)| {
                let sorted = c.windows(2).all(|w| w[0].gyro <= w[1].gyro);
                let max = c.iter().map(|r| r.gyro).max().unwrap_or(0);
                let found = c.iter().position(&find).map(|k| i * CHUNK + k);
                (c[0].gyro, c[c.len() - 1].gyro, max, sorted, found)
            })
            .collect();
        let scan = GyroScan {
            max: chunks.iter().map(|c| c.2).max(),
            gyro_major: chunks.iter().all(|c| c.3) && chunks.windows(2).all(|w| w[0].1 <= w[1].0),
        };
        (scan, chunks.iter().find_map(|c| c.4))
    }

    /// Each gyro's range (`gyros` of them) when the rows are gyro-major.
    pub(crate) fn ranges(&self, rows: &[RevolutionRow], gyros: usize) -> Option<Vec<Range<usize>>> {
        self.gyro_major.then(|| {
            (0..gyros)
                .map(|g| {
                    let g = u32::try_from(g).unwrap_or(u32::MAX);
                    rows.partition_point(|r| r.gyro < g)..rows.partition_point(|r| r.gyro <= g)
                })
                .collect()
        })
    }
}

/// One pair's summary over its rows, with the north finding.
fn pair_summary(entry: &crate::manifest::PairEntry, prs: &[PairRow]) -> PairSummary {
    let [tilt_z, tilt_x, omega_x, omega_z, frame_x, frame_z] = solve::column_stats(
        prs,
        |r| r.valid,
        |r| {
            [
                r.tilt_z_urad,
                r.tilt_x_urad,
                r.omega_x_deg_h,
                r.omega_z_deg_h,
                r.frame_rate_x_deg_h,
                r.frame_rate_z_deg_h,
            ]
        },
    );
    PairSummary {
        forward: entry.forward.clone(),
        reverse: entry.reverse.clone(),
        tilt_z_urad: tilt_z,
        tilt_x_urad: tilt_x,
        omega_x_deg_h: omega_x,
        omega_z_deg_h: omega_z,
        frame_rate_x_deg_h: frame_x,
        frame_rate_z_deg_h: frame_z,
        north: North::from_rates(&omega_x, &omega_z),
    }
}

/// North finding from a pair's mean non-co-rotating rates (METHOD §5), with
/// 1σ propagated from their standard errors (correlation between
/// revolutions included).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct North {
    /// Latitude λ = asin(ωz/ωe), deg.
    pub latitude_deg: f64,
    /// 1σ of the latitude, deg.
    pub latitude_sigma_deg: f64,
    /// The azimuth candidates α and 180° − α of the spin axis (+y),
    /// clockwise from north, deg: one run cannot tell them apart.
    pub azimuth_candidates_deg: [f64; 2],
    /// 1σ of either candidate, deg.
    pub azimuth_sigma_deg: f64,
}

impl North {
    /// From the mean ωx, ωz (°/h) and their standard errors.
    pub fn from_rates(omega_x: &Stat, omega_z: &Stat) -> North {
        let to_rad = 1.0 / crate::earth::RAD_S_TO_DEG_H;
        let (wx, wz) = (omega_x.mean * to_rad, omega_z.mean * to_rad);
        let (sx, sz) = (omega_x.sem * to_rad, omega_z.sem * to_rad);
        let we = crate::earth::OMEGA_EARTH_RAD_S;
        let lat = crate::earth::latitude_deg(wz);
        let azimuth_candidates_deg = crate::earth::azimuth_candidates_deg(wx, lat);
        let (lat_r, az_r) = (lat.to_radians(), azimuth_candidates_deg[0].to_radians());
        // λ = asin(ωz/ωe): dλ/dωz = 1/(ωe cos λ). sin α = −ωx/(ωe cos λ):
        // dα/dωx = −1/(ωe cos λ cos α), dα/dλ = tan α tan λ.
        let dlat = 1.0 / (we * lat_r.cos());
        let latitude_sigma_deg = (sz * dlat).to_degrees();
        let da_dx = 1.0 / (we * lat_r.cos() * az_r.cos());
        let da_dlat = az_r.tan() * lat_r.tan();
        let azimuth_sigma_deg = ((sx * da_dx).powi(2) + (da_dlat * dlat * sz).powi(2))
            .sqrt()
            .to_degrees();
        North {
            latitude_deg: lat,
            latitude_sigma_deg,
            azimuth_candidates_deg,
            azimuth_sigma_deg,
        }
    }
}

/// What one gyro's summary needs of each of its rows, gathered in one pass
/// (the annotation's: [`uncertainty::annotate_gyro_visiting`]).
struct GyroGather {
    /// frame rates x, z, tilts z, x, uncorrected tilts z, x, rate offset,
    /// residual of the complete, valid rows.
    columns: solve::ColumnGather<8>,
    complete: usize,
    invalid: usize,
    timing_flagged: usize,
}

impl GyroGather {
    fn new(rows: usize) -> GyroGather {
        GyroGather {
            columns: solve::ColumnGather::with_capacity(rows),
            complete: 0,
            invalid: 0,
            timing_flagged: 0,
        }
    }

    #[inline]
    fn push(&mut self, r: &RevolutionRow) {
        self.complete += usize::from(r.complete);
        self.invalid += usize::from(!r.valid);
        self.timing_flagged += usize::from(!r.timing_ok);
        if r.complete && r.valid {
            self.columns.push([
                r.frame_rate_x_deg_h,
                r.frame_rate_z_deg_h,
                r.tilt_z_urad,
                r.tilt_x_urad,
                r.tilt_z_uncorrected_urad,
                r.tilt_x_uncorrected_urad,
                r.rate_offset_deg_h,
                r.residual_urad,
            ]);
        }
    }
}

/// What [`GyroGather`] found: the columns' statistics and the counts.
struct GyroGathered {
    columns: [Stat; 8],
    complete: usize,
    invalid: usize,
    timing_flagged: usize,
}

impl GyroGather {
    fn finish(self) -> GyroGathered {
        GyroGathered {
            columns: self.columns.finish(),
            complete: self.complete,
            invalid: self.invalid,
            timing_flagged: self.timing_flagged,
        }
    }
}

/// One gyro's summary over its rows `rs`, from what was gathered of them.
fn gyro_summary(
    g: &crate::manifest::GyroEntry,
    plan: &Plan,
    rs: &[RevolutionRow],
    gathered: &GyroGathered,
) -> GyroSummary {
    let [fx, fz, tz, tx, tzu, txu, rate, residual] = gathered.columns;
    let last = rs.iter().rev().find(|r| r.attitude_x_urad.is_finite());
    GyroSummary {
        name: g.name.clone(),
        rotation_hz: g.rotation_hz,
        phase: None,
        samples_per_revolution: plan.samples_per_revolution(),
        fractional_lag: plan.half().is_fractional() || plan.full().is_fractional(),
        revolutions_complete: gathered.complete,
        revolutions_partial: rs.len() - gathered.complete,
        revolutions_invalid: gathered.invalid,
        revolutions_timing_flagged: gathered.timing_flagged,
        frame_rate_x_deg_h: fx,
        frame_rate_z_deg_h: fz,
        attitude_x_urad: last.map_or(f64::NAN, |r| r.attitude_x_urad),
        attitude_z_urad: last.map_or(f64::NAN, |r| r.attitude_z_urad),
        attitude_x_sigma_urad: last.map_or(f64::NAN, |r| r.attitude_x_sigma_urad),
        attitude_z_sigma_urad: last.map_or(f64::NAN, |r| r.attitude_z_sigma_urad),
        tilt_z_urad: tz,
        tilt_x_urad: tx,
        tilt_z_uncorrected_urad: tzu,
        tilt_x_uncorrected_urad: txu,
        rate_offset_deg_h: rate,
        residual_urad: residual,
    }
}

/// `summary.json`'s `input_identity`: the manifest's bytes and its input
/// files (data, and timestamps and the phase channel when named) hashed by [`identity::fnv1a64`].
pub(crate) fn input_identity(recording: &Recording) -> Result<String> {
    let text = std::fs::read(&recording.manifest_path)
        .map_err(|e| Error::io(&recording.manifest_path, e))?;
    let phase = recording.timing.phase.as_ref().map(|p| p.data.as_path());
    let inputs: Vec<_> =
        identity::input_files(&recording.manifest_path, &recording.manifest, phase)?
            .into_iter()
            .map(|(file, _)| file)
            .collect();
    Ok(identity::fnv1a64(&text, &inputs))
}
