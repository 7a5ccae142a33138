//! North finding as a product (issue 12, item 4): the azimuth's reported σ
//! against the scatter over seeded runs and against METHOD §9's limit, and
//! `spinoff north`'s two-run resolution and its refusals.
//!
//! # The coverage set-up and its sizing
//! λ = 36°, α = 30°, a counter-rotating `nav-fog` pair (flicker
//! B = 0.01 °/h, ARW N = 0.002 °/√h, 5 ppm scale factor, 0.1 µrad quantum)
//! on a still base under rigid-body physics, 1 h at ±1 rotation/s, 100
//! seeds, at 100 Hz: 100 × 2 × 360 000 samples simulate and process in
//! about 12 s in release on 2 cores (the seeds in parallel), so the full
//! size always runs. A second run of the same at 10 Hz (1.5 s) checks that
//! the sample rate does not matter: the method needs n ≥ 4 samples per
//! revolution (there 10), and the white angle noise of ARW has the same √T
//! law at any sample rate, so the pair's σ(ωx) limit ≈ 1.0·N/√T_run
//! (METHOD §9) does not depend on it; what a lower rate changes is the
//! quantum's share, 0.1/√12 µrad per sample against ARW's 0.58 µrad over
//! one revolution, still negligible. Later sessions that need a faster
//! suite can keep the 10 Hz run alone.

use std::path::Path;

use rayon::prelude::*;

use crate::common;

use spinoff::earth::{OMEGA_EARTH_RAD_S, RAD_S_TO_DEG_H};
use spinoff::north::{north, read_pairs, write_report};
use spinoff::output::{OutputOptions, write_results};

const LATITUDE_DEG: f64 = 36.0;
const AZIMUTH_DEG: f64 = 30.0;
const ROTATION_HZ: f64 = 1.0;
const RUN_S: f64 = 3600.0;
const SEEDS: u64 = 100;
/// nav-fog's ARW, °/√h.
const ARW_DEG_RTH: f64 = 0.002;

fn config(seed: u64, sample_rate_hz: f64, azimuth_deg: f64, run_s: f64) -> String {
    config_g(seed, sample_rate_hz, azimuth_deg, run_s, [0.0, 0.0])
}

/// With g-sensitivities `g` (°/h/g) of the forward and reverse gyros.
fn config_g(seed: u64, sample_rate_hz: f64, azimuth_deg: f64, run_s: f64, g: [f64; 2]) -> String {
    // Two extra periods: the second difference's windows span 2T.
    let duration_s = run_s + 2.0 / ROTATION_HZ;
    let [g_f, g_r] = g;
    format!(
        r#"
sensor = "nav-fog"
sample_rate_hz = {sample_rate_hz}
duration_s = {duration_s}
dtype = "f8"
seed = {seed}
[site]
latitude_deg = {LATITUDE_DEG}
azimuth_deg = {azimuth_deg}
[[gyro]]
name = "f"
rotation_hz = {ROTATION_HZ}
phase0_deg = 10.0
g_sensitivity_deg_h_per_g = {g_f}
[[gyro]]
name = "r"
rotation_hz = -{ROTATION_HZ}
phase0_deg = 55.0
g_sensitivity_deg_h_per_g = {g_r}
[[pair]]
forward = "f"
reverse = "r"
"#
    )
}

/// `x` wrapped to (−180, 180].
fn wrap180(x: f64) -> f64 {
    let y = x.rem_euclid(360.0);
    if y > 180.0 { y - 360.0 } else { y }
}

