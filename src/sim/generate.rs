//! One gyro channel: the deterministic model plus drift, random walk and
//! speed jitter, on the sample grid.
//!
//! Randomness: every gyro draws from its own ChaCha20 streams, seeded by the
//! configuration's `seed` and selected by the gyro's index and the process
//! (constants, drift, ARW, speed jitter), so a gyro's noise depends neither on
//! how many gyros there are, nor on the thread count, nor on which other
//! processes are switched on.

use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use super::physics::{CompensatedSum, GyroModel, IntervalQuadrature};
use super::sensor::SensorParams;
use super::sensor_errors::{self, RateOutput, SensorErrors};
use super::turntable::Turntable;

/// °/h → rad/s.
pub const DEG_H: f64 = PI / 180.0 / 3600.0;
/// °/√h → rad/√s.
pub const DEG_RTH: f64 = PI / 180.0 / 60.0;

/// The random processes of one gyro, in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseParams {
    /// Gauss–Markov drift rms, rad/s.
    pub drift: f64,
    /// Drift correlation time, s.
    pub drift_tau: f64,
    /// Angle random walk N, rad/√s.
    pub arw: f64,
    /// Angle quantum, rad (0: off).
    pub quant: f64,
    /// Relative turntable rate error rms (dimensionless).
    pub jitter: f64,
    /// Its correlation time, s.
    pub jitter_tau: f64,
    /// Scale factor, g-sensitivity, RRW, flicker, latency, rate output.
    pub errors: SensorErrors,
    /// The turntable's own rate error, drift and phase jitter (`[turntable]`).
    pub turntable: Turntable,
}

impl NoiseParams {
    /// Only a Gauss–Markov drift of rms `drift` (rad/s) and correlation
    /// time `drift_tau` (s): what the compare methods' closed forms are
    /// tested against.
    #[cfg(test)]
    pub(crate) fn drift_only(drift: f64, drift_tau: f64) -> Self {
        NoiseParams {
            drift,
            drift_tau,
            arw: 0.0,
            quant: 0.0,
            jitter: 0.0,
            jitter_tau: 1.0,
            errors: Default::default(),
            turntable: Default::default(),
        }
    }

    /// From a resolved sensor error model.
    pub fn from_params(p: &SensorParams) -> Self {
        NoiseParams {
            drift: p.drift_deg_h * DEG_H,
            drift_tau: p.drift_tau_s,
            arw: p.arw_deg_rth * DEG_RTH,
            quant: p.quant_urad * 1e-6,
            jitter: p.speed_jitter_ppm * 1e-6,
            jitter_tau: p.speed_jitter_tau_s,
            errors: SensorErrors::from_params(p),
            turntable: Turntable::default(),
        }
    }
}

/// Which stream of a gyro a process draws from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Stream {
    Constants = 0,
    Drift = 1,
    Arw = 2,
    Jitter = 3,
}

/// The generator for `process` of gyro `gyro`.
pub(crate) fn rng(seed: u64, gyro: usize, process: Stream) -> ChaCha20Rng {
    let mut r = ChaCha20Rng::seed_from_u64(seed);
    r.set_stream((gyro as u64) * 4 + process as u64);
    r
}

/// The random constants of a gyro: θ0 (if not given) and the fluctuation phase.
pub(crate) fn random_constants(seed: u64, gyro: usize) -> (f64, f64) {
    let mut r = rng(seed, gyro, Stream::Constants);
    let theta0 = r.gen_range(-PI..PI);
    let fluct_phase = r.gen_range(0.0..TAU);
    (theta0, fluct_phase)
}

/// `len` samples of a stationary Gauss–Markov process with rms `sigma` and
/// correlation time `tau`, spaced `dt`: the exact AR(1) discretisation
/// x_{k+1} = a·x_k + σ·√(1 − a²)·w_k, a = exp(−dt/τ), x_0 ~ N(0, σ²).
pub fn gauss_markov(rng: &mut impl Rng, len: usize, sigma: f64, tau: f64, dt: f64) -> Vec<f64> {
    let a = (-dt / tau).exp();
    let b = sigma * (1.0 - a * a).sqrt();
    let mut out = Vec::with_capacity(len);
    let mut x = sigma * rng.sample::<f64, _>(StandardNormal);
    for _ in 0..len {
        out.push(x);
        x = a * x + b * rng.sample::<f64, _>(StandardNormal);
    }
    out
}

/// A simulated channel on the grid t_k = (k − 1)/fs, k = 0..=n: one point
/// before t = 0 (so sample 0 has a delta-angle increment), then the n samples.
#[derive(Clone, Debug)]
pub struct Channel {
    /// θp(t_k), rad, before quantisation and wrap; n + 1 values.
    pub theta: Vec<f64>,
    /// The actual turntable phase φ(t_k), rad; n + 1 values.
    pub phase: Vec<f64>,
    /// The rate at the samples t_1..t_n (grid points 1..=n), rad/s, when asked for.
    pub rate: Option<Vec<f64>>,
}

