//! Stage 1 of the f32 kernel, exact: the wrapped first differences of a
//! span as unevaluated f32 pairs (TwoSum with a split period), whole and
//! fractional lags, the compact form of the fractional lags
//! ([`frac_compact_body`]), and the dispatch to the compact forms of whole
//! lags ([`super::compact`]).

use super::compact::{Compact, compact_pass, first_d};
use super::*;

/// Exact `a − b` as `hi + lo`, wrapped into [−P/2, P/2] when `WRAP`.
/// (The constants are splatted here; being loop-invariant scalars in
/// registers, the broadcasts are hoisted out of the loops.)
#[inline(always)]
pub(super) fn two_diff<S: Simd, const WRAP: bool>(
    s: S,
    a: S::V,
    b: S::V,
    w: Wrap32,
) -> (S::V, S::V) {
    let d = s.sub(a, b);
    let ap = s.add(d, b);
    let bp = s.sub(d, ap);
    let r = s.sub(s.sub(a, ap), s.add(b, bp));
    if WRAP {
        let magic = s.splat(ROUND_MAGIC);
        let k = s.sub(s.mul_add(d, s.splat(w.inv), magic), magic);
        // k ∈ {−1, 0, 1}: k·P_hi is exact, and so is the difference
        // (Sterbenz), fused or not.
        (
            s.mul_add(k, s.splat(w.neg_hi), d),
            s.mul_add(k, s.splat(w.neg_lo), r),
        )
    } else {
        (d, r)
    }
}

/// `wrap(a − b)` rounded once (the per-sample steps of the interpolation):
/// the exact pair of [`two_diff`], summed. (Rounding `a − b` first would
/// carry the error of the unwrapped difference, up to 2⁻²⁴·2π, into a step
/// across ±π.)
#[inline(always)]
pub(super) fn step<S: Simd, const WRAP: bool>(s: S, a: S::V, b: S::V, w: Wrap32) -> S::V {
    let (hi, lo) = two_diff::<S, WRAP>(s, a, b, w);
    s.add(hi, lo)
}

/// Samples ahead of the compact pass's leading load that it prefetches.
pub(super) const PREFETCH_AHEAD: usize = 512;

