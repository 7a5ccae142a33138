//! The same motion through every input path gives the same tilt: wrapped and
//! unwrapped, both layouts, every dtype and unit (counts with a scale), and
//! angle vs rate vs delta-angle input.

use crate::common;

use common::run;
use spinoff::solve::RevolutionRow;

/// The motion: the ideal sensor (no noise) with a tilt, a rate offset large
/// enough that wrapped outputs wrap many times, and two gyros (forward and
/// reverse) at an integer and a fractional lag.
fn config(rate_hz: f64, encoding: &str, rate_offset_deg_h: f64) -> String {
    format!(
        r#"
sensor = "ideal"
sample_rate_hz = 100.0
duration_s = {duration}
seed = 3
{encoding}
physics = "patent-eq1"
[site]
latitude_deg = 36.0
azimuth_deg = 20.0
[tilt]
x_urad = 40.0
z_urad = -25.0
[[gyro]]
name = "f"
rotation_hz = {rate_hz}
phase0_deg = 5.0
rate_offset_deg_h = {rate_offset_deg_h}
[[gyro]]
name = "r"
rotation_hz = -{rate_hz}
phase0_deg = 95.0
rate_offset_deg_h = {rate_offset_deg_h}
"#,
        duration = (6.0 / rate_hz).max(4.0)
    )
}

fn complete(rows: &[RevolutionRow]) -> Vec<&RevolutionRow> {
    rows.iter().filter(|r| r.complete).collect()
}

fn assert_same(what: &str, a: &[RevolutionRow], b: &[RevolutionRow], tol_urad: f64, rate_rel: f64) {
    let (a, b) = (complete(a), complete(b));
    assert_eq!(a.len(), b.len(), "{what}: revolution counts differ");
    assert!(a.len() >= 6, "{what}: too few revolutions");
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.gyro, x.revolution), (y.gyro, y.revolution));
        assert!(x.valid && y.valid, "{what}: invalid revolution");
        for (p, q) in [
            (x.tilt_z_urad, y.tilt_z_urad),
            (x.tilt_x_urad, y.tilt_x_urad),
            (x.tilt_z_q0_urad, y.tilt_z_q0_urad),
            (x.tilt_x_q1_urad, y.tilt_x_q1_urad),
        ] {
            worst = worst.max((p - q).abs());
            assert!(
                (p - q).abs() <= tol_urad,
                "{what}: gyro {} rev {}: {p} vs {q} (tol {tol_urad})",
                x.gyro,
                x.revolution
            );
        }
        let (r, s) = (x.rate_offset_deg_h, y.rate_offset_deg_h);
        assert!(
            (r - s).abs() <= rate_rel * r.abs().max(1.0),
            "{what}: rate offset {r} vs {s}"
        );
    }
    println!("{what}: worst tilt difference {worst:.2e} µrad");
}

