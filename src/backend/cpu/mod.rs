//! The `cpu` backend: the reference's [`RevStats`], computed with rayon and
//! SIMD at close to the speed of reading the input (DESIGN §3, §7).
//!
//! # Structure
//! - [`dispatch`]: the instruction set (AVX-512F, AVX2+FMA, portable), chosen
//!   once at construction; `#[target_feature]` entry points instantiate the
//!   generic kernels for it.
//! - [`simd`]: the vector type the f32 kernel is written over.
//! - [`angle32`]: the f32 kernel for f32 angles (the common case, and the
//!   benchmarked one): exact wrapped first differences as f32 pairs.
//! - [`wide`]: the f64 kernel for every other input (`<f8 <i4 <i2` angles,
//!   rate and delta-angle input).
//! - [`tables`]: host f64 phase tables and the rotation into [`RevStats`].
//!
//! # Work split
//! Each gyro's revolutions are cut into tasks of about [`TASK_STARTS`]
//! window starts; rayon runs the tasks of all gyros together, so one long
//! gyro and many short ones both fill every core. Inside a task, *spans* of
//! consecutive revolutions (about [`SPAN_STARTS`] window starts, at least
//! one revolution) are processed from their footprint, which includes the
//! 2h halo: the stencil's scratch stays in L1/L2 and the data is read from
//! memory once. Sample-major f32 input is handled in groups of up to
//! [`GROUP`] gyros (one 64-byte line per row) by a blocked transpose of a
//! time segment into per-gyro scratch (whole LANES × LANES tiles through
//! registers, [`simd::Simd::transpose_tile`]), then the same kernel. Memory: the
//! scratch per worker is bounded by the span and segment sizes, independent
//! of the recording's length; the output is the only thing that grows.

pub mod angle32;
pub mod dispatch;
pub mod simd;
pub mod tables;
pub mod wide;

use std::mem::MaybeUninit;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::Backend;
use crate::error::{Error, Result};
use crate::manifest::{Quantity, Site};
use crate::memory::GyroMajor;
use crate::npy::Samples;
use crate::plan::{Plan, Revolution};
use crate::progress::Progress;
use crate::recording::Channel;
use crate::solve::{RevolutionRow, RowMaker};
use crate::stats::RevStats;

pub use dispatch::SimdPath;

use angle32::{Angle32, sized};
use simd::Simd;
use tables::PhaseTable;
use wide::Wide;

/// Window starts per rayon task (per gyro).
pub const TASK_STARTS: usize = 1 << 18;
/// Window starts per span inside a task (at least one revolution).
pub const SPAN_STARTS: usize = 4096;
/// Gyros transposed together for sample-major f32 input.
pub const GROUP: usize = 16;
/// Rows per block of the sample-major transpose.
const TRANSPOSE_ROWS: usize = 128;
/// Rows per sample-major segment (plus the halo).
pub const SEGMENT_ROWS: usize = 8192;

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
        let jobs = [Job::new(*channel, plan)?];
        let tasks = tasks(&jobs);
        let mut outputs = Outputs::new(&jobs);
        let mut full = true;
        for (task, mut sinks) in tasks.iter().zip(outputs.sinks(&jobs, &tasks)) {
            dispatch::run(self.path, &jobs, task, scratch, &mut sinks);
            full &= sinks.iter().all(Sink::is_full);
        }
        Ok(outputs.finish(&jobs, full).pop().unwrap_or_default())
    }
}

/// Where a task writes its results: its part of the final per-gyro
/// vectors, filled in order (no intermediate vectors, no copies) — either
/// the statistics themselves or, for [`Backend::all_revolution_rows`], the
/// solved rows, made as each revolution's statistics are.
pub struct Sink<'a> {
    slots: Slots<'a>,
    filled: usize,
}

enum Slots<'a> {
    Stats(&'a mut [MaybeUninit<RevStats>]),
    Rows(&'a mut [MaybeUninit<RevolutionRow>], &'a RowMaker),
}

impl<'a> Sink<'a> {
    /// Writes the next revolution's statistics (panics past the end); `rev`
    /// is that revolution.
    #[inline]
    pub fn push(&mut self, rev: &Revolution, st: RevStats) {
        match &mut self.slots {
            Slots::Stats(s) => {
                s[self.filled].write(st);
            }
            Slots::Rows(s, maker) => {
                s[self.filled].write(maker.row(rev.index, rev.phase_zero, rev.complete, &st));
            }
        }
        self.filled += 1;
    }

    /// Whether every slot was written.
    fn is_full(&self) -> bool {
        self.filled
            == match &self.slots {
                Slots::Stats(s) => s.len(),
                Slots::Rows(s, _) => s.len(),
            }
    }
}

/// A gyro's index and some of its slots.
type GyroSlots<'a, T> = (usize, &'a mut [MaybeUninit<T>]);

