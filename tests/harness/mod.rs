//! The one harness for "fast path against the reference", used by the cpu
//! and gpu tests alike: one generator of cases (layouts, dtypes, quantities,
//! lags, wraps, misaligned starts, non-finite samples; chunk edges are the
//! GPU tests' option), and one comparison that counts the revolutions it
//! compared, so that a case in which nothing was compared fails.
//!
//! # Tolerances (derivations in `src/backend/cpu/angle32.rs` and `wide.rs`)
//! - Per-revolution tilt (least squares C, S and the four picks): 0.01 µrad
//!   absolute, the target. The f32 kernel's error is relative to y itself
//!   (~2·10⁻⁷·|y|, from the exact wrapped differences), i.e. ~10⁻¹⁰ rad for
//!   the ≤ 300 µrad signals here; the f64 kernel's is ~10⁻¹⁵.
//! - Rate offset: 10⁻⁶ relative, plus an absolute floor for offsets near 0
//!   of 10⁻⁶·(4·A + |D|)/T, A the tilt amplitude and |D| = |ω0|·T the drift
//!   per period: the f32 block sums err by ≲ 7·10⁻⁷ of Σ|θ(t+2h) − θ(t)|,
//!   and those terms are at most 4A + |D|.
//! - Fit residual: 0.01 µrad, like every µrad column (see the backends'
//!   docs for how they keep Σ(y − ŷ)² from cancelling).
//! - Invalid counts: equal; the other statistics only where both are valid.
//! - Frame rate (`frame_rate_*_deg_h = ∓ωr·C`, `±ωr·S`): the tilt's
//!   0.01 µrad times |ωr|, in °/h (at 2 rotations/s: 1e-8 rad · 12.6 rad/s
//!   = 1.3·10⁻⁷ rad/s = 0.026 °/h).
//! - σ columns (`tilt_*_sigma_urad`, `frame_rate_*_sigma_deg_h`): the σ of
//!   revolution k is `√(N²·Var_k)` with `N² = mean_j r_j²/E_j[r²]` over
//!   its pool j (the rows' own and ±[`POOL`] neighbours' residuals r_j, the
//!   ARW model's expected `E_j[r²]` per unit `N²Δt`). As a root mean square
//!   of `r_j/√E_j` it moves by at most `max_j δr_j/√E_j`, so with
//!   δr ≤ 0.01 µrad: `δσ_k ≤ 0.01 µrad·√(Var_k / min_j E_j)` (1.14 × 0.01
//!   µrad for complete revolutions), times the σ's t factor for the pool's
//!   degrees of freedom (the same on both sides: ≤ 1.13, for a lone
//!   revolution), times |ωr| for the frame rate's.
//! - Attitude (the running sum of `rate·T` over the k + 1 revolutions since
//!   the first usable one, bridges included): k + 1 times the frame rate's
//!   tolerance times T. Its σ, `√(sᵀQs)` with `s` the rates' σ·T and `Q`
//!   tridiagonal (1, ρ ≤ 0.3), is a norm: it moves by at most
//!   `√λmax(Q)·‖δs‖ ≤ √(1 + 2ρ)·√(k + 1)·max δs`.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use spinoff::backend::{Backend, CpuBackend, ReferenceBackend};
use spinoff::earth::RAD_S_TO_DEG_H;
use spinoff::manifest::{GyroEntry, Layout, Quantity};
use spinoff::npy::{Dtype, Samples};
use spinoff::plan::Plan;
use spinoff::progress::Progress;
use spinoff::recording::Channel;
use spinoff::solve::{RevolutionRow, gyro_rows};
use spinoff::stats::RevStats;
use spinoff::uncertainty::{self, POOL};

/// The seed of every generated case (RustFFT's `RNG_SEED` idea).
pub const SEED: u64 = 0x5b1d_0ff5_c0de;

