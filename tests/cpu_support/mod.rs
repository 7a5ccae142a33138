//! Shared helpers of the `cpu_*` tests: generated recordings in every layout,
//! dtype and quantity, and the comparison with the f64 reference.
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
//! - Fit residual: the larger of 0.05 µrad, 10⁻⁴ relative, and
//!   2·√(10⁻⁶·Σy²/count): the residual is √((Σy² − fit)/count), a difference
//!   that cancels to ~0 for clean data, so an error of ε relative in the
//!   f32-accumulated Σy² (≲ 10⁻⁶) becomes √(ε·Σy²/count) in the residual —
//!   ~10⁻³ of the signal's rms for data that fits perfectly.
//! - Invalid counts: equal; the other statistics only where both are valid.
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
use spinoff::solve::gyro_rows;
use spinoff::stats::RevStats;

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
    /// Indices (sample, gyro) set to NaN.
    pub nans: Vec<(usize, usize)>,
    pub seed: u64,
}

impl Case {
    /// A one-gyro f32 wrapped angle case.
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
            nans: Vec::new(),
            seed: SEED,
        }
    }

    /// Radians per stored unit.
    pub fn scale(&self) -> f64 {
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

    fn true_angle(&self, gyro: usize, t: f64, rng_noise: f64) -> f64 {
        let (f, phase0) = self.gyros[gyro];
        let phi = std::f64::consts::TAU * f * t + phase0.to_radians();
        let (z, x) = (self.amplitude, -0.6 * self.amplitude);
        let tilt = z * phi.cos() + x * phi.sin() + 0.3 * self.amplitude * (2.0 * phi).cos();
        0.4 + gyro as f64 * 0.37 + tilt + self.drift * t + rng_noise
    }

    /// The stored values (f64, before casting to the dtype), gyro-major.
    fn values(&self) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let fs = self.sample_rate_hz;
        let scale = self.scale();
        (0..self.gyros.len())
            .map(|g| {
                let noise: Vec<f64> = (0..self.len)
                    .map(|_| rng.gen_range(-1.0..1.0) * 2e-6)
                    .collect();
                let theta = |i: usize| self.true_angle(g, i as f64 / fs, noise[i]);
                (0..self.len)
                    .map(|i| {
                        let v = match self.quantity {
                            Quantity::Angle => {
                                let a = theta(i);
                                if self.wrap {
                                    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                                        - std::f64::consts::PI
                                } else {
                                    a
                                }
                            }
                            Quantity::Rate => {
                                // A finite-difference rate: the signal's shape does not matter
                                // for the comparison, only that both backends see the same numbers.
                                let a = if i + 1 < self.len {
                                    theta(i + 1)
                                } else {
                                    theta(i) + self.drift / fs
                                };
                                (a - theta(i)) * fs
                            }
                            Quantity::DeltaAngle => {
                                if i == 0 {
                                    0.0
                                } else {
                                    theta(i) - theta(i - 1)
                                }
                            }
                        };
                        v / scale
                    })
                    .collect()
            })
            .collect()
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
        let values = case.values();
        let g = case.gyros.len();
        let mut flat = vec![0.0f64; case.start_offset + g * case.len];
        for (k, v) in values.iter().enumerate() {
            for (i, &x) in v.iter().enumerate() {
                let idx = match case.layout {
                    Layout::GyroMajor => k * case.len + i,
                    Layout::SampleMajor => i * g + k,
                };
                flat[case.start_offset + idx] = x;
            }
        }
        let nan_at = |i: usize, k: usize| {
            case.start_offset
                + match case.layout {
                    Layout::GyroMajor => k * case.len + i,
                    Layout::SampleMajor => i * g + k,
                }
        };
        match case.dtype {
            Dtype::F32 => {
                let mut b: Vec<f32> = flat.iter().map(|&x| x as f32).collect();
                for &(i, k) in &case.nans {
                    b[nan_at(i, k)] = f32::NAN;
                }
                Buffer::F32(b)
            }
            Dtype::F64 => {
                let mut b = flat;
                for &(i, k) in &case.nans {
                    b[nan_at(i, k)] = f64::NAN;
                }
                Buffer::F64(b)
            }
            Dtype::I32 => Buffer::I32(flat.iter().map(|&x| x.round() as i32).collect()),
            Dtype::I16 => Buffer::I16(
                flat.iter()
                    .map(|&x| {
                        assert!(x.abs() < 32767.0, "i16 overflow in a generated case: {x}");
                        x.round() as i16
                    })
                    .collect(),
            ),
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

/// Compares `got` with the reference's statistics of the same channel; panics with `what` on a mismatch.
pub fn compare(case: &Case, plan: &Plan, want: &[RevStats], got: &[RevStats], what: &str) {
    assert_eq!(want.len(), got.len(), "{what}: revolution count");
    let period = plan.period_s();
    let drift_per_period = case.drift.abs() * period;
    let rate_floor = 1e-6 * (4.0 * case.amplitude + drift_per_period) / period * RAD_S_TO_DEG_H;
    let rows_want = gyro_rows(0, plan, want, None);
    let rows_got = gyro_rows(0, plan, got, None);
    for (k, (w, g)) in want.iter().zip(got).enumerate() {
        let rev = &plan.revolutions.get(k);
        let at = || {
            format!(
                "{what}: revolution {k} (index {}, starts {}..{})",
                rev.index, rev.start, rev.end
            )
        };
        assert_eq!(w.invalid, g.invalid, "{}: invalid count", at());
        assert_eq!(w.count, g.count, "{}: count", at());
        assert_eq!(w.rate_count, g.rate_count, "{}: rate count", at());
        if w.invalid != 0 {
            continue;
        }
        let n = w.count as f64;
        for (a, b, name) in [
            (w.sum_cos2, g.sum_cos2, "Σcos²"),
            (w.sum_sin2, g.sum_sin2, "Σsin²"),
            (w.sum_cos_sin, g.sum_cos_sin, "Σcos sin"),
        ] {
            assert!((a - b).abs() <= 1e-9 * n, "{}: {name} {a} vs {b}", at());
        }
        let (rw, rg) = (&rows_want[k], &rows_got[k]);
        assert_eq!(rw.valid, rg.valid, "{}: validity", at());
        let urad = 0.01;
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
        ] {
            assert!(
                a.is_nan() && b.is_nan() || (a - b).abs() <= urad,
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
        let (a, b) = (rw.rate_offset_deg_h, rg.rate_offset_deg_h);
        assert!(
            (a - b).abs() <= 1e-6 * a.abs() + rate_floor,
            "{}: rate offset {a} vs {b} °/h (Δ {:.3e}, floor {rate_floor:.3e})",
            at(),
            a - b
        );
        let (a, b) = (rw.residual_urad, rg.residual_urad);
        let cancel = 2.0 * (1e-6 * w.sum_y2 / n).sqrt() * 1e6;
        assert!(
            a.is_nan() && b.is_nan() || (a - b).abs() <= 0.05f64.max(1e-4 * a.abs()).max(cancel),
            "{}: residual {a} vs {b} µrad",
            at()
        );
    }
}

/// Runs `case` through the reference and every CPU path (and, for each, both
/// the parallel entry point and the one-channel one); compares everything.
pub fn check(case: &Case) {
    let buffer = Buffer::build(case);
    let (channels, plans) = channels(case, &buffer);
    let reference: Vec<Vec<RevStats>> = channels
        .iter()
        .zip(&plans)
        .map(|(c, p)| {
            ReferenceBackend::new()
                .revolution_stats(c, p)
                .expect("reference")
        })
        .collect();
    for cpu in backends() {
        let all = cpu
            .all_revolution_stats(&channels, &plans, &Progress::hidden())
            .expect("cpu backend");
        for (g, ((want, got), plan)) in reference.iter().zip(&all).zip(&plans).enumerate() {
            compare(
                case,
                plan,
                want,
                got,
                &format!("{:?} path, gyro {g}, {case:?}", cpu.path()),
            );
        }
        let one = cpu
            .revolution_stats(&channels[0], &plans[0])
            .expect("cpu backend");
        compare(
            case,
            &plans[0],
            &reference[0],
            &one,
            &format!("{:?} path, one channel", cpu.path()),
        );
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