/// Cuts each gyro's slots (`per_gyro[g]`, one per revolution) into the
/// slots of every task, in task order, each with its gyro (tasks cover each
/// gyro's revolutions in order, each exactly once).
fn task_slots<'a, T>(
    mut per_gyro: Vec<&'a mut [MaybeUninit<T>]>,
    tasks: &[Task],
) -> Vec<Vec<GyroSlots<'a, T>>> {
    let mut take = |g: usize, n: usize| {
        let (head, tail) = std::mem::take(&mut per_gyro[g]).split_at_mut(n);
        per_gyro[g] = tail;
        (g, head)
    };
    tasks
        .iter()
        .map(|t| match t {
            Task::Single { gyro, revs } => vec![take(*gyro, revs.len())],
            Task::Group { gyros, revs } => gyros
                .clone()
                .zip(revs)
                .map(|(g, r)| take(g, r.len()))
                .collect(),
        })
        .collect()
}

/// The empty sinks of every task, in task order ([`task_slots`]), each
/// gyro's slots wrapped by `slots(gyro, slots)`.
fn task_sinks<'a, T>(
    per_gyro: Vec<&'a mut [MaybeUninit<T>]>,
    tasks: &[Task],
    slots: impl Fn(usize, &'a mut [MaybeUninit<T>]) -> Slots<'a>,
) -> Vec<Vec<Sink<'a>>> {
    task_slots(per_gyro, tasks)
        .into_iter()
        .map(|t| {
            t.into_iter()
                .map(|(g, s)| Sink {
                    slots: slots(g, s),
                    filled: 0,
                })
                .collect()
        })
        .collect()
}

/// Per gyro, vectors with room for every revolution's statistics.
struct Outputs {
    vecs: Vec<Vec<RevStats>>,
}

