//! Stage 2 of the f32 kernel: the weighted sums of each revolution's window
//! starts from the span's difference arrays, in f32 lanes about the
//! revolution's predictor, flushed to f64 per block.

use super::exact::prefetch_l2;
use super::*;

/// Lane masks: `MASK[16 − r..]` starts with r all-ones lanes, then zeros.
pub(super) static MASK: [u32; 32] = {
    let mut m = [0u32; 32];
    let mut i = 0;
    while i < 16 {
        m[i] = u32::MAX;
        i += 1;
    }
    m
};

/// The four difference arrays of a span, viewed from one revolution's first window start.
#[derive(Clone, Copy)]
pub(super) struct View<'a> {
    pub(super) compact: bool,
    pub(super) d1h: &'a [f32],
    pub(super) d1l: &'a [f32],
    pub(super) d2h: &'a [f32],
    pub(super) d2l: &'a [f32],
}

impl<'a> View<'a> {
    #[inline]
    pub(super) fn new(k: &Angle32, b: &'a Buffers, compact: bool) -> View<'a> {
        match k.mode {
            LagMode::Even if compact => View {
                compact,
                d1h: &b.d1h,
                d1l: &b.d1h,
                d2h: &b.d1h[k.w1..],
                d2l: &b.d1h[k.w1..],
            },
            LagMode::Even => View {
                compact,
                d1h: &b.d1h,
                d1l: &b.d1l,
                d2h: &b.d1h[k.w1..],
                d2l: &b.d1l[k.w1..],
            },
            _ => View {
                compact,
                d1h: &b.d1h,
                d1l: &b.d1l,
                d2h: &b.d2h,
                d2l: &b.d2l,
            },
        }
    }

    #[inline]
    pub(super) fn at(&self, o: usize) -> View<'a> {
        View {
            compact: self.compact,
            d1h: &self.d1h[o..],
            d1l: &self.d1l[o..],
            d2h: &self.d2h[o..],
            d2l: &self.d2l[o..],
        }
    }

    /// `4y` at window start `i`, in f64 from the exact parts (for the picks).
    #[inline(always)]
    pub(super) fn y4(&self, i: usize) -> f64 {
        let f = f64::from;
        if self.compact {
            f(self.d2h[i]) - f(self.d1h[i])
        } else {
            (f(self.d2h[i]) - f(self.d1h[i])) + (f(self.d2l[i]) - f(self.d1l[i]))
        }
    }
}

/// One vector of the reduction at `j`: with `e = y₄ − (a·c + b·s)` (the
/// residual about the revolution's predictor, see [`span`]),
/// `acc += [e·c, e·s, e², D1 + D2]`, with the lanes outside `mask` cleared
/// when `MASKED`.
///
/// # Safety
/// The four arrays of `v` and the tables readable at `j .. j + LANES`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) unsafe fn accumulate<S: Simd, const MASKED: bool, const COMPACT: bool>(
    s: S,
    acc: &mut [S::V; 4],
    v: &View<'_>,
    c: *const f32,
    sn: *const f32,
    predictor: (S::V, S::V),
    j: usize,
    mask: S::V,
) {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (h1, h2) = (
            s.load_ptr(v.d1h.as_ptr().add(j)),
            s.load_ptr(v.d2h.as_ptr().add(j)),
        );
        let (y, mut r) = if COMPACT {
            (s.sub(h2, h1), s.add(h1, h2))
        } else {
            let (l1, l2) = (
                s.load_ptr(v.d1l.as_ptr().add(j)),
                s.load_ptr(v.d2l.as_ptr().add(j)),
            );
            // The low parts matter in the rate sum too: without them a
            // tilt-dominated D would leave 2⁻²⁴·|D| per term in a sum that
            // should nearly cancel.
            (
                s.add(s.sub(h2, h1), s.sub(l2, l1)),
                s.add(s.add(h1, h2), s.add(l1, l2)),
            )
        };
        let (cj, sj) = (s.load_ptr(c.add(j)), s.load_ptr(sn.add(j)));
        // Two fused steps, `(y − a·c) − b·s`: two roundings and two
        // operations where `y − (a·c + b·s)` took three of each.
        let mut e = s.neg_mul_add(predictor.1, sj, s.neg_mul_add(predictor.0, cj, y));
        if MASKED {
            e = s.and(e, mask);
            r = s.and(r, mask);
        }
        acc[0] = s.mul_add(e, cj, acc[0]);
        acc[1] = s.mul_add(e, sj, acc[1]);
        acc[2] = s.mul_add(e, e, acc[2]);
        acc[3] = s.add(acc[3], r);
    }
}

