//! `spinoff process`.

use std::path::Path;

use spinoff::Result;
use spinoff::backend::{BackendKind, Engine};
use spinoff::output::{OutputOptions, write_results};
use spinoff::process::{Results, process};
use spinoff::progress::Progress;
use spinoff::recording::Recording;

/// Processes `manifest` into `out` and prints a per-gyro table.
pub fn run(
    manifest: &Path,
    out: &Path,
    backend: BackendKind,
    opts: &OutputOptions,
    quiet: bool,
) -> Result<Results> {
    let rec = Recording::open(manifest)?;
    let (engine, why) = Engine::select(backend)?;
    if !quiet {
        eprintln!("spinoff: {why}");
    }
    let total: u64 = rec.npy.data_bytes().len() as u64;
    let progress = Progress::bytes(total, "processing", quiet);
    let results = process(&rec, &engine, &why, &progress)?;
    let written = write_results(&results, out, opts)?;
    if !quiet {
        print_table(&results);
        let s = &results.summary;
        println!(
            "{} backend: {:.1} MB in {:.3} s ({:.2} GB/s kernel); results in {}",
            s.backend,
            s.bytes_processed as f64 / 1e6,
            s.kernel_s,
            s.kernel_gb_per_s,
            written.dir.display()
        );
    }
    Ok(results)
}

/// The per-gyro and per-pair summary table.
pub fn print_table(results: &Results) {
    let s = &results.summary;
    let corrected = if s.earth_corrected {
        "Earth-corrected"
    } else {
        "NOT Earth-corrected (no [site])"
    };
    println!("single-gyro tilt, least squares, {corrected}; mean ± std over complete revolutions");
    println!(
        "{:<10} {:>8} {:>6} {:>22} {:>22} {:>18}",
        "gyro", "rot/s", "revs", "tilt_z_urad", "tilt_x_urad", "rate_offset_deg_h"
    );
    for g in &s.gyros {
        println!(
            "{:<10} {:>8} {:>6} {:>12.3} ± {:>7.3} {:>12.3} ± {:>7.3} {:>10.4} ± {:>6.4}",
            g.name,
            g.rotation_hz,
            g.revolutions_complete,
            g.tilt_z_urad.mean,
            g.tilt_z_urad.std,
            g.tilt_x_urad.mean,
            g.tilt_x_urad.std,
            g.rate_offset_deg_h.mean,
            g.rate_offset_deg_h.std
        );
    }
    if !s.pairs.is_empty() {
        println!("counter-rotating pairs (Earth rate cancelled, no site data used)");
        println!(
            "{:<16} {:>22} {:>22} {:>10} {:>10} {:>9} {:>16}",
            "pair", "tilt_z_urad", "tilt_x_urad", "ωx °/h", "ωz °/h", "lat °", "azimuth ° (α|α')"
        );
        for p in &s.pairs {
            println!(
                "{:<16} {:>12.3} ± {:>7.3} {:>12.3} ± {:>7.3} {:>10.4} {:>10.4} {:>9.3} {:>7.1}|{:<7.1}",
                format!("{}/{}", p.forward, p.reverse),
                p.tilt_z_urad.mean,
                p.tilt_z_urad.std,
                p.tilt_x_urad.mean,
                p.tilt_x_urad.std,
                p.omega_x_deg_h.mean,
                p.omega_z_deg_h.mean,
                p.latitude_deg,
                p.azimuth_candidates_deg[0],
                p.azimuth_candidates_deg[1]
            );
        }
    }
}
