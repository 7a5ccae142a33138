//! Confidence intervals: noise identification, equivalent degrees of freedom
//! and χ² quantiles.
//!
//! The method is the one allantools implements (and Stable32 uses for its
//! "ACF" noise identification), so the intervals can be compared to it:
//!
//! 1. **Noise type** α (the exponent of the rate's power spectrum, f^α:
//!    +2 white phase, +1 flicker phase, 0 white rate = angle random walk,
//!    −1 flicker rate = bias instability, −2 random-walk rate) from the lag-1
//!    autocorrelation of the phase decimated by the averaging factor m,
//!    quadratic trend removed, differenced until ρ < 0.25 (Riley & Greenhall
//!    2004; allantools `autocorr_noise_id`). It needs 30 decimated points;
//!    with fewer (the longest τ), the α of the nearest shorter τ that could be
//!    identified is carried over ([`Interval::alpha_identified`] says which).
//!    Beyond 2¹⁶ decimated points only the first 2¹⁶ are read (see
//!    [`noise_alpha`]).
//! 2. **EDF** by Greenhall's algorithm (Greenhall & Riley 2003, "Uncertainty
//!    of stability variances based on finite differences"; allantools
//!    `edf_greenhall`), for the overlapping, non-overlapping and modified
//!    Allan variances. Where the algorithm has no case (α = +2 with
//!    fewer than d+1 strides of data) the simple SP 1065 Table 5 formula is
//!    used.
//! 3. **Interval**: σ·√(edf/χ²(p_hi, edf)) … σ·√(edf/χ²(p_lo, edf)), the
//!    1σ (68.27 %) two-sided interval (SP 1065 eq 45).

use serde::Serialize;
use std::f64::consts::LN_2;

/// Which variance the EDF is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimator {
    /// Overlapping (stride 1) rather than non-overlapping (stride m).
    pub overlapping: bool,
    /// The modified variance (phase averaged over m samples).
    pub modified: bool,
}

/// A confidence interval and how it was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end (same unit as the deviation).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Equivalent degrees of freedom.
    pub edf: f64,
    /// Noise exponent α used (+2 … −2).
    pub alpha: i32,
    /// Whether α was identified at this τ (false: carried from a shorter τ).
    pub alpha_identified: bool,
}

/// Most decimated points the noise identification reads.
pub const NOISE_ID_MAX_POINTS: usize = 1 << 16;

/// The 1σ two-sided confidence level, erf(1/√2).
pub const ONE_SIGMA: f64 = 0.682_689_492_137_085_9;

/// Lag-1 autocorrelation noise identification of phase `x` at averaging
/// factor `m` (allantools `autocorr_noise_id`, `dmax = 2`). `None` when the
/// decimated series has fewer than 30 points.
///
/// The decimated series x[::m] (its first [`NOISE_ID_MAX_POINTS`]) is
/// copied out when m > 1; then one pass for the quadratic trend, one for
/// the residual, and one for the lag-1 autocorrelations of the residual and
/// of its first and second differences at once (each about its own mean,
/// as Riley 2004 eq 2). The sums run in [`ID_LANES`] independent lanes
/// (vectorised; the same terms in another grouping than one running sum).
pub fn noise_alpha(x: &[f64], m: usize) -> Option<i32> {
    let m = m.max(1);
    let n = x.len().div_ceil(m);
    if n < 30 {
        return None;
    }
    // At most the first 2¹⁶ decimated points: ρ's standard error is then
    // ≤ 1/√65536 ≈ 0.004, far inside the 0.25 spacing of the decision
    // levels; below that length (every test against allantools) the
    // series is allantools' own.
    let n = n.min(NOISE_ID_MAX_POINTS);
    let decimated: Vec<f64>;
    let v = if m == 1 {
        &x[..n]
    } else {
        decimated = x.iter().step_by(m).take(n).copied().collect();
        &decimated[..]
    };
    use super::octave::Isa;
    match super::octave::isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx512 only after detecting avx512f, avx2 and fma.
        Isa::Avx512 => unsafe { alpha_avx512(v) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx2 only after detecting avx2 and fma.
        Isa::Avx2 => unsafe { alpha_avx2(v) },
        Isa::Portable => alpha_of(v),
    }
}

/// [`alpha_of`] compiled for AVX-512 (the lanes in one register; no
/// contraction into FMA, so the same numbers as the portable build).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn alpha_avx512(v: &[f64]) -> Option<i32> {
    alpha_of(v)
}

/// [`alpha_of`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn alpha_avx2(v: &[f64]) -> Option<i32> {
    alpha_of(v)
}

