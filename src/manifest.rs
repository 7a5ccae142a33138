//! The TOML manifest that describes a recording (DESIGN §2).
//!
//! Unknown keys are errors: a misspelt `rotaton_hz` must not silently become
//! the default. Every error names the manifest file and the key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How the 2-D array is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// Shape `[gyros, samples]`: each gyro's samples are contiguous.
    GyroMajor,
    /// Shape `[samples, gyros]`: one row per sample instant.
    SampleMajor,
}

/// What each sample is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Quantity {
    /// The integrated angle θp(t) at the sample instant.
    Angle,
    /// The angular rate at the sample instant (integrated by the trapezoid rule).
    Rate,
    /// The angle increment accumulated during the interval that ends at the sample.
    DeltaAngle,
}

/// The unit of each sample (of angle, of rate per second, or of increment).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Unit {
    /// Radians.
    Rad,
    /// Degrees.
    Deg,
    /// Microradians.
    Urad,
    /// Raw counts, scaled by `counts_scale` radians per count.
    Counts,
}

/// The site, for the single-gyro Earth-rate correction (METHOD §4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Site {
    /// Geodetic latitude, degrees north.
    pub latitude_deg: f64,
    /// Azimuth of the spin axis (+y), degrees clockwise from north (towards east).
    pub azimuth_deg: f64,
}

/// One channel of the array.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroEntry {
    /// A unique name, used by `[[pair]]` and in outputs.
    pub name: String,
    /// Signed turntable rate in rotations per second: + forward, − reverse;
    /// 0 for a static gyro (only `spinoff allan` takes those).
    pub rotation_hz: f64,
    /// Turntable angle at sample 0, degrees.
    #[serde(default)]
    pub phase0_deg: f64,
}

/// A counter-rotating pair for the dual solve (METHOD §5).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairEntry {
    /// Name of the forward gyro (rotation_hz > 0).
    pub forward: String,
    /// Name of the reverse gyro (rotation_hz < 0).
    pub reverse: String,
}

/// A recording's manifest, as written in `manifest.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The `.npy` file, relative to the manifest.
    pub data: PathBuf,
    /// Array layout.
    pub layout: Layout,
    /// Optional timestamps, relative to the manifest: `<f8` seconds or `<i8`
    /// nanoseconds, one per sample (see [`crate::timestamps`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamps: Option<PathBuf>,
    /// Jitter tolerance for the timestamps, s (default 1 % of 1/fs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamp_tolerance_s: Option<f64>,
    /// Samples per second.
    pub sample_rate_hz: f64,
    /// What the samples are.
    pub quantity: Quantity,
    /// Their unit.
    pub unit: Unit,
    /// Radians per count; required with `unit = "counts"`, refused otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_scale: Option<f64>,
    /// Whether an angle output wraps at ±180°.
    #[serde(default)]
    pub wrap: bool,
    /// The site, for the single-gyro Earth correction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<Site>,
    /// One entry per channel, in array order.
    #[serde(default)]
    pub gyro: Vec<GyroEntry>,
    /// Counter-rotating pairs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pair: Vec<PairEntry>,
}

