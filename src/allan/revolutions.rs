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
use crate::solve::RevolutionRow;

/// Header of the per-revolution `allan.csv`.
pub const HEADER: &str = "source,name,series,revolutions,tau_s,terms,adev,adev_lo,adev_hi\n";

/// The longest run of consecutive `(revolution, value)` with finite values.
#[cfg(test)]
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

/// The finite values of each of `N` series and the range of each one's
/// longest run in them.
struct Runs<const N: usize> {
    /// Each series' finite values, in order: a run is a range of them.
    values: [Vec<f64>; N],
    /// Each series' longest run (empty when it has no finite value).
    best: [std::ops::Range<usize>; N],
}

impl<const N: usize> Runs<N> {
    /// Series `c`'s longest run.
    fn run(&self, c: usize) -> &[f64] {
        &self.values[c][self.best[c].clone()]
    }
}

/// The longest run of each of `N` series at once, in one pass over `rows`
/// and without the `(revolution, value)` lists: the series are the `rows`
/// that `keep` accepts, in order, with revolution `revolution(r)` and values
/// `values(r)`; each run is what [`longest_run`] keeps of its series (the
/// first of the longest, consecutive revolutions, finite values; a test
/// checks the two against each other). A run's values are consecutive
/// among its series' finite values, so these are gathered once and each
/// run is a range of them.
fn longest_runs<T, R, const N: usize>(
    rows: &[T],
    keep: impl Fn(&R) -> bool,
    revolution: impl Fn(&R) -> i64,
    values: impl Fn(&R) -> [f64; N],
) -> Runs<N>
where
    T: std::borrow::Borrow<R>,
{
    let mut kept: [Vec<f64>; N] = std::array::from_fn(|_| Vec::with_capacity(rows.len()));
    let mut runs = RunTracker::new();
    for r in rows {
        let r = r.borrow();
        if !keep(r) {
            continue;
        }
        let v = values(r);
        runs.push(revolution(r), v);
        for c in 0..N {
            if v[c].is_finite() {
                kept[c].push(v[c]);
            }
        }
    }
    Runs {
        values: kept,
        best: runs.best,
    }
}

/// [`longest_runs`]' bookkeeping without the values: fed a series' kept
/// rows in order, it finds each of `N` series' longest run as a range of
/// the indices of that series' finite values (so that the values can be
/// kept elsewhere: `process` spills them to disk on a long recording).
#[derive(Clone, Debug)]
pub(crate) struct RunTracker<const N: usize> {
    /// Finite values of each series so far.
    kept: [usize; N],
    /// Where each series' current run starts among its finite values.
    start: [usize; N],
    prev: Option<(i64, [bool; N])>,
    /// Each series' longest run so far (the first of the longest).
    pub best: [std::ops::Range<usize>; N],
}

impl<const N: usize> RunTracker<N> {
    pub(crate) fn new() -> RunTracker<N> {
        RunTracker {
            kept: [0; N],
            start: [0; N],
            prev: None,
            best: std::array::from_fn(|_| 0..0),
        }
    }

    /// The next kept row: revolution `k`, the series' values `v`.
    pub(crate) fn push(&mut self, k: i64, v: [f64; N]) {
        let mut finite = [false; N];
        for c in 0..N {
            if !v[c].is_finite() {
                continue;
            }
            finite[c] = true;
            let continues = self.prev.is_some_and(|(pk, pf)| k == pk + 1 && pf[c]);
            if !continues {
                self.start[c] = self.kept[c];
            }
            self.kept[c] += 1;
            if self.kept[c] - self.start[c] > self.best[c].len() {
                self.best[c] = self.start[c]..self.kept[c];
            }
        }
        self.prev = Some((k, finite));
    }
}

/// Each gyro's rows, in order: `rows` itself cut at the gyro boundaries
/// when it is gyro-major ([`crate::process::gyro_ranges`]), else the rows
/// of each gyro collected.
enum ByGyro<'a> {
    Ranges(Vec<std::ops::Range<usize>>),
    Lists(Vec<Vec<&'a RevolutionRow>>),
}

