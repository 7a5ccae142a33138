//! The scalar f64 reference: plain loops that read like METHOD.md. The oracle
//! every fast path is tested against; never tuned.
//!
//! It rebuilds the channel's angle θ(t) in radians as one f64 array (memory:
//! 8 bytes per sample of one gyro at a time):
//! - angle: the samples, unwrapped through their first differences when the
//!   output wraps (valid while one sample step stays below π, a weaker
//!   condition than METHOD §7's |θ(t+h) − θ(t)| < π);
//! - rate: the trapezoid rule, `θ[i+1] = θ[i] + (ω[i] + ω[i+1])/2·Δt`;
//! - delta-angle: the running sum, `θ[i] = θ[i−1] + Δ[i]`.
//!
//! A non-finite sample contributes nothing to the reconstruction (so the
//! revolutions whose footprint avoids it are unaffected) and is counted as
//! invalid in every revolution whose footprint contains it.

use super::{Backend, BackendInfo, StatsSink};
use crate::error::Result;
use crate::manifest::Quantity;
use crate::phase;
use crate::plan::{Lag, Plan, Revolution};
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;

/// The f64 scalar backend.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReferenceBackend;

impl ReferenceBackend {
    /// The reference backend (always available).
    pub fn new() -> Self {
        ReferenceBackend
    }
}

impl Backend for ReferenceBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            name: "reference",
            detail: "f64 scalar reference".into(),
            simd_path: None,
            adapter: None,
            why: "the oracle: plain f64 loops".into(),
        }
    }

    /// One gyro at a time, one part per gyro, on the calling thread.
    fn stream(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        sink: &mut dyn StatsSink,
        progress: &Progress,
    ) -> Result<()> {
        super::check_jobs("reference", channels, plans)?;
        let parts: Vec<(usize, usize)> = plans
            .iter()
            .enumerate()
            .map(|(g, p)| (g, p.revolutions().len()))
            .collect();
        let mut writers = sink.writers(&parts)?;
        for ((channel, plan), writer) in channels.iter().zip(plans).zip(&mut writers) {
            let (theta, invalid) = angle_rad(channel, plan.sample_rate_hz());
            for rev in plan.revolutions() {
                writer.push(&rev, &revolution(&theta, &invalid, plan, &rev));
            }
            progress.advance(channel.bytes());
        }
        Ok(())
    }
}

/// Rebuilds θ (rad) and the per-sample invalid mask.
pub fn angle_rad(channel: &Channel<'_>, sample_rate_hz: f64) -> (Vec<f64>, Vec<bool>) {
    let n = channel.len;
    let scale = channel.scale_to_rad;
    let mut theta = vec![0.0; n];
    let invalid: Vec<bool> = (0..n).map(|i| !channel.raw(i).is_finite()).collect();
    match channel.quantity {
        Quantity::Angle => match channel.wrap_period_raw() {
            None => {
                for i in 0..n {
                    theta[i] = if invalid[i] {
                        0.0
                    } else {
                        channel.raw(i) * scale
                    };
                }
            }
            Some(period) => {
                let mut last_raw = None;
                let mut last_theta = 0.0;
                for i in 0..n {
                    if invalid[i] {
                        theta[i] = last_theta;
                        continue;
                    }
                    let raw = channel.raw(i);
                    last_theta = match last_raw {
                        None => raw * scale,
                        Some(prev) => last_theta + wrap(raw - prev, period) * scale,
                    };
                    last_raw = Some(raw);
                    theta[i] = last_theta;
                }
            }
        },
        Quantity::Rate => {
            let dt = 1.0 / sample_rate_hz;
            for i in 1..n {
                let step = if invalid[i] || invalid[i - 1] {
                    0.0
                } else {
                    0.5 * (channel.raw(i - 1) + channel.raw(i)) * scale * dt
                };
                theta[i] = theta[i - 1] + step;
            }
        }
        Quantity::DeltaAngle => {
            for i in 1..n {
                let step = if invalid[i] {
                    0.0
                } else {
                    channel.raw(i) * scale
                };
                theta[i] = theta[i - 1] + step;
            }
        }
    }
    (theta, invalid)
}

/// Reduces `x` to [−period/2, period/2).
fn wrap(x: f64, period: f64) -> f64 {
    x - period * (x / period + 0.5).floor()
}

/// θ at `i + lag`: the sample itself for a whole lag, else 4-point cubic
/// Lagrange interpolation (error bound in [`Lag::cubic_weights`]).
fn at_lag(theta: &[f64], i: usize, lag: &Lag) -> f64 {
    let j = i + lag.whole();
    if !lag.is_fractional() {
        return theta[j];
    }
    let w = lag.cubic_weights();
    // Interpolate differences from θ[j] so large unwrapped angles lose nothing.
    let base = theta[j];
    base + w[0] * (theta[j - 1] - base)
        + w[2] * (theta[j + 1] - base)
        + w[3] * (theta[j + 2] - base)
}

/// `y = D/4` and `θ(t+2h) − θ(t)` at window start `i` of the rebuilt angle
/// `theta` (from [`angle_rad`]).
pub fn second_difference(theta: &[f64], i: usize, plan: &Plan) -> (f64, f64) {
    let t0 = theta[i];
    let t1 = at_lag(theta, i, &plan.half());
    let t2 = at_lag(theta, i, &plan.full());
    let d = (t2 - t1) - (t1 - t0);
    (d / 4.0, t2 - t0)
}

fn revolution(theta: &[f64], invalid: &[bool], plan: &Plan, rev: &Revolution) -> RevStats {
    let mut s = RevStats {
        invalid: invalid[rev.footprint.0..=rev.footprint.1]
            .iter()
            .filter(|&&b| b)
            .count() as u64,
        ..RevStats::default()
    };
    for i in rev.start..rev.end {
        let (y, full_step) = second_difference(theta, i, plan);
        let phi = plan.phase_rad(rev, i);
        let (sin, cos) = phi.sin_cos();
        s.sum_y_cos += y * cos;
        s.sum_y_sin += y * sin;
        s.sum_y2 += y * y;
        s.rate_sum += full_step;
    }
    for (q, pick) in rev.picks.iter().enumerate() {
        s.picks[q] = match pick {
            None => f64::NAN,
            Some(p) => {
                phase::interpolate_pick(p, second_difference(theta, p.sample, plan).0, || {
                    second_difference(theta, p.sample + 1, plan).0
                })
            }
        };
    }
    s
}
