//! `process` of a long recording window by window, each window's rows
//! written to their files and dropped (issue 14 item 5): memory bounded by
//! a window, not the recording.
//!
//! [`process_to`] cuts every gyro's revolutions into windows of about
//! [`Windowing::rows`] rows of all gyros over the same span of time, and
//! for each window: the backend's statistics of those revolutions only
//! ([`Plan::window`]) → rows → timing flags → σ and attitude
//! ([`GyroStream`], state carried across windows) → pair rows (forward and
//! reverse rows held until their match arrives) and their attitude
//! ([`AttitudeStream`]) → the rows' records written at their places in
//! `revolutions.npy` and `pairs.npy` (gyro-major and pair-major, as
//! [`super::write_results`] writes them: positioned writes, the row counts
//! known from the plans) → the summaries' sums taken in row order and the
//! values their second pass, the Allan series and the plot need spilled to
//! a scratch file in the results' temporary folder (72 bytes per complete,
//! valid revolution, 56 per valid pair row), read back in bounded chunks
//! once every window is done. The files are byte for byte the ones
//! [`super::write_results`] writes from [`crate::process::process`]'s
//! [`Results`](crate::process::Results) (`tests/io/stream.rs`):
//! - windows are cut only where the backend itself cuts its work (the
//!   parts it asks its sink for): the cpu kernels' spans and the solve's
//!   cached rotation then start where they start in a whole run;
//! - the lean row is written unless a row does not fit it; then the run is
//!   redone with the full row (a row the lean form cannot hold is rare: a
//!   rate over 10⁴ µrad of tilt equivalent);
//! - the summaries' means are the same sums in the same order, their
//!   second pass reads the spilled values in the same order.
//!
//! One window holds everything when the recording is small, the backend
//! runs each gyro as one part (the reference, the gpu), `--csv` asks for a
//! row CSV past the row limit, or a row CSV is written by default (at most
//! [`super::CSV_ROW_LIMIT`] rows): then it is `process` + `write_results`,
//! as before.

use std::fs::File;
use std::io;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use super::table::{self, Format, Record};
use super::{AtomicDir, OutputOptions, Outputs, Written};
use crate::allan::revolutions::{self as allan_revs, RunTracker};
use crate::backend::Engine;
use crate::backend::sink::{StatsSink, StatsWriter};
use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::process::{self, GyroSummary, North, PairSummary, Summary};
use crate::progress::Progress;
use crate::recording::{Channel, Recording};
use crate::solve::{self, PairRow, RevolutionRow, RowMaker, Stat};
use crate::uncertainty::{AttitudeStream, GyroStream, neighbour_correlation};

/// How a recording is cut into windows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Windowing {
    /// Rows of all gyros a window holds, about (a window ends at the first
    /// place the backend cuts its work after this many).
    pub rows: usize,
    /// Cut anywhere, not only where the backend cuts its work: exact only
    /// for a backend that computes each revolution on its own (the
    /// reference); for tests, which need many windows in a small recording.
    pub anywhere: bool,
}

impl Default for Windowing {
    fn default() -> Self {
        Windowing {
            // 64 MiB of rows.
            rows: (64 << 20) / std::mem::size_of::<RevolutionRow>(),
            anywhere: false,
        }
    }
}

/// Processes `recording` with `engine` into the results folder `out_dir`
/// (as `process` then [`super::write_results`], with memory bounded by a
/// window of rows: module docs); returns the summary and what was written.
pub fn process_to(
    recording: &Recording,
    engine: &Engine,
    selection: &str,
    progress: &Progress,
    out_dir: &Path,
    opts: &OutputOptions,
) -> Result<(Summary, Written)> {
    let mut windowing = Windowing::default();
    // A smaller window, for checks of the windows' edges on small
    // recordings (`scripts/outputs_identical.sh`).
    if let Some(rows) = std::env::var("SPINOFF_WINDOW_ROWS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        windowing.rows = rows.max(1);
    }
    process_to_with(
        recording, engine, selection, progress, out_dir, opts, &windowing,
    )
}

/// [`process_to`] with the windows cut as `windowing` says.
pub fn process_to_with(
    recording: &Recording,
    engine: &Engine,
    selection: &str,
    progress: &Progress,
    out_dir: &Path,
    opts: &OutputOptions,
    windowing: &Windowing,
) -> Result<(Summary, Written)> {
    let plans = process::plan_recording(recording)?;
    let channels = (0..recording.gyros())
        .map(|g| recording.channel(g))
        .collect::<Result<Vec<_>>>()?;
    let total_rows: usize = plans.iter().map(|p| p.revolutions().len()).sum();
    let windows = windows(engine, &channels, &plans, windowing);
    let row_csv = opts.revolutions_csv && (opts.csv_always || total_rows <= opts.csv_row_limit);
    if windows.len() <= 1 || row_csv {
        let results = process::process(recording, engine, selection, progress)?;
        let written = super::write_results(&results, out_dir, opts)?;
        return Ok((results.summary, written));
    }
    crate::memory::populate_read(recording.npy.data_bytes());
    let hidden = Progress::hidden();
    let mut run = Run {
        recording,
        engine,
        selection,
        progress,
        out_dir,
        opts,
        plans: &plans,
        channels: &channels,
        windows: &windows,
    };
    match run.once(Formats::default())? {
        Pass::Done(done) => Ok(*done),
        // A row the lean form cannot hold: the whole run again, full rows
        // where needed (the notes say which row).
        Pass::Unfit(unfit) => {
            run.progress = &hidden;
            match run.once(unfit)? {
                Pass::Done(done) => Ok(*done),
                Pass::Unfit(_) => Err(Error::Backend(
                    "the full rows were refused as not fitting the lean row".into(),
                )),
            }
        }
    }
}

