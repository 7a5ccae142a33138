//! Honest uncertainties: the per-revolution 1σ of the fit, the orientation
//! change integrated from the frame rate, and the standard error of a mean
//! over correlated revolutions (METHOD §7, §9).
//!
//! # Per-revolution σ: the noise model
//! The σ of a revolution's C and S assumes **angle random walk** (white rate
//! noise of density N, the dominant noise of every gyro over one
//! revolution). Under ARW, y = D/4 at window starts `i` and `j` has the
//! covariance `N²Δt·g(|i − j|)/16` with `g(m) = 2h − 3m` for `m ≤ h`,
//! `m − 2h` for `h ≤ m ≤ 2h`, 0 beyond (D is a second difference of a
//! Brownian angle). From it, exactly for each revolution's geometry:
//! `Var C`, `Var S` of the least-squares weights, the expected residual
//! `E[r²]`, and the correlation of neighbouring revolutions (they share
//! half their data). For a complete revolution `σ(C) = 0.178·N·√T`,
//! `σ(S) = 0.210·N·√T` (S's weights peak mid-revolution, where the two
//! lags' windows overlap least; METHOD §7 gives 0.178 for both), and
//! `σ(C) = 1.137·r` (r the fit residual); ρ(C_k, C_k+1) = 0.30.
//!
//! N² is estimated from the residuals themselves — each valid revolution's
//! `r²/E[r²]`, pooled over it and its [`POOL`] neighbours on either side
//! (one revolution's residual has only a few degrees of freedom: y is
//! smooth over a revolution) — and scaled to each revolution's own
//! `Var C`, `Var S`. Where white angle noise (quantisation, readout)
//! dominates instead, this σ is conservative: the same residual then means
//! a smaller σ (×0.27 at 50 samples per revolution, ×0.04 at 2000).
//!
//! The pooled N² is itself an estimate: one revolution's residual has only
//! ν ≈ 4.2 degrees of freedom under ARW, the ±8 pool (neighbours share
//! data) ν ≈ 49 ([`ResidualDof`]), so `error/σ` is Student-t rather than
//! normal, and `± σ` covered 67.0–68.4 % instead of 68.27 % (issue 11,
//! `tests/method/coverage.rs`: mean |error|/σ 0.81 against 0.798). The σ
//! is therefore multiplied by [`t_factor`] of the pool's ν (1.010 for a
//! full pool, 1.13 for a lone revolution): 67.6–68.9 % since. White angle noise cannot be
//! told from ARW by the statistics the backends keep (no lag products of
//! y), so where it is large the σ stays conservative: with the TA4265's
//! assumed 1 µrad quantum (7.5 % of the residual's variance) up to 3.7 %
//! high.
//!
//! # Orientation change (attitude)
//! `attitude(k) = Σ_{j ≤ k} Ω(j)·T` over the revolutions since the first
//! valid one: the frame's rotation from `mid_s − T/2` of the first valid
//! revolution to `mid_s + T/2` of revolution k (each revolution's estimate
//! is the mean rate over its windows, centred at `mid_s`). An invalid or
//! missing revolution is bridged with the mean rate of the nearest valid
//! revolutions before and after it, and every row from the first bridge on
//! is flagged (`attitude_bridged`). Its σ adds the revolutions' variances
//! and the ARW covariance of neighbours: it random-walks.
//!
//! # Standard error of a mean
//! [`mean_sem`]: non-overlapping batch means over ⌊√K⌋ batches of ⌊√K⌋
//! revolutions (robust to the correlation of neighbours and to slow drifts
//! longer than a revolution), and for fewer than 25 values the lag-1
//! autocorrelation correction `std/√K·√(1 + 2ρ₁)`. Never `std/√K` alone.
//!
//! Both are read as a 1σ interval (the summary's `mean ± sem`, the north
//! finding's σ), and two small-sample effects made that interval cover the
//! truth in only 63–66 % of runs instead of 68.3 % (issue 11, measured by
//! `tests/method/coverage.rs` over 1000 seeded runs of 40 revolutions, and
//! 400 of 60):
//! - **Few degrees of freedom.** The variance of B batch means is itself
//!   estimated with ν = B − 1 degrees of freedom (5 to 7 for these runs),
//!   so `(mean − truth)/sem` follows Student's t with ν, not a normal:
//!   P(|t₅| ≤ 1) = 0.637. The estimate is therefore multiplied by the t
//!   quantile at Φ(1) = 0.8413 ([`t_factor`]: 1.111 for ν = 5, 1.077 for
//!   ν = 7, → 1 as ν grows), so that `± sem` is a 68.27 % interval. The
//!   lag-1 form (ν = K − 1) gets the same factor.
//! - **Correlation across batch edges.** Neighbouring revolutions
//!   correlate (ρ₁ = 0.30 under ARW), so a batch of b values has the
//!   variance `σ²/b·(1 + 2ρ₁(b − 1)/b)` while the mean of all K has
//!   `σ²/K·(1 + 2ρ₁(K − 1)/K)`: batches of b = 6 see 5 % too little
//!   variance, and consecutive batch means correlate by
//!   `r = ρ₁/(b + 2ρ₁(b − 1))`, which lowers their sample variance by a
//!   further `1 − 2r/B`. Both are undone with the values' own lag-1
//!   autocorrelation ρ̂₁ (clamped to [0, 1]), i.e. assuming the lag-1-only
//!   correlation of ARW-dominated revolutions (METHOD §7); for a slower
//!   correlation (drifting columns) the same factor still moves the
//!   estimate the right way, up, by at most 8 % (ρ̂₁ = 1, 5 batches).

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use crate::earth::RAD_S_TO_DEG_H;
use crate::plan::{Plan, Revolution};
use crate::solve::RevolutionRow;

mod stream;
pub use stream::{AttitudeStream, GyroStream};

/// Revolutions on either side whose residuals are pooled with a revolution's own.
pub const POOL: usize = 8;

/// Window starts above which the ARW kernel is evaluated on a scaled grid
/// (its results converge like 1/n²: at 256 they are within 3·10⁻⁴ of the limit).
const MAX_EXACT: usize = 256;

