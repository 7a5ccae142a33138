//! The vertical path (lanes across revolutions, `angle32::vertical`) against
//! the f64 reference: runs of whole-`n` revolutions short enough for it, on
//! every SIMD path (8 lanes on portable and AVX2, 16 on AVX-512), with
//! group remainders, leading and trailing partial revolutions next to a
//! group (whose predictor they may borrow), phases that put the picks
//! on and between samples (and before the first window start), both
//! compact forms, wrap-heavy data, odd `n` (h fractional, the exact pairs'
//! four difference arrays), a non-finite sample (its span horizontal), and the lengths just
//! past the path's limit. Tolerances: the harness's (derived there).
//! `vertical::tests` shows these configurations do form groups.

use crate::harness::{Case, LAYOUTS, Tally, check};

/// Whole revolutions of `n` samples for the cases: two groups of 16 and a
/// remainder, plus the stencil.
fn len_for(n: usize) -> usize {
    37 * n + n + 3
}

#[test]
fn short_whole_revolutions_on_every_path() {
    let mut tally = Tally::new("vertical groups");
    for n in [
        8usize, 10, 16, 17, 24, 49, 50, 51, 64, 101, 128, 255, 256, 257, 258,
    ] {
        for phase in [0.0, 90.0, 133.7, 359.0] {
            for sign in [1.0, -1.0] {
                let mut case = Case::new(sign * 100.0 / n as f64, len_for(n) + (n / 3));
                case.gyros[0].1 = phase;
                tally.add(check(&case));
            }
        }
    }
}

#[test]
fn compact_offset_and_exact_forms_and_layouts() {
    let mut tally = Tally::new("vertical groups, forms");
    for n in [16usize, 50, 51, 200] {
        // Small drift (plain compact form), a large bias (offset form), a
        // wrap-heavy drift of 0.7π per half period, and an unwrapped angle.
        // (Finite data of whole even n never reaches the exact pairs: a
        // realistic tilt spreads D far less than the compact bound, see
        // `cpu_wrap.rs`; odd n takes them always.)
        let wrap_heavy = 0.7 * std::f64::consts::PI / (n as f64 / 200.0);
        for (drift, amplitude, wrap) in [
            (0.02, 120e-6, true),
            (3.0, 120e-6, true),
            (wrap_heavy, 300e-6, true),
            (-0.4, 300e-6, false),
        ] {
            for layout in LAYOUTS {
                let mut case = Case::new(100.0 / n as f64, len_for(n));
                case.drift = drift;
                case.amplitude = amplitude;
                case.wrap = wrap;
                case.layout = layout;
                case.gyros = vec![(100.0 / n as f64, 30.0), (-100.0 / n as f64, 250.0)];
                tally.add(check(&case));
            }
        }
    }
}

#[test]
fn a_non_finite_sample_keeps_its_span_horizontal() {
    let mut tally = Tally::new("vertical groups, NaN");
    for n in [16usize, 50] {
        let mut case = Case::new(100.0 / n as f64, len_for(n));
        case.nans = vec![(5 * n + 3, 0)];
        tally.add(check(&case));
    }
}

#[test]
fn short_span_and_task_boundaries() {
    use spinoff::backend::cpu::SHORT_SPAN_REVS;
    // Lengths that end a span of SHORT_SPAN_REVS short revolutions (or two)
    // at every position relative to a revolution, so that groups meet the
    // spans' edges and the remainders before them.
    let mut tally = Tally::new("vertical groups, span edges");
    for n in [16usize, 50] {
        for spans in [1usize, 2] {
            for delta in [0usize, 1, n / 2, n - 1] {
                for layout in LAYOUTS {
                    let f = 100.0 / n as f64;
                    let mut case = Case::new(f, spans * SHORT_SPAN_REVS * n + delta + n + 1);
                    case.layout = layout;
                    case.gyros = vec![(f, 3.0), (-f, 200.0)];
                    tally.add(check(&case));
                }
            }
        }
    }
}
