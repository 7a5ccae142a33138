//! Everything about a revolution that depends on the phase alone, computed
//! once on the host in f64 and shared by every backend and by the solve
//! (DESIGN §1): the weight tables, the rotation by each revolution's phase
//! offset, the data-independent sums of the 2×2 fit, and the interpolation
//! of the quarter-phase picks.
//!
//! Window start `i` of revolution `k` has the phase
//! `φ = ωr·(i − p_k)/fs = a_j + δ_k` with `j = i − start_k`,
//! `a_j = ωr·j/fs` and `δ_k = ωr·(start_k − p_k)/fs`. Kernels that weight by
//! the table (`cos a_j`, `sin a_j`, one per plan, whole or fractional `n`
//! alike) turn their sums into the revolution's with [`Rotation`]:
//! `Σy·cos φ = cos δ·Σy·cos a − sin δ·Σy·sin a`,
//! `Σy·sin φ = sin δ·Σy·cos a + cos δ·Σy·sin a`. The data-independent
//! `Σcos²φ, Σsin²φ, Σcos φ sin φ` ([`WeightSums`]) come from f64 prefix sums
//! of the table, rotated the same way, so they are exact to f64 rounding.

use crate::plan::{Pick, Plan, Revolution};

/// Zero padding after the tables, so a vector load never needs a bounds special case.
pub const PAD: usize = 16;

/// The phase tables of one plan.
#[derive(Clone, Debug)]
pub struct PhaseTable {
    /// `cos a_j` as f64, `j` = 0 … [`PhaseTable::len`] − 1, then [`PAD`] zeros.
    cos64: Vec<f64>,
    /// `sin a_j` as f64, padded the same way.
    sin64: Vec<f64>,
    /// `cos a_j` rounded to f32 (the f32 kernels' weights), padded.
    cos32: Vec<f32>,
    /// `sin a_j` rounded to f32, padded.
    sin32: Vec<f32>,
    /// `Σ_{j<L} cos² a_j` at index `L`.
    prefix_cc: Vec<f64>,
    /// `Σ_{j<L} sin² a_j` at index `L`.
    prefix_ss: Vec<f64>,
    /// `Σ_{j<L} cos a_j·sin a_j` at index `L`.
    prefix_cs: Vec<f64>,
    /// The same three sums of the f32 weights (exact products in f64), for
    /// kernels that weight with [`PhaseTable::cos32`] and [`PhaseTable::sin32`].
    prefix32: Vec<[f64; 3]>,
    /// `[Σ c₃₂·δc, Σ s₃₂·δc, Σ c₃₂·δs, Σ s₃₂·δs]` at index `L`, with `δc =
    /// cos a_j − c₃₂` the f32 weight's rounding ([`PhaseTable::to_f64_weights`]).
    prefix_cross: Vec<[f64; 4]>,
    omega_per_sample: f64,
}

/// The data-independent sums of one revolution's 2×2 normal equations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WeightSums {
    /// Window starts.
    pub count: u64,
    /// Σ cos²φ.
    pub cos2: f64,
    /// Σ sin²φ.
    pub sin2: f64,
    /// Σ cos φ·sin φ.
    pub cos_sin: f64,
}

/// The rotation by a revolution's phase offset `δ`, remembered: with a whole
/// number of samples per revolution every revolution starts at the same `δ`
/// (up to the rounding of `p_k`), so its `sin_cos` is computed once per run
/// of revolutions, not once per revolution.
#[derive(Clone, Copy, Debug)]
pub struct Rotation {
    delta: f64,
    sin_cos: (f64, f64),
}

impl Default for Rotation {
    fn default() -> Self {
        Rotation {
            delta: f64::NAN,
            sin_cos: (f64::NAN, f64::NAN),
        }
    }
}

