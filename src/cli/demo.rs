//! `spinoff demo`: the patent's experiment end to end on a fresh machine.
//!
//! Simulates `patent-example` (λ = 36°, α = 0; a forward/reverse pair at 2, 1,
//! 0.5, 0.2, 0.1, 0.05 rotations/s; a static tilt plus a slow wobble),
//! processes it, and prints, per rotation rate, the true tilt against what
//! comes back: the single forward gyro with the Earth correction, without
//! it, and the counter-rotating pair. Each recovered series is fitted with
//! `mean + wobble` at the known wobble frequency, so the mean is not biased
//! by a partial wobble cycle.

use std::path::Path;

use spinoff::Result;
use spinoff::backend::BackendKind;
use spinoff::process::Results;
use spinoff::sim::{SimConfig, simulate};

/// Runs the demo into `out` (`out/recording`, `out/results`).
pub fn run(out: &Path, backend: BackendKind, quiet: bool) -> Result<()> {
    let cfg = SimConfig::preset("patent-example")?;
    let sim = simulate(&cfg)?;
    let manifest = sim.write(&out.join("recording"))?;
    let results_dir = out.join("results");
    let opts = spinoff::output::OutputOptions::default();
    let results = super::process::run(&manifest, &results_dir, backend, &opts, true)?;
    print_comparison(&results, &sim.truth);
    if !quiet {
        let s = &results.summary;
        println!();
        println!(
            "backend {} ({}): {:.1} MB in {:.3} s",
            s.backend,
            s.backend_detail,
            s.bytes_processed as f64 / 1e6,
            s.kernel_s
        );
        println!("recording  {}", manifest.display());
        println!("results    {}", results_dir.display());
        for f in [
            "revolutions.csv",
            "revolutions.npy",
            "pairs.csv",
            "summary.json",
            "tilt.svg",
        ] {
            println!("  {}", results_dir.join(f).display());
        }
        println!(
            "open in numpy: np.load('{}')['tilt_z_urad']",
            results_dir.join("revolutions.npy").display()
        );
    }
    Ok(())
}

/// `(mean, wobble amplitude)` of `v(t) ≈ m + a·cos ωt + b·sin ωt` by least squares.
fn mean_and_wobble(t: &[f64], v: &[f64], omega: f64) -> (f64, f64) {
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    for (&ti, &vi) in t.iter().zip(v) {
        let row = [1.0, (omega * ti).cos(), (omega * ti).sin()];
        for ((ata_r, atb_r), &x) in ata.iter_mut().zip(atb.iter_mut()).zip(&row) {
            for (a, &y) in ata_r.iter_mut().zip(&row) {
                *a += x * y;
            }
            *atb_r += x * vi;
        }
    }
    match solve3(ata, atb) {
        Some([m, a, b]) => (m, a.hypot(b)),
        None => (f64::NAN, f64::NAN),
    }
}

/// Gaussian elimination with partial pivoting.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let pivot_row = a[col];
        for r in col + 1..3 {
            let f = a[r][col] / pivot_row[col];
            for (x, &p) in a[r].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let s: f64 = (r + 1..3).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

fn print_comparison(results: &Results, truth: &spinoff::sim::Truth) {
    println!(
        "spinoff demo: the patent's experiment (JP2016-161361A example 1), simulated and recovered"
    );
    println!(
        "TA4265-like FOG, 100 Hz, ±180° wrap; λ = 36°, α = 0; tilt = static + wobble; values in µrad"
    );
    println!("mean of each series from a fit `mean + wobble` at the known wobble frequency");
    println!();
    println!(
        "{:>6} | {:>15} | {:>15} | {:>15} | {:>15} | {:>15} | {:>13}",
        "rot/s",
        "true z, x",
        "1 gyro+Earth",
        "1 gyro, no Earth",
        "pair",
        "pair err",
        "wobble tr/pr"
    );
    println!("{}", "-".repeat(6 + 6 * 18 + 1));
    let m = &results.summary.manifest;
    for (p, entry) in m.pair.iter().enumerate() {
        let Some(f) = m.gyro.iter().position(|g| g.name == entry.forward) else {
            continue;
        };
        let gt = &truth.gyros[f];
        let omega_w = std::f64::consts::TAU * gt.rotation_hz.abs() / gt.wobble_revolutions;
        let rows: Vec<_> = results
            .rows
            .iter()
            .filter(|r| r.gyro as usize == f && r.complete && r.valid)
            .collect();
        let t: Vec<f64> = rows.iter().map(|r| r.mid_s).collect();
        let fit = |v: Vec<f64>, t: &[f64]| mean_and_wobble(t, &v, omega_w);
        let (ez, _) = fit(rows.iter().map(|r| r.tilt_z_urad).collect(), &t);
        let (ex, _) = fit(rows.iter().map(|r| r.tilt_x_urad).collect(), &t);
        let (uz, _) = fit(rows.iter().map(|r| r.tilt_z_uncorrected_urad).collect(), &t);
        let (ux, _) = fit(rows.iter().map(|r| r.tilt_x_uncorrected_urad).collect(), &t);
        let prs: Vec<_> = results
            .pairs
            .iter()
            .filter(|r| r.pair as usize == p && r.valid)
            .collect();
        let pt: Vec<f64> = prs.iter().map(|r| r.time_s).collect();
        let (pz, wz) = fit(prs.iter().map(|r| r.tilt_z_urad).collect(), &pt);
        let (px, _) = fit(prs.iter().map(|r| r.tilt_x_urad).collect(), &pt);
        println!(
            "{:>6} | {:>7.2},{:>7.2} | {:>7.2},{:>7.2} | {:>7.2},{:>7.2} | {:>7.2},{:>7.2} | {:>7.2},{:>7.2} | {:>5.1}/{:<6.1}",
            gt.rotation_hz,
            gt.tilt_z_urad,
            gt.tilt_x_urad,
            ez,
            ex,
            uz,
            ux,
            pz,
            px,
            pz - gt.tilt_z_urad,
            px - gt.tilt_x_urad,
            gt.wobble_urad,
            wz
        );
    }
    println!();
    println!(
        "Without the Earth correction a single gyro is off by ωz/ωr in x and ωx/ωr in z (137 µrad at"
    );
    println!(
        "0.05 rot/s for λ = 36°); the pair cancels Earth rotation with no site data. The wobble comes back"
    );
    println!(
        "slightly attenuated: each revolution's estimate averages the deflection over two periods."
    );
}
