//! `allan.csv`, `allan.json` and `allan.svg`, written atomically.
//!
//! - `allan.csv`: one row per gyro per τ: `gyro_name, kind, tau_s, terms,
//!   adev_deg_h, adev_lo_deg_h, adev_hi_deg_h, edf, noise_alpha,
//!   noise_alpha_identified` (the deviation columns hold the MDEV when
//!   `kind = mdev`; lo/hi are the 1σ interval).
//! - `allan.json`: the run's parameters and per gyro the IEEE 952
//!   coefficients, each with the τ range it came from.
//! - `allan.svg`: σ(τ) log-log, one curve per gyro with its interval, slope
//!   guides −½, 0, +½ through each gyro's fitted N, B, K, and the read-off
//!   points (N at 1 s, the floor, K at 3 s) marked.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::fit::{Coefficients, FLOOR_PER_B};
use super::{GyroAllan, Kind, RAD_S_TO_DEG_H, Taus};
use crate::error::{Error, Result};
use crate::output::AtomicDir;

/// `allan.json`.
#[derive(Clone, Debug, Serialize)]
pub struct AllanSummary {
    /// spinoff's version.
    pub spinoff_version: &'static str,
    /// The manifest analysed.
    pub manifest_path: PathBuf,
    /// Its data file.
    pub data_path: PathBuf,
    /// The estimator of `allan.csv`.
    pub kind: Kind,
    /// The τ set.
    pub taus: Taus,
    /// Confidence level of the intervals (1σ, two-sided).
    pub confidence: f64,
    /// How the intervals are made.
    pub interval_method: &'static str,
    /// Samples per second.
    pub sample_rate_hz: f64,
    /// Wall time of the computation (phase, sums, EDF, fit), s.
    pub wall_s: f64,
    /// Per gyro.
    pub gyros: Vec<GyroSummary>,
}

/// One gyro in `allan.json`.
#[derive(Clone, Debug, Serialize)]
pub struct GyroSummary {
    /// Name.
    pub name: String,
    /// Signed turntable rate, rotations/s (0: static).
    pub rotation_hz: f64,
    /// Phase points (N for angle, N + 1 for rate and delta-angle).
    pub phase_points: usize,
    /// τ points in `allan.csv`.
    pub taus: usize,
    /// The curve the coefficients come from.
    pub fitted_on: Kind,
    /// IEEE 952 coefficients (`null`: not visible).
    pub coefficients: Coefficients,
    /// Largest relative error bound of a σ² from the FFT path (0: all direct).
    pub max_rel_err_bound: f64,
}

/// What `write` needs besides the curves.
#[derive(Clone, Debug)]
pub struct RunInfo {
    /// The manifest.
    pub manifest_path: PathBuf,
    /// Its data file.
    pub data_path: PathBuf,
    /// Samples per second.
    pub sample_rate_hz: f64,
    /// The τ set.
    pub taus: Taus,
    /// Wall time, s.
    pub wall_s: f64,
    /// Whether to draw `allan.svg`.
    pub plot: bool,
}

/// Writes the three files into `out_dir` (created, or replaced whole when it
/// is empty or holds an earlier `allan.json`); nothing is left half-written.
pub fn write(gyros: &[GyroAllan], kind: Kind, info: &RunInfo, out_dir: &Path) -> Result<PathBuf> {
    check_replaceable(out_dir)?;
    let dir = AtomicDir::create(out_dir)?;
    let put = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = dir.path().join(name);
        let mut f = std::fs::File::create(&p).map_err(|e| Error::io(&p, e))?;
        f.write_all(bytes).map_err(|e| Error::io(&p, e))
    };
    put("allan.csv", csv(gyros).as_bytes())?;
    let summary = AllanSummary {
        spinoff_version: env!("CARGO_PKG_VERSION"),
        manifest_path: info.manifest_path.clone(),
        data_path: info.data_path.clone(),
        kind,
        taus: info.taus,
        confidence: super::edf::ONE_SIGMA,
        interval_method: "Greenhall EDF (Greenhall & Riley 2003) with lag-1 ACF noise identification (Riley & Greenhall 2004), chi-squared interval (SP 1065 eq 45): allantools confidence_interval_noiseID",
        sample_rate_hz: info.sample_rate_hz,
        wall_s: info.wall_s,
        gyros: gyros
            .iter()
            .map(|g| GyroSummary {
                name: g.name.clone(),
                rotation_hz: g.rotation_hz,
                phase_points: g.curve.phase_points,
                taus: g.curve.points.len(),
                fitted_on: g.fitted_on,
                coefficients: g.coefficients,
                max_rel_err_bound: g
                    .curve
                    .points
                    .iter()
                    .map(|p| p.rel_err_bound)
                    .fold(0.0, f64::max),
            })
            .collect(),
    };
    let mut json = serde_json::to_vec_pretty(&summary).map_err(|e| Error::Output {
        path: out_dir.join("allan.json"),
        reason: e.to_string(),
    })?;
    json.push(b'\n');
    put("allan.json", &json)?;
    if info.plot {
        put("allan.svg", svg(gyros, kind).as_bytes())?;
    }
    dir.commit_atomic()
}