/// One generated recording.
#[derive(Clone, Debug)]
pub struct Case {
    pub layout: Layout,
    pub dtype: Dtype,
    pub quantity: Quantity,
    pub wrap: bool,
    pub sample_rate_hz: f64,
    /// Signed rotation rate and phase0 (deg) per gyro.
    pub gyros: Vec<(f64, f64)>,
    pub len: usize,
    /// Elements before the array in its buffer (misaligns the data).
    pub start_offset: usize,
    /// Tilt amplitude, rad.
    pub amplitude: f64,
    /// Rate offset ω0, rad/s.
    pub drift: f64,
    /// Peak angle noise, rad (uniform in ±noise, a seeded hash of gyro and sample).
    pub noise: f64,
    /// Radians per stored unit; `None`: [`Case::default_scale`].
    pub scale: Option<f64>,
    /// Indices (sample, gyro) set to NaN (float dtypes only).
    pub nans: Vec<(usize, usize)>,
    pub seed: u64,
}

impl Case {
    /// A one-gyro f32 wrapped angle case at 100 Hz.
    pub fn new(rotation_hz: f64, len: usize) -> Case {
        Case {
            layout: Layout::GyroMajor,
            dtype: Dtype::F32,
            quantity: Quantity::Angle,
            wrap: true,
            sample_rate_hz: 100.0,
            gyros: vec![(rotation_hz, 17.0)],
            len,
            start_offset: 0,
            amplitude: 120e-6,
            drift: 0.02,
            noise: 2e-6,
            scale: None,
            nans: Vec::new(),
            seed: SEED,
        }
    }

    /// A one-gyro f32 wrapped angle case at `fs` with phase0 (deg).
    pub fn angle(fs: f64, rotation_hz: f64, phase0_deg: f64, len: usize) -> Case {
        Case {
            sample_rate_hz: fs,
            gyros: vec![(rotation_hz, phase0_deg)],
            amplitude: 1e-4,
            drift: 0.05,
            noise: 1e-6,
            ..Case::new(rotation_hz, len)
        }
    }

    /// Radians per stored unit.
    pub fn scale(&self) -> f64 {
        self.scale.unwrap_or_else(|| self.default_scale())
    }

    /// A unit in which the case's angles fit the dtype.
    pub fn default_scale(&self) -> f64 {
        // An unwrapped angle stored as counts must fit its integer type.
        let excursion = 0.4
            + 0.37 * self.gyros.len() as f64
            + self.drift.abs() * self.len as f64 / self.sample_rate_hz
            + 0.01;
        let span = if self.wrap {
            std::f64::consts::PI + 0.01
        } else {
            excursion
        };
        match (self.dtype, self.quantity) {
            (Dtype::F32 | Dtype::F64, _) => 1.0,
            (Dtype::I16, Quantity::Angle) => 1.2e-4f64.max(span / 32000.0),
            (Dtype::I32, Quantity::Angle) => 3.0e-9f64.max(span / 2.0e9),
            (Dtype::I16, Quantity::Rate) => 2e-5f64.max((self.drift.abs() + 0.1) / 30000.0),
            (Dtype::I32, Quantity::Rate) => 1e-9,
            (Dtype::I16, Quantity::DeltaAngle) => {
                2e-7f64.max((self.drift.abs() + 0.1) / self.sample_rate_hz / 30000.0)
            }
            (Dtype::I32, Quantity::DeltaAngle) => {
                1e-11f64.max((self.drift.abs() + 0.1) / self.sample_rate_hz / 2.0e9)
            }
        }
    }

