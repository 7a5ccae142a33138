//! `spinoff batch`: every recording of an archive, safely, resumably, and
//! spread over cores and machines (DESIGN §6).
//!
//! - **Finding**: every folder under ARCHIVE holding a `manifest.toml`
//!   ([`walk`]); its results go to OUT at the same relative path. Nothing is
//!   ever written under ARCHIVE (OUT may not lie inside it, nor it inside OUT).
//! - **Atomic results**: each recording's folder appears only complete
//!   ([`stage`]); what an interrupted run leaves is hidden and removed when
//!   that recording is next attempted. Results are durable before they
//!   appear, synced in groups of recordings ([`stage`]'s module docs give
//!   the order that makes this safe for resume). A group is committed once
//!   it holds [`stage::GROUP_WORK_S`] of processing; the environment
//!   variable `SPINOFF_COMMIT_EVERY_S` sets another bound (0: each
//!   recording committed on its own; a larger one risks more work to a
//!   crash, never a partial result).
//! - **Resumable**: a results folder whose `identity.json` matches the
//!   recording's current [`Identity`] is skipped, so a re-run after a crash
//!   does only what is missing and a re-run of a finished archive does
//!   nothing. Results depend only on their inputs and options, never on the
//!   thread count or on the order recordings ran.
//! - **Failure isolation**: a recording that fails (any error, a panic
//!   included) is reported with its path and the reason; the others carry on.
//!   `OUT/batch.json` records every recording's status.
//! - **Throughput**: recordings run as tasks in the one rayon pool that the
//!   backends use inside a recording, at most `jobs` at a time, so the machine
//!   runs one thread per core however recordings and the work inside them mix.
//! - **Sharding**: `--shard I/N` takes the recordings [`Shard::contains`];
//!   `archive.csv` ([`archive_csv`]) is rebuilt from whatever results folders
//!   OUT holds, so sharded outputs merge by copying folders.

pub mod archive_csv;
pub mod identity;
pub mod shard;
pub mod stage;
pub mod walk;

use std::collections::HashSet;
use std::ffi::OsString;
use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::output::OutputOptions;
use crate::process::process;
use crate::progress::Progress;
use crate::recording::Recording;

pub use identity::{Identity, Inputs, ResultOptions};
pub use shard::Shard;
use walk::{Found, MANIFEST};

/// What to run.
#[derive(Clone, Debug)]
pub struct BatchOptions {
    /// The archive: a folder searched for `manifest.toml` files. Only read.
    pub archive: PathBuf,
    /// Where results go (created), one folder per recording.
    pub out: PathBuf,
    /// Which share of the archive to take.
    pub shard: Shard,
    /// Recordings in flight at once; 0 = one per thread of the rayon pool.
    /// At most the pool's thread count (`RAYON_NUM_THREADS`, else the cores).
    pub jobs: usize,
    /// Which optional files to write per recording.
    pub output: OutputOptions,
    /// Judge input files by a hash of their content, not their modification time.
    pub rehash: bool,
    /// No progress bar and no messages on stderr.
    pub quiet: bool,
}

/// What happened to a recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Processed, results written.
    Done,
    /// Results present and made from the same inputs and options.
    Skipped,
    /// Failed; see the reason. Earlier results, if any, were left in place.
    Failed,
}

/// One recording in `batch.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RecordingReport {
    /// Its folder relative to the archive, `/`-separated.
    pub recording: String,
    /// Its manifest.
    pub manifest: PathBuf,
    /// Its results folder.
    pub results: PathBuf,
    /// What happened.
    pub status: Status,
    /// Why it failed (the error names the file and the problem).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Bytes of its input files (0 when they could not be found).
    pub bytes: u64,
    /// Wall time spent on it, s.
    pub seconds: f64,
}

/// Recordings and bytes of one status.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Count {
    /// Recordings.
    pub recordings: usize,
    /// Bytes of their input files.
    pub bytes: u64,
}