impl Manifest {
    /// Reads and validates a manifest file.
    pub fn load(path: &Path) -> Result<Manifest> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Manifest::parse(path, &text)
    }

    /// Parses and validates manifest text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Manifest> {
        let manifest: Manifest = toml::from_str(text).map_err(|e| Error::Manifest {
            path: path.to_path_buf(),
            reason: e.to_string().trim_end().replace('\n', " | "),
        })?;
        manifest.validate(path)?;
        Ok(manifest)
    }

    /// Checks everything that can be checked without the data file.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |reason: String| Error::Manifest {
            path: path.to_path_buf(),
            reason,
        };
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(bad(format!(
                "`sample_rate_hz` must be a positive number, got {}",
                self.sample_rate_hz
            )));
        }
        if let Some(t) = self.timestamp_tolerance_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(bad(format!(
                    "`timestamp_tolerance_s` must be positive, got {t}"
                )));
            }
            if self.timestamps.is_none() {
                return Err(bad("`timestamp_tolerance_s` needs `timestamps`".into()));
            }
        }
        match (self.unit, self.counts_scale) {
            (Unit::Counts, None) => {
                return Err(bad(
                    "`unit = \"counts\"` needs `counts_scale` (radians per count)".into(),
                ));
            }
            (Unit::Counts, Some(s)) if !(s.is_finite() && s > 0.0) => {
                return Err(bad(format!("`counts_scale` must be positive, got {s}")));
            }
            (Unit::Counts, Some(_)) => {}
            (_, Some(_)) => {
                return Err(bad(
                    "`counts_scale` is only allowed with `unit = \"counts\"`".into(),
                ));
            }
            (_, None) => {}
        }
        if self.wrap && self.quantity != Quantity::Angle {
            return Err(bad(
                "`wrap = true` only applies to `quantity = \"angle\"`".into()
            ));
        }
        if let Some(site) = &self.site {
            if !(site.latitude_deg.is_finite() && site.latitude_deg.abs() <= 90.0) {
                return Err(bad(format!(
                    "`site.latitude_deg` must lie in [-90, 90], got {}",
                    site.latitude_deg
                )));
            }
            if !site.azimuth_deg.is_finite() {
                return Err(bad("`site.azimuth_deg` must be a finite number".into()));
            }
        }
        if self.gyro.is_empty() {
            return Err(bad("the manifest lists no `[[gyro]]`".into()));
        }
        for (i, g) in self.gyro.iter().enumerate() {
            if g.name.is_empty() {
                return Err(bad(format!("gyro #{i} has an empty `name`")));
            }
            if self.gyro[..i].iter().any(|o| o.name == g.name) {
                return Err(bad(format!("gyro name `{}` is used twice", g.name)));
            }
            // 0 is a static gyro: valid for `spinoff allan`; `process`
            // refuses it ([`crate::process::plan_recording`]).
            if !g.rotation_hz.is_finite() {
                return Err(bad(format!(
                    "gyro `{}`: `rotation_hz` must be a finite rate (rotations per second, signed; 0 for a static gyro), got {}",
                    g.name, g.rotation_hz
                )));
            }
            if !g.phase0_deg.is_finite() {
                return Err(bad(format!(
                    "gyro `{}`: `phase0_deg` must be finite",
                    g.name
                )));
            }
        }
        for p in &self.pair {
            let find = |name: &str, role: &str| {
                self.gyro.iter().find(|g| g.name == name).ok_or_else(|| {
                    bad(format!(
                        "pair {}/{}: no gyro named `{name}` ({role})",
                        p.forward, p.reverse
                    ))
                })
            };
            let f = find(&p.forward, "forward")?;
            let r = find(&p.reverse, "reverse")?;
            if let Some(g) = [f, r].into_iter().find(|g| g.rotation_hz == 0.0) {
                return Err(bad(format!(
                    "pair {}/{}: gyro `{}`: `rotation_hz` must be a non-zero rate in a counter-rotating pair, got 0",
                    p.forward, p.reverse, g.name
                )));
            }
            if !(f.rotation_hz > 0.0 && r.rotation_hz < 0.0) {
                return Err(bad(format!(
                    "pair {}/{}: the forward gyro needs rotation_hz > 0 and the reverse one < 0 (got {} and {}); a same-direction pair cannot cancel Earth rotation",
                    p.forward, p.reverse, f.rotation_hz, r.rotation_hz
                )));
            }
            if ((f.rotation_hz + r.rotation_hz) / f.rotation_hz).abs() > 1e-9 {
                return Err(bad(format!(
                    "pair {}/{}: the two gyros need equal |rotation_hz| (got {} and {})",
                    p.forward, p.reverse, f.rotation_hz, r.rotation_hz
                )));
            }
        }
        Ok(())
    }

    /// Radians (or radians per second, for rate) per unit of the samples.
    pub fn scale_to_rad(&self) -> f64 {
        match self.unit {
            Unit::Rad => 1.0,
            Unit::Deg => std::f64::consts::PI / 180.0,
            Unit::Urad => 1e-6,
            Unit::Counts => self.counts_scale.unwrap_or(f64::NAN),
        }
    }

    /// The TOML text of this manifest.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Manifest always serialises")
    }
}
