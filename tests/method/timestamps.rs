//! Timestamps with an injected gap, a duplicate and jitter: the affected
//! revolutions are flagged, the others unchanged.

use crate::common;

use std::path::Path;

use common::{process_reference, simulate_into};
use spinoff::npy::{Dtype, header_bytes, write_array};

const CONFIG: &str = r#"
sensor = "nav-fog"
sample_rate_hz = 100.0
duration_s = 60.0
dtype = "f4"
physics = "patent-eq1"
[site]
latitude_deg = 36.0
azimuth_deg = 0.0
[tilt]
x_urad = 40.0
z_urad = -25.0
[[gyro]]
name = "f"
rotation_hz = 2.0
[[gyro]]
name = "r"
rotation_hz = -2.0
phase0_deg = 40.0
"#;

fn add_timestamps_key(manifest: &Path, extra: &str) {
    let text = std::fs::read_to_string(manifest).unwrap();
    std::fs::write(manifest, format!("timestamps = \"t.npy\"\n{extra}{text}")).unwrap();
}

fn write_f8(path: &Path, t: &[f64]) {
    let mut f = std::fs::File::create(path).unwrap();
    write_array(&mut f, Dtype::F64, &[t.len()], bytemuck::cast_slice(t)).unwrap();
}

fn write_i8_ns(path: &Path, t: &[f64]) {
    let ns: Vec<i64> = t
        .iter()
        .map(|s| (s * 1e9).round() as i64 + 1_700_000_000_000_000_000)
        .collect();
    let mut bytes = header_bytes("'<i8'", &[ns.len()]);
    bytes.extend_from_slice(bytemuck::cast_slice(&ns));
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn gap_duplicate_and_jitter_flag_exactly_the_revolutions_that_span_them() {
    for encoding in ["f8 seconds", "i8 nanoseconds"] {
        let dir = tempfile::tempdir().unwrap();
        let (sim, manifest) = simulate_into(dir.path(), CONFIG);
        let n = sim.shape[1];
        let clean = process_reference(&manifest);

        let dt = 0.01;
        let mut t: Vec<f64> = (0..n).map(|i| 1000.0 + i as f64 * dt).collect();
        for x in &mut t[1500..] {
            *x += 2.0 * dt; // a gap: two samples missing between 1499 and 1500
        }
        t[2500] = t[2499]; // a duplicate (and a 2·dt step after it: a gap)
        t[3500] += 0.3 * dt; // jitter of 3 ms: intervals 3500 and 3501
        let bad_intervals = [1500, 2500, 2501, 3500, 3501];
        match encoding {
            "f8 seconds" => write_f8(&dir.path().join("t.npy"), &t),
            _ => write_i8_ns(&dir.path().join("t.npy"), &t),
        }
        add_timestamps_key(&manifest, "");
        let res = process_reference(&manifest);
        let timing = res.summary.timing.as_ref().expect("timing report");
        assert_eq!(
            (timing.gaps, timing.duplicates, timing.jitter),
            (2, 1, 2),
            "{encoding}"
        );
        assert_eq!(timing.bad_intervals, bad_intervals);

        let mut flagged = 0;
        for (g, plan) in res.plans.iter().enumerate() {
            let rows = res.rows.iter().filter(|r| r.gyro as usize == g);
            let base = clean.rows.iter().filter(|r| r.gyro as usize == g);
            for ((row, b), rev) in rows.zip(base).zip(plan.revolutions()) {
                let (lo, hi) = rev.footprint;
                let spans = bad_intervals.iter().any(|&i| lo < i && i <= hi);
                assert_eq!(
                    !row.timing_ok, spans,
                    "{encoding}: gyro {g} rev {}",
                    rev.index
                );
                if spans {
                    flagged += 1;
                    assert!(!row.valid && row.tilt_z_urad.is_nan());
                } else {
                    // Unchanged, bit for bit (NaN picks included): the
                    // timestamps only flag. (The σ and attitude columns pool
                    // neighbouring revolutions, some of which are now
                    // flagged, so they are compared without those.)
                    assert_eq!(
                        format!("{:?}", own_columns(row)),
                        format!("{:?}", own_columns(b)),
                        "{encoding}: gyro {g} rev {}",
                        rev.index
                    );
                }
            }
        }
        assert_eq!(flagged, timing.revolutions_flagged);
        // Each bad interval lies in the footprints of about three revolutions per gyro.
        assert!((8..=40).contains(&flagged), "{flagged} flagged");
        let s: usize = res
            .summary
            .gyros
            .iter()
            .map(|g| g.revolutions_timing_flagged)
            .sum();
        assert_eq!(s, flagged);
        // Pairs and summaries only use valid revolutions.
        for g in &res.summary.gyros {
            assert_eq!(
                g.tilt_z_urad.count,
                g.revolutions_complete - g.revolutions_timing_flagged
            );
        }
    }
}

#[test]
fn timestamps_that_do_not_fit_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, manifest) = simulate_into(dir.path(), CONFIG);
    let n = sim.shape[1];
    add_timestamps_key(&manifest, "");
    let tpath = dir.path().join("t.npy");
    let cases: Vec<(&str, Vec<f64>, &str)> = vec![
        (
            "wrong rate",
            (0..n).map(|i| i as f64 * 0.02).collect(),
            "do not match sample_rate_hz",
        ),
        (
            "wrong length",
            (0..n - 3).map(|i| i as f64 * 0.01).collect(),
            "timestamps for",
        ),
        (
            "NaN",
            (0..n)
                .map(|i| if i == 7 { f64::NAN } else { i as f64 * 0.01 })
                .collect(),
            "timestamp 7 is not a finite number",
        ),
    ];
    for (name, t, needle) in cases {
        write_f8(&tpath, &t);
        let rec = spinoff::recording::Recording::open(&manifest).unwrap();
        let (engine, why) =
            spinoff::backend::Engine::select(spinoff::backend::BackendKind::Reference).unwrap();
        let err =
            spinoff::process::process(&rec, &engine, &why, &spinoff::progress::Progress::hidden())
                .expect_err(name)
                .to_string();
        assert!(
            err.contains("t.npy") && err.contains(needle),
            "{name}: {err}"
        );
    }
}

/// A row without the columns that depend on its neighbours (the pooled σ,
/// the integrated attitude).
fn own_columns(r: &spinoff::solve::RevolutionRow) -> spinoff::solve::RevolutionRow {
    spinoff::solve::RevolutionRow {
        frame_rate_x_sigma_deg_h: 0.0,
        frame_rate_z_sigma_deg_h: 0.0,
        tilt_z_sigma_urad: 0.0,
        tilt_x_sigma_urad: 0.0,
        attitude_x_urad: 0.0,
        attitude_z_urad: 0.0,
        attitude_x_sigma_urad: 0.0,
        attitude_z_sigma_urad: 0.0,
        attitude_bridged: false,
        ..*r
    }
}
