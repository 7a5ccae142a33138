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
//!   per sample). Where no lane's plain `fl(θ[k+1] − θ[k])` exceeds a
//!   quarter period that difference is the step: with `k = 0` the exact
//!   pair is it plus its TwoSum error, which rounds back to it.
//! - Sums: f32 lanes over blocks of [`BLOCK_TERMS`]·`LANES` window starts
//!   (≤ 8 additions per lane), reduced pairwise (≤ 4 more) and flushed to
//!   f64. A block sum of same-signed terms (the rate offset under a drift)
//!   is within 12·2⁻²⁴ ≈ 7·10⁻⁷ relative worst case, ~10⁻⁷ typical; the tilt
//!   sums err by ~10⁻⁷ of the tilt itself, far below 0.01 µrad.
//! - Short revolutions (whole `n` ≤ [`vertical::MAX_N`]) go in groups of
//!   `LANES` consecutive revolutions, one per lane ([`vertical`]): the same
//!   f32 terms summed vertically, two sets of ≤ 8 per lane added once and
//!   flushed to f64 every 16 window starts (≤ 9 roundings of a lane's f32
//!   partial sum, against 12 above), the picks and predictor by the same
//!   f64 arithmetic lane by lane. The revolutions around a group (partial,
//!   remainders) and any span with a non-finite sample stay horizontal.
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
//! - The fractional compact form: the same test and the same choice of R
//!   (the span's first whole-lag difference) for `HalfFrac`/`BothFrac`,
//!   storing `e₁ = D1 − R` and `e₂ = D2 − R` (two arrays instead of four).
//!   Each is `e = fl(t + l)` from the exact form's own parts: `t = hi − R`,
//!   `l` the low part the exact form stores (`lo + u₁`, resp. `(lo + u₂) −
//!   u₁`). `t` is exact: trivially for R = 0; else the pass tests
//!   `|fl(hi − R)| ≤ S = fl↓(|R|/2.001)`, which bounds the exact
//!   `|hi − R| ≤ S/(1 − 2⁻²⁴) < |R|/2`, so `hi ∈ [R/2, 2R]` (Sterbenz). So
//!   `e` is the exact form's `D − R` rounded once more, `≤ 2⁻²⁴·|e| ≤
//!   2⁻²⁴·L`: the tilt moves by ≤ 10⁻⁹ rad as for whole lags, and the
//!   interpolation's own error is the exact form's (above). A span any of
//!   whose `|e|` exceeds L (or whose steps are not all finite: every
//!   sample is in a step, so finite steps prove finite samples) is redone
//!   with the exact pairs.
//!
//! Condition (as in METHOD §7): `|θ(t+h) − θ(t)| < π` (half the wrap period),
//! so that `wrap(θ(t+h) − θ(t))` equals the reference's per-sample unwrap.

use super::Sink;
use super::simd::{Scalar, Simd};
use crate::phase::{self, PhaseTable, Rotation};
use crate::plan::{Lag, Plan, Revolution};

/// Window starts per lane summed in f32 before a flush to f64: a block is
/// `BLOCK_TERMS · LANES` window starts (64 on 8 lanes, 128 on 16), so that
/// the rounding bound per lane (module docs) is the same on every path.
pub const BLOCK_TERMS: usize = 8;

/// The compact form (one rounded f32 per difference, no low parts) is used
/// for a span when every |D| (or |D − R|) ≤ this bound (rad). Its error,
/// ≤ 2⁻²⁴·|D| per difference, then moves the least-squares tilt by at most
/// 2⁻²⁴·max|D| ≤ 10⁻⁹ rad (a tenth of the target) and the rate sums by
/// 6·10⁻⁸ relative. It covers rate offsets up to ~0.07 rad/s at 2 rotations/s
/// (any gyro's bias); faster drifts and wrap-heavy data use the exact pairs.
pub const COMPACT_LIMIT_RAD: f64 = 1e-9 * 16_777_216.0;

/// The offset form bounds |D − R| by |R|/2 (Sterbenz for `hi − R`) and its
/// fast path wants samples 2·(|R| + bound) from 0: this factor instead of 2,
/// so that the roundings of the tested values cannot tip either.
const OFFSET_MARGIN: f64 = 2.001;

