//! The f32 kernel: f32 angle input (wrapped or not), whole or fractional lags.
//!
//! # Arithmetic
//! No angle is ever unwrapped. For each window start `i` (all in the stored
//! unit; radians come from `scale` on the host):
//!
//! - `D1 = θ(i+h) − θ(i)` and `D2 = θ(i+2h) − θ(i+h)` are first differences
//!   of samples, each kept as an unevaluated f32 pair `hi + lo` that is
//!   *exact*: `hi = fl(a − b)` and `lo` is its rounding error (Knuth's
//!   TwoSum, 6 flops). The wrap correction uses a split period
//!   `P = P_hi + P_lo`: `hi − k·P_hi` is exact by Sterbenz (`hi` lies within a
//!   factor 2 of `P_hi` whenever `k = ±1`), and `lo − k·P_lo` rounds only at
//!   the spacing of `lo` (≤ 2⁻²⁴·|D|·2⁻²⁴). So `D1`, `D2` carry ~10⁻¹⁵
//!   relative error where a naive f32 difference would carry 6·10⁻⁸ of |D|
//!   (3·10⁻⁸ rad for a drift of 1 rad per half period).
//! - `y₄ = 4y = (D2_hi − D1_hi) + (D2_lo − D1_lo)`. With any rate offset,
//!   `D1_hi` and `D2_hi` lie within a factor 2 of each other, so the first
//!   difference is exact by Sterbenz; otherwise both are small and it rounds
//!   at 2⁻²⁴·|y₄|. Net: `|δy| ≤ 2·2⁻²⁴·|y| + 2⁻⁴⁸·|D|`, i.e. relative 1.2·10⁻⁷
//!   of the signal itself.
//! - Fractional lags: `θ(j+u) − θ(j) = −w₀·d[j−1] + (w₂+w₃)·d[j] + w₃·d[j+1]`
//!   with the per-sample steps `d[k] = wrap(θ[k+1] − θ[k])` (the reference's
//!   cubic Lagrange form, written on differences from the base `θ[j]`); each
//!   step is the exact wrapped pair rounded once, and the terms are added to
//!   `lo` in f32: error ≲ 2·2⁻²⁴ of one sample step (10⁻⁹ rad at 0.1 rad
//!   per sample).
//! - Sums: f32 lanes over blocks of at most [`BLOCK`] window starts
//!   (≤ 8 additions per lane), reduced pairwise (≤ 4 more) and flushed to
//!   f64. A block sum of same-signed terms (the rate offset under a drift)
//!   is within 12·2⁻²⁴ ≈ 7·10⁻⁷ relative worst case, ~10⁻⁷ typical; the tilt
//!   sums err by ~10⁻⁷ of the tilt itself, far below 0.01 µrad.
//!
//! - The compact form: for a span of whole even `n` whose every |D| is at
//!   most [`COMPACT_LIMIT_RAD`] (1.7·10⁻² rad: any realistic bias at 2
//!   rotations/s), one rounded f32 per difference is enough — its error
//!   2⁻²⁴·|D| moves the tilt by ≤ 10⁻⁹ rad — and the low parts are dropped:
//!   half the arithmetic and memory traffic. Where no lane of a vector
//!   wraps this is the plain `fl(a − b)`; a vector with a wrap uses the
//!   split half period, `(a − k·H_hi) − (b + k·H_hi) − k·2H_lo`, exact by
//!   Sterbenz because a small D across ±π puts both samples near ±π. The
//!   bound is checked on every computed D; a span that exceeds it is
//!   redone exactly.
//! - The offset compact form: a gyro with a large rate offset has a large
//!   but nearly constant D (at 0.05 rotations/s a bias of 400°/h is 0.02 rad
//!   per half period). The span then stores `e = D − R` for one f32
//!   reference `R` (a D of the span), with the bound `L = min(limit,
//!   |R|/2.001)` on |e|. Where a vector's samples are all at least
//!   `2.001·(|R| + L)` from 0, `fl(a − b)` is exact (Sterbenz: |a − b| ≤
//!   |R| + L puts a/b in [1/2, 2]) and so is `e = fl(a − b) − R` (D lies in
//!   `R ± L ⊂ [R/2, 2R]`); elsewhere (a sample near 0, a wrap) `e` is the
//!   exact pair of D less R, rounded once (`hi − R` is exact by Sterbenz
//!   for the same reason). Either way `e` carries at most one rounding,
//!   `≤ 2⁻²⁴·|e|`, and the compact bound applies to `|e|` instead of `|D|`.
//!   R cancels exactly from `y₄ = e(i+h) − e(i)`, and the rate sum gets
//!   `2R` per window start back in f64. One array and one rounding instead
//!   of two, as for a small D.
//!
//! Condition (as in METHOD §7): `|θ(t+h) − θ(t)| < π` (half the wrap period),
//! so that `wrap(θ(t+h) − θ(t))` equals the reference's per-sample unwrap.

