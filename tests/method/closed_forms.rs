//! The oracle against closed forms (METHOD §7): θ = a t² + b t + c gives
//! D = 2a·h² exactly; constants, ramps and any T/2-periodic signal give D = 0;
//! on integer and fractional lags.

use spinoff::backend::reference::{angle_rad, second_difference};
use spinoff::backend::{Backend, ReferenceBackend};
use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::npy::Samples;
use spinoff::plan::Plan;
use spinoff::recording::Channel;

const FS: f64 = 100.0;

/// A named test signal θ(t).
type Signal<'a> = (&'a str, Box<dyn Fn(f64) -> f64>);

/// Rotation rates giving integer lags (n = 50, 200: h whole), an odd n (h
/// half-integer, 2h whole: n = 25 at 4 Hz) and fully fractional lags
/// (n = 333.3…, 71.4…).
const RATES: [f64; 6] = [2.0, 0.5, 4.0, -4.0, 0.3, -1.4];

fn plan(rotation_hz: f64, len: usize) -> Plan {
    let g = GyroEntry {
        name: "g".into(),
        rotation_hz,
        phase0_deg: 17.0,
    };
    Plan::new(&g, FS, len, Quantity::Angle).expect("valid plan")
}

/// y = D/4 at every window start of `theta` (rad, sampled at FS).
fn y_all(theta: &[f64], plan: &Plan) -> Vec<f64> {
    let samples = Samples::F64(theta);
    let ch = Channel::contiguous(samples, Quantity::Angle, 1.0, false);
    let (rebuilt, _) = angle_rad(&ch, FS);
    (0..=plan.last_window_start().unwrap())
        .map(|i| second_difference(&rebuilt, i, plan).0)
        .collect()
}

#[test]
fn parabola_gives_2ah2_on_every_lag() {
    let (a, b, c) = (3.0e-4, -0.02, 1.5);
    for &f in &RATES {
        let len = (3.0 * FS / f.abs()) as usize + 8;
        let p = plan(f, len);
        let theta: Vec<f64> = (0..len)
            .map(|i| {
                let t = i as f64 / FS;
                a * t * t + b * t + c
            })
            .collect();
        let h_s = p.half().samples() / FS;
        let expected = 2.0 * a * h_s * h_s / 4.0;
        // Cubic Lagrange interpolation is exact for a parabola, so only
        // rounding remains: a few ulps of the largest |θ| (≤ 2 here) per
        // operation, k = 16 operations → 16·2·2.2e-16 ≈ 7e-15 rad.
        let max_theta = theta.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let tol = 16.0 * max_theta * f64::EPSILON;
        for (i, y) in y_all(&theta, &p).into_iter().enumerate() {
            assert!(
                (y - expected).abs() <= tol,
                "rate {f}: y[{i}] = {y:e}, expected {expected:e} (tol {tol:e})"
            );
        }
    }
}

#[test]
fn constants_ramps_and_half_period_signals_give_zero() {
    for &f in &RATES {
        let n = FS / f.abs();
        let len = (3.0 * n) as usize + 8;
        let p = plan(f, len);
        let w2 = 2.0 * std::f64::consts::TAU * f.abs(); // second harmonic: period T/2
        let signals: [Signal; 4] = [
            ("constant", Box::new(|_| 0.7)),
            ("ramp", Box::new(|t| 0.3 - 0.05 * t)),
            (
                "second harmonic",
                Box::new(move |t| 2e-4 * (w2 * t + 0.4).sin()),
            ),
            (
                "even harmonics + ramp",
                Box::new(move |t| {
                    1e-4 * (w2 * t).cos() + 3e-5 * (2.0 * w2 * t + 1.0).sin() + 0.01 * t
                }),
            ),
        ];
        for (name, s) in &signals {
            let theta: Vec<f64> = (0..len).map(|i| s(i as f64 / FS)).collect();
            let max_theta = theta.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            // Integer lags: D cancels to rounding (k = 16 ulps of max|θ|).
            // Fractional lags: a T/2-periodic signal is interpolated with the
            // cubic's error bound (3/128)·A·(ω/fs)⁴ per interpolated point, ×4
            // points weighted |1|+|2|; ramps and constants stay exact.
            let harmonic_bound = if p.half().is_fractional() || p.full().is_fractional() {
                let w_max = 2.0 * w2; // highest harmonic present
                3.0 * (3.0 / 128.0) * 2e-4 * (w_max / FS).powi(4)
            } else {
                0.0
            };
            let tol = 16.0 * max_theta * f64::EPSILON + harmonic_bound;
            for (i, y) in y_all(&theta, &p).into_iter().enumerate() {
                assert!(
                    y.abs() <= tol,
                    "rate {f}, {name}: y[{i}] = {y:e} (tol {tol:e})"
                );
            }
        }
    }
}

#[test]
fn revolution_stats_of_a_parabola() {
    // Through the whole backend: picks equal the constant y, Σy² = count·y²,
    // and the rate sum is θ(t+T) − θ(t) = a·(2tT + T²) + b·T summed.
    let (a, b) = (1e-4, 2e-3);
    for &f in &RATES {
        let n = FS / f.abs();
        let len = (5.0 * n) as usize + 3;
        let p = plan(f, len);
        let theta: Vec<f64> = (0..len)
            .map(|i| {
                let t = i as f64 / FS;
                a * t * t + b * t
            })
            .collect();
        let ch = Channel::contiguous(Samples::F64(&theta), Quantity::Angle, 1.0, false);
        let stats = ReferenceBackend::new().revolution_stats(&ch, &p).unwrap();
        assert_eq!(stats.len(), p.revolutions().len());
        let h_s = p.half().samples() / FS;
        let y = a * h_s * h_s / 2.0;
        let period = p.full().samples() / FS;
        for (rev, s) in p.revolutions().iter().zip(&stats) {
            assert_eq!(s.invalid, 0);
            let count = (rev.end - rev.start) as f64;
            for (q, pick) in s.picks.iter().enumerate() {
                if rev.picks[q].is_some() {
                    assert!((pick - y).abs() < 1e-13, "pick {q}: {pick:e} vs {y:e}");
                } else {
                    assert!(pick.is_nan());
                }
            }
            assert!((s.sum_y2 - count * y * y).abs() <= 1e-9 * s.sum_y2);
            let expected_rate: f64 = (rev.start..rev.end)
                .map(|i| {
                    let t = i as f64 / FS;
                    a * (2.0 * t * period + period * period) + b * period
                })
                .sum();
            assert!(
                (s.rate_sum - expected_rate).abs() <= 1e-10 * expected_rate.abs(),
                "rate {f}: rate_sum {} vs {}",
                s.rate_sum,
                expected_rate
            );
        }
    }
}

