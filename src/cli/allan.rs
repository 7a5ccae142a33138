//! `spinoff allan`: the Allan deviation of every gyro of a recording.

use std::time::Instant;

use spinoff::Result;
use spinoff::allan::output::{RunInfo, write};
use spinoff::allan::{Kind, Taus, of_recording};
use spinoff::recording::Recording;

/// Options of `spinoff allan`.
#[derive(Debug, clap::Args)]
pub struct AllanArgs {
    /// The recording's manifest.toml (static, `rotation_hz = 0`, or rotating).
    pub manifest: std::path::PathBuf,
    /// Results directory (written atomically).
    #[arg(short, long)]
    pub out: std::path::PathBuf,
    /// The deviation: overlapping Allan (oadev), non-overlapping (adev), modified (mdev).
    #[arg(long, value_enum, default_value_t = Kind::Oadev)]
    pub kind: Kind,
    /// Averaging times: octave (1, 2, 4, … τ0), decade (1, 2, 4, 10, …), all.
    #[arg(long, value_enum, default_value_t = Taus::Octave)]
    pub taus: Taus,
    /// Skip allan.svg.
    #[arg(long)]
    pub no_plot: bool,
}

/// Runs `spinoff allan`.
pub fn run(a: &AllanArgs, quiet: bool) -> Result<()> {
    let t = Instant::now();
    let rec = Recording::open(&a.manifest)?;
    spinoff::memory::populate_read(rec.npy.data_bytes());
    let gyros = of_recording(&rec, a.kind, a.taus)?;
    let wall_s = t.elapsed().as_secs_f64();
    let info = RunInfo {
        manifest_path: a.manifest.clone(),
        data_path: rec.data_path().to_path_buf(),
        sample_rate_hz: rec.manifest.sample_rate_hz,
        taus: a.taus,
        wall_s,
        plot: !a.no_plot,
    };
    let dir = write(&gyros, a.kind, &info, &a.out)?;
    if !quiet {
        print_table(&gyros);
        println!(
            "{} gyros × {} samples in {wall_s:.3} s; results in {}",
            gyros.len(),
            rec.samples_per_gyro,
            dir.display()
        );
    }
    Ok(())
}

fn print_table(gyros: &[spinoff::allan::GyroAllan]) {
    let show = |c: Option<spinoff::allan::fit::Coefficient>| {
        c.map_or("—".to_string(), |c| {
            format!(
                "{:.4e} ({:.3e}–{:.3e} s)",
                c.value, c.tau_min_s, c.tau_max_s
            )
        })
    };
    println!(
        "{:<12} {:>30} {:>30} {:>30}",
        "gyro", "ARW N °/√h", "bias instab. B °/h", "RRW K °/h/√h"
    );
    for g in gyros {
        let c = &g.coefficients;
        println!(
            "{:<12} {:>30} {:>30} {:>30}",
            g.name,
            show(c.arw_deg_rth),
            show(c.bias_instability_deg_h),
            show(c.rrw_deg_h_rth)
        );
    }
}
