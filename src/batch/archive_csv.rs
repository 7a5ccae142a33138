//! `archive.csv`: one row per recording per gyro and per pair, rebuilt from
//! the `summary.json` of every results folder under an output folder.
//!
//! Because it is rebuilt from what is on disk, not from what one run did,
//! shards merged by copying their folders into one give the same
//! `archive.csv` as one unsharded run (`spinoff merge OUT`).
//!
//! Columns: `recording` (the results folder relative to OUT, `/`-separated),
//! `kind` (`gyro` | `pair`), `name` (the gyro, or `forward/reverse`),
//! `rotation_hz` (signed; a pair's forward rate), `revolutions` (in the
//! means), `tilt_z_urad_mean`, `tilt_z_urad_std`, `tilt_x_urad_mean`,
//! `tilt_x_urad_std` (a gyro's are Earth-corrected when its recording has a
//! `[site]`; a pair's are free of Earth rate by construction),
//! `rate_offset_deg_h_mean`, `rate_offset_deg_h_std` (gyros),
//! `omega_x_deg_h_mean`, `omega_z_deg_h_mean` (pairs: the non-co-rotating
//! rates, i.e. Earth rate), `earth_corrected` (gyros, 0/1). Empty where a
//! column does not apply; `NaN` where no revolution was valid.

use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};

use super::walk::{Found, walk};

/// The file name.
pub const FILE: &str = "archive.csv";

const HEADER: &str = "recording,kind,name,rotation_hz,revolutions,tilt_z_urad_mean,tilt_z_urad_std,tilt_x_urad_mean,tilt_x_urad_std,rate_offset_deg_h_mean,rate_offset_deg_h_std,omega_x_deg_h_mean,omega_z_deg_h_mean,earth_corrected\n";

/// What [`build`] found.
#[derive(Debug, Default)]
pub struct ArchiveTable {
    /// The CSV text.
    pub csv: String,
    /// Results folders read.
    pub recordings: usize,
    /// Folders whose `summary.json` (or the folder) could not be read, and why.
    pub unreadable: Vec<(String, String)>,
}

/// The subset of `summary.json` the table needs (NaN is written as `null`).
#[derive(Deserialize)]
struct SummaryIn {
    earth_corrected: bool,
    gyros: Vec<GyroIn>,
    #[serde(default)]
    pairs: Vec<PairIn>,
}

#[derive(Deserialize)]
struct GyroIn {
    name: String,
    rotation_hz: f64,
    tilt_z_urad: StatIn,
    tilt_x_urad: StatIn,
    rate_offset_deg_h: StatIn,
}

#[derive(Deserialize)]
struct PairIn {
    forward: String,
    reverse: String,
    tilt_z_urad: StatIn,
    tilt_x_urad: StatIn,
    omega_x_deg_h: StatIn,
    omega_z_deg_h: StatIn,
}

#[derive(Deserialize)]
struct StatIn {
    mean: Option<f64>,
    std: Option<f64>,
    count: u64,
}

/// Builds the table from every results folder (a non-hidden folder holding
/// `summary.json`) under `out`, in path order.
pub fn build(out: &Path) -> ArchiveTable {
    let w = walk(out, "summary.json", false, None);
    let mut table = ArchiveTable {
        csv: HEADER.to_string(),
        ..ArchiveTable::default()
    };
    for (found, e) in &w.unreadable {
        table.unreadable.push((found.relative(), e.to_string()));
    }
    for found in &w.found {
        match rows(out, found) {
            Ok(rows) => {
                table.csv.push_str(&rows);
                table.recordings += 1;
            }
            Err(e) => table.unreadable.push((found.relative(), e.to_string())),
        }
    }
    table
}

/// Builds the table and writes it atomically as `out/archive.csv`.
pub fn write(out: &Path) -> Result<ArchiveTable> {
    let table = build(out);
    crate::output::write_file_atomic(&out.join(FILE), table.csv.as_bytes())?;
    Ok(table)
}