impl Rotation {
    /// `(sin δ, cos δ)` of revolution `rev` of the table's plan. A `δ`
    /// within 10⁻¹² rad of the last one reuses it (an error of 10⁻¹²
    /// relative in the rotated sums, far below f32 kernels' 10⁻⁷).
    #[inline]
    pub fn of(&mut self, table: &PhaseTable, rev: &Revolution) -> (f64, f64) {
        let delta = table.omega_per_sample * rev.lead;
        if (delta - self.delta).abs() > 1e-12 || self.delta.is_nan() {
            *self = Rotation {
                delta,
                sin_cos: delta.sin_cos(),
            };
        }
        self.sin_cos
    }
}

impl PhaseTable {
    /// The tables for `plan`: one entry per window-start offset of its
    /// longest revolution (`⌈n⌉ + 1`), then [`PAD`] zeros.
    pub fn new(plan: &Plan) -> PhaseTable {
        let len = plan.samples_per_revolution().ceil() as usize + 1;
        let omega_per_sample = plan.omega_r() / plan.sample_rate_hz();
        let (mut cos64, mut sin64) = (Vec::with_capacity(len + PAD), Vec::with_capacity(len + PAD));
        for j in 0..len {
            let (s, c) = (omega_per_sample * j as f64).sin_cos();
            cos64.push(c);
            sin64.push(s);
        }
        let prefix = |f: &dyn Fn(f64, f64) -> f64| {
            let mut p = Vec::with_capacity(len + 1);
            let mut acc = 0.0;
            p.push(0.0);
            for j in 0..len {
                acc += f(cos64[j], sin64[j]);
                p.push(acc);
            }
            p
        };
        let prefix_cc = prefix(&|c, _| c * c);
        let prefix_ss = prefix(&|_, s| s * s);
        let prefix_cs = prefix(&|c, s| c * s);
        cos64.resize(len + PAD, 0.0);
        sin64.resize(len + PAD, 0.0);
        let cos32: Vec<f32> = cos64.iter().map(|&x| x as f32).collect();
        let sin32: Vec<f32> = sin64.iter().map(|&x| x as f32).collect();
        let mut prefix32 = Vec::with_capacity(len + 1);
        let mut prefix_cross = Vec::with_capacity(len + 1);
        let mut acc = [0.0f64; 3];
        let mut cross = [0.0f64; 4];
        prefix32.push(acc);
        prefix_cross.push(cross);
        for j in 0..len {
            let (c, s) = (f64::from(cos32[j]), f64::from(sin32[j]));
            acc = [acc[0] + c * c, acc[1] + s * s, acc[2] + c * s];
            prefix32.push(acc);
            // The roundings of the weights (exact: Sterbenz).
            let (dc, ds) = (cos64[j] - c, sin64[j] - s);
            cross = [
                cross[0] + c * dc,
                cross[1] + s * dc,
                cross[2] + c * ds,
                cross[3] + s * ds,
            ];
            prefix_cross.push(cross);
        }
        PhaseTable {
            cos32,
            sin32,
            prefix32,
            prefix_cross,
            cos64,
            sin64,
            prefix_cc,
            prefix_ss,
            prefix_cs,
            omega_per_sample,
        }
    }

    /// Entries before the padding (`⌈n⌉ + 1`).
    pub fn len(&self) -> usize {
        self.prefix_cc.len() - 1
    }

    /// Whether the table is empty (never: a plan has n ≥ 4).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `cos a_j`, padded with [`PAD`] zeros.
    pub fn cos64(&self) -> &[f64] {
        &self.cos64
    }

    /// `sin a_j`, padded with [`PAD`] zeros.
    pub fn sin64(&self) -> &[f64] {
        &self.sin64
    }

    /// `cos a_j` in f32, padded with [`PAD`] zeros.
    pub fn cos32(&self) -> &[f32] {
        &self.cos32
    }

    /// `sin a_j` in f32, padded with [`PAD`] zeros.
    pub fn sin32(&self) -> &[f32] {
        &self.sin32
    }