fn coverage(sample_rate_hz: f64) {
    // (azimuth error, its σ, ωx's sem) per seed.
    let rows: Vec<(f64, f64, f64)> = (0..SEEDS)
        .into_par_iter()
        .map(|seed| {
            let (_, res) = common::run(&config(1000 + seed, sample_rate_hz, AZIMUTH_DEG, RUN_S));
            let p = &res.summary.pairs[0];
            let n = &p.north;
            // The candidate nearer the truth (the other is 180° − α = 150°).
            let e = wrap180(n.azimuth_candidates_deg[0] - AZIMUTH_DEG);
            (e, n.azimuth_sigma_deg, p.omega_x_deg_h.sem)
        })
        .collect();
    let k = rows.len() as f64;
    let mean_e = rows.iter().map(|r| r.0).sum::<f64>() / k;
    let scatter = (rows.iter().map(|r| (r.0 - mean_e).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
    let rms_sigma = (rows.iter().map(|r| r.1 * r.1).sum::<f64>() / k).sqrt();
    let within_2 = rows.iter().filter(|r| r.0.abs() <= 2.0 * r.1).count();
    let rms_sem_x = (rows.iter().map(|r| r.2 * r.2).sum::<f64>() / k).sqrt();

    // 1. Reported σ within 20 % of the scatter. The sample standard
    // deviation of K = 100 Gaussian errors has a relative standard error
    // 1/√(2(K − 1)) = 7.1 %, so 20 % is 2.8 of those (the issue's target).
    let ratio = rms_sigma / scatter;
    assert!(
        (ratio - 1.0).abs() <= 0.2,
        "rms reported σ(azimuth) {rms_sigma:.5}° vs the seeds' scatter {scatter:.5}°: ratio {ratio:.3} (target 1 ± 0.2; mean error {mean_e:.5}°)"
    );
    // 2. Truth within 2σ in ≥ 90 % (nominal 95.4 %: with K = 100 its
    // binomial standard error is 2.1 points, so 90 % is 2.6 below).
    assert!(
        within_2 as f64 >= 0.9 * k,
        "truth within 2σ in {within_2} of {SEEDS} seeds (target ≥ 90 %)"
    );
    // 3. σ within 1.3× METHOD §9's limit: the pair's σ(ωx) ≈ σ(ωz)
    // ≈ 1.0·N/√T_run, through the same propagation as the azimuth's σ
    // (dα/dωx = 1/(ωe cos λ cos α), dα/dλ·dλ/dωz = tan α tan λ/(ωe cos λ)).
    let limit_rate_deg_h = ARW_DEG_RTH / (RUN_S / 3600.0).sqrt();
    assert!(
        rms_sem_x <= 1.3 * limit_rate_deg_h,
        "rms σ(ωx) {rms_sem_x:.6} °/h vs the limit 1.0·N/√T_run = {limit_rate_deg_h:.6} °/h: {:.3}× (target ≤ 1.3×)",
        rms_sem_x / limit_rate_deg_h
    );
    let (lat, az) = (LATITUDE_DEG.to_radians(), AZIMUTH_DEG.to_radians());
    let we_cos_deg_h = OMEGA_EARTH_RAD_S * RAD_S_TO_DEG_H * lat.cos();
    let limit_az_deg = (limit_rate_deg_h / we_cos_deg_h)
        * ((1.0 / az.cos()).powi(2) + (az.tan() * lat.tan()).powi(2)).sqrt();
    let limit_az_deg = limit_az_deg.to_degrees();
    assert!(
        rms_sigma <= 1.3 * limit_az_deg,
        "rms σ(azimuth) {rms_sigma:.5}° vs the limit {limit_az_deg:.5}°: {:.3}× (target ≤ 1.3×)",
        rms_sigma / limit_az_deg
    );
    eprintln!(
        "north coverage at {sample_rate_hz} Hz: mean error {mean_e:+.5}°, scatter {scatter:.5}°, rms σ {rms_sigma:.5}° (ratio {ratio:.3}), within 2σ {within_2}/{SEEDS}, σ/limit {:.3} (azimuth), {:.3} (ωx)",
        rms_sigma / limit_az_deg,
        rms_sem_x / limit_rate_deg_h
    );
}

/// The issue's set-up as it is: 100 Hz (about 12 s for the 100 seeds in
/// release on 2 cores).
#[test]
fn north_azimuth_sigma_covers_the_scatter_at_the_limit() {
    coverage(100.0);
}

/// The same at 10 Hz (n = 10 samples per revolution, 1.5 s): the limit
/// holds at any sample rate the method accepts (module docs).
#[test]
fn north_azimuth_sigma_covers_the_scatter_at_a_low_sample_rate() {
    coverage(10.0);
}

/// Simulates and processes a 600 s run with the spin axis at `azimuth_deg`
/// into `dir` (results written as `spinoff process` writes them).
fn results_dir(dir: &Path, seed: u64, azimuth_deg: f64) {
    results_dir_g(dir, seed, azimuth_deg, [0.0; 2]);
}

/// The same with g-sensitivities `g` (°/h/g).
fn results_dir_g(dir: &Path, seed: u64, azimuth_deg: f64, g: [f64; 2]) {
    let rec = dir.join("rec");
    let (_, manifest) = common::simulate_into(&rec, &config_g(seed, 10.0, azimuth_deg, 600.0, g));
    let res = common::process_reference(&manifest);
    let opts = OutputOptions {
        revolutions_csv: false,
        plot: false,
        ..OutputOptions::default()
    };
    write_results(&res, &dir.join("res"), &opts).expect("write results");
}

#[test]
fn north_two_runs_resolve_the_azimuth() {
    let d1 = tempfile::tempdir().unwrap();
    let d2 = tempfile::tempdir().unwrap();
    let d3 = tempfile::tempdir().unwrap();
    results_dir(d1.path(), 11, AZIMUTH_DEG);
    results_dir(d2.path(), 12, AZIMUTH_DEG + 90.0);
    results_dir(d3.path(), 13, AZIMUTH_DEG + 180.0);
    let (r1, r2, r3) = (
        d1.path().join("res"),
        d2.path().join("res"),
        d3.path().join("res"),
    );
    let report = north(&[r1.clone(), r2.clone()], Some(90.0), &[]).expect("north");
    let p = &report.pairs[0];
    let s = p.resolved.expect("resolved");
    let (n1, n2) = (&p.runs[0].north, &p.runs[1].north);
    // The resolved σ: two independent estimates, inverse-variance weighted.
    let expected_sigma = (n1.azimuth_sigma_deg.powi(-2) + n2.azimuth_sigma_deg.powi(-2)).powf(-0.5);
    assert!((s.azimuth_sigma_deg - expected_sigma).abs() <= 1e-12 * expected_sigma);
    // One run cannot tell 30° from 150°; two can. 4σ: a 6e-5 chance for a
    // correct σ (its coverage is the test above).
    let e = wrap180(s.azimuth_deg - AZIMUTH_DEG);
    assert!(
        e.abs() <= 4.0 * s.azimuth_sigma_deg,
        "resolved azimuth {:.4}° ± {:.4}° vs truth {AZIMUTH_DEG}°",
        s.azimuth_deg,
        s.azimuth_sigma_deg
    );
    assert!(
        s.runner_up_sigmas > 100.0,
        "the wrong candidate is far off: {}",
        s.runner_up_sigmas
    );
    assert!(s.azimuth_sigma_deg < n1.azimuth_sigma_deg.min(n2.azimuth_sigma_deg));
    // north.json, atomically, beside the summary; parses back.
    let path = write_report(&report, &r1).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(v["azimuth_offset_deg"], 90.0);
    assert_eq!(v["pairs"][0]["resolved"]["azimuth_deg"], s.azimuth_deg);
    assert_eq!(
        v["pairs"][0]["runs"][0]["north"]["azimuth_candidates_deg"][1],
        n1.azimuth_candidates_deg[1]
    );

    // Refusals, each naming the file.
    // An offset of 0 or 180° cannot resolve α from 180° − α.
    let same = north(&[r1.clone(), r1.clone()], Some(0.0), &[]).unwrap_err();
    assert!(
        same.to_string().contains("does not resolve") && same.to_string().contains("summary.json"),
        "{same}"
    );
    let half = north(&[r1.clone(), r3], Some(180.0), &[]).unwrap_err();
    assert!(half.to_string().contains("does not resolve"), "{half}");
    // A wrong offset: no candidate pair agrees.
    let wrong = north(&[r1.clone(), r2.clone()], Some(45.0), &[]).unwrap_err();
    assert!(
        wrong.to_string().contains("no candidate")
            && wrong.to_string().contains(&*r2.to_string_lossy()),
        "{wrong}"
    );
    // Two runs without an offset.
    let none = north(&[r1.clone(), r2.clone()], None, &[]).unwrap_err();
    assert!(none.to_string().contains("--offset-deg"), "{none}");
    // A missing summary.
    let empty = tempfile::tempdir().unwrap();
    let missing = read_pairs(empty.path(), &[]).unwrap_err();
    assert!(missing.to_string().contains("summary.json"), "{missing}");
    // No pairs; mismatched pairs.
    let text = std::fs::read_to_string(r1.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["pairs"] = serde_json::json!([]);
    std::fs::write(empty.path().join("summary.json"), v.to_string()).unwrap();
    let no_pairs = read_pairs(empty.path(), &[]).unwrap_err();
    assert!(
        no_pairs.to_string().contains("no counter-rotating pairs")
            && no_pairs.to_string().contains("summary.json"),
        "{no_pairs}"
    );
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["pairs"][0]["reverse"] = serde_json::json!("other");
    std::fs::write(empty.path().join("summary.json"), v.to_string()).unwrap();
    let mismatch = north(&[r1.clone(), empty.path().to_path_buf()], Some(90.0), &[]).unwrap_err();
    assert!(
        mismatch.to_string().contains("not the first run's")
            && mismatch
                .to_string()
                .contains(&*empty.path().to_string_lossy()),
        "{mismatch}"
    );
}

#[test]
fn north_corrects_a_calibrated_g_sensitivity() {
    // G = 0.5 and 1.0 °/h/g on a level rig: the pair's ωz reads the mean
    // 0.75 °/h on top of ωe·sin λ = 8.84 °/h, so the latitude moves by
    // 0.75/(ωe cos λ) = 0.0617 rad = 3.5° and the azimuth by tan α·tan λ
    // times that (1.5°), against σ ≈ 0.03° for 600 s: the uncorrected
    // north finding misses by > 50σ, the corrected one holds the truth
    // within 4σ (6e-5 for a correct σ). The correction is exact for the
    // simulator's G·(û·p) with û = ẑ.
    let g = [0.5, 1.0];
    let d = tempfile::tempdir().unwrap();
    results_dir_g(d.path(), 21, AZIMUTH_DEG, g);
    let r = d.path().join("res");
    let cal = vec![("f".to_string(), g[0]), ("r".to_string(), g[1])];
    let report = north(std::slice::from_ref(&r), None, &cal).expect("north");
    let run = &report.pairs[0].runs[0];
    assert_eq!(run.g_correction_omega_z_deg_h, 0.75);
    let (n, u) = (&run.north, run.uncorrected.expect("uncorrected"));
    let z = |v: f64, truth: f64, s: f64| wrap180(v - truth).abs() / s;
    assert!(
        z(u.latitude_deg, LATITUDE_DEG, u.latitude_sigma_deg) > 50.0,
        "uncorrected latitude {} ± {}",
        u.latitude_deg,
        u.latitude_sigma_deg
    );
    assert!(
        z(n.latitude_deg, LATITUDE_DEG, n.latitude_sigma_deg) <= 4.0
            && z(
                n.azimuth_candidates_deg[0],
                AZIMUTH_DEG,
                n.azimuth_sigma_deg
            ) <= 4.0,
        "corrected latitude {} ± {}, azimuth {} ± {} (truth {LATITUDE_DEG}, {AZIMUTH_DEG})",
        n.latitude_deg,
        n.latitude_sigma_deg,
        n.azimuth_candidates_deg[0],
        n.azimuth_sigma_deg
    );
    // A gyro in no pair is refused.
    let e = north(&[r], None, &[("x".to_string(), 1.0)]).unwrap_err();
    assert!(
        e.to_string().contains("`x`") && e.to_string().contains("summary.json"),
        "{e}"
    );
}
