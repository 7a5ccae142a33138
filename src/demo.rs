//! The demo's computation, independent of the command line: the patent's
//! experiment (JP2016-161361A example 1: a TA4265-class FOG, 0.05–2
//! rotations/s, λ = 36°, α = 0) simulated under rigid-body physics
//! (METHOD §9), processed, and every printed figure set beside its 1σ
//! (spinoff's own σ / SEM columns), the σ that METHOD §9 predicts from the
//! angle random walk N, and the simulation's truth.
//!
//! Four short recordings, each under `out/`:
//! - `recording`, `results`: the patent's six counter-rotating pairs on a
//!   base with a static tilt (x 40, z −25 µrad), Earth rate only. The tilt
//!   is invisible (single gyros' Earth-corrected frame rates and the pair's
//!   tilt ≈ 0); the pairs find north.
//! - `eq1/`: the same tilt under the patent's eq 1 (`physics = "patent-eq1"`):
//!   what eq 1 would have predicted, measured.
//! - `turning-ta4265/`: the base turning at a few °/h (mrad over minutes),
//!   tracked as frame rate and orientation change by a TA4265-class pair.
//! - `turning-nav/`: the base turning at a few hundredths of a °/h (µrad
//!   scale), tracked by a navigation-grade FOG (ARW 0.002 °/√h).
//!
//! Predicted σ (METHOD §9, N the ARW in rad/√s, T the period, T_run the
//! span of the revolutions used): per revolution σ(Ω) ≈ 1.12·N/√T for one
//! gyro; the mean over a run ≈ 1.4·N/√T_run for one gyro and ≈ 1.0·N/√T_run
//! for a pair; the orientation change (the running integral) ≈ 1.4·N·√T_run
//! and 1.0·N·√T_run (about z times [`S_OVER_C`]); the pair's tilt ≈ (1.0·N/√T_run)/|ωr|; latitude and
//! azimuth σ(Ω)/(ωe·cos λ) (at α = 0).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::backend::{BackendKind, Engine};
use crate::earth::{OMEGA_EARTH_RAD_S, RAD_S_TO_DEG_H};
use crate::error::{Error, Result};
use crate::output::{OutputOptions, write_results};
use crate::process::{Results, process};
use crate::progress::Progress;
use crate::recording::Recording;
use crate::sim::{SensorParams, SimConfig, Simulated, simulate};

/// The patent's rotation rates, rotations per second.
pub const RATES_HZ: [f64; 6] = [2.0, 1.0, 0.5, 0.2, 0.1, 0.05];
/// Length of the static-tilt / north-finding recording, s.
pub const NORTH_DURATION_S: f64 = 600.0;
/// Length of the eq-1 recording, s.
pub const EQ1_DURATION_S: f64 = 200.0;
/// Length of each turning-base recording, s.
pub const TURNING_DURATION_S: f64 = 400.0;
/// The static base tilt (and the eq-1 deflection), x and z, µrad.
pub const TILT_URAD: (f64, f64) = (40.0, -25.0);
/// The TA4265 pair's turning base: rates about x and z, °/h.
pub const TURN_TA4265_DEG_H: (f64, f64) = (5.0, -3.0);
/// The navigation-grade pair's turning base: rates about x and z, °/h.
pub const TURN_NAV_DEG_H: (f64, f64) = (0.05, -0.03);
/// The navigation-grade gyro's angle random walk, °/√h.
pub const NAV_ARW_DEG_RTH: f64 = 0.002;
/// σ(S)/σ(C) of one revolution's fit under ARW, 0.210/0.178
/// ([`crate::uncertainty`]: S's weights peak mid-revolution, where the two
/// lags' windows overlap least). The orientation change about z sums the
/// S's, so its predicted σ is METHOD §9's times this.
pub const S_OVER_C: f64 = 0.210 / 0.178;
/// The rotation rate of the single-rate sections, rotations per second.
pub const RATE_HZ: f64 = 1.0;

/// One printed number: spinoff's value, its reported 1σ, the σ METHOD §9
/// predicts, and the truth, all in `unit`.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// What it is.
    pub name: String,
    /// The unit of every field.
    pub unit: &'static str,
    /// Decimals printed.
    pub decimals: usize,
    /// spinoff's value.
    pub value: f64,
    /// spinoff's 1σ of it (σ column, SEM, or propagated from them).
    pub sigma: f64,
    /// The σ METHOD §9 predicts from the sensor's ARW.
    pub predicted_sigma: f64,
    /// The simulation's truth (`None`: a σ-only figure).
    pub truth: Option<f64>,
    /// Where `sigma` comes from.
    pub sigma_from: SigmaFrom,
}