/// The identification of a series `v` (≥ 30 points): trend, residual,
/// autocorrelations, decision.
#[inline(always)]
fn alpha_of(v: &[f64]) -> Option<i32> {
    let (b0, b1, b2, c, s2) = quadratic_fit(v);
    let resid: Vec<f64> = v
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let t = i as f64 - c;
            x - b0 - b1 * t - b2 * (t * t - s2)
        })
        .collect();
    for (d, a) in lag1_of_differences(&resid).iter().enumerate() {
        let rho = {
            let r = a.value();
            r / (1.0 + r)
        };
        if rho < 0.25 || d >= 2 {
            let alpha = -(2.0 * rho).round() as i32 - 2 * d as i32 + 2;
            // Greenhall's EDF needs α + 2d > 1 for the Allan variance (d = 2).
            return Some(alpha.clamp(-2, 2));
        }
    }
    None
}

/// Independent lanes of the noise identification's sums.
const ID_LANES: usize = 8;

/// Sums for a lag-1 autocorrelation about the mean of a series.
#[derive(Clone, Copy, Default)]
struct Lag1 {
    n: f64,
    sum: f64,
    sum_sq: f64,
    sum_lag: f64,
    first: f64,
    last: f64,
}

impl Lag1 {
    /// Σ(x_i − μ)(x_{i+1} − μ) / Σ(x_i − μ)², expanded (the residuals have
    /// a mean near 0, so nothing cancels).
    fn value(&self) -> f64 {
        let mu = self.sum / self.n;
        let a = self.sum_lag - mu * ((self.sum - self.last) + (self.sum - self.first))
            + (self.n - 1.0) * mu * mu;
        let b = self.sum_sq - self.n * mu * mu;
        if b == 0.0 { 0.0 } else { a / b }
    }
}

/// Lanes of Σv, Σv², Σv·v_prev.
#[derive(Clone, Copy)]
struct LaneSums {
    sum: [f64; ID_LANES],
    sum_sq: [f64; ID_LANES],
    sum_lag: [f64; ID_LANES],
}

impl LaneSums {
    const ZERO: LaneSums = LaneSums {
        sum: [0.0; ID_LANES],
        sum_sq: [0.0; ID_LANES],
        sum_lag: [0.0; ID_LANES],
    };

    #[inline(always)]
    fn add(&mut self, l: usize, v: f64, prev: f64) {
        self.sum[l] += v;
        self.sum_sq[l] += v * v;
        self.sum_lag[l] += v * prev;
    }

    /// The lanes summed, plus the head's (sum, sum_sq, sum_lag).
    fn total(&self, head: (f64, f64, f64)) -> (f64, f64, f64) {
        let t = |a: &[f64; ID_LANES]| a.iter().sum::<f64>();
        (
            head.0 + t(&self.sum),
            head.1 + t(&self.sum_sq),
            head.2 + t(&self.sum_lag),
        )
    }
}

/// The lag-1 sums of r (n ≥ 4 values), of d_i = r_i − r_{i−1} (i ≥ 1) and
/// of dd_i = d_i − d_{i−1} (i ≥ 2). Positions 0–2 (where the differences
/// start) by hand, then i ≥ 3 where all three series have a value and a
/// predecessor: lanes over four shifted views of r, each d and dd formed
/// from the same two values wherever it appears.
#[inline(always)]
fn lag1_of_differences(r: &[f64]) -> [Lag1; 3] {
    let n = r.len();
    assert!(n >= 4, "{n} points: the noise identification needs ≥ 4");
    let (d1, d2) = (r[1] - r[0], r[2] - r[1]);
    let dd2 = d2 - d1;
    // Heads: (sum, sum_sq, sum_lag) over i ≤ 2 of each series.
    let head = [
        (
            r[0] + r[1] + r[2],
            r[0] * r[0] + r[1] * r[1] + r[2] * r[2],
            r[1] * r[0] + r[2] * r[1],
        ),
        (d1 + d2, d1 * d1 + d2 * d2, d2 * d1),
        (dd2, dd2 * dd2, 0.0),
    ];
    let mut acc = [LaneSums::ZERO; 3];
    let body = n - 3;
    let (r0, r1, r2, r3) = (&r[3..], &r[2..n - 1], &r[1..n - 2], &r[..n - 3]);
    let lanes = body - body % ID_LANES;
    let step = |acc: &mut [LaneSums; 3], l: usize, a: f64, b: f64, c: f64, d: f64| {
        let (e0, e1, e2) = (a - b, b - c, c - d);
        let (f0, f1) = (e0 - e1, e1 - e2);
        acc[0].add(l, a, b);
        acc[1].add(l, e0, e1);
        acc[2].add(l, f0, f1);
    };
    for (((a, b), c), d) in r0[..lanes]
        .chunks_exact(ID_LANES)
        .zip(r1[..lanes].chunks_exact(ID_LANES))
        .zip(r2[..lanes].chunks_exact(ID_LANES))
        .zip(r3[..lanes].chunks_exact(ID_LANES))
    {
        for l in 0..ID_LANES {
            step(&mut acc, l, a[l], b[l], c[l], d[l]);
        }
    }
    for i in lanes..body {
        step(&mut acc, 0, r0[i], r1[i], r2[i], r3[i]);
    }
    let last_d = r[n - 1] - r[n - 2];
    let last_dd = last_d - (r[n - 2] - r[n - 3]);
    let firsts = [r[0], d1, dd2];
    let lasts = [r[n - 1], last_d, last_dd];
    std::array::from_fn(|k| {
        let (sum, sum_sq, sum_lag) = acc[k].total(head[k]);
        Lag1 {
            n: (n - k) as f64,
            sum,
            sum_sq,
            sum_lag,
            first: firsts[k],
            last: lasts[k],
        }
    })
}

