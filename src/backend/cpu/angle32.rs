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
//!   cubic Lagrange form, written on differences from the base θ[j]). These
//!   terms are added to `lo` in f32: error ≤ 2⁻²⁴ of one sample step.
//! - Sums: f32 lanes over blocks of at most [`BLOCK`] window starts
//!   (≤ 8 additions per lane), reduced pairwise (≤ 4 more) and flushed to
//!   f64. A block sum of same-signed terms (the rate offset under a drift)
//!   is within 12·2⁻²⁴ ≈ 7·10⁻⁷ relative worst case, ~10⁻⁷ typical; the tilt
//!   sums err by ~10⁻⁷ of the tilt itself, far below 0.01 µrad.
//!
//! Condition (as in METHOD §7): `|θ(t+h) − θ(t)| < π` (half the wrap period),
//! so that `wrap(θ(t+h) − θ(t))` equals the reference's per-sample unwrap.

use super::simd::{Scalar, Simd};
use super::tables::PhaseTable;
use crate::plan::{Lag, Plan, Revolution};
use crate::stats::RevStats;

/// Window starts summed in f32 before a flush to f64 (a multiple of every `LANES`).
pub const BLOCK: usize = 64;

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

fn interp_coefficients(lag: &Lag) -> [f32; 3] {
    if !lag.is_fractional() {
        return [0.0; 3];
    }
    let w = lag.cubic_weights();
    [(-w[0]) as f32, (w[2] + w[3]) as f32, w[3] as f32]
}

impl Angle32 {
    /// The kernel parameters for `plan` with samples wrapping at `wrap_period` (stored unit).
    pub fn new(plan: &Plan, wrap_period: Option<f64>, scale: f64) -> Angle32 {
        let (h, f) = (plan.half, plan.full);
        let mode = if !h.is_fractional() && !f.is_fractional() && f.whole == 2 * h.whole {
            LagMode::Even
        } else if f.is_fractional() {
            LagMode::BothFrac
        } else {
            LagMode::HalfFrac
        };
        Angle32 {
            w1: h.whole,
            w2: f.whole,
            mode,
            i1: interp_coefficients(&h),
            i2: interp_coefficients(&f),
            wrap: wrap_period.map(Wrap32::new),
            scale,
            reach: f.reach(),
        }
    }
}

/// The scratch arrays of the f32 kernel (reused across spans; never cleared).
#[derive(Clone, Debug, Default)]
pub struct Buffers {
    d1h: Vec<f32>,
    d1l: Vec<f32>,
    d2h: Vec<f32>,
    d2l: Vec<f32>,
    steps: Vec<f32>,
}

impl Buffers {
    /// Fills every buffer with NaN (the dirty-scratch tests).
    pub fn poison(&mut self) {
        for v in [&mut self.d1h, &mut self.d1l, &mut self.d2h, &mut self.d2l, &mut self.steps] {
            v.fill(f32::NAN);
        }
    }
}

/// `v[..n]`, growing `v` if needed; the old contents are *not* cleared.
pub fn sized<T: Copy + Default>(v: &mut Vec<T>, n: usize) -> &mut [T] {
    if v.len() < n {
        v.resize(n, T::default());
    }
    &mut v[..n]
}

/// Exact `a − b` as `hi + lo`, wrapped into (−P/2, P/2] when `wrap` is given.
#[inline(always)]
fn two_diff<S: Simd>(s: S, a: S::V, b: S::V, wrap: Option<Wrap32>) -> (S::V, S::V) {
    let d = s.sub(a, b);
    let ap = s.add(d, b);
    let bp = s.sub(d, ap);
    let r = s.sub(s.sub(a, ap), s.add(b, bp));
    match wrap {
        None => (d, r),
        Some(w) => {
            let magic = s.splat(ROUND_MAGIC);
            let k = s.sub(s.mul_add(d, s.splat(w.inv), magic), magic);
            // k ∈ {−1, 0, 1}: k·P_hi is exact, and so is the difference
            // (Sterbenz), fused or not.
            (s.mul_add(k, s.splat(w.neg_hi), d), s.mul_add(k, s.splat(w.neg_lo), r))
        }
    }
}