/// The origin of a figure's σ, which sets how closely it can match the
/// prediction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SigmaFrom {
    /// A standard error of the mean over this many revolutions (batch
    /// means over ⌊√K⌋ batches, [`crate::uncertainty::mean_sem`]).
    Sem {
        /// Revolutions K behind the mean.
        revolutions: usize,
    },
    /// The ARW noise model scaled by residuals pooled over many revolutions
    /// (per-revolution σ, the attitude's σ).
    NoiseModel,
}

/// How much a Gauss–Markov rate-offset drift (rms `drift_deg_h`,
/// correlation time `drift_tau_s`) raises the σ of a gyro spun at
/// `rotation_hz` above the ARW-only prediction for ARW `arw_deg_rth`:
/// over times ≪ τ the drift is a rate random walk of density
/// K = σ_d·√(2/τ), whose angle spectrum K²/ω⁴ stands against the ARW's
/// N²/ω²; compared at the rotation frequency ωr, where the fit reads,
/// the factor is √(1 + K²/(N²·ωr²)) (1.5 for the TA4265 at 0.05
/// rotations/s, 1.002 at 1).
pub fn drift_factor(drift_deg_h: f64, drift_tau_s: f64, arw_deg_rth: f64, rotation_hz: f64) -> f64 {
    let k = drift_deg_h / RAD_S_TO_DEG_H * (2.0 / drift_tau_s).sqrt();
    let n = arw_rad_rts(arw_deg_rth);
    let wr = std::f64::consts::TAU * rotation_hz.abs();
    (1.0 + (k / (n * wr)).powi(2)).sqrt()
}

impl Figure {
    /// The text printed for it: `value ± σ [predicted σ]` (or `σ [predicted]`
    /// for a σ-only figure).
    pub fn text(&self) -> String {
        let n = |v: f64| fmt_d(v, self.decimals);
        match self.truth {
            Some(_) => format!(
                "{} ± {} [{}]",
                n(self.value),
                n(self.sigma),
                n(self.predicted_sigma)
            ),
            None => format!("{} [{}]", n(self.sigma), n(self.predicted_sigma)),
        }
    }

    /// The truth as printed.
    pub fn truth_text(&self) -> String {
        self.truth
            .map_or_else(String::new, |t| fmt_d(t, self.decimals))
    }
}

/// Section 1: a static base tilt under rigid-body physics, and under eq 1.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticTilt {
    /// The forward gyro's Earth-corrected frame rate about x and z, °/h.
    pub single_frame_rate_deg_h: [Figure; 2],
    /// The pair's tilt z and x, µrad.
    pub pair_tilt_urad: [Figure; 2],
    /// The pair's tilt z and x from the same tilt simulated with eq 1, µrad.
    pub eq1_pair_tilt_urad: [Figure; 2],
    /// One gyro's per-revolution σ of the frame rate about x (median), °/h.
    pub per_revolution_sigma_deg_h: Figure,
}

/// Section 2: north finding by one pair.
#[derive(Clone, Debug, PartialEq)]
pub struct NorthRow {
    /// |rotation rate|, rotations per second.
    pub rotation_hz: f64,
    /// Latitude, deg.
    pub latitude_deg: Figure,
    /// The azimuth candidates α and 180° − α, deg (each within 180° of its truth).
    pub azimuth_deg: [Figure; 2],
}

/// Section 3: the base turning, tracked by one sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracking {
    /// The sensor, in words.
    pub sensor: String,
    /// The base's rates about x and z, °/h.
    pub base_rate_deg_h: (f64, f64),
    /// The base's own turn over the attitude span (x, z), in the attitude's unit.
    pub base_turn: (f64, f64),
    /// The forward gyro's frame rate x, z, °/h.
    pub single_frame_rate_deg_h: [Figure; 2],
    /// The forward gyro's orientation change x, z.
    pub single_attitude: [Figure; 2],
    /// The pair's frame rate x, z, °/h.
    pub pair_frame_rate_deg_h: [Figure; 2],
    /// The pair's orientation change x, z.
    pub pair_attitude: [Figure; 2],
}