/// Readable (never written, possibly stale) entries after the difference
/// arrays, so that a revolution's last partial vector loads a whole vector;
/// its extra lanes are cleared with a bit mask (stale NaN included).
const TAIL_PAD: usize = 16;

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
    picks: PickScratch,
    columns: vertical::Columns,
}

/// Each revolution's quarter-phase picks and its own predictor, of a span,
/// and which revolutions the vertical path takes.
#[derive(Clone, Debug, Default)]
struct PickScratch {
    picks: Vec<[f64; 4]>,
    predictors: Vec<[f64; 2]>,
    /// Whether revolution `r` is in a vertical group (its picks and
    /// predictor are then made there, not in `picks`/`predictors`).
    grouped: Vec<bool>,
}

/// A span's per-revolution scratch, borrowed for [`span`].
struct PickSlots<'a> {
    picks: &'a mut [[f64; 4]],
    own: &'a mut [[f64; 2]],
    grouped: &'a mut [bool],
}

impl PickScratch {
    /// Room for `n` revolutions (every entry is written before it is read).
    fn sized(&mut self, n: usize) -> PickSlots<'_> {
        self.picks.resize(n, [f64::NAN; 4]);
        self.predictors.resize(n, [f64::NAN; 2]);
        self.grouped.resize(n, false);
        PickSlots {
            picks: &mut self.picks[..n],
            own: &mut self.predictors[..n],
            grouped: &mut self.grouped[..n],
        }
    }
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
        self.picks.picks.fill([f64::NAN; 4]);
        self.picks.predictors.fill([f64::NAN; 2]);
        self.columns.poison();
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

mod compact;
mod exact;
mod reduce;
pub mod vertical;

pub(crate) use exact::prefetch;
use exact::{all_finite, differences};
use reduce::{View, revolution_sums};