/// `wrap(a − b)` rounded once (the per-sample steps of the interpolation).
#[inline(always)]
fn step<S: Simd>(s: S, a: S::V, b: S::V, wrap: Option<Wrap32>) -> S::V {
    let d = s.sub(a, b);
    match wrap {
        None => d,
        Some(w) => {
            let magic = s.splat(ROUND_MAGIC);
            let k = s.sub(s.mul_add(d, s.splat(w.inv), magic), magic);
            s.mul_add(k, s.splat(w.neg_lo), s.mul_add(k, s.splat(w.neg_hi), d))
        }
    }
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
    for v in &x[i..] {
        tail += v - v;
    }
    let zero = s.splat(0.0);
    (s.reduce4([acc, zero, zero, zero])[0] + f64::from(tail)).is_finite()
}

/// Stage 1: the exact differences for the `count` window starts `0..count`
/// of `x` (x[0] is the first sample of the span's footprint).
#[inline(always)]
fn differences<S: Simd>(s: S, k: &Angle32, x: &[f32], count: usize, b: &mut Buffers) {
    let (w1, w2, wrap) = (k.w1, k.w2, k.wrap);
    match k.mode {
        LagMode::Even => {
            // D1 for count + h starts: D2[i] is D1[i + h].
            let n = count + w1;
            let d1h = sized(&mut b.d1h, n);
            let d1l = sized(&mut b.d1l, n);
            for_each_vector!(s, n, |l, i| {
                let (hi, lo) = two_diff(l, l.load(&x[i + w1..]), l.load(&x[i..]), wrap);
                l.store(&mut d1h[i..], hi);
                l.store(&mut d1l[i..], lo);
            });
        }
        LagMode::HalfFrac | LagMode::BothFrac => {
            let full_frac = k.mode == LagMode::BothFrac;
            let nsteps = x.len() - 1;
            let steps = sized(&mut b.steps, nsteps);
            for_each_vector!(s, nsteps, |l, i| {
                l.store(&mut steps[i..], step(l, l.load(&x[i + 1..]), l.load(&x[i..]), wrap))
            });
            let steps = &*steps;
            let d1h = sized(&mut b.d1h, count);
            let d1l = sized(&mut b.d1l, count);
            let d2h = sized(&mut b.d2h, count);
            let d2l = sized(&mut b.d2l, count);
            let (i1, i2) = (k.i1, k.i2);
            for_each_vector!(s, count, |l, i| {
                let interp = |c: [f32; 3], j: usize| {
                    let v = l.mul(l.splat(c[0]), l.load(&steps[j - 1..]));
                    let v = l.mul_add(l.splat(c[1]), l.load(&steps[j..]), v);
                    l.mul_add(l.splat(c[2]), l.load(&steps[j + 1..]), v)
                };
                let (x0, x1, x2) = (l.load(&x[i..]), l.load(&x[i + w1..]), l.load(&x[i + w2..]));
                let (ah, al) = two_diff(l, x1, x0, wrap);
                let (bh, bl) = two_diff(l, x2, x1, wrap);
                let u1 = interp(i1, i + w1);
                let bl = if full_frac { l.add(bl, interp(i2, i + w2)) } else { bl };
                l.store(&mut d1h[i..], ah);
                l.store(&mut d1l[i..], l.add(al, u1));
                l.store(&mut d2h[i..], bh);
                l.store(&mut d2l[i..], l.sub(bl, u1));
            });
        }
    }
}

/// The four difference arrays of a span, viewed from one revolution's first window start.
#[derive(Clone, Copy)]
struct View<'a> {
    d1h: &'a [f32],
    d1l: &'a [f32],
    d2h: &'a [f32],
    d2l: &'a [f32],
}

impl<'a> View<'a> {
    fn new(k: &Angle32, b: &'a Buffers) -> View<'a> {
        match k.mode {
            LagMode::Even => View {
                d1h: &b.d1h,
                d1l: &b.d1l,
                d2h: &b.d1h[k.w1..],
                d2l: &b.d1l[k.w1..],
            },
            _ => View {
                d1h: &b.d1h,
                d1l: &b.d1l,
                d2h: &b.d2h,
                d2l: &b.d2l,
            },
        }
    }

    fn at(&self, o: usize) -> View<'a> {
        View {
            d1h: &self.d1h[o..],
            d1l: &self.d1l[o..],
            d2h: &self.d2h[o..],
            d2l: &self.d2l[o..],
        }
    }