/// Least-squares quadratic in the index of `v`, in orthogonal polynomials
/// about the centre c: returns (b0, b1, b2, c, s2), the fit being
/// b0 + b1·t + b2·(t² − s2) with t = i − c (sums in [`ID_LANES`] lanes).
#[inline(always)]
fn quadratic_fit(v: &[f64]) -> (f64, f64, f64, f64, f64) {
    let n = v.len();
    let c = (n as f64 - 1.0) / 2.0;
    let s2 = (n as f64 * n as f64 - 1.0) / 12.0;
    let mut acc = [[0.0f64; ID_LANES]; 5];
    let term = |acc: &mut [[f64; ID_LANES]; 5], l: usize, i: usize, x: f64| {
        let t = i as f64 - c;
        let p2 = t * t - s2;
        acc[0][l] += x;
        acc[1][l] += x * t;
        acc[2][l] += t * t;
        acc[3][l] += x * p2;
        acc[4][l] += p2 * p2;
    };
    let lanes = n - n % ID_LANES;
    for (q, w) in v[..lanes].chunks_exact(ID_LANES).enumerate() {
        for (l, &x) in w.iter().enumerate() {
            term(&mut acc, l, q * ID_LANES + l, x);
        }
    }
    for (i, &x) in v.iter().enumerate().skip(lanes) {
        term(&mut acc, 0, i, x);
    }
    let [a0, a1, n1, a2, n2]: [f64; 5] = std::array::from_fn(|k| acc[k].iter().sum());
    let b0 = a0 / n as f64;
    let b1 = if n1 > 0.0 { a1 / n1 } else { 0.0 };
    let b2 = if n2 > 0.0 { a2 / n2 } else { 0.0 };
    (b0, b1, b2, c, s2)
}

/// Greenhall's EDF for a variance of difference order `d` (2: Allan) at
/// averaging factor `m` over `n` phase points with noise exponent `alpha`.
pub fn edf_greenhall(alpha: i32, d: i32, m: usize, n: usize, est: Estimator) -> f64 {
    let mf = m as f64;
    let f = if est.modified { 1.0 } else { mf };
    let s = if est.overlapping { mf } else { 1.0 };
    let df = d as f64;
    let l = mf / f + mf * df;
    let big_m = 1.0 + (s * (n as f64 - l) / mf).floor();
    let j = big_m.min((df + 1.0) * s);
    const J_MAX: f64 = 100.0;
    let r = big_m / s;
    let inv = if est.modified {
        if j <= J_MAX {
            basic_sum(j, big_m, s, 1.0, alpha, d) / (sz(0.0, 1.0, alpha, d).powi(2) * big_m)
        } else if r > df + 1.0 {
            let (a0, a1) = table1(alpha, d);
            (a0 - a1 / r) / r
        } else {
            let mp = J_MAX / r;
            basic_sum(J_MAX, J_MAX, mp, 1.0, alpha, d) / (sz(0.0, f, alpha, d).powi(2) * J_MAX)
        }
    } else if alpha <= 0 {
        if j <= J_MAX {
            let mp = if mf * (df + 1.0) <= J_MAX {
                mf
            } else {
                f64::INFINITY
            };
            basic_sum(j, big_m, s, mp, alpha, d) / (sz(0.0, mp, alpha, d).powi(2) * big_m)
        } else if r > df + 1.0 {
            let (a0, a1) = table2(alpha, d);
            (a0 - a1 / r) / r
        } else {
            let mp = J_MAX / r;
            basic_sum(J_MAX, J_MAX, mp, f64::INFINITY, alpha, d)
                / (sz(0.0, f64::INFINITY, alpha, d).powi(2) * J_MAX)
        }
    } else if alpha == 1 {
        if j <= J_MAX {
            basic_sum(j, big_m, s, mf, 1, d) / (sz(0.0, mf, 1, d).powi(2) * big_m)
        } else if r > df + 1.0 {
            let (a0, a1) = table2(alpha, d);
            let (b0, b1) = table3(d);
            (a0 - a1 / r) / ((b0 + b1 * mf.ln()).powi(2) * r)
        } else {
            let mp = J_MAX / r;
            let (b0, b1) = table3(d);
            basic_sum(J_MAX, J_MAX, mp, mp, 1, d) / ((b0 + b1 * mf.ln()).powi(2) * J_MAX)
        }
    } else {
        // α = +2, unmodified.
        if r.ceil() <= df {
            return edf_simple(n, m, alpha);
        }
        let a0 = binom(4 * d, 2 * d) / binom(2 * d, d).powi(2);
        let a1 = df / 2.0;
        (a0 - a1 / r) / big_m
    };
    1.0 / inv
}