/// Counts per status.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Totals {
    /// Processed.
    pub done: Count,
    /// Already up to date.
    pub skipped: Count,
    /// Failed.
    pub failed: Count,
}

/// Everything a batch did: `batch.json`.
#[derive(Clone, Debug, Serialize)]
pub struct BatchReport {
    /// spinoff's version.
    pub spinoff_version: &'static str,
    /// The archive (resolved).
    pub archive: PathBuf,
    /// The output folder (resolved).
    pub out: PathBuf,
    /// The share taken.
    pub shard: Shard,
    /// Recordings (and unreadable folders) in the whole archive.
    pub archive_recordings: usize,
    /// The options that decide the results' bytes.
    pub options: ResultOptions,
    /// Why that backend.
    pub backend_selection: String,
    /// Whether inputs were judged by content hash.
    pub rehash: bool,
    /// Recordings in flight at once.
    pub jobs: usize,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Counts per status.
    pub totals: Totals,
    /// Per recording of this shard, in path order.
    pub recordings: Vec<RecordingReport>,
    /// Where this report was written.
    pub report_path: PathBuf,
    /// Where `archive.csv` was written (unsharded runs only).
    pub archive_csv: Option<PathBuf>,
    /// Folders of OUT left out of `archive.csv` because they could not be read.
    pub archive_csv_skipped: Vec<Unreadable>,
}

/// A folder that could not be read, and why.
#[derive(Clone, Debug, Serialize)]
pub struct Unreadable {
    /// The folder, relative to OUT.
    pub folder: String,
    /// Why.
    pub reason: String,
}

impl BatchReport {
    /// Whether any recording failed.
    pub fn any_failed(&self) -> bool {
        self.totals.failed.recordings > 0
    }
}

/// A recording of this shard, and what is known before processing it.
struct Item {
    found: Found,
    manifest: PathBuf,
    results: PathBuf,
    /// The inputs, or why they could not be read, or why the recording is refused.
    inputs: std::result::Result<Inputs, String>,
}

/// Runs the batch on `engine` (`selection` says why that engine) and writes
/// `batch.json` (`batch.shard-I-of-N.json` for a shard) and, unsharded,
/// `archive.csv`. Errors are the run's own (usage, an unreadable archive, an
/// unwritable OUT); a recording's failure is in the report instead.
pub fn run(opts: &BatchOptions, engine: &Engine, selection: &str) -> Result<BatchReport> {
    let wall = Instant::now();
    let commit_every_s = commit_every_s(|k| std::env::var_os(k))?;
    let (archive, out) = check_paths(&opts.archive, &opts.out)?;
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let options = ResultOptions::new(engine, &opts.output);

    let walked = walk::walk(&archive, MANIFEST, true, Some(&out));
    let archive_recordings = walked.found.len() + walked.unreadable.len();
    let items = items(&archive, &out, &walked, opts.shard, &options);

    let threads = rayon::current_num_threads().max(1);
    let jobs = match opts.jobs {
        0 => threads,
        j => j.min(threads),
    };
    let reports = run_items(&items, engine, selection, opts, jobs, commit_every_s);

    let mut totals = Totals::default();
    for r in &reports {
        let c = match r.status {
            Status::Done => &mut totals.done,
            Status::Skipped => &mut totals.skipped,
            Status::Failed => &mut totals.failed,
        };
        c.recordings += 1;
        c.bytes += r.bytes;
    }
    let report_path = out.join(if opts.shard.is_all() {
        "batch.json".to_string()
    } else {
        format!(
            "batch.shard-{}-of-{}.json",
            opts.shard.index, opts.shard.count
        )
    });
    // Built before batch.json is written, written after: a failure to write
    // the table never costs the report.
    let table = opts.shard.is_all().then(|| archive_csv::build(&out));
    let archive_csv = table.as_ref().map(|_| out.join(archive_csv::FILE));
    let archive_csv_skipped = table
        .as_ref()
        .map(|t| {
            t.unreadable
                .iter()
                .map(|(folder, reason)| Unreadable {
                    folder: folder.clone(),
                    reason: reason.clone(),
                })
                .collect()
        })
        .unwrap_or_default();
    let report = BatchReport {
        spinoff_version: env!("CARGO_PKG_VERSION"),
        archive,
        out,
        shard: opts.shard,
        archive_recordings,
        options,
        backend_selection: selection.to_string(),
        rehash: opts.rehash,
        jobs,
        threads,
        wall_s: wall.elapsed().as_secs_f64(),
        totals,
        recordings: reports,
        report_path: report_path.clone(),
        archive_csv,
        archive_csv_skipped,
    };
    let mut json = serde_json::to_vec_pretty(&report).map_err(|e| Error::Output {
        path: report_path.clone(),
        reason: e.to_string(),
    })?;
    json.push(b'\n');
    crate::output::write_file_atomic(&report_path, &json)?;
    if let (Some(table), Some(path)) = (&table, &report.archive_csv) {
        crate::output::write_file_atomic(path, table.csv.as_bytes())?;
    }
    Ok(report)
}