/// Simulates gyro `index` for `n` samples at `fs`.
///
/// θp(t) = θ0 + deflection term + ∫0^t ω_body·p dτ (Earth, misalignment,
/// speed jitter; Gauss–Legendre per interval) + ∫0^t bias dτ + ARW walk.
/// Under rigid-body physics (`model.base` is `Some`) there is no deflection
/// term and ω_body = Bᵀ·Ωe + ω_base + ωr·(1 + ε)·ŷ in base-frame components,
/// evaluated at every Gauss–Legendre node (the folded rule when the base is
/// static and the speed exact).
/// The drift and the speed error are taken piecewise linear between grid
/// points, so the trapezoid rule integrates the drift exactly and the phase
/// (φ' = ωr·(1 + ε)) is a quadratic within an interval. The rate output adds
/// the ARW as white rate noise: the walk's increment over the interval ending
/// at the sample divided by dt (σ = N/√dt), so rate, angle and delta-angle
/// outputs describe one realisation. The deflection's wobble runs on the
/// nominal clock (θx, θz are functions of t), so [`super::Truth::deflection_urad`]
/// stays exact with speed jitter; the jittered phase drives everything else.
pub fn generate(
    model: &GyroModel,
    noise: &NoiseParams,
    fs: f64,
    n: usize,
    seed: u64,
    index: usize,
    want_rate: bool,
) -> Channel {
    let dt = 1.0 / fs;
    let len = n + 1;
    let err = &noise.errors;
    // Latency: the output at t_k is the sensor at t_k − τ (`sensor_errors`).
    let lat = err.latency_s;
    let time = |k: usize| (k as f64 - 1.0) / fs - lat;

    let mut eps = (noise.jitter > 0.0).then(|| {
        gauss_markov(
            &mut rng(seed, index, Stream::Jitter),
            len,
            noise.jitter,
            noise.jitter_tau,
            dt,
        )
    });
    // The turntable's own rate error adds to the speed jitter ([`super::turntable`]).
    if !noise.turntable.is_exact() {
        let e = eps.get_or_insert_with(|| vec![0.0; len]);
        for (k, x) in e.iter_mut().enumerate() {
            *x += noise.turntable.relative_rate_error(time(k), model.omega_r);
        }
    }
    let drift = (noise.drift > 0.0).then(|| {
        gauss_markov(
            &mut rng(seed, index, Stream::Drift),
            len,
            noise.drift,
            noise.drift_tau,
            dt,
        )
    });
    // Flicker and rate random walk join the drift: piecewise linear, trapezoid.
    let drift = match (drift, sensor_errors::rate_noise(err, seed, index, len, dt)) {
        (d, None) => d,
        (None, Some(x)) => Some(x),
        (Some(mut d), Some(x)) => {
            for (a, b) in d.iter_mut().zip(x) {
                *a += b;
            }
            Some(d)
        }
    };
    // inc[k]: the walk's increment over [t_{k−1}, t_k], k = 1..=n (inc[0] unused).
    let inc = (noise.arw > 0.0).then(|| {
        let mut r = rng(seed, index, Stream::Arw);
        let sd = noise.arw * dt.sqrt();
        let mut v = vec![0.0; len];
        for x in &mut v[1..] {
            *x = sd * r.sample::<f64, _>(StandardNormal);
        }
        v
    });
    let eps_at = |k: usize| eps.as_ref().map_or(0.0, |e| e[k]);
    let drift_at = |k: usize| drift.as_ref().map_or(0.0, |g| g[k]);
    let inc_at = |k: usize| inc.as_ref().map_or(0.0, |w| w[k]);

    // The phase on the grid: nominal, or the integral of the jittered rate.
    let phase: Vec<f64> = match &eps {
        None => (0..len).map(|k| model.phase(time(k))).collect(),
        Some(e) => {
            let step = |k: usize| model.omega_r * dt * (1.0 + 0.5 * (e[k] + e[k + 1]));
            let mut v = vec![0.0; len];
            let phase_t0 = model.phase(time(1));
            v[0] = phase_t0 - step(0);
            v[1] = phase_t0;
            let mut acc = CompensatedSum::new(phase_t0);
            for k in 1..n {
                acc.add(step(k));
                v[k + 1] = acc.value();
            }
            v
        }
    };

    // ∫ ω_body·p over [t_k, t_{k+1}].
    let quad = IntervalQuadrature::new(model.omega_r, dt, model.psi);
    // Rigid-body physics on a static base: the frame's rate is constant, so
    // the folded rule applies (B = I gives exactly the patent-eq1 Earth term).
    let static_frame_rate = model.base.as_deref().filter(|b| b.is_static()).map(|b| {
        let w = b.frame_rate(0.0, model.earth);
        [w[0], w[1] + model.omega_r, w[2]]
    });
    let interval = |k: usize| match (&model.base, &eps) {
        (None, None) => quad.integral(model.body_rate(1.0), phase[k]),
        (None, Some(e)) => {
            let (e0, de) = (e[k], e[k + 1] - e[k]);
            model.interval_by_nodes(dt, |s| {
                let phi = phase[k] + model.omega_r * (s + e0 * s + de * s * s / (2.0 * dt));
                (phi, 1.0 + e0 + de * s / dt)
            })
        }
        (Some(base), _) => match (static_frame_rate, &eps) {
            (Some(w), None) => quad.integral(w, phase[k]),
            (_, None) => model.rigid_interval_by_nodes(base, time(k), dt, |s| {
                (phase[k] + model.omega_r * s, 1.0)
            }),
            (_, Some(e)) => {
                let (e0, de) = (e[k], e[k + 1] - e[k]);
                model.rigid_interval_by_nodes(base, time(k), dt, |s| {
                    let phi = phase[k] + model.omega_r * (s + e0 * s + de * s * s / (2.0 * dt));
                    (phi, 1.0 + e0 + de * s / dt)
                })
            }
        },
    };

    // The phase at offset s into interval k (the one the kinematic term uses).
    let phase_in = |k: usize, s: f64| match &eps {
        None => phase[k] + model.omega_r * s,
        Some(e) => {
            let (e0, de) = (e[k], e[k + 1] - e[k]);
            phase[k] + model.omega_r * (s + e0 * s + de * s * s / (2.0 * dt))
        }
    };
    // The sensed angle over [t_k, t_{k+1}]: (1 + scale factor)·kinematic
    // plus the g-sensitivity's ∫ G·(û·p).
    let steps: Vec<f64> = (0..n)
        .map(|k| {
            let mut x = interval(k);
            if err.scale_factor != 0.0 {
                x *= 1.0 + err.scale_factor;
            }
            if err.g_sensitivity != 0.0 {
                x += sensor_errors::g_interval(model, err.g_sensitivity, time(k), dt, |s| {
                    phase_in(k, s)
                });
            }
            x
        })
        .collect();

    // Running integrals from t = 0 (grid point 1); point 0 is one step back.
    let mut theta = vec![0.0; len];
    let mut kin = CompensatedSum::new(0.0);
    let mut drift_int = CompensatedSum::new(0.0);
    let mut walk = CompensatedSum::new(0.0);
    let value = |k: usize, kin: f64, drift_int: f64, walk: f64| {
        let t = time(k);
        // Rigid-body physics: no deflection term (METHOD §9).
        let deflection = if model.base.is_some() {
            0.0
        } else {
            model.deflection_term(t, phase[k])
        };
        model.theta0 + deflection + kin + model.bias_angle(t) + drift_int + walk
    };
    theta[0] = value(
        0,
        -steps[0],
        -0.5 * dt * (drift_at(0) + drift_at(1)),
        -inc_at(1),
    );
    theta[1] = value(1, 0.0, 0.0, 0.0);
    for k in 1..n {
        kin.add(steps[k]);
        drift_int.add(0.5 * dt * (drift_at(k) + drift_at(k + 1)));
        walk.add(inc_at(k + 1));
        theta[k + 1] = value(k + 1, kin.value(), drift_int.value(), walk.value());
    }

    let rate = want_rate.then(|| match err.rate_output {
        RateOutput::Instantaneous => (1..len)
            .map(|k| {
                let t = time(k);
                let factor = 1.0 + eps_at(k);
                let mut kinematic = match &model.base {
                    None => {
                        model.deflection_term_rate(t, phase[k], model.omega_r * factor)
                            + model.sensed_rate(phase[k], factor)
                    }
                    Some(base) => model.rigid_sensed_rate(base, t, phase[k], factor),
                };
                if err.scale_factor != 0.0 {
                    kinematic *= 1.0 + err.scale_factor;
                }
                if err.g_sensitivity != 0.0 {
                    kinematic += sensor_errors::g_rate(model, err.g_sensitivity, t, phase[k]);
                }
                kinematic + model.bias_rate(t) + drift_at(k) + inc_at(k) / dt
            })
            .collect(),
        // The mean over (t_{k−1}, t_k]: the angle's increment over dt, from
        // the increments themselves (not a difference of large angles). The
        // scale factor and the g term are in `steps`; eq 1's deflection
        // term changes by its difference.
        RateOutput::IntervalAverage => (1..len)
            .map(|k| {
                let (t0, t1) = (time(k - 1), time(k));
                let deflection = if model.base.is_some() {
                    0.0
                } else {
                    model.deflection_term(t1, phase[k]) - model.deflection_term(t0, phase[k - 1])
                };
                let increment = steps[k - 1]
                    + deflection
                    + (model.bias_angle(t1) - model.bias_angle(t0))
                    + 0.5 * dt * (drift_at(k - 1) + drift_at(k))
                    + inc_at(k);
                increment / dt
            })
            .collect(),
    });

    Channel { theta, phase, rate }
}
