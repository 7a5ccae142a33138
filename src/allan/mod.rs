//! Allan deviation of gyro rates (IEEE Std 952 / 1554, NIST SP 1065).
//!
//! A channel becomes a phase series x (rad, [`series`]); every estimator
//! is a finite difference of x at an averaging factor m, τ = m·τ0:
//!
//! | [`Kind`] | estimator | τ set | cost |
//! |---|---|---|---|
//! | `oadev` | overlapping Allan (SP 1065 eq 11) | octave, decade | O(N) per τ ([`octave`]) |
//! | `oadev` | same | all | O(N log² N) for all τ ([`fft`]) |
//! | `adev` | non-overlapping (eq 7) | any | O(N/m) per τ |
//! | `mdev` | modified (eq 14) | octave, decade (all: O(N) per τ) | O(N) per τ, running prefix sum |
//!
//! Each point carries its number of terms and a 1σ confidence interval
//! from Greenhall's EDF with lag-1 autocorrelation noise identification
//! ([`edf`]); [`fit`] reads the IEEE 952 coefficients off the curve.
//! Gyros and τ are computed in parallel. Memory: one f64 phase series per
//! gyro being worked on (8 bytes × N per rayon worker), plus the output —
//! the recording itself stays in its memory map.

pub mod bench;
pub mod edf;
pub mod fft;
pub mod fit;
pub mod octave;
pub mod output;
pub mod revolutions;
pub mod series;

use rayon::prelude::*;
use serde::Serialize;

/// Which deviation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Overlapping Allan deviation (the default; IEEE 952's curve).
    Oadev,
    /// Non-overlapping Allan deviation.
    Adev,
    /// Modified Allan deviation.
    Mdev,
}

impl Kind {
    /// The name written in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Oadev => "oadev",
            Kind::Adev => "adev",
            Kind::Mdev => "mdev",
        }
    }

    fn estimator(self) -> edf::Estimator {
        edf::Estimator {
            overlapping: self != Kind::Adev,
            modified: self == Kind::Mdev,
        }
    }
}

/// Which averaging factors m (τ = m·τ0), as allantools and Stable32 name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Taus {
    /// m = 1, 2, 4, 8, …
    Octave,
    /// m = 1, 2, 4, 10, 20, 40, 100, …
    Decade,
    /// Every m with at least one term.
    All,
}

/// One τ of a curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Point {
    /// Averaging factor m.
    pub m: usize,
    /// τ = m·τ0, s.
    pub tau_s: f64,
    /// Number of terms in the estimator's sum.
    pub terms: usize,
    /// The deviation, in the series' unit per second (rad/s for a gyro).
    pub dev: f64,
    /// The 1σ confidence interval and its EDF.
    pub ci: edf::Interval,
    /// Bound on the relative error of `dev²` from the FFT path (0: summed directly).
    pub rel_err_bound: f64,
}

/// A deviation at a set of τ.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Curve {
    /// The estimator.
    pub kind: Kind,
    /// The sample interval τ0, s.
    pub tau0_s: f64,
    /// Phase points the curve was computed from.
    pub phase_points: usize,
    /// One point per τ, increasing.
    pub points: Vec<Point>,
}

/// A series too short for a single τ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooShort {
    /// Phase points available.
    pub phase_points: usize,
    /// Phase points the estimator needs at m = 1.
    pub needed: usize,
}

impl std::fmt::Display for TooShort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} phase points: too short for a single τ (the estimator needs at least {})",
            self.phase_points, self.needed
        )
    }
}

/// The averaging factors of `taus` that give `kind` at least one term over
/// `n` phase points (allantools' `tau_generator` lists, then filtered).
pub fn factors(taus: Taus, n: usize, kind: Kind) -> Vec<usize> {
    let mut ms: Vec<usize> = match taus {
        Taus::Octave => (0..usize::BITS)
            .map(|k| 1usize << k)
            .take_while(|&m| m < n)
            .collect(),
        Taus::Decade => {
            let mut v = Vec::new();
            let mut p = 1usize;
            while p < n {
                v.extend([p, 2 * p, 4 * p]);
                p = p.saturating_mul(10);
            }
            v
        }
        Taus::All => (1..n).collect(),
    };
    ms.retain(|&m| octave::terms(kind, n, m) >= 1);
    ms
}