impl<'a> ByGyro<'a> {
    fn of(
        rows: &'a [RevolutionRow],
        gyros: usize,
        ranges: Option<Vec<std::ops::Range<usize>>>,
    ) -> ByGyro<'a> {
        if let Some(ranges) = ranges.or_else(|| crate::process::gyro_ranges(rows, gyros)) {
            return ByGyro::Ranges(ranges);
        }
        let mut lists: Vec<Vec<&RevolutionRow>> = vec![Vec::new(); gyros];
        for r in rows {
            if let Some(list) = lists.get_mut(r.gyro as usize) {
                list.push(r);
            }
        }
        ByGyro::Lists(lists)
    }
}

/// The text of `allan.csv` for `results` (a header only when no series is
/// long enough for a single τ).
pub fn csv(results: &Results) -> String {
    csv_with(results, None)
}

/// [`csv`] with each gyro's range of the rows when known (gyro-major rows,
/// at least one range per gyro name: [`crate::process::gyro_ranges`]).
pub(crate) fn csv_with(results: &Results, ranges: Option<&[std::ops::Range<usize>]>) -> String {
    let gyros = results.gyro_names.len();
    let ranges = ranges
        .filter(|r| r.len() >= gyros)
        .map(|r| r[..gyros].to_vec());
    let job =
        |source, name: &String, label, t0: f64, y: &[f64]| series_job(source, name, label, t0, y);
    // Each gyro's series in one pass over its rows, the gyros in parallel
    // (one pass over the whole table per gyro, or one list per series, was
    // most of a 64-gyro run's time).
    let by_gyro = ByGyro::of(&results.rows, gyros, ranges);
    let gyro_values = |r: &RevolutionRow| -> [f64; 5] {
        let v = [
            r.rate_offset_deg_h,
            r.tilt_z_urad,
            r.tilt_x_urad,
            r.frame_rate_x_deg_h,
            r.frame_rate_z_deg_h,
        ];
        if r.valid { v } else { [f64::NAN; 5] }
    };
    let mut jobs: Vec<Job> = (0..results.gyro_names.len().min(results.plans.len()))
        .into_par_iter()
        .flat_map_iter(|g| {
            let runs = match &by_gyro {
                ByGyro::Ranges(ranges) => longest_runs(
                    &results.rows[ranges[g].clone()],
                    |r: &RevolutionRow| r.complete,
                    |r| r.revolution,
                    gyro_values,
                ),
                ByGyro::Lists(lists) => longest_runs(
                    &lists[g],
                    |r: &RevolutionRow| r.complete,
                    |r| r.revolution,
                    gyro_values,
                ),
            };
            let (name, t0) = (&results.gyro_names[g], results.plans[g].period_s());
            GYRO_SERIES
                .into_iter()
                .enumerate()
                .map(|(c, label)| job("gyro", name, label, t0, runs.run(c)))
                .collect::<Vec<_>>()
        })
        .collect();
    let mut by_pair: Vec<Vec<&crate::solve::PairRow>> =
        vec![Vec::new(); results.summary.manifest.pair.len()];
    for r in &results.pairs {
        if let Some(rows) = by_pair.get_mut(r.pair as usize) {
            rows.push(r);
        }
    }
    let pair_jobs: Vec<Vec<Job>> = results
        .summary
        .manifest
        .pair
        .par_iter()
        .zip(&by_pair)
        .map(|(entry, rows)| {
            let f = results.gyro_names.iter().position(|n| *n == entry.forward);
            let Some(t0) = f.and_then(|f| results.plans.get(f)).map(|p| p.period_s()) else {
                return Vec::new();
            };
            let name = format!("{}/{}", entry.forward, entry.reverse);
            let runs = longest_runs(
                rows,
                |_: &crate::solve::PairRow| true,
                |r| r.revolution,
                |r| {
                    let v = [
                        r.omega_x_deg_h,
                        r.omega_z_deg_h,
                        r.tilt_z_urad,
                        r.tilt_x_urad,
                    ];
                    if r.valid { v } else { [f64::NAN; 4] }
                },
            );
            PAIR_SERIES
                .into_iter()
                .enumerate()
                .map(|(c, label)| job("pair", &name, label, t0, runs.run(c)))
                .collect()
        })
        .collect();
    jobs.extend(pair_jobs.into_iter().flatten());
    csv_of_jobs(&jobs)
}