#[test]
fn wrapped_unwrapped_layouts_dtypes_and_units_agree() {
    for &rate in &[2.0, 4.0] {
        // 200 °/s (7.2·10⁵ °/h): over ≥ 4 s the angle passes ±180° at least
        // twice, while one lag h (≤ 0.25 s) moves it by ≤ 50°, well inside the
        // |θ(t+h) − θ(t)| < π condition of METHOD §7.
        let bias = 7.2e5;
        let (sim, base) = run(&config(
            rate,
            "dtype = \"f8\"\nunit = \"rad\"\nwrap = false",
            bias,
        ));
        let max_abs = |d: &spinoff::sim::SimData| {
            (0..d.len()).map(|i| d.get_f64(i).abs()).fold(0.0, f64::max)
        };
        assert!(
            max_abs(&sim.data) > 2.0 * std::f64::consts::TAU,
            "test set-up: the unwrapped angle must span several turns"
        );
        // f64 paths: the same numbers up to rounding of the unit conversion
        // and of the unwrap (ε·max|θ| per sample): 10⁻⁶ µrad is ~10³ above that.
        for enc in [
            "dtype = \"f8\"\nunit = \"rad\"\nwrap = true",
            "dtype = \"f8\"\nunit = \"deg\"\nwrap = true",
            "dtype = \"f8\"\nunit = \"urad\"\nwrap = false",
            "dtype = \"f8\"\nunit = \"rad\"\nlayout = \"sample-major\"",
        ] {
            let (sim, res) = run(&config(rate, enc, bias));
            if enc.contains("wrap = true") {
                let limit = if enc.contains("deg") {
                    180.0
                } else {
                    std::f64::consts::PI
                };
                assert!(
                    max_abs(&sim.data) <= limit,
                    "test set-up: {enc:?} must be wrapped"
                );
            }
            assert_same(
                &format!("{rate} rot/s {enc:?}"),
                &res.rows,
                &base.rows,
                1e-6,
                1e-9,
            );
        }
        // f32 degrees wrapped at ±180°: each sample rounds to within half an
        // ulp (ulp = 2^-16 deg = 2.7·10⁻⁷ rad near 180°), a white error of rms
        // ulp/√12 = 7.7·10⁻⁸ rad. Through the estimator's weights (‖g‖₂ ≈ 0.2–0.4
        // per revolution at n = 25–50, as in tests/noise.rs) that is ≲ 0.03 µrad
        // rms; 0.15 µrad is a 5σ bound.
        let res = run(&config(
            rate,
            "dtype = \"f4\"\nunit = \"deg\"\nwrap = true",
            bias,
        ))
        .1;
        assert_same(
            &format!("{rate} rot/s f4 deg wrapped"),
            &res.rows,
            &base.rows,
            0.15,
            1e-6,
        );
        // Integer counts of 1e-8 rad: quantisation error ≤ 0.005 µrad per sample,
        // white with rms 2.9·10⁻³ µrad → ~10⁻³ µrad per revolution; bound 0.01.
        let res = run(&config(
            rate,
            "dtype = \"i4\"\nunit = \"counts\"\ncounts_scale = 1e-8\nwrap = false",
            bias,
        ))
        .1;
        assert_same(
            &format!("{rate} rot/s i4 counts"),
            &res.rows,
            &base.rows,
            0.01,
            1e-6,
        );
        // i2 counts hold ±32767: no rate offset, 1e-8 rad/count (±328 µrad range).
        let base0 = run(&config(rate, "dtype = \"f8\"\nunit = \"rad\"", 0.0)).1;
        let res = run(&config(
            rate,
            "dtype = \"i2\"\nunit = \"counts\"\ncounts_scale = 1e-8\nwrap = false",
            0.0,
        ))
        .1;
        assert_same(
            &format!("{rate} rot/s i2 counts"),
            &res.rows,
            &base0.rows,
            0.01,
            1e-5,
        );
    }
}

#[test]
fn angle_rate_and_delta_angle_input_agree() {
    for &rate in &[0.5, 2.0, 4.0] {
        let bias = 50.0;
        let base = run(&config(rate, "dtype = \"f8\"\nquantity = \"angle\"", bias)).1;
        // Delta-angle: exact increments, rebuilt by a running f64 sum: rounding only.
        let res = run(&config(
            rate,
            "dtype = \"f8\"\nquantity = \"delta-angle\"",
            bias,
        ))
        .1;
        assert_same(
            &format!("{rate} rot/s delta-angle"),
            &res.rows,
            &base.rows,
            1e-6,
            1e-9,
        );
        // Rate: the trapezoid rule integrates the fundamental with gain x/tan x
        // (x = ωr/(2 fs)), which the solve divides out; the deflection and Earth
        // terms are pure fundamentals (the asin's harmonics are ~θ³: 10⁻¹⁴ rad),
        // the constant rate offset is integrated exactly. What remains is
        // rounding: 10⁻⁶ µrad.
        let res = run(&config(rate, "dtype = \"f8\"\nquantity = \"rate\"", bias)).1;
        assert_same(
            &format!("{rate} rot/s rate"),
            &res.rows,
            &base.rows,
            1e-6,
            1e-9,
        );
        // f4 rate in deg/s: f32 relative rounding 6·10⁻⁸ of a rate dominated by
        // the bias (0.014 °/s) and the tilt term's derivative: errors ~10⁻⁵ µrad.
        let res = run(&config(
            rate,
            "dtype = \"f4\"\nquantity = \"rate\"\nunit = \"deg\"",
            bias,
        ))
        .1;
        assert_same(
            &format!("{rate} rot/s f4 rate"),
            &res.rows,
            &base.rows,
            1e-3,
            1e-6,
        );
    }
}
