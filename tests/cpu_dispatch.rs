//! The SIMD choice: `SPINOFF_CPU_SIMD` forces the portable fallback (CI and
//! machines without AVX run it), the choice is reported by `describe`, and
//! `--backend auto` selects the CPU backend when no GPU backend is available.
//! One test in this binary, so setting the variable races with nothing.

mod cpu_support;

use cpu_support::{Case, check};
use spinoff::backend::cpu::{CpuBackend, SimdPath};
use spinoff::backend::{BackendKind, Engine};

#[test]
fn env_forces_the_fallback_and_the_choice_is_reported() {
    let best = CpuBackend::new();
    assert!(best.path().is_available());
    // SAFETY: this binary has a single test and sets the variable before
    // any other thread reads the environment.
    unsafe { std::env::set_var("SPINOFF_CPU_SIMD", "portable") };
    let forced = CpuBackend::new();
    assert_eq!(forced.path(), SimdPath::Portable);
    let text = spinoff::backend::Backend::describe(&forced);
    assert!(
        text.contains("portable") && text.contains("forced"),
        "{text}"
    );
    let (engine, why) = Engine::select(BackendKind::Cpu).unwrap();
    assert_eq!(engine.backend().name(), "cpu");
    assert!(engine.backend().describe().contains("portable"), "{why}");
    check(&Case::new(2.0, 777));
    // A path this CPU lacks is refused, not silently replaced.
    for p in SimdPath::ALL {
        assert_eq!(CpuBackend::with_path(p).is_ok(), p.is_available());
    }
    // SAFETY: as above.
    unsafe { std::env::remove_var("SPINOFF_CPU_SIMD") };
    let (auto, why) = Engine::select(BackendKind::Auto).unwrap();
    if auto.backend().name() == "cpu" {
        assert!(why.contains("cpu"), "{why}");
    }
}