/// Entries a [`Memo`] holds before it starts afresh (a batch sees a few
/// samples-per-revolution values, each with a handful of partial-revolution
/// offsets; this bounds the memory of a long run over varied recordings).
const MEMO_CAPACITY: usize = 4096;

/// A process-wide memo of a pure function of the revolution geometry.
///
/// The kernels below cost O(m²) with m up to [`MAX_EXACT`] (≈ 1 ms per gyro
/// for ResidualDof), a fixed cost per gyro whatever the recording's length:
/// for a batch over many small recordings it was most of the time (issue 14:
/// 60 % of `spinoff batch` over 100 ten-minute recordings). Every recording
/// of an archive shares its rig's samples per revolution, so each value is
/// computed once per process. The value is the function's, bit for bit: the
/// key is the arguments' exact bits, and the computation runs outside the
/// lock (two threads may both compute a missing value; they get the same).
struct Memo<V>(OnceLock<Mutex<HashMap<[u64; 3], V>>>);

impl<V: Copy> Memo<V> {
    const fn new() -> Memo<V> {
        Memo(OnceLock::new())
    }

    fn get(&self, key: [u64; 3], compute: impl FnOnce() -> V) -> V {
        let map = self.0.get_or_init(|| Mutex::new(HashMap::new()));
        // (a panic elsewhere while holding the lock leaves a valid map)
        let lock = || map.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(v) = lock().get(&key) {
            return *v;
        }
        let v = compute();
        let mut m = lock();
        if m.len() >= MEMO_CAPACITY {
            m.clear();
        }
        m.insert(key, v);
        v
    }
}

static FIT_NOISE: Memo<FitNoise> = Memo::new();
static NEIGHBOUR_CORRELATION: Memo<f64> = Memo::new();
static RESIDUAL_DOF: Memo<ResidualDof> = Memo::new();

/// The ARW noise of one revolution's fit, per unit `N²·Δt` (N in rad/√s,
/// Δt the sample interval).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitNoise {
    /// `Var C`.
    pub var_c: f64,
    /// `Var S`.
    pub var_s: f64,
    /// The expected mean square residual `E[r²]`.
    pub residual2: f64,
}

/// The ARW kernel `g(m)` of D between window starts `m` apart (lag `h` in
/// samples, fractional allowed), in units of `N²Δt`.
fn kernel(m: f64, h: f64) -> f64 {
    if m <= h {
        2.0 * h - 3.0 * m
    } else if m <= 2.0 * h {
        m - 2.0 * h
    } else {
        0.0
    }
}

/// The least-squares weights `(a_C, a_S)` of `m` window starts at phases
/// `φ_i = ω·(i + offset)`.
fn weights(m: usize, omega: f64, offset: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut cc, mut ss, mut cs) = (0.0, 0.0, 0.0);
    let trig: Vec<(f64, f64)> = (0..m)
        .map(|i| {
            let (s, c) = (omega * (i as f64 + offset)).sin_cos();
            cc += c * c;
            ss += s * s;
            cs += c * s;
            (c, s)
        })
        .collect();
    let det = cc * ss - cs * cs;
    trig.iter()
        .map(|&(c, s)| ((ss * c - cs * s) / det, (cc * s - cs * c) / det))
        .unzip()
}

/// [`FitNoise`] of `m` window starts of a revolution of `n` samples whose
/// first window start is `offset` samples after its phase 0 (memoised:
/// [`Memo`]).
pub fn fit_noise(m: usize, n: f64, offset: f64) -> FitNoise {
    FIT_NOISE.get([m as u64, n.to_bits(), offset.to_bits()], || {
        fit_noise_exact(m, n, offset)
    })
}