/// Every figure the demo prints; [`fmt::Display`] prints the screen.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoReport {
    /// The TA4265-class sensor's ARW, °/√h.
    pub arw_deg_rth: f64,
    /// N·√(10 min), µrad: the integrated angle's random walk.
    pub angle_walk_10min_urad: f64,
    /// Section 1.
    pub static_tilt: StaticTilt,
    /// Section 2, one row per rate.
    pub north: Vec<NorthRow>,
    /// Section 3: TA4265-class, then navigation-grade.
    pub tracking: Vec<Tracking>,
    /// The main recording's manifest (`out/recording/manifest.toml`).
    pub manifest: PathBuf,
    /// The main results folder (`out/results`).
    pub results_dir: PathBuf,
    /// Backend name, detail, bytes processed and kernel seconds of the main run.
    pub backend: (String, String, u64, f64),
}

impl DemoReport {
    /// Every printed figure (the Display prints exactly these, one `±` each,
    /// or a `[…]` for σ-only figures).
    pub fn figures(&self) -> Vec<&Figure> {
        let s = &self.static_tilt;
        let mut v: Vec<&Figure> = Vec::new();
        v.extend(&s.single_frame_rate_deg_h);
        v.extend(&s.pair_tilt_urad);
        v.extend(&s.eq1_pair_tilt_urad);
        v.push(&s.per_revolution_sigma_deg_h);
        for n in &self.north {
            v.push(&n.latitude_deg);
            v.extend(&n.azimuth_deg);
        }
        for t in &self.tracking {
            v.extend(&t.single_frame_rate_deg_h);
            v.extend(&t.single_attitude);
            v.extend(&t.pair_frame_rate_deg_h);
            v.extend(&t.pair_attitude);
        }
        v
    }
}

/// `label  a ± σ [p]   b ± σ [p]   truth ta, tb unit`.
fn line2(f: &mut fmt::Formatter<'_>, label: &str, figs: &[Figure; 2]) -> fmt::Result {
    writeln!(
        f,
        "  {label:<29} {:>24} {:>24}  truth {}, {} {}",
        figs[0].text(),
        figs[1].text(),
        figs[0].truth_text(),
        figs[1].truth_text(),
        figs[0].unit
    )
}

impl fmt::Display for DemoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.static_tilt;
        writeln!(
            f,
            "spinoff demo: JP2016-161361A example 1 as a real gyro records it (rigid body, METHOD §9)"
        )?;
        writeln!(
            f,
            "TA4265-class FOG: ARW N = {} °/√h, drift 3 °/h, 100 Hz, ±180° wrap; λ = 36°, α = 0",
            self.arw_deg_rth
        )?;
        writeln!(
            f,
            "N·√t = {:.0} µrad after 10 min: it tracks mrad; µrad needs a navigation-grade gyro",
            self.angle_walk_10min_urad
        )?;
        writeln!(
            f,
            "a ± σ [p]: spinoff's value ± its own 1σ [σ predicted from N, METHOD §9]; truth from the simulator"
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "1. A static base tilt (x {}, z {} µrad) is invisible: pair at {RATE_HZ} rot/s, {NORTH_DURATION_S} s",
            TILT_URAD.0, TILT_URAD.1
        )?;
        line2(f, "f1.00 frame rate x, z", &s.single_frame_rate_deg_h)?;
        line2(f, "pair tilt z, x", &s.pair_tilt_urad)?;
        writeln!(
            f,
            "  {:<29} {:>24} (one gyro, one revolution, x)",
            "per-revolution σ °/h",
            s.per_revolution_sigma_deg_h.text()
        )?;
        writeln!(
            f,
            "  eq 1 would have predicted the tilt itself (same pair, physics = \"patent-eq1\", {EQ1_DURATION_S} s):"
        )?;
        line2(f, "eq-1 pair tilt z, x", &s.eq1_pair_tilt_urad)?;
        writeln!(
            f,
            "  (eq 1 adds the deflection to the output; a gyro integrates ω·p, and a static tilt turns nothing)"
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "2. North finding by each pair (Earth rate only; no site data used), {NORTH_DURATION_S} s"
        )?;
        writeln!(
            f,
            "  {:>5}  {:>22}  {:>22}  {:>22}",
            "rot/s", "latitude °", "azimuth α °", "180° − α °"
        )?;
        for n in &self.north {
            writeln!(
                f,
                "  {:>5.2}  {:>22}  {:>22}  {:>22}",
                n.rotation_hz,
                n.latitude_deg.text(),
                n.azimuth_deg[0].text(),
                n.azimuth_deg[1].text()
            )?;
        }
        if let Some(n) = self.north.first() {
            writeln!(
                f,
                "  truth  {:>22}  {:>22}  {:>22}",
                n.latitude_deg.truth_text(),
                n.azimuth_deg[0].truth_text(),
                n.azimuth_deg[1].truth_text()
            )?;
        }
        writeln!(
            f,
            "  below 0.5 rot/s the TA4265's 3 °/h drift (a rate random walk over T) adds to ARW: σ exceeds [p]"
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "3. The base turning, tracked as frame rate (Earth removed) and orientation change, {TURNING_DURATION_S} s at {RATE_HZ} rot/s"
        )?;
        for t in &self.tracking {
            writeln!(
                f,
                "  {}; base x {} °/h, z {} °/h (turns {}, {} {})",
                t.sensor,
                t.base_rate_deg_h.0,
                t.base_rate_deg_h.1,
                fmt_d(t.base_turn.0, t.single_attitude[0].decimals),
                fmt_d(t.base_turn.1, t.single_attitude[0].decimals),
                t.single_attitude[0].unit
            )?;
            line2(f, "f frame rate x, z", &t.single_frame_rate_deg_h)?;
            line2(f, "pair frame rate x, z", &t.pair_frame_rate_deg_h)?;
            line2(f, "f orientation change x, z", &t.single_attitude)?;
            line2(f, "pair orientation change x, z", &t.pair_attitude)?;
        }
        writeln!(
            f,
            "  (orientation truth: the base's turn plus the Earth-rate change the turned frame sees)"
        )
    }
}

