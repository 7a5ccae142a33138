//! The lean results of `spinoff process` (the default) against its full
//! rows (`--full`) on a small pair recording, both from the reference
//! backend: the lean columns within their stated bounds, the flags unpacked,
//! the columns it leaves out recovered by the README's formulas, and the
//! `--full` file the f64 rows exactly, in the format of before.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use spinoff::solve::RevolutionRow;

use crate::common;

/// f32 rounding: at most half an ulp, 2⁻²⁴ of the value.
const F32_REL: f64 = 1.0 / 16_777_216.0;
/// f64 re-association in a derivation (a product and a quotient of f64s
/// against the solve's own order of the same operations): a few ulps.
const F64_REL: f64 = 8.0 * f64::EPSILON;

/// One column of a structured `.npy`: its type code and values as f64.
type Columns = HashMap<String, (String, Vec<f64>)>;

/// Reads a 1-D structured `.npy` (packed, little-endian) into columns, in
/// the order of its fields; the field list is returned too.
fn read_structured(path: &Path) -> (Vec<(String, String)>, Columns) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{}", path.display());
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    let descr = &header[header.find('[').unwrap() + 1..header.find(']').unwrap()];
    let fields: Vec<(String, String)> = descr
        .split("), (")
        .map(|f| {
            let parts: Vec<&str> = f
                .trim_matches(|c| c == '(' || c == ')')
                .split(", ")
                .map(|p| p.trim_matches('\''))
                .collect();
            (parts[0].to_string(), parts[1].to_string())
        })
        .collect();
    let size = |t: &str| t[2..].parse::<usize>().unwrap();
    let record: usize = fields.iter().map(|(_, t)| size(t)).sum();
    let data = &bytes[10 + len..];
    assert_eq!(data.len() % record, 0);
    let n = data.len() / record;
    let mut cols = Columns::new();
    let mut offset = 0;
    for (name, t) in &fields {
        let values = (0..n)
            .map(|k| {
                let b = &data[k * record + offset..k * record + offset + size(t)];
                match t.as_str() {
                    "<u2" => f64::from(u16::from_le_bytes(b.try_into().unwrap())),
                    "<u4" => f64::from(u32::from_le_bytes(b.try_into().unwrap())),
                    "<i4" => f64::from(i32::from_le_bytes(b.try_into().unwrap())),
                    "<i8" => i64::from_le_bytes(b.try_into().unwrap()) as f64,
                    "<f4" => f64::from(f32::from_le_bytes(b.try_into().unwrap())),
                    "<f8" => f64::from_le_bytes(b.try_into().unwrap()),
                    "|u1" => f64::from(b[0]),
                    other => panic!("type {other}"),
                }
            })
            .collect();
        cols.insert(name.clone(), (t.clone(), values));
        offset += size(t);
    }
    (fields, cols)
}

fn process(manifest: &Path, out: &Path, extra: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .arg("process")
        .arg(manifest)
        .arg("--out")
        .arg(out)
        .args(["--backend", "reference"])
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.lines().any(|l| l.starts_with("error")), "{stderr}");
    String::from_utf8(o.stdout).unwrap()
}

/// `a` equals `b` within `rel` of `|b|`, NaN only with NaN.
fn close(a: f64, b: f64, rel: f64) -> bool {
    if b.is_nan() {
        a.is_nan()
    } else {
        (a - b).abs() <= rel * b.abs()
    }
}

