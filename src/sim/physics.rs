//! Kinematics: the frames, the rotating sensing axis, the deterministic signal.
//!
//! The Earth term is deliberately *not* the closed form of METHOD §3: the
//! Earth-rate vector is rotated from ENU into the fixed frame with a matrix,
//! the sensing axis is rotated about +y with another, and their dot product is
//! integrated by Gauss–Legendre quadrature. A unit test then compares the
//! result with the closed form, which checks the signs of METHOD §4.
//!
//! Frames: ENU = (east, north, up). Fixed frame: z = up, y = the spin axis,
//! horizontal at azimuth α clockwise from north, x = y × z. The sensing axis
//! at phase φ is p(φ) = R_y(φ)·p0 with p0 = (0, −sin ψ, cos ψ) and R_y the
//! right-handed rotation about +y (R_y(φ)·ẑ = (sin φ, 0, cos φ)).

use std::f64::consts::{PI, TAU};
use std::sync::Arc;

use super::base::BaseMotion;

/// Earth's rotation rate, rad/s (sidereal).
pub const EARTH_RATE_RAD_S: f64 = 7.2921150e-5;

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// The dot product.
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The cross product a × b.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// m·v.
pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// mᵀ·v.
pub fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// The matrix taking ENU components to fixed-frame (x, y, z) components: its
/// rows are x, y, z written in ENU, for a spin axis at azimuth `azimuth_rad`
/// (clockwise from north).
pub fn enu_to_fixed(azimuth_rad: f64) -> Mat3 {
    let (s, c) = azimuth_rad.sin_cos();
    let y = [s, c, 0.0];
    let z = [0.0, 0.0, 1.0];
    let x = cross(y, z);
    [x, y, z]
}

/// The Earth-rate vector in ENU at latitude `latitude_rad`: ωe·(0, cos λ, sin λ).
pub fn earth_rate_enu(latitude_rad: f64) -> Vec3 {
    let (s, c) = latitude_rad.sin_cos();
    [0.0, EARTH_RATE_RAD_S * c, EARTH_RATE_RAD_S * s]
}

/// The Earth-rate vector in the fixed frame (x, y, z).
pub fn earth_rate_fixed(latitude_rad: f64, azimuth_rad: f64) -> Vec3 {
    mat_vec(&enu_to_fixed(azimuth_rad), earth_rate_enu(latitude_rad))
}

/// The right-handed rotation by `phi` about +y.
pub fn rot_y(phi: f64) -> Mat3 {
    let (s, c) = phi.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// The sensing axis at phase 0 for misalignment `psi`: (0, −sin ψ, cos ψ).
pub fn sensing_axis_at_zero(psi: f64) -> Vec3 {
    let (s, c) = psi.sin_cos();
    [0.0, -s, c]
}

/// The sensing axis at phase `phi`: R_y(φ)·p0.
pub fn sensing_axis(phi: f64, psi: f64) -> Vec3 {
    mat_vec(&rot_y(phi), sensing_axis_at_zero(psi))
}

/// 5-point Gauss–Legendre nodes on [−1, 1].
pub const GL5_NODES: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];
/// 5-point Gauss–Legendre weights (sum 2).
pub const GL5_WEIGHTS: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// Neumaier's compensated sum: accumulates many small increments without
/// losing them to rounding of a large running total.
#[derive(Clone, Copy, Debug, Default)]
pub struct CompensatedSum {
    sum: f64,
    carry: f64,
}

impl CompensatedSum {
    /// Starts at `value`.
    pub fn new(value: f64) -> Self {
        CompensatedSum {
            sum: value,
            carry: 0.0,
        }
    }

    /// Adds `x`.
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.carry += (self.sum - t) + x;
        } else {
            self.carry += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// The current total.
    pub fn value(&self) -> f64 {
        self.sum + self.carry
    }
}

/// Everything deterministic about one gyro channel, in SI units (rad, rad/s).
#[derive(Clone, Debug, PartialEq)]
pub struct GyroModel {
    /// Channel name.
    pub name: String,
    /// Signed nominal turntable rate ωr, rad/s.
    pub omega_r: f64,
    /// Turntable angle at t = 0, rad.
    pub phase0: f64,
    /// Angle offset θ0, rad.
    pub theta0: f64,
    /// Static deflection about x, rad.
    pub tilt_x: f64,
    /// Static deflection about z, rad.
    pub tilt_z: f64,
    /// Wobble amplitude, rad.
    pub wobble: f64,
    /// Wobble angular frequency 2π·|rotation_hz|/wobble_revolutions, rad/s.
    pub wobble_omega: f64,
    /// Wobble phase β, rad.
    pub wobble_phase: f64,
    /// Constant rate offset, rad/s.
    pub bias: f64,
    /// Amplitude of the sinusoidal rate-offset fluctuation, rad/s.
    pub fluct: f64,
    /// Its angular frequency, rad/s.
    pub fluct_omega: f64,
    /// Its phase, rad.
    pub fluct_phase: f64,
    /// Sensing-axis misalignment ψ, rad.
    pub psi: f64,
    /// The Earth-rate vector in the fixed frame, rad/s.
    pub earth: Vec3,
    /// `Some` under `physics = "rigid-body"`: the base's motion, and the
    /// deflection fields above are zero. `None`: the patent's eq 1.
    pub base: Option<Arc<BaseMotion>>,
}

