//! Host-computed f64 phase tables and the rotation that turns the kernel's
//! per-revolution sums into [`RevStats`].
//!
//! Window start `i` of revolution `k` has the phase
//! `φ = ωr·(i − p_k)/fs = a_j + δ_k` with `j = i − start_k`,
//! `a_j = ωr·j/fs` and `δ_k = ωr·(start_k − p_k)/fs`. The kernels weight by
//! `cos a_j`, `sin a_j` from one table per plan (whole or fractional `n`
//! alike), and the host rotates by `δ_k` in f64:
//! `Σy·cos φ = cos δ·Σy·cos a − sin δ·Σy·sin a`,
//! `Σy·sin φ = sin δ·Σy·cos a + cos δ·Σy·sin a`. The data-independent
//! `Σcos²φ, Σsin²φ, Σcos φ sin φ` come from f64 prefix sums of the table,
//! rotated the same way, so they are exact to f64 rounding.

use crate::plan::{Plan, Revolution};
use crate::stats::RevStats;

/// The last rotation computed: with a whole number of samples per
/// revolution every revolution starts at the same phase offset `δ`, so its
/// `sin_cos` is computed once per span, not once per revolution.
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

/// Zero padding after the tables, so a vector load never needs a bounds special case.
const PAD: usize = 16;

/// The phase tables of one plan.
#[derive(Clone, Debug)]
pub struct PhaseTable {
    /// `cos a_j` as f32, for the f32 kernels.
    pub cos32: Vec<f32>,
    /// `sin a_j` as f32.
    pub sin32: Vec<f32>,
    /// `cos a_j` as f64, for the f64 kernels.
    pub cos64: Vec<f64>,
    /// `sin a_j` as f64.
    pub sin64: Vec<f64>,
    /// `Σ_{j<L} cos² a_j` at index `L`.
    prefix_cc: Vec<f64>,
    /// `Σ_{j<L} sin² a_j` at index `L`.
    prefix_ss: Vec<f64>,
    /// `Σ_{j<L} cos a_j·sin a_j` at index `L`.
    prefix_cs: Vec<f64>,
    omega_per_sample: f64,
}

impl PhaseTable {
    /// The tables for `plan` (length: the most window starts a revolution has).
    pub fn new(plan: &Plan) -> PhaseTable {
        let len = plan.samples_per_revolution.ceil() as usize + 1;
        let omega_per_sample = plan.omega_r() / plan.sample_rate_hz;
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
        PhaseTable {
            cos32: cos64.iter().map(|&x| x as f32).collect(),
            sin32: sin64.iter().map(|&x| x as f32).collect(),
            cos64,
            sin64,
            prefix_cc,
            prefix_ss,
            prefix_cs,
            omega_per_sample,
        }
    }

    /// Turns the kernel's sums for `rev` into its statistics.
    ///
    /// `k = [Σ y₄·cos a_j, Σ y₄·sin a_j, Σ y₄², Σ (θ(t+2h) − θ(t))]` in the
    /// kernel's unit, where `y₄ = 4·y`; `scale` converts that unit to radians.
    pub fn finish(
        &self,
        rev: &Revolution,
        k: [f64; 4],
        scale: f64,
        cache: &mut Rotation,
    ) -> RevStats {
        let count = rev.end - rev.start;
        let delta = self.omega_per_sample * (rev.start as f64 - rev.phase_zero);
        // Revolutions of a whole n share δ up to the rounding of p_k: reuse
        // within 10⁻¹² rad (an error of 10⁻¹² relative in the sums).
        if (delta - cache.delta).abs() > 1e-12 || cache.delta.is_nan() {
            *cache = Rotation {
                delta,
                sin_cos: delta.sin_cos(),
            };
        }
        let (sd, cd) = cache.sin_cos;
        let (cc, ss, cs) = (
            self.prefix_cc[count],
            self.prefix_ss[count],
            self.prefix_cs[count],
        );
        let q = 0.25 * scale;
        RevStats {
            count: count as u64,
            sum_y_cos: q * (cd * k[0] - sd * k[1]),
            sum_y_sin: q * (sd * k[0] + cd * k[1]),
            sum_cos2: cd * cd * cc - 2.0 * sd * cd * cs + sd * sd * ss,
            sum_sin2: sd * sd * cc + 2.0 * sd * cd * cs + cd * cd * ss,
            sum_cos_sin: sd * cd * (cc - ss) + (cd * cd - sd * sd) * cs,
            sum_y2: q * q * k[2],
            picks: [f64::NAN; 4],
            rate_sum: scale * k[3],
            rate_count: count as u64,
            invalid: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{GyroEntry, Quantity};

    #[test]
    fn rotated_weight_sums_match_direct_sums() {
        let gyro = GyroEntry {
            name: "g".into(),
            rotation_hz: -0.7,
            phase0_deg: 33.0,
        };
        let plan = Plan::new(&gyro, 100.0, 2000, Quantity::Angle).unwrap();
        let table = PhaseTable::new(&plan);
        for rev in &plan.revolutions {
            let st = table.finish(&rev, [0.0; 4], 1.0, &mut Rotation::default());
            let (mut cc, mut ss, mut cs) = (0.0, 0.0, 0.0);
            for i in rev.start..rev.end {
                let (s, c) = plan.phase_rad(&rev, i).sin_cos();
                cc += c * c;
                ss += s * s;
                cs += c * s;
            }
            assert!((st.sum_cos2 - cc).abs() < 1e-10, "{} vs {cc}", st.sum_cos2);
            assert!((st.sum_sin2 - ss).abs() < 1e-10);
            assert!((st.sum_cos_sin - cs).abs() < 1e-10);
        }
    }
}