#[test]
fn quarter_phase_picks_between_samples_hold_the_cubic_bound() {
    // θ = C cos φ + S sin φ with whole even n (2 and 2.5 rotations/s at
    // 100 Hz: n = 50, 40; the lags are exact), so y = D/4 = θ exactly and the
    // pick at phase q·π/2 is C cos(qπ/2) + S sin(qπ/2). The phase0 puts the
    // phase-0 instant p0 between samples (p0 = 0.25, 0.3 mod 1), so every
    // pick is interpolated. The cubic's bound (plan::cubic_weights) is
    // (3/128)·A·(ω·Δt)⁴ = 5.9·10⁻⁶·A at 2 rotations/s (1.0 nrad here);
    // the former linear interpolation erred by ≈ u(1 − u)/2·(ω·Δt)²·|y|
    // (0.22 µrad at u = ¼), so the test fails for it. Rounding: ≤ 10⁻¹⁸ rad.
    let (c, s) = (150e-6, -80e-6);
    let amplitude = f64::hypot(c, s);
    // (rotation_hz, phase0_deg, p0 mod 1)
    for (f, phase0, p0_frac) in [
        (2.0, -1.8, 0.25),
        (-2.0, 1.8, 0.25),
        (2.5, -2.7, 0.3),
        (2.0, -3.6, 0.5),
    ] {
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz: f,
            phase0_deg: phase0,
        };
        let len = 600;
        let p = Plan::new(&g, FS, len, Quantity::Angle).expect("valid plan");
        assert!(!p.full().is_fractional() && p.full().whole() == 2 * p.half().whole());
        let p0 = p.first_phase_zero();
        assert!((p0.fract() - p0_frac).abs() < 1e-9, "p0 = {p0}");
        let theta: Vec<f64> = (0..len)
            .map(|i| {
                let phi = p.omega_r() * i as f64 / FS + p.phase0_rad();
                c * phi.cos() + s * phi.sin()
            })
            .collect();
        let ch = Channel::contiguous(Samples::F64(&theta), Quantity::Angle, 1.0, false);
        let stats = ReferenceBackend::new().revolution_stats(&ch, &p).unwrap();
        let y = y_all(&theta, &p);
        let w_dt = p.omega_r().abs() / FS;
        let cubic_bound = 3.0 / 128.0 * amplitude * w_dt.powi(4) + 1e-18;
        let mut checked = 0;
        let mut worst = (0.0f64, 0.0f64);
        for (rev, st) in p.revolutions().iter().zip(&stats) {
            for (q, pick) in rev.picks.iter().enumerate() {
                let Some(pk) = pick else {
                    assert!(st.picks[q].is_nan());
                    continue;
                };
                let (sn, cs) = (q as f64 * std::f64::consts::FRAC_PI_2).sin_cos();
                let truth = c * cs + s * sn;
                let err = (st.picks[q] - truth).abs();
                if pk.frac == 0.0 {
                    // On a sample: y there, exact to rounding.
                    assert!(err <= 1e-18, "rate {f} rev {} pick {q}: {err:e}", rev.index);
                    continue;
                }
                assert!(
                    err <= cubic_bound,
                    "rate {f} rev {} pick {q} at frac {}: error {err:e} > cubic bound {cubic_bound:e}",
                    rev.index,
                    pk.frac
                );
                // The linear interpolation of the same y misses the bound by far.
                let linear = y[pk.sample] + pk.frac * (y[pk.sample + 1] - y[pk.sample]);
                let linear_err = (linear - truth).abs();
                assert!(
                    linear_err > 10.0 * cubic_bound || truth.abs() < 0.05 * amplitude,
                    "rate {f} pick {q}: linear error {linear_err:e} vs bound {cubic_bound:e}"
                );
                worst = (worst.0.max(err), worst.1.max(linear_err));
                checked += 1;
            }
        }
        assert!(
            checked >= 8,
            "rate {f}: only {checked} fractional picks checked"
        );
        eprintln!(
            "rate {f}, p0 {p0_frac} mod 1, A = {:.0} µrad: worst pick error cubic {:.2e} µrad (bound {:.2e}), linear {:.2e} µrad",
            amplitude * 1e6,
            worst.0 * 1e6,
            cubic_bound * 1e6,
            worst.1 * 1e6
        );
    }
}

// ---------------------------------------------------------------------------
// Rigid-body physics (METHOD §9): simulate → process (reference backend) →
// the frame rate and attitude per revolution against closed forms.
// ---------------------------------------------------------------------------

use crate::common;

use std::f64::consts::{PI, TAU};

use spinoff::earth::{OMEGA_EARTH_RAD_S, RAD_S_TO_DEG_H};
use spinoff::process::Results;
use spinoff::sim::{RevolutionTruth, Simulated};
use spinoff::solve::RevolutionRow;

/// A noise-free rigid-body configuration: the `ideal` sensor, f8 radians at
/// 100 Hz, `gyros` = (name, rotation_hz, phase0_deg), pairs of consecutive
/// gyros, and `base` the body of the `[base]` table.
fn rigid_config(
    gyros: &[(&str, f64, f64)],
    duration_s: f64,
    latitude_deg: f64,
    azimuth_deg: f64,
    base: &str,
) -> String {
    let mut s = format!(
        "sensor = \"ideal\"\nsample_rate_hz = 100.0\nduration_s = {duration_s}\ndtype = \"f8\"\n\
         [site]\nlatitude_deg = {latitude_deg}\nazimuth_deg = {azimuth_deg}\n[base]\n{base}\n"
    );
    for (name, hz, phase) in gyros {
        s += &format!("[[gyro]]\nname = \"{name}\"\nrotation_hz = {hz}\nphase0_deg = {phase}\n");
    }
    for pair in gyros.chunks(2) {
        if let [f, r] = pair {
            s += &format!("[[pair]]\nforward = \"{}\"\nreverse = \"{}\"\n", f.0, r.0);
        }
    }
    s
}