use super::Sink;
use super::simd::{Scalar, Simd};
use crate::phase::{self, PhaseTable, Rotation};
use crate::plan::{Lag, Plan, Revolution};

/// Window starts summed in f32 before a flush to f64 (a multiple of every `LANES`).
pub const BLOCK: usize = 64;

/// The compact form (one rounded f32 per difference, no low parts) is used
/// for a span of whole even `n` when every |D| ≤ this bound (rad). Its error,
/// ≤ 2⁻²⁴·|D| per difference, then moves the least-squares tilt by at most
/// 2⁻²⁴·max|D| ≤ 10⁻⁹ rad (a tenth of the target) and the rate sums by
/// 6·10⁻⁸ relative. It covers rate offsets up to ~0.07 rad/s at 2 rotations/s
/// (any gyro's bias); faster drifts, wrap-heavy data and fractional lags use
/// the exact pairs.
pub const COMPACT_LIMIT_RAD: f64 = 1e-9 * 16_777_216.0;

/// The offset form bounds |D − R| by |R|/2 (Sterbenz for `hi − R`) and its
/// fast path wants samples 2·(|R| + bound) from 0: this factor instead of 2,
/// so that the roundings of the tested values cannot tip either.
const OFFSET_MARGIN: f64 = 2.001;

/// Readable (never written, possibly stale) entries after the difference
/// arrays, so that a revolution's last partial vector loads a whole vector;
/// its extra lanes are cleared with a bit mask (stale NaN included).
const TAIL_PAD: usize = 16;

/// Lane masks: `MASK[16 − r..]` starts with r all-ones lanes, then zeros.
static MASK: [u32; 32] = {
    let mut m = [0u32; 32];
    let mut i = 0;
    while i < 16 {
        m[i] = u32::MAX;
        i += 1;
    }
    m
};

/// `1.5·2²³`: adding and subtracting it rounds an f32 of magnitude < 2²² to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// How the lags are arranged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LagMode {
    /// Whole even `n`: `2h = 2·h`, so `D2[i] = D1[i + h]` (one difference array).
    Even,
    /// `h` fractional, `2h` whole (odd whole `n`).
    HalfFrac,
    /// Both fractional.
    BothFrac,
}

impl LagMode {
    /// The arrangement of `plan`'s lags.
    pub fn of(plan: &Plan) -> LagMode {
        let (h, f) = (plan.half(), plan.full());
        if !h.is_fractional() && !f.is_fractional() && f.whole() == 2 * h.whole() {
            LagMode::Even
        } else if f.is_fractional() {
            LagMode::BothFrac
        } else {
            LagMode::HalfFrac
        }
    }
}

/// The split wrap period in the stored unit.
#[derive(Clone, Copy, Debug)]
pub struct Wrap32 {
    inv: f32,
    neg_hi: f32,
    neg_lo: f32,
}

impl Wrap32 {
    /// Splits the period `period` (stored unit) into f32 `hi + lo`.
    pub fn new(period: f64) -> Wrap32 {
        let hi = period as f32;
        let lo = (period - f64::from(hi)) as f32;
        Wrap32 {
            inv: (1.0 / period) as f32,
            neg_hi: -hi,
            neg_lo: -lo,
        }
    }
}

