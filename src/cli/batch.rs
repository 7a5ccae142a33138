//! `spinoff batch` and `spinoff merge`.

use std::path::{Path, PathBuf};

use spinoff::backend::{BackendKind, Engine};
use spinoff::batch::{self, BatchOptions, BatchReport, Shard, Status};
use spinoff::output::OutputOptions;
use spinoff::{Error, Result};

/// Options of `spinoff batch`.
#[derive(Debug, clap::Args)]
pub struct BatchArgs {
    /// The archive: a folder searched for `manifest.toml` files (only read).
    archive: PathBuf,
    /// Output folder: results per recording at the same relative path, plus
    /// batch.json and archive.csv.
    #[arg(short, long)]
    out: PathBuf,
    /// Take shard I of N (0 ≤ I < N): a fixed share by a hash of each
    /// recording's relative path. `slurm`: in a Slurm job array
    /// (`sbatch --array=0-N-1`), task SLURM_ARRAY_TASK_ID's shard of N.
    #[arg(long, value_name = "I/N|slurm", default_value = "0/1", value_parser = parse_shard)]
    shard: ShardArg,
    /// Recordings processed at once (default: SLURM_CPUS_PER_TASK when set,
    /// else one per core; each shares the one thread pool, so the cores are
    /// never oversubscribed).
    #[arg(long, short, value_name = "N")]
    jobs: Option<usize>,
    /// Which backend computes the per-revolution statistics.
    #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
    backend: BackendKind,
    /// Judge input files by a hash of their whole content instead of their
    /// modification time (reads every file; finds changes that kept the time,
    /// recognises copies that did not).
    #[arg(long)]
    rehash: bool,
    /// Skip every CSV, allan.csv included (the .npy files hold the same rows).
    #[arg(long, conflicts_with = "csv")]
    no_csv: bool,
    /// Write each recording's row CSVs (revolutions.csv, pairs.csv). Without
    /// it a batch writes none of them, whatever their size: an archive's
    /// results stay a small part of the archive (the .npy files hold the
    /// same rows, archive.csv the per-recording means).
    #[arg(long)]
    csv: bool,
    /// Write the full f64 rows in revolutions.npy and pairs.npy instead of
    /// the lean ones (every column; as `spinoff process --full`).
    #[arg(long)]
    full: bool,
    /// Skip tilt.svg.
    #[arg(long)]
    no_plot: bool,
}

/// `--shard`: a fixed `I/N`, or `slurm` (resolved from the environment).
#[derive(Clone, Debug)]
enum ShardArg {
    Fixed(Shard),
    Slurm,
}

fn parse_shard(s: &str) -> std::result::Result<ShardArg, String> {
    if s.trim() == "slurm" {
        Ok(ShardArg::Slurm)
    } else {
        s.parse().map(ShardArg::Fixed)
    }
}

/// `--jobs` when not given: `SLURM_CPUS_PER_TASK` (the cores Slurm gave this
/// task) when set, else 0 (one per pool thread).
fn default_jobs(var: impl Fn(&str) -> Option<String>) -> Result<usize> {
    const K: &str = "SLURM_CPUS_PER_TASK";
    match var(K) {
        None => Ok(0),
        Some(v) => match v.trim().parse::<usize>() {
            Ok(j) if j > 0 => Ok(j),
            _ => Err(Error::Usage(format!(
                "{K}=`{v}` is not a positive integer (it sets the default of --jobs; give --jobs N)"
            ))),
        },
    }
}