/// The `kind` deviation of phase `x` (sampled every `tau0_s`) at `taus`.
pub fn curve(x: &[f64], tau0_s: f64, kind: Kind, taus: Taus) -> Result<Curve, TooShort> {
    let n = x.len();
    let ms = factors(taus, n, kind);
    if ms.is_empty() {
        return Err(TooShort {
            phase_points: n,
            needed: 3,
        });
    }
    let (sums, bounds): (Vec<f64>, Vec<f64>) = if kind == Kind::Oadev && taus == Taus::All {
        let m_max = *ms.last().expect("non-empty");
        fft::overlapping_all(x, m_max)
    } else if kind == Kind::Oadev {
        // Blocked over the index range (cache reuse across m), in parallel
        // over a few large chunks of it.
        let chunks = (rayon::current_num_threads() * 2).max(1);
        let len = n.div_ceil(chunks).max(1 << 16);
        let parts: Vec<Vec<f64>> = (0..n.div_ceil(len))
            .into_par_iter()
            .map(|c| octave::overlapping_many(x, &ms, c * len, ((c + 1) * len).min(n)))
            .collect();
        let mut sums = vec![0.0; ms.len()];
        for p in parts {
            for (s, v) in sums.iter_mut().zip(p) {
                *s += v;
            }
        }
        (sums, vec![0.0; ms.len()])
    } else {
        ms.par_iter()
            .map(|&m| (octave::sum_of_squares(kind, x, m), 0.0))
            .unzip()
    };
    let alphas: Vec<Option<i32>> = ms.par_iter().map(|&m| edf::noise_alpha(x, m)).collect();
    Ok(assemble(kind, tau0_s, n, &ms, &sums, &bounds, alphas))
}

/// Why [`curve_f32_angle`] gave no curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum F32AngleRefusal {
    /// Too few samples for a single τ (or `Taus::All`, which this path
    /// does not serve).
    TooShort(TooShort),
    /// NaN or ±∞ samples: no deviation across a gap.
    NonFinite(series::NonFinite),
}

/// The overlapping Allan deviation at octave or decade τ straight from an
/// f32 angle channel in its memory map (no phase series is built: the
/// second differences of f32 values are exact in f64): `scale` converts a
/// sample to rad. Memory beyond the output: the decimated series of the
/// noise identification (≤ [`edf::NOISE_ID_MAX_POINTS`] f64 per τ). Same
/// result as [`curve`] on the phase x[i] = (r[i] − r[0])·scale up to that
/// phase's rounding.
///
/// The samples are read once for the sums before anything checks them: a
/// NaN or ±∞ sample makes the m = 1 sum (which every sample enters) NaN or
/// +∞, while finite f32 samples cannot (|term| ≤ (4·f32::MAX)², times N,
/// is far below f64::MAX); only then are they scanned, for the message.
pub fn curve_f32_angle(
    r: &[f32],
    scale: f64,
    tau0_s: f64,
    taus: Taus,
) -> Result<Curve, F32AngleRefusal> {
    let kind = Kind::Oadev;
    let n = r.len();
    let ms = factors(taus, n, kind);
    if ms.is_empty() || taus == Taus::All {
        return Err(F32AngleRefusal::TooShort(TooShort {
            phase_points: n,
            needed: 3,
        }));
    }
    let chunks = (rayon::current_num_threads() * 2).max(1);
    let len = n.div_ceil(chunks).max(1 << 16);
    let parts: Vec<Vec<f64>> = (0..n.div_ceil(len))
        .into_par_iter()
        .map(|c| octave::overlapping_many_f32(r, &ms, c * len, ((c + 1) * len).min(n)))
        .collect();
    let mut sums = vec![0.0; ms.len()];
    for p in parts {
        for (s, v) in sums.iter_mut().zip(p) {
            *s += v;
        }
    }
    // ms[0] = 1 (every factor list starts there), whose terms hold every sample.
    if !sums[0].is_finite()
        && let Some(first) = r.iter().position(|v| !v.is_finite())
    {
        let count = r.iter().filter(|v| !v.is_finite()).count();
        return Err(F32AngleRefusal::NonFinite(series::NonFinite {
            first,
            count,
        }));
    }
    for s in &mut sums {
        *s *= scale * scale;
    }
    let alphas = f32_noise_alphas(r, scale, &ms);
    Ok(assemble(
        kind,
        tau0_s,
        n,
        &ms,
        &sums,
        &vec![0.0; ms.len()],
        alphas,
    ))
}