/// Stage 2: the sums of `len` window starts from `v`, weighted by the tables
/// from j = 0. The arrays must stay readable one vector past `len`
/// ([`TAIL_PAD`]; the tables are zero-padded). The lines of `ahead` up to
/// `len` are prefetched on the way, one per vector (stage 2 runs from the
/// caches, so the memory would otherwise idle while it does).
#[inline(always)]
pub(super) fn revolution_sums<S: Simd>(
    s: S,
    v: &View<'_>,
    c: &[f32],
    sn: &[f32],
    predictor: [f32; 2],
    len: usize,
    ahead: &[f32],
) -> [f64; 4] {
    if v.compact {
        revolution_sums_for::<S, true>(s, v, c, sn, predictor, len, ahead)
    } else {
        revolution_sums_for::<S, false>(s, v, c, sn, predictor, len, ahead)
    }
}

#[inline(always)]
pub(super) fn revolution_sums_for<S: Simd, const COMPACT: bool>(
    s: S,
    v: &View<'_>,
    c: &[f32],
    sn: &[f32],
    predictor: [f32; 2],
    len: usize,
    ahead: &[f32],
) -> [f64; 4] {
    let pv = (s.splat(predictor[0]), s.splat(predictor[1]));
    let padded = len.next_multiple_of(S::LANES);
    assert!(
        padded
            <= v.d1h
                .len()
                .min(v.d1l.len())
                .min(v.d2h.len())
                .min(v.d2l.len())
            && padded <= c.len().min(sn.len())
            && S::LANES <= 16
    );
    let (cp, sp) = (c.as_ptr(), sn.as_ptr());
    let ones = s.splat(f32::from_bits(u32::MAX));
    let mut out = [0.0f64; 4];
    let mut j = 0;
    while j < padded {
        let block_end = (j + BLOCK_TERMS * S::LANES).min(padded);
        // Two accumulator sets: twice the independent FMA chains.
        let mut a = [s.splat(0.0); 4];
        let mut b = [s.splat(0.0); 4];
        while j + 2 * S::LANES <= block_end && j + 2 * S::LANES <= len {
            if j + 2 * S::LANES <= ahead.len() {
                prefetch_l2(ahead[j..].as_ptr());
                prefetch_l2(ahead[j + S::LANES..].as_ptr());
            }
            // SAFETY: j + 2·LANES ≤ len ≤ every array's length (asserted).
            unsafe {
                accumulate::<S, false, COMPACT>(s, &mut a, v, cp, sp, pv, j, ones);
                accumulate::<S, false, COMPACT>(s, &mut b, v, cp, sp, pv, j + S::LANES, ones);
            }
            j += 2 * S::LANES;
        }
        while j < block_end {
            let rem = len - j;
            // SAFETY: j + LANES ≤ padded ≤ every array's length (asserted);
            // MASK[16 − r .. 16 − r + LANES] lies inside MASK (LANES ≤ 16).
            unsafe {
                if rem >= S::LANES {
                    accumulate::<S, false, COMPACT>(s, &mut a, v, cp, sp, pv, j, ones);
                } else {
                    let m = s.load_ptr(MASK.as_ptr().add(16 - rem).cast::<f32>());
                    accumulate::<S, true, COMPACT>(s, &mut a, v, cp, sp, pv, j, m);
                }
            }
            j += S::LANES;
        }
        let sum = [
            s.add(a[0], b[0]),
            s.add(a[1], b[1]),
            s.add(a[2], b[2]),
            s.add(a[3], b[3]),
        ];
        for (o, r) in out.iter_mut().zip(s.reduce4(sum)) {
            *o += r;
        }
    }
    out
}