/// `v` with `d` decimals, without a minus sign on a printed zero.
fn fmt_d(v: f64, d: usize) -> String {
    let t = format!("{v:.d$}");
    if t.starts_with('-') && t[1..].chars().all(|c| c == '0' || c == '.') {
        t[1..].to_string()
    } else {
        t
    }
}

/// ARW N in rad/√s from °/√h.
fn arw_rad_rts(arw_deg_rth: f64) -> f64 {
    arw_deg_rth.to_radians() / 60.0
}

/// The pair configurations' gyro and pair tables for `rates`.
fn gyro_tables(rates: &[f64]) -> String {
    // Rate offsets (°/h) and start phases differ per gyro: the method removes both.
    const OFFSETS: [f64; 12] = [
        1.5, -2.2, 3.1, -0.8, 2.6, -1.9, 0.9, 3.4, -2.7, 1.2, -3.3, 2.0,
    ];
    let mut s = String::new();
    for (k, hz) in rates.iter().enumerate() {
        for (j, (sign, prefix)) in [(1.0, 'f'), (-1.0, 'r')].into_iter().enumerate() {
            let i = 2 * k + j;
            s += &format!(
                "[[gyro]]\nname = \"{prefix}{hz:.2}\"\nrotation_hz = {}\nphase0_deg = {}\nrate_offset_deg_h = {}\n",
                sign * hz,
                (37 * i + 11) % 360,
                OFFSETS[i % OFFSETS.len()]
            );
        }
    }
    for hz in rates {
        s += &format!("[[pair]]\nforward = \"f{hz:.2}\"\nreverse = \"r{hz:.2}\"\n");
    }
    s
}