/// [`edf::noise_alpha`] at each factor of `ms` of the phase
/// x[i] = (r[i] − r[0])·scale, reading the f32 samples. The decimated
/// series x[::m] (its first [`edf::NOISE_ID_MAX_POINTS`]) is built for the
/// factors up to the first whose decimation is complete, each from the
/// even points of the previous one where m/2 came before (x[::m][j] =
/// x[::m/2][2j]: at octave τ only the second half of each is read from the
/// recording, one cache line per point at m ≥ 16); the larger factors that
/// are multiples of that last one read every (m/m₀)-th point of its series
/// instead of striding over the whole recording again. Same values as
/// gathering each.
fn f32_noise_alphas(r: &[f32], scale: f64, ms: &[usize]) -> Vec<Option<i32>> {
    let n = r.len();
    let r0 = r[0] as f64;
    let cap = edf::NOISE_ID_MAX_POINTS;
    let mut built: Vec<(usize, Vec<f64>)> = Vec::new();
    for &m in ms {
        let len = n.div_ceil(m).min(cap);
        let mut v = Vec::with_capacity(len);
        if m % 2 == 0
            && let Some((_, half)) = built.iter().find(|(h, _)| 2 * h == m)
        {
            v.extend(half.iter().step_by(2).take(len));
        }
        v.extend((v.len()..len).map(|j| (r[j * m] as f64 - r0) * scale));
        built.push((m, v));
        if n.div_ceil(m) <= cap {
            break;
        }
    }
    let (base, base_series) = built.last().map(|(m, v)| (*m, v)).expect("ms is not empty");
    let complete = n.div_ceil(base) <= cap;
    ms.par_iter()
        .map(|&m| {
            if let Some((_, v)) = built.iter().find(|(h, _)| *h == m) {
                edf::noise_alpha(v, 1)
            } else if complete && m % base == 0 {
                edf::noise_alpha(base_series, m / base)
            } else {
                let v: Vec<f64> = (0..n.div_ceil(m).min(cap))
                    .map(|j| (r[j * m] as f64 - r0) * scale)
                    .collect();
                edf::noise_alpha(&v, 1)
            }
        })
        .collect()
}

/// Points from the sums of squares, noise identifications and bounds.
fn assemble(
    kind: Kind,
    tau0_s: f64,
    n: usize,
    ms: &[usize],
    sums: &[f64],
    bounds: &[f64],
    alphas: Vec<Option<i32>>,
) -> Curve {
    let est = kind.estimator();
    // Carry the nearest shorter τ's identification to τ that cannot be identified.
    let mut last = 0; // white rate (ARW) when nothing could be identified
    let alphas: Vec<(i32, bool)> = alphas
        .into_iter()
        .map(|a| match a {
            Some(a) => {
                last = a;
                (a, true)
            }
            None => (last, false),
        })
        .collect();
    let points = ms
        .par_iter()
        .zip(sums.par_iter().zip(bounds))
        .zip(&alphas)
        .map(|((&m, (&s, &bound)), &(alpha, identified))| {
            let terms = octave::terms(kind, n, m);
            let tau = m as f64 * tau0_s;
            let var = match kind {
                Kind::Mdev => s / (2.0 * (m as f64).powi(2) * tau * tau * terms as f64),
                _ => s / (2.0 * tau * tau * terms as f64),
            };
            let dev = var.max(0.0).sqrt();
            let edf = edf::edf_greenhall(alpha, 2, m, n, est);
            let (lo, hi) = edf::interval(dev, edf, edf::ONE_SIGMA);
            Point {
                m,
                tau_s: tau,
                terms,
                dev,
                ci: edf::Interval {
                    lo,
                    hi,
                    edf,
                    alpha,
                    alpha_identified: identified,
                },
                rel_err_bound: bound,
            }
        })
        .collect();
    Curve {
        kind,
        tau0_s,
        phase_points: n,
        points,
    }
}

