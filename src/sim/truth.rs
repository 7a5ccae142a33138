//! What was simulated, for checking a processed result against (`truth.json`).

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

/// The true parameters of one gyro channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroTruth {
    /// Channel name.
    pub name: String,
    /// Signed nominal turntable rate, rotations per second.
    pub rotation_hz: f64,
    /// Turntable angle at t = 0, degrees.
    pub phase0_deg: f64,
    /// Static deflection about x, µrad.
    pub tilt_x_urad: f64,
    /// Static deflection about z, µrad.
    pub tilt_z_urad: f64,
    /// Wobble amplitude, µrad.
    pub wobble_urad: f64,
    /// Revolutions per wobble cycle.
    pub wobble_revolutions: f64,
    /// Wobble phase, degrees.
    pub wobble_phase_deg: f64,
    /// Constant part of the rate offset (bias), °/h.
    pub rate_offset_deg_h: f64,
    /// The constant co-rotating rate the method's rate-offset output should
    /// read: bias − (ωr + Ω_y)·sin ψ (METHOD §6), °/h.
    pub expected_rate_offset_deg_h: f64,
    /// Sensing-axis misalignment ψ, degrees.
    pub misalignment_deg: f64,
    /// Angle offset θ0, degrees.
    pub angle_offset_deg: f64,
    /// Drift rms, °/h.
    pub drift_deg_h: f64,
    /// Drift correlation time, s.
    pub drift_tau_s: f64,
    /// Fluctuation amplitude, °/h.
    pub fluct_deg_h: f64,
    /// Fluctuation period, s.
    pub fluct_period_s: f64,
    /// Fluctuation phase, degrees.
    pub fluct_phase_deg: f64,
    /// Angle random walk, °/√h.
    pub arw_deg_rth: f64,
    /// Angle quantum, µrad.
    pub quant_urad: f64,
    /// Turntable speed jitter rms, ppm.
    pub speed_jitter_ppm: f64,
    /// Earth rate about the fixed x axis, rad/s (the gyro senses it × cos ψ).
    pub omega_x_rad_s: f64,
    /// Earth rate along the spin axis y, rad/s (sensed only through ψ).
    pub omega_y_rad_s: f64,
    /// Earth rate about z (up), rad/s (the gyro senses it × cos ψ).
    pub omega_z_rad_s: f64,
}

/// Everything a processed result can be compared with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// The sensor preset.
    pub sensor: String,
    /// The seed.
    pub seed: u64,
    /// Samples per second.
    pub sample_rate_hz: f64,
    /// Latitude simulated, degrees.
    pub latitude_deg: f64,
    /// Spin-axis azimuth simulated, degrees clockwise from north.
    pub azimuth_deg: f64,
    /// One entry per channel, in array order.
    pub gyros: Vec<GyroTruth>,
}

impl Truth {
    /// The true deflection (θx, θz) of gyro `gyro`'s spin axis at time `t`, µrad:
    /// static tilt plus the wobble A·(sin, cos)(2π f_w t + β),
    /// f_w = |rotation_hz| / wobble_revolutions.
    pub fn deflection_urad(&self, gyro: usize, t: f64) -> (f64, f64) {
        let g = &self.gyros[gyro];
        let arg =
            TAU * g.rotation_hz.abs() / g.wobble_revolutions * t + g.wobble_phase_deg.to_radians();
        let (s, c) = arg.sin_cos();
        (
            g.tilt_x_urad + g.wobble_urad * s,
            g.tilt_z_urad + g.wobble_urad * c,
        )
    }
}