/// The four simulator configurations (TOML): north, eq1, turning TA4265, turning nav.
pub fn configs() -> [String; 4] {
    let head = |sensor: &str, duration: f64, seed: u64| {
        format!(
            "sensor = \"{sensor}\"\nsample_rate_hz = 100.0\nduration_s = {duration}\nseed = {seed}\n\
             [site]\nlatitude_deg = 36.0\nazimuth_deg = 0.0\n"
        )
    };
    let north = format!(
        "{}[base]\ntilt_x_urad = {}\ntilt_z_urad = {}\n{}",
        head("ta4265", NORTH_DURATION_S, 1),
        TILT_URAD.0,
        TILT_URAD.1,
        gyro_tables(&RATES_HZ)
    );
    let eq1 = format!(
        "physics = \"patent-eq1\"\n{}[tilt]\nx_urad = {}\nz_urad = {}\n{}",
        head("ta4265", EQ1_DURATION_S, 2),
        TILT_URAD.0,
        TILT_URAD.1,
        gyro_tables(&[RATE_HZ])
    );
    let turn = |sensor: &str, seed: u64, rate: (f64, f64), extra: &str| {
        format!(
            "{}[base]\nrate_x_deg_h = {}\nrate_z_deg_h = {}\n{extra}{}",
            head(sensor, TURNING_DURATION_S, seed),
            rate.0,
            rate.1,
            gyro_tables(&[RATE_HZ])
        )
    };
    [
        north,
        eq1,
        turn("ta4265", 3, TURN_TA4265_DEG_H, ""),
        turn(
            "ideal",
            4,
            TURN_NAV_DEG_H,
            &format!("[error_model]\narw_deg_rth = {NAV_ARW_DEG_RTH}\n"),
        ),
    ]
}

/// Simulates `toml` into `dir/recording`, processes it into `dir/results`.
fn run_one(
    dir: &Path,
    toml: &str,
    engine: &Engine,
    why: &str,
) -> Result<(Simulated, Results, PathBuf, PathBuf)> {
    let cfg = SimConfig::parse(Path::new("<demo>"), toml)?;
    let sim = simulate(&cfg)?;
    let manifest = sim.write(&dir.join("recording"))?;
    let rec = Recording::open(&manifest)?;
    let results = process(&rec, engine, why, &Progress::hidden())?;
    let results_dir = dir.join("results");
    write_results(&results, &results_dir, &OutputOptions::default())?;
    Ok((sim, results, manifest, results_dir))
}

fn missing(what: &str) -> Error {
    Error::Simulation {
        path: PathBuf::from("<demo>"),
        reason: format!("the demo's recording has no {what}"),
    }
}

/// Index of gyro `name` in the results.
fn gyro_index(res: &Results, name: &str) -> Result<usize> {
    res.gyro_names
        .iter()
        .position(|g| g == name)
        .ok_or_else(|| missing(name))
}

/// Index of the pair whose forward gyro is `forward`.
fn pair_index(res: &Results, forward: &str) -> Result<usize> {
    res.summary
        .pairs
        .iter()
        .position(|p| p.forward == forward)
        .ok_or_else(|| missing(forward))
}

/// The mean truth frame rate (x, z) over gyro `g`'s complete valid rows, °/h.
fn truth_frame_rate(sim: &Simulated, res: &Results, g: usize) -> (f64, f64) {
    let revs = &sim.truth.gyros[g].revolutions;
    let (mut sx, mut sz, mut n) = (0.0, 0.0, 0.0);
    for r in res
        .rows
        .iter()
        .filter(|r| r.gyro as usize == g && r.complete && r.valid)
    {
        if let Some(t) = revs.iter().find(|t| t.revolution == r.revolution) {
            sx += t.frame_rate_x_deg_h;
            sz += t.frame_rate_z_deg_h;
            n += 1.0;
        }
    }
    (sx / n, sz / n)
}

/// The truth of gyro `g`'s attitude over revolutions `first..=last`: the sum
/// of the truth frame rate × T (what the running integral estimates), and the
/// base's own turn, both µrad; and the span, s.
fn truth_attitude(
    sim: &Simulated,
    g: usize,
    first: i64,
    last: i64,
) -> ((f64, f64), (f64, f64), f64) {
    let gt = &sim.truth.gyros[g];
    let period = 1.0 / gt.rotation_hz.abs();
    let to_urad = period / RAD_S_TO_DEG_H * 1e6;
    let revs: Vec<_> = gt
        .revolutions
        .iter()
        .filter(|t| (first..=last).contains(&t.revolution))
        .collect();
    let (mut ax, mut az) = (0.0, 0.0);
    for t in &revs {
        ax += t.frame_rate_x_deg_h * to_urad;
        az += t.frame_rate_z_deg_h * to_urad;
    }
    let (a, b) = (revs.first(), revs.last());
    let turn = match (a, b) {
        (Some(a), Some(b)) => (
            b.orientation_x_urad - a.orientation_start_x_urad,
            b.orientation_z_urad - a.orientation_start_z_urad,
        ),
        _ => (f64::NAN, f64::NAN),
    };
    ((ax, az), turn, revs.len() as f64 * period)
}

