//! Subcommands of the `spinoff` binary. Exit codes: 0 ok, 1 bad input, 2 usage.

mod allan;
mod batch;
mod compare;
mod demo;
mod import;
mod info;
mod north;
mod process;
mod simulate;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use spinoff::Result;
use spinoff::backend::BackendKind;
use spinoff::output::OutputOptions;

/// Rate-offset-free tilt from rotating gyros (JP2016-161361A).
#[derive(Debug, Parser)]
#[command(name = "spinoff", version, about, long_about = None)]
pub struct Args {
    /// No progress bars, fewer messages.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The patent's experiment as a real FOG records it: a static tilt invisible, north found, a turning base tracked, each ± 1σ against the truth.
    Demo {
        /// Where to put the recording and the results.
        #[arg(short, long, default_value = "spinoff-demo")]
        out: PathBuf,
        /// Backend for processing.
        #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
        backend: BackendKind,
    },
    /// Simulate a recording from a configuration file (or a built-in preset name).
    Simulate {
        /// A simulator TOML file, or a preset name (`patent-example`).
        config: String,
        /// Output directory for manifest.toml + data.npy + truth.json.
        #[arg(short, long)]
        out: PathBuf,
    },
    /// Process a recording: per revolution and pair, the frame's bias-free rate and orientation change with 1σ, and the patent's tilt reading.
    ///
    /// On a real rate-integrating gyro (FOG, RLG, MEMS) on a rigid rig,
    /// `frame_rate_x_deg_h`, `frame_rate_z_deg_h` are the frame's angular rate
    /// ⊥ the spin axis over each revolution, free of the gyro's bias (Earth
    /// rate removed when the manifest has a [site]: the base's own rotation);
    /// `attitude_x_urad`, `attitude_z_urad` their running integral, the
    /// orientation change; a static tilt gives no signal. The `tilt_*` columns
    /// are the same numbers divided by the turntable rate: the tilt of the
    /// spin axis only in the patent's model (eq 1). Every number has a 1σ
    /// column (`*_sigma_*`); summary.json gives means with their standard
    /// errors and each pair's latitude and azimuth with 1σ.
    Process {
        /// The recording's manifest.toml.
        manifest: PathBuf,
        /// Results directory (written atomically).
        #[arg(short, long)]
        out: PathBuf,
        /// Which backend computes the per-revolution statistics.
        #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
        backend: BackendKind,
        /// Skip the CSVs: revolutions.csv and pairs.csv (the .npy files hold
        /// the same rows) and the Allan deviation of the per-revolution
        /// series (allan.csv).
        #[arg(long, conflicts_with = "csv")]
        no_csv: bool,
        /// Write revolutions.csv and pairs.csv whatever their size (by default
        /// each only up to 100000 rows; the .npy files hold every row).
        #[arg(long)]
        csv: bool,
        /// Write the full f64 rows (every column of revolutions.csv) in
        /// revolutions.npy and pairs.npy instead of the lean rows (f32 rates,
        /// packed flags, no derivable columns; README "Formats").
        #[arg(long)]
        full: bool,
        /// Skip tilt.svg.
        #[arg(long)]
        no_plot: bool,
        /// Sync the results to disk before they appear (durable across a
        /// power cut; they are atomic either way).
        #[arg(long)]
        fsync: bool,
    },
    /// Process every recording under an archive folder: atomic, resumable, shardable.
    Batch(batch::BatchArgs),
    /// Rebuild OUT/archive.csv from the results folders under OUT (e.g. after copying shards together).
    Merge {
        /// The batch output folder.
        out: PathBuf,
    },
    /// Describe a recording: shape, dtype, duration, revolutions per gyro, pairs.
    Info {
        /// The recording's manifest.toml.
        manifest: PathBuf,
    },
    /// Time the backends against this machine's read bandwidth, side by side.
    Bench(BenchArgs),
    /// List the GPU adapter wgpu would use (exit 1 when there is none).
    Adapters,
    /// Convert a logged CSV into a recording (data.npy + manifest.toml), streaming.
    Import(Box<import::ImportArgs>),
    /// Allan deviation of every gyro (static or rotating), with intervals and IEEE 952 coefficients.
    Allan(allan::AllanArgs),
    /// Static calibration, 180° reversal, one rotating gyro and the counter-rotating pair on one simulated rig: orientation-change error after each horizon, the Earth rate, what each needs.
    Compare(compare::CompareArgs),
    /// Latitude and azimuth ±1σ from each pair's mean ωx, ωz in a results directory; with a second run whose spin axis was turned by --offset-deg, the azimuth resolved between α and 180° − α. Writes north.json.
    North(north::NorthArgs),
}