/// The variable that bounds the processing time of a commit group.
pub const COMMIT_EVERY_S: &str = "SPINOFF_COMMIT_EVERY_S";

/// The processing time (s) at which staged results are committed:
/// [`COMMIT_EVERY_S`] when set, else [`stage::GROUP_WORK_S`].
fn commit_every_s(var: impl Fn(&str) -> Option<OsString>) -> Result<f64> {
    let Some(v) = var(COMMIT_EVERY_S) else {
        return Ok(stage::GROUP_WORK_S);
    };
    let text = v.to_string_lossy();
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s >= 0.0 => Ok(s),
        _ => Err(Error::Usage(format!(
            "{COMMIT_EVERY_S}=`{text}` is not a number of seconds ≥ 0 (the processing time after which batch makes staged results durable; 0 commits each recording alone)"
        ))),
    }
}

/// The archive and OUT resolved, refusing either inside the other.
fn check_paths(archive: &Path, out: &Path) -> Result<(PathBuf, PathBuf)> {
    let meta = std::fs::metadata(archive).map_err(|e| Error::io(archive, e))?;
    if !meta.is_dir() {
        return Err(Error::Usage(format!(
            "{}: the archive must be a folder (for one recording use `spinoff process`)",
            archive.display()
        )));
    }
    let a = walk::resolve(archive)?;
    let o = walk::resolve(out)?;
    if o.starts_with(&a) {
        return Err(Error::Usage(format!(
            "the output folder {} lies inside the archive {}: batch never writes into the archive; choose an output folder outside it",
            o.display(),
            a.display()
        )));
    }
    if a.starts_with(&o) {
        return Err(Error::Usage(format!(
            "the archive {} lies inside the output folder {}: results could overwrite recordings; choose an output folder beside the archive",
            a.display(),
            o.display()
        )));
    }
    Ok((a, o))
}

