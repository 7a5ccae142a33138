//! Noise-free recovery on simulated data (the simulator integrates the
//! Earth rate through rotation matrices, so these tests check the signs of
//! METHOD §4 independently of the closed form used by the solve).

use crate::common;

use common::{pair_config, run};
use spinoff::earth::{OMEGA_EARTH_RAD_S, RAD_S_TO_DEG_H};

/// Tilt tolerance: 0.01 µrad. With the `ideal` sensor and f64 samples the
/// only errors left are the small-angle term (θ³/6 ≈ 2·10⁻¹⁴ rad at 47 µrad),
/// f64 rounding (~10⁻¹⁰ µrad) and, for fractional lags, the cubic
/// interpolation of the tilt and Earth sinusoids: (3/128)·A·(ω/fs)⁴ per
/// point, at most 2.2·10⁻³ µrad for A ≈ 50 µrad at 4 rotations/s.
const TILT_TOL_URAD: f64 = 0.01;
const TRUE_Z: f64 = -25.0;
const TRUE_X: f64 = 40.0;

/// 0.05–4 rotations/s: integer lags (n = 2000 … 50), an odd n (25 at
/// 4 rotations/s: h = 12.5 is fractional) and fully fractional (0.3: n = 333.3).
const RATES: [f64; 6] = [0.05, 0.1, 0.3, 0.5, 2.0, 4.0];

fn duration(rate: f64) -> f64 {
    // At least four periods (≥ 2 complete revolutions plus partial ones), ≥ 3 s.
    (4.5 / rate).max(3.0)
}

#[test]
fn single_gyro_and_pair_recover_static_tilt_everywhere() {
    for &rate in &RATES {
        for &lat in &[36.0, -36.0] {
            for &az in &[0.0, 30.0, 90.0] {
                let (_, res) = run(&pair_config("ideal", rate, duration(rate), lat, az, ""));
                let ctx = format!("rate {rate}, λ {lat}, α {az}");
                let mut checked = 0;
                for r in res.rows.iter().filter(|r| r.complete) {
                    assert!(r.valid, "{ctx}: revolution {} invalid", r.revolution);
                    assert!(
                        (r.tilt_z_urad - TRUE_Z).abs() <= TILT_TOL_URAD
                            && (r.tilt_x_urad - TRUE_X).abs() <= TILT_TOL_URAD,
                        "{ctx}: gyro {} rev {}: z {} x {}",
                        r.gyro,
                        r.revolution,
                        r.tilt_z_urad,
                        r.tilt_x_urad
                    );
                    checked += 1;
                }
                assert!(checked >= 4, "{ctx}: only {checked} complete revolutions");
                // The quarter-phase picks interpolate y with the lags' cubic
                // (plan::cubic_weights): error ≤ (3/128)·A·(ωr/fs)⁴ for the
                // fundamental of amplitude A = |θ| + |Earth term| (≤ 50 µrad),
                // 4.7·10⁻³ µrad at 4 rotations/s (the linear interpolation
                // it replaced erred by up to A·(ωr/fs)²/8: 0.4 µrad there).
                let pick_tol = 50.0 * (std::f64::consts::TAU * rate / 100.0).powi(4) * 3.0 / 128.0
                    + TILT_TOL_URAD;
                for r in res.rows.iter().filter(|r| r.complete) {
                    for (q, v, truth) in [
                        (0, r.tilt_z_q0_urad, TRUE_Z),
                        (1, r.tilt_x_q1_urad, TRUE_X),
                        (2, r.tilt_z_q2_urad, TRUE_Z),
                        (3, r.tilt_x_q3_urad, TRUE_X),
                    ] {
                        assert!(
                            (v - truth).abs() <= pick_tol,
                            "{ctx}: gyro {} rev {} pick {q}: {v} (tol {pick_tol})",
                            r.gyro,
                            r.revolution
                        );
                    }
                }
                let (wx_true, wz_true) = (
                    -OMEGA_EARTH_RAD_S * lat.to_radians().cos() * az.to_radians().sin(),
                    OMEGA_EARTH_RAD_S * lat.to_radians().sin(),
                );
                assert!(!res.pairs.is_empty(), "{ctx}: no pair rows");
                for p in &res.pairs {
                    assert!(p.valid);
                    assert!(
                        (p.tilt_z_urad - TRUE_Z).abs() <= TILT_TOL_URAD
                            && (p.tilt_x_urad - TRUE_X).abs() <= TILT_TOL_URAD,
                        "{ctx}: pair rev {}: z {} x {}",
                        p.revolution,
                        p.tilt_z_urad,
                        p.tilt_x_urad
                    );
                    // ωx, ωz to 10⁻⁴ of the Earth rate; latitude to 0.01°.
                    let (wx, wz) = (
                        p.omega_x_deg_h / RAD_S_TO_DEG_H,
                        p.omega_z_deg_h / RAD_S_TO_DEG_H,
                    );
                    assert!(
                        (wx - wx_true).abs() <= 1e-4 * OMEGA_EARTH_RAD_S,
                        "{ctx}: ωx {wx:e} vs {wx_true:e}"
                    );
                    assert!(
                        (wz - wz_true).abs() <= 1e-4 * OMEGA_EARTH_RAD_S,
                        "{ctx}: ωz {wz:e} vs {wz_true:e}"
                    );
                    assert!(
                        (p.latitude_deg - lat).abs() <= 0.01,
                        "{ctx}: latitude {}",
                        p.latitude_deg
                    );
                    // The candidates α and 180° − α share sin α = −ωx/(ωe cos λ):
                    // held to the ωx tolerance, 10⁻⁴/cos λ, ×2 for the latitude's
                    // own error. (α itself is ill-conditioned near ±90°: dα = d(sin α)/cos α.)
                    let sin_true = az.to_radians().sin();
                    let tol = 2e-4 / lat.to_radians().cos();
                    for cand in [p.azimuth_deg, p.azimuth_alt_deg] {
                        assert!(
                            (cand.to_radians().sin() - sin_true).abs() <= tol,
                            "{ctx}: azimuth {cand}"
                        );
                    }
                    let sum = (p.azimuth_deg + p.azimuth_alt_deg).rem_euclid(360.0);
                    assert!(
                        (sum - 180.0).abs() < 1e-9,
                        "{ctx}: candidates must be α and 180° − α"
                    );
                }
                // Without the site the single gyro is off by exactly the Earth term.
                for r in res.rows.iter().filter(|r| r.complete && r.gyro == 0) {
                    let wr = std::f64::consts::TAU * rate;
                    assert!(
                        (r.tilt_x_uncorrected_urad - (TRUE_X + wz_true / wr * 1e6)).abs()
                            <= TILT_TOL_URAD
                    );
                    assert!(
                        (r.tilt_z_uncorrected_urad - (TRUE_Z - wx_true / wr * 1e6)).abs()
                            <= TILT_TOL_URAD
                    );
                }
            }
        }
    }
}