/// The Earth rate's (x, z) components in the unmoved frame, rad/s (METHOD §4:
/// ωz = ωe·sin λ, ωx = −ωe·cos λ·sin α).
fn earth_xz(latitude_deg: f64, azimuth_deg: f64) -> (f64, f64) {
    let (lat, az) = (latitude_deg.to_radians(), azimuth_deg.to_radians());
    (
        -OMEGA_EARTH_RAD_S * lat.cos() * az.sin(),
        OMEGA_EARTH_RAD_S * lat.sin(),
    )
}

/// The frame rate of one revolution (METHOD §9), rad/s, from the
/// uncorrected fit: frame_rate_x = −ωr·C, frame_rate_z = ωr·S, with
/// C = `tilt_z_uncorrected_urad`·10⁻⁶ and S = `tilt_x_uncorrected_urad`·10⁻⁶,
/// and the site's Earth components removed. The results will carry this as
/// `frame_rate_x_deg_h`, `frame_rate_z_deg_h`; computed here so these tests
/// do not depend on those columns.
fn frame_rate(row: &RevolutionRow, rotation_hz: f64, earth: (f64, f64)) -> (f64, f64) {
    let wr = TAU * rotation_hz;
    (
        -wr * row.tilt_z_uncorrected_urad * 1e-6 - earth.0,
        wr * row.tilt_x_uncorrected_urad * 1e-6 - earth.1,
    )
}

/// Complete revolutions of gyro `g` with their truth, in order.
fn revolutions<'a>(
    res: &'a Results,
    sim: &'a Simulated,
    g: usize,
) -> Vec<(&'a RevolutionRow, &'a RevolutionTruth)> {
    let truth = &sim.truth.gyros[g].revolutions;
    let rows: Vec<_> = res
        .rows
        .iter()
        .filter(|r| r.gyro as usize == g && r.complete)
        .map(|r| {
            assert!(r.valid, "gyro {g} revolution {} invalid", r.revolution);
            let t = truth
                .iter()
                .find(|t| t.revolution == r.revolution)
                .expect("a truth per revolution");
            assert!(t.complete);
            (r, t)
        })
        .collect();
    assert!(
        rows.len() >= 3,
        "gyro {g}: only {} complete revolutions",
        rows.len()
    );
    rows
}

/// The attitude (METHOD §9): the running sum of frame rate × period over the
/// complete revolutions, rad, one value per revolution.
fn attitude(rates: &[(f64, f64)], period_s: f64) -> Vec<(f64, f64)> {
    let mut acc = (0.0, 0.0);
    rates
        .iter()
        .map(|r| {
            acc = (acc.0 + r.0 * period_s, acc.1 + r.1 * period_s);
            acc
        })
        .collect()
}

const DEG_H: f64 = 1.0 / RAD_S_TO_DEG_H;

/// Whole, even samples per revolution at 100 Hz (lags h, 2h on samples), both senses.
const RIGID_GYROS: [(&str, f64, f64); 4] = [
    ("f1", 1.0, 0.0),
    ("r1", -1.0, 40.0),
    ("f2", 2.0, 17.0),
    ("r2", -2.0, 55.0),
];

#[test]
fn rigid_static_tilt_gives_only_the_earth_change() {
    // A static tilt of (40, −25) µrad: no tilt term at all. The frame sees
    // the Earth rate through B = R_x(a)·R_z(c): Bᵀ·Ωe − Ωe ≈ Ωe × Θ,
    // |·| ≤ |Ωe|·|Θ| = 15.04 °/h·47.2 µrad = 7.1·10⁻⁴ °/h.
    let (lat, az) = (36.0, 30.0);
    let (tx, tz): (f64, f64) = (40e-6, -25e-6);
    let cfg = rigid_config(
        &RIGID_GYROS,
        12.0,
        lat,
        az,
        "tilt_x_urad = 40.0\ntilt_z_urad = -25.0",
    );
    let (sim, res) = common::run(&cfg);
    let earth = earth_xz(lat, az);
    let omega = spinoff::sim::physics::earth_rate_fixed(lat.to_radians(), az.to_radians());
    // Ωe × Θ with Θ = (a, 0, c): first order of Bᵀ·Ωe − Ωe; the second order
    // is ≤ |Θ|²·|Ωe| = 1.6·10⁻¹³ rad/s.
    let first_order = (omega[1] * tz, -omega[1] * tx);
    let bound = OMEGA_EARTH_RAD_S * (tx * tx + tz * tz).sqrt();
    // Output against truth: noise-free f8 data of size |θ| ≤ 2·|Ωe|/ωr ≈
    // 2.3·10⁻⁵ rad carry rounding ≈ 10·ε·|θ| ≈ 5·10⁻²⁰ rad in D/4, and the
    // fit ωr·C magnifies it to ~10⁻¹⁸ rad/s; 10⁻¹⁵ rad/s (2·10⁻¹⁰ °/h)
    // leaves room for the Gauss–Legendre rules on both sides. The issue's
    // requirement is 10⁻⁴ °/h.
    let tol = 1e-15;
    let mut worst: f64 = 0.0;
    let mut worst_truth: f64 = 0.0;
    for (g, gyro) in RIGID_GYROS.iter().enumerate() {
        let revs = revolutions(&res, &sim, g);
        let mut rates = Vec::new();
        for (row, t) in &revs {
            let (fx, fz) = frame_rate(row, gyro.1, earth);
            worst_truth = worst_truth
                .max((fx - t.frame_rate_x_deg_h * DEG_H).abs())
                .max((fz - t.frame_rate_z_deg_h * DEG_H).abs());
            assert!(
                (fx - t.frame_rate_x_deg_h * DEG_H).abs() <= tol
                    && (fz - t.frame_rate_z_deg_h * DEG_H).abs() <= tol,
                "{}: rev {}: frame rate ({fx:e}, {fz:e}) vs truth ({:e}, {:e}) rad/s",
                gyro.0,
                row.revolution,
                t.frame_rate_x_deg_h * DEG_H,
                t.frame_rate_z_deg_h * DEG_H
            );
            worst = worst.max((fx - first_order.0).hypot(fz - first_order.1));
            assert_eq!(t.base_rate_x_deg_h, 0.0);
            assert_eq!(t.base_rate_z_deg_h, 0.0);
            assert!((fx.hypot(fz)) <= bound * (1.0 + 1e-6));
            assert!(
                (fx - first_order.0).abs() <= 2e-13 && (fz - first_order.1).abs() <= 2e-13,
                "{}: ({fx:e}, {fz:e}) vs Ωe × Θ ({:e}, {:e})",
                gyro.0,
                first_order.0,
                first_order.1
            );
            // No tilt term: the Earth-corrected "tilt" is the Earth change / ωr,
            // ≤ 3.4·10⁻⁹ rad/s / 2π rad/s = 0.0005 µrad.
            assert!(row.tilt_z_urad.abs() < 1e-3 && row.tilt_x_urad.abs() < 1e-3);
            rates.push((fx, fz));
        }
        // Attitude: the integral of that constant rate, to rounding.
        let period = 1.0 / gyro.1.abs();
        for (k, a) in attitude(&rates, period).iter().enumerate() {
            let want = (k as f64 + 1.0) * period;
            assert!((a.0 - first_order.0 * want).abs() <= 2e-13 * want);
            assert!((a.1 - first_order.1 * want).abs() <= 2e-13 * want);
        }
    }
    // The pair: (C_f + C_b)/2 holds nothing of a rigid motion.
    for p in &res.pairs {
        assert!(p.valid);
        assert!(
            p.tilt_z_urad.abs() < 1e-6 && p.tilt_x_urad.abs() < 1e-6,
            "{p:?}"
        );
        let wx = p.omega_x_deg_h * DEG_H - earth.0;
        let wz = p.omega_z_deg_h * DEG_H - earth.1;
        assert!((wx - first_order.0).abs() <= 2e-13 && (wz - first_order.1).abs() <= 2e-13);
    }
    println!(
        "static tilt (40, −25) µrad: Earth change ({:.3e}, {:.3e}) °/h, |·| ≤ {:.3e} °/h; worst residual against the truth {:.1e} °/h, against Ωe × Θ {:.1e} °/h",
        first_order.0 / DEG_H,
        first_order.1 / DEG_H,
        bound / DEG_H,
        worst_truth / DEG_H,
        worst / DEG_H
    );
}