/// Asks for the cache line at `p` into L2 only (a hint: `p` need not be valid).
#[inline(always)]
pub(super) fn prefetch_l2(p: *const f32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes nothing the program can
    // observe; SSE is part of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T1 }>(p.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Asks for the cache line at `p` (a hint: `p` need not be valid). The
/// one prefetch of the cpu kernels (also the sample-major transpose's).
#[inline(always)]
pub(crate) fn prefetch(p: *const f32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes nothing the program can
    // observe; SSE is part of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Whether every value of `x` is finite.
#[inline(always)]
pub fn all_finite<S: Simd>(s: S, x: &[f32]) -> bool {
    let mut acc = s.splat(0.0);
    let mut tail = 0.0f32;
    // v − v is +0 for every finite v and NaN otherwise.
    let mut i = 0;
    while i + S::LANES <= x.len() {
        let v = s.load(&x[i..]);
        acc = s.add(acc, s.sub(v, v));
        i += S::LANES;
    }
    if !x[i..].iter().all(|v| v.is_finite()) {
        tail = f32::NAN;
    }
    let zero = s.splat(0.0);
    (s.reduce4([acc, zero, zero, zero])[0] + f64::from(tail)).is_finite()
}

/// Stage 1: the exact differences for the `count` window starts `0..count`
/// of `x` (x[0] is the first sample of the span's footprint).
///
/// Returns the compact form's reference R (0 for the plain form) when the
/// compact form was used (see [`COMPACT_LIMIT_RAD`]), which also proves
/// every sample finite ([`compact_pass`]); `None` for the exact pairs.
#[inline(always)]
pub(super) fn differences<S: Simd>(
    s: S,
    k: &Angle32,
    x: &[f32],
    count: usize,
    b: &mut Buffers,
) -> Option<f32> {
    match k.wrap {
        Some(_) => differences_for::<S, true>(s, k, x, count, b),
        None => differences_for::<S, false>(s, k, x, count, b),
    }
}

/// Raw pointers of one span's stage-1 loop (bounds checked once, before the loop).
#[derive(Clone, Copy)]
pub(super) struct Ptrs {
    pub(super) x: *const f32,
    pub(super) steps: *mut f32,
    pub(super) d1h: *mut f32,
    pub(super) d1l: *mut f32,
    pub(super) d2h: *mut f32,
    pub(super) d2l: *mut f32,
}

/// Even lags, one vector at window start `i`: D1 = exact wrap(x[i+h] − x[i]).
///
/// # Safety
/// `x[i .. i + h + LANES]` readable and `d1h/d1l[i .. i + LANES]` writable (see the caller).
#[inline(always)]
pub(super) unsafe fn even_body<S: Simd, const WRAP: bool>(
    s: S,
    p: Ptrs,
    w1: usize,
    w: Wrap32,
    i: usize,
) {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (hi, lo) =
            two_diff::<S, WRAP>(s, s.load_ptr(p.x.add(i + w1)), s.load_ptr(p.x.add(i)), w);
        s.store_ptr(p.d1h.add(i), hi);
        s.store_ptr(p.d1l.add(i), lo);
    }
}

/// One vector of per-sample steps at `i`; returns the vector of steps
/// times zero (NaN where a step is not finite), for the caller's finiteness test.
///
/// Where no lane's plain `d = fl(a − b)` exceeds a quarter period (always,
/// unless the angle wraps at `P` and a lane is near a wrap), `d` is stored:
/// it is the same number as [`step`]'s, since then `k = 0` and the exact
/// pair is `d` plus its rounding error `r` (TwoSum), whose sum rounds back
/// to `d` (`d` is the correctly rounded `a − b`). Elsewhere [`step`] itself.
///
/// # Safety
/// `x[i .. i + 1 + LANES]` readable, `steps[i .. i + LANES]` writable.
#[inline(always)]
pub(super) unsafe fn step_body<S: Simd, const WRAP: bool>(
    s: S,
    p: Ptrs,
    w: Wrap32,
    i: usize,
) -> S::V {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (a, b) = (s.load_ptr(p.x.add(i + 1)), s.load_ptr(p.x.add(i)));
        let d = s.sub(a, b);
        let abs = s.and(d, s.splat(f32::from_bits(0x7fff_ffff)));
        // −P_hi/4 < 0 is −|P_hi|/4 (exact: a power of two).
        let v = if !WRAP || !s.any_above(abs, s.splat(-0.25 * w.neg_hi)) {
            d
        } else {
            step::<S, WRAP>(s, a, b, w)
        };
        s.store_ptr(p.steps.add(i), v);
        s.mul(v, s.splat(0.0))
    }
}

/// Fractional lags, one vector at window start `i`.
///
/// # Safety
/// `x[i .. i + 2h_whole + LANES]` and `steps[i + h_whole − 1 .. i + reach − 1 + LANES]`
/// readable, the four D arrays writable at `i .. i + LANES`.
#[inline(always)]
pub(super) unsafe fn frac_body<S: Simd, const WRAP: bool, const FULL_FRAC: bool>(
    s: S,
    p: Ptrs,
    k: &Angle32,
    w: Wrap32,
    i: usize,
) {
    let (w1, w2) = (k.w1, k.w2);
    let interp = |c: [f32; 3], j: usize| {
        // SAFETY: j − 1 .. j + 1 + LANES lie in the readable steps (contract).
        unsafe {
            let st = p.steps.cast_const();
            let v = s.mul(s.splat(c[0]), s.load_ptr(st.add(j - 1)));
            let v = s.mul_add(s.splat(c[1]), s.load_ptr(st.add(j)), v);
            s.mul_add(s.splat(c[2]), s.load_ptr(st.add(j + 1)), v)
        }
    };
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (x0, x1, x2) = (
            s.load_ptr(p.x.add(i)),
            s.load_ptr(p.x.add(i + w1)),
            s.load_ptr(p.x.add(i + w2)),
        );
        let (ah, al) = two_diff::<S, WRAP>(s, x1, x0, w);
        let (bh, bl) = two_diff::<S, WRAP>(s, x2, x1, w);
        let u1 = interp(k.i1, i + w1);
        let bl = if FULL_FRAC {
            s.add(bl, interp(k.i2, i + w2))
        } else {
            bl
        };
        s.store_ptr(p.d1h.add(i), ah);
        s.store_ptr(p.d1l.add(i), s.add(al, u1));
        s.store_ptr(p.d2h.add(i), bh);
        s.store_ptr(p.d2l.add(i), s.sub(bl, u1));
    }
}