#[test]
fn misalignment_and_rate_offsets_do_not_change_tilt() {
    // ψ tilts the sensing axis: it adds −(ωr + Ω_y)·sin ψ to the rate offset
    // (cancelled exactly), and scales the Earth projection by cos ψ, which
    // the single-gyro correction does not know: a physical error of
    // (1 − cos ψ)·|ω_earth|/ωr (0.021 µrad at 1° and 0.05 rotations/s,
    // 0.002 µrad at 0.5). The single gyro is therefore held to 0.01 µrad at
    // rates ≥ 0.5 rotations/s; the pair, where the cos ψ factor cancels, at all.
    for &rate in &RATES {
        let (_, base) = run(&pair_config("ideal", rate, duration(rate), 36.0, 30.0, ""));
        for &(psi, bias) in &[
            (1.0, 0.0),
            (0.0, 100.0),
            (0.0, -100.0),
            (1.0, 37.0),
            (0.3, -100.0),
        ] {
            let extra = format!("misalignment_deg = {psi}\nrate_offset_deg_h = {bias}");
            let (sim, res) = run(&pair_config(
                "ideal",
                rate,
                duration(rate),
                36.0,
                30.0,
                &extra,
            ));
            let ctx = format!("rate {rate}, ψ {psi}°, bias {bias}°/h");
            for (a, b) in res.rows.iter().zip(&base.rows).filter(|(a, _)| a.complete) {
                if rate >= 0.5 {
                    assert!(
                        (a.tilt_z_urad - b.tilt_z_urad).abs() <= TILT_TOL_URAD
                            && (a.tilt_x_urad - b.tilt_x_urad).abs() <= TILT_TOL_URAD,
                        "{ctx}: rev {}: Δz {:e} Δx {:e}",
                        a.revolution,
                        a.tilt_z_urad - b.tilt_z_urad,
                        a.tilt_x_urad - b.tilt_x_urad
                    );
                }
                // The rate offset reads bias − (ωr + Ω_y)·sin ψ: the simulator's
                // expected value, to 10⁻⁶ relative (floor 10⁻⁶ °/h for ψ = 0,
                // bias 0, where only rounding of θ(t+T) − θ(t) remains).
                let expected = sim.truth.gyros[a.gyro as usize].expected_rate_offset_deg_h;
                assert!(
                    (a.rate_offset_deg_h - expected).abs() <= 1e-6 * expected.abs().max(1.0),
                    "{ctx}: rate offset {} vs {expected}",
                    a.rate_offset_deg_h
                );
            }
            for (a, b) in res.pairs.iter().zip(&base.pairs) {
                assert!(
                    (a.tilt_z_urad - b.tilt_z_urad).abs() <= TILT_TOL_URAD
                        && (a.tilt_x_urad - b.tilt_x_urad).abs() <= TILT_TOL_URAD,
                    "{ctx}: pair rev {}: Δz {:e} Δx {:e}",
                    a.revolution,
                    a.tilt_z_urad - b.tilt_z_urad,
                    a.tilt_x_urad - b.tilt_x_urad
                );
            }
        }
    }
}
