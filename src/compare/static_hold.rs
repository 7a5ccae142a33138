//! Static calibration (the patent's prior art 1): the rig stands still for
//! the hold; each fixed gyro's mean rate over it is taken as its bias, and
//! afterwards the angle less that bias × time is the orientation change.
//!
//! The hold's mean rate is bias **plus** the Earth rate along the sensing
//! axis (plus any base motion in the hold): all are removed together, so the
//! method needs no site data — and cannot recover the Earth rate, which it
//! cannot tell from the bias. What it cannot remove is the bias's change
//! after the hold: with a Gauss–Markov drift of rms σ and correlation time
//! τc the error's variance is that of ∫(b − b̂) over the covariance
//! σ²·e^(−|Δ|/τc), ≈ Var(b̂)·t² + 2σ²·τc·t for t ≫ τc, where the hold's
//! estimate b̂ is one average of a bias that keeps wandering (Var(b̂) ≈
//! σ²·2τc/T_hold for a hold much longer than τc, ≈ σ² for a short one): it
//! grows ∝ σ·t, on top of the hold's own noise N/√T_hold × t and the angle
//! random walk N·√t, and a drift twice as large doubles it.

//!
//! The expected error ([`variance`]) is that sum for the sensor's noise
//! model, per axis: the drift's integral in closed form, the ARW, and the
//! angle quantum on the three samples the estimate reads.

use crate::sim::generate::NoiseParams;

use super::rig::{Axis, FixedChannels};
use super::track::{EarthRate, Track};

/// The variance (rad²) of one axis's error `t` after a hold of `hold` s:
/// the estimate θ(t0 + t) − θ(t0) − (θ(t0) − θ(0))·t/hold against a
/// Gauss–Markov drift (rms σ, correlation time τ: covariance
/// σ²·e^(−|Δ|/τ)), angle random walk N and an angle quantum q:
///
/// ```text
/// σ²·[I(t) + (t/T)²·I(T) − 2(t/T)·X]      I(L) = 2τL − 2τ²(1 − e^(−L/τ)),
///                                         X = τ²(1 − e^(−T/τ))(1 − e^(−t/τ))
/// + N²·(t + t²/T) + q²/12·(1 + (1 + t/T)² + (t/T)²)
/// ```
pub fn variance(noise: &NoiseParams, hold: f64, t: f64) -> f64 {
    let (sigma, tau) = (noise.drift, noise.drift_tau);
    let r = t / hold;
    let drift = if sigma > 0.0 {
        let i = |l: f64| 2.0 * tau * l - 2.0 * tau * tau * (1.0 - (-l / tau).exp());
        let x = tau * tau * (1.0 - (-hold / tau).exp()) * (1.0 - (-t / tau).exp());
        sigma * sigma * (i(t) + r * r * i(hold) - 2.0 * r * x)
    } else {
        0.0
    };
    let arw = noise.arw * noise.arw * (t + t * r);
    let quantum = noise.quant * noise.quant / 12.0 * (1.0 + (1.0 + r) * (1.0 + r) + r * r);
    drift + arw + quantum
}

/// The orientation track of the static calibration from the x and z gyros'
/// held channels (`channels[Axis::index]`), hold `[0, i0]` samples at `fs`,
/// with the sensor's `noise` for the expected error.
pub fn measure(
    channels: &[FixedChannels; 2],
    i0: usize,
    fs: f64,
    noise: &NoiseParams,
) -> (Track, EarthRate) {
    let t0 = i0 as f64 / fs;
    let bias: [f64; 2] = std::array::from_fn(|k| {
        let th = &channels[k].held;
        (th[i0] - th[0]) / t0
    });
    let n = channels[0].held.len();
    let mut track = Track::default();
    for i in i0..n {
        let t = i as f64 / fs;
        let o = |a: Axis| {
            let k = a.index();
            let th = &channels[k].held;
            (th[i] - th[i0] - bias[k] * (t - t0)) * 1e6
        };
        let v = if i == i0 {
            0.0
        } else {
            variance(noise, t0, t - t0) * 1e12
        };
        track.push(t, [o(Axis::X), o(Axis::Z)], [v, v]);
    }
    (
        track,
        EarthRate {
            measured_deg_h: None,
            north: None,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closed_form_is_the_covariance_integrated() {
        // ∫∫ w(u)·w(v)·σ²·e^(−|u−v|/τ) by the midpoint rule, w = −t/T over the
        // hold and 1 over the t after it.
        let noise = NoiseParams::drift_only(1.454e-5, 100.0);
        for (hold, t) in [(60.0, 600.0), (600.0, 60.0), (200.0, 1200.0)] {
            let h = 0.5;
            let s: Vec<f64> = (0..((hold + t) / h) as usize)
                .map(|k| (k as f64 + 0.5) * h)
                .collect();
            let w = |x: f64| if x < hold { -t / hold * h } else { h };
            let mut sum = 0.0;
            for &a in &s {
                for &b in &s {
                    sum += w(a) * w(b) * (-(a - b).abs() / noise.drift_tau).exp();
                }
            }
            let numeric = noise.drift * noise.drift * sum;
            let closed = variance(&noise, hold, t);
            // The midpoint rule on a kernel with a kink: O(h²/τ) relative.
            assert!(
                (numeric / closed - 1.0).abs() < 1e-3,
                "{hold} {t}: {numeric} vs {closed}"
            );
        }
    }
}
