//! The f64 kernel: every input that is not f32 angle (`<f8`, `<i4`, `<i2`
//! angles; rate and delta-angle input of any dtype).
//!
//! Per span it copies the footprint into an f64 scratch `x`:
//! - angle: the samples themselves (exact for every dtype), differenced with
//!   the wrap `v − P·round(v/P)` in f64 — exact to 10⁻¹⁶ relative, so integer
//!   counts with any period (`2π/scale` counts need not be whole) lose nothing;
//! - rate: the trapezoid rule from the span's first sample, in radians,
//!   `θ[k] = θ[k−1] + (ω[k−1] + ω[k])/2·scale·Δt` (the reference's
//!   expression, so each step rounds identically);
//! - delta-angle: the running sum from the span's first sample.
//!
//! Only differences within a span are ever used, so a local origin is as good
//! as the reference's global one (better: its magnitude stays small). The
//! stencil and the sums then run in f64 over 4-lane arrays that the compiler
//! vectorises for the instruction set of the entry point ([`super::dispatch`]).
//! A non-finite sample contributes a zero step, as in the reference.

use super::Sink;
use super::angle32::{Grow, LagMode, interp_coefficients};
use crate::manifest::Quantity;
use crate::npy::Samples;
use crate::phase::{self, PhaseTable, Rotation};
use crate::plan::{Plan, Revolution};
use crate::recording::Channel;
use crate::theta::{Origin, Rebuild};

/// `1.5·2⁵²`: adding and subtracting it rounds an f64 of magnitude < 2⁵¹ to an integer.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// f64 lanes per accumulator array.
const L: usize = 4;

/// Everything the f64 kernel needs to know about one channel and plan.
#[derive(Clone, Copy, Debug)]
pub struct Wide {
    w1: usize,
    w2: usize,
    mode: LagMode,
    i1: [f64; 3],
    i2: [f64; 3],
    /// Wrap period in the stored unit (angle input only).
    wrap: Option<f64>,
    quantity: Quantity,
    /// Stored unit → radians.
    scale: f64,
    dt: f64,
    /// The stencil's reach past a window start.
    pub reach: usize,
}

impl Wide {
    /// The kernel parameters for `channel` and `plan`.
    pub fn new(plan: &Plan, channel: &Channel<'_>) -> Wide {
        let (h, f) = (plan.half(), plan.full());
        let mode = LagMode::of(plan);
        Wide {
            w1: h.whole(),
            w2: f.whole(),
            mode,
            i1: interp_coefficients(&h),
            i2: interp_coefficients(&f),
            wrap: match channel.quantity {
                Quantity::Angle => channel.wrap_period_raw(),
                _ => None,
            },
            quantity: channel.quantity,
            scale: channel.scale_to_rad,
            dt: 1.0 / plan.sample_rate_hz(),
            reach: f.reach(),
        }
    }
}

/// The scratch arrays of the f64 kernel (reused; never cleared).
#[derive(Clone, Debug, Default)]
pub struct Buffers {
    x: Grow<f64>,
    d1: Grow<f64>,
    d2: Grow<f64>,
    steps: Grow<f64>,
    invalid: Grow<u64>,
}

impl Buffers {
    /// Fills every buffer with NaN (the dirty-scratch tests).
    pub fn poison(&mut self) {
        for v in [&mut self.x, &mut self.d1, &mut self.d2, &mut self.steps] {
            v.poison(f64::NAN);
        }
        self.invalid.poison(u64::MAX);
    }
}

/// Copies samples `lo..lo + out.len()` of `channel` into `out` as f64 (exact).
#[inline(always)]
pub fn read_f64(channel: &Channel<'_>, lo: usize, out: &mut [f64]) {
    let (start, stride, n) = (
        channel.offset + lo * channel.stride,
        channel.stride,
        out.len(),
    );
    macro_rules! copy {
        ($s:expr) => {{
            let s = $s;
            if stride == 1 {
                for (o, v) in out.iter_mut().zip(&s[start..start + n]) {
                    *o = f64::from(*v);
                }
            } else {
                for (o, v) in out.iter_mut().zip(s[start..].iter().step_by(stride)) {
                    *o = f64::from(*v);
                }
            }
        }};
    }
    match channel.samples {
        Samples::F32(s) => copy!(s),
        Samples::F64(s) => copy!(s),
        Samples::I32(s) => copy!(s),
        Samples::I16(s) => copy!(s),
    }
}

#[inline(always)]
fn wrap(v: f64, period: Option<f64>) -> f64 {
    match period {
        None => v,
        Some(p) => v - p * ((v * (1.0 / p) + ROUND_MAGIC) - ROUND_MAGIC),
    }
}