    /// Uniform noise in [−1, 1) for gyro g at sample i: a seeded hash, so
    /// that θ is a pure function and a large case needs no noise array.
    fn unit_noise(&self, g: usize, i: usize) -> f64 {
        let mut z = self.seed ^ ((g as u64) << 48) ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    /// θ (rad) of gyro g at sample i: an offset, the tilt through the
    /// rotation, an even harmonic D cancels, the drift and noise.
    fn theta(&self, g: usize, i: usize) -> f64 {
        let (f, phase0) = self.gyros[g];
        let t = i as f64 / self.sample_rate_hz;
        let phi = std::f64::consts::TAU * f * t + phase0.to_radians();
        let (z, x) = (
            self.amplitude * (1.0 + 0.1 * g as f64),
            -0.6 * self.amplitude,
        );
        let tilt = z * phi.cos() + x * phi.sin() + 0.3 * self.amplitude * (2.0 * phi).cos();
        0.4 + g as f64 * 0.37 + tilt + self.drift * t + self.noise * self.unit_noise(g, i)
    }

    /// The stored value of gyro g at sample i (f64, before the dtype's cast).
    fn stored(&self, g: usize, i: usize) -> f64 {
        let fs = self.sample_rate_hz;
        let v = match self.quantity {
            Quantity::Angle => {
                let a = self.theta(g, i);
                if self.wrap {
                    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI
                } else {
                    a
                }
            }
            // A finite-difference rate: the signal's shape does not matter
            // for the comparison, only that both backends see the same numbers.
            Quantity::Rate => {
                let next = if i + 1 < self.len {
                    self.theta(g, i + 1)
                } else {
                    self.theta(g, i) + self.drift / fs
                };
                (next - self.theta(g, i)) * fs
            }
            Quantity::DeltaAngle if i == 0 => 0.0,
            Quantity::DeltaAngle => self.theta(g, i) - self.theta(g, i - 1),
        };
        v / self.scale()
    }

    /// Where sample i of gyro g sits in the buffer.
    fn index(&self, i: usize, g: usize) -> usize {
        self.start_offset
            + match self.layout {
                Layout::GyroMajor => g * self.len + i,
                Layout::SampleMajor => i * self.gyros.len() + g,
            }
    }
}

/// A case's array in its dtype and layout, with `start_offset` elements before it.
pub enum Buffer {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    I16(Vec<i16>),
}

impl Buffer {
    pub fn build(case: &Case) -> Buffer {
        fn fill<T: Copy + Default>(case: &Case, cast: impl Fn(f64) -> T, nan: Option<T>) -> Vec<T> {
            let mut v = vec![T::default(); case.start_offset + case.gyros.len() * case.len];
            for g in 0..case.gyros.len() {
                for i in 0..case.len {
                    v[case.index(i, g)] = cast(case.stored(g, i));
                }
            }
            if let Some(nan) = nan {
                for &(i, g) in &case.nans {
                    v[case.index(i, g)] = nan;
                }
            }
            v
        }
        match case.dtype {
            Dtype::F32 => Buffer::F32(fill(case, |x| x as f32, Some(f32::NAN))),
            Dtype::F64 => Buffer::F64(fill(case, |x| x, Some(f64::NAN))),
            Dtype::I32 => Buffer::I32(fill(case, |x| x.round() as i32, None)),
            Dtype::I16 => Buffer::I16(fill(
                case,
                |x| {
                    assert!(x.abs() < 32767.0, "i16 overflow in a generated case: {x}");
                    x.round() as i16
                },
                None,
            )),
        }
    }

    pub fn samples(&self, start: usize) -> Samples<'_> {
        match self {
            Buffer::F32(b) => Samples::F32(&b[start..]),
            Buffer::F64(b) => Samples::F64(&b[start..]),
            Buffer::I32(b) => Samples::I32(&b[start..]),
            Buffer::I16(b) => Samples::I16(&b[start..]),
        }
    }
}

/// The channels and plans of a case over `buffer`.
pub fn channels<'a>(case: &Case, buffer: &'a Buffer) -> (Vec<Channel<'a>>, Vec<Plan>) {
    let g = case.gyros.len();
    let samples = buffer.samples(case.start_offset);
    let channels = (0..g)
        .map(|k| {
            let (offset, stride) = match case.layout {
                Layout::GyroMajor => (k * case.len, 1),
                Layout::SampleMajor => (k, g),
            };
            Channel {
                index: k,
                samples,
                offset,
                stride,
                len: case.len,
                quantity: case.quantity,
                scale_to_rad: case.scale(),
                wrap: case.wrap && case.quantity == Quantity::Angle,
            }
        })
        .collect();
    let plans = case
        .gyros
        .iter()
        .enumerate()
        .map(|(k, &(f, p))| {
            let entry = GyroEntry {
                name: format!("g{k}"),
                rotation_hz: f,
                phase0_deg: p,
            };
            Plan::new(&entry, case.sample_rate_hz, case.len, case.quantity).expect("plan")
        })
        .collect();
    (channels, plans)
}

