//! The GPU backend against the f64 reference on generated edges: lags (whole
//! and fractional), lengths, chunk boundaries at every position relative to a
//! revolution (chunks forced small), both layouts, every dtype, every
//! quantity, wrap-heavy data, non-finite samples, dirty buffers, streaming.
//!
//! Tolerances (derivation in src/gpu/mod.rs): per-revolution tilt within
//! 0.01 µrad (the target; the bound for this data is below 10⁻¹⁰ rad), rate
//! sum within 10⁻⁶ relative (plus 10⁻¹² rad per term for offsets near 0),
//! picks within 0.01 µrad, Σy² within 10⁻⁵ relative, the data-free sums
//! within 10⁻⁹ relative of the count.
//!
//! Without an adapter these tests print `skipped: no GPU adapter` and pass,
//! unless `SPINOFF_REQUIRE_GPU=1` (CI), where they fail.

use spinoff::backend::{Backend, ReferenceBackend};
use spinoff::gpu::{GpuBackend, GpuOptions, Reduction};
use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::npy::Samples;
use spinoff::plan::Plan;
use spinoff::recording::Channel;
use spinoff::stats::RevStats;

const SEED: u64 = 0x5b1d_0ff6;

/// The backend, or `None` (skip) when there is no adapter and CI does not require one.
fn gpu(options: GpuOptions) -> Option<GpuBackend> {
    match GpuBackend::with_options(options) {
        Ok(b) => Some(b),
        Err(e) => {
            if std::env::var("SPINOFF_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("SPINOFF_REQUIRE_GPU=1 but the GPU backend is unavailable: {e}");
            }
            eprintln!("skipped: no GPU adapter ({e})");
            None
        }
    }
}