#[test]
fn lean_rows_hold_the_full_rows_within_their_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let toml = common::pair_config("nav-fog", 2.0, 30.0, 36.0, 20.0, "");
    let (_, manifest) = common::simulate_into(&dir.path().join("rec"), &toml);
    let reference = common::process_reference(&manifest);
    let lean_dir = dir.path().join("lean");
    let full_dir = dir.path().join("full");
    let stdout = process(&manifest, &lean_dir, &[]);
    assert!(!stdout.contains("not written"), "{stdout}");
    process(&manifest, &full_dir, &["--full"]);

    // --full: the f64 row of before, field for field, equal to the solve's rows.
    let (full_fields, full) = read_structured(&full_dir.join("revolutions.npy"));
    assert_eq!(full_fields.len(), 30);
    assert_eq!(full_fields[0], ("gyro".into(), "<u4".into()));
    assert_eq!(full_fields[1], ("revolution".into(), "<i8".into()));
    assert!(full_fields[2..24].iter().all(|(_, t)| t == "<f8"));
    assert_eq!(full_fields[24], ("samples".into(), "<u4".into()));
    assert!(full_fields[25..].iter().all(|(_, t)| t == "|u1"));
    let json_rows: Vec<serde_json::Value> = reference
        .rows
        .iter()
        .map(|r| serde_json::to_value(r).unwrap())
        .collect();
    for (name, (_, values)) in &full {
        assert_eq!(values.len(), reference.rows.len());
        for (k, (v, row)) in values.iter().zip(&json_rows).enumerate() {
            let want = match &row[name] {
                serde_json::Value::Bool(b) => f64::from(u8::from(*b)),
                x => x.as_f64().unwrap_or(f64::NAN),
            };
            assert!(
                *v == want || (v.is_nan() && want.is_nan()),
                "--full row {k} {name}: {v} vs {want}"
            );
        }
    }

    // Lean: 59 bytes a row, each column within its bound of the full one.
    let (lean_fields, lean) = read_structured(&lean_dir.join("revolutions.npy"));
    let names: Vec<&str> = lean_fields.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "gyro",
            "revolution",
            "start_s",
            "frame_rate_x_deg_h",
            "frame_rate_z_deg_h",
            "frame_rate_x_sigma_deg_h",
            "frame_rate_z_sigma_deg_h",
            "attitude_x_urad",
            "attitude_z_urad",
            "attitude_x_sigma_urad",
            "attitude_z_sigma_urad",
            "rate_offset_deg_h",
            "flags"
        ]
    );
    for (name, t) in &lean_fields {
        let (_, values) = &lean[name];
        let rel = if t == "<f4" { F32_REL } else { 0.0 };
        if name == "flags" {
            continue;
        }
        for (k, (v, w)) in values.iter().zip(&full[name].1).enumerate() {
            assert!(close(*v, *w, rel), "lean row {k} {name}: {v} vs {w}");
        }
    }
    let flags = &lean["flags"].1;
    for (bit, name) in [
        "complete",
        "valid",
        "timing_ok",
        "earth_corrected",
        "attitude_bridged",
    ]
    .iter()
    .enumerate()
    {
        for (k, (f, w)) in flags.iter().zip(&full[*name].1).enumerate() {
            assert_eq!((*f as u8 >> bit) & 1, *w as u8, "row {k} {name}");
        }
    }
    assert!(full["complete"].1.contains(&0.0) && full["earth_corrected"].1.contains(&1.0));

    // The left-out columns by the README's formulas, from the lean ones.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lean_dir.join("summary.json")).unwrap())
            .unwrap();
    let k_deg_h = 180.0 / std::f64::consts::PI * 3600.0;
    let omega_r = |g: usize| {
        std::f64::consts::TAU
            * summary["manifest"]["gyro"][g]["rotation_hz"]
                .as_f64()
                .unwrap()
    };
    let fs = summary["manifest"]["sample_rate_hz"].as_f64().unwrap();
    let col = |c: &Columns, n: &str| c[n].1.clone();
    let (gyro, start) = (col(&lean, "gyro"), col(&lean, "start_s"));
    for k in 0..reference.rows.len() {
        let row: &RevolutionRow = &reference.rows[k];
        let g = gyro[k] as usize;
        let w = omega_r(g) * k_deg_h;
        let n = summary["gyros"][g]["samples_per_revolution"]
            .as_f64()
            .unwrap();
        let mid = start[k] + n / fs;
        assert!(
            close(mid, row.mid_s, F64_REL),
            "row {k} mid_s {mid} vs {}",
            row.mid_s
        );
        let derived = [
            (
                -lean["frame_rate_x_deg_h"].1[k] / w * 1e6,
                row.tilt_z_urad,
                "tilt_z_urad",
            ),
            (
                lean["frame_rate_z_deg_h"].1[k] / w * 1e6,
                row.tilt_x_urad,
                "tilt_x_urad",
            ),
            (
                lean["frame_rate_x_sigma_deg_h"].1[k] / w.abs() * 1e6,
                row.tilt_z_sigma_urad,
                "tilt_z_sigma_urad",
            ),
            (
                lean["frame_rate_z_sigma_deg_h"].1[k] / w.abs() * 1e6,
                row.tilt_x_sigma_urad,
                "tilt_x_sigma_urad",
            ),
        ];
        for (got, want, name) in derived {
            assert!(
                close(got, want, F32_REL + F64_REL),
                "row {k} {name}: {got} vs {want}"
            );
        }
    }

    // Pairs: the lean pair row against the full one.
    let (pair_fields, lean_pairs) = read_structured(&lean_dir.join("pairs.npy"));
    let (_, full_pairs) = read_structured(&full_dir.join("pairs.npy"));
    assert!(!reference.pairs.is_empty());
    for (name, t) in &pair_fields {
        let (_, values) = &lean_pairs[name];
        assert_eq!(values.len(), reference.pairs.len());
        if name == "flags" {
            for (k, f) in values.iter().enumerate() {
                let p = &reference.pairs[k];
                assert_eq!(
                    *f as u8,
                    u8::from(p.valid) | u8::from(p.attitude_bridged) << 1
                );
            }
            continue;
        }
        let rel = if t == "<f4" { F32_REL } else { 0.0 };
        for (k, (v, w)) in values.iter().zip(&full_pairs[name].1).enumerate() {
            assert!(close(*v, *w, rel), "lean pair row {k} {name}: {v} vs {w}");
        }
    }
    assert_eq!(summary["outputs"]["revolutions_npy"], "lean");
    assert_eq!(summary["outputs"]["pairs_npy"], "lean");
    // A small recording: both CSVs by default, identical to --full's.
    for f in ["revolutions.csv", "pairs.csv", "allan.csv", "tilt.svg"] {
        assert!(lean_dir.join(f).is_file(), "{f}");
    }
    assert_eq!(
        std::fs::read(lean_dir.join("revolutions.csv")).unwrap(),
        std::fs::read(full_dir.join("revolutions.csv")).unwrap()
    );
    let lean_bytes = std::fs::metadata(lean_dir.join("revolutions.npy"))
        .unwrap()
        .len();
    let full_bytes = std::fs::metadata(full_dir.join("revolutions.npy"))
        .unwrap()
        .len();
    assert!(lean_bytes * 3 < full_bytes, "{lean_bytes} vs {full_bytes}");
}

