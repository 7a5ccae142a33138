//! `spinoff info`.

use std::path::Path;

use spinoff::Result;
use spinoff::plan::Plan;
use spinoff::recording::Recording;

/// Prints what a recording holds.
pub fn run(manifest: &Path) -> Result<()> {
    let rec = Recording::open(manifest)?;
    let m = &rec.manifest;
    let h = rec.npy.header();
    println!("manifest     {}", manifest.display());
    println!("data         {}", rec.data_path().display());
    println!(
        "array        shape {:?}, dtype {}, {:?}{}, npy v{}.{}",
        h.shape,
        h.dtype.descr(),
        m.layout,
        if h.fortran_order {
            " (Fortran order)"
        } else {
            ""
        },
        h.version.0,
        h.version.1
    );
    println!(
        "samples      {} per gyro at {} Hz = {:.3} s",
        rec.samples_per_gyro,
        m.sample_rate_hz,
        rec.samples_per_gyro as f64 / m.sample_rate_hz
    );
    println!(
        "quantity     {:?} in {:?}{}",
        m.quantity,
        m.unit,
        if m.wrap { ", wrapping at ±180°" } else { "" }
    );
    match &m.site {
        Some(s) => println!(
            "site         latitude {}°, azimuth {}° (clockwise from north)",
            s.latitude_deg, s.azimuth_deg
        ),
        None => println!("site         none (single-gyro tilt is not Earth-corrected)"),
    }
    println!("gyros        {}", m.gyro.len());
    println!(
        "  {:<12} {:>12} {:>12} {:>10} {:>9} {:>8}",
        "name", "rotation_hz", "samples/rev", "lag", "complete", "partial"
    );
    for g in &m.gyro {
        match Plan::new(g, m.sample_rate_hz, rec.samples_per_gyro, m.quantity) {
            Ok(p) => println!(
                "  {:<12} {:>12} {:>12.3} {:>10} {:>9} {:>8}",
                g.name,
                g.rotation_hz,
                p.samples_per_revolution(),
                if p.half().is_fractional() || p.full().is_fractional() {
                    "fractional"
                } else {
                    "integer"
                },
                p.complete_revolutions(),
                p.revolutions().len() - p.complete_revolutions()
            ),
            Err(e) => println!(
                "  {:<12} {:>12} cannot be processed: {e}",
                g.name, g.rotation_hz
            ),
        }
    }
    println!("pairs        {}", m.pair.len());
    for p in &m.pair {
        println!("  {} (forward) / {} (reverse)", p.forward, p.reverse);
    }
    Ok(())
}