/// This shard's recordings with their inputs read (in parallel: a stat and
/// a small file each), in path order.
fn items(
    archive: &Path,
    out: &Path,
    walked: &walk::Walk,
    shard: Shard,
    options: &ResultOptions,
) -> Vec<Item> {
    use rayon::prelude::*;
    let all: HashSet<&Vec<OsString>> = walked.found.iter().map(|f| &f.components).collect();
    let mut items: Vec<Item> = walked
        .found
        .par_iter()
        .filter(|f| shard.contains(&f.relative()))
        .map(|found| {
            let manifest = found.under(archive).join(MANIFEST);
            let results = found.under(out);
            let nested = (1..found.components.len())
                .map(|n| found.components[..n].to_vec())
                .find(|prefix| all.contains(prefix));
            let inputs = if found.components.is_empty() {
                Err(format!(
                    "{}: the archive's own folder holds a manifest, so its results would be the output folder itself; run batch on the folder above, or `spinoff process` on this recording",
                    manifest.display()
                ))
            } else if let Some(prefix) = nested {
                let outer = Found { components: prefix };
                Err(format!(
                    "{}: lies inside the recording `{}`, whose results folder would hold this one's; move it out of that recording's folder",
                    manifest.display(),
                    outer.relative()
                ))
            } else {
                Inputs::read(&manifest, options).map_err(|e| e.to_string())
            };
            Item {
                found: found.clone(),
                manifest,
                results,
                inputs,
            }
        })
        .collect();
    for (found, e) in &walked.unreadable {
        if shard.contains(&found.relative()) {
            items.push(Item {
                found: found.clone(),
                manifest: found.under(archive),
                results: found.under(out),
                inputs: Err(format!("cannot search this folder: {e}")),
            });
        }
    }
    items.sort_by(|a, b| a.found.cmp(&b.found));
    items
}

/// Runs every item, at most `jobs` at once, as tasks of the rayon pool.
fn run_items(
    items: &[Item],
    engine: &Engine,
    selection: &str,
    opts: &BatchOptions,
    jobs: usize,
    commit_every_s: f64,
) -> Vec<RecordingReport> {
    let bytes: u64 = items
        .iter()
        .filter_map(|i| i.inputs.as_ref().ok())
        .map(Inputs::bytes)
        .sum();
    let bar = ArchiveBar::new(bytes, items.len(), opts.quiet);
    let reports: Vec<Mutex<Option<RecordingReport>>> =
        items.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let pending = Mutex::new(Group::default());
    // Opened before any results are written (its `syncfs` reports errors
    // from then on).
    let syncer = stage::Syncer::new(&opts.out);
    let ctx = Ctx {
        items,
        engine,
        selection,
        opts,
        bar: &bar,
        reports: &reports,
        next: &next,
        pending: &pending,
        syncer: &syncer,
        commit_every_s,
    };
    rayon::scope(|s| {
        for _ in 0..jobs.max(1) {
            spawn_next(s, &ctx);
        }
    });
    // The last, partial group.
    let rest = std::mem::take(&mut *pending.lock().unwrap_or_else(|p| p.into_inner()));
    ctx.commit(rest);
    bar.finish();
    reports
        .into_iter()
        .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// What the tasks share.
struct Ctx<'a> {
    items: &'a [Item],
    engine: &'a Engine,
    selection: &'a str,
    opts: &'a BatchOptions,
    bar: &'a ArchiveBar,
    reports: &'a [Mutex<Option<RecordingReport>>],
    next: &'a AtomicUsize,
    /// Staged results waiting to be committed together.
    pending: &'a Mutex<Group>,
    /// How they are made durable.
    syncer: &'a stage::Syncer,
    /// The processing time at which a group is committed, s.
    commit_every_s: f64,
}

/// Recordings staged and not yet committed ([`stage::commit`]).
#[derive(Default)]
struct Group {
    /// Item index, its report (done, if the commit succeeds), its results.
    staged: Vec<(usize, RecordingReport, stage::Staged)>,
    /// Their processing time, s: what a crash now would cost.
    work_s: f64,
}