fn rows(out: &Path, found: &Found) -> Result<String> {
    let path = found.under(out).join("summary.json");
    let text = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    let s: SummaryIn = serde_json::from_slice(&text).map_err(|e| Error::Output {
        path: path.clone(),
        reason: format!("not a spinoff summary: {e}"),
    })?;
    let recording = csv_field(&found.relative());
    let mut csv = String::new();
    for g in &s.gyros {
        let fields = [
            recording.clone(),
            "gyro".into(),
            csv_field(&g.name),
            num(g.rotation_hz),
            g.tilt_z_urad.count.to_string(),
            opt(g.tilt_z_urad.mean),
            opt(g.tilt_z_urad.std),
            opt(g.tilt_x_urad.mean),
            opt(g.tilt_x_urad.std),
            opt(g.rate_offset_deg_h.mean),
            opt(g.rate_offset_deg_h.std),
            String::new(),
            String::new(),
            u8::from(s.earth_corrected).to_string(),
        ];
        line(&mut csv, &fields);
    }
    for p in &s.pairs {
        let rate = s
            .gyros
            .iter()
            .find(|g| g.name == p.forward)
            .map_or(String::new(), |g| num(g.rotation_hz));
        let fields = [
            recording.clone(),
            "pair".into(),
            csv_field(&format!("{}/{}", p.forward, p.reverse)),
            rate,
            p.tilt_z_urad.count.to_string(),
            opt(p.tilt_z_urad.mean),
            opt(p.tilt_z_urad.std),
            opt(p.tilt_x_urad.mean),
            opt(p.tilt_x_urad.std),
            String::new(),
            String::new(),
            opt(p.omega_x_deg_h.mean),
            opt(p.omega_z_deg_h.mean),
            String::new(),
        ];
        line(&mut csv, &fields);
    }
    Ok(csv)
}

fn line(csv: &mut String, fields: &[String]) {
    csv.push_str(&fields.join(","));
    csv.push('\n');
}

/// The shortest text that reads back to the same f64 (`NaN`, `inf`, `-inf`).
fn num(x: f64) -> String {
    if x.is_finite() {
        ryu::Buffer::new().format_finite(x).to_string()
    } else if x.is_nan() {
        "NaN".into()
    } else if x > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

/// A statistic that `summary.json` wrote as `null` when not finite.
fn opt(x: Option<f64>) -> String {
    num(x.unwrap_or(f64::NAN))
}

/// A CSV field, quoted (RFC 4180) when it holds a comma, quote or line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_and_numbers() {
        assert_eq!(csv_field("fwd"), "fwd");
        assert_eq!(csv_field("a,\"b\""), "\"a,\"\"b\"\"\"");
        assert_eq!(num(0.1), "0.1");
        assert_eq!(num(-2.0), "-2.0");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(opt(None), "NaN");
    }

    #[test]
    fn rows_from_a_summary_and_unreadable_ones_reported() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("site/run1");
        std::fs::create_dir_all(&dir).unwrap();
        let stat = |m: &str| format!(r#"{{"mean": {m}, "std": 0.5, "count": 9}}"#);
        let summary = format!(
            r#"{{"earth_corrected": false, "gyros": [
                {{"name": "f", "rotation_hz": 2.0, "tilt_z_urad": {z}, "tilt_x_urad": {x}, "rate_offset_deg_h": {r}}},
                {{"name": "r", "rotation_hz": -2.0, "tilt_z_urad": {z}, "tilt_x_urad": {x}, "rate_offset_deg_h": {r}}}],
              "pairs": [{{"forward": "f", "reverse": "r", "tilt_z_urad": {z}, "tilt_x_urad": {x}, "omega_x_deg_h": {r}, "omega_z_deg_h": {r}}}]}}"#,
            z = stat("-25.0"),
            x = stat("null"),
            r = stat("0.25")
        );
        std::fs::write(dir.join("summary.json"), summary).unwrap();
        std::fs::create_dir_all(root.path().join("broken")).unwrap();
        std::fs::write(root.path().join("broken/summary.json"), b"{").unwrap();
        let t = build(root.path());
        assert_eq!(t.recordings, 1);
        assert_eq!(t.unreadable.len(), 1, "{:?}", t.unreadable);
        let lines: Vec<&str> = t.csv.lines().collect();
        assert_eq!(lines.len(), 4, "{}", t.csv);
        assert_eq!(
            lines[1],
            "site/run1,gyro,f,2.0,9,-25.0,0.5,NaN,0.5,0.25,0.5,,,0"
        );
        assert_eq!(
            lines[3],
            "site/run1,pair,f/r,2.0,9,-25.0,0.5,NaN,0.5,,,0.25,0.25,"
        );
    }
}