fn binom(n: i32, k: i32) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Greenhall 2003 eq 10. Out of line: with `sz`, `sx` and `sw` inlined into
/// each of `edf_greenhall`'s call sites, that one function was 230 KB of
/// machine code (the largest in the binary, for a few calls per τ).
#[inline(never)]
fn basic_sum(j: f64, big_m: f64, s: f64, f: f64, alpha: i32, d: i32) -> f64 {
    let first = sz(0.0, f, alpha, d).powi(2);
    let second = (1.0 - j / big_m) * sz(j / s, f, alpha, d).powi(2);
    let mut third = 0.0;
    for jj in 1..(j as i64) {
        let jj = jj as f64;
        third += 2.0 * (1.0 - jj / big_m) * sz(jj / s, f, alpha, d).powi(2);
    }
    first + second + third
}

/// Greenhall 2003 eq 9 (only d = 2 is used here; d = 1 and 3 for completeness).
#[inline(always)]
fn sz(t: f64, f: f64, alpha: i32, d: i32) -> f64 {
    let x = |u: f64| sx(u, f, alpha);
    match d {
        1 => 2.0 * x(t) - x(t - 1.0) - x(t + 1.0),
        2 => 6.0 * x(t) - 4.0 * x(t - 1.0) - 4.0 * x(t + 1.0) + x(t - 2.0) + x(t + 2.0),
        _ => {
            20.0 * x(t) - 15.0 * x(t - 1.0) - 15.0 * x(t + 1.0)
                + 6.0 * x(t - 2.0)
                + 6.0 * x(t + 2.0)
                - x(t - 3.0)
                - x(t + 3.0)
        }
    }
}

/// Greenhall 2003 eq 8.
#[inline(always)]
fn sx(t: f64, f: f64, alpha: i32) -> f64 {
    if f.is_infinite() {
        return sw(t, alpha + 2);
    }
    f * f * (2.0 * sw(t, alpha) - sw(t - 1.0 / f, alpha) - sw(t + 1.0 / f, alpha))
}

/// Greenhall 2003 eq 7.
#[inline(always)]
fn sw(t: f64, alpha: i32) -> f64 {
    let a = t.abs();
    let tlog = |p: i32| if t == 0.0 { 0.0 } else { t.powi(p) * a.ln() };
    match alpha {
        2 => -a,
        1 => tlog(2),
        0 => a.powi(3),
        -1 => tlog(4),
        -2 => a.powi(5),
        -3 => tlog(6),
        _ => a.powi(7),
    }
}

fn table1(alpha: i32, d: i32) -> (f64, f64) {
    const T: [[(f64, f64); 3]; 7] = [
        [
            (2.0 / 3.0, 1.0 / 3.0),
            (7.0 / 9.0, 1.0 / 2.0),
            (22.0 / 25.0, 2.0 / 3.0),
        ],
        [(0.840, 0.345), (0.997, 0.616), (1.141, 0.843)],
        [(1.079, 0.368), (1.033, 0.607), (1.184, 0.848)],
        [(-1.0, -1.0), (1.048, 0.534), (1.180, 0.816)],
        [(-1.0, -1.0), (1.302, 0.535), (1.175, 0.777)],
        [(-1.0, -1.0), (-1.0, -1.0), (1.194, 0.703)],
        [(-1.0, -1.0), (-1.0, -1.0), (1.489, 0.702)],
    ];
    T[(2 - alpha) as usize][(d - 1) as usize]
}

fn table2(alpha: i32, d: i32) -> (f64, f64) {
    const T: [[(f64, f64); 3]; 7] = [
        [
            (3.0 / 2.0, 1.0 / 2.0),
            (35.0 / 18.0, 1.0),
            (231.0 / 100.0, 3.0 / 2.0),
        ],
        [(78.6, 25.2), (790.0, 410.0), (9950.0, 6520.0)],
        [
            (2.0 / 3.0, 1.0 / 6.0),
            (2.0 / 3.0, 1.0 / 3.0),
            (7.0 / 9.0, 1.0 / 2.0),
        ],
        [(-1.0, -1.0), (0.852, 0.375), (0.997, 0.617)],
        [(-1.0, -1.0), (1.079, 0.368), (1.033, 0.607)],
        [(-1.0, -1.0), (-1.0, -1.0), (1.053, 0.553)],
        [(-1.0, -1.0), (-1.0, -1.0), (1.302, 0.535)],
    ];
    T[(2 - alpha) as usize][(d - 1) as usize]
}

fn table3(d: i32) -> (f64, f64) {
    [(6.0, 4.0), (15.23, 12.0), (47.8, 40.0)][(d - 1) as usize]
}

