//! The CPU backend against the f64 reference on generated edges (memchr's
//! `Seed::generate` idea): every lag 2…64 and fractional ones, lengths around
//! the SIMD widths, the span/segment/task boundaries and the one-revolution
//! minimum, start offsets that misalign the data, both layouts, every dtype
//! and quantity — on every SIMD path this CPU runs, the portable fallback
//! included. Tolerances: see `cpu_support`.

use crate::harness::{Buffer, Case, DTYPES, LAYOUTS, QUANTITIES, channels, check};
use spinoff::backend::cpu::{GROUP, SPAN_STARTS, segment_rows};
use spinoff::backend::{Backend, CpuBackend, Digest, ReferenceBackend};
use spinoff::manifest::{Layout, Quantity};
use spinoff::npy::Dtype;
use spinoff::progress::Progress;

/// Samples for `revs` whole revolutions of `n` samples plus the stencil (2h + 3).
fn len_for(n: f64, revs: usize) -> usize {
    ((revs + 1) as f64 * n).ceil() as usize + 3
}

#[test]
fn every_whole_lag_from_2_to_64() {
    for h in 2..=64usize {
        let n = 2 * h;
        let f = 100.0 / n as f64;
        for extra in [0usize, 1, 7, 8, 9, 15, 16, 17] {
            let mut case = Case::new(
                if h % 2 == 0 { f } else { -f },
                len_for(n as f64, 3) + extra,
            );
            case.gyros[0].1 = (h * 37 % 360) as f64;
            check(&case);
        }
    }
}

#[test]
fn fractional_lags() {
    // Odd whole n (h fractional, 2h whole) and non-integer n of every kind.
    for n in [
        5.0, 7.0, 9.0, 31.0, 49.0, 51.0, 4.5, 6.25, 10.1, 33.3333, 50.7, 99.99, 127.5, 2001.3,
    ] {
        for extra in [0usize, 1, 8, 17] {
            let mut case = Case::new(100.0 / n, len_for(n, 3) + extra);
            case.gyros[0].1 = n * 11.0;
            check(&case);
            case.gyros[0].0 = -case.gyros[0].0;
            check(&case);
        }
    }
}

#[test]
fn one_revolution_minimum_and_shorter() {
    for n in [4.0f64, 6.0, 50.0, 51.0, 50.5, 200.0] {
        // Exactly enough for one complete revolution, one sample less, one more.
        let need = (2.0 * n).ceil() as usize + if n.fract() == 0.0 { 1 } else { 3 };
        for len in [need.saturating_sub(2), need - 1, need, need + 1, need + 2] {
            for phase in [0.0, 90.0, 359.0] {
                let mut case = Case::new(100.0 / n, len.max(5));
                case.gyros[0].1 = phase;
                check(&case);
            }
        }
    }
}

#[test]
fn span_segment_and_task_boundaries() {
    // Lengths that put a span, a sample-major segment or a rayon task
    // boundary at every position relative to a revolution.
    for n in [50usize, 64, 2000] {
        // (The segments of revolutions of n samples are `segment_rows(n)` long.)
        let segment = segment_rows(n);
        for base in [SPAN_STARTS, 2 * SPAN_STARTS, segment, 3 * segment] {
            for delta in [0usize, 1, n / 2, n - 1] {
                for layout in LAYOUTS {
                    let mut case = Case::new(100.0 / n as f64, base + delta + n + 1);
                    case.layout = layout;
                    case.gyros = vec![(100.0 / n as f64, 3.0), (-(100.0 / n as f64), 200.0)];
                    check(&case);
                }
            }
        }
    }
}

#[test]
fn long_single_gyro_crosses_task_boundaries() {
    let mut case = Case::new(2.0, spinoff::backend::cpu::TASK_STARTS * 2 + 777);
    check(&case);
    case.gyros[0].0 = -0.05;
    check(&case);
}

#[test]
fn misaligned_starts_layouts_dtypes_quantities() {
    for layout in LAYOUTS {
        for dtype in DTYPES {
            for quantity in QUANTITIES {
                for wrap in [false, true] {
                    if wrap && quantity != Quantity::Angle {
                        continue;
                    }
                    for offset in [0usize, 1, 3] {
                        for n in [50.0, 51.0, 48.7] {
                            let mut case = Case::new(100.0 / n, 600 + offset * 5);
                            case.layout = layout;
                            case.dtype = dtype;
                            case.quantity = quantity;
                            case.wrap = wrap;
                            case.start_offset = offset;
                            case.gyros =
                                vec![(100.0 / n, 10.0), (-100.0 / n, 95.0), (100.0 / n, 181.0)];
                            check(&case);
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn sample_major_groups_of_every_width() {
    // Groups of GROUP gyros and a ragged last group, with mixed rates.
    for gyros in [1usize, 2, GROUP - 1, GROUP, GROUP + 1, 2 * GROUP + 3] {
        let mut case = Case::new(2.0, 1500);
        case.layout = Layout::SampleMajor;
        case.gyros = (0..gyros)
            .map(|k| {
                let f = [2.0, -2.0, 1.0, 100.0 / 51.0, 0.5][k % 5];
                (f, k as f64 * 23.0)
            })
            .collect();
        check(&case);
        case.dtype = Dtype::F64;
        check(&case);
    }
}

#[test]
fn the_benchmarks_digest_sink_sees_the_kept_statistics() {
    // `spinoff bench` times each backend streaming into a `Digest` (no
    // table kept): it must be the same statistics, every revolution once,
    // as the kept ones the agreement tests compare, on every layout and at
    // short and long revolutions (the vertical and horizontal paths).
    for n in [50.0f64, 2000.0] {
        for layout in LAYOUTS {
            let mut case = Case::new(100.0 / n, (7.5 * n) as usize + 3);
            case.layout = layout;
            case.gyros = vec![(100.0 / n, 3.0), (-100.0 / n, 200.0)];
            let buffer = Buffer::build(&case);
            let (channels, plans) = channels(&case, &buffer);
            let backends: [&dyn Backend; 2] = [&ReferenceBackend::new(), &CpuBackend::new()];
            for backend in backends {
                let kept = backend
                    .all_revolution_stats(&channels, &plans, &Progress::hidden())
                    .unwrap();
                let expected = kept
                    .iter()
                    .flatten()
                    .map(Digest::of)
                    .fold(0u64, u64::wrapping_add);
                assert!(
                    kept.iter().flatten().count() > 10,
                    "{case:?}: too few revolutions"
                );
                let mut digest = Digest::new(&plans);
                backend
                    .stream(&channels, &plans, &mut digest, &Progress::hidden())
                    .unwrap();
                assert_eq!(
                    digest.finish().unwrap(),
                    expected,
                    "{}: {case:?}",
                    backend.name()
                );
            }
        }
    }
}
