//! The one rebuild of the angle θ (rad) from a channel's stored samples,
//! shared by the reference, the cpu's f64 kernel and the gpu's host path, so
//! that all of them round each step identically (METHOD §7, DESIGN §3):
//!
//! - angle: the samples times the unit, unwrapped through their first
//!   differences when the output wraps (`d − P·⌊d/P + ½⌋`, valid while one
//!   sample step stays below half the period);
//! - rate: the trapezoid rule, `θ[i] = θ[i−1] + (ω[i−1] + ω[i])/2·scale·Δt`;
//! - delta-angle: the running sum, `θ[i] = θ[i−1] + Δ[i]·scale`.
//!
//! A non-finite sample contributes nothing (a zero step; an unwrapped angle
//! holds its last value), so only the revolutions whose windows read it are
//! affected, and those are invalid anyway.

use crate::manifest::Quantity;

/// Where θ is counted from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// As stored: an angle is its sample times the unit (the reference's
    /// global θ over the whole channel).
    Absolute,
    /// From the first sample of the slice (a span or a chunk): only
    /// differences are ever used, and a local origin keeps θ small.
    Local,
}

/// What the rebuild needs to know about a channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rebuild {
    /// What the samples are.
    pub quantity: Quantity,
    /// The wrap period in stored units, for a wrapping angle output.
    pub wrap_period_raw: Option<f64>,
    /// Stored unit → radians.
    pub scale: f64,
    /// The sample interval, s.
    pub dt: f64,
}

impl Rebuild {
    /// Rebuilds θ (rad) in place: `x` holds consecutive stored samples (as
    /// f64) on entry and θ at the same samples on return.
    pub fn apply(&self, x: &mut [f64], origin: Origin) {
        let scale = self.scale;
        match (self.quantity, self.wrap_period_raw) {
            (Quantity::Angle, None) => {
                let base = match origin {
                    Origin::Absolute => 0.0,
                    Origin::Local => x.iter().find(|v| v.is_finite()).map_or(0.0, |v| v * scale),
                };
                for v in x.iter_mut() {
                    *v = if v.is_finite() { *v * scale } else { 0.0 } - base;
                }
            }
            (Quantity::Angle, Some(period)) => {
                let mut last_raw: Option<f64> = None;
                let mut theta = 0.0;
                for v in x.iter_mut() {
                    let raw = *v;
                    if raw.is_finite() {
                        theta = match (last_raw, origin) {
                            (None, Origin::Absolute) => raw * scale,
                            (None, Origin::Local) => 0.0,
                            (Some(prev), _) => theta + wrap(raw - prev, period) * scale,
                        };
                        last_raw = Some(raw);
                    }
                    *v = theta;
                }
            }
            (Quantity::Rate, _) => {
                let Some(first) = x.first_mut() else {
                    return;
                };
                let mut prev = std::mem::replace(first, 0.0);
                let mut theta = 0.0;
                for v in x.iter_mut().skip(1) {
                    let raw = *v;
                    if prev.is_finite() && raw.is_finite() {
                        theta += 0.5 * (prev + raw) * scale * self.dt;
                    }
                    prev = raw;
                    *v = theta;
                }
            }
            (Quantity::DeltaAngle, _) => {
                let Some(first) = x.first_mut() else {
                    return;
                };
                *first = 0.0;
                let mut theta = 0.0;
                for v in x.iter_mut().skip(1) {
                    if v.is_finite() {
                        theta += *v * scale;
                    }
                    *v = theta;
                }
            }
        }
    }
}

/// Reduces `x` to [−period/2, period/2).
pub fn wrap(x: f64, period: f64) -> f64 {
    x - period * (x / period + 0.5).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rebuild(quantity: Quantity, wrap: Option<f64>, x: &[f64], origin: Origin) -> Vec<f64> {
        let mut v = x.to_vec();
        Rebuild {
            quantity,
            wrap_period_raw: wrap,
            scale: 2.0,
            dt: 0.5,
        }
        .apply(&mut v, origin);
        v
    }

    #[test]
    fn each_quantity_by_its_definition() {
        let x = [1.0, 3.0, f64::NAN, 4.0];
        // Angle: the samples times the unit (a NaN contributes 0).
        assert_eq!(
            rebuild(Quantity::Angle, None, &x, Origin::Absolute),
            [2.0, 6.0, 0.0, 8.0]
        );
        assert_eq!(
            rebuild(Quantity::Angle, None, &x, Origin::Local),
            [0.0, 4.0, -2.0, 6.0]
        );
        // Wrapped at period 4: 1 → 3 is a step of −2 (wrapped), the NaN holds, 3 → 4 is +1.
        assert_eq!(
            rebuild(Quantity::Angle, Some(4.0), &x, Origin::Absolute),
            [2.0, -2.0, -2.0, 0.0]
        );
        assert_eq!(
            rebuild(Quantity::Angle, Some(4.0), &x, Origin::Local),
            [0.0, -4.0, -4.0, -2.0]
        );
        // Rate: trapezoid, each step (a + b)/2·2·0.5; steps touching the NaN are 0.
        assert_eq!(
            rebuild(Quantity::Rate, None, &x, Origin::Local),
            [0.0, 2.0, 2.0, 2.0]
        );
        // Delta-angle: running sum from 0 (the first increment ends at sample 0).
        assert_eq!(
            rebuild(Quantity::DeltaAngle, None, &x, Origin::Local),
            [0.0, 6.0, 6.0, 14.0]
        );
        assert!(rebuild(Quantity::Rate, None, &[], Origin::Local).is_empty());
    }
}