/// Every SIMD path this CPU runs, the portable fallback included.
pub fn backends() -> Vec<CpuBackend> {
    spinoff::backend::cpu::SimdPath::ALL
        .into_iter()
        .filter_map(|p| CpuBackend::with_path(p).ok())
        .collect()
}

/// Compares `got` with the reference's statistics `want` of the same
/// channel, row by row through the one solve; panics with `what` on a
/// mismatch. Returns the number of valid revolutions whose numbers were
/// compared (invalid ones are compared on their invalid counts only).
pub fn compare(case: &Case, plan: &Plan, want: &[RevStats], got: &[RevStats], what: &str) -> usize {
    assert_eq!(want.len(), got.len(), "{what}: revolution count");
    let period = plan.period_s();
    let drift_per_period = case.drift.abs() * period;
    let rate_floor = 1e-6 * (4.0 * case.amplitude + drift_per_period) / period * RAD_S_TO_DEG_H;
    let rows_want = annotated_rows(plan, want);
    let rows_got = annotated_rows(plan, got);
    let sigma_tol = sigma_tolerances(plan, &rows_want, &rows_got);
    let w_deg_h = plan.omega_r().abs() * RAD_S_TO_DEG_H;
    let rate_tol = URAD_TOLERANCE * 1e-6 * w_deg_h;
    let rho = uncertainty::neighbour_correlation(plan.samples_per_revolution());
    let max_sigma_tol = sigma_tol
        .iter()
        .flat_map(|t| t.iter())
        .copied()
        .filter(|t| t.is_finite())
        .fold(0.0f64, f64::max);
    let first_usable = rows_want.iter().position(|r| r.valid && r.complete);
    let mut compared = 0;
    for (k, (w, g)) in want.iter().zip(got).enumerate() {
        let rev = &plan.revolutions().get(k);
        let at = || {
            format!(
                "{what}: revolution {k} (index {}, starts {}..{})",
                rev.index, rev.start, rev.end
            )
        };
        assert_eq!(w.invalid, g.invalid, "{}: invalid count", at());
        let (rw, rg) = (&rows_want[k], &rows_got[k]);
        assert_eq!(rw.samples, rg.samples, "{}: window starts", at());
        if w.invalid != 0 {
            continue;
        }
        assert_eq!(rw.valid, rg.valid, "{}: validity", at());
        for (a, b, name) in [
            (
                rw.tilt_z_uncorrected_urad,
                rg.tilt_z_uncorrected_urad,
                "tilt z",
            ),
            (
                rw.tilt_x_uncorrected_urad,
                rg.tilt_x_uncorrected_urad,
                "tilt x",
            ),
            (rw.tilt_z_q0_urad, rg.tilt_z_q0_urad, "pick q0"),
            (rw.tilt_x_q1_urad, rg.tilt_x_q1_urad, "pick q1"),
            (rw.tilt_z_q2_urad, rg.tilt_z_q2_urad, "pick q2"),
            (rw.tilt_x_q3_urad, rg.tilt_x_q3_urad, "pick q3"),
            (rw.residual_urad, rg.residual_urad, "residual"),
        ] {
            assert!(
                a.is_nan() && b.is_nan() || (a - b).abs() <= URAD_TOLERANCE,
                "{}: {name} {a} vs {b} µrad (Δ {:.3e})",
                at(),
                a - b
            );
        }
        for q in 0..4 {
            assert_eq!(
                w.picks[q].is_nan(),
                g.picks[q].is_nan(),
                "{}: pick {q} availability",
                at()
            );
        }
        // The new columns (module docs): frame rate, its σ, the tilts' σ.
        let [tol_c, tol_s] = sigma_tol[k];
        for (a, b, tol, name) in [
            (
                rw.frame_rate_x_deg_h,
                rg.frame_rate_x_deg_h,
                rate_tol,
                "frame rate x",
            ),
            (
                rw.frame_rate_z_deg_h,
                rg.frame_rate_z_deg_h,
                rate_tol,
                "frame rate z",
            ),
            (
                rw.tilt_z_sigma_urad,
                rg.tilt_z_sigma_urad,
                tol_c,
                "tilt z σ",
            ),
            (
                rw.tilt_x_sigma_urad,
                rg.tilt_x_sigma_urad,
                tol_s,
                "tilt x σ",
            ),
            (
                rw.frame_rate_x_sigma_deg_h,
                rg.frame_rate_x_sigma_deg_h,
                tol_c * 1e-6 * w_deg_h,
                "frame rate x σ",
            ),
            (
                rw.frame_rate_z_sigma_deg_h,
                rg.frame_rate_z_sigma_deg_h,
                tol_s * 1e-6 * w_deg_h,
                "frame rate z σ",
            ),
        ] {
            assert!(
                a.is_nan() && b.is_nan() || (a - b).abs() <= tol,
                "{}: {name} {a} vs {b} (Δ {:.3e}, tolerance {tol:.3e})",
                at(),
                a - b
            );
        }
        if let Some(first) = first_usable.filter(|&f| k >= f) {
            let revs = (k - first + 1) as f64;
            let att_tol = revs * rate_tol * period / RAD_S_TO_DEG_H * 1e6;
            let att_sigma_tol =
                (1.0 + 2.0 * rho).sqrt() * revs.sqrt() * max_sigma_tol * 1e-6 * w_deg_h * period
                    / RAD_S_TO_DEG_H
                    * 1e6;
            for (a, b, tol, name) in [
                (
                    rw.attitude_x_urad,
                    rg.attitude_x_urad,
                    att_tol,
                    "attitude x",
                ),
                (
                    rw.attitude_z_urad,
                    rg.attitude_z_urad,
                    att_tol,
                    "attitude z",
                ),
                (
                    rw.attitude_x_sigma_urad,
                    rg.attitude_x_sigma_urad,
                    att_sigma_tol,
                    "attitude x σ",
                ),
                (
                    rw.attitude_z_sigma_urad,
                    rg.attitude_z_sigma_urad,
                    att_sigma_tol,
                    "attitude z σ",
                ),
            ] {
                assert!(
                    a.is_nan() && b.is_nan() || (a - b).abs() <= tol,
                    "{}: {name} {a} vs {b} µrad (Δ {:.3e}, tolerance {tol:.3e})",
                    at(),
                    a - b
                );
            }
        }
        let (a, b) = (rw.rate_offset_deg_h, rg.rate_offset_deg_h);
        assert!(
            (a - b).abs() <= 1e-6 * a.abs() + rate_floor,
            "{}: rate offset {a} vs {b} °/h (Δ {:.3e}, floor {rate_floor:.3e})",
            at(),
            a - b
        );
        compared += 1;
    }
    compared
}