impl GyroModel {
    /// The nominal phase φ(t) = ωr·t + φ0 (no speed jitter).
    pub fn phase(&self, t: f64) -> f64 {
        self.omega_r * t + self.phase0
    }

    /// The spin axis's deflection (θx, θz) at time t, rad.
    pub fn deflection(&self, t: f64) -> (f64, f64) {
        let (s, c) = (self.wobble_omega * t + self.wobble_phase).sin_cos();
        (self.tilt_x + self.wobble * s, self.tilt_z + self.wobble * c)
    }

    /// The deflection term asin(sin θz·cos φ + sin θx·sin φ) (eq 1), taken
    /// literally, at time `t` and (actual) phase `phi`.
    pub fn deflection_term(&self, t: f64, phi: f64) -> f64 {
        let (tx, tz) = self.deflection(t);
        let (s, c) = phi.sin_cos();
        (tz.sin() * c + tx.sin() * s).asin()
    }

    /// The analytic time derivative of [`Self::deflection_term`], for a phase
    /// advancing at `phi_dot` rad/s.
    pub fn deflection_term_rate(&self, t: f64, phi: f64, phi_dot: f64) -> f64 {
        let (tx, tz) = self.deflection(t);
        let (ws, wc) = (self.wobble_omega * t + self.wobble_phase).sin_cos();
        let tx_dot = self.wobble * self.wobble_omega * wc;
        let tz_dot = -self.wobble * self.wobble_omega * ws;
        let (s, c) = phi.sin_cos();
        let u = tz.sin() * c + tx.sin() * s;
        let u_dot =
            tz.cos() * tz_dot * c + tx.cos() * tx_dot * s + (tx.sin() * c - tz.sin() * s) * phi_dot;
        u_dot / (1.0 - u * u).sqrt()
    }

    /// The body's angular velocity in the fixed frame: Earth rate plus the
    /// turntable's ωr·(1 + ε)·ŷ, with ε the relative speed error.
    pub fn body_rate(&self, speed_factor: f64) -> Vec3 {
        let e = self.earth;
        [e[0], e[1] + self.omega_r * speed_factor, e[2]]
    }

    /// The rate the gyro senses kinematically (Earth plus the turntable's own
    /// rotation through ψ) at phase `phi`: ω_body·p(φ).
    pub fn sensed_rate(&self, phi: f64, speed_factor: f64) -> f64 {
        dot(self.body_rate(speed_factor), sensing_axis(phi, self.psi))
    }

    /// The deterministic rate offset at t: constant plus fluctuation, rad/s.
    pub fn bias_rate(&self, t: f64) -> f64 {
        self.bias + self.fluct * (self.fluct_omega * t + self.fluct_phase).sin()
    }

    /// ∫0^t of [`Self::bias_rate`], in closed form.
    pub fn bias_angle(&self, t: f64) -> f64 {
        let fl = if self.fluct == 0.0 {
            0.0
        } else {
            self.fluct / self.fluct_omega
                * (self.fluct_phase.cos() - (self.fluct_omega * t + self.fluct_phase).cos())
        };
        self.bias * t + fl
    }

    /// ∫0^t ω_body·p(φ(τ)) dτ at the nominal rate, by 5-point Gauss–Legendre
    /// on sub-intervals of at most 0.05 rad of phase (error ≪ 1e-15 rad per
    /// sub-interval); the rotation-matrix route, independent of METHOD §3.
    pub fn kinematic_angle(&self, t: f64) -> f64 {
        let m = ((self.omega_r * t).abs() / 0.05).ceil().max(1.0) as usize;
        let h = t / m as f64;
        let mut acc = CompensatedSum::new(0.0);
        for k in 0..m {
            let a = k as f64 * h;
            let part = match &self.base {
                None => self.interval_by_nodes(h, |s| (self.phase(a + s), 1.0)),
                Some(base) => {
                    self.rigid_interval_by_nodes(base, a, h, |s| (self.phase(a + s), 1.0))
                }
            };
            acc.add(part);
        }
        acc.value()
    }