/// How many windows [`process_to_with`] cuts `recording` into with
/// `engine` and `windowing` (1: it runs as `process` + `write_results`).
pub fn window_count(
    recording: &Recording,
    engine: &Engine,
    windowing: &Windowing,
) -> Result<usize> {
    let plans = process::plan_recording(recording)?;
    let channels = (0..recording.gyros())
        .map(|g| recording.channel(g))
        .collect::<Result<Vec<_>>>()?;
    Ok(windows(engine, &channels, &plans, windowing).len())
}

/// Which rows each `.npy` holds, and when full, the first row that made it so.
#[derive(Clone, Copy, Debug, Default)]
struct Formats {
    revolutions: Option<usize>,
    pairs: Option<usize>,
    /// Set when a pass found an unfit row: the next writes full rows.
    forced: bool,
}

enum Pass {
    Done(Box<(Summary, Written)>),
    Unfit(Formats),
}

/// Each gyro's revolution ranges, window by window (module docs).
fn windows(
    engine: &Engine,
    channels: &[Channel<'_>],
    plans: &[Plan],
    windowing: &Windowing,
) -> Vec<Vec<std::ops::Range<usize>>> {
    let lens: Vec<usize> = plans.iter().map(|p| p.revolutions().len()).collect();
    // Where the backend cuts each gyro's revolutions (its parts' ends).
    let cuts: Vec<Vec<usize>> = if windowing.anywhere {
        lens.iter().map(|&n| (1..=n).collect()).collect()
    } else if engine.backend().name() != "cpu" {
        // The reference and the gpu run each gyro as one part (and the gpu
        // would compute everything before asking): one window.
        lens.iter().map(|&n| vec![n]).collect()
    } else {
        let mut probe = Probe::default();
        let _ = engine
            .backend()
            .stream(channels, plans, &mut probe, &Progress::hidden());
        let mut cuts = vec![Vec::new(); plans.len()];
        let mut at = vec![0usize; plans.len()];
        for &(g, n) in &probe.parts {
            if let (Some(a), Some(c)) = (at.get_mut(g), cuts.get_mut(g))
                && n > 0
            {
                *a += n;
                c.push(*a);
            }
        }
        // A backend that never asked (an error before): one window.
        for (c, &n) in cuts.iter_mut().zip(&lens) {
            if c.last() != Some(&n) {
                *c = vec![n];
            }
        }
        cuts
    };
    // Rows per sample of all gyros, for the windows' span of time.
    let per_sample: f64 = plans.iter().map(|p| 1.0 / p.samples_per_revolution()).sum();
    let span = (windowing.rows.max(1) as f64 / per_sample.max(1e-300)).max(1.0);
    let mut out = Vec::new();
    let mut from = vec![0usize; plans.len()];
    let mut w = 1u64;
    while from.iter().zip(&lens).any(|(f, n)| f < n) {
        let t = (w as f64 * span).min(usize::MAX as f64 / 2.0) as usize;
        let window: Vec<std::ops::Range<usize>> = plans
            .iter()
            .zip(&cuts)
            .zip(&mut from)
            .map(|((p, c), f)| {
                let want = p.revolutions().first_starting_at(t).max(*f);
                // The first cut at or after `want` (the last cut is the end).
                let end = c[c.partition_point(|&x| x < want).min(c.len() - 1)];
                let end = if want == *f { *f } else { end };
                let r = *f..end.max(*f);
                *f = r.end;
                r
            })
            .collect();
        if window.iter().any(|r| !r.is_empty()) {
            out.push(window);
        }
        w += 1;
    }
    out
}

/// The sink of a window: each part's rows solved into a buffer of its own
/// ([`RowMaker`], cloned per part as [`crate::backend::sink::Table`] does),
/// the buffers kept from window to window.
struct RowSink<'m> {
    makers: &'m [RowMaker<'m>],
    pool: Vec<Vec<RevolutionRow>>,
    /// The parts of the last `writers` call: (gyro, revolutions).
    parts: Vec<(usize, usize)>,
}

impl StatsSink for RowSink<'_> {
    fn writers(&mut self, parts: &[(usize, usize)]) -> Result<Vec<Box<dyn StatsWriter + '_>>> {
        let makers = self.makers;
        if let Some(&(g, _)) = parts.iter().find(|(g, _)| *g >= makers.len()) {
            return Err(Error::Backend(format!(
                "a part names gyro {g} of {}",
                makers.len()
            )));
        }
        self.parts = parts.to_vec();
        if self.pool.len() < parts.len() {
            self.pool.resize_with(parts.len(), Vec::new);
        }
        Ok(self
            .pool
            .iter_mut()
            .zip(parts)
            .map(|(rows, &(g, n))| {
                rows.clear();
                rows.reserve(n);
                Box::new(PartWriter {
                    rows,
                    maker: makers[g],
                }) as Box<dyn StatsWriter + '_>
            })
            .collect())
    }
}

/// One part's writer: its rows, in order.
struct PartWriter<'a, 'm> {
    rows: &'a mut Vec<RevolutionRow>,
    maker: RowMaker<'m>,
}

impl StatsWriter for PartWriter<'_, '_> {
    #[inline]
    fn push(&mut self, revolution: &crate::plan::Revolution, stats: &crate::stats::RevStats) {
        self.rows.push(self.maker.row(revolution, stats));
    }
}

/// A sink that only notes the parts a backend asks for, then refuses them.
#[derive(Default)]
struct Probe {
    parts: Vec<(usize, usize)>,
}

impl StatsSink for Probe {
    fn writers(&mut self, parts: &[(usize, usize)]) -> Result<Vec<Box<dyn StatsWriter + '_>>> {
        self.parts = parts.to_vec();
        Err(Error::Backend("(the parts were only noted)".into()))
    }
}

/// One pass over the windows.
struct Run<'a> {
    recording: &'a Recording,
    engine: &'a Engine,
    selection: &'a str,
    progress: &'a Progress,
    out_dir: &'a Path,
    opts: &'a OutputOptions,
    plans: &'a [Plan],
    channels: &'a [Channel<'a>],
    windows: &'a [Vec<std::ops::Range<usize>>],
}