    /// The data-independent sums of revolution `rev`, rotated by its phase
    /// offset (`rotation` as from [`Rotation::of`]).
    #[inline]
    pub fn weight_sums(&self, rev: &Revolution, rotation: (f64, f64)) -> WeightSums {
        let count = rev.end - rev.start;
        let (sd, cd) = rotation;
        let (cc, ss, cs) = (
            self.prefix_cc[count],
            self.prefix_ss[count],
            self.prefix_cs[count],
        );
        WeightSums {
            count: count as u64,
            cos2: cd * cd * cc - 2.0 * sd * cd * cs + sd * sd * ss,
            sin2: sd * sd * cc + 2.0 * sd * cd * cs + cd * cd * ss,
            cos_sin: sd * cd * (cc - ss) + (cd * cd - sd * sd) * cs,
        }
    }

    /// `[Σ c², Σ s², Σ c·s]` of the f32 weights over the first `count`
    /// window-start offsets (each product exact in f64).
    #[inline]
    pub fn sums32(&self, count: usize) -> [f64; 3] {
        self.prefix32[count]
    }

    /// `[Σy·cos a, Σy·sin a]` with the f64 weights over the first `count`
    /// window-start offsets, from the same sums `f32_sums` taken with the
    /// f32 weights (what the f32 kernels compute).
    ///
    /// Why: the solve's normal matrix is that of the f64 weights
    /// ([`PhaseTable::weight_sums`]). Sums with the f32 weights `c₃₂ = c −
    /// δc` put `Σy·δc ≈ C·Σc·δc ≈ C·10⁻⁸·√n` into the fitted part of `Σy²`,
    /// and the residual, a near-complete cancellation, takes
    /// `C·√(2·10⁻⁸/n)` from it (1 µrad at C = 0.01 rad, n = 16). With `y =
    /// C·c₃₂ + S·s₃₂ + r` (C, S the least-squares fit on the f32 weights,
    /// so `Σr·c₃₂ = Σr·s₃₂ = 0`): `Σy·c = Σy·c₃₂ + C·Σc₃₂·δc + S·Σs₃₂·δc +
    /// Σr·δc`, and likewise for sin. Only `Σr·δc` (the residual times 10⁻⁸)
    /// is left out. A singular f32 normal matrix (too few offsets to fit)
    /// returns the sums unchanged.
    #[inline]
    pub fn to_f64_weights(&self, count: usize, f32_sums: [f64; 2]) -> [f64; 2] {
        let [cc, ss, cs] = self.prefix32[count];
        let det = cc * ss - cs * cs;
        // (NaN included: a NaN determinant is no fit either.)
        if det.is_nan() || det <= 0.0 {
            return f32_sums;
        }
        let [yc, ys] = f32_sums;
        let (c, s) = ((yc * ss - ys * cs) / det, (ys * cc - yc * cs) / det);
        let [xcc, xsc, xcs, xss] = self.prefix_cross[count];
        [yc + c * xcc + s * xsc, ys + c * xcs + s * xss]
    }

    /// `[Σy·cos φ, Σy·sin φ]` of revolution `rev` from the table-weighted
    /// sums `[Σy·cos a, Σy·sin a]` (the rotation by `δ`, module docs).
    #[inline]
    pub fn rotate(sums: [f64; 2], rotation: (f64, f64)) -> [f64; 2] {
        let (sd, cd) = rotation;
        [cd * sums[0] - sd * sums[1], sd * sums[0] + cd * sums[1]]
    }
}

/// The value of y at a quarter-phase instant, from `y(i)` at the window
/// starts [`Pick::points`]: `y(sample)` itself when the instant falls on it
/// (exact, one read), else the 4-point cubic Lagrange interpolation of
/// `y(sample − 1) … y(sample + 2)` at `sample + frac`, the lags' cubic
/// ([`crate::plan::cubic_weights`]). The one definition, used by every backend.
///
/// Error for a sinusoid y = A·cos(ω·t) sampled at Δt: at most
/// (3/128)·(ω·Δt)⁴·A (5.9·10⁻⁶·A at 2 rotations/s and 100 Hz), where the
/// linear interpolation between `sample` and `sample + 1` erred by up to
/// (ω·Δt)²/8·A (2.0·10⁻³·A there). It is written on differences from
/// `y(sample)`, so that a constant y is reproduced exactly.
#[inline]
pub fn interpolate_pick(pick: &Pick, y: impl FnMut(usize) -> f64) -> f64 {
    interpolate_pick_with(pick, &pick.cubic_weights(), y)
}

