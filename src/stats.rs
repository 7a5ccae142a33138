//! The sufficient statistics every backend returns per revolution (DESIGN §1).

/// Sufficient statistics of one gyro's revolution: only what depends on the
/// data. What depends on the phase alone (the window starts' count and
/// `Σcos²φ, Σsin²φ, Σcos φ·sin φ`) comes from [`crate::phase`].
///
/// `y = D/4` at each window start, `D = θ(t+2h) − 2θ(t+h) + θ(t)` in radians;
/// `φ` is the window start's phase relative to the revolution's phase 0
/// ([`crate::plan::Plan::phase_rad`]). Everything after these numbers is the
/// shared f64 solve, so backends are compared on these alone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RevStats {
    /// Σ y·cos φ (rad).
    pub sum_y_cos: f64,
    /// Σ y·sin φ (rad).
    pub sum_y_sin: f64,
    /// Σ y² (rad²), for the fit residual.
    pub sum_y2: f64,
    /// y at the instants of phase 0, π/2, π, 3π/2 (rad), NaN where unavailable.
    pub picks: [f64; 4],
    /// Σ (θ(t+T) − θ(t)) over the window starts (rad); divided by `T` times
    /// the window starts it is the rate offset.
    pub rate_sum: f64,
    /// Non-finite samples in the revolution's footprint. Any makes the
    /// revolution invalid; the other fields are then unspecified.
    pub invalid: u64,
}

impl RevStats {
    /// Whether the revolution's statistics are usable (no invalid samples).
    pub fn is_valid(&self) -> bool {
        self.invalid == 0
    }
}