#[test]
fn no_csv_writes_no_csv_and_conflicts_with_csv() {
    let dir = tempfile::tempdir().unwrap();
    let toml = common::pair_config("nav-fog", 2.0, 10.0, 36.0, 20.0, "");
    let (_, manifest) = common::simulate_into(&dir.path().join("rec"), &toml);
    let out = dir.path().join("o");
    process(&manifest, &out, &["--no-csv", "--no-plot"]);
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["pairs.npy", "revolutions.npy", "summary.json"]);
    let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .arg("process")
        .arg(&manifest)
        .arg("--out")
        .arg(dir.path().join("o2"))
        .args(["--csv", "--no-csv"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "a usage error");
    assert!(!dir.path().join("o2").exists());
}

/// Over 10⁵ revolution rows (2 gyros at ±10 rotations/s for 5010 s at 100
/// Hz: 100198 rows, 4 MB of f4): no `revolutions.csv` by default, one stdout
/// line and `summary.json` saying so; `--csv` writes it, every row.
#[test]
fn a_large_run_skips_the_csv_and_says_so_and_csv_forces_it() {
    let dir = tempfile::tempdir().unwrap();
    let toml = r#"
sensor = "nav-fog"
sample_rate_hz = 100.0
duration_s = 5010.0
dtype = "f4"
seed = 7
physics = "patent-eq1"
[[gyro]]
name = "f"
rotation_hz = 10.0
[[gyro]]
name = "r"
rotation_hz = -10.0
"#;
    let (_, manifest) = common::simulate_into(&dir.path().join("rec"), toml);
    let out = dir.path().join("o");
    let stdout = process(&manifest, &out, &["--no-plot"]);
    let note: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("revolutions.csv"))
        .collect();
    assert_eq!(
        note,
        [
            "spinoff: revolutions.csv not written: 100198 rows > 100000 (the .npy holds the same rows; --csv writes it)"
        ],
        "{stdout}"
    );
    assert!(!out.join("revolutions.csv").exists());
    assert!(out.join("allan.csv").is_file() && out.join("pairs.csv").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outputs"]["revolutions_csv"], "skipped");
    assert_eq!(summary["outputs"]["csv_row_limit"], 100_000);
    let (_, lean) = read_structured(&out.join("revolutions.npy"));
    assert_eq!(lean["gyro"].1.len(), 100_198);

    let stdout = process(&manifest, &out, &["--no-plot", "--csv"]);
    assert!(!stdout.contains("not written"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("revolutions.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 100_198);
}