/// [`interpolate_pick`] with the pick's weights given (`weights` must be
/// [`Pick::cubic_weights`] of a `frac` within 10⁻¹² of the pick's: a kernel
/// that reuses one revolution's weights for the next, whose instant falls
/// at the same fraction of a sample up to rounding, errs by 10⁻¹² of a
/// sample step).
#[inline(always)]
pub fn interpolate_pick_with(
    pick: &Pick,
    weights: &[f64; 4],
    mut y: impl FnMut(usize) -> f64,
) -> f64 {
    let mut values = [0.0; 4];
    for (v, i) in values.iter_mut().zip(pick.points()) {
        *v = y(i);
    }
    interpolate_points(pick, weights, &values)
}

/// The pick's value from y at its [`Pick::points`] (`values[0]` alone when
/// the instant falls on a sample, else the four in order) and its weights:
/// the one formula every backend uses, for kernels that gather the values
/// themselves (no closure in the hot loop).
#[inline(always)]
pub fn interpolate_points(pick: &Pick, weights: &[f64; 4], values: &[f64; 4]) -> f64 {
    if pick.frac == 0.0 {
        return values[0];
    }
    let (w, base) = (weights, values[1]);
    base + w[0] * (values[0] - base) + w[2] * (values[2] - base) + w[3] * (values[3] - base)
}

/// [`interpolate_points`] of many picks at once that share their offsets and
/// weights (revolutions shifted by whole `n`, one per lane): `values[k][lane]`
/// is lane `lane`'s `values[k]`, and `out[lane]` gets that lane's pick, by the
/// same formula and in the same order of operations, so the same number.
#[inline(always)]
pub fn interpolate_lanes(
    pick: &Pick,
    weights: &[f64; 4],
    values: &[[f64; 16]; 4],
    out: &mut [f64],
) {
    let lanes = out.len();
    assert!(lanes <= 16);
    if pick.frac == 0.0 {
        out.copy_from_slice(&values[0][..lanes]);
        return;
    }
    let w = weights;
    for (lane, o) in out.iter_mut().enumerate() {
        let base = values[1][lane];
        *o = base
            + w[0] * (values[0][lane] - base)
            + w[2] * (values[2][lane] - base)
            + w[3] * (values[3][lane] - base);
    }
}

/// The last weights computed for each quarter-phase pick of a run of
/// revolutions: with a whole number of samples per revolution, every
/// revolution's pick falls at the same fraction of a sample (up to the
/// rounding of `p_k`), so the cubic weights are computed once per run.
#[derive(Clone, Copy, Debug)]
pub struct PickWeights {
    cached: [(f64, [f64; 4]); 4],
}

impl Default for PickWeights {
    fn default() -> Self {
        PickWeights {
            cached: [(f64::NAN, [0.0; 4]); 4],
        }
    }
}

