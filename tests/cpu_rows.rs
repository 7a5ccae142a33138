//! The cpu backend's fused solve: `all_revolution_rows` solves each
//! revolution as its statistics are made. It must give the very rows the
//! shared solve gives from the same backend's statistics (same `RowMaker`,
//! same statistics: bit for bit), with and without the Earth correction,
//! for every layout, dtype and lag kind, and with invalid samples.

mod cpu_support;

use cpu_support::{Buffer, Case, LAYOUTS, backends, channels};
use spinoff::backend::Backend;
use spinoff::manifest::Site;
use spinoff::npy::Dtype;
use spinoff::progress::Progress;
use spinoff::solve::{RevolutionRow, solve_rows};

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
                let (want, want_ranges) = solve_rows(&plans, &stats, site);
                let (got, got_ranges) = cpu
                    .all_revolution_rows(&channels, &plans, site, &Progress::hidden())
                    .unwrap();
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