fn fit_noise_exact(m: usize, n: f64, offset: f64) -> FitNoise {
    if m > MAX_EXACT {
        // Same phase coverage on a coarser grid; the kernel scales with the
        // lag, so per unit N²·Δt the variances scale with n/n'.
        let scale = m as f64 / MAX_EXACT as f64;
        let f = fit_noise(MAX_EXACT, n / scale, offset / scale);
        return FitNoise {
            var_c: f.var_c * scale,
            var_s: f.var_s * scale,
            residual2: f.residual2 * scale,
        };
    }
    let h = n / 2.0;
    let omega = std::f64::consts::TAU / n;
    let (a_c, a_s) = weights(m, omega, offset);
    // g·a for both weight vectors (y's covariance is g/16).
    // The kernel depends on |i − j| only: tabulated once (the same values:
    // `|i − j|` is an exact integer either way).
    let table: Vec<f64> = (0..m).map(|d| kernel(d as f64, h) / 16.0).collect();
    let g = |i: usize, j: usize| table[i.abs_diff(j)];
    let (mut gc, mut gs) = (vec![0.0; m], vec![0.0; m]);
    for i in 0..m {
        for j in 0..m {
            let k = g(i, j);
            gc[i] += k * a_c[j];
            gs[i] += k * a_s[j];
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let var_c = dot(&a_c, &gc);
    let var_s = dot(&a_s, &gs);
    // E[m·r²] = tr(G) − tr(P G), P = X A the fit's projection:
    // tr(P G) = Σ_i (c_i·(G a_C)_i + s_i·(G a_S)_i).
    let trace_g = m as f64 * g(0, 0);
    let trace_pg: f64 = (0..m)
        .map(|i| {
            let (s, c) = (omega * (i as f64 + offset)).sin_cos();
            c * gc[i] + s * gs[i]
        })
        .sum();
    FitNoise {
        var_c,
        var_s,
        residual2: (trace_g - trace_pg) / m as f64,
    }
}

/// The correlation of C (and of S) between two consecutive complete
/// revolutions of `n` samples under ARW (≈ 0.30; memoised: [`Memo`]).
pub fn neighbour_correlation(n: f64) -> f64 {
    NEIGHBOUR_CORRELATION.get([n.to_bits(), 0, 0], || neighbour_correlation_exact(n))
}

fn neighbour_correlation_exact(n: f64) -> f64 {
    let m = (n.round() as usize).clamp(4, MAX_EXACT);
    let n = if n.round() as usize > MAX_EXACT {
        MAX_EXACT as f64
    } else {
        n
    };
    let h = n / 2.0;
    let omega = std::f64::consts::TAU / n;
    let (a, _) = weights(m, omega, 0.0);
    let mut cov = 0.0;
    let mut var = 0.0;
    for i in 0..m {
        for j in 0..m {
            var += a[i] * a[j] * kernel((i as f64 - j as f64).abs(), h);
            cov += a[i] * a[j] * kernel((i as f64 + n - j as f64).abs(), h);
        }
    }
    cov / var
}

/// The geometry of every revolution of `plan`: its ARW [`FitNoise`]
/// (computed once for the complete revolutions, which share it).
pub fn plan_noise(plan: &Plan) -> impl Fn(&Revolution) -> FitNoise + '_ {
    let n = plan.samples_per_revolution();
    let full = fit_noise(n.round().max(4.0) as usize, n, 0.0);
    move |rev: &Revolution| {
        let m = rev.end - rev.start;
        if rev.complete {
            full
        } else {
            fit_noise(m.max(1), n, rev.lead)
        }
    }
}

/// Fills one gyro's σ and attitude columns (module docs), given its rows
/// (in revolution order, as the solve made them) and plan. `omega_r` is the
/// signed turntable rate (rad/s).
pub fn annotate_gyro(rows: &mut [RevolutionRow], plan: &Plan) {
    annotate_gyro_visiting(rows, plan, |_| {});
}

/// [`annotate_gyro`], calling `visit` with each row, in order, once its σ
/// columns are filled (its attitude may still be to come): what a caller
/// gathers from the rows ([`crate::process`]'s summaries) then costs no
/// pass of its own over them.
pub fn annotate_gyro_visiting(
    rows: &mut [RevolutionRow],
    plan: &Plan,
    mut visit: impl FnMut(&RevolutionRow),
) {
    let noise = plan_noise(plan);
    let revs = plan.revolutions();
    debug_assert_eq!(rows.len(), revs.len());
    // Complete revolutions share one FitNoise; only the (at most two)
    // partial ones need their revolution located and their own kernel.
    let n = plan.samples_per_revolution();
    let full = fit_noise(n.round().max(4.0) as usize, n, 0.0);
    // No per-row vectors: at 2 rotations/s a gyro has ~10⁵ rows, and fresh
    // memory for them cost more than the arithmetic.
    let fit_of = |k: usize, r: &RevolutionRow| {
        if r.complete {
            full
        } else {
            noise(&revs.get(k))
        }
    };
    // The N²Δt estimate from row k's residual, when it has one.
    let est_of = |k: usize, r: &RevolutionRow| {
        let f = fit_of(k, r);
        let res = r.residual_urad * 1e-6;
        (r.valid && res.is_finite() && f.residual2 > 0.0).then(|| res * res / f.residual2)
    };
    let w = plan.omega_r().abs() * RAD_S_TO_DEG_H;
    let dof = ResidualDof::new(plan.samples_per_revolution());
    // The pool of row k is est[k − POOL ..= k + POOL]: a sliding sum (an
    // O(1) update per row; at 2 rotations/s a recording has millions). The
    // estimates in the window are kept in a ring: est[j] at j mod RING,
    // which still holds est[k − POOL − 1] when est[k + POOL] is stored.
    const RING: usize = 2 * POOL + 2;
    let mut ring = [None; RING];
    let (mut sum, mut count) = (0.0f64, 0usize);
    let mut add = |e: Option<f64>, sign: f64| {
        if let Some(e) = e {
            sum += sign * e;
            count = if sign > 0.0 { count + 1 } else { count - 1 };
        }
        (sum, count)
    };
    for (j, r) in rows.iter().enumerate().take(POOL) {
        ring[j % RING] = est_of(j, r);
        add(ring[j % RING], 1.0);
    }
    let mut t_cache: Vec<f64> = Vec::new();
    // Fills the σ columns of rows[done..end]: called by the attitude
    // integration just before it reads a row's σ, so that both run in one
    // pass over the rows (each row's σ needs only the residuals and
    // validity of rows within POOL, which the integration does not touch).
    let mut done = 0usize;
    let mut fill_to = |rows: &mut [RevolutionRow], end: usize| {
        while done < end.min(rows.len()) {
            let k = done;
            done += 1;
            if let Some(r) = rows.get(k + POOL) {
                let j = k + POOL;
                ring[j % RING] = est_of(j, r);
                add(ring[j % RING], 1.0);
            }
            if k > POOL {
                add(ring[(k - POOL - 1) % RING], -1.0);
            }
            let (s, pooled) = add(None, 1.0);
            let row = &mut rows[k];
            let n2 = if row.valid && pooled > 0 {
                s.max(0.0) / pooled as f64
            } else {
                f64::NAN
            };
            // ± σ as a 68.27 % interval despite the N² estimate's own noise
            // (one factor per pool size, computed once).
            if t_cache.len() <= pooled {
                t_cache.extend((t_cache.len()..=pooled).map(|m| t_factor(dof.pooled(m))));
            }
            let t = t_cache[pooled];
            let fit = fit_of(k, row);
            let (sc, ss) = (t * (n2 * fit.var_c).sqrt(), t * (n2 * fit.var_s).sqrt());
            row.tilt_z_sigma_urad = sc * 1e6;
            row.tilt_x_sigma_urad = ss * 1e6;
            row.frame_rate_x_sigma_deg_h = sc * w;
            row.frame_rate_z_sigma_deg_h = ss * w;
            visit(row);
        }
    };
    integrate_attitude_with(
        rows,
        plan.period_s(),
        neighbour_correlation(plan.samples_per_revolution()),
        &mut fill_to,
    );
    // (rows after the last one the integration read, or all when none is usable)
    fill_to(rows, rows.len());
}

/// The noise of the N² estimate (module docs): under ARW, the normalised
/// squared residual `q = r²/E[r²]` of a complete revolution has
/// `Var q = 2·tr((MΣ)²)/tr(MΣ)²` (M = I − P the fit's residual projection,
/// Σ the covariance of y) and, with its neighbour (whose windows overlap
/// its own), `Cov = 2·tr(MΣ₀₁MΣ₁₀)/tr(MΣ)²`; revolutions two apart share
/// no data. The mean of p consecutive ones then has
/// `ν = 2/Var = p²/(p·d + 2(p − 1)·x)` degrees of freedom (Satterthwaite),
/// `d`, `x` the traces' ratios. Partial revolutions are counted as complete.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResidualDof {
    /// `tr((MΣ)²)/tr(MΣ)²`.
    pub d: f64,
    /// `tr(MΣ₀₁MΣ₁₀)/tr(MΣ)²`.
    pub x: f64,
}

