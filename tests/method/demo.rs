//! `spinoff demo` tells the truth: every figure it prints is its truth
//! within 4σ (σ the one it prints), every σ is the one METHOD §9 predicts
//! from the ARW, and the screen shows exactly these figures.
//!
//! Why 4σ: the demo prints 42 compared figures. For Gaussian errors
//! P(|z| > 4) = 6·10⁻⁵ each, so a correct implementation fails one with
//! probability ≈ 0.3% per seed (3σ would fail ≈ 11% of seeds); and σ is
//! itself an estimate (batch means over ⌊√K⌋ batches, ≈ 16% scatter at
//! K = 400): at 4 reported σ a σ underestimated by 25% still allows 3 true
//! σ. The seeds are fixed, so the test is deterministic.
//!
//! σ against the prediction: a standard error over K revolutions comes from
//! B = ⌊√K⌋ batch means, so its relative scatter is ≈ 1/√(2(B − 1));
//! allowed |ln(σ/p)| ≤ 3/√(2(B − 1)) (3 standard deviations of that
//! scatter). p is the ARW-only prediction times
//! [`spinoff::demo::drift_factor`] (the TA4265's drift, 1.5 at 0.05
//! rotations/s, 1.002 at 1). A model σ (per revolution, attitude: the ARW
//! model with N² pooled over hundreds of revolutions' residuals) must be
//! within 15% of p: its estimate of N scatters by a few % and the ARW-only
//! p leaves out the TA4265's drift (≈ 5% at 1 rotation/s here).

use spinoff::backend::BackendKind;
use spinoff::demo::{DemoReport, Figure, SigmaFrom, drift_factor};
use spinoff::sim::SensorParams;

/// The drift factor of the figure's sensor at `rotation_hz`.
fn factor(sensor: &SensorParams, rotation_hz: f64) -> f64 {
    drift_factor(
        sensor.drift_deg_h,
        sensor.drift_tau_s,
        sensor.arw_deg_rth,
        rotation_hz,
    )
}

/// Checks one figure; `drift` multiplies its ARW-only predicted σ.
fn check(f: &Figure, drift: f64, failures: &mut Vec<String>) {
    assert!(
        f.value.is_finite() && f.sigma.is_finite() && f.sigma > 0.0,
        "{f:?}"
    );
    if let Some(t) = f.truth {
        let z = (f.value - t) / f.sigma;
        println!(
            "{:<28} {:>12} truth {:>10}  z = {z:+.2}",
            f.name,
            f.text(),
            f.truth_text()
        );
        if z.abs() > 4.0 {
            failures.push(format!("{}: {} vs truth {t}: {z:+.2}σ", f.name, f.text()));
        }
    }
    let p = f.predicted_sigma * drift;
    let ratio = f.sigma / p;
    let tol = match f.sigma_from {
        SigmaFrom::Sem { revolutions } => {
            let b = (revolutions as f64).sqrt().floor().max(2.0);
            3.0 / (2.0 * (b - 1.0)).sqrt()
        }
        SigmaFrom::NoiseModel => 0.15f64.ln_1p(),
    };
    if ratio.ln().abs() > tol {
        failures.push(format!(
            "{}: σ {} vs predicted {p} (×{drift:.3} drift): ratio {ratio:.3}, allowed e^±{tol:.3}",
            f.name, f.sigma
        ));
    }
}

#[test]
fn demo_prints_the_truth_with_honest_sigmas() {
    let dir = tempfile::tempdir().unwrap();
    let report: DemoReport = spinoff::demo::run(dir.path(), BackendKind::Reference).unwrap();
    let screen = report.to_string();
    println!("{screen}");
    let ta = SensorParams::preset("ta4265").unwrap();
    let nav = SensorParams::preset("ideal").unwrap();
    let mut failures = Vec::new();

    // 1. Static tilt, eq 1, and the per-revolution σ (1 rotation/s, TA4265).
    let s = &report.static_tilt;
    let one = factor(&ta, spinoff::demo::RATE_HZ);
    for f in s
        .single_frame_rate_deg_h
        .iter()
        .chain(&s.pair_tilt_urad)
        .chain(&s.eq1_pair_tilt_urad)
        .chain([&s.per_revolution_sigma_deg_h])
    {
        check(f, one, &mut failures);
    }
    // The rigid body's truth is zero (no rotation), eq 1's is the tilt.
    for f in s.single_frame_rate_deg_h.iter().chain(&s.pair_tilt_urad) {
        assert!(f.truth.unwrap().abs() < 1e-3, "{f:?}");
    }
    assert_eq!(
        s.eq1_pair_tilt_urad[0].truth,
        Some(spinoff::demo::TILT_URAD.1)
    );
    assert_eq!(
        s.eq1_pair_tilt_urad[1].truth,
        Some(spinoff::demo::TILT_URAD.0)
    );

    // 2. North at each of the patent's rates.
    assert_eq!(report.north.len(), spinoff::demo::RATES_HZ.len());
    for n in &report.north {
        let d = factor(&ta, n.rotation_hz);
        check(&n.latitude_deg, d, &mut failures);
        for f in &n.azimuth_deg {
            check(f, d, &mut failures);
        }
        assert_eq!(n.latitude_deg.truth, Some(36.0));
        assert_eq!(n.azimuth_deg[0].truth, Some(0.0));
        assert_eq!(n.azimuth_deg[1].truth, Some(180.0));
    }

    // 3. The turning base, TA4265 then navigation-grade (no drift).
    assert_eq!(report.tracking.len(), 2);
    for (t, sensor) in report.tracking.iter().zip([&ta, &nav]) {
        let d = factor(sensor, spinoff::demo::RATE_HZ);
        for f in t
            .single_frame_rate_deg_h
            .iter()
            .chain(&t.single_attitude)
            .chain(&t.pair_frame_rate_deg_h)
            .chain(&t.pair_attitude)
        {
            check(f, d, &mut failures);
        }
        // The motion is resolved: the turn is many σ of the orientation change.
        assert!(t.pair_attitude[0].truth.unwrap().abs() > 5.0 * t.pair_attitude[0].sigma);
    }
    // The navigation-grade gyro's σ is the ARW ratio (0.002/0.02) smaller.
    let r = report.tracking[1].pair_attitude[0].predicted_sigma
        / (report.tracking[0].pair_attitude[0].predicted_sigma * 1e3);
    assert!((r - 0.1).abs() < 1e-3, "{r}");

    // The screen shows each figure as computed, and no other ± figure.
    let figures = report.figures();
    for f in &figures {
        assert!(
            screen.contains(&f.text()),
            "screen lacks {}: {}",
            f.name,
            f.text()
        );
        assert!(
            screen.contains(&f.truth_text()),
            "screen lacks the truth of {}",
            f.name
        );
    }
    let printed_pm = screen
        .match_indices(" ± ")
        .filter(|(i, _)| screen[..*i].ends_with(|c: char| c.is_ascii_digit()))
        .count();
    let with_truth = figures.iter().filter(|f| f.truth.is_some()).count();
    assert_eq!(printed_pm, with_truth, "{screen}");
    assert!(
        screen.lines().count() <= 40,
        "{} lines",
        screen.lines().count()
    );
    // The recording and results the README lists.
    for f in [
        "revolutions.csv",
        "revolutions.npy",
        "pairs.csv",
        "summary.json",
        "tilt.svg",
    ] {
        assert!(report.results_dir.join(f).is_file(), "{f}");
    }
    assert!(report.manifest.is_file());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
