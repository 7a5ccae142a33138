//! The IEEE Std 952 (Annex C) coefficients from an Allan-variance curve.
//!
//! Independent noises add in the Allan variance, so the curve (rate in °/h,
//! τ in s) is fitted as
//!
//!   σ²(τ) = 3Q²/τ² + N²/τ + (0.664·B)² + K²·τ/3
//!
//! - **Q** quantisation (angle), the −1 slope of σ;
//! - **N** angle random walk, the −½ slope: σ(1 s) = N (IEEE 952 reads N at
//!   τ = 1 s), reported in °/√h (= σ(1 s) in °/h ÷ 60);
//! - **B** bias instability, the flat floor: σ_floor = √(2 ln 2/π)·B =
//!   0.664·B (flicker rate noise, S_Ω = B²/(2π f) two-sided), in °/h;
//! - **K** rate random walk, the +½ slope: σ(3 s) = K (read at τ = 3 s),
//!   reported in °/h/√h (= K in °/h/√s × 60).
//!
//! The fit is a weighted non-negative least squares on σ²: each point's
//! variance estimate has a relative standard deviation √(2/edf), so it is
//! weighted by edf/(2σ⁴). With four unknowns the exact NNLS is the best of
//! the 15 unconstrained fits on each subset of the terms whose coefficients
//! come out non-negative. A coefficient is reported where its term is
//! visible, i.e. carries more than half the fitted variance at some τ of the
//! curve; its τ range is where it does.

use serde::Serialize;

/// √(2 ln 2 / π): the flicker floor of σ in units of B.
pub const FLOOR_PER_B: f64 = 0.664_282_082_216_698_8;

/// One coefficient and where it was read.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Coefficient {
    /// The value, in the unit the field name says.
    pub value: f64,
    /// Shortest τ at which this term is the largest part of the fitted curve, s.
    pub tau_min_s: f64,
    /// Longest such τ, s.
    pub tau_max_s: f64,
}

/// The IEEE 952 coefficients of one gyro (`None`: not visible in the curve).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Coefficients {
    /// Angle random walk N, °/√h.
    pub arw_deg_rth: Option<Coefficient>,
    /// Bias instability B, °/h (the floor ÷ 0.664).
    pub bias_instability_deg_h: Option<Coefficient>,
    /// Rate random walk K, °/h/√h.
    pub rrw_deg_h_rth: Option<Coefficient>,
    /// Angle quantisation Q, µrad.
    pub quantization_urad: Option<Coefficient>,
}

/// Fits `(tau_s, sigma_deg_h, edf)` points (an overlapping or
/// non-overlapping Allan deviation of a rate in °/h).
pub fn fit(points: &[(f64, f64, f64)]) -> Coefficients {
    let pts: Vec<(f64, f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(t, s, e)| t > 0.0 && s.is_finite() && s > 0.0 && e.is_finite() && e > 0.0)
        .collect();
    if pts.is_empty() {
        return Coefficients::default();
    }
    // Basis functions of τ: τ⁻², τ⁻¹, 1, τ.
    let basis = |t: f64| [1.0 / (t * t), 1.0 / t, 1.0, t];
    // Minimise Σ (Σ_k c_k g_k(τ) − σ²)² · edf/(2v²), v the variance the
    // point is weighted by: rows g_k(τ)·√(edf/2)/v against σ²·√(edf/2)/v.
    // Weighting by the measured σ² (v = σ²) favours the points that came
    // out low and biases the fit down, so v is then the fitted model's
    // value, re-fitted until it settles (iteratively reweighted).
    let mut v: Vec<f64> = pts.iter().map(|&(_, s, _)| s * s).collect();
    let mut c = [0.0; 4];
    for _ in 0..8 {
        let rows: Vec<([f64; 4], f64)> = pts
            .iter()
            .zip(&v)
            .map(|(&(t, s, e), &v)| {
                let w = (e / 2.0).sqrt() / v;
                let g = basis(t);
                ([g[0] * w, g[1] * w, g[2] * w, g[3] * w], s * s * w)
            })
            .collect();
        let Some(next) = nnls4(&rows) else {
            return Coefficients::default();
        };
        let settled = next
            .iter()
            .zip(&c)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()));
        c = next;
        if settled {
            break;
        }
        for (vi, &(t, s, _)) in v.iter_mut().zip(&pts) {
            let g = basis(t);
            let m: f64 = (0..4).map(|k| c[k] * g[k]).sum();
            *vi = if m > 0.0 { m } else { s * s };
        }
    }
    // Where each term is the largest part of the fitted variance.
    let mut ranges = [(f64::INFINITY, 0.0f64); 4];
    for &(t, _, _) in &pts {
        let g = basis(t);
        let parts = [c[0] * g[0], c[1] * g[1], c[2] * g[2], c[3] * g[3]];
        let top = parts.iter().copied().fold(0.0, f64::max);
        for k in 0..4 {
            if parts[k] > 0.0 && parts[k] == top {
                ranges[k].0 = ranges[k].0.min(t);
                ranges[k].1 = ranges[k].1.max(t);
            }
        }
    }
    let coef = |k: usize, value: f64| {
        (c[k] > 0.0 && ranges[k].1 > 0.0).then_some(Coefficient {
            value,
            tau_min_s: ranges[k].0,
            tau_max_s: ranges[k].1,
        })
    };
    // Q: c0 = 3Q², Q in (°/h)·s = 1/3600 °; in µrad.
    let q_urad = (c[0] / 3.0).sqrt() / 3600.0 * std::f64::consts::PI / 180.0 * 1e6;
    Coefficients {
        quantization_urad: coef(0, q_urad),
        arw_deg_rth: coef(1, c[1].sqrt() / 60.0),
        bias_instability_deg_h: coef(2, c[2].sqrt() / FLOOR_PER_B),
        rrw_deg_h_rth: coef(3, (3.0 * c[3]).sqrt() * 60.0),
    }
}

