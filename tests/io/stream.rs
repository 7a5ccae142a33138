//! `process` window by window (`output::stream`) against the whole-table
//! run (`process` + `write_results`): every output file byte for byte, on
//! small recordings cut into many windows, with window edges falling inside
//! pair matches, σ pools and attitude bridges, timestamp gaps and invalid
//! revolutions across an edge, fractional lags, both layouts, and a row the
//! lean form cannot hold (the run redone with full rows).

use std::collections::BTreeMap;
use std::path::Path;

use spinoff::backend::{BackendKind, Engine};
use spinoff::npy::{Dtype, write_array};
use spinoff::output::stream::{Windowing, process_to_with, window_count};
use spinoff::output::{OutputOptions, write_results};
use spinoff::process::process;
use spinoff::progress::Progress;
use spinoff::recording::Recording;

use crate::common::simulate_into;

/// Every file of a results folder; `summary.json` without the timings,
/// which differ from run to run by design.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().into_string().unwrap();
        let mut bytes = std::fs::read(e.path()).unwrap();
        if name == "summary.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            for k in ["wall_s", "kernel_s", "kernel_gb_per_s"] {
                assert!(v.as_object_mut().unwrap().remove(k).is_some(), "{k}");
            }
            bytes = serde_json::to_vec_pretty(&v).unwrap();
        }
        out.insert(name, bytes);
    }
    out
}

/// Runs `manifest` whole and window by window with `windowing` (which must
/// cut it into at least `min_windows`), and checks the two folders hold the
/// same files with the same bytes; returns the files and the notes.
fn same_outputs(
    manifest: &Path,
    backend: BackendKind,
    windowing: Windowing,
    min_windows: usize,
    opts: &OutputOptions,
) -> (BTreeMap<String, Vec<u8>>, Vec<String>) {
    let rec = Recording::open(manifest).unwrap();
    let (engine, why) = Engine::select(backend).unwrap();
    let windows = window_count(&rec, &engine, &windowing).unwrap();
    assert!(
        windows >= min_windows,
        "{windows} windows, wanted at least {min_windows}"
    );
    let root = tempfile::tempdir().unwrap();
    let results = process(&rec, &engine, &why, &Progress::hidden()).unwrap();
    let whole = write_results(&results, &root.path().join("whole"), opts).unwrap();
    let (summary, windowed) = process_to_with(
        &rec,
        &engine,
        &why,
        &Progress::hidden(),
        &root.path().join("windowed"),
        opts,
        &windowing,
    )
    .unwrap();
    assert_eq!(summary.gyros.len(), results.summary.gyros.len());
    assert_eq!(whole.notes, windowed.notes);
    let names = |w: &spinoff::output::Written| -> Vec<String> {
        w.files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    };
    assert_eq!(names(&whole), names(&windowed));
    let (a, b) = (files(&whole.dir), files(&windowed.dir));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files (no scratch file left)"
    );
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs");
    }
    (a, whole.notes)
}

/// Options under which the streamed run streams: the revolution CSV over
/// its limit (skipped), the pair CSV within it (written, from memory).
fn opts(limit: usize) -> OutputOptions {
    OutputOptions {
        csv_row_limit: limit,
        ..OutputOptions::default()
    }
}

fn config(layout: &str, dtype: &str, rate_hz: f64, duration_s: f64, extra: &str) -> String {
    format!(
        r#"
sensor = "nav-fog"
sample_rate_hz = 100.0
duration_s = {duration_s}
dtype = "{dtype}"
layout = "{layout}"
seed = 11
physics = "patent-eq1"
[site]
latitude_deg = 36.0
azimuth_deg = 30.0
[tilt]
x_urad = 40.0
z_urad = -25.0
wobble_urad = 30.0
[[gyro]]
name = "f"
rotation_hz = {rate_hz}
phase0_deg = 10.0
{extra}
[[gyro]]
name = "r"
rotation_hz = -{rate_hz}
phase0_deg = 55.0
[[gyro]]
name = "s"
rotation_hz = {rate_hz}
phase0_deg = 200.0
[[pair]]
forward = "f"
reverse = "r"
[[pair]]
forward = "s"
reverse = "r"
"#
    )
}

/// Writes NaN into samples `at` of gyro `g` of the recording's data file
/// (f8 or f4, either layout).
fn poison(manifest: &Path, g: usize, at: &[usize]) {
    let rec = Recording::open(manifest).unwrap();
    let (gyros, len) = (rec.gyros(), rec.samples_per_gyro);
    let path = rec.data_path().to_path_buf();
    let sample_major = matches!(rec.manifest.layout, spinoff::manifest::Layout::SampleMajor);
    drop(rec);
    let mut bytes = std::fs::read(&path).unwrap();
    let header = 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let size = (bytes.len() - header) / (gyros * len);
    for &i in at {
        let k = if sample_major {
            i * gyros + g
        } else {
            g * len + i
        };
        let o = header + k * size;
        match size {
            8 => bytes[o..o + 8].copy_from_slice(&f64::NAN.to_le_bytes()),
            4 => bytes[o..o + 4].copy_from_slice(&f32::NAN.to_le_bytes()),
            _ => panic!("sample size {size}"),
        }
    }
    std::fs::write(&path, bytes).unwrap();
}