/// The constants of the fractional lags' compact pass (stored unit).
#[derive(Clone, Copy)]
pub(super) struct FracCompact {
    /// The reference R and the bound on |D − R| ([`Compact::new`]).
    c: Compact,
    /// The offset form's bound on `|fl(hi − R)|`: `|R|/2.001`, rounded
    /// down, so that passing it proves `hi − R` exact (see [`frac_compact_body`]).
    sterbenz: f32,
}

impl FracCompact {
    fn new(reference: f32, limit: f64) -> FracCompact {
        let bound = f64::from(reference.abs()) / OFFSET_MARGIN;
        let mut sterbenz = bound as f32;
        if f64::from(sterbenz) > bound {
            sterbenz = sterbenz.next_down();
        }
        FracCompact {
            c: Compact::new(reference, limit),
            sterbenz,
        }
    }
}

/// Fractional lags, compact form, one vector at window start `i`: stores
/// `e₁ = D1 − R` in `d1h` and `e₂ = D2 − R` in `d2h` (one f32 each) and
/// returns whether every lane is finite and within the bounds.
///
/// `D = (hi + lo) + u` with `hi + lo` the exact wrapped pair of the whole
/// lag ([`two_diff`]) and `u` the interpolation, as [`frac_body`] computes
/// them; here `e = fl(fl(hi − R) + l)`, `l = fl(lo + u)` (for D2, `l =
/// fl(fl(lo + u₂) − u₁)`: the same `l` as the exact form's low part).
/// `hi − R` is exact: trivially for `R = 0`; for the offset form because
/// the test `|fl(hi − R)| ≤ |R|/2.001` (rounded down) bounds `|hi − R|`
/// below `|R|/2`, so `hi` lies in `[R/2, 2R]` (Sterbenz). So `e` carries
/// the exact form's error plus one rounding, `≤ 2⁻²⁴·|e|`.
///
/// # Safety
/// As [`frac_body`] (`d1h`, `d2h` writable at `i .. i + LANES`).
#[inline(always)]
pub(super) unsafe fn frac_compact_body<
    S: Simd,
    const WRAP: bool,
    const FULL_FRAC: bool,
    const OFFSET: bool,
>(
    s: S,
    p: Ptrs,
    k: &Angle32,
    w: Wrap32,
    fc: FracCompact,
    i: usize,
) -> bool {
    let (w1, w2) = (k.w1, k.w2);
    let abs = |v| s.and(v, s.splat(f32::from_bits(0x7fff_ffff)));
    let interp = |c: [f32; 3], j: usize| {
        // SAFETY: j − 1 .. j + 1 + LANES lie in the readable steps (contract).
        unsafe {
            let st = p.steps.cast_const();
            let v = s.mul(s.splat(c[0]), s.load_ptr(st.add(j - 1)));
            let v = s.mul_add(s.splat(c[1]), s.load_ptr(st.add(j)), v);
            s.mul_add(s.splat(c[2]), s.load_ptr(st.add(j + 1)), v)
        }
    };
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (x0, x1, x2) = (
            s.load_ptr(p.x.add(i)),
            s.load_ptr(p.x.add(i + w1)),
            s.load_ptr(p.x.add(i + w2)),
        );
        let (ah, al) = two_diff::<S, WRAP>(s, x1, x0, w);
        let (bh, bl) = two_diff::<S, WRAP>(s, x2, x1, w);
        let u1 = interp(k.i1, i + w1);
        let bl = if FULL_FRAC {
            s.add(bl, interp(k.i2, i + w2))
        } else {
            bl
        };
        let (l1, l2) = (s.add(al, u1), s.sub(bl, u1));
        let limit = s.splat(fc.c.limit);
        let (e1, e2, ok) = if OFFSET {
            let r = s.splat(fc.c.reference);
            let (t1, t2) = (s.sub(ah, r), s.sub(bh, r));
            let (e1, e2) = (s.add(t1, l1), s.add(t2, l2));
            let st = s.splat(fc.sterbenz);
            let ok = !s.any_above2(abs(e1), limit, abs(t1), st)
                && !s.any_above2(abs(e2), limit, abs(t2), st);
            (e1, e2, ok)
        } else {
            let (e1, e2) = (s.add(ah, l1), s.add(bh, l2));
            (e1, e2, !s.any_above2(abs(e1), limit, abs(e2), limit))
        };
        s.store_ptr(p.d1h.add(i), e1);
        s.store_ptr(p.d2h.add(i), e2);
        ok
    }
}