#[allow(clippy::too_many_arguments)]
fn fig(
    name: &str,
    unit: &'static str,
    decimals: usize,
    v: f64,
    s: f64,
    p: f64,
    t: f64,
    sigma_from: SigmaFrom,
) -> Figure {
    Figure {
        sigma_from,
        name: name.into(),
        unit,
        decimals,
        value: v,
        sigma: s,
        predicted_sigma: p,
        truth: Some(t),
    }
}

/// Section 3 for one recording.
fn tracking(
    sensor: String,
    rate: (f64, f64),
    sim: &Simulated,
    res: &Results,
    mrad: bool,
) -> Result<Tracking> {
    let g = gyro_index(res, &format!("f{RATE_HZ:.2}"))?;
    let gr = gyro_index(res, &format!("r{RATE_HZ:.2}"))?;
    let p = pair_index(res, &format!("f{RATE_HZ:.2}"))?;
    let n = arw_rad_rts(sim.truth.gyros[g].arw_deg_rth);
    let gs = &res.summary.gyros[g];
    let ps = &res.summary.pairs[p];
    let period = 1.0 / RATE_HZ;
    let t_run = gs.frame_rate_x_deg_h.count as f64 * period;
    let single_pred = 1.4 * n / t_run.sqrt() * RAD_S_TO_DEG_H;
    let pair_pred = 1.0 * n / t_run.sqrt() * RAD_S_TO_DEG_H;
    let (tx, tz) = truth_frame_rate(sim, res, g);
    let (trx, trz) = truth_frame_rate(sim, res, gr);
    let (tpx, tpz) = (0.5 * (tx + trx), 0.5 * (tz + trz));
    let rate_fig = |name: &str, st: &crate::solve::Stat, pred: f64, t: f64| {
        fig(
            name,
            "°/h",
            3,
            st.mean,
            st.sem,
            pred,
            t,
            SigmaFrom::Sem {
                revolutions: st.count,
            },
        )
    };
    let (unit, scale, dec) = if mrad {
        ("mrad", 1e-3, 3)
    } else {
        ("µrad", 1.0, 1)
    };
    // The single gyro's attitude span: from its first to its last row with an attitude.
    let rows: Vec<_> = res
        .rows
        .iter()
        .filter(|r| r.gyro as usize == g && r.attitude_x_urad.is_finite())
        .collect();
    let (first, last) = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (a.revolution, b.revolution),
        _ => return Err(missing("attitude")),
    };
    let (ta, turn, span) = truth_attitude(sim, g, first, last);
    let att_pred = 1.4 * n * span.sqrt() * 1e6 * scale;
    let single_attitude = [
        fig(
            "f orientation change x",
            unit,
            dec,
            gs.attitude_x_urad * scale,
            gs.attitude_x_sigma_urad * scale,
            att_pred,
            ta.0 * scale,
            SigmaFrom::NoiseModel,
        ),
        fig(
            "f orientation change z",
            unit,
            dec,
            gs.attitude_z_urad * scale,
            gs.attitude_z_sigma_urad * scale,
            att_pred * S_OVER_C,
            ta.1 * scale,
            SigmaFrom::NoiseModel,
        ),
    ];
    let prs: Vec<_> = res
        .pairs
        .iter()
        .filter(|r| r.pair as usize == p && r.attitude_x_urad.is_finite())
        .collect();
    let (pf, pl) = match (prs.first(), prs.last()) {
        (Some(a), Some(b)) => (a, b),
        _ => return Err(missing("pair attitude")),
    };
    let (tpa_f, _, pspan) = truth_attitude(sim, g, pf.revolution, pl.revolution);
    // The reverse gyro's revolutions pair with the forward's by number.
    let (tpa_r, _, _) = truth_attitude(sim, gr, pf.revolution, pl.revolution);
    let tpa = (0.5 * (tpa_f.0 + tpa_r.0), 0.5 * (tpa_f.1 + tpa_r.1));
    let pair_att_pred = 1.0 * n * pspan.sqrt() * 1e6 * scale;
    Ok(Tracking {
        sensor,
        base_rate_deg_h: rate,
        base_turn: (turn.0 * scale, turn.1 * scale),
        single_frame_rate_deg_h: [
            rate_fig("f frame rate x", &gs.frame_rate_x_deg_h, single_pred, tx),
            rate_fig("f frame rate z", &gs.frame_rate_z_deg_h, single_pred, tz),
        ],
        single_attitude,
        pair_frame_rate_deg_h: [
            rate_fig("pair frame rate x", &ps.frame_rate_x_deg_h, pair_pred, tpx),
            rate_fig("pair frame rate z", &ps.frame_rate_z_deg_h, pair_pred, tpz),
        ],
        pair_attitude: [
            fig(
                "pair orientation change x",
                unit,
                dec,
                pl.attitude_x_urad * scale,
                pl.attitude_x_sigma_urad * scale,
                pair_att_pred,
                tpa.0 * scale,
                SigmaFrom::NoiseModel,
            ),
            fig(
                "pair orientation change z",
                unit,
                dec,
                pl.attitude_z_urad * scale,
                pl.attitude_z_sigma_urad * scale,
                pair_att_pred * S_OVER_C,
                tpa.1 * scale,
                SigmaFrom::NoiseModel,
            ),
        ],
    })
}