/// Timestamps `t.npy` at 100 Hz with a 0.3 s gap after sample `gap_at`,
/// named in the manifest.
fn timestamps_with_gap(manifest: &Path, len: usize, gap_at: usize) {
    let t: Vec<f64> = (0..len)
        .map(|i| i as f64 * 0.01 + if i > gap_at { 0.3 } else { 0.0 })
        .collect();
    let dir = manifest.parent().unwrap();
    let mut f = std::fs::File::create(dir.join("t.npy")).unwrap();
    write_array(&mut f, Dtype::F64, &[len], bytemuck::cast_slice(&t)).unwrap();
    let text = std::fs::read_to_string(manifest).unwrap();
    std::fs::write(manifest, format!("timestamps = \"t.npy\"\n{text}")).unwrap();
}

/// Tiny windows of the reference (which computes each revolution on its
/// own, so any cut is exact): a few rows of each gyro per window, so the
/// edges fall inside every σ pool (±8 rows), pair match and bridge.
#[test]
fn reference_windows_of_a_few_rows_write_the_same_bytes_in_both_layouts() {
    for layout in ["gyro-major", "sample-major"] {
        let dir = tempfile::tempdir().unwrap();
        let (_, manifest) = simulate_into(dir.path(), &config(layout, "f8", 2.0, 40.0, ""));
        let len = Recording::open(&manifest).unwrap().samples_per_gyro;
        // Invalid revolutions: a run of three (50 samples each) on the
        // forward gyro, one on the reverse, across what are window edges.
        poison(&manifest, 0, &[1010, 1060, 1110, 2000]);
        poison(&manifest, 1, &[1500, 3003]);
        timestamps_with_gap(&manifest, len, 2500);
        for rows in [3, 7, 40] {
            let windowing = Windowing {
                rows,
                anywhere: true,
            };
            let (files, _) = same_outputs(
                &manifest,
                BackendKind::Reference,
                windowing,
                240 / rows / 2,
                &opts(200),
            );
            assert!(files.contains_key("pairs.csv") && !files.contains_key("revolutions.csv"));
            let summary: serde_json::Value =
                serde_json::from_slice(&files["summary.json"]).unwrap();
            // The recording has what the windows must carry across edges.
            assert!(summary["gyros"][0]["revolutions_invalid"].as_u64().unwrap() >= 3);
            assert!(summary["timing"]["revolutions_flagged"].as_u64().unwrap() >= 2);
        }
    }
}

/// A fractional lag (h = 71.43 samples) and a window of one or two
/// revolutions of each gyro.
#[test]
fn reference_windows_with_fractional_lags_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (_, manifest) = simulate_into(dir.path(), &config("gyro-major", "f8", 0.7, 60.0, ""));
    poison(&manifest, 2, &[1200]);
    let (files, _) = same_outputs(
        &manifest,
        BackendKind::Reference,
        Windowing {
            rows: 4,
            anywhere: true,
        },
        20,
        &opts(20),
    );
    let summary: serde_json::Value = serde_json::from_slice(&files["summary.json"]).unwrap();
    assert_eq!(summary["gyros"][0]["fractional_lag"], true);
}

/// The cpu backend cut only where it cuts its own work: sample-major f32
/// gyros go in segments of 8192 samples, so a 10-minute recording has
/// several, and a window of ~300 rows ends at each.
#[test]
fn cpu_windows_at_its_own_segments_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (_, manifest) = simulate_into(dir.path(), &config("sample-major", "f4", 2.0, 600.0, ""));
    poison(&manifest, 1, &[8190, 8191, 30_000]);
    same_outputs(
        &manifest,
        BackendKind::Cpu,
        Windowing {
            rows: 300,
            anywhere: false,
        },
        4,
        &opts(1000),
    );
}

/// A rate offset beyond the lean row's bound (10⁴ µrad of tilt equivalent
/// is 2.6·10⁴ °/h at 2 rotations/s): the windowed run finds it and is
/// redone with the full row, with the same note.
#[test]
fn a_row_beyond_the_lean_bounds_gets_the_full_row_when_windowed() {
    let dir = tempfile::tempdir().unwrap();
    let (_, manifest) = simulate_into(
        dir.path(),
        &config("gyro-major", "f8", 2.0, 20.0, "rate_offset_deg_h = 40000.0"),
    );
    let (files, notes) = same_outputs(
        &manifest,
        BackendKind::Reference,
        Windowing {
            rows: 9,
            anywhere: true,
        },
        5,
        &opts(50),
    );
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("revolutions.npy: the full f64 row")),
        "{notes:?}"
    );
    let summary: serde_json::Value = serde_json::from_slice(&files["summary.json"]).unwrap();
    assert_eq!(summary["outputs"]["revolutions_npy"], "full");
}