/// The statistics of `revs`, whose footprints all lie in samples
/// `base..base + len` of `channel`. Appends one [`RevStats`](crate::stats::RevStats) per revolution.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn span(
    k: &Wide,
    table: &PhaseTable,
    channel: &Channel<'_>,
    base: usize,
    len: usize,
    revs: &[Revolution],
    b: &mut Buffers,
    out: &mut Sink<'_>,
) {
    let x = b.x.sized(len);
    read_f64(channel, base, x);
    let finite = x.iter().all(|v| v.is_finite());
    let invalid = b.invalid.sized(revs.len());
    for (inv, rev) in invalid.iter_mut().zip(revs) {
        let (lo, hi) = rev.footprint;
        *inv = if finite {
            0
        } else {
            x[lo - base..=hi - base]
                .iter()
                .filter(|v| !v.is_finite())
                .count() as u64
        };
    }
    // Rate and delta-angle become θ (rad) from the span's first sample, by
    // the crate's one rebuild; angles stay as stored (differenced with the
    // wrap below, the unit applied to the sums).
    let scale = match k.quantity {
        Quantity::Angle => k.scale,
        Quantity::Rate | Quantity::DeltaAngle => {
            Rebuild {
                quantity: k.quantity,
                wrap_period_raw: None,
                scale: k.scale,
                dt: k.dt,
            }
            .apply(x, Origin::Local);
            1.0
        }
    };
    let x = &*x;
    let count = len - k.reach;
    let (w1, w2, period) = (k.w1, k.w2, k.wrap);
    match k.mode {
        LagMode::Even => {
            let d1 = b.d1.sized(count + w1);
            for (i, d) in d1.iter_mut().enumerate() {
                *d = wrap(x[i + w1] - x[i], period);
            }
        }
        LagMode::HalfFrac | LagMode::BothFrac => {
            let steps = b.steps.sized(len - 1);
            for (i, s) in steps.iter_mut().enumerate() {
                *s = wrap(x[i + 1] - x[i], period);
            }
            let steps = &*steps;
            let interp =
                |c: [f64; 3], j: usize| c[0] * steps[j - 1] + c[1] * steps[j] + c[2] * steps[j + 1];
            let full_frac = k.mode == LagMode::BothFrac;
            let d1 = b.d1.sized(count);
            let d2 = b.d2.sized(count);
            for (i, (d1, d2)) in d1.iter_mut().zip(d2.iter_mut()).enumerate() {
                let u1 = interp(k.i1, i + w1);
                let u2 = if full_frac { interp(k.i2, i + w2) } else { 0.0 };
                *d1 = wrap(x[i + w1] - x[i], period) + u1;
                *d2 = wrap(x[i + w2] - x[i + w1], period) + (u2 - u1);
            }
        }
    }
    let (d1, d2): (&[f64], &[f64]) = match k.mode {
        LagMode::Even => (&b.d1, &b.d1[w1..]),
        _ => (&b.d1, &b.d2),
    };
    let y4 = |i: usize| d2[i] - d1[i];
    let q = 0.25 * scale;
    let mut rotation = Rotation::default();
    for (rev, &inv) in revs.iter().zip(b.invalid.iter()) {
        let o = rev.start - base;
        let n = rev.end - rev.start;
        let (d1, d2) = (&d1[o..o + n], &d2[o..o + n]);
        let (c, sn) = (&table.cos64()[..n], &table.sin64()[..n]);
        let mut acc = [[0.0f64; L]; 4];
        let body = n - n % L;
        // Whole chunks of L (no bounds checks left in the loop, so that the
        // lanes become one vector; the same additions in the same order).
        for (((d1, d2), c), sn) in d1[..body]
            .chunks_exact(L)
            .zip(d2[..body].chunks_exact(L))
            .zip(c[..body].chunks_exact(L))
            .zip(sn[..body].chunks_exact(L))
        {
            for l in 0..L {
                let (a, bb) = (d1[l], d2[l]);
                let y = bb - a;
                acc[0][l] += y * c[l];
                acc[1][l] += y * sn[l];
                acc[2][l] += y * y;
                acc[3][l] += a + bb;
            }
        }
        let mut sums = acc.map(|a| a.iter().sum::<f64>());
        for j in body..n {
            let y = d2[j] - d1[j];
            sums[0] += y * c[j];
            sums[1] += y * sn[j];
            sums[2] += y * y;
            sums[3] += d1[j] + d2[j];
        }
        let mut st = super::finish_f64(table, rev, sums, scale, &mut rotation);
        for (pick, p) in st.picks.iter_mut().zip(&rev.picks) {
            if let Some(p) = p {
                *pick = phase::interpolate_pick(p, |i| q * y4(i - base));
            }
        }
        st.invalid = inv;
        out.push(rev, st);
    }
}