/// Values of a complete, valid revolution spilled for the second passes:
/// `mid_s` and the summary's columns.
const GYRO_SPILL: usize = 9;
/// Of a valid pair row: `time_s` and the summary's columns.
const PAIR_SPILL: usize = 7;

/// A file of fixed records of f64, each gyro's (pair's) in a region of its own.
struct Spill {
    file: File,
    width: usize,
    regions: Vec<Region>,
}

/// One gyro's (pair's) part of a [`Spill`]: written in order, by one thread.
struct Region {
    /// The region's first record.
    base: u64,
    /// Records written.
    count: usize,
    /// Records waiting (written once a chunk is full).
    pending: Vec<f64>,
}

/// Records a spill region buffers before writing.
const SPILL_CHUNK: usize = 4096;

impl Region {
    fn push(&mut self, file: &File, values: &[f64]) -> io::Result<()> {
        self.pending.extend_from_slice(values);
        if self.pending.len() >= SPILL_CHUNK * values.len() {
            self.flush(file, values.len())?;
        }
        Ok(())
    }

    fn flush(&mut self, file: &File, width: usize) -> io::Result<()> {
        // (native byte order: the scratch file is read back by this process)
        let bytes: &[u8] = bytemuck::cast_slice(&self.pending);
        let at = (self.base + self.count as u64) * (width * 8) as u64;
        file.write_all_at(bytes, at)?;
        self.count += self.pending.len() / width;
        self.pending.clear();
        Ok(())
    }
}

impl Spill {
    fn create(path: &Path, sizes: &[usize], width: usize) -> io::Result<Spill> {
        let file = File::options()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path)?;
        let mut regions = Vec::with_capacity(sizes.len());
        let mut at = 0u64;
        for &n in sizes {
            regions.push(Region {
                base: at,
                count: 0,
                pending: Vec::new(),
            });
            at += n as u64;
        }
        Ok(Spill {
            file,
            width,
            regions,
        })
    }

    fn flush_all(&mut self) -> io::Result<()> {
        let (file, width) = (&self.file, self.width);
        self.regions
            .iter_mut()
            .try_for_each(|r| r.flush(file, width))
    }

    /// Calls `f` with region `region`'s records, in order, a chunk at a time.
    fn read(&self, region: usize, mut f: impl FnMut(&[f64])) -> io::Result<()> {
        let w = self.width;
        let (base, count) = (self.regions[region].base, self.regions[region].count);
        let mut values = vec![0.0f64; SPILL_CHUNK * w];
        let mut done = 0usize;
        while done < count {
            let n = (count - done).min(SPILL_CHUNK);
            let chunk = &mut values[..n * w];
            let at = (base + done as u64) * (w * 8) as u64;
            self.file
                .read_exact_at(bytemuck::cast_slice_mut(chunk), at)?;
            f(chunk);
            done += n;
        }
        Ok(())
    }

    /// One pass over region `region`: the [`Stat`] of each of the `S`
    /// summary columns (record columns `1..=S`; `sum`, `count` their finite
    /// values' sum and count) and, of `A` of those columns (`allan[a].0`),
    /// the finite values at `allan[a].1` of their indices (an Allan run).
    fn second_pass<const S: usize, const A: usize>(
        &self,
        region: usize,
        sum: [f64; S],
        count: [usize; S],
        allan: [(usize, std::ops::Range<usize>); A],
    ) -> io::Result<([Stat; S], [Vec<f64>; A])> {
        debug_assert_eq!(self.width, S + 1);
        let mut passes: [solve::StatPass; S] =
            std::array::from_fn(|c| solve::StatPass::new(sum[c], count[c]));
        let mut runs: [Vec<f64>; A] = std::array::from_fn(|a| Vec::with_capacity(allan[a].1.len()));
        // Finite values seen so far per column.
        let mut seen = [0usize; S];
        let mut col: Vec<f64> = Vec::with_capacity(SPILL_CHUNK);
        self.read(region, |records| {
            for c in 0..S {
                col.clear();
                col.extend(
                    records
                        .chunks_exact(S + 1)
                        .map(|r| r[1 + c])
                        .filter(|x| x.is_finite()),
                );
                passes[c].push_all(&col);
                let (lo, hi) = (seen[c], seen[c] + col.len());
                for (a, (ac, range)) in allan.iter().enumerate() {
                    if *ac == c {
                        let (x, y) = (range.start.max(lo), range.end.min(hi));
                        if x < y {
                            runs[a].extend_from_slice(&col[x - lo..y - lo]);
                        }
                    }
                }
                seen[c] = hi;
            }
        })?;
        Ok((passes.map(solve::StatPass::finish), runs))
    }
}

/// What the summary of one gyro gathers on the way.
struct GyroTally {
    complete: usize,
    invalid: usize,
    timing_flagged: usize,
    /// Sums of the summary's 8 columns' finite values, in row order, and counts.
    sum: [f64; 8],
    count: [usize; 8],
    /// The last row with a finite attitude: (x, z, σx, σz).
    last_attitude: Option<[f64; 4]>,
    runs: RunTracker<5>,
    emitted: usize,
    first_unfit: Option<usize>,
}

impl GyroTally {
    fn new() -> GyroTally {
        GyroTally {
            complete: 0,
            invalid: 0,
            timing_flagged: 0,
            sum: [0.0; 8],
            count: [0; 8],
            last_attitude: None,
            runs: RunTracker::new(),
            emitted: 0,
            first_unfit: None,
        }
    }
}