/// The overlapping Allan deviation at octave τ of a frequency-analogue
/// series `y` (one value per `tau0_s`: a per-revolution tilt, frame rate or
/// rate offset), in `y`'s unit.
pub fn of_series(y: &[f64], tau0_s: f64) -> Result<Curve, TooShort> {
    let x = series::frequency_to_phase(y, tau0_s);
    let mut c = curve(&x, tau0_s, Kind::Oadev, Taus::Octave)?;
    // The deviation of a frequency-analogue series is in its own unit:
    // (Δx/τ) with x = Σ y·τ0 is y's unit.
    c.phase_points = x.len();
    Ok(c)
}

/// rad/s → °/h.
pub const RAD_S_TO_DEG_H: f64 = 180.0 / std::f64::consts::PI * 3600.0;

/// One gyro's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GyroAllan {
    /// The gyro's name.
    pub name: String,
    /// Its signed turntable rate (0: static), rotations/s.
    pub rotation_hz: f64,
    /// The requested curve, in rad/s.
    pub curve: Curve,
    /// The IEEE 952 coefficients.
    pub coefficients: fit::Coefficients,
    /// Which curve the coefficients were fitted on (`oadev`, or `adev`
    /// when that was asked for; MDEV has other coefficients).
    pub fitted_on: Kind,
}

/// The `kind` deviation at `taus` of every gyro of `recording`, in
/// parallel; refuses non-finite samples and too-short channels, naming the
/// data file and the gyro.
pub fn of_recording(
    recording: &crate::recording::Recording,
    kind: Kind,
    taus: Taus,
) -> crate::Result<Vec<GyroAllan>> {
    let m = &recording.manifest;
    let fs = m.sample_rate_hz;
    let tau0 = 1.0 / fs;
    (0..recording.gyros())
        .into_par_iter()
        .map(|g| {
            let entry = &m.gyro[g];
            let bad = |reason: String| crate::Error::Allan {
                path: recording.data_path().to_path_buf(),
                reason: format!("gyro `{}`: {reason}", entry.name),
            };
            let channel = recording.channel(g)?;
            let non_finite = |nf: series::NonFinite| {
                bad(format!(
                    "{} non-finite sample(s), the first at index {}: the Allan deviation is not defined across a gap (cut the recording there)",
                    nf.count, nf.first
                ))
            };
            if let Some(r) = series::direct_f32_angle(&channel).filter(|_| kind == Kind::Oadev && taus != Taus::All) {
                let c = curve_f32_angle(r, channel.scale_to_rad, tau0, taus).map_err(|e| match e {
                    F32AngleRefusal::TooShort(t) => bad(t.to_string()),
                    F32AngleRefusal::NonFinite(nf) => non_finite(nf),
                })?;
                return Ok(finish(entry, c, kind, None));
            }
            let x = series::phase_rad(&channel, fs).map_err(non_finite)?;
            let c = curve(&x, tau0, kind, taus).map_err(|e| bad(e.to_string()))?;
            let fitted_on = if kind == Kind::Mdev { Kind::Oadev } else { kind };
            let fit_curve = if fitted_on == kind {
                None
            } else {
                Some(curve(&x, tau0, fitted_on, taus).map_err(|e| bad(e.to_string()))?)
            };
            Ok(finish(entry, c, kind, fit_curve))
        })
        .collect()
}