/// The per-sample steps of a span, computed in order and ahead of their
/// readers: `steps[..done]` are stored. A step vector is read by the
/// window starts up to `reach + LANES` before it, so the compact pass
/// keeps [`STEPS_AHEAD`] vectors more in hand: its loads then find the
/// steps in L1 rather than in a store still in flight, and the span's
/// samples are read from memory while the pass computes.
struct StepPass<S: Simd> {
    done: usize,
    nsteps: usize,
    /// The sum of every step vector times 0 ([`step_body`]).
    zero: S::V,
    zero_tail: f32,
}

/// Step vectors the compact pass computes beyond what it reads.
const STEPS_AHEAD: usize = 4;

impl<S: Simd> StepPass<S> {
    fn new(s: S, nsteps: usize) -> StepPass<S> {
        StepPass {
            done: 0,
            nsteps,
            zero: s.splat(0.0),
            zero_tail: 0.0,
        }
    }

    /// Stores the steps up to `target` (at most all of them).
    ///
    /// # Safety
    /// `x[..nsteps + 1]` readable, `steps[..nsteps]` writable and read by
    /// nothing else while this runs.
    #[inline(always)]
    unsafe fn to<const WRAP: bool>(&mut self, s: S, p: Ptrs, w: Wrap32, target: usize) {
        let target = target.min(self.nsteps);
        if self.nsteps < lanes(s) {
            while self.done < target {
                // SAFETY: done + 1 ≤ nsteps: the loads end at x[nsteps], the
                // store inside steps[..nsteps] (the contract).
                self.zero_tail += unsafe { step_body::<_, WRAP>(Scalar, p, w, self.done) };
                self.done += 1;
            }
            return;
        }
        while self.done < target {
            // The last vector overlaps the previous one (the same values).
            let at = self.done.min(self.nsteps - lanes(s));
            prefetch(p.x.wrapping_add(at + PREFETCH_AHEAD));
            // SAFETY: at + LANES ≤ nsteps: the loads end at x[nsteps], the
            // stores inside steps[..nsteps] (the contract).
            self.zero = s.add(self.zero, unsafe { step_body::<_, WRAP>(s, p, w, at) });
            self.done = at + lanes(s);
        }
    }

    /// Whether every step stored so far is finite (once all are: whether
    /// every sample is, or a difference of finite samples overflowed).
    fn finite(&self, s: S) -> bool {
        let z = self.zero;
        (s.reduce4([z, z, z, z])[0] + f64::from(self.zero_tail)).is_finite()
    }
}

/// The fractional lags' compact pass over the `count` window starts
/// ([`frac_compact_body`]), with the steps computed just ahead: whether
/// the compact form holds for all of them. It stops at the first vector
/// that fails; either way, every step is stored when it returns.
///
/// # Safety
/// The contract of [`frac_body`] for every window start `i < count`, and
/// that of [`StepPass::to`].
#[inline(always)]
unsafe fn frac_compact_pass<
    S: Simd,
    const WRAP: bool,
    const FULL_FRAC: bool,
    const OFFSET: bool,