/// SP 1065 Table 5: the simple EDF approximations (Stein 1985).
pub fn edf_simple(n: usize, m: usize, alpha: i32) -> f64 {
    let (n, m) = (n as f64, m as f64);
    match alpha {
        2 => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
        1 => {
            let a = (n - 1.0) / (2.0 * m);
            let b = (2.0 * m + 1.0) * (n - 1.0) / 4.0;
            (a.ln() * b.ln()).sqrt().exp()
        }
        0 => {
            (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n)
                * (4.0 * m * m / (4.0 * m * m + 5.0))
        }
        -1 if m == 1.0 => 2.0 * (n - 2.0) / (2.3 * n - 4.9),
        -1 => 5.0 * n * n / (4.0 * m * (n + 3.0 * m)),
        _ => {
            (n - 2.0) / (m * (n - 3.0).powi(2))
                * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
        }
    }
}

/// The `ci`-level two-sided interval of a deviation `dev` with `edf`
/// degrees of freedom (allantools `confidence_interval`, SP 1065 eq 45).
///
/// At the 1σ level ([`ONE_SIGMA`], what `spinoff allan` reports) and
/// 1 ≤ edf ≤ 10⁶ the two χ² quantiles come from [`Chi2Table`] (relative
/// error of each end ≤ [`CHI2_TABLE_REL_ERR`]); otherwise from
/// [`chi2_ppf`].
pub fn interval(dev: f64, edf: f64, ci: f64) -> (f64, f64) {
    if ci == ONE_SIGMA
        && let Some((f_lo, f_hi)) = Chi2Table::get().factors(edf)
    {
        return (dev * f_lo, dev * f_hi);
    }
    interval_exact(dev, edf, ci)
}

/// [`interval`] with both quantiles from [`chi2_ppf`].
pub fn interval_exact(dev: f64, edf: f64, ci: f64) -> (f64, f64) {
    let p_lo = ci.min(1.0 - ci) / 2.0;
    let p_hi = 1.0 - p_lo;
    let chi_lo = chi2_ppf(p_lo, edf);
    let chi_hi = chi2_ppf(p_hi, edf);
    (dev * (edf / chi_hi).sqrt(), dev * (edf / chi_lo).sqrt())
}

/// Bound on the relative error of each end of a 1σ interval read from
/// [`Chi2Table`] instead of two [`chi2_ppf`] calls (each Newton step of
/// which sums an incomplete-gamma series: at 5·10⁴ τ of `--taus all` they
/// were half the time). Four-point Lagrange interpolation at spacing
/// h = 1/32 in u = ln k errs by ≤ h⁴·max|q⁗|/24·(9/16) on q = ln(χ²/k);
/// measured on 2·10⁴ random k in [1, 10⁶] against scipy's quantiles the
/// worst |Δq| was 8.8·10⁻⁸, i.e. 4.4·10⁻⁸ on √(k/χ²); the stated bound is
/// twice that, and `chi2_table_matches_the_quantiles` holds it.
pub const CHI2_TABLE_REL_ERR: f64 = 1e-7;

/// q(u) = ln(χ²_p(e^u)/e^u) for the two 1σ quantiles p, tabulated at
/// u = j/32 for u ∈ [−1/32, ln 10⁶ + 2/32] (446 nodes, built once per
/// process from [`chi2_ppf`]: ~900 quantiles), read by cubic (four-point
/// Lagrange) interpolation.
pub struct Chi2Table {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

const CHI2_TABLE_STEP: f64 = 1.0 / 32.0;
const CHI2_TABLE_K_MAX: f64 = 1e6;

impl Chi2Table {
    /// The process's table.
    pub fn get() -> &'static Chi2Table {
        static TABLE: std::sync::OnceLock<Chi2Table> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let p_lo = (1.0 - ONE_SIGMA) / 2.0;
            let nodes = (CHI2_TABLE_K_MAX.ln() / CHI2_TABLE_STEP).ceil() as usize + 4;
            let q = |p: f64, j: usize| {
                let k = ((j as f64 - 1.0) * CHI2_TABLE_STEP).exp();
                (chi2_ppf(p, k) / k).ln()
            };
            Chi2Table {
                lo: (0..nodes).map(|j| q(p_lo, j)).collect(),
                hi: (0..nodes).map(|j| q(1.0 - p_lo, j)).collect(),
            }
        })
    }

    /// (√(k/χ²_hi), √(k/χ²_lo)): the factors of the deviation giving the
    /// interval's lower and upper end; `None` outside 1 ≤ k ≤ 10⁶.
    pub fn factors(&self, k: f64) -> Option<(f64, f64)> {
        if !(1.0..=CHI2_TABLE_K_MAX).contains(&k) {
            return None;
        }
        let u = k.ln() / CHI2_TABLE_STEP;
        let j = (u.floor() as usize).min(self.lo.len() - 4);
        let s = u - j as f64;
        // Nodes j−1 … j+2 sit at indices j … j+3 (index = node + 1).
        let w = [
            -s * (s - 1.0) * (s - 2.0) / 6.0,
            (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0,
            -(s + 1.0) * s * (s - 2.0) / 2.0,
            (s + 1.0) * s * (s - 1.0) / 6.0,
        ];
        let at = |t: &[f64]| (0..4).map(|i| w[i] * t[j + i]).sum::<f64>();
        Some(((-0.5 * at(&self.hi)).exp(), (-0.5 * at(&self.lo)).exp()))
    }
}