    /// The rate a rigid-body gyro senses at time `t` and phase `phi`:
    /// (Bᵀ·Ωe + ω_base + ωr·(1 + ε)·ŷ)·R_y(φ)·p0 in base-frame components
    /// (the spin axis is the base frame's ŷ), with `speed_factor` = 1 + ε.
    pub fn rigid_sensed_rate(&self, base: &BaseMotion, t: f64, phi: f64, speed_factor: f64) -> f64 {
        let w = base.frame_rate(t, self.earth);
        let w = [w[0], w[1] + self.omega_r * speed_factor, w[2]];
        dot(w, sensing_axis(phi, self.psi))
    }

    /// ∫ over [a, a + h] of the rigid-body sensed rate, 5-point
    /// Gauss–Legendre, with `at(s)` the phase and speed factor at offset s.
    pub fn rigid_interval_by_nodes(
        &self,
        base: &BaseMotion,
        a: f64,
        h: f64,
        at: impl Fn(f64) -> (f64, f64),
    ) -> f64 {
        let mut sum = 0.0;
        for (x, w) in GL5_NODES.iter().zip(GL5_WEIGHTS) {
            let s = 0.5 * h * (x + 1.0);
            let (phi, factor) = at(s);
            sum += w * self.rigid_sensed_rate(base, a + s, phi, factor);
        }
        0.5 * h * sum
    }

    /// ∫ over one interval of length h of ω_body·p(φ), where `at(s)` gives the
    /// phase and speed factor at offset s ∈ [0, h] into the interval.
    pub fn interval_by_nodes(&self, h: f64, at: impl Fn(f64) -> (f64, f64)) -> f64 {
        let mut sum = 0.0;
        for (x, w) in GL5_NODES.iter().zip(GL5_WEIGHTS) {
            let s = 0.5 * h * (x + 1.0);
            let (phi, factor) = at(s);
            sum += w * self.sensed_rate(phi, factor);
        }
        0.5 * h * sum
    }

    /// The exact noise-free angle θp(t): θ0 + deflection term + kinematic
    /// (Earth and misalignment) term + integrated deterministic rate offset;
    /// under rigid-body physics, θ0 + ∫ ω·p + integrated rate offset.
    pub fn angle(&self, t: f64) -> f64 {
        if self.base.is_some() {
            return self.theta0 + self.kinematic_angle(t) + self.bias_angle(t);
        }
        self.theta0
            + self.deflection_term(t, self.phase(t))
            + self.kinematic_angle(t)
            + self.bias_angle(t)
    }

    /// The exact noise-free rate dθp/dt at t.
    pub fn rate(&self, t: f64) -> f64 {
        let phi = self.phase(t);
        if let Some(base) = &self.base {
            return self.rigid_sensed_rate(base, t, phi, 1.0) + self.bias_rate(t);
        }
        self.deflection_term_rate(t, phi, self.omega_r)
            + self.sensed_rate(phi, 1.0)
            + self.bias_rate(t)
    }
}

/// Per-interval kinematic integrals at constant speed, with the quadrature
/// folded into one vector.
///
/// R_y(φk + δ) = R_y(φk)·R_y(δ), so ∫ ω·R_y(φk + δ(s))·p0 ds =
/// (R_y(φk)ᵀ·ω)·Q with Q = Σ_j (h/2)·w_j·R_y(δ_j)·p0, computed once. The
/// same 5-point rule as [`GyroModel::interval_by_nodes`], exact rearranged.
#[derive(Clone, Copy, Debug)]
pub struct IntervalQuadrature {
    q: Vec3,
}

impl IntervalQuadrature {
    /// For intervals of `h` seconds at phase rate `omega_r`, misalignment `psi`.
    pub fn new(omega_r: f64, h: f64, psi: f64) -> Self {
        let p0 = sensing_axis_at_zero(psi);
        let mut q = [0.0; 3];
        for (x, w) in GL5_NODES.iter().zip(GL5_WEIGHTS) {
            let delta = omega_r * 0.5 * h * (x + 1.0);
            let node = mat_vec(&rot_y(delta), p0);
            for (qi, ni) in q.iter_mut().zip(node) {
                *qi += 0.5 * h * w * ni;
            }
        }
        IntervalQuadrature { q }
    }

    /// ∫ ω·p over an interval that starts at phase `phi_start`, for a
    /// constant body rate `omega` (fixed frame).
    pub fn integral(&self, omega: Vec3, phi_start: f64) -> f64 {
        dot(mat_t_vec(&rot_y(phi_start), omega), self.q)
    }
}

