//! The base's motion under `physics = "rigid-body"` (METHOD §9): the
//! attitude B(t) of the turntable's frame and its angular velocity.
//!
//! The base turns by two small angles, `a(t)` about x and `c(t)` about z,
//! composed exactly as B(t) = R_x(a)·R_z(c) (base-frame components → fixed
//! frame). Each angle is the sum of the configured parts:
//!
//! ```text
//! a(t) = tilt_x + rate_x·t + rock_x·sin(2π f_x t + β_x) + trajectory_x(t)
//! c(t) = tilt_z + rate_z·t + rock_z·sin(2π f_z t + β_z) + trajectory_z(t)
//! ```
//!
//! From Ḃ·Bᵀ = ȧ·[x̂]× + ċ·[R_x(a)·ẑ]×, the base's angular velocity in its own
//! (base-frame) components is ω_base = (ȧ·cos c, −ȧ·sin c, ċ): analytic for
//! every part but the trajectory, whose rate is the derivative of its
//! piecewise-cubic Hermite interpolant. The frame then turns at
//! Bᵀ·Ωe + ω_base (base-frame components): the base attitude also changes
//! which components of the Earth rate the frame sees.
//!
//! What the estimator makes of it (derived and tested in
//! `tests/closed_forms.rs`): a static tilt Θ gives only Bᵀ·Ωe − Ωe ≈ Ωe × Θ;
//! a constant rate v gives v; rocking a = A·sin(ωw t + β) about x, i.e. a
//! base rate Re[X·e^{iωw t}] with X = A·ωw·e^{iβ}, gives for the revolution
//! whose window starts fill [t0, t0 + T) at start phase φs (r = |ωr|, w = ωw)
//!
//! ```text
//! frame_rate_x = Re[X·e^{iw(t0+T)}·K·(r²/(r²−w²) + a·e^{2iφs} − b·e^{−2iφs})]
//! frame_rate_z = Re[i·sign(ωr)·X·e^{iw(t0+T)}·K·(r·w/(r²−w²) + a·e^{2iφs} + b·e^{−2iφs})]
//! K = cos²(w·T/4)·sinc(w·T/2),  a = r·w/(2(r+w)(2r+w)),  b = r·w/(2(r−w)(2r−w))
//! ```
//!
//! (the eq-1 wobble's cos²(ωw h/2)·sinc(ωw T/2) is K; the rate adds
//! r²/(r²−w²) and the start-phase terms, and the estimator answers the
//! rate's derivative across axes, ≈ Ω̇x/ωr in z, opposite for the two senses).

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

use super::config::BaseConfig;
use super::generate::DEG_H;
use super::physics::{Mat3, Vec3, mat_t_vec};

/// A trajectory read from a CSV file: knots of (time, angle x, angle z),
/// interpolated by piecewise-cubic Hermite polynomials whose knot slopes are
/// the three-point (non-uniform) finite differences, one-sided at the ends:
/// the angles are C¹, their rates continuous and piecewise quadratic. Before
/// the first knot and after the last the angles hold their end values.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Knot times, s, strictly increasing.
    pub time_s: Vec<f64>,
    /// Angles about x at the knots, rad.
    pub x_rad: Vec<f64>,
    /// Angles about z at the knots, rad.
    pub z_rad: Vec<f64>,
    slope_x: Vec<f64>,
    slope_z: Vec<f64>,
}

/// Knot slopes: three-point finite differences (exact for a parabola),
/// secants at the two ends.
fn knot_slopes(t: &[f64], v: &[f64]) -> Vec<f64> {
    let n = t.len();
    let secant = |i: usize| (v[i + 1] - v[i]) / (t[i + 1] - t[i]);
    (0..n)
        .map(|i| {
            if i == 0 {
                secant(0)
            } else if i == n - 1 {
                secant(n - 2)
            } else {
                let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                (secant(i - 1) * h1 + secant(i) * h0) / (h0 + h1)
            }
        })
        .collect()
}

impl Trajectory {
    /// From knots (time s, angle x rad, angle z rad); at least two, times
    /// strictly increasing (checked by [`Trajectory::load`]).
    pub fn new(time_s: Vec<f64>, x_rad: Vec<f64>, z_rad: Vec<f64>) -> Self {
        let slope_x = knot_slopes(&time_s, &x_rad);
        let slope_z = knot_slopes(&time_s, &z_rad);
        Trajectory {
            time_s,
            x_rad,
            z_rad,
            slope_x,
            slope_z,
        }
    }