/// The χ² quantile: x with P(χ²_k ≤ x) = p, for real k > 0 (0 at p ≤ 0,
/// ∞ at p ≥ 1, NaN for a NaN argument or k ≤ 0).
///
/// Safeguarded Newton from the Wilson–Hilferty start, on the logarithm of
/// the tail that p is in: ln P(k/2, x/2) − ln p in u = ln x below the
/// median (for small x, P ∝ x^(k/2): linear in u), ln Q(k/2, x/2) − ln(1−p)
/// in x above it (Q ∝ x^(k/2−1) e^(−x/2): nearly linear in x), Q from its
/// own continued fraction so that the upper tail keeps its relative
/// accuracy. Every evaluation narrows a bracket [lo, hi] of the root (the
/// CDF is increasing), and a step that would leave the bracket, or is not
/// finite, is replaced by bisection (geometric where both ends are
/// positive and finite, else a factor 4 towards the open end): the result
/// is always inside the bracket, so quantiles are monotone in p and the
/// two ends of an interval never cross. Stops when a step is ≤ 4ε
/// relative, or the bracket is that narrow.
pub fn chi2_ppf(p: f64, k: f64) -> f64 {
    if p.is_nan() || k.is_nan() || k <= 0.0 {
        return f64::NAN;
    }
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    let a = k / 2.0;
    let lg = ln_gamma(a);
    let lower = p <= 0.5;
    let target = if lower { p.ln() } else { (1.0 - p).ln() };
    // ln of the density of χ²_k at x, d/dx P(a, x/2) = (x/2)^(a−1) e^(−x/2) / (2Γ(a)).
    let ln_dens = |x: f64| (a - 1.0) * (x / 2.0).ln() - x / 2.0 - lg - LN_2;
    // The residual h and its derivative in the variable Newton steps in
    // (u = ln x below the median, x above it).
    let residual = |x: f64| -> (f64, f64) {
        let (pl, ql) = ln_gamma_pq(a, x / 2.0, lg);
        if lower {
            (pl - target, (ln_dens(x) + x.ln() - pl).exp())
        } else {
            (ql - target, -(ln_dens(x) - ql).exp())
        }
    };
    let z = normal_ppf(p);
    let h = 2.0 / (9.0 * k);
    let wh = k * (1.0 - h + z * h.sqrt()).powi(3);
    let mut x = if wh.is_finite() && wh > 0.0 {
        wh
    } else {
        // Wilson–Hilferty fails only deep in the lower tail at small k,
        // where P(a, y) ≈ y^a / Γ(a+1): x = 2 (p Γ(a+1))^(1/a).
        2.0 * ((p.ln() + ln_gamma(a + 1.0)) / a).exp()
    };
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for _ in 0..200 {
        let (f, df) = residual(x);
        if f == 0.0 {
            return x;
        }
        // h increases with x below the median and decreases above it.
        if (f < 0.0) == lower {
            lo = x;
        } else {
            hi = x;
        }
        let newton = if lower {
            x * (-f / df).exp()
        } else {
            x - f / df
        };
        let next = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else if lo > 0.0 && hi.is_finite() {
            (lo * hi).sqrt()
        } else if hi.is_finite() {
            hi / 4.0
        } else {
            lo * 4.0
        };
        let done = (next - x).abs() <= 4.0 * f64::EPSILON * x
            || (hi.is_finite() && hi - lo <= 4.0 * f64::EPSILON * hi);
        x = next;
        if done {
            break;
        }
    }
    x
}

/// The standard normal quantile (Acklam's rational approximation refined by
/// one Halley step on erfc; |error| < 1e-14).
#[allow(clippy::excessive_precision)] // Acklam's coefficients as published
pub fn normal_ppf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let q = p.min(1.0 - p);
    let mut x = if q < 0.02425 {
        let r = (-2.0 * q.ln()).sqrt();
        -(((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    } else {
        let u = q - 0.5;
        let r = u * u;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * u
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley refinement: Φ(x) = erfc(−x/√2)/2.
    let e = 0.5 * erfc(-x / std::f64::consts::SQRT_2) - q;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x -= u / (1.0 + x * u / 2.0);
    if p > 0.5 { -x } else { x }
}

/// Complementary error function: erfc(x) = Q(1/2, x²) for x ≥ 0, from the
/// continued fraction in the tail (relative accuracy kept there).
fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        2.0 - erfc(-x)
    } else {
        // ln Γ(1/2) = ln √π.
        const LN_SQRT_PI: f64 = 0.572_364_942_924_700_1;
        ln_gamma_pq(0.5, x * x, LN_SQRT_PI).1.exp()
    }
}

/// ln Γ(x), Lanczos (g = 7, n = 9), relative error ~1e-15.
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised lower incomplete gamma function P(a, x).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    ln_gamma_pq(a, x, ln_gamma(a)).0.exp()
}