#[test]
fn rigid_constant_base_rate_is_the_frame_rate() {
    // Constant rates v about x and z (1 µrad/s = 0.2063 °/h, and −0.35 °/h):
    // frame rate = v, attitude = v·t. The frame's Earth components change as
    // it turns: |Ωe|·|v|·t, relative Ωe·t = 5.8·10⁻⁴ after 8 s, inside the
    // issue's 10⁻³; the truth's `earth_change` carries it exactly.
    let (lat, az) = (36.0, 30.0);
    let v = (1e-6, -0.35 * DEG_H);
    let base = format!(
        "rate_x_deg_h = {}\nrate_z_deg_h = {}",
        v.0 / DEG_H,
        v.1 / DEG_H
    );
    let (sim, res) = common::run(&rigid_config(&RIGID_GYROS, 8.0, lat, az, &base));
    let earth = earth_xz(lat, az);
    let vmag = v.0.hypot(v.1);
    let mut worst_rel: f64 = 0.0;
    let mut worst_truth: f64 = 0.0;
    for (g, gyro) in RIGID_GYROS.iter().enumerate() {
        let wr = TAU * gyro.1;
        let revs = revolutions(&res, &sim, g);
        let mut rates = Vec::new();
        for (row, t) in &revs {
            let (fx, fz) = frame_rate(row, gyro.1, earth);
            // The truth's base rate is v to the small-angle factor cos c
            // (|c| ≤ 1.4·10⁻⁵ rad: 10⁻¹⁰ relative) and the quadrature of the
            // weights (kinks at the lags are break points: ~10⁻¹³).
            assert!((t.base_rate_x_deg_h * DEG_H - v.0).abs() <= 1e-9 * vmag);
            assert!((t.base_rate_z_deg_h * DEG_H - v.1).abs() <= 1e-9 * vmag);
            // Output against truth: the Earth change is a ramp of slope
            // |Ωe|·|v|; the estimator answers a rate's derivative across axes
            // by ≈ Ω̇/ωr (see the rocking test), 7.3e-5·3.6e-6/2π ≈ 4·10⁻¹¹
            // rad/s at 1 rotation/s; ×2 margin, plus rounding 10⁻¹⁵.
            let tol = 2.0 * OMEGA_EARTH_RAD_S * vmag / wr.abs() + 1e-15;
            let (dx, dz) = (
                fx - t.frame_rate_x_deg_h * DEG_H,
                fz - t.frame_rate_z_deg_h * DEG_H,
            );
            worst_truth = worst_truth.max(dx.hypot(dz) / vmag);
            assert!(
                dx.abs() <= tol && dz.abs() <= tol,
                "{}: rev {}: Δ ({dx:e}, {dz:e}) rad/s (tol {tol:e})",
                gyro.0,
                row.revolution
            );
            // What the user reads today: the Earth-corrected "tilt" is the
            // rate over ωr, θz = −v_x/ωr (−0.159 µrad at 1 rotation/s),
            // θx = v_z/ωr; to 10⁻³ of |v|/|ωr| (the Earth change, as below).
            let tilt_tol = 1e-3 * vmag / wr.abs() * 1e6;
            assert!(
                (row.tilt_z_urad + v.0 / wr * 1e6).abs() <= tilt_tol
                    && (row.tilt_x_urad - v.1 / wr * 1e6).abs() <= tilt_tol,
                "{}: rev {}: tilt ({}, {}) µrad vs ({}, {})",
                gyro.0,
                row.revolution,
                row.tilt_z_urad,
                row.tilt_x_urad,
                -v.0 / wr * 1e6,
                v.1 / wr * 1e6
            );
            if gyro.0 == "f1" && row.revolution == 2 {
                println!(
                    "constant rate, f1 revolution 2: tilt_z_urad = {:.4} µrad (−v/ωr = {:.4})",
                    row.tilt_z_urad,
                    -v.0 / wr * 1e6
                );
            }
            // Against v itself: within 10⁻³ relative (the Earth change).
            let rel = (fx - v.0).hypot(fz - v.1) / vmag;
            worst_rel = worst_rel.max(rel);
            assert!(
                rel <= 1e-3,
                "{}: rev {}: relative error {rel:e}",
                gyro.0,
                row.revolution
            );
            rates.push((
                fx - t.earth_change_x_deg_h * DEG_H,
                fz - t.earth_change_z_deg_h * DEG_H,
            ));
        }
        // Attitude = v·t: the running sum from the first complete revolution
        // k0 estimates orientation(k) − orientation_start(k0), the truth's
        // hump-averaged angles (v·(t_k − t_k0) for a constant rate). The
        // per-revolution error above (≤ tol) accumulates over ≤ 16
        // revolutions of T: ≤ 16·tol·T.
        let period = 1.0 / gyro.1.abs();
        let first = revs[0].1;
        for (k, (a, (_, t))) in attitude(&rates, period).iter().zip(&revs).enumerate() {
            let want = (
                (t.orientation_x_urad - first.orientation_start_x_urad) * 1e-6,
                (t.orientation_z_urad - first.orientation_start_z_urad) * 1e-6,
            );
            let elapsed = t.orientation_time_s - first.orientation_start_time_s;
            assert!((elapsed - (k as f64 + 1.0) * period).abs() < 1e-9);
            let tol = 16.0 * (2.0 * OMEGA_EARTH_RAD_S * vmag / wr.abs() + 1e-15) * period + 1e-15;
            assert!(
                (a.0 - want.0).abs() <= tol && (a.1 - want.1).abs() <= tol,
                "{}: attitude {a:?} vs {want:?}",
                gyro.0
            );
            assert!((want.0 - v.0 * elapsed).abs() <= 1e-9 * vmag * elapsed);
            assert!((want.1 - v.1 * elapsed).abs() <= 1e-9 * vmag * elapsed);
        }
    }
    // The pair reports the total frame rate: Earth + v.
    if let Some(p) = res.pairs.first() {
        println!(
            "constant rate, pair: omega_x_deg_h − Ωe,x = {:.4} °/h (v = {:.4})",
            p.omega_x_deg_h - earth.0 / DEG_H,
            v.0 / DEG_H
        );
    }
    for p in &res.pairs {
        let wx = p.omega_x_deg_h * DEG_H - earth.0;
        let wz = p.omega_z_deg_h * DEG_H - earth.1;
        assert!((wx - v.0).hypot(wz - v.1) <= 1e-3 * vmag, "pair {p:?}");
        assert!(p.tilt_z_urad.abs() < 1e-4 && p.tilt_x_urad.abs() < 1e-4);
    }
    println!(
        "constant rate v = ({:.4}, {:.4}) °/h: worst |frame rate − v|/|v| = {worst_rel:.2e} (Earth change), against truth {worst_truth:.2e}",
        v.0 / DEG_H,
        v.1 / DEG_H
    );
}

