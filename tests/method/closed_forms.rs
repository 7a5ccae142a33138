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