/// Non-negative least squares in four unknowns: the best of the
/// unconstrained fits on each subset of the columns that comes out
/// non-negative (exact: the NNLS optimum is the unconstrained fit on its
/// support).
fn nnls4(rows: &[([f64; 4], f64)]) -> Option<[f64; 4]> {
    let mut best: Option<([f64; 4], f64)> = None;
    for mask in 1u32..16 {
        let idx: Vec<usize> = (0..4).filter(|k| mask & (1 << k) != 0).collect();
        let Some(c) = solve_subset(rows, &idx) else {
            continue;
        };
        if c.iter().any(|&v| v < 0.0) {
            continue;
        }
        let mut full = [0.0; 4];
        for (k, &i) in idx.iter().enumerate() {
            full[i] = c[k];
        }
        let resid: f64 = rows
            .iter()
            .map(|(g, y)| {
                let r = g.iter().zip(&full).map(|(a, b)| a * b).sum::<f64>() - y;
                r * r
            })
            .sum();
        if best.is_none_or(|(_, r)| resid < r) {
            best = Some((full, resid));
        }
    }
    best.map(|(c, _)| c)
}

/// Least squares on the columns `idx` (normal equations on column-scaled
/// rows, Gaussian elimination with partial pivoting; `None` if singular).
fn solve_subset(rows: &[([f64; 4], f64)], idx: &[usize]) -> Option<Vec<f64>> {
    let k = idx.len();
    let norms: Vec<f64> = idx
        .iter()
        .map(|&i| rows.iter().map(|(g, _)| g[i] * g[i]).sum::<f64>().sqrt())
        .collect();
    if norms.iter().any(|&v| v.is_nan() || v <= 0.0) {
        return None;
    }
    let mut a = vec![vec![0.0; k + 1]; k];
    for (g, y) in rows {
        let gs: Vec<f64> = idx.iter().zip(&norms).map(|(&i, n)| g[i] / n).collect();
        for r in 0..k {
            for c in 0..k {
                a[r][c] += gs[r] * gs[c];
            }
            a[r][k] += gs[r] * y;
        }
    }
    for col in 0..k {
        let piv = (col..k).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[piv][col].abs() < 1e-13 {
            return None;
        }
        a.swap(col, piv);
        for r in 0..k {
            if r != col {
                let f = a[r][col] / a[col][col];
                let pivot = a[col].clone();
                for (x, p) in a[r][col..].iter_mut().zip(&pivot[col..]) {
                    *x -= f * p;
                }
            }
        }
    }
    Some((0..k).map(|r| a[r][k] / a[r][r] / norms[r]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exact model curve gives back its coefficients (to rounding).
    #[test]
    fn exact_model_is_recovered() {
        let (n, b, k): (f64, f64, f64) = (0.05, 0.3, 0.8); // °/√h, °/h, °/h/√h
        let pts: Vec<(f64, f64, f64)> = (0..20)
            .map(|j| {
                let t = 0.1 * 2f64.powi(j);
                let v = (n * 60.0).powi(2) / t
                    + (FLOOR_PER_B * b).powi(2)
                    + (k / 60.0).powi(2) * t / 3.0;
                (t, v.sqrt(), 100.0)
            })
            .collect();
        let c = fit(&pts);
        let rel = |got: Option<Coefficient>, want: f64| (got.unwrap().value - want).abs() / want;
        // Normal equations on column-scaled rows: conditioning ~1e6 at most,
        // so 1e-8 relative leaves a 100× margin over ε·cond.
        assert!(rel(c.arw_deg_rth, n) < 1e-8, "{c:?}");
        assert!(rel(c.bias_instability_deg_h, b) < 1e-8, "{c:?}");
        assert!(rel(c.rrw_deg_h_rth, k) < 1e-8, "{c:?}");
        assert!(c.quantization_urad.is_none(), "{c:?}");
    }
}