/// The value of `v` moved by whole turns to within 180° of `truth`.
fn near(v: f64, truth: f64) -> f64 {
    truth + (v - truth + 180.0).rem_euclid(360.0) - 180.0
}

/// Runs the demo into `out` with `backend` and returns every figure it prints.
pub fn run(out: &Path, backend: BackendKind) -> Result<DemoReport> {
    let (engine, why) = Engine::select(backend)?;
    let [north_toml, eq1_toml, ta_toml, nav_toml] = configs();
    let (sim, res, manifest, results_dir) = run_one(out, &north_toml, &engine, &why)?;
    let arw_deg_rth = SensorParams::preset("ta4265")
        .ok_or_else(|| missing("ta4265 preset"))?
        .arw_deg_rth;
    let n = arw_rad_rts(arw_deg_rth);

    // 1. Static tilt.
    let g = gyro_index(&res, &format!("f{RATE_HZ:.2}"))?;
    let p = pair_index(&res, &format!("f{RATE_HZ:.2}"))?;
    let gs = &res.summary.gyros[g];
    let ps = &res.summary.pairs[p];
    let period = 1.0 / RATE_HZ;
    let wr = std::f64::consts::TAU * RATE_HZ;
    let t_run = gs.frame_rate_x_deg_h.count as f64 * period;
    let single_pred = 1.4 * n / t_run.sqrt() * RAD_S_TO_DEG_H;
    let pair_tilt_pred = 1.0 * n / (ps.tilt_z_urad.count as f64 * period).sqrt() / wr * 1e6;
    let (tx, tz) = truth_frame_rate(&sim, &res, g);
    let mut sig: Vec<f64> = res
        .rows
        .iter()
        .filter(|r| r.gyro as usize == g && r.complete && r.valid)
        .map(|r| r.frame_rate_x_sigma_deg_h)
        .collect();
    sig.sort_by(f64::total_cmp);
    let median = sig.get(sig.len() / 2).copied().unwrap_or(f64::NAN);
    let per_revolution_sigma_deg_h = Figure {
        name: "per-revolution σ of the frame rate".into(),
        unit: "°/h",
        decimals: 3,
        value: median,
        sigma: median,
        predicted_sigma: 1.12 * n / period.sqrt() * RAD_S_TO_DEG_H,
        truth: None,
        sigma_from: SigmaFrom::NoiseModel,
    };
    let (_, eq1_res, _, _) = run_one(&out.join("eq1"), &eq1_toml, &engine, &why)?;
    let ep = &eq1_res.summary.pairs[pair_index(&eq1_res, &format!("f{RATE_HZ:.2}"))?];
    let eq1_pred = 1.0 * n / (ep.tilt_z_urad.count as f64 * period).sqrt() / wr * 1e6;
    let static_tilt = StaticTilt {
        single_frame_rate_deg_h: [
            fig(
                "f frame rate x",
                "°/h",
                3,
                gs.frame_rate_x_deg_h.mean,
                gs.frame_rate_x_deg_h.sem,
                single_pred,
                tx,
                SigmaFrom::Sem {
                    revolutions: gs.frame_rate_x_deg_h.count,
                },
            ),
            fig(
                "f frame rate z",
                "°/h",
                3,
                gs.frame_rate_z_deg_h.mean,
                gs.frame_rate_z_deg_h.sem,
                single_pred,
                tz,
                SigmaFrom::Sem {
                    revolutions: gs.frame_rate_z_deg_h.count,
                },
            ),
        ],
        pair_tilt_urad: [
            fig(
                "pair tilt z",
                "µrad",
                3,
                ps.tilt_z_urad.mean,
                ps.tilt_z_urad.sem,
                pair_tilt_pred,
                0.0,
                SigmaFrom::Sem {
                    revolutions: ps.tilt_z_urad.count,
                },
            ),
            fig(
                "pair tilt x",
                "µrad",
                3,
                ps.tilt_x_urad.mean,
                ps.tilt_x_urad.sem,
                pair_tilt_pred,
                0.0,
                SigmaFrom::Sem {
                    revolutions: ps.tilt_x_urad.count,
                },
            ),
        ],
        eq1_pair_tilt_urad: [
            fig(
                "eq-1 pair tilt z",
                "µrad",
                3,
                ep.tilt_z_urad.mean,
                ep.tilt_z_urad.sem,
                eq1_pred,
                TILT_URAD.1,
                SigmaFrom::Sem {
                    revolutions: ep.tilt_z_urad.count,
                },
            ),
            fig(
                "eq-1 pair tilt x",
                "µrad",
                3,
                ep.tilt_x_urad.mean,
                ep.tilt_x_urad.sem,
                eq1_pred,
                TILT_URAD.0,
                SigmaFrom::Sem {
                    revolutions: ep.tilt_x_urad.count,
                },
            ),
        ],
        per_revolution_sigma_deg_h,
    };

    // 2. North.
    let (lat, az) = (sim.truth.latitude_deg, sim.truth.azimuth_deg);
    let horizontal = OMEGA_EARTH_RAD_S * lat.to_radians().cos();
    let mut north = Vec::new();
    for hz in RATES_HZ {
        let p = pair_index(&res, &format!("f{hz:.2}"))?;
        let ps = &res.summary.pairs[p];
        let t_run = ps.omega_z_deg_h.count as f64 / hz;
        let pred_rate = 1.0 * n / t_run.sqrt();
        let lat_pred = (pred_rate / horizontal).to_degrees();
        let az_pred = (pred_rate / (horizontal * az.to_radians().cos().abs())).to_degrees();
        let nn = &ps.north;
        let truths = [az, 180.0 - az];
        let azf = |i: usize| {
            fig(
                "azimuth candidate",
                "°",
                2,
                near(nn.azimuth_candidates_deg[i], truths[i]),
                nn.azimuth_sigma_deg,
                az_pred,
                truths[i],
                SigmaFrom::Sem {
                    revolutions: ps.omega_x_deg_h.count,
                },
            )
        };
        north.push(NorthRow {
            rotation_hz: hz,
            latitude_deg: fig(
                "latitude",
                "°",
                2,
                nn.latitude_deg,
                nn.latitude_sigma_deg,
                lat_pred,
                lat,
                SigmaFrom::Sem {
                    revolutions: ps.omega_z_deg_h.count,
                },
            ),
            azimuth_deg: [azf(0), azf(1)],
        });
    }

    // 3. Turning base.
    let (ta_sim, ta_res, _, _) = run_one(&out.join("turning-ta4265"), &ta_toml, &engine, &why)?;
    let (nav_sim, nav_res, _, _) = run_one(&out.join("turning-nav"), &nav_toml, &engine, &why)?;
    let tracking = vec![
        tracking(
            format!("TA4265-class FOG (ARW {arw_deg_rth} °/√h)"),
            TURN_TA4265_DEG_H,
            &ta_sim,
            &ta_res,
            true,
        )?,
        tracking(
            format!("navigation-grade FOG (ARW {NAV_ARW_DEG_RTH} °/√h)"),
            TURN_NAV_DEG_H,
            &nav_sim,
            &nav_res,
            false,
        )?,
    ];
    let s = &res.summary;
    Ok(DemoReport {
        arw_deg_rth,
        angle_walk_10min_urad: n * 600f64.sqrt() * 1e6,
        static_tilt,
        north,
        tracking,
        manifest,
        results_dir,
        backend: (
            s.backend.clone(),
            s.backend_detail.clone(),
            s.bytes_processed,
            s.kernel_s,
        ),
    })
}
