//! Tilts far above the realistic ones: amplitudes of 0.01 and 0.02 rad
//! (frame rates of 7 and 14 °/s at 2 rotations/s: a vehicle turning), on
//! full revolutions and on the partial ones at the recording's edges.
//!
//! The residual is `√((Σy² − fitted)/n)`, a difference that cancels almost
//! completely for a good fit. The f32 kernels weight y with the f32 phase
//! table while the solve's normal matrix is that of the f64 table: taken as
//! they come, the two disagree by `Σ cos·(cos32 − cos) ≈ 10⁻⁸·√n`, which
//! leaves `A·√(2·10⁻⁸/n)` in the residual — 1.08 µrad for the leading
//! partial revolution of n = 16 at A = 0.01 rad, before
//! [`spinoff::phase::PhaseTable::to_f64_weights`] took it out. What stays
//! is second order, and the f32 arithmetic's own error, ~10⁻⁷ of the tilt
//! (10⁻³ µrad at 0.01 rad), is below the harness's 0.01 µrad.
//!
//! The gpu backend runs the same cases (`gpu.rs`): it gets the same weight
//! correction, and its shader forms each product `y·cos`, `y·sin`, `y²`
//! exactly (Dekker's) before the double-f32 sums. Rounded to f32 each on its
//! own, they left `A·√(2⁻²⁴·√(3n/8)/√3/n)` in the residual (0.95 µrad in the
//! same case).

use crate::harness::{Case, LAYOUTS, Tally, check};

/// The cases: `n` samples per revolution, both senses, phases that make
/// partial revolutions at both ends, both layouts.
pub(crate) fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for n in [16usize, 50, 200, 2000] {
        for amplitude in [0.01, 0.02] {
            for (k, layout) in LAYOUTS.into_iter().enumerate() {
                let f = 100.0 / n as f64;
                let mut case = Case::new(f, 40 * n + n / 3 + 7);
                case.amplitude = amplitude;
                case.layout = layout;
                case.gyros = vec![(f, 30.0 + 97.0 * k as f64), (-f, 250.0)];
                out.push(case);
            }
        }
    }
    out
}

#[test]
fn large_tilts_agree_with_the_reference_on_every_cpu_path() {
    let mut tally = Tally::new("large tilts");
    for case in cases() {
        tally.add(check(&case));
    }
}