>(
    s: S,
    p: Ptrs,
    k: &Angle32,
    w: Wrap32,
    fc: FracCompact,
    count: usize,
    steps: &mut StepPass<S>,
) -> bool {
    // SAFETY (every block below): i + LANES ≤ count (or i + 1 ≤ count for
    // one lane) is the caller's contract; the steps the bodies read, below
    // i + reach + LANES, are stored first.
    let ok = if count < lanes(s) {
        unsafe { steps.to::<WRAP>(s, p, w, usize::MAX) };
        (0..count).all(|i| unsafe {
            frac_compact_body::<_, WRAP, FULL_FRAC, OFFSET>(Scalar, p, k, w, fc, i)
        })
    } else {
        let ahead = k.reach + (1 + STEPS_AHEAD) * lanes(s);
        let last = count - lanes(s);
        let mut i = 0;
        let mut ok = true;
        while i <= last {
            unsafe { steps.to::<WRAP>(s, p, w, i + ahead) };
            if !unsafe { frac_compact_body::<_, WRAP, FULL_FRAC, OFFSET>(s, p, k, w, fc, i) } {
                ok = false;
                break;
            }
            i += lanes(s);
        }
        ok && (i == count
            || unsafe { frac_compact_body::<_, WRAP, FULL_FRAC, OFFSET>(s, p, k, w, fc, last) })
    };
    // SAFETY: the caller's contract.
    unsafe { steps.to::<WRAP>(s, p, w, usize::MAX) };
    ok
}

/// [`frac_compact_pass`] for the plan's lag mode and the form of `fc`.
///
/// # Safety
/// As [`frac_compact_pass`].
#[inline(always)]
unsafe fn frac_compact<S: Simd, const WRAP: bool>(
    s: S,
    p: Ptrs,
    k: &Angle32,
    w: Wrap32,
    fc: FracCompact,
    count: usize,
    steps: &mut StepPass<S>,
) -> bool {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        match (k.mode == LagMode::BothFrac, fc.c.reference != 0.0) {
            (true, true) => frac_compact_pass::<S, WRAP, true, true>(s, p, k, w, fc, count, steps),
            (true, false) => {
                frac_compact_pass::<S, WRAP, true, false>(s, p, k, w, fc, count, steps)
            }
            (false, true) => {
                frac_compact_pass::<S, WRAP, false, true>(s, p, k, w, fc, count, steps)
            }
            (false, false) => {
                frac_compact_pass::<S, WRAP, false, false>(s, p, k, w, fc, count, steps)
            }
        }
    }
}