/// A gyro's result: the IEEE 952 fit on the overlapping (or the asked
/// non-overlapping) curve.
fn finish(
    entry: &crate::manifest::GyroEntry,
    c: Curve,
    kind: Kind,
    fit_curve: Option<Curve>,
) -> GyroAllan {
    let fitted_on = if kind == Kind::Mdev {
        Kind::Oadev
    } else {
        kind
    };
    // The fit needs the curve's shape, not every τ of `all`: at most 24
    // points per decade (the first τ of each 1/24-decade bin).
    let mut last_bin = i64::MIN;
    let pts: Vec<(f64, f64, f64)> = fit_curve
        .as_ref()
        .unwrap_or(&c)
        .points
        .iter()
        .filter(|p| {
            let bin = (24.0 * (p.m as f64).log10()).floor() as i64;
            let keep = bin != last_bin;
            last_bin = bin;
            keep
        })
        .map(|p| (p.tau_s, p.dev * RAD_S_TO_DEG_H, p.ci.edf))
        .collect();
    GyroAllan {
        name: entry.name.clone(),
        rotation_hz: entry.rotation_hz,
        coefficients: fit::fit(&pts),
        curve: c,
        fitted_on,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 path checks its samples only when the m = 1 sum is not
    /// finite: a NaN, a +∞ or a −∞ anywhere (first sample, middle, last)
    /// is found and counted, at octave and decade τ.
    #[test]
    fn f32_angle_path_refuses_non_finite_samples() {
        let clean: Vec<f32> = (0..5000).map(|i| (i as f32 * 0.37).sin()).collect();
        for (bad, at) in [
            (f32::NAN, vec![0]),
            (f32::INFINITY, vec![2500, 4000]),
            (f32::NEG_INFINITY, vec![4999]),
        ] {
            let mut r = clean.clone();
            for &i in &at {
                r[i] = bad;
            }
            for taus in [Taus::Octave, Taus::Decade] {
                assert_eq!(
                    curve_f32_angle(&r, 1.0, 0.01, taus),
                    Err(F32AngleRefusal::NonFinite(series::NonFinite {
                        first: at[0],
                        count: at.len()
                    })),
                    "{bad} at {at:?}, {taus:?}"
                );
            }
        }
        assert!(curve_f32_angle(&clean, 1.0, 0.01, Taus::Octave).is_ok());
    }

    /// The f32 path reads the samples; the phase path rounds
    /// x = (r − r0)·scale once per sample (|x| ≤ 3 rad here, steps ~1e-3):
    /// relative ε·|x|/|Δ²x| ≈ 2e-16·3/1e-3 ≈ 1e-12 per term; 1e-9 leaves
    /// a wide margin and still catches any wrong term or factor.
    #[test]
    fn f32_angle_path_matches_the_phase_path() {
        let mut s = 99u64;
        let mut acc = 0.5f64;
        let r: Vec<f32> = (0..300_000)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                acc += ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-3;
                acc as f32
            })
            .collect();
        let scale = 1f64.to_radians();
        let x: Vec<f64> = r
            .iter()
            .map(|&v| (v as f64 - r[0] as f64) * scale)
            .collect();
        for taus in [Taus::Octave, Taus::Decade] {
            let a = curve_f32_angle(&r, scale, 0.01, taus).unwrap();
            let b = curve(&x, 0.01, Kind::Oadev, taus).unwrap();
            assert_eq!(a.points.len(), b.points.len());
            for (p, q) in a.points.iter().zip(&b.points) {
                assert_eq!((p.m, p.terms, p.ci.alpha), (q.m, q.terms, q.ci.alpha));
                assert!(
                    ((p.dev - q.dev) / q.dev).abs() < 1e-9,
                    "m={}: {} vs {}",
                    p.m,
                    p.dev,
                    q.dev
                );
            }
        }
    }
}
