//! Stage 1 of the f32 kernel, compact: one rounded f32 per difference for a
//! span of whole even `n` whose every |D| (or |D − R|) is bounded, checked
//! on the way; a span that exceeds the bound is redone exactly.

use super::exact::{PREFETCH_AHEAD, Ptrs, prefetch, two_diff};
use super::*;

/// The constants of one compact pass (stored unit).
#[derive(Clone, Copy)]
pub(super) struct Compact {
    /// The reference R (0: the plain form).
    pub(super) reference: f32,
    /// The compact bound on |D − R| ([`COMPACT_LIMIT_RAD`], rounded down).
    pub(super) limit: f32,
    /// The offset form's fast path needs `|x[i]| ≥ floor` (see [`compact_body`]).
    pub(super) floor: f32,
}

impl Compact {
    /// The constants for `reference` and a bound of `limit` (stored unit).
    #[inline]
    pub(super) fn new(reference: f32, limit: f64) -> Compact {
        // Rounded down: the f32 test |e| ≤ limit then implies the f64 bound.
        let mut l = limit as f32;
        if f64::from(l) > limit {
            l = l.next_down();
        }
        // 2·(|R| + limit) with room for the roundings of the tested values.
        let floor = (OFFSET_MARGIN * (f64::from(reference.abs()) + limit)) as f32;
        Compact {
            reference,
            limit: l,
            floor: floor.next_up(),
        }
    }
}

/// Even lags, compact form, one vector at `i`: stores `D1 − R` (one f32 per
/// difference) and returns whether all of its lanes are finite and within
/// the compact bound.
///
/// The fast path is a plain `d = fl(a − b)` (`a = x[i+h]`, `b = x[i]`):
/// - plain form (R = 0): one rounding, `≤ 2⁻²⁴·|D|`, as the compact form
///   allows, when no lane wraps (a wrap makes |d| ≈ P, far above the bound);
/// - offset form: when `|e| = |fl(d − R)| ≤ limit` and `|b| ≥ floor =
///   2.001·(|R| + limit)`, |a − b| ≤ |R| + limit (to a rounding) puts `a/b`
///   in `[1/2, 2]`, so `d` is exact (Sterbenz), and `d` lies within
///   `R ± limit ⊂ [R/2, 2R]` (|R| > 2·limit), so `e = d − R` is exact too.
///
/// A vector with any lane outside (a wrap, a sample near 0 for the offset
/// form, a non-finite value) is redone with the exact forms: with a wrap
/// (k = ±1) and a small D both samples lie near ±P/2, so `a − k·H_hi` and
/// `b + k·H_hi` (H = P/2 split in f32) are exact by Sterbenz and their
/// difference rounds at the spacing of D: the unwrapped `a − b` ≈ ±P is
/// never rounded into the result (DESIGN §3's split-π form); the offset
/// form takes the exact pair of D less R, rounded once (module docs).
///
/// # Safety
/// `x[i .. i + h + LANES]` readable and `d1h[i .. i + LANES]` writable (see the caller).
#[inline(always)]
pub(super) unsafe fn compact_body<S: Simd, const WRAP: bool, const OFFSET: bool>(
    s: S,
    p: Ptrs,
    w1: usize,
    w: Wrap32,
    c: Compact,
    i: usize,
) -> bool {
    let abs = |v| s.and(v, s.splat(f32::from_bits(0x7fff_ffff)));
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (a, b) = (s.load_ptr(p.x.add(i + w1)), s.load_ptr(p.x.add(i)));
        let d = s.sub(a, b);
        let limit = s.splat(c.limit);
        let (e, fast) = if OFFSET {
            let e = s.sub(d, s.splat(c.reference));
            (e, !s.any_above2(abs(e), limit, s.splat(c.floor), abs(b)))
        } else {
            (d, !s.any_above(abs(d), limit))
        };
        let e = if fast {
            e
        } else if OFFSET {
            let (hi, lo) = two_diff::<S, WRAP>(s, a, b, w);
            s.add(s.sub(hi, s.splat(c.reference)), lo)
        } else if WRAP {
            let magic = s.splat(ROUND_MAGIC);
            let k = s.sub(s.mul_add(d, s.splat(w.inv), magic), magic);
            let half_hi = s.splat(0.5 * w.neg_hi);
            let t = s.mul_add(k, half_hi, a);
            let u = s.sub(b, s.mul(k, half_hi));
            s.mul_add(k, s.splat(w.neg_lo), s.sub(t, u))
        } else {
            return false;
        };
        s.store_ptr(p.d1h.add(i), e);
        fast || !s.any_above(abs(e), limit)
    }
}

/// `wrap(x[i + w1] − x[i])` in f32: the offset form's reference candidate
/// (any D of the span will do; how well it is computed only decides which
/// form the span tries, never a result).
#[inline]
pub(super) fn first_d(x: &[f32], w1: usize, wrap: Option<Wrap32>) -> f32 {
    let d = x[w1] - x[0];
    match wrap {
        // Rounded with the magic constant (`f32::round` is a libm call on
        // the x86-64 baseline).
        Some(w) => d + w.neg_hi * ((d * w.inv + ROUND_MAGIC) - ROUND_MAGIC),
        None => d,
    }
}

/// The compact pass over `n` window starts: stores `D − R` in `p.d1h[..n]`
/// ([`compact_body`]) and returns whether the compact form holds: every
/// stored value finite and within the bound. It stops at the first vector
/// that is not. The pass reads every sample of the span (`x[i]` and
/// `x[i + h]` for `i < count + h` cover `x[..count + 2h]`), and a
/// non-finite sample makes its differences non-finite, so `true` also
/// proves the span's samples finite.
#[inline(always)]
pub(super) fn compact_pass<S: Simd, const WRAP: bool, const OFFSET: bool>(
    s: S,
    p: Ptrs,
    w1: usize,
    w: Wrap32,
    c: Compact,
    n: usize,
) -> bool {
    if n < lanes(s) {
        // SAFETY: i + 1 ≤ n: the loads end at n − 1 + h < x.len()
        // (asserted by the caller), the store inside d1h[..n] (sized).
        return (0..n).all(|i| unsafe { compact_body::<_, WRAP, OFFSET>(Scalar, p, w1, w, c, i) });
    }
    let last = n - lanes(s);
    let mut i = 0;
    while i <= last {
        prefetch(p.x.wrapping_add(i + w1 + PREFETCH_AHEAD));
        // SAFETY: i + LANES ≤ n: the loads end at n − 1 + h < x.len()
        // (asserted by the caller), the stores inside d1h[..n] (sized,
        // borrowed by nothing else).
        if !unsafe { compact_body::<_, WRAP, OFFSET>(s, p, w1, w, c, i) } {
            return false;
        }
        i += lanes(s);
    }
    // SAFETY: as above for the (overlapping) last vector at n − LANES.
    i == n || unsafe { compact_body::<_, WRAP, OFFSET>(s, p, w1, w, c, last) }
}
