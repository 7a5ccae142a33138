//! The `cpu` backend: the reference's [`RevStats`], computed with rayon and
//! SIMD at close to the speed of reading the input (DESIGN §3, §7).
//!
//! # Structure
//! - [`dispatch`]: the instruction set (AVX-512F, AVX2+FMA, portable), chosen
//!   once at construction; `#[target_feature]` entry points instantiate the
//!   generic kernels for it.
//! - [`simd`]: the vector type the f32 kernel is written over.
//! - [`angle32`]: the f32 kernel for f32 angles (the common case, and the
//!   benchmarked one): exact wrapped first differences as f32 pairs, then
//!   per-revolution sums — horizontal for long revolutions, lanes across
//!   revolutions for short ones (`angle32::vertical`, at 2 rotations/s).
//! - [`wide`]: the f64 kernel for every other input (`<f8 <i4 <i2` angles,
//!   rate and delta-angle input).
//! - the weights and their rotation into [`RevStats`] come from the host
//!   [`crate::phase`] module, shared with the other backends and the solve.
//!
//! # Work split
//! Each gyro's revolutions are cut into tasks of about [`TASK_STARTS`]
//! window starts; rayon runs the tasks of all gyros together, so one long
//! gyro and many short ones both fill every core. Inside a task, *spans* of
//! consecutive revolutions (about [`SPAN_STARTS`] window starts, at least
//! one revolution; [`SHORT_SPAN_REVS`] revolutions when they are short) are processed from their footprint, which includes the
//! 2h halo: the stencil's scratch stays in L1/L2 and the data is read from
//! memory once. Sample-major f32 input is handled in groups of up to
//! [`GROUP`] gyros (one 64-byte line per row) by a blocked transpose of a
//! time segment into per-gyro scratch (whole LANES × LANES tiles through
//! registers, [`simd::Simd::transpose_tile`]), then the same kernel. Memory: the
//! scratch per worker is bounded by the span and segment sizes, independent
//! of the recording's length; the output is the only thing that grows.

pub(crate) mod angle32;
mod dispatch;
pub(crate) mod simd;
mod wide;

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::{Backend, BackendInfo, StatsSink, StatsWriter};
use crate::error::{Error, Result};
use crate::manifest::Quantity;
use crate::npy::Samples;
use crate::phase::{PhaseTable, Rotation};
use crate::plan::{Plan, Revolution};
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;

pub use angle32::COMPACT_LIMIT_RAD;
pub use dispatch::SimdPath;

use angle32::{Angle32, Grow};
use simd::Simd;
use wide::Wide;

/// Window starts per rayon task (per gyro).
pub const TASK_STARTS: usize = 1 << 18;
/// Window starts per span inside a task (at least one revolution).
pub const SPAN_STARTS: usize = 4096;
/// Revolutions per span when they are short enough for the vertical path
/// (8 groups of 16 lanes).
pub const SHORT_SPAN_REVS: usize = 128;
/// Gyros transposed together for sample-major f32 input.
pub const GROUP: usize = 16;
/// Rows per block of the sample-major transpose.
const TRANSPOSE_ROWS: usize = 128;
/// Rows per sample-major segment (plus the halo), at least.
pub const SEGMENT_ROWS: usize = 8192;
/// Rows per sample-major segment up to which long revolutions get 16 to a
/// segment: a group's transposed segment then stays within ~4 MiB.
const SEGMENT_CAP_ROWS: usize = 1 << 16;

/// Rows per sample-major segment (plus the halo) for revolutions of up to
/// `reach` samples: at least [`SEGMENT_ROWS`], 16 revolutions while that
/// stays within `SEGMENT_CAP_ROWS`, and never fewer than 4. Every segment
/// also transposes the footprint of its last revolution past its end (the
/// halo, about 2 revolutions at the even lags), so 16 revolutions cost 1/8
/// more rows than they hold, 4 revolutions 1/2. (f32 sample-major, 64 gyros
/// at 0.05 rotations/s, h = 1000, loaded 2-vCPU machine: 16 revolutions
/// took 0.51–0.54 kernel cpu-s where 4 took 0.57–0.63, four interleaved
/// rounds; outputs byte-identical.)
pub fn segment_rows(reach: usize) -> usize {
    SEGMENT_ROWS
        .max(4 * reach)
        .max((16 * reach).min(SEGMENT_CAP_ROWS))
}