fn small_chunks(samples: usize) -> GpuOptions {
    GpuOptions {
        chunk_samples: Some(samples),
        poison: true,
        ..GpuOptions::default()
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Dtype {
    F32,
    F64,
    I32,
    I16,
}

/// Stored arrays of every dtype.
enum Store {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    I16(Vec<i16>),
}

impl Store {
    fn samples(&self) -> Samples<'_> {
        match self {
            Store::F32(v) => Samples::F32(v),
            Store::F64(v) => Samples::F64(v),
            Store::I32(v) => Samples::I32(v),
            Store::I16(v) => Samples::I16(v),
        }
    }
}

/// A generated recording of several gyros.
#[derive(Clone, Debug)]
struct Case {
    fs: f64,
    rotations: Vec<(f64, f64)>,
    len: usize,
    dtype: Dtype,
    quantity: Quantity,
    /// Radians per stored unit.
    scale: f64,
    wrap: bool,
    sample_major: bool,
    /// Rate offset, rad/s.
    rate_offset: f64,
    /// Tilt amplitude, rad.
    tilt: f64,
    /// Angle noise, rad.
    noise: f64,
    /// Sample indices set to NaN (float dtypes).
    nans: Vec<usize>,
}

impl Case {
    fn angle(fs: f64, rotation_hz: f64, phase0_deg: f64, len: usize) -> Case {
        Case {
            fs,
            rotations: vec![(rotation_hz, phase0_deg)],
            len,
            dtype: Dtype::F32,
            quantity: Quantity::Angle,
            scale: 1.0,
            wrap: true,
            sample_major: false,
            rate_offset: 0.05,
            tilt: 1e-4,
            noise: 1e-6,
            nans: Vec::new(),
        }
    }

    /// Uniform noise in [−½, ½) for gyro g at sample i (a seeded hash, so
    /// that θ is a pure function and big cases need no noise array).
    fn unit_noise(g: usize, i: usize) -> f64 {
        let mut z = SEED ^ ((g as u64) << 48) ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// θ (rad) of gyro g at sample i, before storage.
    fn theta(&self, g: usize, i: usize) -> f64 {
        let (hz, phase0) = self.rotations[g];
        let t = i as f64 / self.fs;
        let phi = std::f64::consts::TAU * hz * t + phase0.to_radians();
        let tz = self.tilt * (1.0 + 0.1 * g as f64);
        let tx = -0.6 * self.tilt;
        0.3 + self.rate_offset * t
            + (tz * phi.cos() + tx * phi.sin())
            + 0.2 * self.tilt * (2.0 * phi).cos()
            + self.noise * Self::unit_noise(g, i)
    }

    /// The stored value of gyro g at sample i.
    fn stored(&self, g: usize, i: usize) -> f64 {
        if self.nans.contains(&i) {
            return f64::NAN;
        }
        match self.quantity {
            Quantity::Angle => {
                let x = self.theta(g, i) / self.scale;
                if self.wrap {
                    let p = std::f64::consts::TAU / self.scale;
                    x - p * (x / p + 0.5).floor()
                } else {
                    x
                }
            }
            // The rate whose trapezoid integral is close to θ.
            Quantity::Rate => {
                let j = i.min(self.len - 2);
                (self.theta(g, j + 1) - self.theta(g, j)) * self.fs / self.scale
            }
            Quantity::DeltaAngle if i == 0 => 0.0,
            Quantity::DeltaAngle => (self.theta(g, i) - self.theta(g, i - 1)) / self.scale,
        }
    }

    fn build(&self) -> (Store, Vec<Plan>) {
        let gyros = self.rotations.len();
        let at = |g: usize, i: usize| {
            if self.sample_major {
                i * gyros + g
            } else {
                g * self.len + i
            }
        };
        fn fill<T: Default + Clone>(
            case: &Case,
            at: impl Fn(usize, usize) -> usize,
            f: impl Fn(f64) -> T,
        ) -> Vec<T> {
            let gyros = case.rotations.len();
            let mut v = vec![T::default(); gyros * case.len];
            for g in 0..gyros {
                for i in 0..case.len {
                    v[at(g, i)] = f(case.stored(g, i));
                }
            }
            v
        }
        let store = match self.dtype {
            Dtype::F32 => Store::F32(fill(self, at, |v| v as f32)),
            Dtype::F64 => Store::F64(fill(self, at, |v| v)),
            Dtype::I32 => Store::I32(fill(self, at, |v| v.round() as i32)),
            Dtype::I16 => Store::I16(fill(self, at, |v| {
                assert!(v.abs() < 32767.0, "value {v} does not fit i16");
                v.round() as i16
            })),
        };
        let plans = self
            .rotations
            .iter()
            .map(|&(hz, phase)| {
                let g = GyroEntry {
                    name: "g".into(),
                    rotation_hz: hz,
                    phase0_deg: phase,
                };
                Plan::new(&g, self.fs, self.len, self.quantity).expect("plan")
            })
            .collect();
        (store, plans)
    }

    fn channels<'a>(&self, store: &'a Store) -> Vec<Channel<'a>> {
        let gyros = self.rotations.len();
        (0..gyros)
            .map(|g| Channel {
                index: g,
                samples: store.samples(),
                offset: if self.sample_major { g } else { g * self.len },
                stride: if self.sample_major { gyros } else { 1 },
                len: self.len,
                quantity: self.quantity,
                scale_to_rad: self.scale,
                wrap: self.wrap && self.quantity == Quantity::Angle,
            })
            .collect()
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol || (a.is_nan() && b.is_nan())
}

/// Compares one gyro's statistics; returns the largest tilt difference (rad).
fn compare(label: &str, plan: &Plan, reference: &[RevStats], gpu: &[RevStats]) -> f64 {
    assert_eq!(reference.len(), gpu.len(), "{label}: revolution count");
    let gain = plan.fundamental_gain();
    let mut worst = 0.0f64;
    for (k, (r, g)) in reference.iter().zip(gpu).enumerate() {
        let at = format!("{label}, revolution {k} ({:?})", plan.revolutions.get(k));
        assert_eq!(r.count, g.count, "{at}: count");
        assert_eq!(r.rate_count, g.rate_count, "{at}: rate_count");
        assert_eq!(r.invalid, g.invalid, "{at}: invalid");
        if !r.is_valid() {
            continue;
        }
        let n = r.count as f64;
        for (name, a, b) in [
            ("sum_cos2", r.sum_cos2, g.sum_cos2),
            ("sum_sin2", r.sum_sin2, g.sum_sin2),
            ("sum_cos_sin", r.sum_cos_sin, g.sum_cos_sin),
        ] {
            assert!(close(a, b, 1e-9 * n), "{at}: {name} {a} vs {b}");
        }
        let rate_tol = 1e-6 * r.rate_sum.abs() + 1e-12 * n;
        assert!(
            close(r.rate_sum, g.rate_sum, rate_tol),
            "{at}: rate_sum {} vs {}",
            r.rate_sum,
            g.rate_sum
        );
        assert!(
            close(r.sum_y2, g.sum_y2, 1e-5 * r.sum_y2 + 1e-20 * n),
            "{at}: sum_y2 {} vs {}",
            r.sum_y2,
            g.sum_y2
        );
        for q in 0..4 {
            assert!(
                close(r.picks[q], g.picks[q], 1e-8),
                "{at}: pick {q} {} vs {}",
                r.picks[q],
                g.picks[q]
            );
        }
        let fr = spinoff::solve::fit(r, gain);
        let fg = spinoff::solve::fit(g, gain);
        if fr.conditioned {
            let d = (fr.c - fg.c).abs().max((fr.s - fg.s).abs());
            assert!(
                d <= 1e-8,
                "{at}: tilt differs by {d:e} rad (C {} vs {}, S {} vs {})",
                fr.c,
                fg.c,
                fr.s,
                fg.s
            );
            worst = worst.max(d);
        }
    }
    worst
}

/// Runs `case` through the reference and `gpu`; returns the largest tilt difference.
fn check(case: &Case, gpu: &GpuBackend) -> f64 {
    let (store, plans) = case.build();
    let channels = case.channels(&store);
    let got = gpu
        .all_revolution_stats(&channels, &plans, &spinoff::progress::Progress::hidden())
        .unwrap_or_else(|e| panic!("{case:?}: {e}"));
    let mut worst = 0.0f64;
    for (g, (c, p)) in channels.iter().zip(&plans).enumerate() {
        let want = ReferenceBackend::new()
            .revolution_stats(c, p)
            .expect("reference");
        worst = worst.max(compare(&format!("{case:?} gyro {g}"), p, &want, &got[g]));
    }
    worst
}

#[test]
fn f32_wrapped_angle_whole_and_fractional_lags() {
    let Some(mut gpu) = gpu(small_chunks(1000)) else {
        return;
    };
    let mut worst = 0.0f64;
    // (fs, rotation): n = 50 (h whole), 58.8 and 33.3 (fractional), 333.3 reverse, 4.5 (tiny).
    for &(fs, hz) in &[
        (100.0, 2.0),
        (100.0, 1.7),
        (100.0, 3.0),
        (100.0, -0.3),
        (90.0, 20.0),
    ] {
        let n = fs / f64::abs(hz);
        for &phase in &[0.0, 77.0, 271.5] {
            for &len in &[(2.0 * n) as usize + 3, (7.3 * n) as usize] {
                let case = Case::angle(fs, hz, phase, len);
                let plans = case.build().1;
                let reach = plans[0].full.reach();
                // Chunk boundaries that fall at every offset within a revolution.
                for chunk in [
                    reach + 1,
                    reach + 7,
                    reach + (n * 0.37) as usize + 1,
                    3 * reach + 5,
                ] {
                    gpu.set_options(small_chunks(chunk));
                    worst = worst.max(check(&case, &gpu));
                }
            }
        }
    }
    eprintln!("largest tilt difference: {worst:e} rad");
}

/// Both reductions (the default on a CPU emulation is one thread per run;
/// a GPU uses workgroup trees for long revolutions), on every kind of case.
#[test]
fn both_reductions() {
    let Some(mut gpu) = gpu(small_chunks(1000)) else {
        return;
    };
    for reduction in [Reduction::Workgroup, Reduction::Thread] {
        for &(hz, len) in &[(2.0, 3000), (1.7, 3001), (-0.09, 4 * 1111 + 17)] {
            for &(dtype, scale) in &[(Dtype::F32, 1.0), (Dtype::I32, 1e-8), (Dtype::F64, 1.0)] {
                let mut case = Case::angle(100.0, hz, 33.0, len);
                case.dtype = dtype;
                case.scale = scale;
                case.nans = if dtype == Dtype::I32 {
                    vec![]
                } else {
                    vec![700]
                };
                let n = 100.0 / f64::abs(hz);
                for chunk in [(1.2 * n) as usize + 3, 5000] {
                    gpu.set_options(GpuOptions {
                        reduction: Some(reduction),
                        ..small_chunks(chunk)
                    });
                    check(&case, &gpu);
                }
            }
        }
    }
}

#[test]
fn every_dtype_unit_and_layout() {
    let Some(gpu) = gpu(small_chunks(700)) else {
        return;
    };
    let mut worst = 0.0f64;
    for sample_major in [false, true] {
        for &(dtype, scale, wrap) in &[
            (Dtype::F32, 1.0, true),
            (Dtype::F32, 1.0, false),
            (Dtype::F32, std::f64::consts::PI / 180.0, true),
            (Dtype::F64, std::f64::consts::PI / 180.0, true),
            (Dtype::F64, 1.0, false),
            (Dtype::I32, 1e-8, true),
            (Dtype::I32, 1e-8, false),
            (Dtype::I16, 1e-4, true),
        ] {
            for &hz in &[2.0, 1.7] {
                let mut case = Case::angle(100.0, hz, 40.0, 1999);
                case.rotations.push((-hz, 123.0));
                case.rotations.push((hz * 0.5, 0.0));
                case.dtype = dtype;
                case.scale = scale;
                case.wrap = wrap;
                case.sample_major = sample_major;
                if dtype == Dtype::I16 {
                    case.tilt = 5e-3;
                    case.noise = 1e-3;
                }
                if !wrap {
                    case.rate_offset = 0.002;
                }
                worst = worst.max(check(&case, &gpu));
            }
        }
    }
    eprintln!("largest tilt difference: {worst:e} rad");
}

#[test]
fn rate_and_delta_angle_input() {
    let Some(gpu) = gpu(small_chunks(500)) else {
        return;
    };
    for quantity in [Quantity::Rate, Quantity::DeltaAngle] {
        for &(dtype, scale) in &[(Dtype::F32, 1.0), (Dtype::F64, 1.0), (Dtype::I32, 1e-9)] {
            for sample_major in [false, true] {
                let mut case = Case::angle(100.0, 1.7, 10.0, 2500);
                case.rotations.push((-2.0, 200.0));
                case.quantity = quantity;
                case.dtype = dtype;
                case.scale = scale;
                case.sample_major = sample_major;
                check(&case, &gpu);
            }
        }
    }
}

#[test]
fn wrap_heavy_data() {
    // ψ = 1° at 2 rotations/s: 0.22 rad/s, wraps every 29 s of data; here
    // faster still (3 rad/s: a wrap every ~2 s), in deg, f32 and i32 counts.
    let Some(gpu) = gpu(small_chunks(333)) else {
        return;
    };
    for &(dtype, scale) in &[
        (Dtype::F32, 1.0),
        (Dtype::F32, std::f64::consts::PI / 180.0),
        (Dtype::I32, 1e-7),
    ] {
        for &rate in &[0.22, 3.0, -3.0] {
            let mut case = Case::angle(100.0, 2.0, 5.0, 6000);
            case.rotations.push((-1.7, 90.0));
            case.dtype = dtype;
            case.scale = scale;
            case.rate_offset = rate;
            let worst = check(&case, &gpu);
            eprintln!("{dtype:?} scale {scale} rate {rate}: largest tilt difference {worst:e} rad");
        }
    }
}

#[test]
fn non_finite_samples_are_counted() {
    let Some(gpu) = gpu(small_chunks(400)) else {
        return;
    };
    for dtype in [Dtype::F32, Dtype::F64] {
        for quantity in [Quantity::Angle, Quantity::Rate] {
            let mut case = Case::angle(100.0, 2.0, 0.0, 3000);
            case.dtype = dtype;
            case.quantity = quantity;
            case.nans = vec![0, 1, 255, 256, 257, 1000, 1001, 2999];
            check(&case, &gpu);
        }
    }
}

#[test]
fn short_channels() {
    let Some(gpu) = gpu(small_chunks(300)) else {
        return;
    };
    for &hz in &[2.0, 1.7] {
        let n = 100.0 / f64::abs(hz);
        for len in [
            (n as usize) + 2,
            (2.0 * n) as usize - 1,
            (2.0 * n) as usize,
            (2.0 * n) as usize + 1,
            (2.0 * n) as usize + 4,
        ] {
            let case = Case::angle(100.0, hz, 30.0, len);
            check(&case, &gpu);
        }
    }
}

#[test]
fn dirty_buffers_reused_across_runs() {
    let Some(gpu) = gpu(small_chunks(900)) else {
        return;
    };
    let case = Case::angle(100.0, 1.7, 12.0, 5000);
    let mut other = Case::angle(100.0, -3.0, 0.0, 3001);
    other.dtype = Dtype::I16;
    other.scale = 1e-4;
    other.tilt = 5e-3;
    // Alternating cases on one backend: every buffer is reused after a
    // different chunk, poisoned with NaN before each.
    for _ in 0..2 {
        check(&case, &gpu);
        check(&other, &gpu);
    }
}

#[test]
fn streams_a_recording_100_times_the_chunk_budget() {
    let chunk = 2000;
    let Some(gpu) = gpu(GpuOptions {
        chunk_samples: Some(chunk),
        ..GpuOptions::default()
    }) else {
        return;
    };
    let mut case = Case::angle(100.0, 1.7, 0.0, 150 * chunk);
    case.rotations.push((-2.0, 45.0));
    case.sample_major = true;
    check(&case, &gpu);
}

/// The chunk size follows the adapter's limits and the options.
#[test]
fn chunk_size_is_bounded() {
    let Some(gpu) = gpu(GpuOptions::default()) else {
        return;
    };
    let store = Store::F32(vec![0.0; 16]);
    let ch = Channel::contiguous(store.samples(), Quantity::Angle, 1.0, false);
    let n = gpu.chunk_samples(&ch);
    assert!(n >= 1 << 14, "chunk of {n} samples");
    eprintln!("adapter: {}; chunk {n} samples", gpu.adapter());
}

/// A 1 GiB recording (f32, 4 gyros × 64 Mi samples) through the default
/// chunking, checked against the reference. Slow on lavapipe (CI runs it with
/// `--ignored`).
#[test]
#[ignore = "about 95 s on lavapipe: .ci/run runs it with --ignored"]
fn one_gib_recording() {
    let Some(gpu) = gpu(GpuOptions::default()) else {
        return;
    };
    let mut case = Case::angle(1000.0, 2.0, 0.0, 64 << 20);
    case.rotations = vec![(2.0, 0.0), (-2.0, 90.0), (1.3, 10.0), (-0.7, 0.0)];
    let t = std::time::Instant::now();
    let worst = check(&case, &gpu);
    eprintln!(
        "1 GiB: {:.1} s with the reference; largest tilt difference {worst:e} rad",
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn auto_selection_names_its_choice() {
    let (engine, why) = spinoff::backend::Engine::select(spinoff::backend::BackendKind::Auto)
        .expect("auto always selects");
    assert!(!why.is_empty());
    eprintln!("auto: {} — {why}", engine.backend().name());
}

#[test]
fn gpu_selection_fails_clearly_or_runs() {
    match spinoff::backend::Engine::select(spinoff::backend::BackendKind::Gpu) {
        Ok((engine, why)) => {
            assert_eq!(engine.backend().name(), "gpu");
            assert!(why.contains("adapter"), "{why}");
        }
        Err(e) => {
            if std::env::var("SPINOFF_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("{e}");
            }
            assert!(!e.to_string().is_empty());
        }
    }
}
