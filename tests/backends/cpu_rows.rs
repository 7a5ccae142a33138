//! The solve in the caller's sink: `solve::solve_all` solves each revolution
//! as the backend streams its statistics. It must give the very rows the
//! shared solve gives from the same backend's kept statistics (same
//! `RowMaker`, same statistics: bit for bit), with and without the Earth
//! correction, for every layout, dtype and lag kind, and with invalid samples.

use crate::harness::{Buffer, Case, LAYOUTS, backends, channels};
use spinoff::backend::Backend;
use spinoff::manifest::Site;
use spinoff::npy::Dtype;
use spinoff::progress::Progress;
use spinoff::solve::{RevolutionRow, solve_all, solve_rows};

/// Every field's bits (NaN compares equal to the same NaN).
fn bits(rows: &[RevolutionRow]) -> Vec<String> {
    rows.iter().map(|r| format!("{r:?}")).collect()
}

#[test]
fn fused_rows_equal_statistics_then_solve() {
    let site = Site {
        latitude_deg: 36.0,
        azimuth_deg: 30.0,
    };
    let mut cases = Vec::new();
    for layout in LAYOUTS {
        for dtype in [Dtype::F32, Dtype::F64, Dtype::I32] {
            for n in [50.0, 51.0, 50.6, 400.0] {
                let mut case = Case::new(100.0 / n, (n * 9.0) as usize + 13);
                case.layout = layout;
                case.dtype = dtype;
                case.gyros = vec![(100.0 / n, 10.0), (-100.0 / n, 200.0), (100.0 / n, 0.0)];
                case.nans = vec![(n as usize * 3, 1)];
                cases.push(case);
            }
        }
    }
    for case in &cases {
        let buffer = Buffer::build(case);
        let (channels, plans) = channels(case, &buffer);
        for cpu in backends() {
            for site in [None, Some(&site)] {
                let stats = cpu
                    .all_revolution_stats(&channels, &plans, &Progress::hidden())
                    .unwrap();
                let (want, want_ranges) = solve_rows(&plans, &stats, site).unwrap();
                let (got, got_ranges) =
                    solve_all(&cpu, &channels, &plans, site, &Progress::hidden()).unwrap();
                assert_eq!(got_ranges, want_ranges, "{case:?}");
                // Integer counts cannot hold the NaN sample.
                let float = matches!(case.dtype, Dtype::F32 | Dtype::F64);
                assert!(
                    got.iter().any(|r| r.valid) && (!float || got.iter().any(|r| !r.valid)),
                    "the case should hold valid and invalid revolutions"
                );
                assert_eq!(bits(&got), bits(&want), "{:?} {case:?}", cpu.path());
            }
        }
    }
}

#[test]
fn statistics_of_other_lengths_are_an_error_not_uninitialised_rows() {
    // The former hole: `solve_rows` zipped plans with statistics, stopping
    // at the shorter, and then assumed every row written.
    let case = Case::new(2.0, 600);
    let buffer = Buffer::build(&case);
    let (channels, plans) = channels(&case, &buffer);
    let cpu = &backends()[0];
    let stats = cpu
        .all_revolution_stats(&channels, &plans, &Progress::hidden())
        .unwrap();
    let two_plans = [plans[0].clone(), plans[0].clone()];
    let err = solve_rows(&two_plans, &stats, None).unwrap_err();
    assert!(err.to_string().contains("statistics for"), "{err}");
    let mut short = stats.clone();
    short[0].pop();
    assert!(solve_rows(&plans, &short, None).is_err());
    assert!(solve_rows(&plans, &stats, None).is_ok());
}
