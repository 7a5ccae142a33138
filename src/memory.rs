//! Large output vectors (one entry per revolution: at 2 rotations/s a
//! 1 GiB recording has 5.4 M of them, ~600 MB per table).
//!
//! Filling fresh anonymous memory costs a page fault per 4 KiB page, which
//! at that size takes longer than the kernel that computes the values. On
//! Linux the vectors are advised into transparent huge pages
//! (`MADV_HUGEPAGE`: one fault per 2 MiB where the system allows it, i.e.
//! THP `enabled` is `always` or `madvise`); elsewhere, and when the advice is
//! refused, they are ordinary vectors. The advice never changes contents.

/// Below this many bytes the advice is not worth a system call.
const ADVISE_BYTES: usize = 8 << 20;

/// An empty vector with room for `capacity` elements, advised into huge
/// pages when it is large (see the module docs).
pub fn large_vec<T>(capacity: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(capacity);
    let bytes = v.capacity().saturating_mul(size_of::<T>());
    if bytes >= ADVISE_BYTES {
        advise_huge(v.as_ptr().cast::<u8>(), bytes);
    }
    v
}

#[cfg(target_os = "linux")]
fn advise_huge(ptr: *const u8, bytes: usize) {
    const HUGE: usize = 2 << 20;
    // The whole 2 MiB pages inside the allocation.
    let start = (ptr as usize).next_multiple_of(HUGE);
    let end = (ptr as usize + bytes) / HUGE * HUGE;
    if end > start {
        // SAFETY: [start, end) lies inside the vector's own allocation, which
        // is live; MADV_HUGEPAGE is advice about how to back the range and
        // never changes what is (or will be) stored there. A refusal (THP
        // disabled, an old kernel) leaves ordinary pages, so the result is
        // ignored.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_ptr: *const u8, _bytes: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_and_small_vectors_hold_what_is_pushed() {
        for n in [0usize, 10, (ADVISE_BYTES / 8) + 12_345] {
            let mut v: Vec<u64> = large_vec(n);
            assert!(v.capacity() >= n);
            v.extend((0..n as u64).map(|i| i * 3));
            assert!(v.iter().enumerate().all(|(i, &x)| x == i as u64 * 3));
        }
    }
}