    /// `4y` at window start `i`, in f64 from the exact parts (for the picks).
    fn y4(&self, i: usize) -> f64 {
        let f = f64::from;
        (f(self.d2h[i]) - f(self.d1h[i])) + (f(self.d2l[i]) - f(self.d1l[i]))
    }
}

/// One vector of the reduction: `acc += [y₄·c, y₄·s, y₄², D1 + D2]`.
#[inline(always)]
fn accumulate<S: Simd>(s: S, acc: &mut [S::V; 4], v: &View<'_>, c: &[f32], sn: &[f32], j: usize) {
    let (h1, h2) = (s.load(&v.d1h[j..]), s.load(&v.d2h[j..]));
    let (l1, l2) = (s.load(&v.d1l[j..]), s.load(&v.d2l[j..]));
    let y = s.add(s.sub(h2, h1), s.sub(l2, l1));
    acc[0] = s.mul_add(y, s.load(&c[j..]), acc[0]);
    acc[1] = s.mul_add(y, s.load(&sn[j..]), acc[1]);
    acc[2] = s.mul_add(y, y, acc[2]);
    // The low parts matter here: without them a tilt-dominated D would
    // leave 2⁻²⁴·|D| per term in a sum that should nearly cancel.
    acc[3] = s.add(acc[3], s.add(s.add(h1, h2), s.add(l1, l2)));
}

/// Stage 2: the sums of `len` window starts from `v`, weighted by the tables from j = 0.
#[inline(always)]
fn revolution_sums<S: Simd>(s: S, v: &View<'_>, c: &[f32], sn: &[f32], len: usize) -> [f64; 4] {
    let mut out = [0.0f64; 4];
    let mut j = 0;
    let body_end = len - len % S::LANES;
    while j < body_end {
        let block_end = (j + BLOCK).min(body_end);
        let mut acc = [s.splat(0.0); 4];
        while j < block_end {
            accumulate(s, &mut acc, v, c, sn, j);
            j += S::LANES;
        }
        for (o, r) in out.iter_mut().zip(s.reduce4(acc)) {
            *o += r;
        }
    }
    let mut acc = [0.0f32; 4];
    while j < len {
        accumulate(Scalar, &mut acc, v, c, sn, j);
        j += 1;
    }
    for (o, r) in out.iter_mut().zip(acc) {
        *o += f64::from(r);
    }
    out
}

/// The statistics of `revs`, whose footprints all lie in `x`
/// (`x[0]` is channel sample `base`). Appends one [`RevStats`] per revolution.
#[inline(always)]
pub fn span<S: Simd>(
    s: S,
    k: &Angle32,
    table: &PhaseTable,
    x: &[f32],
    base: usize,
    revs: &[Revolution],
    b: &mut Buffers,
    out: &mut Vec<RevStats>,
) {
    let count = x.len() - k.reach;
    differences(s, k, x, count, b);
    let finite = all_finite(s, x);
    let view = View::new(k, b);
    for rev in revs {
        let o = rev.start - base;
        let sums = revolution_sums(s, &view.at(o), &table.cos32, &table.sin32, rev.end - rev.start);
        let mut st = table.finish(rev, sums, k.scale);
        let q = 0.25 * k.scale;
        for (pick, p) in st.picks.iter_mut().zip(&rev.picks) {
            if let Some(p) = p {
                let a = q * view.y4(p.sample - base);
                *pick = if p.frac == 0.0 {
                    a
                } else {
                    a + p.frac * (q * view.y4(p.sample + 1 - base) - a)
                };
            }
        }
        if !finite {
            let (lo, hi) = rev.footprint;
            st.invalid = x[lo - base..=hi - base].iter().filter(|v| !v.is_finite()).count() as u64;
        }
        out.push(st);
    }
}
