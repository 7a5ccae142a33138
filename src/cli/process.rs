//! `spinoff process`.

use std::path::Path;

use spinoff::Result;
use spinoff::backend::{BackendKind, Engine};
use spinoff::output::OutputOptions;
use spinoff::output::stream::process_to;
use spinoff::process::Summary;
use spinoff::progress::Progress;
use spinoff::recording::Recording;

/// Processes `manifest` into `out` and prints a per-gyro table.
pub fn run(
    manifest: &Path,
    out: &Path,
    backend: BackendKind,
    opts: &OutputOptions,
    quiet: bool,
) -> Result<Summary> {
    let rec = Recording::open(manifest)?;
    let (engine, why) = Engine::select(backend)?;
    if !quiet {
        eprintln!("spinoff: {why}");
    }
    let total: u64 = rec.npy.data_bytes().len() as u64;
    let progress = Progress::bytes(total, "processing", quiet);
    // Window by window on a long recording: memory bounded by a window of
    // rows, not the recording (`output::stream`).
    let (summary, written) = process_to(&rec, &engine, &why, &progress, out, opts)?;
    if !quiet {
        print_table(&summary);
        for note in &written.notes {
            println!("spinoff: {note}");
        }
        let s = &summary;
        println!(
            "{} backend: {:.1} MB in {:.3} s ({:.2} GB/s kernel); results in {}",
            s.backend,
            s.bytes_processed as f64 / 1e6,
            s.kernel_s,
            s.kernel_gb_per_s,
            written.dir.display()
        );
    }
    Ok(summary)
}

/// The per-gyro and per-pair summary table: each mean ± its standard
/// error (correlation between revolutions included), then the spread.
pub fn print_table(s: &Summary) {
    let earth = if s.earth_corrected {
        "Earth rate removed ([site])"
    } else {
        "Earth rate included (no [site])"
    };
    println!(
        "single gyros: the frame's angular rate about x and z (°/h; {earth}), mean ± standard error over complete revolutions; std in brackets"
    );
    println!(
        "{:<10} {:>7} {:>6} {:>30} {:>30} {:>26}",
        "gyro", "rot/s", "revs", "frame_rate_x_deg_h", "frame_rate_z_deg_h", "rate_offset_deg_h"
    );
    let cell = |st: &spinoff::solve::Stat, w: usize| {
        format!("{:>w$.4} ± {:<7.4} [{:.3}]", st.mean, st.sem, st.std, w = w)
    };
    for g in &s.gyros {
        println!(
            "{:<10} {:>7} {:>6} {:>30} {:>30} {:>26}",
            g.name,
            g.rotation_hz,
            g.revolutions_complete,
            cell(&g.frame_rate_x_deg_h, 10),
            cell(&g.frame_rate_z_deg_h, 10),
            cell(&g.rate_offset_deg_h, 8),
        );
    }
    if !s.pairs.is_empty() {
        println!(
            "counter-rotating pairs: the frame's total rate ωx, ωz (°/h, no site data used) and the north finding (±1σ)"
        );
        println!(
            "{:<16} {:>30} {:>30} {:>18} {:>28}",
            "pair", "omega_x_deg_h", "omega_z_deg_h", "latitude °", "azimuth ° (α | 180° − α)"
        );
        for p in &s.pairs {
            let n = &p.north;
            println!(
                "{:<16} {:>30} {:>30} {:>9.3} ± {:<6.3} {:>7.2} | {:<7.2} ± {:.2}",
                format!("{}/{}", p.forward, p.reverse),
                cell(&p.omega_x_deg_h, 10),
                cell(&p.omega_z_deg_h, 10),
                n.latitude_deg,
                n.latitude_sigma_deg,
                n.azimuth_candidates_deg[0],
                n.azimuth_candidates_deg[1],
                n.azimuth_sigma_deg,
            );
        }
    }
}
