//! The GPU backend against the f64 reference on generated edges: lags (whole
//! and fractional), lengths, chunk boundaries at every position relative to a
//! revolution (chunks forced small), both layouts, every dtype, every
//! quantity, wrap-heavy data, non-finite samples, dirty buffers, streaming.
//!
//! Tolerances (derivation in src/backend/gpu/mod.rs): the harness's, every
//! µrad column (tilts, picks, residual) within 0.01 µrad, the rate offset
//! within 10⁻⁶ relative plus a floor for offsets near 0.
//!
//! Without an adapter these tests print `skipped: no GPU adapter` and pass,
//! unless `SPINOFF_REQUIRE_GPU=1` (CI), where they fail.

use crate::harness::{self, Case, Tally};
use spinoff::backend::gpu::{GpuBackend, GpuOptions, Reduction};
use spinoff::manifest::{Layout, Quantity};
use spinoff::npy::{Dtype, Samples};
use spinoff::recording::Channel;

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

/// Runs `case` through the reference and `gpu`, in the shared harness;
/// returns the valid revolutions compared.
fn check(case: &Case, gpu: &GpuBackend) -> usize {
    harness::check_backend(case, gpu)
}

/// A case in the GPU tests' terms: non-finite `samples` in every gyro.
fn with_nans(mut case: Case, samples: &[usize]) -> Case {
    case.nans = (0..case.gyros.len())
        .flat_map(|g| samples.iter().map(move |&i| (i, g)))
        .collect();
    case
}

#[test]
fn f32_wrapped_angle_whole_and_fractional_lags() {
    let Some(mut gpu) = gpu(small_chunks(1000)) else {
        return;
    };
    let mut tally = Tally::new("f32_wrapped_angle_whole_and_fractional_lags");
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
                let reach = spinoff::plan::Lag::new(fs / f64::abs(hz)).reach();
                // Chunk boundaries that fall at every offset within a revolution.
                for chunk in [
                    reach + 1,
                    reach + 7,
                    reach + (n * 0.37) as usize + 1,
                    3 * reach + 5,
                ] {
                    gpu.set_options(small_chunks(chunk));
                    tally.add(check(&case, &gpu));
                }
            }
        }
    }
}

