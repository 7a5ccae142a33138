//! Where a backend's statistics go: a sink the caller provides (DESIGN §1).
//!
//! A backend asks the sink for one [`StatsWriter`] per *part* — a run of
//! consecutive revolutions of one gyro — and pushes each revolution's
//! [`RevStats`] into its part's writer, in order, from whatever thread runs
//! that part. What happens to the statistics (kept, solved into rows,
//! summarised) is the caller's business: the solve lives in the sink, not in
//! the backend.
//!
//! [`Table`] is the sink the crate's callers use: one gyro-major table of
//! `T` made from each revolution's statistics by a per-gyro [`MakeRow`]. It
//! is sound whatever a backend does: its parts are disjoint `&mut` slices
//! (so no two writers can touch a slot), each writer fills its slice in
//! order (a push past the end panics), and [`Table::finish`] proves every
//! slot written by counting — the parts' lengths add up to the table's, so
//! the sum of the writers' fills equals it only when every slice is full.

use std::mem::MaybeUninit;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::{Error, Result};
use crate::memory::GyroMajor;
use crate::plan::{Plan, Revolution};
use crate::stats::RevStats;

/// Receives one part's revolutions, in order.
pub trait StatsWriter: Send {
    /// The next revolution of the part (`revolution` as the plan gives it)
    /// and its statistics. Panics past the part's end.
    fn push(&mut self, revolution: &Revolution, stats: &RevStats);
}

/// What a backend streams into.
pub trait StatsSink {
    /// One writer per entry of `parts`, `(gyro, revolutions)`. Each gyro's
    /// parts, in the order given, must be consecutive runs of its
    /// revolutions that start at position 0 and cover all of them;
    /// otherwise an error, and no writer.
    fn writers(&mut self, parts: &[(usize, usize)]) -> Result<Vec<Box<dyn StatsWriter + '_>>>;
}

/// Makes a table entry from one revolution's statistics (one per writer,
/// cloned from the gyro's: it may keep state across a part's revolutions).
pub trait MakeRow<T>: Clone + Send {
    /// The entry of `revolution`.
    fn make(&mut self, revolution: &Revolution, stats: &RevStats) -> T;
}

/// Keeps the statistics themselves.
#[derive(Clone, Copy, Debug, Default)]
pub struct KeepStats;

impl MakeRow<RevStats> for KeepStats {
    #[inline]
    fn make(&mut self, _: &Revolution, stats: &RevStats) -> RevStats {
        *stats
    }
}

/// Where a [`Table`] keeps its entries.
enum Storage<T> {
    /// One allocation, gyro after gyro (the rows a run writes out).
    GyroMajor(GyroMajor<T>),
    /// One vector per gyro (statistics kept per gyro: no copy to split them).
    PerGyro(Vec<Vec<T>>),
}

/// A table of `T`, one per revolution of every plan, filled by the writers
/// it hands out (module docs).
pub struct Table<T, M> {
    storage: Storage<T>,
    lens: Vec<usize>,
    makers: Vec<M>,
    filled: AtomicUsize,
    /// Whether `writers` has handed out the slots (it does so once).
    handed_out: bool,
}

impl<T: Copy + Send, M: MakeRow<T>> Table<T, M> {
    /// Room for every revolution of `plans`, gyro-major in one allocation;
    /// gyro `g`'s entries are made by `makers[g]` (panics unless there is one
    /// maker per plan).
    pub fn new(plans: &[Plan], makers: Vec<M>) -> Table<T, M> {
        let lens: Vec<usize> = plans.iter().map(|p| p.revolutions().len()).collect();
        Table::with(
            Storage::GyroMajor(GyroMajor::new(lens.iter().copied())),
            lens,
            makers,
        )
    }

    /// [`Table::new`] with one vector per gyro ([`Table::finish_per_gyro`]).
    pub fn per_gyro(plans: &[Plan], makers: Vec<M>) -> Table<T, M> {
        let lens: Vec<usize> = plans.iter().map(|p| p.revolutions().len()).collect();
        let vecs = lens.iter().map(|&n| crate::memory::large_vec(n)).collect();
        Table::with(Storage::PerGyro(vecs), lens, makers)
    }

    fn with(storage: Storage<T>, lens: Vec<usize>, makers: Vec<M>) -> Table<T, M> {
        assert_eq!(
            lens.len(),
            makers.len(),
            "a table needs one row maker per plan"
        );
        Table {
            storage,
            lens,
            makers,
            filled: AtomicUsize::new(0),
            handed_out: false,
        }
    }

    /// Whether every slot was written; an error naming the shortfall otherwise.
    fn check_full(&self) -> Result<()> {
        let total: usize = self.lens.iter().sum();
        let filled = self.filled.load(Ordering::Relaxed);
        if filled != total {
            return Err(Error::Backend(format!(
                "the backend wrote {filled} of {total} revolutions"
            )));
        }
        Ok(())
    }