impl Ctx<'_> {
    /// Records a recording's final report.
    fn finish(&self, i: usize, report: RecordingReport) {
        self.bar.one_finished(&report, self.opts.quiet);
        *self.reports[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(report);
    }

    /// Adds staged results to the pending group, and commits the group
    /// once it holds `commit_every_s` of work or
    /// [`stage::GROUP_RECORDINGS`] recordings.
    fn stage(&self, i: usize, report: RecordingReport, staged: stage::Staged) {
        let full = {
            let mut group = self.pending.lock().unwrap_or_else(|p| p.into_inner());
            group.work_s += report.seconds;
            group.staged.push((i, report, staged));
            let full = group.work_s >= self.commit_every_s
                || group.staged.len() >= stage::GROUP_RECORDINGS;
            full.then(|| std::mem::take(&mut *group))
        };
        if let Some(group) = full {
            self.commit(group);
        }
    }

    /// Commits a group (outside the lock: the other tasks keep processing)
    /// and records each recording's outcome.
    fn commit(&self, group: Group) {
        if group.staged.is_empty() {
            return;
        }
        let (meta, staged): (Vec<_>, Vec<_>) = group
            .staged
            .into_iter()
            .map(|(i, report, staged)| ((i, report), staged))
            .unzip();
        let targets: Vec<PathBuf> = staged.iter().map(|s| s.target().to_path_buf()).collect();
        let outcomes = catch_unwind(AssertUnwindSafe(|| stage::commit(self.syncer, staged)))
            .unwrap_or_else(|panic| {
                let what = panic_text(&*panic);
                let failed = |path: &PathBuf| Error::Output {
                    path: path.clone(),
                    reason: format!("internal error (please report): {what}"),
                };
                targets.iter().map(|t| Err(failed(t))).collect()
            });
        for ((i, mut report), outcome) in meta.into_iter().zip(outcomes) {
            if let Err(e) = outcome {
                report.status = Status::Failed;
                report.reason = Some(e.to_string());
            }
            self.finish(i, report);
        }
    }
}

/// The message of a caught panic.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Spawns a task for the next item; the task spawns its successor when it
/// is done, so at most `jobs` tasks ever exist and a thread that steals one
/// while waiting inside another recording runs one recording, not the rest
/// of the archive.
fn spawn_next<'s>(s: &rayon::Scope<'s>, ctx: &'s Ctx<'s>) {
    let i = ctx.next.fetch_add(1, Ordering::Relaxed);
    if i >= ctx.items.len() {
        return;
    }
    s.spawn(move |s| {
        match run_one(&ctx.items[i], ctx) {
            (report, None) => ctx.finish(i, report),
            (report, Some(staged)) => ctx.stage(i, report, staged),
        }
        spawn_next(s, ctx);
    });
}

/// One recording: skip, process, or fail, never panic. Processed results
/// come back staged, with the report they get once committed.
fn run_one(item: &Item, ctx: &Ctx<'_>) -> (RecordingReport, Option<stage::Staged>) {
    let start = Instant::now();
    let (status, reason, bytes, staged) = match &item.inputs {
        Err(reason) => (Status::Failed, Some(reason.clone()), 0, None),
        Ok(inputs) => {
            let bytes = inputs.bytes();
            let outcome = catch_unwind(AssertUnwindSafe(|| process_one(item, inputs.clone(), ctx)));
            match outcome {
                Ok(Ok(None)) => (Status::Skipped, None, bytes, None),
                Ok(Ok(Some(staged))) => (Status::Done, None, bytes, Some(staged)),
                Ok(Err(e)) => (Status::Failed, Some(e.to_string()), bytes, None),
                Err(panic) => {
                    let reason = format!(
                        "{}: internal error (please report): {}",
                        item.manifest.display(),
                        panic_text(&*panic)
                    );
                    (Status::Failed, Some(reason), bytes, None)
                }
            }
        }
    };
    let report = RecordingReport {
        recording: item.found.relative(),
        manifest: item.manifest.clone(),
        results: item.results.clone(),
        status,
        reason,
        bytes,
        seconds: start.elapsed().as_secs_f64(),
    };
    (report, staged)
}