/// Both reductions (the default on a CPU emulation is one thread per run;
/// a GPU uses workgroup trees for long revolutions), on every kind of case.
#[test]
fn both_reductions() {
    let Some(mut gpu) = gpu(small_chunks(1000)) else {
        return;
    };
    let mut tally = Tally::new("both_reductions");
    for reduction in [Reduction::Workgroup, Reduction::Thread] {
        for &(hz, len) in &[(2.0, 3000), (1.7, 3001), (-0.09, 4 * 1111 + 17)] {
            for &(dtype, scale) in &[(Dtype::F32, 1.0), (Dtype::I32, 1e-8), (Dtype::F64, 1.0)] {
                let mut case = Case::angle(100.0, hz, 33.0, len);
                case.dtype = dtype;
                case.scale = Some(scale);
                if dtype != Dtype::I32 {
                    case = with_nans(case, &[700]);
                }
                let n = 100.0 / f64::abs(hz);
                for chunk in [(1.2 * n) as usize + 3, 5000] {
                    gpu.set_options(GpuOptions {
                        reduction: Some(reduction),
                        ..small_chunks(chunk)
                    });
                    tally.add(check(&case, &gpu));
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
    let mut tally = Tally::new("every_dtype_unit_and_layout");
    for layout in harness::LAYOUTS {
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
                case.gyros.push((-hz, 123.0));
                case.gyros.push((hz * 0.5, 0.0));
                case.dtype = dtype;
                case.scale = Some(scale);
                case.wrap = wrap;
                case.layout = layout;
                if dtype == Dtype::I16 {
                    case.amplitude = 5e-3;
                    case.noise = 1e-3;
                }
                if !wrap {
                    case.drift = 0.002;
                }
                tally.add(check(&case, &gpu));
            }
        }
    }
}

#[test]
fn rate_and_delta_angle_input() {
    let Some(gpu) = gpu(small_chunks(500)) else {
        return;
    };
    let mut tally = Tally::new("rate_and_delta_angle_input");
    for quantity in [Quantity::Rate, Quantity::DeltaAngle] {
        for &(dtype, scale) in &[(Dtype::F32, 1.0), (Dtype::F64, 1.0), (Dtype::I32, 1e-9)] {
            for layout in harness::LAYOUTS {
                let mut case = Case::angle(100.0, 1.7, 10.0, 2500);
                case.gyros.push((-2.0, 200.0));
                case.quantity = quantity;
                case.dtype = dtype;
                case.scale = Some(scale);
                case.layout = layout;
                tally.add(check(&case, &gpu));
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
    let mut tally = Tally::new("wrap_heavy_data");
    for &(dtype, scale) in &[
        (Dtype::F32, 1.0),
        (Dtype::F32, std::f64::consts::PI / 180.0),
        (Dtype::I32, 1e-7),
    ] {
        for &rate in &[0.22, 3.0, -3.0] {
            let mut case = Case::angle(100.0, 2.0, 5.0, 6000);
            case.gyros.push((-1.7, 90.0));
            case.dtype = dtype;
            case.scale = Some(scale);
            case.drift = rate;
            tally.add(check(&case, &gpu));
        }
    }
}

#[test]
fn non_finite_samples_are_counted() {
    let Some(gpu) = gpu(small_chunks(400)) else {
        return;
    };
    let mut tally = Tally::new("non_finite_samples_are_counted");
    for dtype in [Dtype::F32, Dtype::F64] {
        for quantity in [Quantity::Angle, Quantity::Rate] {
            let mut case = Case::angle(100.0, 2.0, 0.0, 3000);
            case.dtype = dtype;
            case.quantity = quantity;
            let case = with_nans(case, &[0, 1, 255, 256, 257, 1000, 1001, 2999]);
            tally.add(check(&case, &gpu));
        }
    }
}

#[test]
fn short_channels() {
    let Some(gpu) = gpu(small_chunks(300)) else {
        return;
    };
    let mut tally = Tally::new("short_channels");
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
            tally.add(check(&case, &gpu));
        }
    }
}

#[test]
fn dirty_buffers_reused_across_runs() {
    let Some(gpu) = gpu(small_chunks(900)) else {
        return;
    };
    let mut tally = Tally::new("dirty_buffers_reused_across_runs");
    let case = Case::angle(100.0, 1.7, 12.0, 5000);
    let mut other = Case::angle(100.0, -3.0, 0.0, 3001);
    other.dtype = Dtype::I16;
    other.scale = Some(1e-4);
    other.amplitude = 5e-3;
    // Alternating cases on one backend: every buffer is reused after a
    // different chunk, poisoned with NaN before each.
    for _ in 0..2 {
        tally.add(check(&case, &gpu));
        tally.add(check(&other, &gpu));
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
    let mut tally = Tally::new("streams_a_recording_100_times_the_chunk_budget");
    let mut case = Case::angle(100.0, 1.7, 0.0, 150 * chunk);
    case.gyros.push((-2.0, 45.0));
    case.layout = Layout::SampleMajor;
    tally.add(check(&case, &gpu));
}

/// The chunk size follows the adapter's limits and the options.
#[test]
fn chunk_size_is_bounded() {
    let Some(gpu) = gpu(GpuOptions::default()) else {
        return;
    };
    let store = vec![0.0f32; 16];
    let ch = Channel::contiguous(Samples::F32(&store), Quantity::Angle, 1.0, false);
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
    let mut tally = Tally::new("one_gib_recording");
    let mut case = Case::angle(1000.0, 2.0, 0.0, 64 << 20);
    case.gyros = vec![(2.0, 0.0), (-2.0, 90.0), (1.3, 10.0), (-0.7, 0.0)];
    let t = std::time::Instant::now();
    tally.add(check(&case, &gpu));
    eprintln!(
        "1 GiB: {:.1} s with the reference",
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

/// The large-tilt cases of `large_tilt` (derivation there) on the device,
/// with both reductions: the weights' correction and the shader's exact
/// products together keep the residual within 0.01 µrad.
#[test]
fn large_tilts_agree_with_the_reference() {
    for reduction in [Reduction::Workgroup, Reduction::Thread] {
        let Some(gpu) = gpu(GpuOptions {
            reduction: Some(reduction),
            ..GpuOptions::default()
        }) else {
            return;
        };
        let mut tally = Tally::new(format!("large tilts, gpu, {reduction:?}"));
        for case in crate::large_tilt::cases() {
            tally.add(check(&case, &gpu));
        }
    }
}
