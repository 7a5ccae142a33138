//! The Allan deviation of `process`'s per-revolution series (`allan.csv`
//! beside `revolutions.csv`).
//!
//! Each gyro's and pair's per-revolution values are a frequency-analogue
//! series with τ0 = one rotation period: per gyro `rate_offset_deg_h`,
//! `tilt_z_urad`, `tilt_x_urad` and the frame rate of METHOD §9,
//! `frame_rate_x_deg_h` = −ωr·C and `frame_rate_z_deg_h` = ωr·S with C, S
//! the revolution's uncorrected `tilt_z/x_uncorrected_urad` (the total
//! frame rate, Earth included); per pair `omega_x_deg_h`, `omega_z_deg_h`,
//! `tilt_z_urad`, `tilt_x_urad`. The deviation is in the series' own unit
//! (the column names say which).
//!
//! Only complete, valid revolutions count, and a series must be
//! contiguous: where invalid revolutions interrupt it, the longest run of
//! consecutive valid revolutions is used (`revolutions` says how many).
//! Neighbouring revolutions share data (METHOD §7), so the first octave is
//! correlated beyond what the EDF assumes.

use std::fmt::Write as _;

use rayon::prelude::*;

use super::{Curve, of_series};
use crate::process::Results;

/// Header of the per-revolution `allan.csv`.
pub const HEADER: &str = "source,name,series,revolutions,tau_s,terms,adev,adev_lo,adev_hi\n";

/// The longest run of consecutive `(revolution, value)` with finite values.
fn longest_run(items: &[(i64, f64)]) -> Vec<f64> {
    let (mut best, mut cur): (&[(i64, f64)], usize) = (&[], 0);
    for i in 0..items.len() {
        let continues = i > 0 && items[i].0 == items[i - 1].0 + 1 && items[i - 1].1.is_finite();
        if !items[i].1.is_finite() {
            cur = i + 1;
            continue;
        }
        if !continues {
            cur = i;
        }
        if i + 1 - cur > best.len() {
            best = &items[cur..=i];
        }
    }
    best.iter().map(|&(_, v)| v).collect()
}

/// The text of `allan.csv` for `results` (a header only when no series is
/// long enough for a single τ).
pub fn csv(results: &Results) -> String {
    let mut jobs: Vec<(&'static str, String, &'static str, f64, Vec<f64>)> = Vec::new();
    // Each gyro's and pair's rows in one pass over the table (filtering the
    // whole table once per gyro was most of a 64-gyro run's time).
    let mut by_gyro: Vec<Vec<&crate::solve::RevolutionRow>> =
        vec![Vec::new(); results.gyro_names.len()];
    for r in results.rows.iter().filter(|r| r.complete) {
        if let Some(rows) = by_gyro.get_mut(r.gyro as usize) {
            rows.push(r);
        }
    }
    let mut by_pair: Vec<Vec<&crate::solve::PairRow>> =
        vec![Vec::new(); results.summary.manifest.pair.len()];
    for r in &results.pairs {
        if let Some(rows) = by_pair.get_mut(r.pair as usize) {
            rows.push(r);
        }
    }
    for ((name, plan), rows) in results.gyro_names.iter().zip(&results.plans).zip(&by_gyro) {
        let series = |f: &dyn Fn(&crate::solve::RevolutionRow) -> f64| -> Vec<(i64, f64)> {
            rows.iter()
                .map(|r| (r.revolution, if r.valid { f(r) } else { f64::NAN }))
                .collect()
        };
        let t0 = plan.period_s();
        for (label, s) in [
            ("rate_offset_deg_h", series(&|r| r.rate_offset_deg_h)),
            ("tilt_z_urad", series(&|r| r.tilt_z_urad)),
            ("tilt_x_urad", series(&|r| r.tilt_x_urad)),
            ("frame_rate_x_deg_h", series(&|r| r.frame_rate_x_deg_h)),
            ("frame_rate_z_deg_h", series(&|r| r.frame_rate_z_deg_h)),
        ] {
            jobs.push(("gyro", name.clone(), label, t0, longest_run(&s)));
        }
    }
    for (entry, rows) in results.summary.manifest.pair.iter().zip(&by_pair) {
        let f = results.gyro_names.iter().position(|n| *n == entry.forward);
        let Some(t0) = f.and_then(|f| results.plans.get(f)).map(|p| p.period_s()) else {
            continue;
        };
        let name = format!("{}/{}", entry.forward, entry.reverse);
        let series = |f: &dyn Fn(&crate::solve::PairRow) -> f64| -> Vec<(i64, f64)> {
            rows.iter()
                .map(|r| (r.revolution, if r.valid { f(r) } else { f64::NAN }))
                .collect()
        };
        for (label, s) in [
            ("omega_x_deg_h", series(&|r| r.omega_x_deg_h)),
            ("omega_z_deg_h", series(&|r| r.omega_z_deg_h)),
            ("tilt_z_urad", series(&|r| r.tilt_z_urad)),
            ("tilt_x_urad", series(&|r| r.tilt_x_urad)),
        ] {
            jobs.push(("pair", name.clone(), label, t0, longest_run(&s)));
        }
    }
    let curves: Vec<Option<Curve>> = jobs
        .par_iter()
        .map(|(_, _, _, t0, y)| of_series(y, *t0).ok())
        .collect();
    let mut out = String::from(HEADER);
    for ((source, name, label, _, y), c) in jobs.iter().zip(curves) {
        let Some(c) = c else { continue };
        let name = if name.contains([',', '"', '\n']) {
            format!("\"{}\"", name.replace('"', "\"\""))
        } else {
            name.clone()
        };
        for p in &c.points {
            let num = |v: f64| ryu::Buffer::new().format(v).to_string();
            let _ = writeln!(
                out,
                "{source},{name},{label},{},{},{},{},{},{}",
                y.len(),
                num(p.tau_s),
                p.terms,
                num(p.dev),
                num(p.ci.lo),
                num(p.ci.hi)
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::longest_run;

    #[test]
    fn the_longest_valid_run_is_kept() {
        let items = [
            (0, 1.0),
            (1, 2.0),
            (2, f64::NAN),
            (3, 4.0),
            (4, 5.0),
            (5, 6.0),
            (7, 8.0),
        ];
        assert_eq!(longest_run(&items), vec![4.0, 5.0, 6.0]);
        assert!(longest_run(&[]).is_empty());
    }
}