#[inline(always)]
pub(super) fn differences_for<S: Simd, const WRAP: bool>(
    s: S,
    k: &Angle32,
    x: &[f32],
    count: usize,
    b: &mut Buffers,
) -> Option<f32> {
    let (w1, w2) = (k.w1, k.w2);
    let w = k.wrap.unwrap_or(Wrap32 {
        inv: 0.0,
        neg_hi: 0.0,
        neg_lo: 0.0,
    });
    let mut p = Ptrs {
        x: x.as_ptr(),
        steps: std::ptr::null_mut(),
        d1h: std::ptr::null_mut(),
        d1l: std::ptr::null_mut(),
        d2h: std::ptr::null_mut(),
        d2l: std::ptr::null_mut(),
    };
    match k.mode {
        LagMode::Even => {
            // D1 for count + h starts: D2[i] is D1[i + h].
            let n = count + w1;
            // The loads reach x[n − 1 + h] = x[count − 1 + 2h]: inside x.
            assert!(n + w1 <= x.len());
            p.d1h = b.d1h.sized(n + TAIL_PAD).as_mut_ptr();
            // First a compact form, checking |D − R| on the way and giving
            // up at the first vector outside: R = 0 for a small D, else
            // R = the span's first D, with the bound on |D − R| lowered to
            // |R|/2.001 where that is below the compact bound (Sterbenz for
            // `hi − R`, module docs). The choice depends on the span's data
            // alone, so results do not depend on how work is split.
            let limit = COMPACT_LIMIT_RAD / k.scale;
            let first = first_d(x, w1, k.wrap);
            let (reference, compact) = if f64::from(first.abs()) <= 0.5 * limit {
                let c = Compact::new(0.0, limit);
                (0.0, compact_pass::<S, WRAP, false>(s, p, w1, w, c, n))
            } else {
                let c = Compact::new(first, limit.min(f64::from(first.abs()) / OFFSET_MARGIN));
                (first, compact_pass::<S, WRAP, true>(s, p, w1, w, c, n))
            };
            if compact {
                return Some(reference);
            }
            p.d1l = b.d1l.sized(n + TAIL_PAD).as_mut_ptr();
            // SAFETY: as above, and the stores inside d1l[..n] too.
            for_each_vector!(s, n, |l, i| unsafe { even_body::<_, WRAP>(l, p, w1, w, i) });
        }
        LagMode::HalfFrac | LagMode::BothFrac => {
            let nsteps = x.len() - 1;
            p.steps = b.steps.sized(nsteps).as_mut_ptr();
            // The window starts read x up to i + 2h_whole (+ the steps up to
            // i + reach − 1 when 2h is fractional): inside x when i < count.
            // Exactly what the SAFETY comment below uses: the interpolation
            // reads the steps from j − 1 = i + h_whole − 1 (so h_whole ≥ 1)
            // to i + 2h_whole + 1 (HalfFrac: 2h whole, at least h_whole + 2
            // past; BothFrac: reach = 2h_whole + 2).
            assert!(
                count + k.reach <= x.len()
                    && w1 >= 1
                    && match k.mode {
                        LagMode::HalfFrac => w2 >= w1 + 2 && k.reach == w2,
                        _ => w2 >= w1 && k.reach == w2 + 2,
                    },
                "fractional-lag kernel: h = {w1}, 2h = {w2}, reach {} for {} samples of {count} starts",
                k.reach,
                x.len()
            );
            p.d1h = b.d1h.sized(count + TAIL_PAD).as_mut_ptr();
            p.d1l = b.d1l.sized(count + TAIL_PAD).as_mut_ptr();
            p.d2h = b.d2h.sized(count + TAIL_PAD).as_mut_ptr();
            p.d2l = b.d2l.sized(count + TAIL_PAD).as_mut_ptr();
            // First the compact form (module docs), as for even lags: R = 0
            // for a small D, else R = the span's first whole-lag difference
            // (close to every D1 and D2 of the span: how close only decides
            // whether the form holds), with the bound on |D − R| lowered to
            // |R|/2.001. It also stores every step, which proves the
            // samples finite (the compact form tells `span` they are).
            let limit = COMPACT_LIMIT_RAD / k.scale;
            let first = first_d(x, w1, k.wrap);
            let (reference, fc) = if f64::from(first.abs()) <= 0.5 * limit {
                (0.0, FracCompact::new(0.0, limit))
            } else {
                let bound = limit.min(f64::from(first.abs()) / OFFSET_MARGIN);
                (first, FracCompact::new(first, bound))
            };
            let mut steps = StepPass::new(s, nsteps);
            // SAFETY: the contract of `frac_body` for every i < count, as
            // below; x[..nsteps + 1] is x, steps[..nsteps] sized above.
            let compact = unsafe { frac_compact::<S, WRAP>(s, p, k, w, fc, count, &mut steps) };
            if compact && steps.finite(s) {
                return Some(reference);
            }
            // SAFETY: i + LANES ≤ count: x reads end at count − 1 + 2h_whole <
            // x.len(); step reads at count + h_whole ≤ nsteps − 1 (HalfFrac: 2h
            // whole ≥ h_whole + 2) or count + 2h_whole ≤ nsteps − 1 (BothFrac:
            // reach = 2h_whole + 2); stores inside the four arrays, sized to count.
            if k.mode == LagMode::BothFrac {
                for_each_vector!(s, count, |l, i| unsafe {
                    frac_body::<_, WRAP, true>(l, p, k, w, i)
                });
            } else {
                for_each_vector!(s, count, |l, i| unsafe {
                    frac_body::<_, WRAP, false>(l, p, k, w, i)
                });
            }
        }
    }
    None
}
