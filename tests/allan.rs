//! The Allan deviation (`spinoff allan`, `spinoff::allan`): against NIST
//! SP 1065's published nbs14 values, against allantools on the same files,
//! the all-τ FFT path against the direct sum, IEEE 952 coefficients
//! recovered from simulated sensors, and bad input.
//!
//! allantools is required (`pip install numpy allantools`): the comparison
//! tests fail, never skip, without it.

use std::path::{Path, PathBuf};
use std::process::Command;

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use spinoff::allan::{self, Kind, RAD_S_TO_DEG_H, Taus};
use spinoff::npy::{Dtype, write_array};

const SEED: u64 = 0x5EED_A11A;

fn rng(stream: u64) -> ChaCha20Rng {
    ChaCha20Rng::seed_from_u64(SEED ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn gauss(r: &mut ChaCha20Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| StandardNormal.sample(r)).collect()
}

/// The nbs14 1000-point frequency series (SP 1065 §12.4): n₀ = 1234567890,
/// n_{i+1} = 16807·n_i mod (2³¹ − 1), divided by 2³¹ − 1.
fn nbs14_1000() -> Vec<f64> {
    let mut n = vec![1_234_567_890u64];
    for i in 0..999 {
        n.push(16807 * n[i] % 2_147_483_647);
    }
    // SP 1065 prints the first three.
    assert_eq!(&n[1..4], &[395_529_916, 1_209_410_747, 633_705_974]);
    n.iter().map(|&v| v as f64 / 2_147_483_647.0).collect()
}

/// SP 1065 Table 31 (p. 108): ADEV, OADEV, MDEV at τ = 1, 10, 100 of nbs14.
const NBS14_PUBLISHED: [(Kind, [f64; 3]); 3] = [
    (Kind::Adev, [2.922319e-01, 9.965736e-02, 3.897804e-02]),
    (Kind::Oadev, [2.922319e-01, 9.159953e-02, 3.241343e-02]),
    (Kind::Mdev, [2.922319e-01, 6.172376e-02, 2.170921e-02]),
];

#[test]
fn nbs14_matches_sp1065_to_the_printed_digits() {
    let y = nbs14_1000();
    let x = allan::series::frequency_to_phase(&y, 1.0);
    let mut checked = 0;
    for (kind, want) in NBS14_PUBLISHED {
        let c = allan::curve(&x, 1.0, kind, Taus::Decade).unwrap();
        for (tau, want) in [1.0, 10.0, 100.0].into_iter().zip(want) {
            let p = c.points.iter().find(|p| p.tau_s == tau).unwrap();
            // Printed to 7 significant digits: half a unit in the 7th.
            let half_unit = 0.5e-6 * 10f64.powf(want.log10().floor());
            assert!(
                (p.dev - want).abs() <= half_unit,
                "{kind:?} τ={tau}: {} vs published {want}",
                p.dev
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 9);
}

// ---------------------------------------------------------------- recordings

struct Rec {
    dir: tempfile::TempDir,
}

impl Rec {
    fn manifest(&self) -> PathBuf {
        self.dir.path().join("manifest.toml")
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

/// A gyro-major recording of `channels` (all static) as `dtype`.
fn recording(channels: &[Vec<f64>], dtype: Dtype, fs: f64, quantity: &str, unit: &str) -> Rec {
    let dir = tempfile::tempdir().unwrap();
    let n = channels[0].len();
    let bytes: Vec<u8> = match dtype {
        Dtype::F32 => channels
            .iter()
            .flatten()
            .flat_map(|&v| (v as f32).to_le_bytes())
            .collect(),
        _ => channels
            .iter()
            .flatten()
            .flat_map(|&v| v.to_le_bytes())
            .collect(),
    };
    let mut f = std::fs::File::create(dir.path().join("data.npy")).unwrap();
    write_array(&mut f, dtype, &[channels.len(), n], &bytes).unwrap();
    let mut m = format!(
        "data = \"data.npy\"\nlayout = \"gyro-major\"\nsample_rate_hz = {fs:?}\nquantity = \"{quantity}\"\nunit = \"{unit}\"\n"
    );
    for g in 0..channels.len() {
        m.push_str(&format!("\n[[gyro]]\nname = \"g{g}\"\nrotation_hz = 0.0\n"));
    }
    std::fs::write(dir.path().join("manifest.toml"), m).unwrap();
    Rec { dir }
}

fn spinoff(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `allan.csv` rows: (gyro, tau_s, terms, dev, lo, hi), in °/h.
fn read_csv(path: &Path) -> Vec<(String, f64, usize, f64, f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "gyro_name,kind,tau_s,terms,adev_deg_h,adev_lo_deg_h,adev_hi_deg_h,edf,noise_alpha,noise_alpha_identified"
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
                f[4].parse().unwrap(),
                f[5].parse().unwrap(),
                f[6].parse().unwrap(),
            )
        })
        .collect()
}

// ---------------------------------------------------------------- allantools

const PEER: &str = r#"
import sys, json, math
import numpy as np
import allantools as at
from allantools import ci
spec = json.load(sys.stdin)
real_stdout, sys.stdout = sys.stdout, sys.stderr   # allantools prints warnings
out = {}
for case in spec:
    y = np.load(case["path"]).astype(np.float64)
    rate, dt = case["rate"], case["data_type"]
    phase = at.frequency2phase(y, rate) if dt == "freq" else y
    res = {}
    for kind, taus, want_ci in case["runs"]:
        f = {"oadev": at.oadev, "adev": at.adev, "mdev": at.mdev}[kind]
        t, d, e, n = f(y, rate=rate, data_type=dt, taus=taus)
        lo, hi = [], []
        for tau, dev in zip(t, d):
            m = int(round(tau * rate))
            l = h = None
            if want_ci and len(phase[::m]) >= 30:
                try:
                    l, h = ci.confidence_interval_noiseID(phase, dev, m, dev_type=kind, data_type="phase")
                    l, h = float(l), float(h)
                except Exception:
                    l = h = None
            lo.append(l); hi.append(h)
        res[kind + "/" + taus] = {"taus": [float(v) for v in t], "devs": [float(v) for v in d],
                                  "ns": [int(v) for v in n], "lo": lo, "hi": hi}
    out[case["name"]] = res
json.dump(out, real_stdout)
"#;

fn allantools(spec: &serde_json::Value) -> serde_json::Value {
    use std::io::Write;
    let mut child = Command::new("python3")
        .args(["-c", PEER])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3 is needed for the allantools comparison");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(spec.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "allantools is required for this test (pip install numpy allantools){}:\n{}",
        if std::env::var_os("CI").is_some() {
            " and CI must install it (.ci/run)"
        } else {
            ""
        },
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn save_1d(path: &Path, v: &[f64]) {
    let mut f = std::fs::File::create(path).unwrap();
    let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    write_array(&mut f, Dtype::F64, &[v.len()], &b).unwrap();
}

/// The same series through `spinoff allan` and through allantools: every τ
/// both report agrees to 1e-9 relative; the 1σ intervals to 1 % where
/// allantools could identify the noise (the same method: lag-1 ACF noise
/// ID, Greenhall EDF, χ² interval).
#[test]
fn spinoff_allan_agrees_with_allantools() {
    let n = 20_000;
    let mut r = rng(1);
    // nbs14 as a rate (rad/s at 1 Hz), a random-walk angle (white rate,
    // i.e. ARW: the phase analogue), a random-walk rate (RRW: the frequency
    // analogue), white angle (white phase), each its own recording.
    let rw_angle: Vec<f64> = gauss(&mut r, n)
        .iter()
        .scan(0.0, |s, v| {
            *s += 1e-4 * v;
            Some(*s)
        })
        .collect();
    let rw_rate: Vec<f64> = gauss(&mut r, n)
        .iter()
        .scan(0.0, |s, v| {
            *s += 1e-6 * v;
            Some(*s + 1e-3)
        })
        .collect();
    let white_angle: Vec<f64> = gauss(&mut r, n).iter().map(|v| 1e-6 * v).collect();
    let cases: Vec<(&str, Vec<f64>, &str, f64)> = vec![
        ("nbs14", nbs14_1000(), "rate", 1.0),
        ("rw_angle", rw_angle, "angle", 100.0),
        ("rw_rate", rw_rate, "rate", 10.0),
        ("white_angle", white_angle, "angle", 50.0),
    ];
    let runs: Vec<(Kind, Taus, bool)> = vec![
        (Kind::Oadev, Taus::Octave, true),
        (Kind::Oadev, Taus::Decade, true),
        (Kind::Adev, Taus::Octave, true),
        (Kind::Mdev, Taus::Octave, true),
        (Kind::Mdev, Taus::Decade, false),
        (Kind::Oadev, Taus::All, false),
        (Kind::Adev, Taus::All, false),
    ];
    let tname = |t: Taus| match t {
        Taus::Octave => "octave",
        Taus::Decade => "decade",
        Taus::All => "all",
    };
    let mut recs = Vec::new();
    let mut spec = Vec::new();
    for (name, data, quantity, fs) in &cases {
        let rec = recording(std::slice::from_ref(data), Dtype::F64, *fs, quantity, "rad");
        let p = rec.path("series.npy");
        save_1d(&p, data);
        spec.push(serde_json::json!({
            "name": name, "path": p, "rate": fs,
            "data_type": if *quantity == "rate" { "freq" } else { "phase" },
            "runs": runs.iter().map(|(k, t, c)| serde_json::json!([k.name(), tname(*t), c])).collect::<Vec<_>>(),
        }));
        recs.push(rec);
    }
    let peer = allantools(&serde_json::Value::Array(spec));
    let (mut devs, mut cis, mut worst_dev, mut worst_ci) = (0usize, 0usize, 0f64, 0f64);
    for ((name, _, _, _), rec) in cases.iter().zip(&recs) {
        for (kind, taus, _) in &runs {
            let out = rec.path(&format!("out-{}-{}", kind.name(), tname(*taus)));
            let (code, _, err) = spinoff(&[
                "--quiet",
                "allan",
                rec.manifest().to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--kind",
                kind.name(),
                "--taus",
                tname(*taus),
                "--no-plot",
            ]);
            assert_eq!(code, 0, "{name} {kind:?} {taus:?}: {err}");
            let ours = read_csv(&out.join("allan.csv"));
            let theirs = &peer[name][format!("{}/{}", kind.name(), tname(*taus))];
            let t_taus = theirs["taus"].as_array().unwrap();
            let mut common = 0;
            for (j, t) in t_taus.iter().enumerate() {
                let t = t.as_f64().unwrap();
                let Some(o) = ours.iter().find(|o| ((o.1 - t) / t).abs() < 1e-12) else {
                    continue;
                };
                common += 1;
                let want = theirs["devs"][j].as_f64().unwrap() * RAD_S_TO_DEG_H;
                assert_eq!(
                    o.2 as u64,
                    theirs["ns"][j].as_u64().unwrap(),
                    "{name} terms at τ={t}"
                );
                let rel = ((o.3 - want) / want).abs();
                worst_dev = worst_dev.max(rel);
                // Both sum the same terms in f64 (in another order, and ours
                // from a phase referred to sample 0, theirs from the raw
                // values): ~1e-13 apart; 1e-9 is the issue's requirement.
                assert!(
                    rel < 1e-9,
                    "{name} {kind:?} {taus:?} τ={t}: {} vs {want} ({rel:e})",
                    o.3
                );
                devs += 1;
                if let (Some(lo), Some(hi)) = (theirs["lo"][j].as_f64(), theirs["hi"][j].as_f64()) {
                    for (got, want) in [(o.4, lo * RAD_S_TO_DEG_H), (o.5, hi * RAD_S_TO_DEG_H)] {
                        let rel = ((got - want) / want).abs();
                        worst_ci = worst_ci.max(rel);
                        // Same EDF algorithm and χ² quantiles (ours to 1e-10):
                        // the issue asks 1 %.
                        assert!(rel < 0.01, "{name} {kind:?} τ={t}: CI {got} vs {want}");
                    }
                    cis += 1;
                }
            }
            // allantools drops points with a single term; we keep them.
            let ours_multi = ours.iter().filter(|o| o.2 >= 2).count();
            assert!(
                common >= ours_multi && common > 0,
                "{name} {kind:?} {taus:?}: {common} common of {ours_multi}"
            );
        }
    }
    eprintln!(
        "allantools agreement: {devs} deviations, worst {worst_dev:.2e} relative; {cis} intervals, worst {worst_ci:.2e}"
    );
    assert!(
        devs > 1000 && cis > 50,
        "compared {devs} deviations and {cis} intervals"
    );
}

// ---------------------------------------------------------------- all-τ FFT

/// The O(N log² N) all-τ path against the direct O(N·M) sum on 10⁵ samples.
/// Tolerance per τ: the path's own stated bound on σ² (see `allan::fft`),
/// plus the direct sum's rounding, ≤ (L/8 + 4)·ε relative for L positive
/// terms in eight lanes; halved for σ = √σ². Points the path summed
/// directly must agree exactly with the direct sum over the same
/// (detrended) phase.
#[test]
fn all_tau_fft_matches_the_direct_sum() {
    let n = 100_000;
    let mut r = rng(2);
    let white_rate: Vec<f64> = gauss(&mut r, n).iter().map(|v| 1e-3 * v).collect();
    let white_phase: Vec<f64> = gauss(&mut r, n).iter().map(|v| 1e-7 * v + 3.0).collect();
    let mut via_fft = 0;
    for (name, x) in [
        (
            "white rate",
            allan::series::frequency_to_phase(&white_rate, 0.01),
        ),
        ("white phase", white_phase),
    ] {
        let c = allan::curve(&x, 0.01, Kind::Oadev, Taus::All).unwrap();
        assert_eq!(c.points.len(), (x.len() - 1) / 2);
        // The path works on the detrended phase (same σ in exact arithmetic).
        let x = allan::fft::detrend_linear(&x);
        let bad: Vec<String> = c
            .points
            .iter()
            .filter_map(|p| {
                let l = p.terms;
                let direct = allan::octave::overlapping(&x, p.m, l);
                let tau = p.tau_s;
                let want = (direct / (2.0 * tau * tau * l as f64)).sqrt();
                if p.rel_err_bound == 0.0 {
                    return (p.dev != want)
                        .then(|| format!("m={} direct: {} vs {want}", p.m, p.dev));
                }
                let tol = 0.5 * (p.rel_err_bound + (l as f64 / 8.0 + 4.0) * f64::EPSILON);
                let rel = ((p.dev - want) / want).abs();
                (rel > tol).then(|| format!("m={}: rel {rel:e} > {tol:e}", p.m))
            })
            .take(5)
            .collect();
        assert!(bad.is_empty(), "{name}: {bad:?}");
        let fft_points = c.points.iter().filter(|p| p.rel_err_bound > 0.0).count();
        let worst = c.points.iter().map(|p| p.rel_err_bound).fold(0.0, f64::max);
        eprintln!(
            "{name}: {fft_points} of {} τ from the FFT path, bound ≤ {worst:.1e}",
            c.points.len()
        );
        via_fft += fft_points;
    }
    // The test means something only if the FFT path did most of the work.
    assert!(
        via_fft > 50_000,
        "only {via_fft} points came from the FFT path"
    );
}

// ---------------------------------------------------------------- coefficients

/// Known sensor noise (IEEE 952 conventions, see `allan::fit`) at `fs`:
/// white rate of density N (°/√h), flicker rate of bias instability B
/// (°/h; Kasdin's 1/f filter driven by white noise of variance B², which
/// gives S = B²/(π f) one-sided, σ_floor = 0.664·B), random-walk rate K
/// (°/h/√h). Returns the rate in °/h.
fn sensor(n_arw: f64, b: f64, k: f64, hours: f64, fs: f64, stream: u64) -> Vec<f64> {
    let len = (hours * 3600.0 * fs) as usize;
    let dt = 1.0 / fs;
    let mut r = rng(stream);
    let mut y = vec![0.0; len];
    if n_arw > 0.0 {
        // N in °/h·√s = 60·N(°/√h); a mean over dt has σ = N/√dt.
        let s = 60.0 * n_arw / dt.sqrt();
        for (v, g) in y.iter_mut().zip(gauss(&mut r, len)) {
            *v += s * g;
        }
    }
    if b > 0.0 {
        for (v, f) in y.iter_mut().zip(flicker(&mut r, len, b)) {
            *v += f;
        }
    }
    if k > 0.0 {
        // K in °/h/√s = K(°/h/√h)/60; increments of σ K·√dt.
        let s = k / 60.0 * dt.sqrt();
        let mut w = 0.0;
        for (v, g) in y.iter_mut().zip(gauss(&mut r, len)) {
            w += s * g;
            *v += w;
        }
    }
    y
}

/// Kasdin–Walter 1/f noise: white noise of σ `sigma` through h₀ = 1,
/// h_k = h_{k−1}(k − ½)/k, by FFT convolution.
fn flicker(r: &mut ChaCha20Rng, len: usize, sigma: f64) -> Vec<f64> {
    use rustfft::FftPlanner;
    use rustfft::num_complex::Complex64;
    let p = (2 * len).next_power_of_two();
    let mut h = vec![Complex64::new(0.0, 0.0); p];
    let mut hk = 1.0;
    for (k, slot) in h.iter_mut().enumerate().take(len) {
        if k > 0 {
            hk *= (k as f64 - 0.5) / k as f64;
        }
        *slot = Complex64::new(hk, 0.0);
    }
    let mut w: Vec<Complex64> = gauss(r, len)
        .into_iter()
        .map(|g| Complex64::new(sigma * g, 0.0))
        .collect();
    w.resize(p, Complex64::new(0.0, 0.0));
    let mut planner = FftPlanner::new();
    let fwd = planner.plan_fft_forward(p);
    fwd.process(&mut h);
    fwd.process(&mut w);
    for (a, b) in w.iter_mut().zip(&h) {
        *a *= b;
    }
    planner.plan_fft_inverse(p).process(&mut w);
    w[..len].iter().map(|c| c.re / p as f64).collect()
}

/// Simulated static gyros with known N, B, K (each alone, then together),
/// 1 h to 10 h at 10 and 100 Hz, through `spinoff allan` (rate input in °/h is
/// not a manifest unit, so the channels are stored in rad/s). The issue's
/// tolerances are 10 % for N and K and 20 % for B; the statistical 1σ of
/// the fitted values here, from the points' EDF, is ~1 % for N (10⁴–10⁵
/// EDF below 1 s), ~3 % for K alone and ~5 % for K and B together (edf
/// 30–300 over the decade or two where each dominates), so those
/// tolerances sit at 2–3σ or more, on one fixed seed.
#[test]
fn ieee952_coefficients_are_recovered_from_simulated_sensors() {
    // (N °/√h, B °/h, K °/h/√h, hours, fs): together, at 100 Hz so that
    // each term has a decade or more to itself (N 0.01–0.8 s, B 0.8–18 s,
    // K beyond).
    let cases = [
        (0.01, 0.0, 0.0, 1.0, 10.0),
        (0.0, 0.5, 0.0, 10.0, 10.0),
        (0.0, 0.0, 1.0, 1.0, 10.0),
        (0.005, 0.5, 8.0, 10.0, 100.0),
    ];
    let mut report = Vec::new();
    for (i, &(n, b, k, hours, fs)) in cases.iter().enumerate() {
        let y: Vec<f64> = sensor(n, b, k, hours, fs, 10 + i as u64)
            .iter()
            .map(|v| v / RAD_S_TO_DEG_H)
            .collect();
        let rec = recording(&[y], Dtype::F64, fs, "rate", "rad");
        let r = spinoff::recording::Recording::open(&rec.manifest()).unwrap();
        let g = &allan::of_recording(&r, Kind::Oadev, Taus::Octave).unwrap()[0];
        let c = &g.coefficients;
        let mut check = |what: &str, got: Option<allan::fit::Coefficient>, want: f64, tol: f64| {
            if want == 0.0 {
                return;
            }
            let got = got.unwrap_or_else(|| panic!("case {i}: {what} not found: {c:?}"));
            let rel = (got.value - want) / want;
            report.push(format!(
                "case {i} {what}: {:.4} vs {want} ({:+.1} %)",
                got.value,
                100.0 * rel
            ));
            eprintln!("{}", report.last().unwrap());
            assert!(
                rel.abs() < tol,
                "case {i}: {what} = {} vs {want} ({:+.1} %): {c:?}",
                got.value,
                100.0 * rel
            );
        };
        check("N", c.arw_deg_rth, n, 0.10);
        check("B", c.bias_instability_deg_h, b, 0.20);
        check("K", c.rrw_deg_h_rth, k, 0.10);
    }
    assert_eq!(report.len(), 6);
}

// ---------------------------------------------------------------- bad input

#[test]
fn bad_input_is_refused_clearly() {
    // Too short: two angle samples give two phase points, no τ at all.
    let rec = recording(&[vec![0.0, 1.0]], Dtype::F64, 1.0, "angle", "rad");
    let out = rec.path("out");
    let (code, _, err) = spinoff(&[
        "allan",
        rec.manifest().to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("data.npy")
            && err.contains("gyro `g0`")
            && err.contains("too short for a single τ"),
        "{err}"
    );
    assert!(!out.exists());

    // NaN samples: refused, naming the first and the count.
    let mut y = vec![0.5; 1000];
    y[123] = f64::NAN;
    y[700] = f64::NAN;
    let rec = recording(&[vec![0.1; 1000], y], Dtype::F32, 10.0, "rate", "deg");
    let out = rec.path("out");
    let (code, _, err) = spinoff(&[
        "allan",
        rec.manifest().to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("gyro `g1`") && err.contains("2 non-finite sample(s), the first at index 123"),
        "{err}"
    );
    assert!(!out.exists(), "nothing half-written");

    // An unknown kind is a usage error naming the choices.
    let (code, _, err) = spinoff(&[
        "allan",
        rec.manifest().to_str().unwrap(),
        "-o",
        "x",
        "--kind",
        "hdev",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("invalid value 'hdev'") && err.contains("oadev"),
        "{err}"
    );

    // A static gyro is fine for `allan` but `process` refuses it by name.
    let rec = recording(&[vec![0.1; 1000]], Dtype::F32, 10.0, "rate", "deg");
    let (code, _, err) = spinoff(&[
        "process",
        rec.manifest().to_str().unwrap(),
        "-o",
        rec.path("p").to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("manifest.toml") && err.contains("gyro `g0`") && err.contains("spinoff allan"),
        "{err}"
    );
    let (code, _, err) = spinoff(&[
        "--quiet",
        "allan",
        rec.manifest().to_str().unwrap(),
        "-o",
        rec.path("a").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for f in ["allan.csv", "allan.json", "allan.svg"] {
        assert!(rec.path("a").join(f).is_file(), "{f}");
    }
}

// ---------------------------------------------------------------- process

/// `spinoff process` writes `allan.csv`: the Allan deviation of each
/// gyro's per-revolution series with τ0 = one period. Checked at τ0 against
/// the two-sample formula applied by hand to `revolutions.csv`:
/// σ²(τ0) = Σ (y[k+1] − y[k])² / (2 (n − 1)).
#[test]
fn process_writes_the_allan_deviation_of_its_per_revolution_series() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let (code, _, err) = spinoff(&[
        "--quiet",
        "simulate",
        "patent-example",
        "-o",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let out = dir.path().join("res");
    let (code, _, err) = spinoff(&[
        "--quiet",
        "process",
        rec.join("manifest.toml").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert_eq!(code, 0, "{err}");
    let revs = std::fs::read_to_string(out.join("revolutions.csv")).unwrap();
    let mut lines = revs.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (gn, cz, ok, done) = (
        col("gyro_name"),
        col("tilt_z_urad"),
        col("valid"),
        col("complete"),
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let allan_csv = std::fs::read_to_string(out.join("allan.csv")).unwrap();
    assert!(allan_csv.starts_with(allan::revolutions::HEADER));
    let mut checked = 0;
    let names: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r[gn].clone()).collect();
        v.dedup();
        v
    };
    for name in names {
        let y: Vec<f64> = rows
            .iter()
            .filter(|r| r[gn] == name && r[ok] == "1" && r[done] == "1")
            .map(|r| r[cz].parse().unwrap())
            .collect();
        let n = y.len();
        let s: f64 = y.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
        let want = (s / (2.0 * (n - 1) as f64)).sqrt();
        let row: Vec<&str> = allan_csv
            .lines()
            .find(|l| l.starts_with(&format!("gyro,{name},tilt_z_urad,")))
            .unwrap_or_else(|| panic!("no tilt_z_urad row for {name}"))
            .split(',')
            .collect();
        assert_eq!(row[3].parse::<usize>().unwrap(), n, "{name}: revolutions");
        let got: f64 = row[6].parse().unwrap();
        // Same differences in another order (through the phase x = Σ y τ0
        // and its second differences): a few ε of |x|/|Δy| ≤ 1e-10.
        assert!(
            ((got - want) / want).abs() < 1e-9,
            "{name}: {got} vs {want}"
        );
        for series in [
            "rate_offset_deg_h",
            "tilt_x_urad",
            "frame_rate_x_deg_h",
            "frame_rate_z_deg_h",
        ] {
            assert!(
                allan_csv.contains(&format!("gyro,{name},{series},")),
                "{name} {series}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 2, "{checked} gyros");
    assert!(allan_csv.contains(",omega_x_deg_h,"), "pair rows");
}
