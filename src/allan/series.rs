//! A gyro channel as a phase series: the angle x (rad) at N+… instants τ0
//! apart, from which every Allan-type variance is a finite difference.
//!
//! - `angle`: the samples themselves (the phase analogue), referred to
//!   sample 0; a wrapping output is unwrapped through its wrapped first
//!   differences exactly as `process` does ([`crate::backend::reference::angle_rad`]:
//!   x[i] = x[i−1] + wrap(raw[i] − raw[i−1])·scale), valid while one sample
//!   step stays below half a turn.
//! - `rate`: the frequency analogue. Each sample is taken as the mean rate
//!   over its interval, so x[0] = 0 and x[i+1] = x[i] + (ω[i] − ω̄)·τ0:
//!   N rate samples give N+1 phase points (allantools `frequency2phase`:
//!   the same mean removal, which no second difference can see and which
//!   keeps the running sum small). This is the rectangle rule, not the
//!   trapezoid `process` integrates with: the Allan deviation of a rate
//!   record is by definition that of its interval means (IEEE 952 §C),
//!   and the trapezoid would filter white rate noise at τ0.
//! - `delta-angle`: x[i+1] = x[i] + (Δθ[i] − mean)·scale: also N+1 points.
//!
//! Non-finite samples are refused (with the index of the first and their
//! count): an Allan deviation over a gap is not defined, and silently
//! bridging it would bias every τ that spans it. Cut the record at the gap.

use crate::manifest::Quantity;
use crate::recording::Channel;

/// The first non-finite sample of a channel and how many there are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFinite {
    /// Index of the first NaN or ±∞ sample.
    pub first: usize,
    /// How many samples are not finite.
    pub count: usize,
}

/// The phase (rad) of `channel` sampled at `sample_rate_hz`; see the module
/// docs for each quantity. The length is N for angle, N + 1 for rate and
/// delta-angle.
pub fn phase_rad(channel: &Channel<'_>, sample_rate_hz: f64) -> Result<Vec<f64>, NonFinite> {
    let n = channel.len;
    let mut bad = NonFinite {
        first: usize::MAX,
        count: 0,
    };
    for i in 0..n {
        if !channel.raw(i).is_finite() {
            bad.first = bad.first.min(i);
            bad.count += 1;
        }
    }
    if bad.count > 0 {
        return Err(bad);
    }
    let scale = channel.scale_to_rad;
    Ok(match channel.quantity {
        Quantity::Angle => match channel.wrap_period_raw() {
            None => {
                let r0 = channel.raw(0);
                (0..n).map(|i| (channel.raw(i) - r0) * scale).collect()
            }
            Some(period) => {
                let mut x = Vec::with_capacity(n);
                let mut prev = channel.raw(0);
                let mut theta = 0.0;
                x.push(theta);
                for i in 1..n {
                    let raw = channel.raw(i);
                    theta += wrap(raw - prev, period) * scale;
                    prev = raw;
                    x.push(theta);
                }
                x
            }
        },
        Quantity::Rate => integrate(channel, scale / sample_rate_hz),
        Quantity::DeltaAngle => integrate(channel, scale),
    })
}

/// The channel's own f32 samples when it is a contiguous, non-wrapping f32
/// angle (then the phase is the samples times the scale, and the sums can
/// read the memory map directly: see [`super::curve_f32_angle`]).
pub fn direct_f32_angle<'a>(channel: &Channel<'a>) -> Option<&'a [f32]> {
    match channel.samples {
        crate::npy::Samples::F32(s)
            if channel.quantity == Quantity::Angle && !channel.wrap && channel.stride == 1 =>
        {
            s.get(channel.offset..channel.offset + channel.len)
        }
        _ => None,
    }
}

/// x[0] = 0, x[i+1] = x[i] + (s[i] − mean)·k.
fn integrate(channel: &Channel<'_>, k: f64) -> Vec<f64> {
    let n = channel.len;
    let mean = (0..n).map(|i| channel.raw(i)).sum::<f64>() / n as f64;
    frequency_to_phase_with_mean((0..n).map(|i| channel.raw(i)), mean, k, n)
}

/// A frequency-analogue series (rate samples, per-revolution values) as
/// phase: x[0] = 0, x[i+1] = x[i] + (y[i] − ȳ)·τ0. N values give N+1 points.
pub fn frequency_to_phase(y: &[f64], tau0_s: f64) -> Vec<f64> {
    let mean = y.iter().sum::<f64>() / y.len().max(1) as f64;
    frequency_to_phase_with_mean(y.iter().copied(), mean, tau0_s, y.len())
}

fn frequency_to_phase_with_mean(
    y: impl Iterator<Item = f64>,
    mean: f64,
    k: f64,
    n: usize,
) -> Vec<f64> {
    let mut x = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    x.push(acc);
    for v in y {
        acc += (v - mean) * k;
        x.push(acc);
    }
    x
}

/// Reduces `x` to [−period/2, period/2) (the reference backend's rule).
fn wrap(x: f64, period: f64) -> f64 {
    x - period * (x / period + 0.5).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::Samples;

    #[test]
    fn wrapped_angles_unwrap_like_the_reference() {
        // A ramp of 0.7 rad per sample, wrapped to ±π, in degrees.
        let raw: Vec<f64> = (0..200)
            .map(|i| {
                let t = 0.7 * i as f64 + 0.1;
                (t + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
            })
            .map(f64::to_degrees)
            .collect();
        let ch = Channel::contiguous(Samples::F64(&raw), Quantity::Angle, 1f64.to_radians(), true);
        let x = phase_rad(&ch, 100.0).unwrap();
        let (theta, _) = crate::backend::reference::angle_rad(&ch, 100.0);
        for i in 0..raw.len() {
            // The reference starts at raw[0]·scale, we at 0: same steps.
            let want = theta[i] - theta[0];
            // Both sum the same steps; the subtraction of θ[0] costs one
            // rounding of |θ| ≤ 140 rad: 140·2⁻⁵² ≈ 3e-14.
            assert!((x[i] - want).abs() < 1e-12, "{i}: {} vs {want}", x[i]);
        }
    }

    #[test]
    fn non_finite_samples_are_counted() {
        let raw = [1.0, f64::NAN, 2.0, f64::INFINITY];
        let ch = Channel::contiguous(Samples::F64(&raw), Quantity::Rate, 1.0, false);
        assert_eq!(phase_rad(&ch, 1.0), Err(NonFinite { first: 1, count: 2 }));
    }
}
