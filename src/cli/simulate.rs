//! `spinoff simulate`.

use std::path::Path;

use spinoff::Result;
use spinoff::sim::{SimConfig, simulate};

/// Loads `config` (a file, or a preset name when no such file exists),
/// simulates and writes the recording to `out`.
pub fn run(config: &str, out: &Path, quiet: bool) -> Result<()> {
    let path = Path::new(config);
    let cfg = if path.exists() {
        SimConfig::load(path)?
    } else {
        SimConfig::preset(config)?
    };
    let sim = simulate(&cfg)?;
    let manifest = sim.write(out)?;
    if !quiet {
        println!(
            "simulated {} gyros × {} samples ({} physics) → {}",
            sim.manifest.gyro.len(),
            sim.shape.iter().product::<usize>() / sim.manifest.gyro.len(),
            cfg.physics.name(),
            manifest.display()
        );
    }
    Ok(())
}