/// Refuses to replace a non-empty directory that holds no `allan.json`
/// (a typo in `-o` must not delete unrelated files).
fn check_replaceable(out_dir: &Path) -> Result<()> {
    if !out_dir.exists() {
        return Ok(());
    }
    let mut entries = std::fs::read_dir(out_dir).map_err(|e| Error::io(out_dir, e))?;
    if entries.next().is_none() || out_dir.join("allan.json").is_file() {
        return Ok(());
    }
    Err(Error::Output {
        path: out_dir.to_path_buf(),
        reason: "exists, is not empty and holds no allan.json: refusing to replace it".into(),
    })
}

/// A number as the shortest text that reads back to it.
fn num(v: f64) -> String {
    if v.is_finite() {
        ryu::Buffer::new().format(v).to_string()
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it needs to be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The text of `allan.csv`.
pub fn csv(gyros: &[GyroAllan]) -> String {
    let mut s = String::from(
        "gyro_name,kind,tau_s,terms,adev_deg_h,adev_lo_deg_h,adev_hi_deg_h,edf,noise_alpha,noise_alpha_identified\n",
    );
    for g in gyros {
        let name = field(&g.name);
        for p in &g.curve.points {
            let _ = writeln!(
                s,
                "{name},{},{},{},{},{},{},{},{},{}",
                g.curve.kind.name(),
                num(p.tau_s),
                p.terms,
                num(p.dev * RAD_S_TO_DEG_H),
                num(p.ci.lo * RAD_S_TO_DEG_H),
                num(p.ci.hi * RAD_S_TO_DEG_H),
                num(p.ci.edf),
                p.ci.alpha,
                u8::from(p.ci.alpha_identified)
            );
        }
    }
    s
}

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];

/// The text of `allan.svg`.
pub fn svg(gyros: &[GyroAllan], kind: Kind) -> String {
    let (w, h, ml, mr, mt, mb) = (900.0, 600.0, 80.0, 220.0, 40.0, 60.0);
    let pts = gyros.iter().flat_map(|g| {
        g.curve
            .points
            .iter()
            .map(|p| (p.tau_s, p.dev * RAD_S_TO_DEG_H))
    });
    let (mut tx, mut ty) = ((f64::INFINITY, 0.0f64), (f64::INFINITY, 0.0f64));
    for (t, v) in pts {
        if t > 0.0 && v > 0.0 && v.is_finite() {
            tx = (tx.0.min(t), tx.1.max(t));
            ty = (ty.0.min(v), ty.1.max(v));
        }
    }
    if !tx.0.is_finite() || tx.0 > tx.1 {
        tx = (1.0, 10.0);
        ty = (1.0, 10.0);
    }
    let (x0, x1) = (
        tx.0.log10().floor(),
        tx.1.log10().ceil().max(tx.0.log10().floor() + 1.0),
    );
    let (y0, y1) = (
        ty.0.log10().floor(),
        ty.1.log10().ceil().max(ty.0.log10().floor() + 1.0),
    );
    let px = |t: f64| ml + (t.log10() - x0) / (x1 - x0) * (w - ml - mr);
    let py = |v: f64| h - mb - (v.log10() - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="24" font-size="15">{} of the rate, °/h (1σ intervals)</text>"#,
        ml,
        match kind {
            Kind::Oadev => "Overlapping Allan deviation",
            Kind::Adev => "Allan deviation (non-overlapping)",
            Kind::Mdev => "Modified Allan deviation",
        }
    );
    // Decade grid and labels.
    for d in (x0 as i32)..=(x1 as i32) {
        let x = px(10f64.powi(d));
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{mt}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">1e{d}</text>"##,
            h - mb,
            h - mb + 18.0
        );
    }
    for d in (y0 as i32)..=(y1 as i32) {
        let y = py(10f64.powi(d));
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">1e{d}</text>"##,
            w - mr,
            ml - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">τ (s)</text><text x="18" y="{:.1}" transform="rotate(-90 18 {:.1})" text-anchor="middle">σ (°/h)</text>"#,
        (ml + w - mr) / 2.0,
        h - 14.0,
        (mt + h - mb) / 2.0,
        (mt + h - mb) / 2.0
    );
    let in_box = |v: f64| v.is_finite() && v > 0.0 && v.log10() >= y0 && v.log10() <= y1;
    for (i, g) in gyros.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let mut line = String::new();
        let mut band = String::new();
        for p in &g.curve.points {
            let v = p.dev * RAD_S_TO_DEG_H;
            if !in_box(v) {
                continue;
            }
            let _ = write!(line, "{:.1},{:.1} ", px(p.tau_s), py(v));
            let (lo, hi) = (p.ci.lo * RAD_S_TO_DEG_H, p.ci.hi * RAD_S_TO_DEG_H);
            if in_box(lo) && in_box(hi) && g.curve.points.len() <= 200 {
                let _ = write!(
                    band,
                    r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="{c}" stroke-width="1"/>"#,
                    py(lo),
                    py(hi),
                    x = px(p.tau_s)
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="{c}" stroke-width="1.6" points="{line}"/>{band}"#
        );
        // Slope guides through the fitted coefficients: −½ (N), 0 (B), +½ (K).
        let co = &g.coefficients;
        let guide = |s: &mut String, f: &dyn Fn(f64) -> f64, label: &str, at: f64| {
            let (a, b) = (10f64.powf(x0), 10f64.powf(x1));
            let (va, vb) = (f(a), f(b));
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{c}" stroke-dasharray="4 4" stroke-opacity="0.6"/>"#,
                px(a),
                py(va.max(1e-300)),
                px(b),
                py(vb.max(1e-300))
            );
            let v = f(at);
            if in_box(v) && at >= 10f64.powf(x0) && at <= 10f64.powf(x1) {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="none" stroke="{c}" stroke-width="1.5"/><text x="{:.1}" y="{:.1}" fill="{c}">{label}</text>"#,
                    px(at),
                    py(v),
                    px(at) + 6.0,
                    py(v) - 6.0
                );
            }
        };
        let mut legend = format!("{} ", g.name);
        if let Some(n) = co.arw_deg_rth {
            let sigma1 = n.value * 60.0;
            guide(&mut s, &|t| sigma1 / t.sqrt(), "N", 1.0);
            let _ = write!(legend, "N={:.3e}°/√h ", n.value);
        }
        if let Some(b) = co.bias_instability_deg_h {
            let floor = b.value * FLOOR_PER_B;
            let at = (b.tau_min_s * b.tau_max_s).sqrt();
            guide(&mut s, &|_| floor, "B", at);
            let _ = write!(legend, "B={:.3e}°/h ", b.value);
        }
        if let Some(k) = co.rrw_deg_h_rth {
            let ks = k.value / 60.0;
            guide(&mut s, &|t| ks * (t / 3.0).sqrt(), "K", 3.0);
            let _ = write!(legend, "K={:.3e}°/h/√h", k.value);
        }
        let ly = mt + 16.0 + 30.0 * i as f64;
        if ly < h - mb {
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="12" height="3" fill="{c}"/><text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#,
                w - mr + 10.0,
                ly - 4.0,
                w - mr + 26.0,
                ly,
                xml_escape(&shorten(&legend, 60))
            );
        }
    }
    let _ = writeln!(
        s,
        r##"<rect x="{ml}" y="{mt}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/></svg>"##,
        w - ml - mr,
        h - mt - mb
    );
    s
}

fn shorten(t: &str, max: usize) -> String {
    if t.chars().count() <= max {
        t.to_string()
    } else {
        t.chars().take(max - 1).chain(['…']).collect()
    }
}

fn xml_escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