/// The CPU backend: rayon over gyros and revolution-aligned spans, SIMD inside.
#[derive(Clone, Copy, Debug)]
pub struct CpuBackend {
    path: SimdPath,
    forced: bool,
}

impl Default for CpuBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuBackend {
    /// The backend on the fastest path this CPU runs, or the one named by
    /// `SPINOFF_CPU_SIMD` when that is set and available.
    pub fn new() -> CpuBackend {
        let forced = std::env::var(dispatch::ENV)
            .ok()
            .and_then(|v| SimdPath::from_name(&v))
            .filter(|p| p.is_available());
        CpuBackend {
            path: forced.unwrap_or_else(SimdPath::detect),
            forced: forced.is_some(),
        }
    }

    /// The backend on `path`, or an error if this CPU cannot run it.
    pub fn with_path(path: SimdPath) -> Result<CpuBackend> {
        if !path.is_available() {
            return Err(Error::BackendUnavailable {
                backend: format!("cpu/{}", path.name()),
                reason: format!(
                    "this CPU lacks the instructions of the {} path",
                    path.detail()
                ),
            });
        }
        Ok(CpuBackend { path, forced: true })
    }

    /// The instruction-set path in use.
    pub fn path(&self) -> SimdPath {
        self.path
    }

    /// [`Backend::revolution_stats`] on the calling thread with the caller's
    /// scratch (reused scratch is never cleared: the dirty-buffer tests poison
    /// it between runs).
    pub fn revolution_stats_with(
        &self,
        channel: &Channel<'_>,
        plan: &Plan,
        scratch: &mut Scratch,
    ) -> Result<Vec<RevStats>> {
        let plans = std::slice::from_ref(plan);
        let mut all = crate::backend::sink::collect(plans, |sink| {
            let jobs = [Job::new(*channel, plan)?];
            let tasks = tasks(&jobs);
            let mut sinks = task_sinks(sink, &tasks)?;
            for (task, sinks) in tasks.iter().zip(&mut sinks) {
                dispatch::run(self.path, &jobs, task, scratch, sinks);
            }
            Ok(())
        })?;
        Ok(all.pop().unwrap_or_default())
    }
}

/// Where a task writes its results: the caller's writer for its part.
pub struct Sink<'a> {
    writer: Box<dyn StatsWriter + 'a>,
}

impl Sink<'_> {
    /// Writes the next revolution's statistics (panics past the part's
    /// end); `rev` is that revolution.
    #[inline]
    pub fn push(&mut self, rev: &Revolution, st: RevStats) {
        self.writer.push(rev, &st);
    }
}

/// The sinks of every task, in task order, from `sink`'s writers: one part
/// per gyro of a task, each gyro's parts in revolution order (tasks cover
/// each gyro's revolutions in order, each exactly once).
fn task_sinks<'a>(sink: &'a mut dyn StatsSink, tasks: &[Task]) -> Result<Vec<Vec<Sink<'a>>>> {
    let parts: Vec<(usize, usize)> = tasks
        .iter()
        .flat_map(|t| match t {
            Task::Single { gyro, revs } => vec![(*gyro, revs.len())],
            Task::Group { gyros, revs } => {
                gyros.clone().zip(revs.iter().map(|r| r.len())).collect()
            }
        })
        .collect();
    let mut writers = sink.writers(&parts)?.into_iter();
    Ok(tasks
        .iter()
        .map(|t| {
            let n = match t {
                Task::Single { .. } => 1,
                Task::Group { gyros, .. } => gyros.len(),
            };
            (&mut writers)
                .take(n)
                .map(|writer| Sink { writer })
                .collect()
        })
        .collect())
}