    /// Reads `path`: CSV with columns `time_s, angle_x_urad, angle_z_urad`;
    /// an optional header line naming exactly those columns; blank lines and
    /// lines starting with `#` are skipped. Errors name the file and line.
    pub fn load(path: &Path) -> Result<Trajectory> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Trajectory::parse(path, &text)
    }

    /// Parses trajectory text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Trajectory> {
        let bad = |line: usize, reason: String| Error::Simulation {
            path: path.to_path_buf(),
            reason: format!("line {line}: {reason}"),
        };
        let (mut t, mut x, mut z) = (Vec::new(), Vec::new(), Vec::new());
        let mut seen_data = false;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let s = raw.trim();
            if s.is_empty() || s.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = s.split(',').map(str::trim).collect();
            if !seen_data && fields.first().is_some_and(|f| f.parse::<f64>().is_err()) {
                if fields != ["time_s", "angle_x_urad", "angle_z_urad"] {
                    return Err(bad(
                        line,
                        format!(
                            "expected the header `time_s,angle_x_urad,angle_z_urad` or numbers, got `{s}`"
                        ),
                    ));
                }
                seen_data = true;
                continue;
            }
            seen_data = true;
            if fields.len() != 3 {
                return Err(bad(
                    line,
                    format!(
                        "expected 3 comma-separated numbers (time_s, angle_x_urad, angle_z_urad), got {} fields",
                        fields.len()
                    ),
                ));
            }
            let mut v = [0.0; 3];
            for (k, (f, name)) in fields
                .iter()
                .zip(["time_s", "angle_x_urad", "angle_z_urad"])
                .enumerate()
            {
                v[k] = f
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| bad(line, format!("`{name}` is not a finite number: `{f}`")))?;
            }
            if let Some(&last) = t.last().filter(|&&last| v[0] <= last) {
                return Err(bad(
                    line,
                    format!(
                        "time_s = {} does not increase (previous {last}); times must be strictly increasing",
                        v[0]
                    ),
                ));
            }
            if v[1].abs() > 1e5 || v[2].abs() > 1e5 {
                return Err(bad(
                    line,
                    "angles above 100000 µrad (0.1 rad): base motions are small angles".into(),
                ));
            }
            t.push(v[0]);
            x.push(v[1] * 1e-6);
            z.push(v[2] * 1e-6);
        }
        if t.len() < 2 {
            return Err(Error::Simulation {
                path: path.to_path_buf(),
                reason: format!(
                    "a trajectory needs at least two rows of time_s, angle_x_urad, angle_z_urad (found {})",
                    t.len()
                ),
            });
        }
        Ok(Trajectory::new(t, x, z))
    }

    /// The angles (x, z), rad, and their rates, rad/s, at `t`.
    pub fn at(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let ts = &self.time_s;
        let last = ts.len() - 1;
        if t <= ts[0] {
            return ([self.x_rad[0], self.z_rad[0]], [0.0; 2]);
        }
        if t >= ts[last] {
            return ([self.x_rad[last], self.z_rad[last]], [0.0; 2]);
        }
        // ts[i] ≤ t < ts[i + 1].
        let i = ts.partition_point(|&k| k <= t) - 1;
        let h = ts[i + 1] - ts[i];
        let u = (t - ts[i]) / h;
        let (u2, u3) = (u * u, u * u * u);
        let (h00, h10, h01, h11) = (
            2.0 * u3 - 3.0 * u2 + 1.0,
            u3 - 2.0 * u2 + u,
            -2.0 * u3 + 3.0 * u2,
            u3 - u2,
        );
        let (d00, d10, d01, d11) = (
            (6.0 * u2 - 6.0 * u) / h,
            3.0 * u2 - 4.0 * u + 1.0,
            (-6.0 * u2 + 6.0 * u) / h,
            3.0 * u2 - 2.0 * u,
        );
        let interp = |v: &[f64], m: &[f64]| {
            (
                h00 * v[i] + h10 * h * m[i] + h01 * v[i + 1] + h11 * h * m[i + 1],
                d00 * v[i] + d10 * m[i] + d01 * v[i + 1] + d11 * m[i + 1],
            )
        };
        let (ax, rx) = interp(&self.x_rad, &self.slope_x);
        let (az, rz) = interp(&self.z_rad, &self.slope_z);
        ([ax, az], [rx, rz])
    }
}

/// The base's motion in SI units (rad, rad/s): what [`BaseConfig`] describes,
/// with the trajectory file read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BaseMotion {
    /// Static angles (x, z), rad.
    pub tilt_rad: [f64; 2],
    /// Constant angular rates (x, z), rad/s.
    pub rate_rad_s: [f64; 2],
    /// Rocking amplitudes (x, z), rad.
    pub rock_rad: [f64; 2],
    /// Rocking angular frequencies (x, z), rad/s.
    pub rock_omega_rad_s: [f64; 2],
    /// Rocking phases (x, z), rad.
    pub rock_phase_rad: [f64; 2],
    /// The scripted trajectory, added to the rest.
    pub trajectory: Option<Trajectory>,
}