/// ∫_a^b amp·cos(μτ + δ) dτ.
fn tone_integral(amp: f64, mu: f64, delta: f64, a: f64, b: f64) -> f64 {
    amp * ((mu * b + delta).sin() - (mu * a + delta).sin()) / mu
}

/// The exact per-revolution response of the estimator to base rates
/// Ωx(τ) = Ax·cos(ωx τ + βx), Ωz(τ) = Az·cos(ωz τ + βz) (base frame), for a
/// gyro at `rotation_hz` with phase0 `phi0` (rad), on the window starts of
/// `truth`: y(t_i) = (1/4)·(∫_{t+h}^{t+2h} g − ∫_t^{t+h} g) in closed form for
/// g = Ωz·cos φ + Ωx·sin φ (sums of tones), then the least-squares C, S over
/// the starts, returned as the frame rate (−ωr·C, ωr·S). `rates` = [(A, ω, β)]
/// for x then z.
fn rocking_response(
    rates: [(f64, f64, f64); 2],
    rotation_hz: f64,
    phi0: f64,
    truth: &RevolutionTruth,
) -> (f64, f64) {
    let fs = 100.0;
    let wr = TAU * rotation_hz;
    let h = 0.5 / rotation_hz.abs();
    // Tones of g: amp·cos(μτ + δ). sin φ·cos(ωτ+β) = ½[sin((ωr+ω)τ + φ0+β) +
    // sin((ωr−ω)τ + φ0−β)]; cos φ·cos(ωτ+β) = ½[cos(…) + cos(…)].
    let mut tones = Vec::new();
    let [(ax, wx, bx), (az, wz, bz)] = rates;
    for (mu, delta) in [(wr + wx, phi0 + bx), (wr - wx, phi0 - bx)] {
        tones.push((0.5 * ax, mu, delta - PI / 2.0));
    }
    for (mu, delta) in [(wr + wz, phi0 + bz), (wr - wz, phi0 - bz)] {
        tones.push((0.5 * az, mu, delta));
    }
    let integral = |a: f64, b: f64| -> f64 {
        tones
            .iter()
            .filter(|t| t.0 != 0.0)
            .map(|&(amp, mu, delta)| tone_integral(amp, mu, delta, a, b))
            .sum()
    };
    let first = ((truth.windows_start_s + 0.5 / fs) * fs).round() as usize;
    let end = ((truth.windows_end_s + 0.5 / fs) * fs).round() as usize;
    let (mut cc, mut cs, mut ss, mut yc, mut ys) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in first..end {
        let t = i as f64 / fs;
        let y = 0.25 * (integral(t + h, t + 2.0 * h) - integral(t, t + h));
        let (s, c) = (wr * t + phi0).sin_cos();
        cc += c * c;
        cs += c * s;
        ss += s * s;
        yc += y * c;
        ys += y * s;
    }
    let det = cc * ss - cs * cs;
    let c = (yc * ss - ys * cs) / det;
    let s = (ys * cc - yc * cs) / det;
    (-wr * c, wr * s)
}

/// The sinusoid `m + Re[R·e^{iωt}]` fitted to `(t, v)`: returns R as (re, im).
fn fit_tone(t: &[f64], v: &[f64], omega: f64) -> (f64, f64) {
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    for (&ti, &vi) in t.iter().zip(v) {
        let row = [1.0, (omega * ti).cos(), (omega * ti).sin()];
        for i in 0..3 {
            for j in 0..3 {
                ata[i][j] += row[i] * row[j];
            }
            atb[i] += row[i] * vi;
        }
    }
    // Cramer's rule on the 3×3 normal equations.
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(ata);
    let solve = |k: usize| {
        let mut m = ata;
        for i in 0..3 {
            m[i][k] = atb[i];
        }
        det3(m) / d
    };
    // p·cos + q·sin = Re[(p − i·q)·e^{iωt}].
    (solve(1), -solve(2))
}