/// What a pair gathers on the way, and its matching state.
struct PairState {
    forward: usize,
    reverse: usize,
    shift: i64,
    first_reverse: i64,
    w: f64,
    earth: (f64, f64),
    /// Forward rows (revolution ≥ 0, complete) not yet matched.
    waiting: std::collections::VecDeque<RevolutionRow>,
    /// Reverse rows not yet needed.
    reverse_rows: std::collections::VecDeque<RevolutionRow>,
    /// Reverse rows passed on so far.
    reverse_seen: usize,
    attitude: AttitudeStream<PairRow>,
    sum: [f64; 6],
    count: [usize; 6],
    runs: RunTracker<4>,
    emitted: usize,
    first_unfit: Option<usize>,
    /// The pair's rows, when `pairs.csv` is written.
    kept: Option<Vec<PairRow>>,
}

/// The summary columns of a gyro row (as `process`'s `GyroGather`).
fn gyro_columns(r: &RevolutionRow) -> [f64; 8] {
    [
        r.frame_rate_x_deg_h,
        r.frame_rate_z_deg_h,
        r.tilt_z_urad,
        r.tilt_x_urad,
        r.tilt_z_uncorrected_urad,
        r.tilt_x_uncorrected_urad,
        r.rate_offset_deg_h,
        r.residual_urad,
    ]
}

/// The summary columns of a pair row (as `process`'s `pair_summary`).
fn pair_columns(r: &PairRow) -> [f64; 6] {
    [
        r.tilt_z_urad,
        r.tilt_x_urad,
        r.omega_x_deg_h,
        r.omega_z_deg_h,
        r.frame_rate_x_deg_h,
        r.frame_rate_z_deg_h,
    ]
}

/// The Allan series of a gyro row ([`allan_revs::GYRO_SERIES`]) as summary
/// columns ([`gyro_columns`]): rate offset, θz, θx, frame rates x and z.
const GYRO_ALLAN_COLUMN: [usize; 5] = [6, 2, 3, 0, 1];
/// Of a pair row ([`allan_revs::PAIR_SERIES`], [`pair_columns`]): ωx, ωz, θz, θx.
const PAIR_ALLAN_COLUMN: [usize; 4] = [2, 3, 0, 1];

/// The number of pair rows of forward plan `f` and reverse plan `r` (what
/// [`solve::pair_rows`] makes: a forward revolution ≥ 0, complete, whose
/// match is complete).
fn pair_row_count(f: &Plan, r: &Plan) -> usize {
    let shift = solve::pair_shift(f, r);
    let (fr, rr) = (f.revolutions(), r.revolutions());
    if rr.is_empty() {
        return 0;
    }
    let first_reverse = rr.label(0).0;
    (0..fr.len())
        .filter(|&i| {
            let (k, _, complete) = fr.label(i);
            if k < 0 || !complete {
                return false;
            }
            usize::try_from(k + shift - first_reverse)
                .ok()
                .filter(|&at| at < rr.len())
                .is_some_and(|at| rr.label(at).2)
        })
        .count()
}