impl ResidualDof {
    /// For complete revolutions of `n` samples (evaluated on a grid of at
    /// most [`MAX_EXACT`] window starts: the ratios are scale-free;
    /// memoised: [`Memo`]).
    pub fn new(n: f64) -> ResidualDof {
        RESIDUAL_DOF.get([n.to_bits(), 0, 0], || ResidualDof::exact(n))
    }

    fn exact(n: f64) -> ResidualDof {
        let n = if n > MAX_EXACT as f64 {
            MAX_EXACT as f64
        } else {
            n.max(4.0)
        };
        let m = n.round() as usize;
        let h = n / 2.0;
        let omega = std::f64::consts::TAU / n;
        let (a_c, a_s) = weights(m, omega, 0.0);
        let trig: Vec<(f64, f64)> = (0..m)
            .map(|i| {
                let (s, c) = (omega * i as f64).sin_cos();
                (c, s)
            })
            .collect();
        // MΣ for a covariance block `cov(i, j)`: Σ − c·(a_Cᵀ Σ) − s·(a_Sᵀ Σ).
        let m_times = |cov: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
            let mut out = vec![0.0; m * m];
            for j in 0..m {
                let (mut ac, mut as_) = (0.0, 0.0);
                for l in 0..m {
                    let v = cov(l, j);
                    ac += a_c[l] * v;
                    as_ += a_s[l] * v;
                }
                for i in 0..m {
                    out[i * m + j] = cov(i, j) - trig[i].0 * ac - trig[i].1 * as_;
                }
            }
            out
        };
        let k = |d: f64| kernel(d.abs(), h);
        let b00 = m_times(&|i, j| k(i as f64 - j as f64));
        let b01 = m_times(&|i, j| k(i as f64 - j as f64 - n));
        let b10 = m_times(&|i, j| k(i as f64 + n - j as f64));
        let trace: f64 = (0..m).map(|i| b00[i * m + i]).sum();
        let tr_prod = |u: &[f64], v: &[f64]| -> f64 {
            (0..m)
                .map(|i| (0..m).map(|j| u[i * m + j] * v[j * m + i]).sum::<f64>())
                .sum()
        };
        ResidualDof {
            d: tr_prod(&b00, &b00) / (trace * trace),
            x: tr_prod(&b01, &b10) / (trace * trace),
        }
    }

    /// The degrees of freedom of the mean of `p` consecutive revolutions'
    /// `q` (NaN for p = 0).
    pub fn pooled(&self, p: usize) -> f64 {
        let p = p as f64;
        p * p / (p * self.d + 2.0 * (p - 1.0).max(0.0) * self.x)
    }
}

/// One revolution's frame rate and its σ about one axis, as the attitude
/// integration reads them.
pub trait RateRow {
    /// Whether the row's numbers are usable.
    fn usable(&self) -> bool;
    /// `[rate_x, rate_z]`, °/h, and their σ.
    fn rates(&self) -> ([f64; 2], [f64; 2]);
    /// Writes the attitude `[x, z]` (µrad), its σ and the bridge flag.
    fn set_attitude(&mut self, attitude: [f64; 2], sigma: [f64; 2], bridged: bool);
}

impl RateRow for RevolutionRow {
    fn usable(&self) -> bool {
        self.valid && self.complete
    }
    fn rates(&self) -> ([f64; 2], [f64; 2]) {
        (
            [self.frame_rate_x_deg_h, self.frame_rate_z_deg_h],
            [self.frame_rate_x_sigma_deg_h, self.frame_rate_z_sigma_deg_h],
        )
    }
    fn set_attitude(&mut self, attitude: [f64; 2], sigma: [f64; 2], bridged: bool) {
        [self.attitude_x_urad, self.attitude_z_urad] = attitude;
        [self.attitude_x_sigma_urad, self.attitude_z_sigma_urad] = sigma;
        self.attitude_bridged = bridged;
    }
}

impl RateRow for crate::solve::PairRow {
    fn usable(&self) -> bool {
        self.valid
    }
    fn rates(&self) -> ([f64; 2], [f64; 2]) {
        (
            [self.frame_rate_x_deg_h, self.frame_rate_z_deg_h],
            [self.frame_rate_x_sigma_deg_h, self.frame_rate_z_sigma_deg_h],
        )
    }
    fn set_attitude(&mut self, attitude: [f64; 2], sigma: [f64; 2], bridged: bool) {
        [self.attitude_x_urad, self.attitude_z_urad] = attitude;
        [self.attitude_x_sigma_urad, self.attitude_z_sigma_urad] = sigma;
        self.attitude_bridged = bridged;
    }
}

/// The running integral of the frame rate over `rows` (module docs):
/// `period_s` per revolution, `rho` the correlation of neighbouring
/// revolutions' rates. Rows before the first usable one get NaN.
pub fn integrate_attitude<R: RateRow>(rows: &mut [R], period_s: f64, rho: f64) {
    integrate_attitude_with(rows, period_s, rho, |_, _| {});
}

