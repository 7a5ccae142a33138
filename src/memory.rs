//! Large output vectors (one entry per revolution: at 2 rotations/s a
//! 1 GiB recording has 5.4 M of them, ~1 GB of full rows).
//!
//! Filling fresh anonymous memory costs a page fault per 4 KiB page. These
//! vectors were advised into transparent huge pages (`MADV_HUGEPAGE`, one
//! fault per 2 MiB), which saved ~0.15 s on machine A; on machine B (the
//! 2-vCPU VM of issue 14's measurements, THP `madvise`) it cost instead:
//! default `process` at h = 25, rows table advised or not, side by side,
//! 2.1–2.3 s of system time against 1.1–1.2 s (the first touch of a huge
//! page there took 2.7–4.9 s/GB after a pause, of 4 KiB pages 0.9–1.3 s/GB:
//! free 2 MiB blocks are the ones handed back to the hypervisor). So they
//! are ordinary vectors now; [`large_vec`] is where to change that.

use std::mem::MaybeUninit;
use std::ops::Range;

/// An empty vector with room for `capacity` elements (see the module docs).
pub fn large_vec<T>(capacity: usize) -> Vec<T> {
    Vec::with_capacity(capacity)
}

/// One gyro-major table with room for a given number of elements per
/// gyro ([`large_vec`]), handed out as one slot slice per gyro to be filled
/// in parallel, then made whole.
pub struct GyroMajor<T> {
    vec: Vec<T>,
    ranges: Vec<Range<usize>>,
}

impl<T: Copy> GyroMajor<T> {
    /// Room for `lens[g]` elements for gyro `g`, in gyro order.
    pub fn new(lens: impl IntoIterator<Item = usize>) -> GyroMajor<T> {
        let mut ranges = Vec::new();
        let mut total = 0;
        for len in lens {
            ranges.push(total..total + len);
            total += len;
        }
        GyroMajor {
            vec: large_vec(total),
            ranges,
        }
    }

    /// Each gyro's slots, in gyro order.
    pub fn slots(&mut self) -> Vec<&mut [MaybeUninit<T>]> {
        let total = self.ranges.last().map_or(0, |r| r.end);
        let mut rest = &mut self.vec.spare_capacity_mut()[..total];
        let mut out = Vec::with_capacity(self.ranges.len());
        for r in &self.ranges {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(r.len());
            out.push(head);
            rest = tail;
        }
        out
    }

    /// The table and each gyro's range of it.
    ///
    /// # Safety
    /// Every slot of the last [`GyroMajor::slots`] has been written.
    pub unsafe fn assume_written(mut self) -> (Vec<T>, Vec<Range<usize>>) {
        let total = self.ranges.last().map_or(0, |r| r.end);
        // SAFETY: the slots partition the first `total` spare elements and
        // all were written (the caller's contract); `T: Copy` has no drop.
        unsafe { self.vec.set_len(total) };
        (self.vec, self.ranges)
    }
}

/// Maps the pages of `data` (a mapped recording) into this process ahead
/// of reading them, on every core: a cached 1 GiB file otherwise costs
/// ~20 k page faults (one per fault-around window) inside the kernel, about
/// a third of its time at h = 1000. Advice only (Linux ≥ 5.14,
/// `MADV_POPULATE_READ`; elsewhere, or when refused, nothing happens), and
/// skipped for data larger than half the machine's memory, where reading
/// it all ahead would evict the first pages before they are used.
pub fn populate_read(data: &[u8]) {
    #[cfg(target_os = "linux")]
    {
        use rayon::prelude::*;
        // SAFETY: sysconf only reads system constants.
        let (page, pages) = unsafe {
            (
                libc::sysconf(libc::_SC_PAGESIZE),
                libc::sysconf(libc::_SC_PHYS_PAGES),
            )
        };
        let (Ok(page), Ok(pages)) = (usize::try_from(page), usize::try_from(pages)) else {
            return;
        };
        if page == 0 || data.len() > page.saturating_mul(pages) / 2 {
            return;
        }
        const CHUNK: usize = 32 << 20;
        // The whole pages inside `data`.
        let start = (data.as_ptr() as usize).next_multiple_of(page);
        let end = (data.as_ptr() as usize + data.len()) / page * page;
        if end <= start {
            return;
        }
        (start..end).step_by(CHUNK).par_bridge().for_each(|a| {
            let len = CHUNK.min(end - a);
            // SAFETY: [a, a + len) is whole pages inside `data`, which is
            // borrowed (so mapped) for the whole call; MADV_POPULATE_READ
            // only faults pages in for reading, as reading them would, and
            // never changes their contents (past the end of a truncated
            // file it fails with EFAULT instead of raising SIGBUS). The
            // result is ignored: advice.
            unsafe {
                libc::madvise(a as *mut libc::c_void, len, libc::MADV_POPULATE_READ);
            }
        });
    }
    #[cfg(not(target_os = "linux"))]
    let _ = data;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_and_small_vectors_hold_what_is_pushed() {
        for n in [0usize, 10, (2 << 20) / 8 + 12_345] {
            let mut v: Vec<u64> = large_vec(n);
            assert!(v.capacity() >= n);
            v.extend((0..n as u64).map(|i| i * 3));
            assert!(v.iter().enumerate().all(|(i, &x)| x == i as u64 * 3));
        }
    }

    #[test]
    fn populating_changes_no_byte() {
        let data: Vec<u8> = (0..(3usize << 20) + 17).map(|i| (i % 251) as u8).collect();
        populate_read(&data);
        populate_read(&data[5..]);
        populate_read(&[]);
        assert!(data.iter().enumerate().all(|(i, &x)| x == (i % 251) as u8));
    }

    #[test]
    fn gyro_major_slots_partition_the_table() {
        let mut t: GyroMajor<u32> = GyroMajor::new([3, 0, 5]);
        for (g, slots) in t.slots().into_iter().enumerate() {
            for (i, s) in slots.iter_mut().enumerate() {
                s.write(10 * g as u32 + i as u32);
            }
        }
        // SAFETY: every slot was written above.
        let (v, ranges) = unsafe { t.assume_written() };
        assert_eq!(v, [0, 1, 2, 20, 21, 22, 23, 24]);
        assert_eq!(ranges, [0..3, 3..3, 3..8]);
    }
}
