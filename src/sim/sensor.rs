//! Sensor presets: the gyro error model's default numbers.
//!
//! Where a datasheet gives a number it is used; everything else is an
//! **assumption**, marked as such below, chosen to be typical of the class.

use serde::{Deserialize, Serialize};

use super::config::ErrorModel;

/// The error model of one gyro, in the units of the configuration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// The preset's name.
    pub name: String,
    /// The sensor's output rate, samples per second (the default `sample_rate_hz`).
    pub sample_rate_hz: f64,
    /// Whether the angle output wraps at ±180° (the default `wrap`).
    pub wrap: bool,
    /// Constant rate offset (bias), °/h.
    pub rate_offset_deg_h: f64,
    /// Sensing-axis misalignment ψ out of the plane ⊥ the spin axis, degrees.
    pub misalignment_deg: f64,
    /// Angle offset θ0, degrees; `None` draws it uniformly from [−180°, 180°).
    pub angle_offset_deg: Option<f64>,
    /// RMS of the Gauss–Markov rate-offset drift, °/h.
    pub drift_deg_h: f64,
    /// Correlation time of the drift, s.
    pub drift_tau_s: f64,
    /// Amplitude of the fast sinusoidal rate-offset fluctuation, °/h.
    pub fluct_deg_h: f64,
    /// Period of that fluctuation, s.
    pub fluct_period_s: f64,
    /// Angle random walk N, °/√h.
    pub arw_deg_rth: f64,
    /// Angle quantum of the output, µrad (0: no quantisation).
    pub quant_urad: f64,
    /// RMS relative turntable rate error (Gauss–Markov), parts per million.
    pub speed_jitter_ppm: f64,
    /// Correlation time of the turntable rate error, s.
    pub speed_jitter_tau_s: f64,
}

/// The preset names [`SensorParams::preset`] knows.
pub const SENSOR_NAMES: [&str; 4] = ["ta4265", "nav-fog", "mems", "ideal"];

impl SensorParams {
    /// The preset called `name`, or `None`.
    ///
    /// - `ta4265`: Tamagawa TA4265N1510, the patent's FOG. Datasheet/patent:
    ///   100 Hz output, ±180° range (wrapped output), drift 3°/h rms.
    ///   Assumed: drift correlation time 100 s, ARW 0.02°/√h, angle quantum
    ///   1 µrad, a 0.3°/h fluctuation with a 3.7 s period.
    /// - `nav-fog`: a navigation-grade FOG: drift 0.05°/h, ARW 0.012°/√h.
    ///   Assumed: 100 Hz, drift correlation time 300 s, quantum 0.1 µrad,
    ///   no fluctuation, no wrap.
    /// - `mems`: a MEMS gyro: drift 2°/h, ARW 0.15°/√h. Assumed: 100 Hz,
    ///   correlation time 100 s, quantum 1 µrad, a 0.5°/h fluctuation with a
    ///   1.1 s period, no wrap.
    /// - `ideal`: no noise, drift, quantisation, wrap or angle offset, for
    ///   noise-free recovery tests.
    ///
    /// All presets: constant rate offset 0, misalignment 0, no speed jitter
    /// (its correlation time, when enabled, defaults to 10 s, an assumption).
    pub fn preset(name: &str) -> Option<SensorParams> {
        let base = SensorParams {
            name: name.to_string(),
            sample_rate_hz: 100.0,
            wrap: false,
            rate_offset_deg_h: 0.0,
            misalignment_deg: 0.0,
            angle_offset_deg: None,
            drift_deg_h: 0.0,
            drift_tau_s: 100.0,
            fluct_deg_h: 0.0,
            fluct_period_s: 1.0,
            arw_deg_rth: 0.0,
            quant_urad: 0.0,
            speed_jitter_ppm: 0.0,
            speed_jitter_tau_s: 10.0,
        };
        let p = match name {
            "ta4265" => SensorParams {
                wrap: true,
                drift_deg_h: 3.0,
                drift_tau_s: 100.0,
                fluct_deg_h: 0.3,
                fluct_period_s: 3.7,
                arw_deg_rth: 0.02,
                quant_urad: 1.0,
                ..base
            },
            "nav-fog" => SensorParams {
                drift_deg_h: 0.05,
                drift_tau_s: 300.0,
                arw_deg_rth: 0.012,
                quant_urad: 0.1,
                ..base
            },
            "mems" => SensorParams {
                drift_deg_h: 2.0,
                drift_tau_s: 100.0,
                fluct_deg_h: 0.5,
                fluct_period_s: 1.1,
                arw_deg_rth: 0.15,
                quant_urad: 1.0,
                ..base
            },
            "ideal" => SensorParams {
                angle_offset_deg: Some(0.0),
                ..base
            },
            _ => return None,
        };
        Some(p)
    }

    /// Replaces every parameter that `o` sets.
    pub fn apply(&mut self, o: &ErrorModel) {
        let set = |dst: &mut f64, src: Option<f64>| {
            if let Some(v) = src {
                *dst = v;
            }
        };
        set(&mut self.rate_offset_deg_h, o.rate_offset_deg_h);
        set(&mut self.misalignment_deg, o.misalignment_deg);
        if o.angle_offset_deg.is_some() {
            self.angle_offset_deg = o.angle_offset_deg;
        }
        set(&mut self.drift_deg_h, o.drift_deg_h);
        set(&mut self.drift_tau_s, o.drift_tau_s);
        set(&mut self.fluct_deg_h, o.fluct_deg_h);
        set(&mut self.fluct_period_s, o.fluct_period_s);
        set(&mut self.arw_deg_rth, o.arw_deg_rth);
        set(&mut self.quant_urad, o.quant_urad);
        set(&mut self.speed_jitter_ppm, o.speed_jitter_ppm);
        set(&mut self.speed_jitter_tau_s, o.speed_jitter_tau_s);
    }

    /// Checks the numbers; the reason names the offending key.
    pub fn check(&self) -> std::result::Result<(), String> {
        let finite = [
            ("rate_offset_deg_h", self.rate_offset_deg_h),
            ("misalignment_deg", self.misalignment_deg),
            ("angle_offset_deg", self.angle_offset_deg.unwrap_or(0.0)),
        ];
        for (key, v) in finite {
            if !v.is_finite() {
                return Err(format!("`{key}` must be a finite number, got {v}"));
            }
        }
        if self.misalignment_deg.abs() >= 90.0 {
            return Err(format!(
                "`misalignment_deg` must lie in (−90, 90), got {}",
                self.misalignment_deg
            ));
        }
        let non_negative = [
            ("drift_deg_h", self.drift_deg_h),
            ("fluct_deg_h", self.fluct_deg_h),
            ("arw_deg_rth", self.arw_deg_rth),
            ("quant_urad", self.quant_urad),
            ("speed_jitter_ppm", self.speed_jitter_ppm),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("`{key}` must be a finite number ≥ 0, got {v}"));
            }
        }
        let times = [
            ("drift_tau_s", self.drift_tau_s, self.drift_deg_h),
            ("fluct_period_s", self.fluct_period_s, self.fluct_deg_h),
            (
                "speed_jitter_tau_s",
                self.speed_jitter_tau_s,
                self.speed_jitter_ppm,
            ),
        ];
        for (key, v, used_by) in times {
            if used_by > 0.0 && !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "`{key}` must be a positive time in seconds, got {v}"
                ));
            }
        }
        Ok(())
    }
}