/// Everything the f32 kernel needs to know about one channel and plan.
#[derive(Clone, Copy, Debug)]
pub struct Angle32 {
    /// Whole part of `h`.
    pub w1: usize,
    /// Whole part of `2h`.
    pub w2: usize,
    /// Lag arrangement.
    pub mode: LagMode,
    i1: [f32; 3],
    i2: [f32; 3],
    /// The wrap period, when the angle wraps.
    pub wrap: Option<Wrap32>,
    /// Stored unit → radians.
    pub scale: f64,
    /// The stencil's reach past a window start ([`Lag::reach`] of `2h`).
    pub reach: usize,
}

/// The cubic interpolation written on differences from the base sample:
/// `θ(j + u) − θ(j) = c0·(θ[j] − θ[j−1]) + c1·(θ[j+1] − θ[j]) + c2·(θ[j+2] − θ[j+1])`
/// (all zero for a whole lag).
pub(crate) fn interp_coefficients(lag: &Lag) -> [f64; 3] {
    if !lag.is_fractional() {
        return [0.0; 3];
    }
    let w = lag.cubic_weights();
    [-w[0], w[2] + w[3], w[3]]
}

fn interp_coefficients_f32(lag: &Lag) -> [f32; 3] {
    interp_coefficients(lag).map(|c| c as f32)
}

impl Angle32 {
    /// The kernel parameters for `plan` with samples wrapping at `wrap_period` (stored unit).
    pub fn new(plan: &Plan, wrap_period: Option<f64>, scale: f64) -> Angle32 {
        let (h, f) = (plan.half(), plan.full());
        let mode = LagMode::of(plan);
        Angle32 {
            w1: h.whole(),
            w2: f.whole(),
            mode,
            i1: interp_coefficients_f32(&h),
            i2: interp_coefficients_f32(&f),
            wrap: wrap_period.map(Wrap32::new),
            scale,
            reach: f.reach(),
        }
    }
}

/// The scratch arrays of the f32 kernel (reused across spans; never cleared).
#[derive(Clone, Debug, Default)]
pub struct Buffers {
    d1h: Grow<f32>,
    d1l: Grow<f32>,
    d2h: Grow<f32>,
    d2l: Grow<f32>,
    steps: Grow<f32>,
}

impl Buffers {
    /// Fills every buffer with NaN (the dirty-scratch tests).
    pub fn poison(&mut self) {
        for v in [
            &mut self.d1h,
            &mut self.d1l,
            &mut self.d2h,
            &mut self.d2l,
            &mut self.steps,
        ] {
            v.poison(f32::NAN);
        }
    }
}

/// A reusable scratch vector of the kernels: it grows on demand and is
/// never cleared between spans. [`Grow::poison`] fills its whole capacity,
/// and every later growth, with a marker (NaN), so that a kernel reading an
/// entry it did not write in this span — stale or freshly grown — fails
/// loudly (the dirty-scratch tests).
#[derive(Clone, Debug, Default)]
pub struct Grow<T> {
    v: Vec<T>,
    fill: Option<T>,
}

impl<T: Copy + Default> Grow<T> {
    /// The first `n` entries, growing the vector if needed.
    #[inline]
    pub fn sized(&mut self, n: usize) -> &mut [T] {
        if self.v.len() < n {
            self.v.resize(n, self.fill.unwrap_or_default());
        }
        &mut self.v[..n]
    }

    /// Fills the whole capacity with `marker`, and grows with it from now on.
    pub fn poison(&mut self, marker: T) {
        let cap = self.v.capacity();
        self.v.clear();
        self.v.resize(cap, marker);
        self.fill = Some(marker);
    }
}

impl<T> std::ops::Deref for Grow<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.v
    }
}