/// One gyro's rows from `stats` with the σ and attitude columns filled
/// (they need the neighbouring revolutions).
fn annotated_rows(plan: &Plan, stats: &[RevStats]) -> Vec<RevolutionRow> {
    let mut rows = gyro_rows(0, plan, stats, None);
    uncertainty::annotate_gyro(&mut rows, plan);
    rows
}

/// Per revolution, the tolerance (µrad) of the σ of C and of S: 0.01 µrad
/// times `√(Var / min E[r²])` over the revolutions whose residuals were
/// pooled (module docs), valid on either side.
fn sigma_tolerances(plan: &Plan, a: &[RevolutionRow], b: &[RevolutionRow]) -> Vec<[f64; 2]> {
    let noise = uncertainty::plan_noise(plan);
    let fits: Vec<_> = plan.revolutions().iter().map(|r| noise(&r)).collect();
    let dof = uncertainty::ResidualDof::new(plan.samples_per_revolution());
    (0..fits.len())
        .map(|k| {
            let lo = k.saturating_sub(POOL);
            let hi = (k + POOL + 1).min(fits.len());
            let min_e = (lo..hi)
                .filter(|&j| a[j].valid || b[j].valid)
                .map(|j| fits[j].residual2)
                .filter(|&e| e > 0.0)
                .fold(f64::INFINITY, f64::min);
            let pooled = (lo..hi).filter(|&j| a[j].valid).count();
            let t = uncertainty::t_factor(dof.pooled(pooled));
            let f = &fits[k];
            [
                t * URAD_TOLERANCE * (f.var_c / min_e).sqrt(),
                t * URAD_TOLERANCE * (f.var_s / min_e).sqrt(),
            ]
        })
        .collect()
}

