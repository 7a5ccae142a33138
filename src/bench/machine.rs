//! The machine a bench runs on: CPU model and SIMD flags, the process's CPU
//! time, and the read-bandwidth floor (a parallel sum over the input).

use rayon::prelude::*;
use serde::Serialize;

use crate::backend::cpu::SimdPath;

/// The machine the bench ran on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// `model name` from /proc/cpuinfo.
    pub cpu_model: String,
    /// rayon's worker threads.
    pub threads: usize,
    /// The SIMD-relevant CPU flags found.
    pub simd_flags: Vec<String>,
    /// The CPU backend's instruction-set path.
    pub simd_path: SimdPath,
}
/// User + system CPU seconds of this process so far (Linux; NaN elsewhere).
pub fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are 14 and 15.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // Fields 14, 15 are at 11, 12 after the state (field 3 is index 0 here).
    (ticks(11) + ticks(12)) / 100.0
}

/// The floor: a plain rayon parallel sum over the mapped bytes (as u64 words).
pub fn read_sum(bytes: &[u8]) -> u64 {
    let (head, body, tail) = bytemuck::pod_align_to::<u8, u64>(bytes);
    let edge: u64 = head.iter().chain(tail).map(|&b| u64::from(b)).sum();
    body.par_chunks(1 << 15)
        .map(|c| c.iter().fold(0u64, |a, &b| a.wrapping_add(b)))
        .reduce(|| 0, u64::wrapping_add)
        .wrapping_add(edge)
}

/// The machine this runs on, with the CPU backend's instruction-set `path`.
pub(super) fn detect(path: SimdPath) -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        info.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let flags = field("flags").unwrap_or_default();
    let simd_flags = flags
        .split_whitespace()
        .filter(|f| {
            matches!(
                *f,
                "sse4_2"
                    | "avx"
                    | "avx2"
                    | "fma"
                    | "avx512f"
                    | "avx512vl"
                    | "avx512dq"
                    | "avx512bw"
            )
        })
        .map(String::from)
        .collect();
    Machine {
        cpu_model: field("model name").unwrap_or_else(|| std::env::consts::ARCH.to_string()),
        threads: rayon::current_num_threads(),
        simd_flags,
        simd_path: path,
    }
}