/// Options of `spinoff bench`.
#[derive(Debug, clap::Args)]
struct BenchArgs {
    /// Gyros of the generated recording.
    #[arg(long, default_value_t = 64)]
    gyros: usize,
    /// Samples per gyro of the generated recording.
    #[arg(long, default_value_t = 4_194_304)]
    samples: usize,
    /// |rotation rate| (rotations/s, sampled at 100 Hz): 2 gives h = 25, 0.05 gives h = 1000.
    #[arg(long, default_value_t = 2.0)]
    rotation_hz: f64,
    /// Layout of the generated recording.
    #[arg(long, value_enum, default_value_t = LayoutArg::GyroMajor)]
    layout: LayoutArg,
    /// Dtype of the generated recording.
    #[arg(long, value_enum, default_value_t = DtypeArg::F4)]
    dtype: DtypeArg,
    /// Bench an existing recording instead of generating one.
    #[arg(long)]
    input: Option<PathBuf>,
    /// Timed runs per measurement (median and min–max are reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Backends to time (repeatable; default: reference, cpu, and gpu when available).
    #[arg(long = "backend", value_enum)]
    backends: Vec<BackendKind>,
    /// Also run both numpy peers (benches/numpy_peer.py, careful f64; benches/numpy_lean_peer.py, lean f32) and the default `process` on the same file: times, ratios and per-revolution agreement.
    #[arg(long)]
    vs_numpy: bool,
    /// Time `spinoff allan` against allantools (benches/allantools_peer.py)
    /// instead of the backends: octave τ on --gyros × --samples, all τ on
    /// 10⁵ samples side by side and on 10⁷ alone.
    #[arg(long)]
    vs_allantools: bool,
    /// Skip the end-to-end `spinoff process` timing (kernels only).
    #[arg(long)]
    no_end_to_end: bool,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Where generated recordings go (cached by their parameters).
    #[arg(long)]
    work_dir: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum LayoutArg {
    GyroMajor,
    SampleMajor,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum DtypeArg {
    F4,
    F8,
    I4,
    I2,
}

/// Runs a parsed command line.
pub fn run(args: Args) -> Result<()> {
    let quiet = args.quiet;
    match args.command {
        Command::Demo { out, backend } => demo::run(&out, backend, quiet),
        Command::Simulate { config, out } => simulate::run(&config, &out, quiet),
        Command::Process {
            manifest,
            out,
            backend,
            no_csv,
            csv,
            full,
            no_plot,
            fsync,
        } => {
            let opts = OutputOptions {
                revolutions_csv: !no_csv,
                csv_always: csv,
                full,
                plot: !no_plot,
                durable: fsync,
                ..OutputOptions::default()
            };
            process::run(&manifest, &out, backend, &opts, quiet).map(|_| ())
        }
        Command::Batch(b) => batch::run(b, quiet),
        Command::Merge { out } => batch::merge(&out, quiet),
        Command::Info { manifest } => info::run(&manifest),
        Command::Bench(b) => bench(b),
        Command::Import(a) => import::run(*a, quiet),
        Command::Allan(a) => allan::run(&a, quiet),
        Command::Compare(a) => compare::run(&a, quiet),
        Command::North(a) => north::run(&a, quiet),
        Command::Adapters => {
            let adapter = spinoff::backend::gpu::probe()?;
            println!("{adapter}");
            Ok(())
        }
    }
}

fn bench(b: BenchArgs) -> Result<()> {
    use spinoff::bench::{BenchOptions, run_bench};
    use spinoff::manifest::Layout;
    use spinoff::npy::Dtype;
    if b.vs_allantools {
        let o = spinoff::allan::bench::AllanBenchOptions {
            gyros: b.gyros,
            samples: b.samples,
            all_samples: 100_000,
            large_samples: 10_000_000,
            runs: b.runs,
            work_dir: b
                .work_dir
                .unwrap_or_else(|| std::env::temp_dir().join("spinoff-bench")),
            peer: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/allantools_peer.py"),
        };
        let report = spinoff::allan::bench::run(&o)?;
        if b.json {
            let text = serde_json::to_string_pretty(&report)
                .map_err(|e| spinoff::Error::Usage(e.to_string()))?;
            println!("{text}");
        } else {
            println!("{report}");
        }
        return Ok(());
    }
    let defaults = BenchOptions::default();
    let opts = BenchOptions {
        gyros: b.gyros,
        samples: b.samples,
        rotation_hz: b.rotation_hz,
        layout: match b.layout {
            LayoutArg::GyroMajor => Layout::GyroMajor,
            LayoutArg::SampleMajor => Layout::SampleMajor,
        },
        dtype: match b.dtype {
            DtypeArg::F4 => Dtype::F32,
            DtypeArg::F8 => Dtype::F64,
            DtypeArg::I4 => Dtype::I32,
            DtypeArg::I2 => Dtype::I16,
        },
        input: b.input,
        runs: b.runs,
        backends: if b.backends.is_empty() {
            defaults.backends
        } else {
            b.backends
        },
        vs_numpy: b.vs_numpy,
        end_to_end: !b.no_end_to_end,
        json: b.json,
        work_dir: b.work_dir.unwrap_or(defaults.work_dir),
    };
    let report = run_bench(&opts)?;
    if opts.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| spinoff::Error::Usage(e.to_string()))?;
        println!("{text}");
    } else {
        println!("{report}");
    }
    Ok(())
}