/// (ln P(a, x), ln Q(a, x)), Q = 1 − P, given lg = ln Γ(a): the series
/// below x < a + 1 gives P, the Lentz continued fraction above gives Q
/// (Numerical Recipes §6.2), each to a few ε relative, and the other is
/// formed as ln(1 − ·) of it (`ln_1p`, no cancellation where it is small).
pub fn ln_gamma_pq(a: f64, x: f64, lg: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (f64::NEG_INFINITY, 0.0);
    }
    if x.is_infinite() {
        return (0.0, f64::NEG_INFINITY);
    }
    if x < a + 1.0 {
        let mut sum = 1.0 / a;
        let mut term = sum;
        let mut ap = a;
        for _ in 0..100_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        let lp = sum.ln() - x + a * x.ln() - lg;
        (lp, (-lp.exp()).ln_1p())
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        let lq = -x + a * x.ln() - lg + h.ln();
        ((-lq.exp()).ln_1p(), lq)
    }
}

/// ln 2, re-exported for the fit's flicker floor (σ² = 2 ln 2 · h₋₁).
pub const LN2: f64 = LN_2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles_match_tables() {
        // scipy.stats.chi2.ppf values, printed to 13 digits.
        let (lo, hi) = (0.158_655_253_931_457_07, 0.841_344_746_068_542_9);
        let cases = [
            (lo, 1.0, 4.006_950_463_364e-2),
            (hi, 1.0, 1.986_996_713_316),
            (lo, 10.0, 5.680_617_711_186),
            (hi, 10.0, 14.325_506_344_52),
            (hi, 1000.0, 1_044.706_481_301),
            (lo, 2.5, 0.574_258_103_494_8),
            (hi, 37.3, 45.860_643_909_43),
            (lo, 50_000.0, 49_683.774_342_76),
        ];
        for (p, k, want) in cases {
            let got = chi2_ppf(p, k);
            // 13 printed digits (the solver stops at 4ε relative on x):
            // 1e-10 relative on x is what a CI (used to 1 %) could ever need.
            assert!(
                ((got - want) / want).abs() < 1e-10,
                "chi2_ppf({p}, {k}) = {got}, want {want}"
            );
        }
    }

    /// The 1σ interval from the table against the two quantiles it
    /// replaces, at 6000 k log-spaced over [1, 10⁶] (off the nodes: the
    /// grid step is not a multiple of the table's) and at both ends: each
    /// end within the stated bound ([`CHI2_TABLE_REL_ERR`]; `chi2_ppf`
    /// itself is good to ~1e-12, see `chi2_quantiles_match_tables`).
    #[test]
    fn chi2_table_matches_the_quantiles() {
        let t = Chi2Table::get();
        let n = 6000;
        let mut worst = 0.0f64;
        for i in 0..=n {
            let k = (i as f64 / n as f64 * CHI2_TABLE_K_MAX.ln()).exp();
            let k = k.clamp(1.0, CHI2_TABLE_K_MAX);
            let (lo, hi) = t.factors(k).expect("inside the table");
            let (want_lo, want_hi) = interval_exact(1.0, k, ONE_SIGMA);
            for (got, want) in [(lo, want_lo), (hi, want_hi)] {
                worst = worst.max(((got - want) / want).abs());
            }
        }
        eprintln!("χ² table: worst relative error {worst:.1e}");
        assert!(worst < CHI2_TABLE_REL_ERR, "worst relative error {worst:e}");
        assert!(t.factors(0.5).is_none() && t.factors(2e6).is_none());
        // Outside the table `interval` is the exact one.
        assert_eq!(
            interval(2.0, 0.5, ONE_SIGMA),
            interval_exact(2.0, 0.5, ONE_SIGMA)
        );
    }

    /// The quantile at the extremes the old Newton lost (its step ran off
    /// in the upper tail: `interval(σ, 722.5, 0.9973)` came back with its
    /// ends crossed), against mpmath (40 digits: findroot on its
    /// regularised incomplete gamma), printed to 17 digits. (scipy's
    /// chi2.ppf is 4.7e-12 off at k = 10⁶, p = 10⁻⁶.) Our error is that of
    /// ln P: its terms (a·ln(x/2) ≈ 7·10⁶ at k = 10⁶) carry ~1.5e-9
    /// absolute, divided by the tail's log-slope x·f/P ≥ 3·10³ there: 5e-13
    /// relative on x, less at smaller k; 1e-12 holds it and fails a bracket
    /// end returned early (≥ 1e-9 off).
    #[test]
    #[allow(clippy::excessive_precision)] // mpmath's 17 digits as printed
    fn chi2_quantiles_match_mpmath_in_the_tails() {
        let cases = [
            (0.00135, 722.5, 6.137_750_707_395_961_6e2),
            (0.99865, 722.5, 8.418_874_450_342_863_7e2),
            (1e-6, 1.0, 1.570_796_326_795_718_9e-12),
            (1.0 - 1e-6, 1.0, 2.392_812_697_687_946_9e1),
            (1e-6, 1e6, 9.932_920_337_373_913e5),
            (1.0 - 1e-6, 1e6, 1.006_736_759_636_282_3e6),
            (1e-6, 0.5, 1.349_939_578_622_345_8e-24),
            (0.5, 3.0, 2.365_973_884_375_338_3),
        ];
        for (p, k, want) in cases {
            let got = chi2_ppf(p, k);
            assert!(
                ((got - want) / want).abs() < 1e-12,
                "chi2_ppf({p}, {k}) = {got:e}, mpmath {want:e}"
            );
        }
        let (lo, hi) = interval(1.0, 722.5, 0.9973);
        assert!(lo < 1.0 && 1.0 < hi, "({lo}, {hi})");
    }

    /// Over edf 0.5 and 1…10⁶ (log-spaced, plus the values above) and
    /// p 10⁻⁶…1 − 10⁻⁶: every quantile is finite and positive, strictly
    /// increasing in p, and inverts the CDF: the tail t = min(p, 1 − p) it
    /// was solved in, evaluated at the returned x, is t to within
    /// - the resolution of x: the stop rule leaves ≤ 4ε relative on x, which
    ///   moves the tail by x·f(x)/t · 4ε relative (f the density); 8ε taken;
    /// - the tail's own evaluation: ln t is −x/2 + a·ln(x/2) − ln Γ(a) + ln S
    ///   (a = k/2, S the series or continued fraction), each term rounded to
    ///   ε of its size and S summed over ≤ 100 + 20√a terms of ε each:
    ///   16ε·(1 + x/2 + a|ln(x/2)| + |ln Γ(a)| + 100 + 20√a).
    ///
    /// And every interval at these edf and levels has lo < hi.
    #[test]
    fn chi2_quantiles_invert_the_cdf_over_a_grid() {
        let mut ks: Vec<f64> = vec![0.5, 2.5, 37.3, 722.5];
        ks.extend((0..=36).map(|i| 10f64.powf(i as f64 / 6.0)));
        let ps = [
            1e-6,
            1e-5,
            1e-4,
            1e-3,
            0.00135,
            0.01,
            0.05,
            0.158_655_253_931_457,
            0.3,
            0.5,
            0.7,
            0.841_344_746_068_543,
            0.95,
            0.99,
            0.99865,
            0.999,
            0.9999,
            1.0 - 1e-5,
            1.0 - 1e-6,
        ];
        let eps = f64::EPSILON;
        let mut worst = 0.0f64;
        for &k in &ks {
            let a = k / 2.0;
            let lg = ln_gamma(a);
            let mut last = 0.0;
            for &p in &ps {
                let x = chi2_ppf(p, k);
                assert!(x.is_finite() && x > 0.0, "chi2_ppf({p}, {k}) = {x}");
                assert!(x > last, "not increasing at k = {k}, p = {p}: {x} ≤ {last}");
                last = x;
                let (lp, lq) = ln_gamma_pq(a, x / 2.0, lg);
                let (t, got) = if p <= 0.5 {
                    (p, lp.exp())
                } else {
                    (1.0 - p, lq.exp())
                };
                let y = x / 2.0;
                let dens = ((a - 1.0) * y.ln() - y - lg).exp() / 2.0;
                let tol = 8.0 * eps * x * dens / t
                    + 16.0
                        * eps
                        * (1.0 + y + a * y.ln().abs() + lg.abs() + 100.0 + 20.0 * a.sqrt());
                let err = ((got - t) / t).abs();
                worst = worst.max(err / tol);
                assert!(
                    err <= tol,
                    "k = {k}, p = {p}: tail {got:e} vs {t:e} (tol {tol:e})"
                );
            }
            for ci in [0.1, 0.5, ONE_SIGMA, 0.9, 0.95, 0.9973, 0.999_999] {
                let (lo, hi) = interval(1.0, k, ci);
                assert!(
                    0.0 < lo && lo < hi && hi.is_finite(),
                    "k = {k}, ci = {ci}: ({lo}, {hi})"
                );
            }
        }
        eprintln!("χ² quantiles: worst error / tolerance {worst:.2}");
    }

    #[test]
    fn normal_quantile_of_one_sigma() {
        let p = (1.0 - ONE_SIGMA) / 2.0;
        assert!((normal_ppf(p) + 1.0).abs() < 1e-13, "{}", normal_ppf(p));
    }
}
