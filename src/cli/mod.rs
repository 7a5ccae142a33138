//! Subcommands of the `spinoff` binary. Exit codes: 0 ok, 1 bad input, 2 usage.

mod demo;
mod info;
mod process;
mod simulate;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use spinoff::Result;
use spinoff::backend::BackendKind;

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
    /// Simulate the patent's experiment, process it, print true vs recovered tilt, plot.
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
    /// Process a recording into per-revolution tilt.
    Process {
        /// The recording's manifest.toml.
        manifest: PathBuf,
        /// Results directory (written atomically).
        #[arg(short, long)]
        out: PathBuf,
        /// Which backend computes the per-revolution statistics.
        #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
        backend: BackendKind,
        /// Skip revolutions.csv (revolutions.npy holds the same rows).
        #[arg(long)]
        no_csv: bool,
        /// Skip tilt.svg.
        #[arg(long)]
        no_plot: bool,
    },
    /// Describe a recording: shape, dtype, duration, revolutions per gyro, pairs.
    Info {
        /// The recording's manifest.toml.
        manifest: PathBuf,
    },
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
            no_plot,
        } => process::run(&manifest, &out, backend, !no_csv, !no_plot, quiet).map(|_| ()),
        Command::Info { manifest } => info::run(&manifest),
    }
}
