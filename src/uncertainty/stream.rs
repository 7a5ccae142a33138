//! The σ and attitude columns of rows that arrive in pieces: what
//! [`super::annotate_gyro`] and [`super::integrate_attitude`] compute over a
//! whole table, for `process` running a long recording window by window
//! ([`crate::output::stream`]).
//!
//! The same operations run in the same order on the same values (the
//! sliding pool sum adds and removes each estimate when the whole-table pass
//! does; the integral accumulates row after row), so every column is the
//! whole-table pass's, bit for bit (`tests/io/stream.rs` checks it over
//! windows that cut pools, bridges and pair matches). A row leaves once its
//! columns are decided: its σ needs the [`POOL`] rows after it, a bridged
//! attitude the next usable row, so a stream holds what lies between.

use super::{FitNoise, POOL, RateRow, ResidualDof, fit_noise, neighbour_correlation, t_factor};
use crate::earth::RAD_S_TO_DEG_H;
use crate::plan::Plan;
use crate::solve::RevolutionRow;

/// [`super::integrate_attitude`] over rows pushed in order, in pieces.
#[derive(Clone, Debug)]
pub struct AttitudeStream<R> {
    /// Rows pushed whose attitude is not yet decided, in order.
    pending: Vec<R>,
    to_urad: f64,
    rho: f64,
    /// Whether a usable row has been seen (rows before the first get NaN).
    started: bool,
    att: [f64; 2],
    var: [f64; 2],
    last_sigma: Option<[f64; 2]>,
    prev: Option<([f64; 2], [f64; 2])>,
    bridged: bool,
}

impl<R: RateRow> AttitudeStream<R> {
    /// `period_s` per revolution, `rho` the correlation of neighbouring
    /// revolutions' rates (as [`super::integrate_attitude`]).
    pub fn new(period_s: f64, rho: f64) -> AttitudeStream<R> {
        AttitudeStream {
            pending: Vec::new(),
            to_urad: period_s / RAD_S_TO_DEG_H * 1e6,
            rho,
            started: false,
            att: [0.0; 2],
            var: [0.0; 2],
            last_sigma: None,
            prev: None,
            bridged: false,
        }
    }

    /// The next row (its rates and σ final).
    pub fn push(&mut self, row: R) {
        self.pending.push(row);
    }

    /// Rows pushed and not yet passed on.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Integrates every pending row whose attitude is decided — all of them
    /// when `last` (no row will follow) — and passes each to `out`, in order.
    pub fn drain(&mut self, last: bool, mut out: impl FnMut(R)) {
        let len = self.pending.len();
        let mut next_usable = 0usize;
        let mut k = 0usize;
        while k < len {
            let usable = self.pending[k].usable();
            if !self.started && !usable {
                self.pending[k].set_attitude([f64::NAN; 2], [f64::NAN; 2], false);
                k += 1;
                continue;
            }
            self.started = true;
            let own = usable.then(|| self.pending[k].rates());
            let (rate, sigma) = match own {
                Some(r) => r,
                None => {
                    if next_usable <= k {
                        next_usable = (k + 1..len)
                            .find(|&j| self.pending[j].usable())
                            .unwrap_or(len);
                    }
                    if next_usable == len && !last {
                        // The bridge's far side has not arrived.
                        break;
                    }
                    self.bridged = true;
                    let next = self.pending.get(next_usable).map(R::rates);
                    match (self.prev, next) {
                        (Some(a), Some(b)) => (
                            [0.5 * (a.0[0] + b.0[0]), 0.5 * (a.0[1] + b.0[1])],
                            [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
                        ),
                        (Some(a), None) | (None, Some(a)) => a,
                        (None, None) => ([f64::NAN; 2], [f64::NAN; 2]),
                    }
                }
            };
            let to_urad = self.to_urad;
            for a in 0..2 {
                self.att[a] += rate[a] * to_urad;
                let s = sigma[a] * to_urad;
                let cross = self
                    .last_sigma
                    .map_or(0.0, |l| 2.0 * self.rho * l[a] * to_urad * s);
                self.var[a] += s * s + cross;
            }
            self.last_sigma = Some(sigma);
            if own.is_some() {
                self.prev = own;
            }
            let (att, var, bridged) = (self.att, self.var, self.bridged);
            self.pending[k].set_attitude(att, [var[0].sqrt(), var[1].sqrt()], bridged);
            k += 1;
        }
        self.pending.drain(..k).for_each(&mut out);
    }
}

/// The pool ring of [`super::annotate_gyro_visiting`]: est[j] at j mod RING.
const RING: usize = 2 * POOL + 2;

/// [`super::annotate_gyro`] over one gyro's rows pushed in order, in
/// pieces: the σ columns once the [`POOL`] rows after a row are in, then
/// the attitude ([`AttitudeStream`]).
#[derive(Clone, Debug)]
pub struct GyroStream<'a> {
    plan: &'a Plan,
    /// Rows of the gyro in all (the plan's revolutions).
    total: usize,
    /// Rows pushed so far.
    received: usize,
    /// Rows whose σ is filled (the next one's position).
    done: usize,
    /// Whether the pool of the first rows was summed.
    primed: bool,
    /// Rows `done .. received`, σ not yet filled.
    waiting: Vec<RevolutionRow>,
    full: FitNoise,
    n: f64,
    w: f64,
    dof: ResidualDof,
    ring: [Option<f64>; RING],
    sum: f64,
    count: usize,
    t_cache: Vec<f64>,
    attitude: AttitudeStream<RevolutionRow>,
}