/// A revolution's [`RevStats`] from a kernel's table-weighted sums about a
/// predictor, `k = [Σ e·c_j, Σ e·s_j, Σ e², Σ (θ(t+2h) − θ(t))]` with
/// `e = y₄ − (a·c_j + b·s_j)`, `y₄ = 4·y` in the kernel's unit (`scale`
/// converts that unit to radians), `(c_j, s_j)` the f32 weights and
/// `predictor = [a, b]`; picks NaN and no invalid samples, for the kernel to
/// fill in.
///
/// The sums of `y₄` itself follow exactly (in f64) from those of `e`:
/// `Σy₄·c = Σe·c + a·Σc² + b·Σcs`, `Σy₄·s = Σe·s + a·Σcs + b·Σs²`,
/// `Σy₄² = Σe² + 2a·Σe·c + 2b·Σe·s + a²Σc² + 2ab·Σcs + b²Σs²`. Why: the fit
/// residual is `√((Σy² − fitted)/n)`, a difference that cancels almost
/// completely for a good fit, so an error of ε relative in f32 sums of `y`
/// itself leaves `√(ε·Σy²/n)` in it — 0.03 µrad for a 300 µrad tilt. Summed
/// about a predictor close to the fit (the revolution's own quarter-phase
/// picks, [`angle32::span`]), the f32 sums carry ε of `e`, a thousand times
/// smaller, and every sum still refers to the same values `y₄ = e + a·c + b·s`,
/// so the Pythagorean identity behind the residual holds to f64 rounding.
#[inline]
pub(crate) fn finish(
    table: &PhaseTable,
    rev: &Revolution,
    k: [f64; 4],
    scale: f64,
    rotation: &mut Rotation,
    predictor: [f32; 2],
) -> RevStats {
    let (sum_y_cos, sum_y_sin, sum_y2) = fitted_sums(
        table,
        rev.end - rev.start,
        rotation.of(table, rev),
        [k[0], k[1], k[2]],
        scale,
        predictor,
    );
    RevStats {
        sum_y_cos,
        sum_y_sin,
        sum_y2,
        picks: [f64::NAN; 4],
        rate_sum: scale * k[3],
        invalid: 0,
    }
}

/// [`finish`]'s arithmetic: `(Σy·cos φ, Σy·sin φ, Σy²)` in radians from
/// the sums about the predictor `k = [Σe·c, Σe·s, Σe²]` over the first
/// `count` window-start offsets of `table`, and the revolution's rotation
/// `(sin δ, cos δ)`. One function for the per-revolution path and the
/// lanes of a vertical group (which share the last two), so both give the
/// same numbers. The f32 weights' sums are turned into the f64 weights'
/// before the rotation: the solve's normal matrix is the f64 table's, and
/// the residual cancels almost completely ([`PhaseTable::to_f64_weights`]).
#[inline(always)]
pub(crate) fn fitted_sums(
    table: &PhaseTable,
    count: usize,
    rotation: (f64, f64),
    k: [f64; 3],
    scale: f64,
    predictor: [f32; 2],
) -> (f64, f64, f64) {
    let [cc, ss, cs] = table.sums32(count);
    let (a, b) = (f64::from(predictor[0]), f64::from(predictor[1]));
    let yc = k[0] + a * cc + b * cs;
    let ys = k[1] + a * cs + b * ss;
    let y2 = k[2] + 2.0 * (a * k[0] + b * k[1]) + a * a * cc + 2.0 * a * b * cs + b * b * ss;
    let [yc, ys] = table.to_f64_weights(count, [yc, ys]);
    let q = 0.25 * scale;
    let [sum_y_cos, sum_y_sin] = PhaseTable::rotate([q * yc, q * ys], rotation);
    (sum_y_cos, sum_y_sin, q * q * y2)
}

/// [`finish`] for sums `k` taken with the f64 weights about no predictor
/// (the f64 kernel): they are the sums of `y₄` themselves.
#[inline]
pub(crate) fn finish_f64(
    table: &PhaseTable,
    rev: &Revolution,
    k: [f64; 4],
    scale: f64,
    rotation: &mut Rotation,
) -> RevStats {
    let q = 0.25 * scale;
    let [sum_y_cos, sum_y_sin] = PhaseTable::rotate([q * k[0], q * k[1]], rotation.of(table, rev));
    RevStats {
        sum_y_cos,
        sum_y_sin,
        sum_y2: q * q * k[2],
        picks: [f64::NAN; 4],
        rate_sum: scale * k[3],
        invalid: 0,
    }
}

/// Reusable per-worker scratch of the CPU kernels.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    narrow: angle32::Buffers,
    wide: wide::Buffers,
    transposed: Grow<f32>,
    /// The revolutions of the span at hand.
    revs: Vec<Revolution>,
}