/// Every µrad column (tilts, picks, residual) agrees with the reference
/// within this, µrad: the target of DESIGN §3, far below any sensor's noise.
pub const URAD_TOLERANCE: f64 = 0.01;

/// Runs `case` through the reference and `backend` (all channels at once);
/// compares every gyro; returns the valid revolutions compared.
pub fn check_backend(case: &Case, backend: &dyn Backend) -> usize {
    let buffer = Buffer::build(case);
    let (channels, plans) = channels(case, &buffer);
    let reference = reference_stats(&channels, &plans);
    let all = backend
        .all_revolution_stats(&channels, &plans, &Progress::hidden())
        .unwrap_or_else(|e| panic!("{}: {case:?}: {e}", backend.name()));
    let mut compared = 0;
    for (g, ((want, got), plan)) in reference.iter().zip(&all).zip(&plans).enumerate() {
        compared += compare(
            case,
            plan,
            want,
            got,
            &format!("{}, gyro {g}, {case:?}", backend.info().detail),
        );
    }
    compared
}

/// The reference's statistics of every channel.
pub fn reference_stats(channels: &[Channel<'_>], plans: &[Plan]) -> Vec<Vec<RevStats>> {
    ReferenceBackend::new()
        .all_revolution_stats(channels, plans, &Progress::hidden())
        .expect("reference")
}

/// Runs `case` through the reference and every CPU path (and, for each, both
/// the parallel entry point and the one-channel one); compares everything.
/// Panics if no revolution at all was compared.
pub fn check(case: &Case) -> usize {
    let mut compared = 0;
    for cpu in backends() {
        compared += check_backend(case, &cpu);
        let buffer = Buffer::build(case);
        let (channels, plans) = channels(case, &buffer);
        let want = reference_stats(&channels[..1], &plans[..1]);
        let one = cpu
            .revolution_stats(&channels[0], &plans[0])
            .expect("cpu backend");
        compared += compare(
            case,
            &plans[0],
            &want[0],
            &one,
            &format!("{:?} path, one channel", cpu.path()),
        );
    }
    compared
}

/// Adds up the revolutions compared by many checks and fails, when
/// dropped, if none was: a test whose cases all turned out invalid (or
/// empty) compared nothing and must not pass.
pub struct Tally {
    what: String,
    compared: usize,
}

impl Tally {
    pub fn new(what: impl Into<String>) -> Tally {
        Tally {
            what: what.into(),
            compared: 0,
        }
    }

    pub fn add(&mut self, compared: usize) {
        self.compared += compared;
    }

    pub fn count(&self) -> usize {
        self.compared
    }
}

impl Drop for Tally {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            assert!(
                self.compared > 0,
                "{}: no valid revolution was compared",
                self.what
            );
            eprintln!("{}: {} revolutions compared", self.what, self.compared);
        }
    }
}

/// A random generator seeded from [`SEED`] and `salt`.
pub fn rng(salt: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(SEED ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// Every dtype.
pub const DTYPES: [Dtype; 4] = [Dtype::F32, Dtype::F64, Dtype::I32, Dtype::I16];
/// Every quantity.
pub const QUANTITIES: [Quantity; 3] = [Quantity::Angle, Quantity::Rate, Quantity::DeltaAngle];
/// Both layouts.
pub const LAYOUTS: [Layout; 2] = [Layout::GyroMajor, Layout::SampleMajor];

/// A random number in `r` (re-exported so tests need no `rand` import).
pub fn uniform(rng: &mut ChaCha8Rng, r: std::ops::Range<f64>) -> f64 {
    rng.gen_range(r)
}