/// [`integrate_attitude`], calling `ready(rows, end)` before it reads the
/// rates of any row below `end`, so that a caller can fill them in the same
/// pass ([`annotate_gyro`]'s σ). Rows it never reads are left to the caller.
fn integrate_attitude_with<R: RateRow>(
    rows: &mut [R],
    period_s: f64,
    rho: f64,
    mut ready: impl FnMut(&mut [R], usize),
) {
    let Some(first) = rows.iter().position(R::usable) else {
        for r in rows.iter_mut() {
            r.set_attitude([f64::NAN; 2], [f64::NAN; 2], false);
        }
        return;
    };
    // The nearest usable row after the current one, for bridging: found
    // when a bridge needs it, and only ever moving forward (rows.len():
    // none), so one pass in all and no per-row vector.
    let mut next_usable = 0usize;
    let to_urad = period_s / RAD_S_TO_DEG_H * 1e6;
    let mut att = [0.0f64; 2];
    let mut var = [0.0f64; 2];
    let mut last_sigma: Option<[f64; 2]> = None;
    let mut prev: Option<([f64; 2], [f64; 2])> = None;
    let mut bridged = false;
    for k in 0..rows.len() {
        if k < first {
            rows[k].set_attitude([f64::NAN; 2], [f64::NAN; 2], false);
            continue;
        }
        let usable = rows[k].usable();
        if usable {
            ready(rows, k + 1);
        }
        let own = usable.then(|| rows[k].rates());
        let (rate, sigma) = match own {
            Some(r) => r,
            None => {
                bridged = true;
                if next_usable <= k {
                    next_usable = (k + 1..rows.len())
                        .find(|&j| rows[j].usable())
                        .unwrap_or(rows.len());
                }
                ready(rows, next_usable + 1);
                let next = rows.get(next_usable).map(R::rates);
                match (prev, next) {
                    (Some(a), Some(b)) => (
                        [0.5 * (a.0[0] + b.0[0]), 0.5 * (a.0[1] + b.0[1])],
                        [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
                    ),
                    (Some(a), None) | (None, Some(a)) => a,
                    (None, None) => ([f64::NAN; 2], [f64::NAN; 2]),
                }
            }
        };
        for a in 0..2 {
            att[a] += rate[a] * to_urad;
            let s = sigma[a] * to_urad;
            let cross = last_sigma.map_or(0.0, |l| 2.0 * rho * l[a] * to_urad * s);
            var[a] += s * s + cross;
        }
        last_sigma = Some(sigma);
        if own.is_some() {
            prev = own;
        }
        rows[k].set_attitude(att, [var[0].sqrt(), var[1].sqrt()], bridged);
    }
}

/// The standard error of the mean of `values` (in order; non-finite ones
/// skipped), accounting for correlation between neighbours and scaled by
/// [`t_factor`] for the degrees of freedom it was estimated with, so that
/// `mean ± sem` is a 68.27 % interval (module docs). NaN for fewer than 2
/// values.
pub fn mean_sem(values: &[f64]) -> f64 {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let k = v.len();
    if k < 2 {
        return f64::NAN;
    }
    let mean = v.iter().sum::<f64>() / k as f64;
    let mut sem = Sem::new(k, mean);
    for &x in &v {
        sem.push(x);
    }
    sem.finish()
}

/// [`mean_sem`] in one streaming pass over values whose count and mean are
/// known (the second pass of a two-pass mean and standard deviation): memory
/// grows as √K, not K.
#[derive(Clone, Debug)]
pub struct Sem {
    k: usize,
    mean: f64,
    /// Values per batch (0: the lag-1 form, for K < 25).
    b: usize,
    batch_sum: f64,
    batch_n: usize,
    means: Vec<f64>,
    prev: Option<f64>,
    lag1: f64,
    dev2: f64,
}

impl Sem {
    /// For `k` values of mean `mean`.
    pub fn new(k: usize, mean: f64) -> Sem {
        let b = if k < 25 {
            0
        } else {
            (k as f64).sqrt().floor() as usize
        };
        Sem {
            k,
            mean,
            b,
            batch_sum: 0.0,
            batch_n: 0,
            means: Vec::with_capacity(k.checked_div(b).unwrap_or(0)),
            prev: None,
            lag1: 0.0,
            dev2: 0.0,
        }
    }

    /// The next value (finite), in order.
    pub fn push(&mut self, x: f64) {
        let d = x - self.mean;
        self.dev2 += d * d;
        if let Some(p) = self.prev {
            self.lag1 += p * d;
        }
        self.prev = Some(d);
        if self.b != 0 {
            self.batch_sum += x;
            self.batch_n += 1;
            if self.batch_n == self.b {
                self.means.push(self.batch_sum / self.b as f64);
                self.batch_sum = 0.0;
                self.batch_n = 0;
            }
        }
    }

    /// [`Sem::push`] of each of `xs`, in order: the same operations, with
    /// the running sums in locals (registers) rather than in `self`.
    pub fn push_all(&mut self, xs: &[f64]) {
        let (mean, b) = (self.mean, self.b);
        let (mut dev2, mut lag1, mut prev) = (self.dev2, self.lag1, self.prev);
        let (mut batch_sum, mut batch_n) = (self.batch_sum, self.batch_n);
        for &x in xs {
            let d = x - mean;
            dev2 += d * d;
            if let Some(p) = prev {
                lag1 += p * d;
            }
            prev = Some(d);
            if b != 0 {
                batch_sum += x;
                batch_n += 1;
                if batch_n == b {
                    self.means.push(batch_sum / b as f64);
                    batch_sum = 0.0;
                    batch_n = 0;
                }
            }
        }
        (self.dev2, self.lag1, self.prev) = (dev2, lag1, prev);
        (self.batch_sum, self.batch_n) = (batch_sum, batch_n);
    }

    /// The sum of squared deviations from the mean of the values pushed so
    /// far, in order: `Σ (x − mean)²`.
    pub fn sum_sq_dev(&self) -> f64 {
        self.dev2
    }

    /// The standard error (NaN for fewer than 2 values).
    pub fn finish(self) -> f64 {
        let k = self.k;
        if k < 2 {
            return f64::NAN;
        }
        let var = self.dev2 / (k - 1) as f64;
        let rho1 = if var > 0.0 {
            (self.lag1 / (k - 1) as f64 / var).clamp(0.0, 1.0)
        } else {
            0.0
        };
        if self.b == 0 {
            return (var / k as f64 * (1.0 + 2.0 * rho1)).sqrt() * t_factor((k - 1) as f64);
        }
        let batches = self.means.len();
        let m = self.means.iter().sum::<f64>() / batches as f64;
        let var_means =
            self.means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (batches - 1) as f64;
        // The batch means' variance is that of a mean of b values; the mean
        // of all K is one of K/b of them; with the lag-1 correlation across
        // the batches' edges undone (module docs).
        let (b, kf, nb) = (self.b as f64, k as f64, batches as f64);
        let within = (1.0 + 2.0 * rho1 * (kf - 1.0) / kf) / (1.0 + 2.0 * rho1 * (b - 1.0) / b);
        let r = rho1 / (b + 2.0 * rho1 * (b - 1.0));
        let edges = 1.0 / (1.0 - 2.0 * r / nb);
        (var_means * b / kf * within * edges).sqrt() * t_factor(nb - 1.0)
    }
}

/// Student's t quantile at Φ(1) = 0.841345 for `nu` degrees of freedom:
/// the factor that turns a standard error estimated with ν degrees of
/// freedom into the half-width of a 68.27 % interval (module docs). Exact
/// for ν = 1, 2; for ν ≥ 3 the Cornish–Fisher expansion in 1/ν to the
/// fourth order (within 2·10⁻⁴ of the exact quantile at ν = 3, 10⁻⁵ at
/// ν = 5); 1 for ν → ∞; NaN for ν < 1.
pub fn t_factor(nu: f64) -> f64 {
    // p = Φ(1).
    const P: f64 = 0.841_344_746_068_543;
    if nu.is_nan() || nu < 1.0 {
        f64::NAN
    } else if nu < 2.0 {
        // ν = 1 (Cauchy): tan(π(p − ½)).
        (std::f64::consts::PI * (P - 0.5)).tan()
    } else if nu < 3.0 {
        // ν = 2: (2p − 1)/√(2p(1 − p)).
        (2.0 * P - 1.0) / (2.0 * P * (1.0 - P)).sqrt()
    } else {
        // z = 1: t = z + (z³ + z)/(4ν) + (5z⁵ + 16z³ + 3z)/(96ν²)
        //   + (3z⁷ + 19z⁵ + 17z³ − 15z)/(384ν³)
        //   + (79z⁹ + 776z⁷ + 1482z⁵ − 1920z³ − 945z)/(92160ν⁴).
        let v = 1.0 / nu;
        1.0 + v * (0.5 + v * (0.25 + v * (0.0625 - v * 528.0 / 92160.0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The memo gives each argument's own value, bit for bit, first call or
    /// later, and never another argument's (nearby n, the same n with
    /// another offset or window count all differ in value).
    #[test]
    fn memoised_kernels_are_the_direct_computation() {
        let bits = |f: FitNoise| [f.var_c.to_bits(), f.var_s.to_bits(), f.residual2.to_bits()];
        for _ in 0..2 {
            for n in [4.0f64, 50.0, 50.5, 51.0, 255.0, 2000.0, 33333.3] {
                let m = n.round() as usize;
                for (m, offset) in [(m, 0.0), (m / 2 + 1, 0.25), (m / 2 + 1, 0.75)] {
                    assert_eq!(
                        bits(fit_noise(m, n, offset)),
                        bits(fit_noise_exact(m, n, offset)),
                        "fit_noise({m}, {n}, {offset})"
                    );
                }
                assert_eq!(
                    neighbour_correlation(n).to_bits(),
                    neighbour_correlation_exact(n).to_bits(),
                    "{n}"
                );
                let (memo, exact) = (ResidualDof::new(n), ResidualDof::exact(n));
                assert_eq!(
                    [memo.d.to_bits(), memo.x.to_bits()],
                    [exact.d.to_bits(), exact.x.to_bits()],
                    "{n}"
                );
            }
        }
        assert_ne!(ResidualDof::new(50.0), ResidualDof::new(50.5));
        assert_ne!(fit_noise(26, 50.0, 0.25), fit_noise(26, 50.0, 0.75));
        assert_ne!(fit_noise(26, 50.0, 0.25), fit_noise(27, 50.0, 0.25));
    }

    /// Monte Carlo of the ARW model itself: Brownian θ (unit increments),
    /// y = D/4 at `m` window starts, the least-squares C and S, against
    /// [`fit_noise`]. With R = 4000 Gaussian runs the relative standard error
    /// of a mean square (a variance) is √(2/R) = 2.2 %, so 8 % is 3.5σ; the
    /// mean square residual pools several degrees of freedom per run and
    /// errs less.
    fn monte_carlo(m: usize, n: usize, offset: f64) -> (f64, f64, f64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7 + m as u64);
        let h = n / 2;
        let omega = std::f64::consts::TAU / n as f64;
        let (a_c, a_s) = weights(m, omega, offset);
        let runs = 4000;
        let (mut vc, mut vs, mut r2) = (0.0, 0.0, 0.0);
        let mut theta = vec![0.0f64; m + 2 * h];
        for _ in 0..runs {
            for k in 1..theta.len() {
                let e: f64 = StandardNormal.sample(&mut rng);
                theta[k] = theta[k - 1] + e;
            }
            let y: Vec<f64> = (0..m)
                .map(|i| (theta[i + 2 * h] - 2.0 * theta[i + h] + theta[i]) / 4.0)
                .collect();
            let c: f64 = y.iter().zip(&a_c).map(|(y, a)| y * a).sum();
            let s: f64 = y.iter().zip(&a_s).map(|(y, a)| y * a).sum();
            vc += c * c;
            vs += s * s;
            r2 += (0..m)
                .map(|i| {
                    let (sn, cs) = (omega * (i as f64 + offset)).sin_cos();
                    (y[i] - c * cs - s * sn).powi(2)
                })
                .sum::<f64>()
                / m as f64;
        }
        let r = runs as f64;
        (vc / r, vs / r, r2 / r)
    }

    #[test]
    fn the_arw_kernel_matches_a_simulation() {
        for (m, n, offset) in [(50, 50, 0.0), (12, 50, 3.0), (64, 64, 0.0)] {
            let f = fit_noise(m, n as f64, offset);
            let (vc, vs, r2) = monte_carlo(m, n, offset);
            for (name, model, sim) in [
                ("Var C", f.var_c, vc),
                ("Var S", f.var_s, vs),
                ("E r²", f.residual2, r2),
            ] {
                // Variances: twice the relative error of a standard deviation.
                assert!(
                    (model / sim - 1.0).abs() < 0.08,
                    "m {m}, n {n}: {name} model {model} vs simulated {sim}"
                );
            }
        }
    }

    #[test]
    fn arw_constants_of_a_complete_revolution() {
        // METHOD §7: σ(C) = 0.178·N·√T (T = n·Δt; here per unit N²Δt). S,
        // whose weights peak mid-revolution, comes out 0.210·N·√T for a
        // revolution that starts at phase 0 (METHOD says 0.178 for both;
        // the simulation above agrees with 0.210). The residual ratio
        // σ(C)/r = 1.137, and ρ(C_k, C_k+1) = 0.30.
        for n in [50.0, 200.0, 2000.0, 20000.0] {
            let f = fit_noise(n as usize, n, 0.0);
            let (sc, ss) = ((f.var_c / n).sqrt(), (f.var_s / n).sqrt());
            assert!((sc - 0.178).abs() < 1e-3, "n {n}: σ(C) {sc}");
            assert!((ss - 0.2106).abs() < 2e-3, "n {n}: σ(S) {ss}");
            let k = (f.var_c / f.residual2).sqrt();
            assert!((k - 1.137).abs() < 3e-3, "n {n}: k {k}");
        }
        let rho = neighbour_correlation(50.0);
        assert!((rho - 0.30).abs() < 0.02, "ρ {rho}");
    }

    #[test]
    fn residual_dof_matches_a_simulation() {
        // The ARW Monte Carlo's mean square residual of one revolution
        // (n = 50): its relative variance is 2/ν₁ = 2d.
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let (m, n) = (50usize, 50usize);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let h = n / 2;
        let omega = std::f64::consts::TAU / n as f64;
        let (a_c, a_s) = weights(m, omega, 0.0);
        let runs = 4000;
        let mut theta = vec![0.0f64; 2 * m + 2 * h];
        let (mut s1, mut s2, mut s12) = (0.0, 0.0, 0.0);
        for _ in 0..runs {
            for k in 1..theta.len() {
                let e: f64 = StandardNormal.sample(&mut rng);
                theta[k] = theta[k - 1] + e;
            }
            let r2 = |start: usize| {
                let y: Vec<f64> = (start..start + m)
                    .map(|i| (theta[i + 2 * h] - 2.0 * theta[i + h] + theta[i]) / 4.0)
                    .collect();
                let c: f64 = y.iter().zip(&a_c).map(|(y, a)| y * a).sum();
                let s: f64 = y.iter().zip(&a_s).map(|(y, a)| y * a).sum();
                (0..m)
                    .map(|i| {
                        let (sn, cs) = (omega * i as f64).sin_cos();
                        (y[i] - c * cs - s * sn).powi(2)
                    })
                    .sum::<f64>()
            };
            let (q0, q1) = (r2(0), r2(m));
            s1 += q0 + q1;
            s2 += q0 * q0 + q1 * q1;
            s12 += q0 * q1;
        }
        let r = runs as f64;
        let mean = s1 / (2.0 * r);
        let rel_var = (s2 / (2.0 * r) - mean * mean) / (mean * mean);
        let rel_cov = (s12 / r - mean * mean) / (mean * mean);
        let dof = ResidualDof::new(n as f64);
        // A relative variance from 8000 values of a χ² with ~4 degrees of
        // freedom is itself uncertain by ~√(2/8000)·(1 + kurtosis) ≈ 5 %; 15 %.
        assert!(
            (rel_var / (2.0 * dof.d) - 1.0).abs() < 0.15,
            "Var q: simulated {rel_var}, model {}",
            2.0 * dof.d
        );
        assert!(
            (rel_cov - 2.0 * dof.x).abs() < 0.1 * rel_var,
            "Cov q: simulated {rel_cov}, model {}",
            2.0 * dof.x
        );
        println!(
            "d {} x {} ν(1) {} ν(17) {}",
            dof.d,
            dof.x,
            dof.pooled(1),
            dof.pooled(17)
        );
    }

    /// `annotate_gyro` as it was before issue 14's per-row work: one vector
    /// of fits, one of estimates and one of the next usable rates per gyro.
    /// The ring and the forward search must give its bits.
    fn annotate_gyro_with_vectors(rows: &mut [RevolutionRow], plan: &Plan) {
        let noise = plan_noise(plan);
        let revs = plan.revolutions();
        let n = plan.samples_per_revolution();
        let full = fit_noise(n.round().max(4.0) as usize, n, 0.0);
        let fits: Vec<FitNoise> = rows
            .iter()
            .enumerate()
            .map(|(k, r)| {
                if r.complete {
                    full
                } else {
                    noise(&revs.get(k))
                }
            })
            .collect();
        let est: Vec<Option<f64>> = rows
            .iter()
            .zip(&fits)
            .map(|(r, f)| {
                let res = r.residual_urad * 1e-6;
                (r.valid && res.is_finite() && f.residual2 > 0.0).then(|| res * res / f.residual2)
            })
            .collect();
        let w = plan.omega_r().abs() * RAD_S_TO_DEG_H;
        let dof = ResidualDof::new(n);
        let (mut sum, mut count) = (0.0f64, 0usize);
        let mut add = |e: Option<f64>, sign: f64| {
            if let Some(e) = e {
                sum += sign * e;
                count = if sign > 0.0 { count + 1 } else { count - 1 };
            }
            (sum, count)
        };
        for e in est.iter().take(POOL) {
            add(*e, 1.0);
        }
        for (k, row) in rows.iter_mut().enumerate() {
            if let Some(e) = est.get(k + POOL) {
                add(*e, 1.0);
            }
            if k > POOL {
                add(est[k - POOL - 1], -1.0);
            }
            let (s, pooled) = add(None, 1.0);
            let n2 = if row.valid && pooled > 0 {
                s.max(0.0) / pooled as f64
            } else {
                f64::NAN
            };
            let t = t_factor(dof.pooled(pooled));
            let (sc, ss) = (
                t * (n2 * fits[k].var_c).sqrt(),
                t * (n2 * fits[k].var_s).sqrt(),
            );
            row.tilt_z_sigma_urad = sc * 1e6;
            row.tilt_x_sigma_urad = ss * 1e6;
            row.frame_rate_x_sigma_deg_h = sc * w;
            row.frame_rate_z_sigma_deg_h = ss * w;
        }
        // integrate_attitude with its vector of the next usable rates.
        let (period_s, rho) = (plan.period_s(), neighbour_correlation(n));
        let Some(first) = rows.iter().position(RateRow::usable) else {
            for r in rows.iter_mut() {
                r.set_attitude([f64::NAN; 2], [f64::NAN; 2], false);
            }
            return;
        };
        let mut next: Vec<Option<([f64; 2], [f64; 2])>> = vec![None; rows.len() + 1];
        for k in (0..rows.len()).rev() {
            next[k] = if rows[k].usable() {
                Some(rows[k].rates())
            } else {
                next[k + 1]
            };
        }
        let to_urad = period_s / RAD_S_TO_DEG_H * 1e6;
        let (mut att, mut var) = ([0.0f64; 2], [0.0f64; 2]);
        let mut last_sigma: Option<[f64; 2]> = None;
        let mut prev: Option<([f64; 2], [f64; 2])> = None;
        let mut bridged = false;
        for k in 0..rows.len() {
            if k < first {
                rows[k].set_attitude([f64::NAN; 2], [f64::NAN; 2], false);
                continue;
            }
            let own = rows[k].usable().then(|| rows[k].rates());
            let (rate, sigma) = match own {
                Some(r) => r,
                None => {
                    bridged = true;
                    match (prev, next[k + 1]) {
                        (Some(a), Some(b)) => (
                            [0.5 * (a.0[0] + b.0[0]), 0.5 * (a.0[1] + b.0[1])],
                            [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
                        ),
                        (Some(a), None) | (None, Some(a)) => a,
                        (None, None) => ([f64::NAN; 2], [f64::NAN; 2]),
                    }
                }
            };
            for a in 0..2 {
                att[a] += rate[a] * to_urad;
                let s = sigma[a] * to_urad;
                let cross = last_sigma.map_or(0.0, |l| 2.0 * rho * l[a] * to_urad * s);
                var[a] += s * s + cross;
            }
            last_sigma = Some(sigma);
            if own.is_some() {
                prev = own;
            }
            rows[k].set_attitude(att, [var[0].sqrt(), var[1].sqrt()], bridged);
        }
    }

    /// What `annotate_gyro` writes, as bits.
    fn annotated_bits(r: &RevolutionRow) -> [u64; 9] {
        [
            r.tilt_z_sigma_urad.to_bits(),
            r.tilt_x_sigma_urad.to_bits(),
            r.frame_rate_x_sigma_deg_h.to_bits(),
            r.frame_rate_z_sigma_deg_h.to_bits(),
            r.attitude_x_urad.to_bits(),
            r.attitude_z_urad.to_bits(),
            r.attitude_x_sigma_urad.to_bits(),
            r.attitude_z_sigma_urad.to_bits(),
            u64::from(r.attitude_bridged),
        ]
    }

    #[test]
    fn the_sliding_pool_gives_the_vectors_bits() {
        use crate::manifest::{GyroEntry, Quantity};
        let mut state = 5u64;
        let mut next = |k: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % k
        };
        let mut checked = 0;
        // Fewer rows than the pool on one side (2 and 9 revolutions), than
        // the whole window (17), just more (18, 19), and many; a partial
        // revolution at either end (phase0 ≠ 0, a length between periods)
        // or none; fractional samples per revolution (n = 50.5).
        for (rotation_hz, phase0_deg) in [(2.0, 0.0), (-2.0, 37.0), (1.98, 100.0)] {
            for len in [150usize, 230, 500, 900, 950, 1000, 1049, 3000, 10_000] {
                let g = GyroEntry {
                    name: "g".into(),
                    rotation_hz,
                    phase0_deg,
                };
                let Ok(plan) = Plan::new(&g, 100.0, len, Quantity::Angle) else {
                    continue;
                };
                let revs = plan.revolutions();
                // Valid or not at random, in runs (a long invalid stretch
                // empties whole pools), with NaN and zero residuals.
                for invalid_one_in in [1000u64, 4, 2] {
                    let mut rows: Vec<RevolutionRow> = revs
                        .iter()
                        .map(|rev| {
                            let valid = next(invalid_one_in) != 0;
                            RevolutionRow {
                                revolution: rev.index,
                                complete: rev.complete,
                                valid,
                                residual_urad: match next(20) {
                                    0 => f64::NAN,
                                    1 => 0.0,
                                    x => 0.01 * x as f64,
                                },
                                frame_rate_x_deg_h: next(1000) as f64 * 0.1,
                                frame_rate_z_deg_h: -(next(1000) as f64) * 0.1,
                                ..RevolutionRow::default()
                            }
                        })
                        .collect();
                    let mut old = rows.clone();
                    annotate_gyro(&mut rows, &plan);
                    annotate_gyro_with_vectors(&mut old, &plan);
                    for (k, (a, b)) in rows.iter().zip(&old).enumerate() {
                        assert_eq!(
                            annotated_bits(a),
                            annotated_bits(b),
                            "n {} len {len} row {k} of {}",
                            plan.samples_per_revolution(),
                            rows.len()
                        );
                    }
                    checked += rows.len();
                }
            }
        }
        assert!(checked > 1000, "{checked} rows compared");
    }

    #[test]
    fn t_factor_matches_the_exact_quantiles() {
        // Student's t quantiles at Φ(1) (scipy.stats.t.ppf(0.841345, ν)).
        for (nu, exact) in [
            (1.0, 1.837_337_2),
            (2.0, 1.321_277_4),
            (3.0, 1.196_881_4),
            (5.0, 1.110_506_6),
            (7.0, 1.076_713_4),
            (30.0, 1.016_946_8),
            (100.0, 1.005_025_1),
        ] {
            let t = t_factor(nu);
            assert!((t / exact - 1.0).abs() < 2e-4, "ν {nu}: {t} vs {exact}");
        }
        assert!((t_factor(1e9) - 1.0).abs() < 1e-9);
        assert!(t_factor(0.5).is_nan());
    }

    #[test]
    fn batch_means_see_the_correlation_that_std_over_root_k_misses() {
        // An AR(1) series with ρ = 0.9: the SEM is √((1+ρ)/(1−ρ)) = 4.4×
        // std/√K. Deterministic pseudo-noise, 10⁴ values.
        let mut x = 0.0f64;
        let mut state = 12345u64;
        let v: Vec<f64> = (0..10_000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                x = 0.9 * x + u;
                x
            })
            .collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let std = (v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let naive = std / (v.len() as f64).sqrt();
        let ratio = mean_sem(&v) / naive;
        assert!((3.0..6.0).contains(&ratio), "SEM / naive = {ratio}");
    }
}