impl Outputs {
    fn new(jobs: &[Job<'_>]) -> Outputs {
        Outputs {
            vecs: jobs
                .iter()
                .map(|j| crate::memory::large_vec(j.plan.revolutions.len()))
                .collect(),
        }
    }

    /// The sinks of every task, in task order.
    fn sinks<'a>(&'a mut self, jobs: &[Job<'_>], tasks: &[Task]) -> Vec<Vec<Sink<'a>>> {
        let per_gyro = self
            .vecs
            .iter_mut()
            .zip(jobs)
            .map(|(v, j)| &mut v.spare_capacity_mut()[..j.plan.revolutions.len()])
            .collect();
        task_sinks(per_gyro, tasks, |_, s| Slots::Stats(s))
    }

    /// The vectors, once every sink is full.
    fn finish(mut self, jobs: &[Job<'_>], all_full: bool) -> Vec<Vec<RevStats>> {
        assert!(all_full, "cpu backend: a task left revolutions unwritten");
        for (v, j) in self.vecs.iter_mut().zip(jobs) {
            // SAFETY: the tasks' sinks partition each vector's first
            // `revolutions.len()` spare slots (`sinks`), and every sink was
            // filled completely (asserted above), so all of them are
            // initialised `RevStats` (a `Copy` type with no invariants).
            unsafe { v.set_len(j.plan.revolutions.len()) };
        }
        self.vecs
    }
}

/// Reusable per-worker scratch of the CPU kernels.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    narrow: angle32::Buffers,
    wide: wide::Buffers,
    transposed: Vec<f32>,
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
        self.transposed.fill(f32::NAN);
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
        if channel.len != plan.len {
            return Err(Error::Usage(format!(
                "cpu backend: gyro {} has {} samples but its plan was made for {}",
                channel.index, channel.len, plan.len
            )));
        }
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
                let revs = &jobs[g].plan.revolutions;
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
fn tasks(jobs: &[Job<'_>]) -> Vec<Task> {
    let mut out = Vec::new();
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
            let len = jobs[g..e].iter().map(|j| j.plan.len).max().unwrap_or(0);
            let reach = jobs[g..e]
                .iter()
                .map(|j| j.plan.samples_per_revolution.ceil() as usize)
                .max()
                .unwrap_or(0);
            let rows = SEGMENT_ROWS.max(4 * reach);
            let mut t0 = 0;
            while t0 < len {
                let t1 = t0 + rows;
                let revs: Vec<Range<usize>> = jobs[g..e]
                    .iter()
                    .map(|j| {
                        let r = &j.plan.revolutions;
                        r.partition_point(|v| v.start < t0)..r.partition_point(|v| v.start < t1)
                    })
                    .collect();
                if revs.iter().any(|r| !r.is_empty()) {
                    out.push(Task::Group { gyros: g..e, revs });
                }
                t0 = t1;
            }
            g = e;
        } else {
            let revs = &jobs[g].plan.revolutions;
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
    out
}

/// The span of revolutions from position `r` (before `end`) of about
/// [`SPAN_STARTS`] window starts (or more for long revolutions, below):
/// fills `out` with them, each computed once, and returns one past its last
/// position and its footprint (first and last sample).
fn next_span(
    plan: &Plan,
    r: usize,
    end: usize,
    out: &mut Vec<Revolution>,
) -> (usize, (usize, usize)) {
    let all = &plan.revolutions;
    // At least four revolutions per span for long ones, so the h halo of
    // the difference arrays costs ≤ 1/8 of the work; sixteen while the span
    // stays within L2 (2·64 Ki f32 of samples and differences), ≤ 1/32.
    let h = plan.half.whole;
    let target = SPAN_STARTS.max(8 * h).max((32 * h).min(1 << 16));
    out.clear();
    let head = all.get(r);
    let first = head.start;
    out.push(head);
    // A linear walk: these revolutions are processed next anyway (the one
    // that ends the span is computed twice).
    let mut e = r + 1;
    while e < end {
        let v = all.get(e);
        if v.end - first > target {
            break;
        }
        out.push(v);
        e += 1;
    }
    // Footprints grow with the revolution index (each starts at most one
    // sample before its first window start and ends at most `reach` after
    // its last), so the first and last bound the span.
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
                        let x: &[f32] = if ch.stride == 1 {
                            &all[ch.offset + lo..=ch.offset + hi]
                        } else {
                            let x = sized(&mut sc.transposed, hi - lo + 1);
                            for (k, v) in x.iter_mut().enumerate() {
                                *v = all[ch.offset + (lo + k) * ch.stride];
                            }
                            x
                        };
                        angle32::span(s, k, &job.table, x, lo, rs, &mut sc.narrow, out);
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
                    let all = &jobs[g].plan.revolutions;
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
            let t = sized(&mut sc.transposed, n * width);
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
                    angle32::span(s, kernel, &job.table, x, lo, &sc.revs, &mut sc.narrow, out);
                }
            }
        }
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn describe(&self) -> String {
        format!(
            "cpu: {}{}, rayon {} threads",
            self.path.detail(),
            if self.forced { " (forced)" } else { "" },
            rayon::current_num_threads()
        )
    }

    fn revolution_stats(&self, channel: &Channel<'_>, plan: &Plan) -> Result<Vec<RevStats>> {
        super::one_channel_via_all(self, channel, plan)
    }

    fn all_revolution_stats(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        progress: &Progress,
    ) -> Result<Vec<Vec<RevStats>>> {
        let jobs = jobs(channels, plans)?;
        let tasks = tasks(&jobs);
        let mut outputs = Outputs::new(&jobs);
        let sinks = outputs.sinks(&jobs, &tasks);
        let full = self.run_tasks(&jobs, &tasks, sinks, progress);
        Ok(outputs.finish(&jobs, full))
    }

    fn all_revolution_rows(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        site: Option<&Site>,
        progress: &Progress,
    ) -> Result<(Vec<RevolutionRow>, Vec<Range<usize>>)> {
        let jobs = jobs(channels, plans)?;
        let tasks = tasks(&jobs);
        let makers: Vec<RowMaker> = plans
            .iter()
            .enumerate()
            .map(|(g, p)| RowMaker::new(g as u32, p, site))
            .collect();
        let mut table = GyroMajor::new(plans.iter().map(|p| p.revolutions.len()));
        let sinks = task_sinks(table.slots(), &tasks, |g, s| Slots::Rows(s, &makers[g]));
        let full = self.run_tasks(&jobs, &tasks, sinks, progress);
        assert!(full, "cpu backend: a task left revolutions unwritten");
        // SAFETY: the tasks' sinks partition every gyro's slots
        // (`task_slots`), and every sink was filled completely (asserted).
        Ok(unsafe { table.assume_written() })
    }
}

/// The jobs of `channels` with `plans`.
fn jobs<'a>(channels: &[Channel<'a>], plans: &'a [Plan]) -> Result<Vec<Job<'a>>> {
    if channels.len() != plans.len() {
        return Err(Error::Usage(format!(
            "cpu backend: {} channels but {} plans",
            channels.len(),
            plans.len()
        )));
    }
    channels
        .iter()
        .zip(plans)
        .map(|(c, p)| Job::new(*c, p))
        .collect()
}

impl CpuBackend {
    /// Runs every task on the rayon pool into its sinks; returns whether
    /// every sink was filled.
    fn run_tasks(
        &self,
        jobs: &[Job<'_>],
        tasks: &[Task],
        sinks: Vec<Vec<Sink<'_>>>,
        progress: &Progress,
    ) -> bool {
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
        let full = work
            .into_par_iter()
            .map_init(Scratch::new, |sc, (task, share, mut sinks)| {
                dispatch::run(path, jobs, task, sc, &mut sinks);
                let share = share * total / starts;
                done.fetch_add(share, Ordering::Relaxed);
                progress.advance(share);
                sinks.iter().all(Sink::is_full)
            })
            .reduce(|| true, |a, b| a && b);
        progress.advance(total.saturating_sub(done.load(Ordering::Relaxed)));
        full
    }
}
