//! The scalar f64 reference: plain loops that read like METHOD.md. The oracle
//! every fast path is tested against; never tuned.
//!
//! It rebuilds the channel's angle θ(t) in radians as one f64 array (memory:
//! 8 bytes per sample of one gyro at a time) with the crate's one rebuild,
//! [`crate::theta`]: unwrapped angle, trapezoid-integrated rate, summed
//! delta-angle (valid while one sample step stays below π, a weaker
//! condition than METHOD §7's |θ(t+h) − θ(t)| < π).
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
use crate::theta::{Origin, Rebuild};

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
        let parts = crate::backend::sink::one_part_per_gyro(plans);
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

/// Rebuilds θ (rad) over the whole channel ([`crate::theta`], absolute
/// origin) and the per-sample invalid mask.
pub fn angle_rad(channel: &Channel<'_>, sample_rate_hz: f64) -> (Vec<f64>, Vec<bool>) {
    let mut theta: Vec<f64> = (0..channel.len).map(|i| channel.raw(i)).collect();
    let invalid: Vec<bool> = theta.iter().map(|v| !v.is_finite()).collect();
    rebuild(channel, sample_rate_hz).apply(&mut theta, Origin::Absolute);
    (theta, invalid)
}

/// How `channel`'s samples become θ.
pub fn rebuild(channel: &Channel<'_>, sample_rate_hz: f64) -> Rebuild {
    Rebuild {
        quantity: channel.quantity,
        wrap_period_raw: match channel.quantity {
            Quantity::Angle => channel.wrap_period_raw(),
            _ => None,
        },
        scale: channel.scale_to_rad,
        dt: 1.0 / sample_rate_hz,
    }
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
            Some(p) => phase::interpolate_pick(p, |i| second_difference(theta, i, plan).0),
        };
    }
    s
}
