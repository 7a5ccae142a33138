//! 180° reversal (the patent's prior art 3, by a mechanism): each fixed
//! gyro is flipped about the spin axis at the end of every interval τ, so
//! it senses +Ω·p and −Ω·p in turn while its bias keeps its sign. Over a
//! pair of intervals, the difference of the two angle increments,
//!
//! ```text
//! Δ₊ − Δ₋ = 2·(Ω·p)·(τ − t_f) + (b₊ − b₋)·τ + (F₊ − F₋)
//! ```
//!
//! cancels the bias to the extent it stays constant over 2τ (the difference
//! method); its sum, the bias. Divided by 2(τ − t_f) (the time at rest) it
//! is the pair's mean rate along p, assumed the same while flipping; times
//! 2τ less the Earth rate along p, the pair's orientation change.
//!
//! - **The Earth rate flips with the sensing axis**, like the base's own
//!   rotation: the difference keeps it. So the reversal recovers the Earth
//!   rate along each sensing axis (measured here as its mean rate in the
//!   hold), but cannot tell it from a turn of the base: the orientation
//!   change needs the site data's Earth rate removed (the patent's fig. 13,
//!   "Earth rotation: correctable").
//! - **Flips** (F): the mechanism turns +180° after an even interval and back
//!   −180° after an odd one, so the sensing axis sweeps through the other
//!   axis the same way both times and that term cancels in the difference;
//!   a misaligned sensing axis (ψ) then senses the flip itself, −π·sin ψ and
//!   +π·sin ψ, which does not cancel (ψ = 0 in every sensor preset).
//! - **Bias drift** survives as its change between the two intervals. The
//!   sum of the pairs' differences is the bias demodulated by the ±1 square
//!   wave of the positions (period 2τ): its variance grows as
//!   t·(8/π²)·Σ_h S_b(h/2τ)/h² over the odd harmonics h, S_b the drift's
//!   spectrum. For a Gauss–Markov drift of rms σ and correlation time
//!   τc ≫ τ, S_b ≈ K²/(2πf)² there (K = σ·√(2/τc)), so the error is
//!   ≈ K·τ·√(t/12): ∝ the drift, ∝ τ, ∝ √t (0.36 mrad after an hour for the
//!   TA4265 at τ = 10 s), beside the angle random walk N·√t
//!   (× τ/(τ − t_f) ≈ 1).

//!
//! The expected error ([`variance`]) is that sum for the sensor's noise
//! model, per axis: the Gauss–Markov drift with the intervals' signs, the
//! ARW, and the angle quantum at the interval boundaries.

use crate::sim::generate::NoiseParams;

use super::rig::{Axis, FixedChannels, Flips};
use super::track::{EarthRate, Track};

/// The variance (rad²) of one axis's error `t` after the hold (a whole
/// number M of intervals τ, flips of t_f; g = τ/(τ − t_f), the rest-time
/// scaling), for a Gauss–Markov drift (rms σ, correlation time τc:
/// covariance σ²·e^(−|Δ|/τc)), angle random walk N and angle quantum q:
///
/// ```text
/// g²·[ σ²·(M·I − 2c·Σ_{d=1}^{M−1} (M − d)·(−q)^(d−1)) + N²·t + q²/3·M ]
/// I = 2τc·τ − 2τc²·(1 − q),  c = τc²·(1 − q)²,  q = e^(−τ/τc)
/// ```
///
/// the drift integrated over each interval with the interval's sign ±1
/// (I: one interval with itself; c·q^(d−1): two intervals d apart), the sum
/// in closed form; each interval boundary's sample enters the sum of the
/// differences twice (±2). For t ≫ τc this tends to the demodulated
/// spectrum of the module docs, ≈ K·τ·√(t/12); before, the window's ends
/// add up to (0.1 mrad)² for the TA4265.
pub fn variance(noise: &NoiseParams, flips: &Flips, t: f64) -> f64 {
    let tau = flips.interval_s;
    let g = tau / (tau - flips.flip_s);
    let m = (t / tau).round().max(1.0);
    let (sigma, tc) = (noise.drift, noise.drift_tau);
    let drift = if sigma > 0.0 {
        let q = (-tau / tc).exp();
        let r = -q;
        let i = 2.0 * tc * tau - 2.0 * tc * tc * (1.0 - q);
        let c = tc * tc * (1.0 - q) * (1.0 - q);
        // Σ_{e=0}^{n−1} (n − e)·r^e, n = M − 1.
        let n = m - 1.0;
        let sum = (n * (1.0 - r) - r * (1.0 - r.powf(n))) / ((1.0 - r) * (1.0 - r));
        sigma * sigma * (m * i - 2.0 * c * sum)
    } else {
        0.0
    };
    let arw = noise.arw * noise.arw * t;
    let quantum = noise.quant * noise.quant / 3.0 * m;
    g * g * (drift + arw + quantum)
}

