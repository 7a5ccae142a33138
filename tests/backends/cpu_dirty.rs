//! Dirty buffers (RustFFT's "dirty scratch"): the CPU kernels reuse their
//! scratch without clearing it, so it is filled with NaN between runs of
//! different shapes; a kernel that read a stale value would turn a
//! statistic into NaN or a wrong number and fail the comparison. Also:
//! non-finite samples in the input, counted like the reference does and
//! leaving every other revolution untouched.

use crate::harness::{Buffer, Case, backends, channels, check, compare};
use spinoff::backend::cpu::Scratch;
use spinoff::backend::{Backend, ReferenceBackend};
use spinoff::manifest::{Layout, Quantity};
use spinoff::npy::Dtype;

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for (n, dtype, quantity, layout) in [
        (50.0, Dtype::F32, Quantity::Angle, Layout::GyroMajor),
        (51.3, Dtype::F32, Quantity::Angle, Layout::GyroMajor),
        (2000.0, Dtype::F32, Quantity::Angle, Layout::SampleMajor),
        (49.0, Dtype::I16, Quantity::Rate, Layout::GyroMajor),
        (64.0, Dtype::F64, Quantity::DeltaAngle, Layout::SampleMajor),
        (8.0, Dtype::F32, Quantity::Angle, Layout::SampleMajor),
    ] {
        let mut c = Case::new(100.0 / n, (n * 7.0) as usize + 31);
        c.dtype = dtype;
        c.quantity = quantity;
        c.wrap = quantity == Quantity::Angle;
        c.layout = layout;
        if layout == Layout::SampleMajor {
            c.gyros = vec![(100.0 / n, 40.0), (-100.0 / n, 140.0), (100.0 / n, 300.0)];
        }
        out.push(c);
    }
    out
}

#[test]
fn poisoned_scratch_between_runs_changes_nothing() {
    for cpu in backends() {
        let mut scratch = Scratch::new();
        let cases = cases();
        // Every case twice, in an order that shrinks and grows the buffers.
        for case in cases.iter().chain(cases.iter().rev()) {
            let buffer = Buffer::build(case);
            let (channels, plans) = channels(case, &buffer);
            for (c, p) in channels.iter().zip(&plans) {
                let want = ReferenceBackend::new().revolution_stats(c, p).unwrap();
                scratch.poison();
                let got = cpu.revolution_stats_with(c, p, &mut scratch).unwrap();
                compare(
                    case,
                    p,
                    &want,
                    &got,
                    &format!("{:?} path, dirty scratch, {case:?}", cpu.path()),
                );
            }
        }
    }
}

#[test]
fn non_finite_samples_are_counted_and_contained() {
    for dtype in [Dtype::F32, Dtype::F64] {
        for quantity in [Quantity::Angle, Quantity::Rate, Quantity::DeltaAngle] {
            for layout in [Layout::GyroMajor, Layout::SampleMajor] {
                // Whole, h fractional and both fractional: a NaN stops the
                // compact pass mid-span, and the span is redone exactly.
                for n in [50.0, 51.0, 51.5] {
                    let mut case = Case::new(100.0 / n, 1200);
                    case.dtype = dtype;
                    case.quantity = quantity;
                    case.wrap = quantity == Quantity::Angle;
                    case.layout = layout;
                    case.gyros = vec![(100.0 / n, 10.0), (-100.0 / n, 200.0)];
                    case.nans = vec![(0, 0), (333, 0), (334, 0), (700, 1), (1199, 1), (1199, 0)];
                    check(&case);
                }
            }
        }
    }
}
