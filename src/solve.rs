//! The host-side f64 solve shared by every backend: per-revolution tilt from
//! the least-squares sums and the quarter-phase picks, the Earth correction,
//! the rate offset, and the counter-rotating pairs (METHOD §4, §5).

use std::ops::Range;

use rayon::prelude::*;
use serde::Serialize;

use crate::backend::Backend;
use crate::backend::sink::{MakeRow, StatsSink, Table};
use crate::earth::{self, RAD_S_TO_DEG_H};
use crate::error::{Error, Result};
use crate::manifest::Site;
use crate::measured_phase::GyroPhase;
use crate::phase::{PhaseTable, Rotation, WeightSums};
use crate::plan::{Plan, Revolution};
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;
use crate::uncertainty;

/// Radians to microradians.
const URAD: f64 = 1e6;

/// One gyro's result for one revolution (a row of `revolutions.csv`).
///
/// **What the columns are on a real rig** (METHOD §9): a rate-integrating
/// gyro (FOG, RLG, MEMS) on a rigid rig senses only the frame's angular
/// rate, so C and S of the fit are `−Ωx/ωr` and `Ωz/ωr`: the `frame_rate_*`
/// columns, free of the gyro's rate offset (Earth rate removed when the
/// manifest has a `[site]`, leaving the base's own rotation), and their
/// running integral, the `attitude_*` columns. A static tilt gives no signal.
/// The `tilt_*` columns are the patent's reading of the same numbers under
/// its model (eq 1: a deflection of the spin axis added to the output);
/// on a real rig they are the frame rate divided by ωr, in µrad.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RevolutionRow {
    /// Gyro index in the manifest.
    pub gyro: u32,
    /// Revolution number (−1: leading partial revolution).
    pub revolution: i64,
    /// Time of the revolution's phase-0 instant, s.
    pub start_s: f64,
    /// Centroid of the data the estimate uses (`start + T`), s.
    pub mid_s: f64,
    /// The frame's angular rate about x over the revolution, −ωr·C, less
    /// the Earth rate when a site is given, °/h.
    pub frame_rate_x_deg_h: f64,
    /// The frame's angular rate about z, ωr·S, less the Earth rate when a
    /// site is given, °/h.
    pub frame_rate_z_deg_h: f64,
    /// 1σ of `frame_rate_x_deg_h` (ARW noise model, [`crate::uncertainty`]), °/h.
    pub frame_rate_x_sigma_deg_h: f64,
    /// 1σ of `frame_rate_z_deg_h`, °/h.
    pub frame_rate_z_sigma_deg_h: f64,
    /// The frame's orientation change about x since the first valid
    /// revolution: the running integral of `frame_rate_x_deg_h`, µrad.
    pub attitude_x_urad: f64,
    /// The orientation change about z, µrad.
    pub attitude_z_urad: f64,
    /// 1σ of `attitude_x_urad` (a random walk of the revolutions' noise), µrad.
    pub attitude_x_sigma_urad: f64,
    /// 1σ of `attitude_z_urad`, µrad.
    pub attitude_z_sigma_urad: f64,
    /// θz by least squares, Earth-corrected when a site is given, µrad.
    pub tilt_z_urad: f64,
    /// θx by least squares, Earth-corrected when a site is given, µrad.
    pub tilt_x_urad: f64,
    /// 1σ of `tilt_z_urad` (and of its uncorrected form), µrad.
    pub tilt_z_sigma_urad: f64,
    /// 1σ of `tilt_x_urad`, µrad.
    pub tilt_x_sigma_urad: f64,
    /// θz by least squares without the Earth correction (C of METHOD §4), µrad.
    pub tilt_z_uncorrected_urad: f64,
    /// θx by least squares without the Earth correction (S of METHOD §4), µrad.
    pub tilt_x_uncorrected_urad: f64,
    /// θz from the pick at phase 0 (patent eq 13), µrad.
    pub tilt_z_q0_urad: f64,
    /// θx from the pick at phase π/2 (eq 14), µrad.
    pub tilt_x_q1_urad: f64,
    /// θz from the pick at phase π, µrad.
    pub tilt_z_q2_urad: f64,
    /// θx from the pick at phase 3π/2, µrad.
    pub tilt_x_q3_urad: f64,
    /// Rate offset ω0 (bias, including −ωr·sin ψ), °/h.
    pub rate_offset_deg_h: f64,
    /// RMS residual of the per-sample fit y = C cos φ + S sin φ, µrad.
    pub residual_urad: f64,
    /// Window starts in the revolution.
    pub samples: u32,
    /// All window starts present.
    pub complete: bool,
    /// No invalid sample, no timing fault and a well-conditioned fit.
    pub valid: bool,
    /// No gap, duplicate or excess jitter in the timestamps of its windows
    /// (always true without timestamps).
    pub timing_ok: bool,
    /// Whether `tilt_*_urad` and `frame_rate_*` carry the Earth correction.
    pub earth_corrected: bool,
    /// Whether an invalid or missing revolution was bridged in the attitude
    /// before this row ([`crate::uncertainty`]).
    pub attitude_bridged: bool,
}

