//! Shared helpers for the integration tests: simulate → write → process.
#![allow(dead_code)]

use std::path::Path;

use spinoff::backend::{BackendKind, Engine};
use spinoff::process::{Results, process};
use spinoff::progress::Progress;
use spinoff::recording::Recording;
use spinoff::sim::{SimConfig, Simulated, simulate};

/// Simulates `toml` (a simulator configuration) into `dir`.
pub fn simulate_into(dir: &Path, toml: &str) -> (Simulated, std::path::PathBuf) {
    let cfg = SimConfig::parse(Path::new("test.toml"), toml)
        .unwrap_or_else(|e| panic!("config: {e}\n{toml}"));
    let sim = simulate(&cfg).expect("simulate");
    let manifest = sim.write(dir).expect("write recording");
    (sim, manifest)
}

/// Processes the recording at `manifest` with the reference backend.
pub fn process_reference(manifest: &Path) -> Results {
    let rec = Recording::open(manifest).expect("open recording");
    let (engine, why) = Engine::select(BackendKind::Reference).unwrap();
    process(&rec, &engine, &why, &Progress::hidden()).expect("process")
}

/// Simulates and processes in a temporary directory.
pub fn run(toml: &str) -> (Simulated, Results) {
    let dir = tempfile::tempdir().unwrap();
    let (sim, manifest) = simulate_into(dir.path(), toml);
    let results = process_reference(&manifest);
    (sim, results)
}

/// A two-gyro counter-rotating configuration.
pub fn pair_config(
    sensor: &str,
    rate_hz: f64,
    duration_s: f64,
    latitude_deg: f64,
    azimuth_deg: f64,
    extra_gyro_keys: &str,
) -> String {
    format!(
        r#"
sensor = "{sensor}"
sample_rate_hz = 100.0
duration_s = {duration_s}
dtype = "f8"
seed = 7
physics = "patent-eq1"
[site]
latitude_deg = {latitude_deg}
azimuth_deg = {azimuth_deg}
[tilt]
x_urad = 40.0
z_urad = -25.0
[[gyro]]
name = "f"
rotation_hz = {rate_hz}
phase0_deg = 10.0
{extra_gyro_keys}
[[gyro]]
name = "r"
rotation_hz = -{rate_hz}
phase0_deg = 55.0
{extra_gyro_keys}
[[pair]]
forward = "f"
reverse = "r"
"#
    )
}