/// Runs `spinoff batch`; exit 1 when any recording failed.
pub fn run(args: BatchArgs, quiet: bool) -> Result<()> {
    // (lossily: a value that is not UTF-8 is refused as a bad value, not unset)
    let env = |k: &str| std::env::var_os(k).map(|v| v.to_string_lossy().into_owned());
    let jobs = match args.jobs {
        Some(0) => return Err(Error::Usage("--jobs must be at least 1".into())),
        Some(j) => j,
        None => default_jobs(env)?,
    };
    let shard = match args.shard {
        ShardArg::Fixed(s) => s,
        ShardArg::Slurm => Shard::from_slurm(env).map_err(Error::Usage)?,
    };
    let (engine, why) = Engine::select(args.backend)?;
    if !quiet {
        eprintln!("spinoff: {why}");
    }
    let opts = BatchOptions {
        archive: args.archive,
        out: args.out,
        shard,
        jobs,
        output: OutputOptions {
            revolutions_csv: !args.no_csv,
            csv_always: args.csv,
            // Row CSVs only with --csv (a batch prints no per-recording
            // notes; summary.json's `outputs` says "skipped").
            csv_row_limit: 0,
            full: args.full,
            plot: !args.no_plot,
            // (batch syncs its results whatever this says: see batch::stage)
            durable: true,
        },
        rehash: args.rehash,
        quiet,
    };
    let report = batch::run(&opts, &engine, &why)?;
    for u in &report.archive_csv_skipped {
        eprintln!("spinoff: archive.csv: skipped {}: {}", u.folder, u.reason);
    }
    if quiet {
        print_failures(&report, true);
    } else {
        print_table(&report);
    }
    if report.any_failed() {
        let t = report.totals;
        return Err(Error::Recording {
            path: report.report_path.clone(),
            reason: format!(
                "{} of {} recordings failed (listed above and in this file); the others are done",
                t.failed.recordings,
                t.failed.recordings + t.done.recordings + t.skipped.recordings
            ),
        });
    }
    Ok(())
}

/// The final table: done / skipped / failed with counts and bytes, then each failure.
fn print_table(r: &BatchReport) {
    let t = &r.totals;
    let n = t.done.recordings + t.skipped.recordings + t.failed.recordings;
    let share = if r.shard.is_all() {
        String::new()
    } else {
        format!(
            " (shard {} of the archive's {})",
            r.shard, r.archive_recordings
        )
    };
    println!(
        "batch: {n} recordings{share} in {} → {}, {} jobs on {} threads, backend {}, {:.2} s",
        r.archive.display(),
        r.out.display(),
        r.jobs,
        r.threads,
        r.options.backend,
        r.wall_s
    );
    println!("{:<8} {:>10} {:>12}", "status", "recordings", "bytes");
    for (name, c) in [
        ("done", t.done),
        ("skipped", t.skipped),
        ("failed", t.failed),
    ] {
        println!(
            "{name:<8} {:>10} {:>12}",
            c.recordings,
            human_bytes(c.bytes)
        );
    }
    print_failures(r, false);
    if t.done.recordings == 0 {
        match t.failed.recordings {
            0 => println!("nothing to do: every recording's results are up to date"),
            f => println!(
                "nothing to do: every recording's results are up to date but the {f} that failed (above: fix or remove them)"
            ),
        }
    }
    println!("report: {}", r.report_path.display());
    match &r.archive_csv {
        Some(p) => println!("archive table: {}", p.display()),
        None => println!(
            "archive table: run `spinoff merge {}` once every shard is done",
            r.out.display()
        ),
    }
}

fn print_failures(r: &BatchReport, to_stderr: bool) {
    for rec in r.recordings.iter().filter(|x| x.status == Status::Failed) {
        let line = format!(
            "FAILED {}: {}",
            rec.recording,
            rec.reason.as_deref().unwrap_or("")
        );
        if to_stderr {
            eprintln!("spinoff: {line}");
        } else {
            println!("{line}");
        }
    }
}

fn human_bytes(b: u64) -> String {
    let b = b as f64;
    match b {
        _ if b >= 1e12 => format!("{:.2} TB", b / 1e12),
        _ if b >= 1e9 => format!("{:.2} GB", b / 1e9),
        _ if b >= 1e6 => format!("{:.2} MB", b / 1e6),
        _ if b >= 1e3 => format!("{:.2} kB", b / 1e3),
        _ => format!("{b} B"),
    }
}

/// Runs `spinoff merge OUT`: rebuilds OUT/archive.csv; exit 1 when a results
/// folder could not be read.
pub fn merge(out: &Path, quiet: bool) -> Result<()> {
    let m = batch::merge(out)?;
    for (folder, why) in &m.unreadable {
        eprintln!("spinoff: skipped {folder}: {why}");
    }
    if !quiet {
        println!(
            "{}: {} rows from {} results folders",
            m.path.display(),
            m.rows,
            m.recordings
        );
    }
    if !m.unreadable.is_empty() {
        return Err(Error::Output {
            path: m.path,
            reason: format!(
                "{} results folder(s) could not be read and are missing from it (listed above)",
                m.unreadable.len()
            ),
        });
    }
    Ok(())
}