#[test]
fn rigid_rocking_is_the_rate_through_the_estimators_window() {
    // Rocking a(t) = A·sin(ωw t + β) about x: the base rate is A·ωw·cos(ωw t + β),
    // A·ωw/ωr in C, 90° ahead of the angle. What one revolution's estimate
    // makes of a base rate Re[X·e^{iωw τ}] (derived in the comment of
    // `rocking_formula`): for the revolution whose window starts fill
    // [t0, t0 + T) at start phase φs,
    //
    //   frame_rate_x = Re[X·e^{iωw(t0+T)}·K·(r²/(r²−w²) + e^{2iφs}·r·w/(2(r+w)(2r+w)) − e^{−2iφs}·r·w/(2(r−w)(2r−w)))]
    //   frame_rate_z = Re[i·σ·X·e^{iωw(t0+T)}·K·(r·w/(r²−w²) + e^{2iφs}·r·w/(2(r+w)(2r+w)) + e^{−2iφs}·r·w/(2(r−w)(2r−w)))]
    //   K = cos²(ωw·h/2)·sinc(ωw·T/2),  r = |ωr|, w = ωw, σ = sign(ωr)
    //
    // The direct attenuation is K·r²/(r²−w²) up to the start-phase terms
    // (−(3/4)·w²/r² for φs = 0); the cross-axis term ≈ σ·Ω̇x/|ωr| is the
    // estimator answering the rate's derivative, opposite for the two senses,
    // so a pair cancels it.
    let (lat, az) = (36.0, 30.0);
    let earth = earth_xz(lat, az);
    // Whole starts at phase 0 (φs = 0): phase0 = 0, 100 samples per revolution.
    let gyros = [("f", 1.0, 0.0), ("r", -1.0, 0.0)];
    let (amp, hz, beta_deg): (f64, f64, f64) = (50e-6, 0.125, 30.0);
    let base = format!(
        "rock_x_urad = {}\nrock_x_hz = {hz}\nrock_x_phase_deg = {beta_deg}",
        amp * 1e6
    );
    let (sim, res) = common::run(&rigid_config(&gyros, 40.0, lat, az, &base));
    let ww = TAU * hz;
    let x = amp * ww; // rate amplitude
    let beta = beta_deg.to_radians();
    for (g, gyro) in gyros.iter().enumerate() {
        let revs = revolutions(&res, &sim, g);
        let (mut t0s, mut vx, mut vz) = (Vec::new(), Vec::new(), Vec::new());
        for (row, t) in &revs {
            let (fx, fz) = frame_rate(row, gyro.1, earth);
            // Exact response: the simulator's integral of ω·p and the
            // pipeline against tones integrated in closed form. Neglected:
            // the Earth change's own weighting (|Ωe|·A = 3.6·10⁻⁹ rad/s, its
            // slow part in the truth, the rest ≤ 25 %: 10⁻⁹) and cos c = 1;
            // tolerance 10⁻³·A·ωw = 4·10⁻⁸ rad/s (the issue's 10⁻³ relative).
            let (px, pz) = rocking_response(
                [(x, ww, beta), (0.0, 1.0, 0.0)],
                gyro.1,
                gyro.2.to_radians(),
                t,
            );
            let (px, pz) = (
                px + t.earth_change_x_deg_h * DEG_H,
                pz + t.earth_change_z_deg_h * DEG_H,
            );
            assert!(
                (fx - px).abs() <= 1e-3 * x && (fz - pz).abs() <= 1e-3 * x,
                "{}: rev {}: ({fx:e}, {fz:e}) vs exact ({px:e}, {pz:e})",
                gyro.0,
                row.revolution
            );
            t0s.push(t.windows_start_s);
            vx.push(fx);
            vz.push(fz);
        }
        // The formula, continuous in the starts (their sum of 100 samples vs
        // the integral: relative (ω·dt)²/24 ≤ 7·10⁻⁴ for the 2ωr tones, on
        // terms ≤ 6 % of the response) and with the Earth change (≤ 10⁻⁴
        // relative) left out: held to 2·10⁻⁴ of A·ωw.
        // The continuous box starts half a sample before the first window
        // start, at φs = −|ωr|·dt/2 (phase0 = 0; φs counted in the gyro's
        // own sense of rotation).
        let (dx, dz) = rocking_formula(ww, TAU * gyro.1, -TAU * gyro.1.abs() * 0.005);
        let rot = |(re, im): (f64, f64)| {
            let (s, c) = (beta + ww * 1.0 / gyro.1.abs()).sin_cos();
            (x * (re * c - im * s), x * (re * s + im * c))
        };
        let (want_x, want_z) = (rot(dx), rot(dz));
        let got_x = fit_tone(&t0s, &vx, ww);
        let got_z = fit_tone(&t0s, &vz, ww);
        let err_x = (got_x.0 - want_x.0).hypot(got_x.1 - want_x.1);
        let err_z = (got_z.0 - want_z.0).hypot(got_z.1 - want_z.1);
        println!(
            "rocking {} µrad at {hz} Hz, gyro {} ({} rot/s): A·ωw = {:.4} °/h; x amplitude measured {:.6} predicted {:.6} (×{:.6}), z (cross) measured {:.6} predicted {:.6}",
            amp * 1e6,
            gyro.0,
            gyro.1,
            x / DEG_H,
            got_x.0.hypot(got_x.1) / x,
            want_x.0.hypot(want_x.1) / x,
            dx.0.hypot(dx.1),
            got_z.0.hypot(got_z.1) / x,
            want_z.0.hypot(want_z.1) / x
        );
        assert!(
            err_x <= 2e-4 * x && err_z <= 2e-4 * x,
            "{}: x err {:e}, z err {:e} (relative)",
            gyro.0,
            err_x / x,
            err_z / x
        );
    }
    // The pair: the cross-axis terms cancel, ωz holds only the Earth rate
    // (and the Earth change, ≤ |Ωe|·A); ωx is the mean of both direct terms.
    for p in &res.pairs {
        let wz = p.omega_z_deg_h * DEG_H - earth.1;
        assert!(
            wz.abs() <= 2.0 * OMEGA_EARTH_RAD_S * amp + 1e-3 * x,
            "pair ωz − Ωe,z = {wz:e}"
        );
    }
}