impl BaseMotion {
    /// From the configuration; `config_path` is the configuration file the
    /// trajectory path is relative to (`None`: relative to the working
    /// directory).
    pub fn from_config(base: &BaseConfig, config_path: Option<&Path>) -> Result<BaseMotion> {
        let trajectory = match &base.trajectory {
            None => None,
            Some(p) => Some(Trajectory::load(&trajectory_path(p, config_path))?),
        };
        Ok(BaseMotion {
            tilt_rad: [base.tilt_x_urad * 1e-6, base.tilt_z_urad * 1e-6],
            rate_rad_s: [base.rate_x_deg_h * DEG_H, base.rate_z_deg_h * DEG_H],
            rock_rad: [base.rock_x_urad * 1e-6, base.rock_z_urad * 1e-6],
            rock_omega_rad_s: [TAU * base.rock_x_hz, TAU * base.rock_z_hz],
            rock_phase_rad: [
                base.rock_x_phase_deg.to_radians(),
                base.rock_z_phase_deg.to_radians(),
            ],
            trajectory,
        })
    }

    /// Whether the attitude is constant in time (static tilt at most).
    pub fn is_static(&self) -> bool {
        self.rate_rad_s == [0.0; 2]
            && (0..2).all(|k| self.rock_rad[k] == 0.0 || self.rock_omega_rad_s[k] == 0.0)
            && self.trajectory.is_none()
    }

    /// The angles (a, c) about x and z, rad, and their time derivatives, rad/s.
    pub fn angles(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let mut angle = [0.0; 2];
        let mut rate = [0.0; 2];
        for k in 0..2 {
            let (s, c) = (self.rock_omega_rad_s[k] * t + self.rock_phase_rad[k]).sin_cos();
            angle[k] = self.tilt_rad[k] + self.rate_rad_s[k] * t + self.rock_rad[k] * s;
            rate[k] = self.rate_rad_s[k] + self.rock_rad[k] * self.rock_omega_rad_s[k] * c;
        }
        if let Some(tr) = &self.trajectory {
            let (a, r) = tr.at(t);
            for k in 0..2 {
                angle[k] += a[k];
                rate[k] += r[k];
            }
        }
        (angle, rate)
    }

    /// The attitude B(t) = R_x(a)·R_z(c): base-frame components → fixed frame.
    pub fn attitude(&self, t: f64) -> Mat3 {
        let ([a, c], _) = self.angles(t);
        attitude(a, c)
    }

    /// The base's own angular velocity at `t`, base-frame components, rad/s:
    /// (ȧ·cos c, −ȧ·sin c, ċ).
    pub fn base_rate(&self, t: f64) -> Vec3 {
        let ([_, c], [da, dc]) = self.angles(t);
        let (s, co) = c.sin_cos();
        [da * co, -da * s, dc]
    }

    /// The frame's inertial angular velocity at `t`, base-frame components:
    /// Bᵀ·Ωe + ω_base, for the Earth rate `earth` in fixed-frame components.
    pub fn frame_rate(&self, t: f64, earth: Vec3) -> Vec3 {
        let ([a, c], [da, dc]) = self.angles(t);
        let seen = mat_t_vec(&attitude(a, c), earth);
        let (s, co) = c.sin_cos();
        [seen[0] + da * co, seen[1] - da * s, seen[2] + dc]
    }
}

/// R_x(a)·R_z(c), row-major.
pub fn attitude(a: f64, c: f64) -> Mat3 {
    let (sa, ca) = a.sin_cos();
    let (sc, cc) = c.sin_cos();
    // R_x(a) = [[1,0,0],[0,ca,−sa],[0,sa,ca]], R_z(c) = [[cc,−sc,0],[sc,cc,0],[0,0,1]].
    [
        [cc, -sc, 0.0],
        [ca * sc, ca * cc, -sa],
        [sa * sc, sa * cc, ca],
    ]
}

/// The trajectory file's path: relative paths are taken relative to the
/// directory of the configuration file.
pub fn trajectory_path(p: &Path, config_path: Option<&Path>) -> PathBuf {
    if p.is_absolute() {
        return p.to_path_buf();
    }
    match config_path.and_then(Path::parent) {
        Some(dir) => dir.join(p),
        None => p.to_path_buf(),
    }
}