impl<'a> GyroStream<'a> {
    /// For the rows of every revolution of `plan` (a whole plan).
    pub fn new(plan: &'a Plan) -> GyroStream<'a> {
        let n = plan.samples_per_revolution();
        GyroStream {
            plan,
            total: plan.revolutions().len(),
            received: 0,
            done: 0,
            primed: false,
            waiting: Vec::new(),
            full: fit_noise(n.round().max(4.0) as usize, n, 0.0),
            n,
            w: plan.omega_r().abs() * RAD_S_TO_DEG_H,
            dof: ResidualDof::new(n),
            ring: [None; RING],
            sum: 0.0,
            count: 0,
            t_cache: Vec::new(),
            attitude: AttitudeStream::new(plan.period_s(), neighbour_correlation(n)),
        }
    }

    /// Rows held (pushed, not yet passed on).
    pub fn held(&self) -> usize {
        self.waiting.len() + self.attitude.pending()
    }

    /// The next rows of the gyro, in order (the solve's, timing flags set).
    pub fn push(&mut self, rows: &[RevolutionRow]) {
        assert!(
            self.received + rows.len() <= self.total,
            "more rows than the plan's {} revolutions",
            self.total
        );
        self.waiting.extend_from_slice(rows);
        self.received += rows.len();
    }

    /// The ARW fit noise of row `k` (as `annotate_gyro_visiting`'s `fit_of`).
    fn fit_of(&self, k: usize, r: &RevolutionRow) -> FitNoise {
        if r.complete {
            self.full
        } else {
            let rev = self.plan.revolutions().get(k);
            if rev.complete {
                self.full
            } else {
                fit_noise((rev.end - rev.start).max(1), self.n, rev.lead)
            }
        }
    }

    /// The N²Δt estimate of row `k` (as `annotate_gyro_visiting`'s `est_of`).
    fn est_of(&self, k: usize, r: &RevolutionRow) -> Option<f64> {
        let f = self.fit_of(k, r);
        let res = r.residual_urad * 1e-6;
        (r.valid && res.is_finite() && f.residual2 > 0.0).then(|| res * res / f.residual2)
    }

    fn add(&mut self, e: Option<f64>, sign: f64) {
        if let Some(e) = e {
            self.sum += sign * e;
            self.count = if sign > 0.0 {
                self.count + 1
            } else {
                self.count - 1
            };
        }
    }

    /// Passes every row whose σ and attitude are decided to `out`, in order
    /// (all of them once every row of the plan was pushed).
    pub fn drain(&mut self, out: impl FnMut(RevolutionRow)) {
        let total = self.total;
        // The pool of the first rows, once they are in.
        if !self.primed && self.received >= POOL.min(total) {
            self.primed = true;
            for j in 0..POOL.min(total) {
                let e = self.est_of(j, &self.waiting[j]);
                self.ring[j % RING] = e;
                self.add(e, 1.0);
            }
        }
        // `waiting[i]` is row `base + i`.
        let base = self.done;
        while self.primed
            && self.done < self.received
            && (self.done + POOL < self.received || self.done + POOL >= total)
        {
            let k = self.done;
            self.done += 1;
            let j = k + POOL;
            if j < total {
                let e = self.est_of(j, &self.waiting[j - base]);
                self.ring[j % RING] = e;
                self.add(e, 1.0);
            }
            if k > POOL {
                let e = self.ring[(k - POOL - 1) % RING];
                self.add(e, -1.0);
            }
            let (s, pooled) = (self.sum, self.count);
            let row = self.waiting[k - base];
            let n2 = if row.valid && pooled > 0 {
                s.max(0.0) / pooled as f64
            } else {
                f64::NAN
            };
            // ± σ as a 68.27 % interval (one factor per pool size).
            if self.t_cache.len() <= pooled {
                let dof = self.dof;
                self.t_cache
                    .extend((self.t_cache.len()..=pooled).map(|m| t_factor(dof.pooled(m))));
            }
            let t = self.t_cache[pooled];
            let fit = self.fit_of(k, &row);
            let (sc, ss) = (t * (n2 * fit.var_c).sqrt(), t * (n2 * fit.var_s).sqrt());
            let w = self.w;
            let row = &mut self.waiting[k - base];
            row.tilt_z_sigma_urad = sc * 1e6;
            row.tilt_x_sigma_urad = ss * 1e6;
            row.frame_rate_x_sigma_deg_h = sc * w;
            row.frame_rate_z_sigma_deg_h = ss * w;
        }
        for row in self.waiting.drain(..self.done - base) {
            self.attitude.push(row);
        }

        self.attitude.drain(self.received == total, out);
    }
}