fn io_err(path: &Path) -> impl Fn(io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

impl Run<'_> {
    fn once(&self, formats: Formats) -> Result<Pass> {
        let wall = Instant::now();
        let recording = self.recording;
        let m = &recording.manifest;
        let plans = self.plans;
        let opts = self.opts;
        let site = m.site.as_ref();
        let gyros = plans.len();
        let lens: Vec<usize> = plans.iter().map(|p| p.revolutions().len()).collect();
        let total_rows: usize = lens.iter().sum();
        let pairs = process::pair_members(recording)?;
        let pair_lens: Vec<usize> = pairs
            .par_iter()
            .map(|&(f, r)| pair_row_count(&plans[f], &plans[r]))
            .collect();
        let total_pairs: usize = pair_lens.iter().sum();
        let pairs_csv = opts.revolutions_csv && total_pairs <= opts.csv_row_limit;

        let mut timing = process::timing_check(recording)?;

        let pair_names: Vec<String> = m
            .pair
            .iter()
            .map(|p| format!("{}/{}", p.forward, p.reverse))
            .collect();
        super::check_replaceable(self.out_dir, super::MARKER)?;
        let dir = AtomicDir::create(self.out_dir)?;
        let shown = |name: &str| dir.target().join(name);
        let rev_format = if formats.revolutions.is_some() || opts.full {
            Format::Full
        } else {
            Format::Lean
        };
        let pair_format = if formats.pairs.is_some() || opts.full {
            Format::Full
        } else {
            Format::Lean
        };
        let npy = |name: &str, descr: String, rows: usize| -> Result<(File, u64)> {
            let path = dir.path().join(name);
            let file = File::create(&path).map_err(io_err(&shown(name)))?;
            let header = crate::npy::header_bytes(&descr, &[rows]);
            file.write_all_at(&header, 0)
                .map_err(io_err(&shown(name)))?;
            Ok((file, header.len() as u64))
        };
        let (rev_file, rev_base) = npy(
            "revolutions.npy",
            table::npy_descr::<RevolutionRow>(rev_format),
            total_rows,
        )?;
        let (pair_file, pair_base) = npy(
            "pairs.npy",
            table::npy_descr::<PairRow>(pair_format),
            total_pairs,
        )?;
        let rev_size = table::record_size::<RevolutionRow>(rev_format) as u64;
        let pair_size = table::record_size::<PairRow>(pair_format) as u64;
        let gyro_first: Vec<usize> = lens
            .iter()
            .scan(0, |a, &n| {
                let f = *a;
                *a += n;
                Some(f)
            })
            .collect();
        let pair_first: Vec<usize> = pair_lens
            .iter()
            .scan(0, |a, &n| {
                let f = *a;
                *a += n;
                Some(f)
            })
            .collect();
        let spill_path = dir.path().join(".spill-revolutions");
        let mut gyro_spill =
            Spill::create(&spill_path, &lens, GYRO_SPILL).map_err(io_err(&spill_path))?;
        let pair_spill_path = dir.path().join(".spill-pairs");
        let mut pair_spill = Spill::create(&pair_spill_path, &pair_lens, PAIR_SPILL)
            .map_err(io_err(&pair_spill_path))?;

        let gyro_rate: Vec<f64> = m
            .gyro
            .iter()
            .map(|g| super::deg_h_per_urad(Some(g.rotation_hz)))
            .collect();
        let pair_rate: Vec<f64> = pairs.iter().map(|&(f, _)| gyro_rate[f]).collect();
        let mut streams: Vec<GyroStream> = plans.iter().map(GyroStream::new).collect();
        let mut tallies: Vec<GyroTally> = (0..gyros).map(|_| GyroTally::new()).collect();
        let mut states: Vec<PairState> = pairs
            .iter()
            .map(|&(f, r)| {
                let (fplan, rplan) = (&plans[f], &plans[r]);
                PairState {
                    forward: f,
                    reverse: r,
                    shift: solve::pair_shift(fplan, rplan),
                    first_reverse: if rplan.revolutions().is_empty() {
                        0
                    } else {
                        rplan.revolutions().label(0).0
                    },
                    w: fplan.omega_r().abs(),
                    earth: site.map(crate::earth::earth_rate_xz).unwrap_or((0.0, 0.0)),
                    waiting: Default::default(),
                    reverse_rows: Default::default(),
                    reverse_seen: 0,
                    attitude: AttitudeStream::new(
                        fplan.period_s(),
                        neighbour_correlation(fplan.samples_per_revolution()),
                    ),
                    sum: [0.0; 6],
                    count: [0; 6],
                    runs: RunTracker::new(),
                    emitted: 0,
                    first_unfit: None,
                    kept: pairs_csv.then(Vec::new),
                }
            })
            .collect();
        let mut row_times: Option<(f64, f64)> = None;
        let mut pair_times: Option<(f64, f64)> = None;
        let mut plotted_rows = 0usize;
        let mut kernel_s = 0.0f64;
        let total_bytes: u64 = self.channels.iter().map(|c| c.bytes()).sum();
        let mut advanced = 0u64;
        let mut rows_done = 0usize;
        let backend = self.engine.backend();
        let tables = solve::phase_tables(plans);
        let makers: Vec<RowMaker> = plans
            .iter()
            .zip(&tables)
            .zip(&recording.phases)
            .enumerate()
            .map(|(g, ((p, t), phase))| RowMaker::new(g as u32, p, t, site).with_phase(p, phase))
            .collect();
        let mut sink = RowSink {
            makers: &makers,
            pool: Vec::new(),
            parts: Vec::new(),
        };
        // Each gyro's decided rows of a window and their records, kept.
        let mut outs: Vec<(Vec<RevolutionRow>, Vec<u8>)> = vec![(Vec::new(), Vec::new()); gyros];

        for (wi, window) in self.windows.iter().enumerate() {
            let last_window = wi + 1 == self.windows.len();
            let views: Vec<Plan> = plans
                .iter()
                .zip(window)
                .map(|(p, r)| p.window(r.clone()))
                .collect();
            let kernel = Instant::now();
            // The rows of each part the backend asks for, into buffers kept
            // from window to window.
            sink.parts.clear();
            backend.stream(self.channels, &views, &mut sink, &Progress::hidden())?;
            kernel_s += kernel.elapsed().as_secs_f64();
            // Each gyro's parts, in order, all of its window's rows.
            let mut gyro_parts: Vec<Vec<usize>> = vec![Vec::new(); gyros];
            for (i, &(g, _)) in sink.parts.iter().enumerate() {
                gyro_parts[g].push(i);
            }
            for (g, view) in views.iter().enumerate() {
                let got: usize = gyro_parts[g].iter().map(|&i| sink.pool[i].len()).sum();
                if got != view.revolutions().len() {
                    return Err(Error::Backend(format!(
                        "the backend wrote {got} of gyro {g}'s {} revolutions",
                        view.revolutions().len()
                    )));
                }
            }
            if let Some(t) = timing.as_mut() {
                for (view, parts) in views.iter().zip(&gyro_parts) {
                    let mut revs = view.revolutions().iter();
                    for &i in parts {
                        for (row, rev) in sink.pool[i].iter_mut().zip(&mut revs) {
                            if t.spans_bad_interval(rev.footprint.0, rev.footprint.1) {
                                row.flag_timing();
                                t.revolutions_flagged += 1;
                            }
                        }
                    }
                }
            }
            let window_rows: usize = views.iter().map(|v| v.revolutions().len()).sum();
            // Each gyro's rows whose columns are decided, in order, the
            // gyros in parallel: tallied, spilled, written.
            let pool = &sink.pool;
            let (gyro_file, rev_file) = (&gyro_spill.file, &rev_file);
            let ready: Vec<(usize, Option<(f64, f64)>)> = streams
                .par_iter_mut()
                .zip(tallies.par_iter_mut())
                .zip(gyro_spill.regions.par_iter_mut())
                .zip(outs.par_iter_mut())
                .zip(gyro_parts.par_iter())
                .enumerate()
                .map(|(g, ((((stream, t), region), (out, buf)), parts))| {
                    out.clear();
                    for &i in parts {
                        stream.push(&pool[i]);
                    }
                    stream.drain(|r| out.push(r));
                    let (mut plotted, mut times) = (0usize, None);
                    let first = t.emitted;
                    for r in out.iter() {
                        let at = t.emitted;
                        t.emitted += 1;
                        if rev_format == Format::Lean
                            && t.first_unfit.is_none()
                            && !r.lean_fits(gyro_rate[g])
                        {
                            t.first_unfit = Some(at);
                        }
                        t.complete += usize::from(r.complete);
                        t.invalid += usize::from(!r.valid);
                        t.timing_flagged += usize::from(!r.timing_ok);
                        if r.complete && r.valid {
                            let cols = gyro_columns(r);
                            for (c, &x) in cols.iter().enumerate() {
                                if x.is_finite() {
                                    t.sum[c] += x;
                                    t.count[c] += 1;
                                }
                            }
                            let mut rec = [0.0; GYRO_SPILL];
                            rec[0] = r.mid_s;
                            rec[1..].copy_from_slice(&cols);
                            region.push(gyro_file, &rec).map_err(io_err(&spill_path))?;
                            if r.mid_s.is_finite() {
                                plotted += 1;
                                times = Some(super::plot::extend(times, r.mid_s));
                            }
                        }
                        if r.complete {
                            let v = [
                                r.rate_offset_deg_h,
                                r.tilt_z_urad,
                                r.tilt_x_urad,
                                r.frame_rate_x_deg_h,
                                r.frame_rate_z_deg_h,
                            ];
                            t.runs
                                .push(r.revolution, if r.valid { v } else { [f64::NAN; 5] });
                        }
                        if r.attitude_x_urad.is_finite() {
                            t.last_attitude = Some([
                                r.attitude_x_urad,
                                r.attitude_z_urad,
                                r.attitude_x_sigma_urad,
                                r.attitude_z_sigma_urad,
                            ]);
                        }
                    }
                    if !out.is_empty() {
                        buf.clear();
                        table::npy_records(out, buf, rev_format);
                        rev_file
                            .write_all_at(buf, rev_base + (gyro_first[g] + first) as u64 * rev_size)
                            .map_err(io_err(&shown("revolutions.npy")))?;
                    }
                    Ok((plotted, times))
                })
                .collect::<Result<_>>()?;
            for (g, ((plotted, times), (out, _))) in ready.iter().zip(&outs).enumerate() {
                plotted_rows += plotted;
                row_times = match (row_times, *times) {
                    (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
                    (a, b) => a.or(b),
                };
                for s in states.iter_mut() {
                    if s.reverse == g {
                        s.reverse_rows.extend(out.iter().copied());
                        s.reverse_seen += out.len();
                    }
                    if s.forward == g {
                        s.waiting.extend(
                            out.iter()
                                .filter(|r| r.revolution >= 0 && r.complete)
                                .copied(),
                        );
                    }
                }
            }
            drop(ready);
            rows_done += window_rows;
            // The pairs, in parallel: forward rows wait for their reverse match.
            let (pair_file_ref, pair_spill_file) = (&pair_file, &pair_spill.file);
            let times: Vec<Option<(f64, f64)>> = states
                .par_iter_mut()
                .zip(pair_spill.regions.par_iter_mut())
                .enumerate()
                .map(|(p, (s, region))| {
                    let mut pair_times = None;
                    let reverse_done = s.reverse_seen == lens[s.reverse];
                    while let Some(f) = s.waiting.front() {
                        let k = f.revolution + s.shift;
                        while s.reverse_rows.front().is_some_and(|b| b.revolution < k) {
                            s.reverse_rows.pop_front();
                        }
                        let arrived = s.first_reverse + s.reverse_seen as i64;
                        if k < s.first_reverse {
                            s.waiting.pop_front();
                            continue;
                        }
                        if k >= arrived {
                            if reverse_done {
                                s.waiting.pop_front();
                                continue;
                            }
                            break;
                        }
                        let f = s.waiting.pop_front().unwrap_or_default();
                        if let Some(b) = s.reverse_rows.front().filter(|b| b.revolution == k)
                            && b.complete
                        {
                            s.attitude
                                .push(solve::pair_row(p as u32, &f, b, s.w, s.earth));
                        }
                    }
                    let mut out = Vec::new();
                    s.attitude.drain(last_window, |r| out.push(r));
                    let first = s.emitted;
                    for r in &out {
                        let at = s.emitted;
                        s.emitted += 1;
                        if pair_format == Format::Lean
                            && s.first_unfit.is_none()
                            && !r.lean_fits(pair_rate[p])
                        {
                            s.first_unfit = Some(at);
                        }
                        if r.valid {
                            let cols = pair_columns(r);
                            for (c, &x) in cols.iter().enumerate() {
                                if x.is_finite() {
                                    s.sum[c] += x;
                                    s.count[c] += 1;
                                }
                            }
                            let mut rec = [0.0; PAIR_SPILL];
                            rec[0] = r.time_s;
                            rec[1..].copy_from_slice(&cols);
                            region
                                .push(pair_spill_file, &rec)
                                .map_err(io_err(&pair_spill_path))?;
                            if r.time_s.is_finite() {
                                pair_times = Some(super::plot::extend(pair_times, r.time_s));
                            }
                        }
                        let v = [
                            r.omega_x_deg_h,
                            r.omega_z_deg_h,
                            r.tilt_z_urad,
                            r.tilt_x_urad,
                        ];
                        s.runs
                            .push(r.revolution, if r.valid { v } else { [f64::NAN; 4] });
                    }
                    if !out.is_empty() {
                        let mut buf = Vec::new();
                        table::npy_records(&out, &mut buf, pair_format);
                        pair_file_ref
                            .write_all_at(
                                &buf,
                                pair_base + (pair_first[p] + first) as u64 * pair_size,
                            )
                            .map_err(io_err(&shown("pairs.npy")))?;
                    }
                    if let Some(kept) = s.kept.as_mut() {
                        kept.extend_from_slice(&out);
                    }
                    Ok(pair_times)
                })
                .collect::<Result<_>>()?;
            for t in times.into_iter().flatten() {
                pair_times = Some(match pair_times {
                    Some(a) => (f64::min(a.0, t.0), f64::max(a.1, t.1)),
                    None => t,
                });
            }
            let to = (total_bytes as f64 * rows_done as f64 / total_rows.max(1) as f64) as u64;
            self.progress.advance(to.saturating_sub(advanced));
            advanced = to;
        }
        self.progress.finish();
        gyro_spill.flush_all().map_err(io_err(&spill_path))?;
        pair_spill.flush_all().map_err(io_err(&pair_spill_path))?;
        for (g, t) in tallies.iter().enumerate() {
            if t.emitted != lens[g] || streams[g].held() != 0 {
                return Err(Error::Backend(format!(
                    "gyro {g}: {} of {} rows written",
                    t.emitted, lens[g]
                )));
            }
        }
        for (p, s) in states.iter().enumerate() {
            if s.emitted != pair_lens[p] {
                return Err(Error::Backend(format!(
                    "pair {p}: {} of {} rows written",
                    s.emitted, pair_lens[p]
                )));
            }
        }
        // The first row (in file order) the lean row would not hold.
        let rev_unfit = tallies
            .iter()
            .enumerate()
            .filter_map(|(g, t)| t.first_unfit.map(|k| gyro_first[g] + k))
            .min();
        let pair_unfit = states
            .iter()
            .enumerate()
            .filter_map(|(p, s)| s.first_unfit.map(|k| pair_first[p] + k))
            .min();
        if !formats.forced && (rev_unfit.is_some() || pair_unfit.is_some()) {
            return Ok(Pass::Unfit(Formats {
                revolutions: rev_unfit,
                pairs: pair_unfit,
                forced: true,
            }));
        }

        // Second passes over the spilled values, a gyro (pair) per thread at
        // a time: the summaries, and each series' longest run for allan.csv
        // (curved where read, so that no run outlives its curve).
        let allan = opts.revolutions_csv;
        let gyro_passes: Vec<([Stat; 8], Vec<allan_revs::Job>)> = (0..gyros)
            .into_par_iter()
            .map(|g| {
                let t = &tallies[g];
                let runs: [(usize, std::ops::Range<usize>); 5] = std::array::from_fn(|c| {
                    let range = if allan { t.runs.best[c].clone() } else { 0..0 };
                    (GYRO_ALLAN_COLUMN[c], range)
                });
                let (stats, ys) = gyro_spill.second_pass(g, t.sum, t.count, runs)?;
                let jobs = if allan && g < m.gyro.len() {
                    ys.iter()
                        .zip(allan_revs::GYRO_SERIES)
                        .map(|(y, label)| {
                            allan_revs::series_job(
                                "gyro",
                                &m.gyro[g].name,
                                label,
                                plans[g].period_s(),
                                y,
                            )
                        })
                        .collect()
                } else {
                    Vec::new()
                };
                Ok((stats, jobs))
            })
            .collect::<io::Result<_>>()
            .map_err(io_err(&spill_path))?;
        let pair_passes: Vec<([Stat; 6], Vec<allan_revs::Job>)> = (0..states.len())
            .into_par_iter()
            .map(|p| {
                let s = &states[p];
                let runs: [(usize, std::ops::Range<usize>); 4] = std::array::from_fn(|c| {
                    let range = if allan { s.runs.best[c].clone() } else { 0..0 };
                    (PAIR_ALLAN_COLUMN[c], range)
                });
                let (stats, ys) = pair_spill.second_pass(p, s.sum, s.count, runs)?;
                let t0 = plans[s.forward].period_s();
                let jobs = if allan {
                    ys.iter()
                        .zip(allan_revs::PAIR_SERIES)
                        .map(|(y, label)| {
                            allan_revs::series_job("pair", &pair_names[p], label, t0, y)
                        })
                        .collect()
                } else {
                    Vec::new()
                };
                Ok((stats, jobs))
            })
            .collect::<io::Result<_>>()
            .map_err(io_err(&pair_spill_path))?;
        let gyro_stats: Vec<[Stat; 8]> = gyro_passes.iter().map(|(s, _)| *s).collect();
        let pair_stats: Vec<[Stat; 6]> = pair_passes.iter().map(|(s, _)| *s).collect();
        let allan_jobs: Vec<allan_revs::Job> = gyro_passes
            .into_iter()
            .flat_map(|(_, jobs)| jobs)
            .chain(pair_passes.into_iter().flat_map(|(_, jobs)| jobs))
            .collect();
        let gyro_summaries: Vec<GyroSummary> = m
            .gyro
            .iter()
            .zip(plans)
            .zip(&tallies)
            .zip(&gyro_stats)
            .zip(&recording.phases)
            .enumerate()
            .map(|(g, ((((entry, plan), t), st), phase))| {
                let [fx, fz, tz, tx, tzu, txu, rate, residual] = *st;
                let att = t.last_attitude;
                GyroSummary {
                    name: entry.name.clone(),
                    rotation_hz: entry.rotation_hz,
                    phase: (!phase.is_nominal()).then(|| phase.report(entry.rotation_hz)),
                    samples_per_revolution: plan.samples_per_revolution(),
                    fractional_lag: plan.half().is_fractional() || plan.full().is_fractional(),
                    revolutions_complete: t.complete,
                    revolutions_partial: lens[g] - t.complete,
                    revolutions_invalid: t.invalid,
                    revolutions_timing_flagged: t.timing_flagged,
                    frame_rate_x_deg_h: fx,
                    frame_rate_z_deg_h: fz,
                    attitude_x_urad: att.map_or(f64::NAN, |a| a[0]),
                    attitude_z_urad: att.map_or(f64::NAN, |a| a[1]),
                    attitude_x_sigma_urad: att.map_or(f64::NAN, |a| a[2]),
                    attitude_z_sigma_urad: att.map_or(f64::NAN, |a| a[3]),
                    tilt_z_urad: tz,
                    tilt_x_urad: tx,
                    tilt_z_uncorrected_urad: tzu,
                    tilt_x_uncorrected_urad: txu,
                    rate_offset_deg_h: rate,
                    residual_urad: residual,
                }
            })
            .collect();
        let pair_summaries: Vec<PairSummary> = m
            .pair
            .iter()
            .zip(&pair_stats)
            .map(|(entry, st)| {
                let [tilt_z, tilt_x, omega_x, omega_z, frame_x, frame_z] = *st;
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
            })
            .collect();
        let info = backend.info();
        let bytes_processed = total_bytes;
        let summary = Summary {
            spinoff_version: env!("CARGO_PKG_VERSION"),
            manifest_path: recording.manifest_path.clone(),
            data_path: recording.data_path().to_path_buf(),
            manifest: m.clone(),
            input_identity: process::input_identity(recording)?,
            backend: backend.name().to_string(),
            backend_detail: info.detail,
            backend_selection: self.selection.to_string(),
            adapter: info.adapter,
            bytes_processed,
            kernel_s,
            wall_s: wall.elapsed().as_secs_f64(),
            kernel_gb_per_s: bytes_processed as f64 / kernel_s.max(1e-12) / 1e9,
            earth_corrected: site.is_some(),
            timing,
            gyros: gyro_summaries,
            pairs: pair_summaries,
        };

        let mut notes = Vec::new();
        let rev_format_name = super::npy_format_of(
            "revolutions.npy",
            formats.revolutions,
            opts.full,
            &mut notes,
        );
        let pair_format_name =
            super::npy_format_of("pairs.npy", formats.pairs, opts.full, &mut notes);
        debug_assert_eq!(rev_format_name, rev_format);
        debug_assert_eq!(pair_format_name, pair_format);
        let outputs = Outputs {
            revolutions_npy: super::format_name(rev_format),
            pairs_npy: super::format_name(pair_format),
            revolutions_csv: super::csv_choice("revolutions.csv", total_rows, opts, &mut notes),
            pairs_csv: super::csv_choice("pairs.csv", total_pairs, opts, &mut notes),
            csv_row_limit: opts.csv_row_limit,
            revolutions_flags: <RevolutionRow as Record>::LEAN_FLAGS,
            pairs_flags: <PairRow as Record>::LEAN_FLAGS,
        };
        let durable = opts.durable;
        let sync = |f: &File, name: &str| -> Result<()> {
            if durable {
                f.sync_all().map_err(io_err(&shown(name)))?;
            }
            Ok(())
        };
        sync(&rev_file, "revolutions.npy")?;
        sync(&pair_file, "pairs.npy")?;
        let mut names: Vec<&str> = vec!["revolutions.npy", "pairs.npy"];
        if outputs.pairs_csv == "written" {
            let mut kept = Vec::with_capacity(total_pairs);
            for s in &mut states {
                kept.extend(s.kept.take().unwrap_or_default());
            }
            let labels: Vec<Vec<u8>> = pair_names.iter().map(|n| table::csv_field(n)).collect();
            super::write_file(
                &dir,
                "pairs.csv",
                &mut |w| table::write_csv(w, &kept, &labels),
                durable,
            )?;
            names.push("pairs.csv");
        }
        if opts.revolutions_csv {
            let allan = allan_revs::csv_of_jobs(&allan_jobs);
            super::write_file(
                &dir,
                "allan.csv",
                &mut |w| io::Write::write_all(w, allan.as_bytes()),
                durable,
            )?;
            names.push("allan.csv");
        }
        let json = super::summary_json_with(&summary, Some(&outputs))?;
        super::write_file(
            &dir,
            "summary.json",
            &mut |w| io::Write::write_all(w, &json),
            durable,
        )?;
        names.push("summary.json");
        if opts.plot {
            let scan = super::plot::PlotScan {
                gyro_count: m.gyro.len(),
                plotted_rows,
                times: match (row_times, pair_times) {
                    (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
                    (a, b) => a.or(b),
                },
                pair_count: pair_lens.iter().rposition(|&n| n > 0).map_or(0, |p| p + 1),
            };
            let failed = std::sync::atomic::AtomicBool::new(false);
            let gyro_points = |g: usize, point: &mut dyn FnMut(&RevolutionRow)| {
                let read = gyro_spill.read(g, |recs| {
                    for r in recs.chunks_exact(GYRO_SPILL) {
                        point(&RevolutionRow {
                            gyro: g as u32,
                            complete: true,
                            valid: true,
                            mid_s: r[0],
                            tilt_z_urad: r[3],
                            tilt_x_urad: r[4],
                            rate_offset_deg_h: r[7],
                            ..RevolutionRow::default()
                        });
                    }
                });
                if read.is_err() {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            };
            let pair_points = |point: &mut dyn FnMut(&PairRow)| {
                for p in 0..pair_lens.len() {
                    let read = pair_spill.read(p, |recs| {
                        for r in recs.chunks_exact(PAIR_SPILL) {
                            point(&PairRow {
                                pair: p as u32,
                                valid: true,
                                time_s: r[0],
                                tilt_z_urad: r[1],
                                tilt_x_urad: r[2],
                                omega_z_deg_h: r[4],
                                ..PairRow::default()
                            });
                        }
                    });
                    if read.is_err() {
                        failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            };
            let svg = super::plot::tilt_svg_of(
                &summary,
                &recording
                    .manifest
                    .gyro
                    .iter()
                    .map(|g| g.name.clone())
                    .collect::<Vec<_>>(),
                &scan,
                &gyro_points,
                &pair_points,
            );
            if failed.into_inner() {
                return Err(Error::Output {
                    path: spill_path.clone(),
                    reason: "cannot read back the spilled values for tilt.svg".into(),
                });
            }
            super::write_file(
                &dir,
                "tilt.svg",
                &mut |w| io::Write::write_all(w, svg.as_bytes()),
                durable,
            )?;
            names.push("tilt.svg");
        }
        drop((gyro_spill, pair_spill));
        std::fs::remove_file(&spill_path).map_err(io_err(&spill_path))?;
        std::fs::remove_file(&pair_spill_path).map_err(io_err(&pair_spill_path))?;
        drop((rev_file, pair_file));
        // The files in the order `write_results` lists them.
        let order = [
            "revolutions.npy",
            "revolutions.csv",
            "pairs.npy",
            "pairs.csv",
            "allan.csv",
            "summary.json",
            "tilt.svg",
        ];
        names.sort_by_key(|n| order.iter().position(|o| o == n));
        let dir = if durable {
            dir.commit()?
        } else {
            dir.commit_atomic()?
        };
        let files = names.iter().map(|n| dir.join(n)).collect();
        Ok(Pass::Done(Box::new((
            summary,
            Written { dir, files, notes },
        ))))
    }
}