/// One series' line group of `allan.csv`: (source, name, series, its
/// length, its curve). Each series' curve is computed where the series is
/// cut out, so no series outlives its curve.
pub(crate) type Job = (&'static str, String, &'static str, usize, Option<Curve>);

/// The gyro series, in the order of their values ([`csv_with`]).
pub(crate) const GYRO_SERIES: [&str; 5] = [
    "rate_offset_deg_h",
    "tilt_z_urad",
    "tilt_x_urad",
    "frame_rate_x_deg_h",
    "frame_rate_z_deg_h",
];
/// The pair series, in the order of their values.
pub(crate) const PAIR_SERIES: [&str; 4] = [
    "omega_x_deg_h",
    "omega_z_deg_h",
    "tilt_z_urad",
    "tilt_x_urad",
];

/// The [`Job`] of one series `y` (its longest run) with τ0 = `t0`.
pub(crate) fn series_job(
    source: &'static str,
    name: &str,
    label: &'static str,
    t0: f64,
    y: &[f64],
) -> Job {
    (
        source,
        name.to_string(),
        label,
        y.len(),
        of_series(y, t0).ok(),
    )
}

/// The text of `allan.csv` from its series' jobs, in order.
pub(crate) fn csv_of_jobs(jobs: &[Job]) -> String {
    let mut out = String::from(HEADER);
    for (source, name, label, len, c) in jobs {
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
                len,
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
    use super::{longest_run, longest_runs};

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

    /// The one-pass runs of several series equal the runs of each series'
    /// own `(revolution, value)` list, on series with skipped (not kept)
    /// rows, NaN and infinite values, gaps and repeats in the revolution
    /// numbers, ties between equal runs, and none kept at all.
    #[test]
    fn one_pass_runs_equal_the_per_series_runs() {
        // (kept, revolution, two values)
        type Item = (bool, i64, [f64; 2]);
        let mut state = 99u64;
        let mut next = |k: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % k
        };
        let mut cases: Vec<Vec<Item>> = vec![
            vec![],
            vec![(false, 0, [1.0, 2.0])],
            vec![(true, 0, [f64::NAN, 1.0])],
            // Two runs of equal length: the first wins.
            vec![
                (true, 0, [1.0, 1.0]),
                (true, 1, [2.0, 2.0]),
                (true, 2, [f64::NAN, 3.0]),
                (true, 3, [4.0, 4.0]),
                (true, 4, [5.0, f64::INFINITY]),
            ],
        ];
        for len in [1usize, 2, 7, 40, 300] {
            for _ in 0..20 {
                let mut k = next(5) as i64 - 2;
                let items = (0..len)
                    .map(|_| {
                        k += match next(10) {
                            0 => 2,
                            1 => 0,
                            _ => 1,
                        };
                        let value = |x: u64| match x {
                            0 => f64::NAN,
                            1 => f64::NEG_INFINITY,
                            x => x as f64 * 0.5,
                        };
                        (next(8) != 0, k, [value(next(12)), value(next(4))])
                    })
                    .collect();
                cases.push(items);
            }
        }
        for items in &cases {
            let runs = longest_runs(items, |i: &Item| i.0, |i| i.1, |i| i.2);
            for c in 0..2 {
                let run = runs.run(c);
                let series: Vec<(i64, f64)> = items
                    .iter()
                    .filter(|i| i.0)
                    .map(|i| (i.1, i.2[c]))
                    .collect();
                let direct = longest_run(&series);
                assert_eq!(
                    run.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    direct.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    "series {c} of {items:?}"
                );
            }
        }
    }
}