    /// The gyro-major table and each gyro's range of it, once every slot is
    /// written; an error naming the shortfall otherwise. (A per-gyro table
    /// is concatenated.)
    pub fn finish(self) -> Result<(Vec<T>, Vec<Range<usize>>)> {
        self.check_full()?;
        if matches!(self.storage, Storage::PerGyro(_)) {
            let per = self.finish_per_gyro()?;
            let mut ranges = Vec::with_capacity(per.len());
            let mut all = Vec::with_capacity(per.iter().map(Vec::len).sum());
            for v in per {
                ranges.push(all.len()..all.len() + v.len());
                all.extend(v);
            }
            return Ok((all, ranges));
        }
        match self.storage {
            // SAFETY: `writers` hands out, once, disjoint slot slices whose
            // lengths add up to the table's (it checks that the parts cover
            // every gyro exactly), each writer writes its slots in order and
            // adds its count to `filled` when dropped, and a push past a
            // slice's end panics. So `filled` equal to the total (checked
            // above) means every slot of the table was written.
            Storage::GyroMajor(table) => Ok(unsafe { table.assume_written() }),
            Storage::PerGyro(_) => unreachable!("handled above"),
        }
    }

    /// Each gyro's entries, once every slot is written (a gyro-major table
    /// is split, with a copy).
    pub fn finish_per_gyro(self) -> Result<Vec<Vec<T>>> {
        self.check_full()?;
        if matches!(self.storage, Storage::GyroMajor(_)) {
            let (all, ranges) = self.finish()?;
            return Ok(ranges.into_iter().map(|r| all[r].to_vec()).collect());
        }
        match self.storage {
            Storage::PerGyro(mut vecs) => {
                for (v, &n) in vecs.iter_mut().zip(&self.lens) {
                    // SAFETY: as in `finish`: the writers filled each
                    // vector's first `n` spare slots (the slices `writers`
                    // handed out), every one of them (`check_full`).
                    unsafe { v.set_len(n) };
                }
                Ok(vecs)
            }
            Storage::GyroMajor(_) => unreachable!("handled above"),
        }
    }
}

impl<T: Copy + Send, M: MakeRow<T>> StatsSink for Table<T, M> {
    fn writers(&mut self, parts: &[(usize, usize)]) -> Result<Vec<Box<dyn StatsWriter + '_>>> {
        check_parts(parts, &self.lens)?;
        // Once only: a second set of writers would count slots twice.
        if std::mem::replace(&mut self.handed_out, true) {
            return Err(Error::Backend("a table hands out its writers once".into()));
        }
        let mut slots: Vec<&mut [MaybeUninit<T>]> = match &mut self.storage {
            Storage::GyroMajor(t) => t.slots(),
            Storage::PerGyro(vecs) => vecs
                .iter_mut()
                .zip(&self.lens)
                .map(|(v, &n)| &mut v.spare_capacity_mut()[..n])
                .collect(),
        };
        let filled = &self.filled;
        let makers = &self.makers;
        Ok(parts
            .iter()
            .map(|&(g, n)| {
                let (head, tail) = std::mem::take(&mut slots[g]).split_at_mut(n);
                slots[g] = tail;
                Box::new(Writer {
                    slots: head,
                    at: 0,
                    maker: makers[g].clone(),
                    filled,
                }) as Box<dyn StatsWriter + '_>
            })
            .collect())
    }
}

/// That `parts` (`(gyro, revolutions)`) cover each gyro's `lens[g]`
/// revolutions exactly, and name no other gyro.
fn check_parts(parts: &[(usize, usize)], lens: &[usize]) -> Result<()> {
    let mut taken = vec![0usize; lens.len()];
    for &(g, n) in parts {
        let Some(t) = taken.get_mut(g) else {
            return Err(Error::Backend(format!(
                "a part names gyro {g} of {}",
                lens.len()
            )));
        };
        *t += n;
    }
    if taken != lens {
        return Err(Error::Backend(format!(
            "the parts cover {taken:?} revolutions per gyro, the plans have {lens:?}"
        )));
    }
    Ok(())
}

/// Keeps no statistics: folds each revolution's into an order-independent
/// digest (a wrapping sum of the bits of every field) and counts them. The
/// sink of a benchmark that times the statistics themselves, as a caller
/// that streams them pays for them: with no table, no fresh memory is
/// touched (at 2 rotations/s a kept table of 5 M statistics spent ~15 % of
/// the kernel's time in page faults).
pub struct Digest {
    lens: Vec<usize>,
    folded: AtomicUsize,
    digest: std::sync::atomic::AtomicU64,
}