/// A counter-rotating pair's result for one revolution (a row of `pairs.csv`).
///
/// On a rigid rig every rotation of the frame flips sign with the sense of
/// rotation, so the pair's `tilt_*` holds only what does not (0 for a rigid
/// rig; under the patent's eq 1, the deflection), and `omega_*` is the
/// frame's total rate (Earth + base), whatever the site (METHOD §5, §9).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PairRow {
    /// Pair index in the manifest.
    pub pair: u32,
    /// The forward gyro's revolution number.
    pub revolution: i64,
    /// Mean of the two gyros' `mid_s`, s.
    pub time_s: f64,
    /// The frame's rate about x, ωx less the Earth rate when a site is given, °/h.
    pub frame_rate_x_deg_h: f64,
    /// The frame's rate about z, ωz less the Earth rate when a site is given, °/h.
    pub frame_rate_z_deg_h: f64,
    /// 1σ of `frame_rate_x_deg_h` (and of `omega_x_deg_h`), °/h.
    pub frame_rate_x_sigma_deg_h: f64,
    /// 1σ of `frame_rate_z_deg_h` (and of `omega_z_deg_h`), °/h.
    pub frame_rate_z_sigma_deg_h: f64,
    /// The frame's orientation change about x since the first valid
    /// revolution (running integral of `frame_rate_x_deg_h`), µrad.
    pub attitude_x_urad: f64,
    /// The orientation change about z, µrad.
    pub attitude_z_urad: f64,
    /// 1σ of `attitude_x_urad`, µrad.
    pub attitude_x_sigma_urad: f64,
    /// 1σ of `attitude_z_urad`, µrad.
    pub attitude_z_sigma_urad: f64,
    /// θz = (C_f + C_b)/2, µrad.
    pub tilt_z_urad: f64,
    /// θx = (S_f + S_b)/2, µrad.
    pub tilt_x_urad: f64,
    /// 1σ of `tilt_z_urad`, µrad.
    pub tilt_z_sigma_urad: f64,
    /// 1σ of `tilt_x_urad`, µrad.
    pub tilt_x_sigma_urad: f64,
    /// Non-co-rotating rate ωx = w·(C_b − C_f)/2, °/h.
    pub omega_x_deg_h: f64,
    /// Non-co-rotating rate ωz = w·(S_f − S_b)/2, °/h.
    pub omega_z_deg_h: f64,
    /// Latitude implied by ωz, deg.
    pub latitude_deg: f64,
    /// Azimuth candidate α from ωx, deg in [0, 360).
    pub azimuth_deg: f64,
    /// The other candidate 180° − α, deg.
    pub azimuth_alt_deg: f64,
    /// Both revolutions complete and valid.
    pub valid: bool,
    /// Whether an invalid or missing revolution was bridged in the attitude
    /// before this row.
    pub attitude_bridged: bool,
}

