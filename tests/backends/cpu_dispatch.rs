//! The SIMD choice: `SPINOFF_CPU_SIMD` forces the portable fallback (CI and
//! machines without AVX run it), the choice is reported in `BackendInfo`
//! and `summary.json`, and `--backend auto` selects the CPU backend when no
//! GPU backend is available. The variable is set only in a child process
//! (`spinoff process`): setting it in this multi-threaded test binary would
//! race with every test that reads the environment.

use std::process::Command;

use crate::harness::{Case, check};
use spinoff::backend::cpu::{CpuBackend, SimdPath};
use spinoff::backend::{Backend, BackendKind, Engine};

#[test]
fn env_forces_the_fallback_and_the_choice_is_reported() {
    let best = CpuBackend::new();
    assert!(best.path().is_available());
    let info = best.info();
    assert_eq!(info.simd_path, Some(best.path().name()));
    assert!(info.detail.contains(best.path().detail()), "{info:?}");
    // Every available path, the portable one included, agrees with the reference.
    assert!(check(&Case::new(2.0, 777)) > 0);
    // A path this CPU lacks is refused, not silently replaced.
    for p in SimdPath::ALL {
        assert_eq!(CpuBackend::with_path(p).is_ok(), p.is_available());
    }
    let portable = CpuBackend::with_path(SimdPath::Portable).unwrap().info();
    assert!(
        portable.detail.contains("portable") && portable.detail.contains("forced"),
        "{portable:?}"
    );

    // The environment variable, in a child process.
    let dir = tempfile::tempdir().unwrap();
    let config = crate::common::pair_config("ideal", 2.0, 20.0, 36.0, 0.0, "");
    let (_, manifest) = crate::common::simulate_into(dir.path(), &config);
    let out = dir.path().join("results");
    let status = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(["process", "--quiet", "--backend", "cpu", "-o"])
        .arg(&out)
        .arg(&manifest)
        .env("SPINOFF_CPU_SIMD", "portable")
        .status()
        .expect("run spinoff");
    assert!(status.success());
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
    let detail = summary["backend_detail"].as_str().unwrap();
    assert!(
        detail.contains("portable") && detail.contains("(forced)"),
        "{detail}"
    );

    let (auto, why) = Engine::select(BackendKind::Auto).unwrap();
    if auto.backend().name() == "cpu" {
        assert!(why.contains("cpu"), "{why}");
    }
}