impl Digest {
    /// For every revolution of `plans`.
    pub fn new(plans: &[Plan]) -> Digest {
        Digest {
            lens: plans.iter().map(|p| p.revolutions().len()).collect(),
            folded: AtomicUsize::new(0),
            digest: std::sync::atomic::AtomicU64::new(0),
        }
    }

    /// The digest of what was streamed; an error unless every revolution
    /// of the plans was, once.
    pub fn finish(self) -> Result<u64> {
        let (folded, all) = (self.folded.into_inner(), self.lens.iter().sum::<usize>());
        if folded != all {
            return Err(Error::Backend(format!(
                "{folded} revolutions' statistics streamed, the plans have {all}"
            )));
        }
        Ok(self.digest.into_inner())
    }

    /// The digest of one revolution's statistics (what [`Digest`] adds up).
    pub fn of(stats: &RevStats) -> u64 {
        let f = |x: f64| x.to_bits();
        [
            f(stats.sum_y_cos),
            f(stats.sum_y_sin),
            f(stats.sum_y2),
            f(stats.picks[0]),
            f(stats.picks[1]),
            f(stats.picks[2]),
            f(stats.picks[3]),
            f(stats.rate_sum),
            stats.invalid,
        ]
        .iter()
        .fold(0u64, |a, &b| a.rotate_left(7) ^ b)
    }
}

impl StatsSink for Digest {
    fn writers(&mut self, parts: &[(usize, usize)]) -> Result<Vec<Box<dyn StatsWriter + '_>>> {
        check_parts(parts, &self.lens)?;
        Ok(parts
            .iter()
            .map(|&(_, n)| {
                Box::new(DigestWriter {
                    room: n,
                    folded: 0,
                    digest: 0,
                    sink: self,
                }) as Box<dyn StatsWriter + '_>
            })
            .collect())
    }
}

/// One part's writer of a [`Digest`].
struct DigestWriter<'a> {
    room: usize,
    folded: usize,
    digest: u64,
    sink: &'a Digest,
}

impl StatsWriter for DigestWriter<'_> {
    #[inline]
    fn push(&mut self, _: &Revolution, stats: &RevStats) {
        assert!(self.folded < self.room, "a push past the part's end");
        self.folded += 1;
        self.digest = self.digest.wrapping_add(Digest::of(stats));
    }
}

impl Drop for DigestWriter<'_> {
    fn drop(&mut self) {
        self.sink.folded.fetch_add(self.folded, Ordering::Relaxed);
        self.sink.digest.fetch_add(self.digest, Ordering::Relaxed);
    }
}

/// One part's writer: its slots, filled in order.
struct Writer<'a, T, M> {
    slots: &'a mut [MaybeUninit<T>],
    at: usize,
    maker: M,
    filled: &'a AtomicUsize,
}

impl<T: Copy + Send, M: MakeRow<T>> StatsWriter for Writer<'_, T, M> {
    #[inline]
    fn push(&mut self, revolution: &Revolution, stats: &RevStats) {
        let row = self.maker.make(revolution, stats);
        self.slots[self.at].write(row);
        self.at += 1;
    }
}

impl<T, M> Drop for Writer<'_, T, M> {
    fn drop(&mut self) {
        self.filled.fetch_add(self.at, Ordering::Relaxed);
    }
}

/// The parts of a backend that writes each gyro whole: `(g, revolutions)`.
pub fn one_part_per_gyro(plans: &[Plan]) -> Vec<(usize, usize)> {
    plans
        .iter()
        .enumerate()
        .map(|(g, p)| (g, p.revolutions().len()))
        .collect()
}