/// The complex factors (direct, cross) of the rocking response for start
/// phase `phi_s` (see `rigid_rocking_is_the_rate_through_the_estimators_window`):
/// frame_rate_x = Re[X·e^{iωw(t0+T)}·direct], frame_rate_z = Re[X·e^{iωw(t0+T)}·cross]
/// for a base rate Re[X·e^{iωw τ}] about x.
///
/// Derivation (ωr > 0; the reverse sense by the mirror x → −x): with
/// g = Ωx·sin φ, y(t) = (1/4)(∫_{t+h}^{t+2h} g − ∫_t^{t+h} g) gives for each
/// tone e^{iντ} the factor (e^{iνh} − 1)²/(4iν) = −e^{iνh}·sin²(νh/2)/(iν);
/// with ν = ωw ± ωr, sin²(νh/2) = cos²(ωw h/2) and e^{iνh} = −e^{iωw h}.
/// Projecting on cos φ, sin φ over the starts [t0, t0 + T) keeps the tones at
/// ωw (the main terms r²/(r²−w²), r·w/(r²−w²)) and at ±(2ωr + ωw), which the
/// revolution spacing T aliases onto ωw with the factor e^{±2iφs} and
/// (e^{iωwT} − 1)/(i(2ωr ± ωw)·T) (the start-phase terms).
fn rocking_formula(ww: f64, wr: f64, phi_s: f64) -> ((f64, f64), (f64, f64)) {
    let (r, w, sigma) = (wr.abs(), ww, wr.signum());
    let period = TAU / r;
    let h = period / 2.0;
    let k = (w * h / 2.0).cos().powi(2) * (w * period / 2.0).sin() / (w * period / 2.0);
    let a = r * w / (2.0 * (r + w) * (2.0 * r + w));
    let b = r * w / (2.0 * (r - w) * (2.0 * r - w));
    let (s2, c2) = (2.0 * phi_s).sin_cos();
    // direct = K·(r²/(r²−w²) + a·e^{2iφs} − b·e^{−2iφs})
    let direct = (
        k * (r * r / (r * r - w * w) + (a - b) * c2),
        k * (a + b) * s2,
    );
    // cross = i·σ·K·(r·w/(r²−w²) + a·e^{2iφs} + b·e^{−2iφs})
    let inner = (r * w / (r * r - w * w) + (a + b) * c2, (a - b) * s2);
    let cross = (-sigma * k * inner.1, sigma * k * inner.0);
    (direct, cross)
}

#[test]
fn rigid_two_axis_rocking_matches_the_exact_response() {
    // Rocking about both axes at once, start phases off the samples (phase0
    // 17°, 55°, 0.5 and 2 rotations/s): every revolution against the exact
    // tone response; tolerance 10⁻³ of the larger rate amplitude, as above.
    let (lat, az) = (-20.0, 200.0);
    let earth = earth_xz(lat, az);
    let gyros = [
        ("f", 0.5, 17.0),
        ("r", -0.5, 55.0),
        ("f2", 2.0, 17.0),
        ("r2", -2.0, 55.0),
    ];
    let rx = (40e-6, TAU * 0.05, 10f64.to_radians());
    let rz = (25e-6, TAU * 0.03, -70f64.to_radians());
    let base = "rock_x_urad = 40.0\nrock_x_hz = 0.05\nrock_x_phase_deg = 10.0\n\
                rock_z_urad = 25.0\nrock_z_hz = 0.03\nrock_z_phase_deg = -70.0";
    let (sim, res) = common::run(&rigid_config(&gyros, 40.0, lat, az, base));
    let scale = (rx.0 * rx.1).max(rz.0 * rz.1);
    let mut worst: f64 = 0.0;
    for (g, gyro) in gyros.iter().enumerate() {
        for (row, t) in revolutions(&res, &sim, g) {
            let (fx, fz) = frame_rate(row, gyro.1, earth);
            // Rates: Ω = (ȧ, ċ) (cos c = 1 to 3·10⁻¹⁰), phases β + π/2 of the angles.
            let (px, pz) = rocking_response(
                [(rx.0 * rx.1, rx.1, rx.2), (rz.0 * rz.1, rz.1, rz.2)],
                gyro.1,
                gyro.2.to_radians(),
                t,
            );
            let (px, pz) = (
                px + t.earth_change_x_deg_h * DEG_H,
                pz + t.earth_change_z_deg_h * DEG_H,
            );
            let e = (fx - px).abs().max((fz - pz).abs());
            worst = worst.max(e / scale);
            assert!(
                e <= 1e-3 * scale,
                "{}: rev {}: ({fx:e}, {fz:e}) vs ({px:e}, {pz:e})",
                gyro.0,
                row.revolution
            );
        }
    }
    println!("two-axis rocking: worst |measured − exact| = {worst:.2e} of the rate amplitude");
}

#[test]
fn rigid_pair_recovers_the_earth_rate_at_every_latitude_and_azimuth() {
    // No base motion: the pair's ωx, ωz are the Earth rate's components
    // (METHOD §4: ωz = ωe·sin λ, ωx = −ωe·cos λ·sin α). Noise-free f8:
    // rounding only (~10⁻¹⁸ rad/s); held to 10⁻¹² of ωe.
    let mut worst: f64 = 0.0;
    for lat in [-60.0, 0.0, 36.0, 80.0] {
        for az in [0.0, 45.0, 120.0, 270.0] {
            let gyros = [("f", 1.0, 10.0), ("r", -1.0, 55.0)];
            let (_, res) = common::run(&rigid_config(&gyros, 5.0, lat, az, ""));
            let (wx, wz) = earth_xz(lat, az);
            assert!(res.pairs.len() >= 2);
            for p in &res.pairs {
                let (gx, gz) = (p.omega_x_deg_h * DEG_H, p.omega_z_deg_h * DEG_H);
                let e = (gx - wx).abs().max((gz - wz).abs());
                worst = worst.max(e / OMEGA_EARTH_RAD_S);
                assert!(
                    e <= 1e-12 * OMEGA_EARTH_RAD_S,
                    "λ {lat} α {az}: ({gx:e}, {gz:e}) vs ({wx:e}, {wz:e})"
                );
                assert!(p.tilt_z_urad.abs() < 1e-6 && p.tilt_x_urad.abs() < 1e-6);
            }
        }
    }
    println!("pair Earth rate, 4 latitudes × 4 azimuths: worst error {worst:.2e} of ωe");
}