/// The least-squares fit of one revolution, before any Earth correction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// C = θz − ωx/ωr, rad (rate-input gain divided out).
    pub c: f64,
    /// S = θx + ωz/ωr, rad.
    pub s: f64,
    /// RMS residual, rad.
    pub residual: f64,
    /// Whether the 2×2 system was well conditioned.
    pub conditioned: bool,
}

/// A partial revolution's fit is valid only while its noise gain — the
/// square root of the largest eigenvalue of the inverse normal matrix,
/// against a complete revolution's `2/n` — stays within this factor: a fit
/// at most 3× noisier than a complete revolution's. (A 4-sample partial
/// at 0.05 rotations/s has a gain of 140.)
pub const MAX_NOISE_GAIN: f64 = 3.0;

/// Solves the 2×2 normal equations of `y = C cos φ + S sin φ`, with the
/// data's sums from `stats` and the phase's from `weights`; `n` is the
/// plan's samples per revolution.
///
/// The fit is marked ill-conditioned when its noise gain exceeds
/// [`MAX_NOISE_GAIN`] (a partial revolution spanning little phase).
pub fn fit(stats: &RevStats, weights: &WeightSums, gain: f64, n: f64) -> Fit {
    let (scc, sss, scs) = (weights.cos2, weights.sin2, weights.cos_sin);
    let det = scc * sss - scs * scs;
    let conditioned = weights.count >= 4 && noise_gain(weights, n) <= MAX_NOISE_GAIN;
    let c = (stats.sum_y_cos * sss - stats.sum_y_sin * scs) / det;
    let s = (stats.sum_y_sin * scc - stats.sum_y_cos * scs) / det;
    let res = stats.sum_y2 - 2.0 * c * stats.sum_y_cos - 2.0 * s * stats.sum_y_sin
        + c * c * scc
        + 2.0 * c * s * scs
        + s * s * sss;
    Fit {
        c: c / gain,
        s: s / gain,
        residual: (res.max(0.0) / weights.count.max(1) as f64).sqrt(),
        conditioned,
    }
}

/// Solves every revolution of one gyro from its kept statistics (one per
/// revolution of `plan`; panics otherwise). `site` enables the Earth correction.
pub fn gyro_rows(
    gyro: u32,
    plan: &Plan,
    stats: &[RevStats],
    site: Option<&Site>,
) -> Vec<RevolutionRow> {
    assert_eq!(
        stats.len(),
        plan.revolutions().len(),
        "gyro {gyro}: {} statistics for {} revolutions",
        stats.len(),
        plan.revolutions().len()
    );
    let table = PhaseTable::new(plan);
    let mut maker = RowMaker::new(gyro, plan, &table, site);
    plan.revolutions()
        .iter()
        .zip(stats)
        .map(|(rev, st)| maker.row(&rev, st))
        .collect()
}

/// Everything the solve of one gyro's revolutions needs, computed once per
/// gyro: [`RowMaker::row`] turns one revolution's [`RevStats`] into its row.
/// It is the sink's half of every backend's run ([`solve_all`]): the one
/// solve, whatever computed the statistics.
#[derive(Clone, Copy, Debug)]
pub struct RowMaker<'a> {
    gyro: u32,
    table: &'a PhaseTable,
    rotation: Rotation,
    gain: f64,
    /// Earth corrections to add, rad: θz = C + ωx/ωr, θx = S − ωz/ωr.
    dz: f64,
    dx: f64,
    fs: f64,
    n: f64,
    period: f64,
    omega_r: f64,
    earth_corrected: bool,
    /// The measured phase and timing convention, when not nominal.
    phase: Option<&'a GyroPhase>,
    /// The interval-averaging gain of the fundamental (1 when instantaneous).
    amplitude: f64,
    /// What the phase offset of a revolution needs of the plan.
    lags: PhaseLags,
}