impl Scratch {
    /// Empty scratch; it grows to the span and segment sizes on first use.
    pub fn new() -> Scratch {
        Scratch::default()
    }

    /// Fills every buffer with NaN, so that a kernel reading a stale value fails loudly.
    pub fn poison(&mut self) {
        self.narrow.poison();
        self.wide.poison();
        self.transposed.poison(f32::NAN);
    }
}

/// Which kernel a channel takes.
#[derive(Clone, Copy, Debug)]
enum Kernel {
    Narrow(Angle32),
    Wide(Wide),
}

/// One gyro's channel, plan, tables and kernel parameters.
pub(crate) struct Job<'a> {
    channel: Channel<'a>,
    plan: &'a Plan,
    table: PhaseTable,
    kernel: Kernel,
}

impl<'a> Job<'a> {
    fn new(channel: Channel<'a>, plan: &'a Plan) -> Result<Job<'a>> {
        super::check_jobs(
            "cpu",
            std::slice::from_ref(&channel),
            std::slice::from_ref(plan),
        )?;
        let kernel = match (channel.samples, channel.quantity) {
            (Samples::F32(_), Quantity::Angle) => Kernel::Narrow(Angle32::new(
                plan,
                channel.wrap_period_raw(),
                channel.scale_to_rad,
            )),
            _ => Kernel::Wide(Wide::new(plan, &channel)),
        };
        Ok(Job {
            channel,
            plan,
            table: PhaseTable::new(plan),
            kernel,
        })
    }

    fn narrow_strided(&self) -> bool {
        matches!(self.kernel, Kernel::Narrow(_)) && self.channel.stride != 1
    }
}

/// A unit of parallel work.
pub(crate) enum Task {
    /// Revolutions `revs` of gyro `gyro`, read in place.
    Single { gyro: usize, revs: Range<usize> },
    /// Sample-major f32: for each gyro of `gyros`, revolutions `revs[k]`,
    /// transposed together.
    Group {
        gyros: Range<usize>,
        revs: Vec<Range<usize>>,
    },
}