#[test]
fn rigid_trajectory_file_gives_the_same_frame_rates_as_its_closed_form() {
    // The rocking of the one-axis test written as a trajectory file at 20 Hz
    // knots (time_s, angle_x_urad, angle_z_urad) against the analytic
    // rocking. The Hermite interpolant with three-point slopes is off in rate
    // by ≈ h²·|a'''|/6 = 0.05²·A·ω³/6 (h the knot spacing): relative
    // (hω)²/6 = 1.6·10⁻⁴ of A·ω at ω = 2π·0.125 — and the estimator
    // averages it over two periods; held to 2·10⁻⁴ of A·ω.
    let dir = tempfile::tempdir().unwrap();
    let (amp_urad, hz, beta_deg) = (50.0f64, 0.125f64, 30.0f64);
    let (ww, beta) = (TAU * hz, beta_deg.to_radians());
    let mut csv = String::from("time_s,angle_x_urad,angle_z_urad\n");
    for k in 0..=(41 * 20) {
        let t = k as f64 / 20.0 - 0.5;
        csv += &format!("{t},{},0\n", amp_urad * (ww * t + beta).sin());
    }
    let path = dir.path().join("rock.csv");
    std::fs::write(&path, csv).unwrap();
    let (lat, az) = (36.0, 30.0);
    let earth = earth_xz(lat, az);
    let gyros = [("f", 1.0, 0.0), ("r", -1.0, 0.0)];
    let from_file = format!("trajectory = \"{}\"", path.display());
    let analytic =
        format!("rock_x_urad = {amp_urad}\nrock_x_hz = {hz}\nrock_x_phase_deg = {beta_deg}");
    let (sim_a, res_a) = common::run(&rigid_config(&gyros, 40.0, lat, az, &from_file));
    let (sim_b, res_b) = common::run(&rigid_config(&gyros, 40.0, lat, az, &analytic));
    let scale = amp_urad * 1e-6 * ww;
    let mut worst: f64 = 0.0;
    for (g, gyro) in gyros.iter().enumerate() {
        let (a, b) = (
            revolutions(&res_a, &sim_a, g),
            revolutions(&res_b, &sim_b, g),
        );
        assert_eq!(a.len(), b.len());
        for ((ra, ta), (rb, tb)) in a.iter().zip(&b) {
            let (ax, az_) = frame_rate(ra, gyro.1, earth);
            let (bx, bz) = frame_rate(rb, gyro.1, earth);
            let e = (ax - bx).abs().max((az_ - bz).abs());
            worst = worst.max(e / scale);
            assert!(
                e <= 2e-4 * scale,
                "{}: rev {}: Δ {e:e} rad/s",
                gyro.0,
                ra.revolution
            );
            // The truths agree likewise (same weights, interpolated angles).
            assert!((ta.base_rate_x_deg_h - tb.base_rate_x_deg_h).abs() * DEG_H <= 2e-4 * scale);
            assert!((ta.orientation_x_urad - tb.orientation_x_urad).abs() <= 2e-4 * amp_urad);
        }
    }
    println!("trajectory file vs analytic rocking: worst Δ frame rate {worst:.2e} of A·ωw");
}

#[test]
fn rigid_fractional_lags_hold_the_closed_forms_to_the_interpolation_error() {
    // 1.5 and 3 rotations/s at 100 Hz: n = 66.7 and 33.3 samples, so both
    // lags fall between samples and the pipeline interpolates (cubic
    // Lagrange). A static tilt plus constant rates against the truth. The
    // cubic's error on a sinusoid of amplitude Y = |Ω|/|ωr| (Ω the total
    // frame rate, Earth included) is ≤ (3/128)·Y·(ωr/fs)⁴ per interpolated
    // value; D/4 takes three values with weights ¼, ½, ¼ and the fit passes
    // a constant bias through with gain ≤ 2: frame-rate error ≤
    // 2·(3/128)·|Ω|·(ωr/fs)⁴, plus the cross-derivative term of the
    // constant-rate test (2·|Ωe|·|v|/|ωr|) and rounding (10⁻¹⁵ rad/s).
    let (lat, az) = (50.0, 300.0);
    let earth = earth_xz(lat, az);
    let gyros = [
        ("f15", 1.5, 5.0),
        ("r15", -1.5, 80.0),
        ("f3", 3.0, 0.0),
        ("r3", -3.0, 33.0),
    ];
    let v = (1e-6, 0.5e-6);
    let base = format!(
        "tilt_x_urad = 40.0\ntilt_z_urad = -25.0\nrate_x_deg_h = {}\nrate_z_deg_h = {}",
        v.0 / DEG_H,
        v.1 / DEG_H
    );
    let (sim, res) = common::run(&rigid_config(&gyros, 8.0, lat, az, &base));
    let vmag = v.0.hypot(v.1);
    let total = OMEGA_EARTH_RAD_S + vmag;
    let mut worst: f64 = 0.0;
    for (g, gyro) in gyros.iter().enumerate() {
        let wr = TAU * gyro.1;
        let tol = 2.0 * (3.0 / 128.0) * total * (wr / 100.0).powi(4)
            + 2.0 * OMEGA_EARTH_RAD_S * vmag / wr.abs()
            + 1e-15;
        let mut worst_gyro: f64 = 0.0;
        for (row, t) in revolutions(&res, &sim, g) {
            let (fx, fz) = frame_rate(row, gyro.1, earth);
            worst_gyro = worst_gyro.max(
                (fx - t.frame_rate_x_deg_h * DEG_H)
                    .abs()
                    .max((fz - t.frame_rate_z_deg_h * DEG_H).abs()),
            );
            let e = (fx - t.frame_rate_x_deg_h * DEG_H)
                .abs()
                .max((fz - t.frame_rate_z_deg_h * DEG_H).abs());
            worst = worst.max(e / vmag);
            assert!(
                e <= tol,
                "{}: rev {}: Δ {e:e} rad/s (tol {tol:e})",
                gyro.0,
                row.revolution
            );
        }
        println!(
            "fractional lags, {} ({} rot/s): worst |frame rate − truth| = {:.2e} °/h (bound {:.2e})",
            gyro.0,
            gyro.1,
            worst_gyro / DEG_H,
            tol / DEG_H
        );
    }
    println!("fractional lags: worst |frame rate − truth| = {worst:.2e} of |v|");
}