#[allow(clippy::too_many_arguments)]
/// The statistics of `revs`, whose footprints all lie in `x`
/// (`x[0]` is channel sample `base`). Appends one [`RevStats`](crate::stats::RevStats) per revolution.
/// `ahead` (possibly empty) is what the next span will read past `x`: the
/// sums of long revolutions ask for it from memory as they go (a hint; it
/// changes no result).
#[inline(always)]
pub fn span<S: Simd>(
    s: S,
    k: &Angle32,
    table: &PhaseTable,
    x: &[f32],
    ahead: &[f32],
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
    // The scratch of the picks and of the vertical groups, taken out of
    // `b` while the view borrows the rest.
    let mut pick_scratch = std::mem::take(&mut b.picks);
    let mut columns = std::mem::take(&mut b.columns);
    let view = View::new(k, b, compact);
    let mut rotation = Rotation::default();
    let q = 0.25 * k.scale;
    let mut weights = phase::PickWeights::default();
    let PickSlots {
        picks,
        own,
        grouped,
    } = pick_scratch.sized(revs.len());
    // Pass 0, which revolutions go in vertical groups ([`vertical`]): runs
    // of LANES uniform short revolutions of a span whose samples are finite.
    let l = lanes(s);
    vertical::mark_groups(revs, finite && l >= 8, l, grouped);
    // Pass 1, the quarter-phase picks (rad; NaN where the instant is not
    // in the data) and the predictor from them, of every other revolution:
    // no revolution's picks wait for another's sums, so out-of-order
    // execution overlaps them (at 2 rotations/s the per-revolution work,
    // not the samples, is the cost).
    for (r, rev) in revs.iter().enumerate() {
        if !grouped[r] {
            (picks[r], own[r]) = picks_at(&view, rev, q, base, &mut weights);
        }
    }
    // Pass 2, each revolution's sums about its predictor, in order.
    let mut r = 0;
    while r < revs.len() {
        if grouped[r] {
            let g = &revs[r..r + l];
            vertical::group(
                s,
                k,
                table,
                &view,
                &mut columns,
                base,
                g,
                &mut weights,
                &mut rotation,
                twice_offset,
                ahead.get(g[0].start - base..).unwrap_or(&[]),
                out,
            );
            r += l;
            continue;
        }
        let rev = &revs[r];
        // The predictor the sums are taken about ([`super::finish`]): y ≈
        // C cos φ + S sin φ with C, S from the picks (C = y(0) = −y(π),
        // S = y(π/2) = −y(3π/2)); a component whose picks fall outside a
        // partial revolution is borrowed from a neighbour in the span (its
        // own predictor, not one borrowed in turn; a grouped neighbour's is
        // made again here). Its accuracy only decides how small the f32
        // sums' error is.
        let mut cs = own[r];
        if cs.iter().any(|x| !x.is_finite()) {
            for other in [r + 1, r.wrapping_sub(1)] {
                if other < revs.len() {
                    let borrowed = if grouped[other] {
                        picks_at(&view, &revs[other], q, base, &mut weights).1
                    } else {
                        own[other]
                    };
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
            ahead.get(o..).unwrap_or(&[]),
        );
        sums[3] += twice_offset * (rev.end - rev.start) as f64;
        let mut st = super::finish(table, rev, sums, k.scale, &mut rotation, ab);
        st.picks = picks[r];
        if !finite {
            let (lo, hi) = rev.footprint;
            st.invalid = x[lo - base..=hi - base]
                .iter()
                .filter(|v| !v.is_finite())
                .count() as u64;
        }
        out.push(rev, st);
        r += 1;
    }
    b.picks = pick_scratch;
    b.columns = columns;
}

/// The quarter-phase picks (rad) of `rev`, NaN where the instant is not in
/// the data, and the predictor `[C, S]` from them: the mean of those
/// available (`C = y(0) = −y(π)`, `S = y(π/2) = −y(3π/2)`), NaN where
/// neither is (a non-finite pick counts as unavailable).
///
/// Plain loops, and the predictor summed as the picks are made: closures
/// here were not inlined into the SIMD entry points (a quarter of the time
/// at 2 rotations/s), and a predictor computed afterwards from the stored
/// array was vectorised into a reload of it (a store-forwarding stall per
/// revolution). `0.0 + a + (−b)` rounds as `a − b`, so the mean is the
/// same number either way.
#[inline(always)]
fn picks_at(
    view: &View<'_>,
    rev: &Revolution,
    q: f64,
    base: usize,
    weights: &mut phase::PickWeights,
) -> ([f64; 4], [f64; 2]) {
    let mut out = [f64::NAN; 4];
    let mut sum = [0.0f64; 2];
    let mut count = [0u32; 2];
    for (k, (o, p)) in out.iter_mut().zip(&rev.picks).enumerate() {
        if let Some(p) = p {
            let w = weights.of(k, p);
            let mut values = [0.0; 4];
            for (v, i) in values.iter_mut().zip(p.points()) {
                *v = q * view.y4(i - base);
            }
            let v = phase::interpolate_points(p, &w, &values);
            *o = v;
            if v.is_finite() {
                sum[k & 1] += if k < 2 { v } else { -v };
                count[k & 1] += 1;
            }
        }
    }
    let mean = |s: f64, c: u32| match c {
        0 => f64::NAN,
        1 => s,
        _ => 0.5 * s,
    };
    (out, [mean(sum[0], count[0]), mean(sum[1], count[1])])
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
        // n = 51 (h fractional, 2h whole) and n = 50.6 (both fractional):
        // constant samples take the compact form (every D is 0, R = 0), a
        // NaN sample (the last, read through the steps) the exact pairs.
        for rate in [100.0 / 51.0, 100.0 / 50.6] {
            let (k, _) = kernel(rate);
            let mut x = vec![0.5f32; 400];
            let count = x.len() - k.reach;
            let mut b = Buffers::default();
            assert_eq!(differences(Scalar, &k, &x, count, &mut b), Some(0.0));
            assert!(b.d1h[..count].iter().all(|&e| e == 0.0));
            assert!(b.d2h[..count].iter().all(|&e| e == 0.0));
            x[399] = f32::NAN;
            assert_eq!(differences(Scalar, &k, &x, count, &mut b), None);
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