/// `x` wrapped to [−π, π).
pub fn wrap_pi(x: f64) -> f64 {
    let mut w = x - TAU * ((x + PI) / TAU).floor();
    if w >= PI {
        w -= TAU;
    }
    if w < -PI {
        w += TAU;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_right_handed_and_signs_match_method() {
        // y at azimuth 90° points east; x = y × z must then point south.
        let m = enu_to_fixed(90f64.to_radians());
        for (a, b) in m[0].iter().zip([0.0, -1.0, 0.0]) {
            assert!((a - b).abs() < 1e-15, "x axis {:?}", m[0]);
        }
        // R_y(φ)·ẑ = (sin φ, 0, cos φ).
        let p = sensing_axis(0.3, 0.0);
        assert!(
            (p[0] - 0.3f64.sin()).abs() < 1e-16
                && p[1] == 0.0
                && (p[2] - 0.3f64.cos()).abs() < 1e-16
        );
        // ωz = ωe sin λ, ωx = −ωe cos λ sin α (METHOD §4, spinoff's convention).
        let (lat, az) = (36f64.to_radians(), 30f64.to_radians());
        let w = earth_rate_fixed(lat, az);
        assert!((w[2] - EARTH_RATE_RAD_S * lat.sin()).abs() < 1e-20);
        assert!((w[0] + EARTH_RATE_RAD_S * lat.cos() * az.sin()).abs() < 1e-20);
    }

    #[test]
    fn folded_quadrature_equals_nodewise() {
        // Same rule, rearranged: agreement to a few ulps of the integrand·h.
        let g = GyroModel {
            name: "g".into(),
            omega_r: -2.0 * TAU,
            phase0: 0.7,
            theta0: 0.0,
            tilt_x: 0.0,
            tilt_z: 0.0,
            wobble: 0.0,
            wobble_omega: 0.0,
            wobble_phase: 0.0,
            bias: 0.0,
            fluct: 0.0,
            fluct_omega: 1.0,
            fluct_phase: 0.0,
            psi: 0.02,
            earth: earth_rate_fixed(0.6, 0.5),
            base: None,
        };
        let h = 0.01;
        let quad = IntervalQuadrature::new(g.omega_r, h, g.psi);
        for k in 0..200 {
            let a = k as f64 * h;
            let folded = quad.integral(g.body_rate(1.0), g.phase(a));
            let nodes = g.interval_by_nodes(h, |s| (g.phase(a + s), 1.0));
            // |integral| ≈ |ωr sin ψ|·h ≈ 2.5e-3; allow 16 ulps of that.
            assert!(
                (folded - nodes).abs() < 16.0 * f64::EPSILON * 2.5e-3,
                "{k}: {folded} vs {nodes}"
            );
        }
    }

    #[test]
    fn gauss_legendre_constants_match_their_closed_forms() {
        // Nodes ±(1/3)√(5 ∓ 2√(10/7)), 0; weights (322 ± 13√70)/900, 128/225.
        let r = (10.0f64 / 7.0).sqrt();
        let nodes = [
            -(5.0 + 2.0 * r).sqrt() / 3.0,
            -(5.0 - 2.0 * r).sqrt() / 3.0,
            0.0,
        ];
        let s70 = 70f64.sqrt();
        let weights = [
            (322.0 - 13.0 * s70) / 900.0,
            (322.0 + 13.0 * s70) / 900.0,
            128.0 / 225.0,
        ];
        for i in 0..3 {
            assert!(
                (GL5_NODES[i] - nodes[i]).abs() <= 2.0 * f64::EPSILON,
                "node {i}"
            );
            assert!(
                (GL5_NODES[4 - i] + nodes[i]).abs() <= 2.0 * f64::EPSILON,
                "node {}",
                4 - i
            );
            assert!(
                (GL5_WEIGHTS[i] - weights[i]).abs() <= 2.0 * f64::EPSILON,
                "weight {i}"
            );
            assert_eq!(GL5_WEIGHTS[i], GL5_WEIGHTS[4 - i]);
        }
        // Exact for polynomials up to degree 9: ∫_{-1}^{1} x^k = 2/(k+1) for even k.
        for k in (0..10).step_by(2) {
            let q: f64 = GL5_NODES
                .iter()
                .zip(GL5_WEIGHTS)
                .map(|(x, w)| w * x.powi(k))
                .sum();
            assert!(
                (q - 2.0 / (k as f64 + 1.0)).abs() < 8.0 * f64::EPSILON,
                "x^{k}: {q}"
            );
        }
    }

    #[test]
    fn wrap_pi_range() {
        for x in [-10.0, -PI, -PI + 1e-12, 0.0, PI - 1e-15, PI, 3.0 * PI, 1e6] {
            let w = wrap_pi(x);
            assert!((-PI..PI).contains(&w), "{x} → {w}");
            assert!(((x - w) / TAU - ((x - w) / TAU).round()).abs() < 1e-9);
        }
    }
}
