//! From a simulated channel to the samples written: quantity, quantisation,
//! wrap, unit and element type.

use std::f64::consts::{PI, TAU};

use crate::manifest::{Quantity, Unit};

use super::generate::Channel;
use super::physics::wrap_pi;

/// The channel's samples in rad (angle, delta-angle) or rad/s (rate).
///
/// - angle: θp(t_i), quantised to multiples of `quant` when `quant > 0`;
/// - delta-angle: the difference of consecutive quantised angles, sample i
///   being the increment over [t_{i−1}, t_i] (sample 0's uses the point one
///   interval before t = 0), as an integrating IMU counter reports it;
/// - rate: not quantised (the quantum is an angle; integer counts quantise).
pub fn channel_values(ch: &Channel, quantity: Quantity, quant: f64) -> Vec<f64> {
    let q = |x: f64| {
        if quant > 0.0 {
            (x / quant).round() * quant
        } else {
            x
        }
    };
    match quantity {
        Quantity::Angle => ch.theta[1..].iter().map(|&x| q(x)).collect(),
        Quantity::DeltaAngle => ch.theta.windows(2).map(|w| q(w[1]) - q(w[0])).collect(),
        Quantity::Rate => ch.rate.clone().expect("rate output was generated"),
    }
}

/// How radians become stored values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Encoder {
    /// Output units per radian.
    pub per_rad: f64,
    /// Round to integers (counts).
    pub round: bool,
    /// Wrap to [−π, π) before the conversion.
    pub wrap: bool,
}

impl Encoder {
    /// For `unit` (with `counts_scale` rad per count) and `wrap`.
    pub fn new(unit: Unit, counts_scale: Option<f64>, wrap: bool) -> Self {
        let (per_rad, round) = match unit {
            Unit::Rad => (1.0, false),
            Unit::Deg => (180.0 / PI, false),
            Unit::Urad => (1e6, false),
            Unit::Counts => (1.0 / counts_scale.unwrap_or(f64::NAN), true),
        };
        Encoder {
            per_rad,
            round,
            wrap,
        }
    }

    fn convert<T: Element>(&self, rad: f64) -> Option<T> {
        let v = rad * self.per_rad;
        T::from_unit(if self.round { v.round() } else { v })
    }

    /// One stored value, or `None` when it does not fit the element type.
    ///
    /// With wrap, the angle is wrapped to [−π, π) in rad; a value that rounds
    /// up to +π in the output unit (e.g. 179.99999999° → 180.0f32) is stored
    /// as the equivalent −π end instead, so stored values stay below +180°
    /// (in units whose ±π is not exactly representable the −π end may then lie
    /// half a spacing below −π).
    pub fn encode<T: Element>(&self, rad: f64) -> Option<T> {
        if !self.wrap {
            return self.convert(rad);
        }
        let w = wrap_pi(rad);
        let v: T = self.convert(w)?;
        if v.to_f64() >= PI * self.per_rad {
            self.convert(w - TAU)
        } else {
            Some(v)
        }
    }
}

/// An element type of the output array.
pub trait Element: Copy + Send + Sync + 'static {
    /// `v` (in output units, already rounded for integers) as this type, or
    /// `None` if it is out of range or not finite.
    fn from_unit(v: f64) -> Option<Self>;
    /// Back to f64.
    fn to_f64(self) -> f64;
}

impl Element for f32 {
    fn from_unit(v: f64) -> Option<f32> {
        let x = v as f32;
        x.is_finite().then_some(x)
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Element for f64 {
    fn from_unit(v: f64) -> Option<f64> {
        v.is_finite().then_some(v)
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Element for i32 {
    fn from_unit(v: f64) -> Option<i32> {
        (v >= i32::MIN as f64 && v <= i32::MAX as f64).then_some(v as i32)
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Element for i16 {
    fn from_unit(v: f64) -> Option<i16> {
        (v >= i16::MIN as f64 && v <= i16::MAX as f64).then_some(v as i16)
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// Encodes one channel; on failure, the first sample index that does not fit
/// and its value in output units.
pub fn encode_channel<T: Element>(values: &[f64], enc: &Encoder) -> Result<Vec<T>, (usize, f64)> {
    values
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let shown = if enc.wrap { wrap_pi(x) } else { x };
            enc.encode(x).ok_or((i, shown * enc.per_rad))
        })
        .collect()
}