impl PickWeights {
    /// The weights of pick `q` (0…3) of a revolution.
    #[inline(always)]
    pub fn of(&mut self, q: usize, pick: &Pick) -> [f64; 4] {
        let (frac, w) = &mut self.cached[q];
        if (pick.frac - *frac).abs() > 1e-12 || frac.is_nan() {
            *frac = pick.frac;
            *w = pick.cubic_weights();
        }
        *w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `to_f64_weights` turns sums with the f32 weights into those with the
    /// f64 weights, for a sinusoid far larger than its residual, on full
    /// and partial revolutions. What it leaves out is `Σr·δc` (docs): the
    /// test bounds it by `max|r|·Σ|δc|` (plus f64 rounding of sums of size
    /// |C|·n), and checks that the uncorrected sums are farther off than
    /// that, so that the check can fail.
    #[test]
    fn sums_with_the_f32_weights_become_those_with_the_f64_weights() {
        use crate::manifest::{GyroEntry, Quantity};
        for n in [16.0f64, 50.0, 2000.0] {
            let g = GyroEntry {
                name: "g".into(),
                rotation_hz: 100.0 / n,
                phase0_deg: 0.0,
            };
            let plan = crate::plan::Plan::new(&g, 100.0, 10 * n as usize, Quantity::Angle).unwrap();
            let t = PhaseTable::new(&plan);
            let (c_amp, s_amp) = (0.01, -0.006);
            for count in [n as usize, n as usize - 1, n as usize / 2 + 3] {
                let r = |j: usize| 1e-6 * ((j * 7919 % 13) as f64 - 6.0);
                let y = |j: usize| c_amp * t.cos64()[j] + s_amp * t.sin64()[j] + r(j);
                let mut f32_sums = [0.0; 2];
                let mut f64_sums = [0.0; 2];
                let (mut max_r, mut sum_dc, mut sum_ds) = (0.0f64, 0.0, 0.0);
                for j in 0..count {
                    let (c32, s32) = (f64::from(t.cos32()[j]), f64::from(t.sin32()[j]));
                    f32_sums[0] += y(j) * c32;
                    f32_sums[1] += y(j) * s32;
                    f64_sums[0] += y(j) * t.cos64()[j];
                    f64_sums[1] += y(j) * t.sin64()[j];
                    max_r = max_r.max(r(j).abs());
                    sum_dc += (t.cos64()[j] - c32).abs();
                    sum_ds += (t.sin64()[j] - s32).abs();
                }
                let got = t.to_f64_weights(count, f32_sums);
                let rounding = 8.0 * f64::EPSILON * (c_amp.abs() + s_amp.abs()) * count as f64;
                for (k, bound) in [max_r * sum_dc, max_r * sum_ds].into_iter().enumerate() {
                    let bound = bound + rounding;
                    let (err, before) = (
                        (got[k] - f64_sums[k]).abs(),
                        (f32_sums[k] - f64_sums[k]).abs(),
                    );
                    assert!(
                        err <= bound,
                        "n {n}, count {count}, sum {k}: off by {err:e} > {bound:e}"
                    );
                    assert!(
                        before > 10.0 * bound,
                        "n {n}, count {count}, sum {k}: the f32 weights were already close ({before:e})"
                    );
                }
            }
        }
    }
    use crate::manifest::{GyroEntry, Quantity};

    #[test]
    fn lanes_of_picks_are_each_picks_own_number() {
        // Values spread over magnitudes and signs, so that any change in the
        // order of operations would show in the last bits.
        let values: [[f64; 16]; 4] = std::array::from_fn(|k| {
            std::array::from_fn(|l| {
                ((k * 16 + l) as f64 * 0.731).sin() * 10f64.powi(l as i32 % 5 - 2)
            })
        });
        for frac in [0.0, 0.1, 0.37, 0.5, 0.999] {
            let pick = Pick { sample: 7, frac };
            let w = pick.cubic_weights();
            for lanes in [1, 8, 16] {
                let mut out = vec![f64::NAN; lanes];
                interpolate_lanes(&pick, &w, &values, &mut out);
                for (l, o) in out.iter().enumerate() {
                    let own = interpolate_points(&pick, &w, &values.map(|v| v[l]));
                    assert_eq!(
                        o.to_bits(),
                        own.to_bits(),
                        "frac {frac}, lane {l} of {lanes}"
                    );
                }
            }
        }
    }

    #[test]
    fn picks_interpolate_cubics_exactly_and_read_only_their_sample_on_one() {
        let cubic = |x: f64| 0.3 - 0.2 * x + 0.05 * x * x - 0.004 * x * x * x;
        for frac in [0.1, 0.25, 0.5, 0.9] {
            let pick = Pick { sample: 10, frac };
            let mut read = Vec::new();
            let v = interpolate_pick(&pick, |i| {
                read.push(i);
                cubic(i as f64)
            });
            read.sort_unstable();
            assert_eq!(read, [9, 10, 11, 12]);
            let want = cubic(10.0 + frac);
            assert!((v - want).abs() < 1e-13, "frac {frac}: {v} vs {want}");
        }
        let pick = Pick {
            sample: 0,
            frac: 0.0,
        };
        let v = interpolate_pick(&pick, |i| {
            assert_eq!(i, 0, "a pick on a sample reads only that sample");
            0.7
        });
        assert_eq!(v, 0.7);
    }

    #[test]
    fn a_sinusoid_is_picked_within_the_cubic_bound_not_the_linear_one() {
        // y = A·cos(ω·t) at 2 rotations/s and 100 Hz (ω·Δt = 0.126): the
        // cubic's bound (3/128)·A·(ω·Δt)⁴ = 5.9·10⁻⁶·A against the linear
        // interpolation's A·(ω·Δt)²/8 = 2.0·10⁻³·A at u = ½.
        let (a, w_dt) = (1.0, std::f64::consts::TAU * 2.0 / 100.0);
        let y = |i: usize| a * (w_dt * i as f64).cos();
        let bound = 3.0 / 128.0 * a * w_dt.powi(4);
        for sample in [1, 3, 12, 25, 37] {
            for frac in [0.25, 0.5, 0.75] {
                let pick = Pick { sample, frac };
                let truth = a * (w_dt * (sample as f64 + frac)).cos();
                let err = (interpolate_pick(&pick, y) - truth).abs();
                assert!(err <= bound, "{sample} + {frac}: {err:e} > {bound:e}");
                let linear = y(sample) + frac * (y(sample + 1) - y(sample));
                let curvature = a * w_dt * w_dt * frac * (1.0 - frac) / 2.0;
                // Linear: ≈ |y''|·u(1 − u)/2, where |y''| = ω²·|y| is large.
                if truth.abs() > 0.5 * a {
                    assert!((linear - truth).abs() > 0.4 * curvature);
                    assert!((linear - truth).abs() > 50.0 * bound);
                }
            }
        }
    }

    #[test]
    fn rotated_weight_sums_match_direct_sums() {
        // Whole and fractional n, both senses: the rotated prefix sums
        // against direct f64 sums of the phases (rounding only: ~10⁻¹³).
        for (rate, phase0) in [(-0.7, 33.0), (0.5, 0.0), (1.9607843137254901, 10.0)] {
            let gyro = GyroEntry {
                name: "g".into(),
                rotation_hz: rate,
                phase0_deg: phase0,
            };
            let plan = Plan::new(&gyro, 100.0, 2000, Quantity::Angle).unwrap();
            let table = PhaseTable::new(&plan);
            let mut rotation = Rotation::default();
            let mut compared = 0;
            for rev in plan.revolutions() {
                let w = table.weight_sums(&rev, rotation.of(&table, &rev));
                let (mut cc, mut ss, mut cs) = (0.0, 0.0, 0.0);
                for i in rev.start..rev.end {
                    let (s, c) = plan.phase_rad(&rev, i).sin_cos();
                    cc += c * c;
                    ss += s * s;
                    cs += c * s;
                }
                assert_eq!(w.count as usize, rev.end - rev.start);
                assert!((w.cos2 - cc).abs() < 1e-10, "{} vs {cc}", w.cos2);
                assert!((w.sin2 - ss).abs() < 1e-10);
                assert!((w.cos_sin - cs).abs() < 1e-10);
                compared += 1;
            }
            assert!(
                compared > 5,
                "rate {rate}: only {compared} revolutions compared"
            );
        }
    }
}