/// Every revolution's statistics of `plans`, per gyro: `stream` runs a
/// backend into a [`Table`] of [`KeepStats`].
pub fn collect(
    plans: &[Plan],
    stream: impl FnOnce(&mut dyn StatsSink) -> Result<()>,
) -> Result<Vec<Vec<RevStats>>> {
    let mut table = Table::per_gyro(plans, vec![KeepStats; plans.len()]);
    stream(&mut table)?;
    table.finish_per_gyro()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{GyroEntry, Quantity};

    fn plans() -> Vec<Plan> {
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz: 2.0,
            phase0_deg: 0.0,
        };
        vec![
            Plan::new(&g, 100.0, 1000, Quantity::Angle).unwrap(),
            Plan::new(&g, 100.0, 500, Quantity::Angle).unwrap(),
        ]
    }

    #[test]
    fn parts_that_do_not_cover_every_gyro_are_refused() {
        let plans = plans();
        let (a, b) = (plans[0].revolutions().len(), plans[1].revolutions().len());
        let mut t = Table::new(&plans, vec![KeepStats; 2]);
        // Too few, too many, a gyro that does not exist.
        for parts in [
            vec![(0, a), (1, b - 1)],
            vec![(0, a), (1, b), (1, 1)],
            vec![(0, a), (1, b), (2, 1)],
        ] {
            assert!(t.writers(&parts).is_err(), "{parts:?} accepted");
        }
        assert_eq!(t.writers(&[(0, 3), (1, b), (0, a - 3)]).unwrap().len(), 3);
        // A second set of writers would count slots twice.
        assert!(t.writers(&[(0, a), (1, b)]).is_err());
    }

    #[test]
    fn a_table_with_unwritten_slots_is_an_error_not_uninitialised_rows() {
        // The former hole: rows assumed written when a backend (or a caller
        // zipping plans with shorter statistics) left some out.
        let plans = plans();
        let (a, b) = (plans[0].revolutions().len(), plans[1].revolutions().len());
        let mut t = Table::new(&plans, vec![KeepStats; 2]);
        {
            let mut w = t.writers(&[(0, a), (1, b)]).unwrap();
            let rev = plans[0].revolutions().get(0);
            w[0].push(&rev, &RevStats::default());
        }
        let err = t.finish().unwrap_err().to_string();
        assert!(err.contains(&format!("wrote 1 of {}", a + b)), "{err}");
    }

    #[test]
    #[should_panic]
    fn a_push_past_the_part_panics() {
        let plans = plans();
        let (a, b) = (plans[0].revolutions().len(), plans[1].revolutions().len());
        let mut t = Table::new(&plans, vec![KeepStats; 2]);
        let mut w = t.writers(&[(0, a), (1, b)]).unwrap();
        let rev = plans[1].revolutions().get(0);
        for _ in 0..=b {
            w[1].push(&rev, &RevStats::default());
        }
    }

    /// Distinct statistics for revolution `i` of gyro `g`.
    fn stats(g: usize, i: usize) -> RevStats {
        RevStats {
            sum_y_cos: g as f64 + 0.5 * i as f64,
            rate_sum: -(i as f64),
            picks: [i as f64, f64::NAN, 1.0, 2.0],
            invalid: (i % 3) as u64,
            ..RevStats::default()
        }
    }

    /// The digest of pushing every revolution of `plans` through `parts`.
    fn digest_through(plans: &[Plan], parts: &[(usize, usize)]) -> Result<u64> {
        let mut d = Digest::new(plans);
        {
            let mut writers = d.writers(parts)?;
            let mut next = vec![0usize; plans.len()];
            for (w, &(g, n)) in writers.iter_mut().zip(parts) {
                for _ in 0..n {
                    let rev = plans[g].revolutions().get(next[g]);
                    w.push(&rev, &stats(g, next[g]));
                    next[g] += 1;
                }
            }
        }
        d.finish()
    }

    #[test]
    fn a_digest_folds_every_revolution_once_whatever_the_parts() {
        let plans = plans();
        let (a, b) = (plans[0].revolutions().len(), plans[1].revolutions().len());
        let expected = (0..a)
            .map(|i| Digest::of(&stats(0, i)))
            .chain((0..b).map(|i| Digest::of(&stats(1, i))))
            .fold(0u64, u64::wrapping_add);
        assert_eq!(digest_through(&plans, &[(0, a), (1, b)]).unwrap(), expected);
        assert_eq!(
            digest_through(&plans, &[(1, 2), (0, 5), (1, b - 2), (0, a - 5)]).unwrap(),
            expected
        );
        // A field changed changes the digest.
        let mut other = stats(0, 0);
        other.sum_y2 = 1.0;
        assert_ne!(Digest::of(&other), Digest::of(&stats(0, 0)));
        // Parts that do not cover the plans are refused, as a table's.
        assert!(digest_through(&plans, &[(0, a), (1, b - 1)]).is_err());
        // Writers that stop early leave a count that does not add up.
        let mut d = Digest::new(&plans);
        {
            let mut w = d.writers(&[(0, a), (1, b)]).unwrap();
            w[0].push(&plans[0].revolutions().get(0), &stats(0, 0));
        }
        let err = d.finish().unwrap_err().to_string();
        assert!(
            err.contains(&format!(
                "1 revolutions' statistics streamed, the plans have {}",
                a + b
            )),
            "{err}"
        );
    }

    #[test]
    #[should_panic(expected = "past the part's end")]
    fn a_digest_push_past_the_part_panics() {
        let plans = plans();
        let mut d = Digest::new(&plans);
        let mut w = d
            .writers(&[
                (0, plans[0].revolutions().len()),
                (1, plans[1].revolutions().len()),
            ])
            .unwrap();
        let rev = plans[1].revolutions().get(0);
        for _ in 0..=plans[1].revolutions().len() {
            w[1].push(&rev, &RevStats::default());
        }
    }
}
