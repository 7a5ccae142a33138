//! `spinoff demo`: the patent's experiment under rigid-body physics, end to
//! end on a fresh machine. The computation and the screen are
//! [`spinoff::demo`]; this prints them and the files written.

use std::path::Path;

use spinoff::Result;
use spinoff::backend::BackendKind;

/// Runs the demo into `out` (`out/recording`, `out/results`, and the three
/// smaller recordings under `out/eq1`, `out/turning-ta4265`, `out/turning-nav`).
pub fn run(out: &Path, backend: BackendKind, quiet: bool) -> Result<()> {
    let report = spinoff::demo::run(out, backend)?;
    print!("{report}");
    if !quiet {
        let (name, detail, bytes, kernel_s) = &report.backend;
        let results_dir = &report.results_dir;
        println!();
        println!(
            "backend {name} ({detail}): {:.1} MB in {kernel_s:.3} s",
            *bytes as f64 / 1e6
        );
        println!("recording  {}", report.manifest.display());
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
            "also       {} (recording/, results/ each)",
            ["eq1", "turning-ta4265", "turning-nav"]
                .map(|d| out.join(d).display().to_string())
                .join(", ")
        );
        println!(
            "open in numpy: np.load('{}')['frame_rate_x_deg_h']",
            results_dir.join("revolutions.npy").display()
        );
    }
    Ok(())
}