/// Exact `a − b` as `hi + lo`, wrapped into [−P/2, P/2] when `WRAP`.
/// (The constants are splatted here; being loop-invariant scalars in
/// registers, the broadcasts are hoisted out of the loops.)
#[inline(always)]
fn two_diff<S: Simd, const WRAP: bool>(s: S, a: S::V, b: S::V, w: Wrap32) -> (S::V, S::V) {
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
fn step<S: Simd, const WRAP: bool>(s: S, a: S::V, b: S::V, w: Wrap32) -> S::V {
    let (hi, lo) = two_diff::<S, WRAP>(s, a, b, w);
    s.add(hi, lo)
}

/// Samples ahead of the compact pass's leading load that it prefetches.
const PREFETCH_AHEAD: usize = 512;

/// Asks for the cache line at `p` (a hint: `p` need not be valid).
#[inline(always)]
fn prefetch(p: *const f32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes nothing the program can
    // observe; SSE is part of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Lanes of the token `_s`.
#[inline(always)]
pub fn lanes<S: Simd>(_s: S) -> usize {
    S::LANES
}

/// Runs `body` with `lanes` bound to a vector token and `i` to every vector
/// start in `0..count`; the last vector overlaps the previous one instead of
/// running past `count` (the bodies are idempotent), and counts below one
/// vector run on [`Scalar`]. A macro, so that one body is instantiated for
/// both tokens.
macro_rules! for_each_vector {
    ($s:expr, $count:expr, |$l:ident, $i:ident| $body:expr) => {{
        let count: usize = $count;
        let simd = $s;
        let width = lanes(simd);
        if count < width {
            for $i in 0..count {
                let $l = Scalar;
                $body;
            }
        } else {
            let mut start = 0;
            while start + width <= count {
                let ($l, $i) = (simd, start);
                $body;
                start += width;
            }
            if start < count {
                let ($l, $i) = (simd, count - width);
                $body;
            }
        }
    }};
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
fn differences<S: Simd>(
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
struct Ptrs {
    x: *const f32,
    steps: *mut f32,
    d1h: *mut f32,
    d1l: *mut f32,
    d2h: *mut f32,
    d2l: *mut f32,
}

/// Even lags, one vector at window start `i`: D1 = exact wrap(x[i+h] − x[i]).
///
/// # Safety
/// `x[i .. i + h + LANES]` readable and `d1h/d1l[i .. i + LANES]` writable (see the caller).
#[inline(always)]
unsafe fn even_body<S: Simd, const WRAP: bool>(s: S, p: Ptrs, w1: usize, w: Wrap32, i: usize) {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let (hi, lo) =
            two_diff::<S, WRAP>(s, s.load_ptr(p.x.add(i + w1)), s.load_ptr(p.x.add(i)), w);
        s.store_ptr(p.d1h.add(i), hi);
        s.store_ptr(p.d1l.add(i), lo);
    }
}

/// The constants of one compact pass (stored unit).
#[derive(Clone, Copy)]
struct Compact {
    /// The reference R (0: the plain form).
    reference: f32,
    /// The compact bound on |D − R| ([`COMPACT_LIMIT_RAD`], rounded down).
    limit: f32,
    /// The offset form's fast path needs `|x[i]| ≥ floor` (see [`compact_body`]).
    floor: f32,
}

impl Compact {
    /// The constants for `reference` and a bound of `limit` (stored unit).
    fn new(reference: f32, limit: f64) -> Compact {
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
unsafe fn compact_body<S: Simd, const WRAP: bool, const OFFSET: bool>(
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
fn first_d(x: &[f32], w1: usize, wrap: Option<Wrap32>) -> f32 {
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
fn compact_pass<S: Simd, const WRAP: bool, const OFFSET: bool>(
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

/// One vector of per-sample steps at `i`.
///
/// # Safety
/// `x[i .. i + 1 + LANES]` readable, `steps[i .. i + LANES]` writable.
#[inline(always)]
unsafe fn step_body<S: Simd, const WRAP: bool>(s: S, p: Ptrs, w: Wrap32, i: usize) {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let v = step::<S, WRAP>(s, s.load_ptr(p.x.add(i + 1)), s.load_ptr(p.x.add(i)), w);
        s.store_ptr(p.steps.add(i), v);
    }
}

/// Fractional lags, one vector at window start `i`.
///
/// # Safety
/// `x[i .. i + 2h_whole + LANES]` and `steps[i + h_whole − 1 .. i + reach − 1 + LANES]`
/// readable, the four D arrays writable at `i .. i + LANES`.
#[inline(always)]
unsafe fn frac_body<S: Simd, const WRAP: bool, const FULL_FRAC: bool>(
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

#[inline(always)]
fn differences_for<S: Simd, const WRAP: bool>(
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
            // SAFETY: i + LANES ≤ nsteps: loads end at x[nsteps] (the last
            // sample), stores inside steps[..nsteps] (sized above).
            for_each_vector!(s, nsteps, |l, i| unsafe {
                step_body::<_, WRAP>(l, p, w, i)
            });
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

/// The four difference arrays of a span, viewed from one revolution's first window start.
#[derive(Clone, Copy)]
struct View<'a> {
    compact: bool,
    d1h: &'a [f32],
    d1l: &'a [f32],
    d2h: &'a [f32],
    d2l: &'a [f32],
}

impl<'a> View<'a> {
    fn new(k: &Angle32, b: &'a Buffers, compact: bool) -> View<'a> {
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

    fn at(&self, o: usize) -> View<'a> {
        View {
            compact: self.compact,
            d1h: &self.d1h[o..],
            d1l: &self.d1l[o..],
            d2h: &self.d2h[o..],
            d2l: &self.d2l[o..],
        }
    }

    /// `4y` at window start `i`, in f64 from the exact parts (for the picks).
    fn y4(&self, i: usize) -> f64 {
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
unsafe fn accumulate<S: Simd, const MASKED: bool, const COMPACT: bool>(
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
        let mut e = s.sub(y, s.mul_add(predictor.0, cj, s.mul(predictor.1, sj)));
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
/// ([`TAIL_PAD`]; the tables are zero-padded).
#[inline(always)]
fn revolution_sums<S: Simd>(
    s: S,
    v: &View<'_>,
    c: &[f32],
    sn: &[f32],
    predictor: [f32; 2],
    len: usize,
) -> [f64; 4] {
    if v.compact {
        revolution_sums_for::<S, true>(s, v, c, sn, predictor, len)
    } else {
        revolution_sums_for::<S, false>(s, v, c, sn, predictor, len)
    }
}

#[inline(always)]
fn revolution_sums_for<S: Simd, const COMPACT: bool>(
    s: S,
    v: &View<'_>,
    c: &[f32],
    sn: &[f32],
    predictor: [f32; 2],
    len: usize,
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
        let block_end = (j + BLOCK).min(padded);
        // Two accumulator sets: twice the independent FMA chains.
        let mut a = [s.splat(0.0); 4];
        let mut b = [s.splat(0.0); 4];
        while j + 2 * S::LANES <= block_end && j + 2 * S::LANES <= len {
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

#[allow(clippy::too_many_arguments)]
/// The statistics of `revs`, whose footprints all lie in `x`
/// (`x[0]` is channel sample `base`). Appends one [`RevStats`](crate::stats::RevStats) per revolution.
#[inline(always)]
pub fn span<S: Simd>(
    s: S,
    k: &Angle32,
    table: &PhaseTable,
    x: &[f32],
    base: usize,
    revs: &[Revolution],
    b: &mut Buffers,
    out: &mut Sink<'_>,
) {
    let count = x.len() - k.reach;
    let reference = differences(s, k, x, count, b);
    let compact = reference.is_some();
    // The compact form's reference R, returned to the rate sum: 2R per start.
    let twice_offset = 2.0 * f64::from(reference.unwrap_or(0.0));
    // The compact pass proved the samples finite.
    let finite = compact || all_finite(s, x);
    let view = View::new(k, b, compact);
    let mut rotation = Rotation::default();
    let q = 0.25 * k.scale;
    // The quarter-phase picks (rad), NaN where the instant is not in the data.
    let picks_of = |rev: &Revolution| {
        rev.picks.map(|p| match p {
            Some(p) => {
                let a = q * view.y4(p.sample - base);
                phase::interpolate_pick(&p, a, || q * view.y4(p.sample + 1 - base))
            }
            None => f64::NAN,
        })
    };
    for (r, rev) in revs.iter().enumerate() {
        let picks = picks_of(rev);
        // The predictor the sums are taken about ([`super::finish`]): y ≈
        // C cos φ + S sin φ with C, S from the picks (C = y(0) = −y(π),
        // S = y(π/2) = −y(3π/2)); a component whose picks fall outside a
        // partial revolution is borrowed from a neighbour in the span. Its
        // accuracy only decides how small the f32 sums' error is.
        let mut cs = predictor(&picks);
        if cs.iter().any(|x| !x.is_finite()) {
            for other in [r + 1, r.wrapping_sub(1)] {
                if let Some(o) = revs.get(other) {
                    let borrowed = predictor(&picks_of(o));
                    for (x, y) in cs.iter_mut().zip(borrowed) {
                        if !x.is_finite() {
                            *x = y;
                        }
                    }
                }
            }
        }
        let [c_p, s_p] = cs.map(|x| if x.is_finite() { x / q } else { 0.0 });
        // Into the table's frame: φ = a_j + δ.
        let (sd, cd) = rotation.of(table, rev);
        let ab = [(c_p * cd + s_p * sd) as f32, (s_p * cd - c_p * sd) as f32];
        let ab = if ab.iter().all(|x| x.is_finite()) {
            ab
        } else {
            [0.0; 2]
        };
        let o = rev.start - base;
        let mut sums = revolution_sums(
            s,
            &view.at(o),
            table.cos32(),
            table.sin32(),
            ab,
            rev.end - rev.start,
        );
        sums[3] += twice_offset * (rev.end - rev.start) as f64;
        let mut st = super::finish(table, rev, sums, k.scale, &mut rotation, ab);
        st.picks = picks;
        if !finite {
            let (lo, hi) = rev.footprint;
            st.invalid = x[lo - base..=hi - base]
                .iter()
                .filter(|v| !v.is_finite())
                .count() as u64;
        }
        out.push(rev, st);
    }
}

/// `[C, S]` from the quarter-phase picks `[y(0), y(π/2), y(π), y(3π/2)]`:
/// the mean of those available (`C = y(0) = −y(π)`), NaN where neither is
/// (a non-finite pick counts as unavailable).
fn predictor(picks: &[f64; 4]) -> [f64; 2] {
    let mean = |a: f64, b: f64| match (!a.is_finite(), !b.is_finite()) {
        (false, false) => 0.5 * (a - b),
        (false, true) => a,
        (true, false) => -b,
        (true, true) => f64::NAN,
    };
    [mean(picks[0], picks[2]), mean(picks[1], picks[3])]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{GyroEntry, Quantity};

    fn kernel(rotation_hz: f64) -> (Angle32, Plan) {
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz,
            phase0_deg: 0.0,
        };
        let plan = Plan::new(&g, 100.0, 1000, Quantity::Angle).unwrap();
        (Angle32::new(&plan, None, 1.0), plan)
    }

    #[test]
    fn fractional_lags_from_a_plan_pass_the_kernel_asserts() {
        // n = 51 (h fractional, 2h whole) and n = 50.6 (both fractional).
        for rate in [100.0 / 51.0, 100.0 / 50.6] {
            let (k, _) = kernel(rate);
            let x = vec![0.5f32; 400];
            let count = x.len() - k.reach;
            assert_eq!(
                differences(Scalar, &k, &x, count, &mut Buffers::default()),
                None
            );
        }
    }

    /// The former hole: the half-fractional path read the steps up to
    /// i + 2h_whole + 1 assuming 2h_whole ≥ h_whole + 2, but asserted only
    /// 2h_whole > h_whole. Kernel parameters that break the assumption (no
    /// plan can make them: its fields are private) must panic, not read
    /// out of bounds.
    #[test]
    #[should_panic(expected = "fractional-lag kernel")]
    fn a_half_fractional_kernel_with_2h_too_close_to_h_panics() {
        let (mut k, _) = kernel(100.0 / 51.0);
        assert_eq!(k.mode, LagMode::HalfFrac);
        k.w2 = k.w1 + 1;
        k.reach = k.w2;
        let x = vec![0.5f32; 400];
        let count = x.len() - k.reach;
        differences(Scalar, &k, &x, count, &mut Buffers::default());
    }

    /// The other: the interpolation reads the step at j − 1 = i + h_whole − 1.
    #[test]
    #[should_panic(expected = "fractional-lag kernel")]
    fn a_fractional_kernel_with_a_zero_whole_half_lag_panics() {
        let (mut k, _) = kernel(100.0 / 50.6);
        assert_eq!(k.mode, LagMode::BothFrac);
        k.w1 = 0;
        let x = vec![0.5f32; 400];
        let count = x.len() - k.reach;
        differences(Scalar, &k, &x, count, &mut Buffers::default());
    }
}