/// Skips the recording (`None`) or processes it and stages its results.
fn process_one(item: &Item, mut inputs: Inputs, ctx: &Ctx<'_>) -> Result<Option<stage::Staged>> {
    let stored = Identity::load(&item.results);
    if ctx.opts.rehash {
        inputs.rehash()?;
    }
    if let Some(stored) = &stored
        && inputs.identity.matches(stored)
    {
        if ctx.opts.rehash && *stored != inputs.identity {
            // Same content under new times: record them, so a run
            // without --rehash recognises the results again.
            stage::refresh_identity(&item.results, &inputs.identity)?;
        }
        return Ok(None);
    }
    let recording = Recording::open(&item.manifest)?;
    let results = process(&recording, ctx.engine, ctx.selection, &Progress::hidden())?;
    drop(recording);
    let staged = stage::prepare(&item.results, &results, &inputs.identity, &ctx.opts.output)?;
    Ok(Some(staged))
}

/// The archive-wide progress bar on stderr (a terminal only): bytes,
/// recordings, rate, ETA.
struct ArchiveBar {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    finished: AtomicUsize,
    failed: AtomicUsize,
}

impl ArchiveBar {
    fn new(bytes: u64, recordings: usize, quiet: bool) -> ArchiveBar {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(bytes);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:30}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_message(format!("0/{recordings} recordings"));
            bar
        });
        ArchiveBar {
            bar,
            total: recordings,
            finished: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
        }
    }

    fn one_finished(&self, report: &RecordingReport, quiet: bool) {
        let finished = self.finished.fetch_add(1, Ordering::Relaxed) + 1;
        let failed =
            self.failed.load(Ordering::Relaxed) + usize::from(report.status == Status::Failed);
        if report.status == Status::Failed {
            self.failed.fetch_add(1, Ordering::Relaxed);
            if !quiet {
                let line = format!(
                    "spinoff: failed: {}: {}",
                    report.recording,
                    report.reason.as_deref().unwrap_or("")
                );
                match &self.bar {
                    Some(bar) => bar.println(line),
                    None => eprintln!("{line}"),
                }
            }
        }
        if let Some(bar) = &self.bar {
            let failed = if failed > 0 {
                format!(", {failed} failed")
            } else {
                String::new()
            };
            bar.set_message(format!("{finished}/{} recordings{failed}", self.total));
            bar.inc(report.bytes);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// What [`merge`] did.
#[derive(Debug)]
pub struct MergeReport {
    /// `archive.csv`'s path.
    pub path: PathBuf,
    /// Results folders in it.
    pub recordings: usize,
    /// Rows (gyros and pairs).
    pub rows: usize,
    /// Folders that could not be read, and why.
    pub unreadable: Vec<(String, String)>,
}

/// Rebuilds `out/archive.csv` from the results folders under `out` (after
/// shards were copied together, or at any time).
pub fn merge(out: &Path) -> Result<MergeReport> {
    let meta = std::fs::metadata(out).map_err(|e| Error::io(out, e))?;
    if !meta.is_dir() {
        return Err(Error::Usage(format!(
            "{}: not a folder of batch results",
            out.display()
        )));
    }
    let table = archive_csv::write(out)?;
    Ok(MergeReport {
        path: out.join(archive_csv::FILE),
        recordings: table.recordings,
        rows: table.csv.lines().count().saturating_sub(1),
        unreadable: table.unreadable,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commit_every_s_reads_its_variable_and_refuses_bad_values() {
        let with = |v: Option<&str>| {
            commit_every_s(|k| {
                assert_eq!(k, COMMIT_EVERY_S);
                v.map(OsString::from)
            })
        };
        assert_eq!(with(None).unwrap(), stage::GROUP_WORK_S);
        assert_eq!(with(Some("0")).unwrap(), 0.0);
        assert_eq!(with(Some(" 2.5 ")).unwrap(), 2.5);
        for bad in ["-1", "soon", "", "inf", "NaN"] {
            let e = with(Some(bad)).unwrap_err().to_string();
            assert!(
                e.contains(COMMIT_EVERY_S) && e.contains(&format!("`{bad}`")),
                "{e}"
            );
        }
    }
}
