//! The instruction-set choice, made once when a [`super::CpuBackend`] is built,
//! and the `#[target_feature]` entry points that instantiate the generic
//! kernels for it.
//!
//! Paths: AVX-512F (16 f32 lanes), AVX2 + FMA (8 lanes), and a portable
//! fallback (8-lane arrays the compiler vectorises for the build's baseline,
//! SSE2 on x86-64). `SPINOFF_CPU_SIMD=portable|avx2|avx512` forces one (the
//! fallback's tests and CI use it); a forced path the CPU lacks is refused.

use serde::Serialize;

use super::simd::Portable;
use super::{Job, Scratch, Sink, Task, run_task};

/// An instruction-set path of the CPU kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SimdPath {
    /// AVX-512F, 16 f32 lanes.
    Avx512,
    /// AVX2 + FMA, 8 f32 lanes.
    Avx2,
    /// Portable code, vectorised by the compiler for the build target.
    Portable,
}

/// The environment variable that forces a path.
pub const ENV: &str = "SPINOFF_CPU_SIMD";

impl SimdPath {
    /// Every path, fastest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Portable];

    /// The fastest path this CPU runs.
    pub fn detect() -> SimdPath {
        SimdPath::ALL
            .into_iter()
            .find(|p| p.is_available())
            .unwrap_or(SimdPath::Portable)
    }

    /// Whether this CPU runs the path.
    pub fn is_available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => super::simd::Avx512::new().is_some(),
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => super::simd::Avx2::new().is_some(),
            #[cfg(not(target_arch = "x86_64"))]
            SimdPath::Avx512 | SimdPath::Avx2 => false,
            SimdPath::Portable => true,
        }
    }

    /// The path's name (`avx512`, `avx2`, `portable`), as `SPINOFF_CPU_SIMD` takes it.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "avx512",
            SimdPath::Avx2 => "avx2",
            SimdPath::Portable => "portable",
        }
    }

    /// A description with the lane count, e.g. `avx2+fma (8 × f32)`.
    pub fn detail(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "avx512f (16 × f32 lanes)",
            SimdPath::Avx2 => "avx2+fma (8 × f32 lanes)",
            SimdPath::Portable => {
                "portable (8 × f32 arrays, compiler-vectorised for the build target)"
            }
        }
    }

    /// Parses a name as [`SimdPath::name`] writes it.
    pub fn from_name(name: &str) -> Option<SimdPath> {
        SimdPath::ALL.into_iter().find(|p| p.name() == name.trim())
    }
}

/// Runs one task on `path`, which the caller has checked is available.
pub(super) fn run(
    path: SimdPath,
    jobs: &[Job<'_>],
    task: &Task,
    scratch: &mut Scratch,
    sinks: &mut [Sink<'_>],
) {
    match path {
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx512 => match super::simd::Avx512::new() {
            // SAFETY: the token exists, so AVX-512F, AVX2 and FMA were
            // detected on this CPU: the features `avx512` enables are present.
            Some(t) => unsafe { avx512(t, jobs, task, scratch, sinks) },
            None => run_task(Portable, jobs, task, scratch, sinks),
        },
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx2 => match super::simd::Avx2::new() {
            // SAFETY: the token exists, so AVX2 and FMA were detected.
            Some(t) => unsafe { avx2(t, jobs, task, scratch, sinks) },
            None => run_task(Portable, jobs, task, scratch, sinks),
        },
        _ => run_task(Portable, jobs, task, scratch, sinks),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn avx512(
    t: super::simd::Avx512,
    jobs: &[Job<'_>],
    task: &Task,
    scratch: &mut Scratch,
    sinks: &mut [Sink<'_>],
) {
    run_task(t, jobs, task, scratch, sinks)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn avx2(
    t: super::simd::Avx2,
    jobs: &[Job<'_>],
    task: &Task,
    scratch: &mut Scratch,
    sinks: &mut [Sink<'_>],
) {
    run_task(t, jobs, task, scratch, sinks)
}