impl<'a> RowMaker<'a> {
    /// The solve of gyro `gyro` with `plan` and its phase `table`; `site`
    /// enables the Earth correction.
    pub fn new(gyro: u32, plan: &Plan, table: &'a PhaseTable, site: Option<&Site>) -> RowMaker<'a> {
        let omega_r = plan.omega_r();
        let (wx, wz) = site.map(earth::earth_rate_xz).unwrap_or((0.0, 0.0));
        RowMaker {
            gyro,
            table,
            rotation: Rotation::default(),
            gain: plan.fundamental_gain(),
            dz: wx / omega_r,
            dx: -wz / omega_r,
            fs: plan.sample_rate_hz(),
            n: plan.samples_per_revolution(),
            period: plan.period_s(),
            omega_r,
            earth_corrected: site.is_some(),
            phase: None,
            amplitude: 1.0,
            lags: PhaseLags::of(plan),
        }
    }

    /// The same solve with each revolution's (C, S) and pick pairs rotated
    /// back by `phase`'s offset for it and divided by its interval-averaging
    /// gain ([`crate::measured_phase`]); `plan` must be the one `new` had.
    pub fn with_phase(mut self, plan: &Plan, phase: &'a GyroPhase) -> RowMaker<'a> {
        if !phase.is_nominal() {
            self.phase = Some(phase);
            self.amplitude = phase.amplitude_gain(plan);
            self.lags = PhaseLags::of(plan);
        }
        self
    }

    /// The row of revolution `rev` with statistics `st`.
    #[inline]
    pub fn row(&mut self, rev: &Revolution, st: &RevStats) -> RevolutionRow {
        let (gain, dz, dx) = (self.gain, self.dz, self.dx);
        let weights = self
            .table
            .weight_sums(rev, self.rotation.of(self.table, rev));
        let mut f = fit(st, &weights, gain, self.n);
        let valid = st.is_valid() && f.conditioned;
        let nan_unless = |x: f64| if valid { x } else { f64::NAN };
        // The picks as (C, S) pairs: phase 0 and π/2, π and 3π/2.
        let mut picks = [
            st.picks[0] / gain,
            st.picks[1] / gain,
            -st.picks[2] / gain,
            -st.picks[3] / gain,
        ];
        if let Some(phase) = self.phase {
            // The data's phase is the plan's plus δ: y = C cos(φ + δ) +
            // S sin(φ + δ) was fitted as (C cos δ + S sin δ, −C sin δ +
            // S cos δ); rotate back by δ.
            let delta = phase.offset(self.lags.omega_r, self.lags.half, self.lags.full, rev);
            let (sd, cd) = delta.sin_cos();
            // The local rate's excess ρ scales the signal by 1/(1 + ρ).
            let rho = phase.rate_excess(self.lags.omega_r / self.fs, self.lags.full, rev);
            let gain = (1.0 + rho) / self.amplitude;
            let back = |c: f64, s: f64| ((c * cd - s * sd) * gain, (c * sd + s * cd) * gain);
            (f.c, f.s) = back(f.c, f.s);
            (picks[0], picks[1]) = back(picks[0], picks[1]);
            (picks[2], picks[3]) = back(picks[2], picks[3]);
        }
        let pick = |q: usize, corr: f64| nan_unless((picks[q] + corr) * URAD);
        let (cz, cx) = (f.c + dz, f.s + dx);
        RevolutionRow {
            gyro: self.gyro,
            revolution: rev.index,
            start_s: rev.phase_zero / self.fs,
            mid_s: (rev.phase_zero + self.n) / self.fs,
            frame_rate_x_deg_h: nan_unless(-self.omega_r * cz * RAD_S_TO_DEG_H),
            frame_rate_z_deg_h: nan_unless(self.omega_r * cx * RAD_S_TO_DEG_H),
            // Filled by `uncertainty::annotate_gyro`, which needs the neighbours.
            frame_rate_x_sigma_deg_h: f64::NAN,
            frame_rate_z_sigma_deg_h: f64::NAN,
            attitude_x_urad: f64::NAN,
            attitude_z_urad: f64::NAN,
            attitude_x_sigma_urad: f64::NAN,
            attitude_z_sigma_urad: f64::NAN,
            tilt_z_sigma_urad: f64::NAN,
            tilt_x_sigma_urad: f64::NAN,
            attitude_bridged: false,
            tilt_z_urad: nan_unless((f.c + dz) * URAD),
            tilt_x_urad: nan_unless((f.s + dx) * URAD),
            tilt_z_uncorrected_urad: nan_unless(f.c * URAD),
            tilt_x_uncorrected_urad: nan_unless(f.s * URAD),
            tilt_z_q0_urad: pick(0, dz),
            tilt_x_q1_urad: pick(1, dx),
            tilt_z_q2_urad: pick(2, dz),
            tilt_x_q3_urad: pick(3, dx),
            rate_offset_deg_h: if st.is_valid() && weights.count > 0 {
                st.rate_sum / (weights.count as f64 * self.period) * RAD_S_TO_DEG_H
            } else {
                f64::NAN
            },
            residual_urad: nan_unless(f.residual * URAD),
            samples: weights.count as u32,
            complete: rev.complete,
            valid,
            timing_ok: true,
            earth_corrected: self.earth_corrected,
        }
    }
}

/// What [`GyroPhase::offset`] needs of a plan: ωr and the lags rounded to
/// whole samples (the residual phase is slow, so the nearest sample does).
#[derive(Clone, Copy, Debug)]
struct PhaseLags {
    omega_r: f64,
    half: usize,
    full: usize,
}

impl PhaseLags {
    fn of(plan: &Plan) -> PhaseLags {
        PhaseLags {
            omega_r: plan.omega_r(),
            half: plan.half().samples().round() as usize,
            full: plan.full().samples().round() as usize,
        }
    }
}

/// The noise gain of a fit with the data-independent sums `w` against a
/// complete revolution of `n` window starts (white noise: `√(λ_max(N⁻¹)·n/2)`).
pub fn noise_gain(w: &WeightSums, n: f64) -> f64 {
    let (a, b, c) = (w.cos2, w.sin2, w.cos_sin);
    let det = a * b - c * c;
    if det.is_nan() || det <= 0.0 {
        return f64::INFINITY;
    }
    // The smallest eigenvalue of N = [[a, c], [c, b]].
    let mid = 0.5 * (a + b);
    let lambda_min = mid - (0.25 * (a - b) * (a - b) + c * c).sqrt();
    if lambda_min.is_nan() || lambda_min <= 0.0 {
        return f64::INFINITY;
    }
    (0.5 * n / lambda_min).sqrt()
}

impl MakeRow<RevolutionRow> for RowMaker<'_> {
    #[inline]
    fn make(&mut self, revolution: &Revolution, stats: &RevStats) -> RevolutionRow {
        self.row(revolution, stats)
    }
}

/// The phase tables of `plans` (what [`RowMaker`]s borrow).
pub fn phase_tables(plans: &[Plan]) -> Vec<PhaseTable> {
    plans.iter().map(PhaseTable::new).collect()
}

/// Every gyro's solved rows, gyro-major, and each gyro's range of them:
/// `backend` streams its statistics into a table of rows, each solved as it
/// arrives ([`RowMaker`]), so no statistics are kept.
pub fn solve_all(
    backend: &dyn Backend,
    channels: &[Channel<'_>],
    plans: &[Plan],
    site: Option<&Site>,
    progress: &Progress,
) -> Result<(Vec<RevolutionRow>, Vec<Range<usize>>)> {
    solve_all_with(backend, channels, plans, &[], site, progress)
}

/// [`solve_all`] with each gyro's measured phase and timing convention
/// (`phases[g]` for gyro g; an empty slice: all nominal), corrected on the
/// host ([`RowMaker::with_phase`]), whatever the backend.
pub fn solve_all_with(
    backend: &dyn Backend,
    channels: &[Channel<'_>],
    plans: &[Plan],
    phases: &[GyroPhase],
    site: Option<&Site>,
    progress: &Progress,
) -> Result<(Vec<RevolutionRow>, Vec<Range<usize>>)> {
    let tables = phase_tables(plans);
    let makers = plans
        .iter()
        .zip(&tables)
        .enumerate()
        .map(|(g, (p, t))| {
            let maker = RowMaker::new(g as u32, p, t, site);
            match phases.get(g) {
                Some(phase) => maker.with_phase(p, phase),
                None => maker,
            }
        })
        .collect();
    let mut table = Table::new(plans, makers);
    backend.stream(channels, plans, &mut table, progress)?;
    table.finish()
}

/// Every gyro's rows from kept statistics (`stats[g]` one per revolution of
/// `plans[g]`), gyro-major, and each gyro's range; an error when the
/// lengths do not match.
pub fn solve_rows(
    plans: &[Plan],
    stats: &[Vec<RevStats>],
    site: Option<&Site>,
) -> Result<(Vec<RevolutionRow>, Vec<Range<usize>>)> {
    if plans.len() != stats.len()
        || plans
            .iter()
            .zip(stats)
            .any(|(p, s)| p.revolutions().len() != s.len())
    {
        return Err(Error::Backend(format!(
            "statistics for {:?} revolutions per gyro, plans with {:?}",
            stats.iter().map(Vec::len).collect::<Vec<_>>(),
            plans
                .iter()
                .map(|p| p.revolutions().len())
                .collect::<Vec<_>>()
        )));
    }
    let tables = phase_tables(plans);
    let makers = plans
        .iter()
        .zip(&tables)
        .enumerate()
        .map(|(g, (p, t))| RowMaker::new(g as u32, p, t, site))
        .collect();
    let mut table = Table::new(plans, makers);
    let parts: Vec<(usize, usize)> = stats.iter().map(Vec::len).enumerate().collect();
    let mut writers = table.writers(&parts)?;
    writers
        .par_iter_mut()
        .zip(plans)
        .zip(stats)
        .for_each(|((w, plan), st)| {
            for (rev, s) in plan.revolutions().iter().zip(st) {
                w.push(&rev, s);
            }
        });
    drop(writers);
    table.finish()
}

impl RevolutionRow {
    /// Flags the row for a timing fault: invalid, with no numbers.
    pub fn flag_timing(&mut self) {
        self.timing_ok = false;
        self.valid = false;
        for x in [
            &mut self.tilt_z_urad,
            &mut self.tilt_x_urad,
            &mut self.tilt_z_uncorrected_urad,
            &mut self.tilt_x_uncorrected_urad,
            &mut self.tilt_z_q0_urad,
            &mut self.tilt_x_q1_urad,
            &mut self.tilt_z_q2_urad,
            &mut self.tilt_x_q3_urad,
            &mut self.rate_offset_deg_h,
            &mut self.residual_urad,
        ] {
            *x = f64::NAN;
        }
    }
}

/// Solves a counter-rotating pair revolution by revolution (METHOD §5).
///
/// Revolutions are matched by their phase-0 instants: the reverse revolution
/// whose phase 0 lies nearest the forward one's (within half a period). Each
/// gyro is evaluated at its own phases, so the phases need not agree.
///
/// `site` (when given) is removed from the frame rate columns; `omega_*`
/// stay the total rate. The σ columns combine the two gyros' (independent)
/// σ; the attitude integrates the frame rate over the matched revolutions
/// ([`crate::uncertainty::integrate_attitude`]).
pub fn pair_rows(
    pair: u32,
    forward: (&Plan, &[RevolutionRow]),
    reverse: (&Plan, &[RevolutionRow]),
    site: Option<&Site>,
) -> Vec<PairRow> {
    let (earth_x, earth_z) = site.map(earth::earth_rate_xz).unwrap_or((0.0, 0.0));
    let (fplan, frows) = forward;
    let (rplan, rrows) = reverse;
    let n = fplan.samples_per_revolution();
    let shift = pair_shift(fplan, rplan);
    let w = fplan.omega_r().abs();
    let first_reverse = rrows.first().map_or(0, |r| r.revolution);
    let mut rows: Vec<PairRow> = frows
        .iter()
        .filter(|f| f.revolution >= 0 && f.complete)
        .filter_map(|f| {
            let k = f.revolution + shift;
            // Rows are in revolution order, one per revolution from the
            // first one's number on: the match is found by position.
            let at = usize::try_from(k - first_reverse).ok()?;
            let b = rrows.get(at).filter(|r| r.revolution == k && r.complete)?;
            Some(pair_row(pair, f, b, w, (earth_x, earth_z)))
        })
        .collect();
    uncertainty::integrate_attitude(
        &mut rows,
        fplan.period_s(),
        uncertainty::neighbour_correlation(n),
    );
    rows
}

/// The revolution shift of a pair: reverse revolution `k + shift` is
/// matched with forward revolution `k` (their phase-0 instants nearest).
pub(crate) fn pair_shift(fplan: &Plan, rplan: &Plan) -> i64 {
    let n = fplan.samples_per_revolution();
    ((fplan.first_phase_zero() - rplan.first_phase_zero()) / n).round() as i64
}

/// The pair row of forward row `f` and its matched reverse row `b`
/// ([`pair_rows`]); `w` is |ωr|, `earth` the Earth rate (x, z) removed from
/// the frame rate columns (zeros without a site). The attitude columns are
/// left NaN for the integration.
pub(crate) fn pair_row(
    pair: u32,
    f: &RevolutionRow,
    b: &RevolutionRow,
    w: f64,
    earth: (f64, f64),
) -> PairRow {
    let (earth_x, earth_z) = earth;
    let half_quadrature = |a: f64, b: f64| 0.5 * (a * a + b * b).sqrt();
    let valid = f.valid && b.valid;
    let (cf, sf) = (
        f.tilt_z_uncorrected_urad / URAD,
        f.tilt_x_uncorrected_urad / URAD,
    );
    let (cb, sb) = (
        b.tilt_z_uncorrected_urad / URAD,
        b.tilt_x_uncorrected_urad / URAD,
    );
    let wx = w * (cb - cf) / 2.0;
    let wz = w * (sf - sb) / 2.0;
    let lat = earth::latitude_deg(wz);
    let [az, az_alt] = earth::azimuth_candidates_deg(wx, lat);
    // σ of C and S (rad) from the single gyros' columns.
    let (sc, ss) = (
        half_quadrature(f.tilt_z_sigma_urad, b.tilt_z_sigma_urad) / URAD,
        half_quadrature(f.tilt_x_sigma_urad, b.tilt_x_sigma_urad) / URAD,
    );
    PairRow {
        pair,
        revolution: f.revolution,
        time_s: 0.5 * (f.mid_s + b.mid_s),
        frame_rate_x_deg_h: (wx - earth_x) * RAD_S_TO_DEG_H,
        frame_rate_z_deg_h: (wz - earth_z) * RAD_S_TO_DEG_H,
        frame_rate_x_sigma_deg_h: w * sc * RAD_S_TO_DEG_H,
        frame_rate_z_sigma_deg_h: w * ss * RAD_S_TO_DEG_H,
        attitude_x_urad: f64::NAN,
        attitude_z_urad: f64::NAN,
        attitude_x_sigma_urad: f64::NAN,
        attitude_z_sigma_urad: f64::NAN,
        tilt_z_urad: (cf + cb) / 2.0 * URAD,
        tilt_x_urad: (sf + sb) / 2.0 * URAD,
        tilt_z_sigma_urad: sc * URAD,
        tilt_x_sigma_urad: ss * URAD,
        omega_x_deg_h: wx * RAD_S_TO_DEG_H,
        omega_z_deg_h: wz * RAD_S_TO_DEG_H,
        latitude_deg: lat,
        azimuth_deg: az,
        azimuth_alt_deg: az_alt,
        valid,
        attitude_bridged: false,
    }
}

/// Mean, standard deviation, count and the standard error of the mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stat {
    /// Arithmetic mean (NaN when empty).
    pub mean: f64,
    /// Sample standard deviation (NaN with fewer than 2 values).
    pub std: f64,
    /// Number of values.
    pub count: usize,
    /// Standard error of the mean, accounting for the correlation between
    /// neighbouring revolutions ([`crate::uncertainty::mean_sem`]; NaN with
    /// fewer than 2 values).
    pub sem: f64,
}

impl Stat {
    /// The statistics of the finite values of `values` (for small sets:
    /// they are collected first; tables use [`column_stats`]).
    pub fn of(values: impl Iterator<Item = f64>) -> Stat {
        let v: Vec<f64> = values.collect();
        let [stat] = column_stats(&v, |_| true, |&x| [x]);
        stat
    }
}

/// The [`Stat`] of each of `N` columns of the `rows` that `keep` accepts
/// (each column's non-finite values skipped; `rows` in revolution order,
/// for the standard error): two passes over the rows for all columns
/// together, since at 5 M rows one pass per column costs more than
/// computing the rows.
pub fn column_stats<R, const N: usize>(
    rows: &[R],
    keep: impl Fn(&R) -> bool,
    columns: impl Fn(&R) -> [f64; N],
) -> [Stat; N] {
    let mut gather = ColumnGather::with_capacity(rows.len());
    for r in rows.iter().filter(|r| keep(r)) {
        gather.push(columns(r));
    }
    gather.finish()
}

/// [`column_stats`] in two steps, so that the rows can be gathered during
/// a pass made for something else: [`ColumnGather::push`] each kept row's
/// columns, in row order, then [`ColumnGather::finish`].
///
/// The finite values of each column are kept (and summed, in row order);
/// `finish` then runs a tight second pass per column: the same operations
/// in the same order as a second pass over the rows, without reading every
/// row again (at 5 M rows of 200 B the passes over the table, not the
/// arithmetic, were the cost).
#[derive(Clone, Debug)]
pub struct ColumnGather<const N: usize> {
    values: [Vec<f64>; N],
    sum: [f64; N],
}

impl<const N: usize> ColumnGather<N> {
    /// Room for `rows` rows without reallocating.
    pub fn with_capacity(rows: usize) -> ColumnGather<N> {
        ColumnGather {
            values: std::array::from_fn(|_| Vec::with_capacity(rows)),
            sum: [0.0; N],
        }
    }

    /// The next kept row's columns (non-finite values are skipped).
    #[inline]
    pub fn push(&mut self, columns: [f64; N]) {
        for ((s, v), x) in self.sum.iter_mut().zip(&mut self.values).zip(columns) {
            if x.is_finite() {
                *s += x;
                v.push(x);
            }
        }
    }

    /// Each column's [`Stat`].
    pub fn finish(&self) -> [Stat; N] {
        std::array::from_fn(|i| {
            let v = &self.values[i];
            let mut pass = StatPass::new(self.sum[i], v.len());
            pass.push_all(v);
            pass.finish()
        })
    }
}

/// The second pass of a [`Stat`] of `count` finite values whose sum (in
/// order) is known: the values pushed again, in order ([`StatPass::push_all`],
/// at once or in pieces: the same operations either way), then
/// [`StatPass::finish`].
#[derive(Clone, Debug)]
pub(crate) struct StatPass {
    count: usize,
    mean: f64,
    sem: uncertainty::Sem,
}

impl StatPass {
    pub(crate) fn new(sum: f64, count: usize) -> StatPass {
        let mean = sum / count as f64;
        StatPass {
            count,
            mean,
            sem: uncertainty::Sem::new(count, mean),
        }
    }

    /// The next values, in order.
    #[inline]
    pub(crate) fn push_all(&mut self, values: &[f64]) {
        self.sem.push_all(values);
    }

    pub(crate) fn finish(self) -> Stat {
        let (count, mean) = (self.count, self.mean);
        // Σ (x − mean)² in order, for the standard deviation and the SEM.
        let dev = self.sem.sum_sq_dev();
        Stat {
            mean: if count == 0 { f64::NAN } else { mean },
            std: if count > 1 {
                (dev / (count - 1) as f64).sqrt()
            } else {
                f64::NAN
            },
            count,
            sem: self.sem.finish(),
        }
    }
}