impl Task {
    /// Window starts the task covers (approximately: for progress only).
    fn window_starts(&self, jobs: &[Job<'_>]) -> u64 {
        let count = |g: usize, r: &Range<usize>| match (r.clone().next(), r.clone().last()) {
            (Some(a), Some(b)) => {
                let revs = &jobs[g].plan.revolutions();
                (revs.get(b).end - revs.get(a).start) as u64
            }
            _ => 0,
        };
        match self {
            Task::Single { gyro, revs } => count(*gyro, revs),
            Task::Group { gyros, revs } => gyros.clone().zip(revs).map(|(g, r)| count(g, r)).sum(),
        }
    }
}

/// Cuts every gyro's revolutions into tasks.
///
/// Sample-major groups of the same array share its rows (a group of
/// [`GROUP`] f32 gyros is one 64-byte line of each row of 64 gyros): their
/// tasks are interleaved, segment by segment, so that neighbouring tasks —
/// run one after the other by a rayon worker — read the same rows while
/// they are still cached, instead of each group fetching them again (and
/// its neighbours' lines with them) from memory. (The bench's 64 gyros at
/// h = 25 on a loaded 2-vCPU machine: 7 % less kernel CPU time, median of
/// six interleaved rounds; outputs byte-identical.)
fn tasks(jobs: &[Job<'_>]) -> Vec<Task> {
    let mut out = Vec::new();
    let mut groups: Vec<std::vec::IntoIter<Task>> = Vec::new();
    let mut g = 0;
    while g < jobs.len() {
        if jobs[g].narrow_strided() {
            // A run of sample-major f32 gyros of the same array, at most GROUP.
            let mut e = g + 1;
            while e < jobs.len()
                && e - g < GROUP
                && jobs[e].narrow_strided()
                && jobs[e].channel.stride == jobs[g].channel.stride
                && jobs[e].channel.offset == jobs[e - 1].channel.offset + 1
            {
                e += 1;
            }
            let len = jobs[g..e]
                .iter()
                .map(|j| j.plan.channel_len())
                .max()
                .unwrap_or(0);
            let reach = jobs[g..e]
                .iter()
                .map(|j| j.plan.samples_per_revolution().ceil() as usize)
                .max()
                .unwrap_or(0);
            let rows = segment_rows(reach);
            let mut segments = Vec::new();
            let mut t0 = 0;
            while t0 < len {
                let t1 = t0 + rows;
                let revs: Vec<Range<usize>> = jobs[g..e]
                    .iter()
                    .map(|j| {
                        let r = j.plan.revolutions();
                        r.first_starting_at(t0)..r.first_starting_at(t1)
                    })
                    .collect();
                if revs.iter().any(|r| !r.is_empty()) {
                    segments.push(Task::Group { gyros: g..e, revs });
                }
                t0 = t1;
            }
            groups.push(segments.into_iter());
            g = e;
        } else {
            let revs = &jobs[g].plan.revolutions();
            let mut r = 0;
            while r < revs.len() {
                // Revolutions are in order: binary search, so that cutting
                // the tasks does not read the whole plan.
                let first = revs.get(r).start;
                let e = (r + 1)
                    .max(revs.partition_point(|v| v.start < first || v.end - first <= TASK_STARTS));
                out.push(Task::Single {
                    gyro: g,
                    revs: r..e,
                });
                r = e;
            }
            g += 1;
        }
    }
    // Each gyro is in one group, whose tasks keep their order: each gyro's
    // parts stay in revolution order ([`task_sinks`]).
    while !groups.is_empty() {
        groups.retain_mut(|segments| match segments.next() {
            Some(t) => {
                out.push(t);
                true
            }
            None => false,
        });
    }
    out
}

/// The span of revolutions from position `r` (before `end`) of about
/// [`SPAN_STARTS`] window starts (or more for long revolutions, below):
/// fills `out` with them, each computed once, and returns one past its last
/// position and its footprint (first and last sample).
///
/// Inlined into the SIMD entry points ([`dispatch`]), where copying a
/// 160-byte [`Revolution`] is a few vector moves; compiled for the baseline
/// target it was a `memcpy` call per revolution (12 % of the kernel at
/// 2 rotations/s).
#[inline(always)]
fn next_span(
    plan: &Plan,
    r: usize,
    end: usize,
    out: &mut Vec<Revolution>,
) -> (usize, (usize, usize)) {
    let all = plan.revolutions();
    // At least four revolutions per span for long ones, so the h halo of
    // the difference arrays costs ≤ 1/8 of the work; sixteen while the span
    // stays within L2 (2·64 Ki f32 of samples and differences), ≤ 1/32.
    // Short revolutions (the vertical path's) come SHORT_SPAN_REVS to a
    // span, a whole number of vector groups.
    let h = plan.half().whole();
    let n = plan.full().whole();
    let mut target = SPAN_STARTS.max(8 * h).max((32 * h).min(1 << 16));
    if n <= angle32::vertical::MAX_N {
        target = target.max(SHORT_SPAN_REVS * n);
    }
    out.clear();
    let head = all.get(r);
    let first = head.start;
    out.push(head);
    // A linear walk: these revolutions are processed next anyway (one that
    // ends past the target is computed and dropped). Runs of whole-n shifts of one
    // anchor (most of a long recording) are made from the anchor, which
    // stays in registers: shifting the revolution just pushed read back
    // what the push had stored, a stall per revolution. How many of a run
    // fit in the span is known before it is made (the k-th shift ends at
    // `anchor.end + k·n`), so a run is one loop without a test per
    // revolution, into room reserved once.
    let mut e = r + 1;
    let mut anchor = head;
    while e < end {
        let run = all.shift_run(&anchor);
        if run > 0 {
            let step = anchor.end - anchor.start;
            // Shifts k = 1 ..= take: each ends within the target and
            // before `end`; `run` of them exist.
            let room = (first + target).saturating_sub(anchor.end) / step;
            let take = run.min(room).min(end - e);
            out.reserve(take);
            out.extend((1..=take).map(|k| all.shifted(&anchor, k)));
            e += take;
            if take < run.min(end - e + take) || e == end {
                break;
            }
            // The run ended inside the span: its successor is computed.
        }
        let v = all.get(e);
        if v.end - first > target {
            break;
        }
        out.push(v);
        anchor = v;
        e += 1;
    }
    // Footprints grow with the revolution index (each starts at most two
    // samples before its first window start, where the phase-0 pick's cubic
    // reads, and ends at most `reach + 2` after its last), so the first and
    // last bound the span.
    let (lo, hi) = (out[0].footprint.0, out[out.len() - 1].footprint.1);
    debug_assert!(
        out.iter()
            .all(|v| v.footprint.0 >= lo && v.footprint.1 <= hi)
    );
    (e, (lo, hi))
}

/// Runs one task with the kernels of `s` (monomorphised per path in [`dispatch`]).
#[inline(always)]
fn run_task<S: Simd>(
    s: S,
    jobs: &[Job<'_>],
    task: &Task,
    sc: &mut Scratch,
    sinks: &mut [Sink<'_>],
) {
    match task {
        Task::Single { gyro, revs } => {
            let job = &jobs[*gyro];
            let out = &mut sinks[0];
            let mut r = revs.start;
            while r < revs.end {
                let (e, (lo, hi)) = next_span(job.plan, r, revs.end, &mut sc.revs);
                r = e;
                let rs = &sc.revs[..];
                match &job.kernel {
                    Kernel::Narrow(k) => {
                        let ch = &job.channel;
                        let Samples::F32(all) = ch.samples else {
                            unreachable!("the narrow kernel is only chosen for f32 samples")
                        };
                        // The samples the next span reads past this
                        // one's (gyro-major only): fetched while this
                        // span's sums keep the cores busy.
                        let mut ahead: &[f32] = &[];
                        let x: &[f32] = if ch.stride == 1 {
                            let next = ch.offset + hi + 1;
                            let stop = (next + (hi - lo + 1)).min(ch.offset + ch.len);
                            ahead = all.get(next..stop).unwrap_or(&[]);
                            &all[ch.offset + lo..=ch.offset + hi]
                        } else {
                            let x = sc.transposed.sized(hi - lo + 1);
                            for (k, v) in x.iter_mut().enumerate() {
                                *v = all[ch.offset + (lo + k) * ch.stride];
                            }
                            x
                        };
                        angle32::span(s, k, &job.table, x, ahead, lo, rs, &mut sc.narrow, out);
                    }
                    Kernel::Wide(k) => {
                        wide::span(
                            k,
                            &job.table,
                            &job.channel,
                            lo,
                            hi - lo + 1,
                            rs,
                            &mut sc.wide,
                            out,
                        );
                    }
                }
            }
        }
        Task::Group { gyros, revs } => {
            // The rows every member's spans need.
            let mut rows_lo = usize::MAX;
            let mut rows_hi = 0;
            for (g, r) in gyros.clone().zip(revs) {
                if let (Some(a), Some(b)) = (r.clone().next(), r.clone().last()) {
                    let all = &jobs[g].plan.revolutions();
                    rows_lo = rows_lo.min(all.get(a).footprint.0);
                    rows_hi = rows_hi.max(all.get(b).footprint.1);
                }
            }
            let n = rows_hi + 1 - rows_lo;
            let width = gyros.len();
            let first = &jobs[gyros.start].channel;
            let Samples::F32(all) = first.samples else {
                unreachable!("groups are only made of f32 channels")
            };
            let stride = first.stride;
            let t = sc.transposed.sized(n * width);
            // Blocked transpose: blocks of TRANSPOSE_ROWS rows (their `width`
            // gyros are one 64-byte line per row, 8 KiB per block: L1) are
            // read once from memory, then copied out column by column into
            // `width` sequential streams. (Rows a power-of-two stride apart
            // share few cache sets: 128 rows measured 10–15 % faster than 256,
            // whose lines no longer all stayed in L1 between columns.)
            let src = &all[first.offset + rows_lo * stride..];
            let mut r0 = 0;
            while r0 < n {
                let rows = TRANSPOSE_ROWS.min(n - r0);
                let block = &src[r0 * stride..(r0 + rows - 1) * stride + width];
                // The next block's rows asked for now, one line each (the
                // group's `width` f32 of a row): rows a whole stride apart
                // cross a page every few rows, where the hardware's stream
                // prefetch stops, so without the hint every block began
                // with a wait for memory.
                for row in r0 + rows..(r0 + 2 * rows).min(n) {
                    if let Some(v) = src.get(row * stride) {
                        angle32::prefetch(v);
                    }
                }
                // Whole LANES × LANES tiles in registers, the edges one by one.
                let l = angle32::lanes(s);
                let (tile_cols, tile_rows) = (width / l * l, rows / l * l);
                for k in (0..tile_cols).step_by(l) {
                    for r in (0..tile_rows).step_by(l) {
                        // SAFETY: the tile's rows are block[(r + i)·stride + k ..
                        // + l] for i < l, inside `block` (r + l ≤ rows, k + l ≤
                        // width); its columns go to t[(k + j)·n + r0 + r .. + l],
                        // inside `t` (r0 + r + l ≤ n), which nothing else borrows.
                        unsafe {
                            s.transpose_tile(
                                block.as_ptr().add(r * stride + k),
                                stride,
                                t.as_mut_ptr().add(k * n + r0 + r),
                                n,
                            )
                        };
                    }
                }
                for k in 0..width {
                    let rows_done = if k < tile_cols { tile_rows } else { 0 };
                    let column = &mut t[k * n + r0..k * n + r0 + rows];
                    for (r, v) in column.iter_mut().enumerate().skip(rows_done) {
                        *v = block[r * stride + k];
                    }
                }
                r0 += rows;
            }
            let t = &*t;
            for (k, ((g, r), out)) in gyros.clone().zip(revs).zip(sinks.iter_mut()).enumerate() {
                let job = &jobs[g];
                let Kernel::Narrow(kernel) = &job.kernel else {
                    unreachable!("groups are only made of narrow-kernel channels")
                };
                let mut rr = r.start;
                while rr < r.end {
                    let (e, (lo, hi)) = next_span(job.plan, rr, r.end, &mut sc.revs);
                    rr = e;
                    let x = &t[k * n + lo - rows_lo..=k * n + hi - rows_lo];
                    angle32::span(
                        s,
                        kernel,
                        &job.table,
                        x,
                        &[],
                        lo,
                        &sc.revs,
                        &mut sc.narrow,
                        out,
                    );
                }
            }
        }
    }
}

impl Backend for CpuBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            name: "cpu",
            detail: format!(
                "cpu: {}{}, rayon {} threads",
                self.path.detail(),
                if self.forced { " (forced)" } else { "" },
                rayon::current_num_threads()
            ),
            simd_path: Some(self.path.name()),
            adapter: None,
            why: if self.forced {
                format!("forced by {}", dispatch::ENV)
            } else {
                "the fastest path this CPU runs (detected at run time)".into()
            },
        }
    }

    fn stream(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        sink: &mut dyn StatsSink,
        progress: &Progress,
    ) -> Result<()> {
        let jobs = jobs(channels, plans)?;
        let tasks = tasks(&jobs);
        let sinks = task_sinks(sink, &tasks)?;
        self.run_tasks(&jobs, &tasks, sinks, progress);
        Ok(())
    }
}

/// The jobs of `channels` with `plans`.
fn jobs<'a>(channels: &[Channel<'a>], plans: &'a [Plan]) -> Result<Vec<Job<'a>>> {
    super::check_jobs("cpu", channels, plans)?;
    channels
        .iter()
        .zip(plans)
        .map(|(c, p)| Job::new(*c, p))
        .collect()
}

impl CpuBackend {
    /// Runs every task on the rayon pool into its sinks.
    fn run_tasks(
        &self,
        jobs: &[Job<'_>],
        tasks: &[Task],
        sinks: Vec<Vec<Sink<'_>>>,
        progress: &Progress,
    ) {
        let total: u64 = jobs.iter().map(|j| j.channel.bytes()).sum();
        let shares: Vec<u64> = tasks.iter().map(|t| t.window_starts(jobs)).collect();
        let starts: u64 = shares.iter().sum::<u64>().max(1);
        let done = AtomicU64::new(0);
        let path = self.path;
        let work: Vec<(&Task, u64, Vec<Sink<'_>>)> = tasks
            .iter()
            .zip(shares)
            .zip(sinks)
            .map(|((t, share), sinks)| (t, share, sinks))
            .collect();
        work.into_par_iter()
            .for_each_init(Scratch::new, |sc, (task, share, mut sinks)| {
                dispatch::run(path, jobs, task, sc, &mut sinks);
                let share = share * total / starts;
                done.fetch_add(share, Ordering::Relaxed);
                progress.advance(share);
            });
        progress.advance(total.saturating_sub(done.load(Ordering::Relaxed)));
    }
}