/// The rate along each sensing axis for every pair of intervals, with the
/// pair's start time: `(t_start, [rate_x, rate_z])`, rad/s.
fn pair_rates(channels: &[FixedChannels; 2], flips: &Flips, fs: f64) -> Vec<(f64, [f64; 2])> {
    let m = (flips.interval_s * fs).round() as i64;
    let i0 = (flips.t0 * fs).round() as i64;
    let n = channels[0].flipped.len() as i64;
    let rest = flips.interval_s - flips.flip_s;
    // Pairs start at i0 + 2k·m, k any integer, wholly inside the data.
    let first_k = -(i0 / (2 * m));
    let mut out = Vec::new();
    let mut k = first_k;
    loop {
        let b = i0 + 2 * k * m;
        if b + 2 * m > n - 1 {
            break;
        }
        let rates = std::array::from_fn(|a| {
            let th = &channels[a].flipped;
            let (b, m) = (b as usize, m as usize);
            let plus = th[b + m] - th[b];
            let minus = th[b + 2 * m] - th[b + m];
            (plus - minus) / (2.0 * rest)
        });
        out.push((b as f64 / fs, rates));
        k += 1;
    }
    out
}

/// The orientation track of the reversal, with the site data's Earth rate
/// `earth_site` (rad/s about x, z) removed, and the Earth rate it measured
/// in the hold (its mean pair rate there); `noise` for the expected error.
pub fn measure(
    channels: &[FixedChannels; 2],
    flips: &Flips,
    fs: f64,
    earth_site: [f64; 2],
    noise: &NoiseParams,
) -> (Track, EarthRate) {
    let pairs = pair_rates(channels, flips, fs);
    let span = 2.0 * flips.interval_s;
    let (mut sum, mut count) = ([0.0; 2], 0usize);
    let mut track = Track::default();
    let mut o = [0.0f64; 2];
    for &(t, r) in &pairs {
        if t + span <= flips.t0 + 1e-9 {
            for a in Axis::BOTH {
                sum[a.index()] += r[a.index()];
            }
            count += 1;
        } else if t >= flips.t0 - 1e-9 {
            if track.times.is_empty() {
                track.push(t, o, [0.0; 2]);
            }
            for k in 0..2 {
                o[k] += (r[k] - earth_site[k]) * span * 1e6;
            }
            let v = variance(noise, flips, t + span - flips.t0) * 1e12;
            track.push(t + span, o, [v, v]);
        }
    }
    let measured = (count > 0).then(|| {
        [
            sum[0] / count as f64 * crate::earth::RAD_S_TO_DEG_H,
            sum[1] / count as f64 * crate::earth::RAD_S_TO_DEG_H,
        ]
    });
    (
        track,
        EarthRate {
            measured_deg_h: measured,
            north: None,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closed_form_is_the_covariance_integrated_with_the_signs() {
        // Σ_i Σ_j s_i·s_j·σ²·e^(−|u_i − u_j|/τc)·h² by the midpoint rule, s = ±1
        // per interval: 82.9, 143.5, 177.9 µrad after 60, 300, 600 s for the
        // TA4265's drift at τ = 10 s (the asymptote K·τ·√(t/12) gives 46,
        // 103, 145: the window's ends).
        let noise = NoiseParams::drift_only(1.454e-5, 100.0);
        let flips = Flips {
            t0: 0.0,
            interval_s: 10.0,
            flip_s: 0.0,
        };
        for (t, want_urad) in [(60.0, 82.9), (300.0, 143.5), (600.0, 177.9)] {
            let h = 0.25;
            let u: Vec<(f64, f64)> = (0..(t / h) as usize)
                .map(|k| {
                    let x = (k as f64 + 0.5) * h;
                    let sign = if (x / 10.0).floor() as i64 % 2 == 0 {
                        1.0
                    } else {
                        -1.0
                    };
                    (x, sign * h)
                })
                .collect();
            let mut sum = 0.0;
            for &(a, wa) in &u {
                for &(b, wb) in &u {
                    sum += wa * wb * (-(a - b).abs() / noise.drift_tau).exp();
                }
            }
            let numeric = noise.drift * noise.drift * sum;
            let closed = variance(&noise, &flips, t);
            assert!(
                (numeric / closed - 1.0).abs() < 1e-3,
                "{t}: {numeric} vs {closed}"
            );
            assert!(
                (closed.sqrt() * 1e6 - want_urad).abs() < 0.1,
                "{t}: {}",
                closed.sqrt() * 1e6
            );
        }
    }
}
