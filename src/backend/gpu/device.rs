//! The gpu backend on a wgpu device (the `gpu` feature): the context made
//! once, the [`Backend`] that streams the device's statistics into the
//! caller's sink, and the bench entry point.

use super::{AdapterSummary, GpuBenchTimes, GpuOptions, context, host, run, supports};
use crate::backend::{Backend, BackendInfo, StatsSink};
use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Channel;

/// Size in bytes of the `Params` uniform the shaders declare (tests check the
/// WGSL struct against it).
pub const PARAMS_SIZE: usize = std::mem::size_of::<context::Params>();

/// Size in bytes of one `Partial` the reduce passes write (tests check the
/// WGSL struct against it: the host casts the read-back buffer to it).
pub const PARTIAL_SIZE: usize = std::mem::size_of::<context::Partial>();

/// Every adapter that can run the shaders, best first (for `spinoff adapters`
/// and CI logs); empty when there is none.
pub fn adapters() -> Result<Vec<AdapterSummary>> {
    Ok(context::adapters())
}

/// The adapter `GpuBackend::new` would use, without creating a device.
pub fn probe() -> Result<AdapterSummary> {
    context::probe()
}

/// The GPU backend: one wgpu context (device, queue, pipelines, buffers),
/// made once and reused for every channel and call.
pub struct GpuBackend {
    ctx: Box<context::Context>,
    options: GpuOptions,
}

impl std::fmt::Debug for GpuBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuBackend")
            .field("adapter", self.adapter())
            .finish()
    }
}

impl GpuBackend {
    /// The backend on the first suitable adapter (see the module docs), or
    /// [`Error::NoAdapter`] / [`Error::Gpu`] saying why not.
    pub fn new() -> Result<GpuBackend> {
        GpuBackend::with_options(GpuOptions::default())
    }

    /// [`GpuBackend::new`] with explicit options.
    pub fn with_options(options: GpuOptions) -> Result<GpuBackend> {
        let ctx = Box::new(context::Context::new(&options)?);
        Ok(GpuBackend { ctx, options })
    }

    /// Replaces the options of later runs (the context and adapter stay).
    pub fn set_options(&mut self, options: GpuOptions) {
        self.options = options;
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.ctx.adapter
    }

    /// Samples per chunk the backend would use for `channel` (after limits and options).
    pub fn chunk_samples(&self, channel: &Channel<'_>) -> usize {
        run::Caps::new(&self.ctx, &self.options).samples(host::Format::of(channel))
    }
}

impl Backend for GpuBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            name: "gpu",
            detail: format!("wgpu compute on {}", self.adapter()),
            simd_path: None,
            adapter: Some(self.adapter().clone()),
            why: self.ctx.why.clone(),
        }
    }

    fn stream(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        sink: &mut dyn StatsSink,
        progress: &Progress,
    ) -> Result<()> {
        crate::backend::check_jobs("gpu", channels, plans)?;
        for c in channels {
            supports(c).map_err(|reason| Error::BackendUnavailable {
                backend: "gpu".into(),
                reason,
            })?;
        }
        let run = run::run(
            &self.ctx,
            &self.options,
            channels,
            plans,
            run::Mode::Full,
            progress,
        )?;
        // One part per gyro: the device's results come back whole.
        let parts = crate::backend::sink::one_part_per_gyro(plans);
        let mut writers = sink.writers(&parts)?;
        for ((plan, stats), writer) in plans.iter().zip(&run.stats).zip(&mut writers) {
            for (rev, st) in plan.revolutions().iter().zip(stats) {
                writer.push(&rev, st);
            }
        }
        Ok(())
    }
}

/// Benchmarks the GPU backend on `channels`: kernel-only (data resident),
/// end-to-end from the mmap, and upload alone, in one run on one context.
pub fn bench_gpu(channels: &[Channel<'_>], plans: &[Plan]) -> Result<GpuBenchTimes> {
    let gpu = GpuBackend::new()?;
    let input_bytes = channels.iter().map(|c| c.bytes()).sum();
    let hidden = Progress::hidden();
    let time = |mode| -> Result<(f64, u64)> {
        let t = std::time::Instant::now();
        let r = run::run(&gpu.ctx, &gpu.options, channels, plans, mode, &hidden)?;
        Ok((t.elapsed().as_secs_f64(), r.uploaded_bytes))
    };
    // End-to-end first (it also leaves data resident for the kernel-only run).
    let (end_to_end_s, _) = time(run::Mode::Full)?;
    let (kernel_s, _) = time(run::Mode::KernelOnly)?;
    let (upload_s, uploaded_bytes) = time(run::Mode::UploadOnly)?;
    Ok(GpuBenchTimes {
        kernel_s,
        end_to_end_s,
        upload_s,
        uploaded_bytes,
        upload_gb_per_s: uploaded_bytes as f64 / upload_s.max(1e-12) / 1e9,
        input_bytes,
        adapter: gpu.adapter().clone(),
    })
}
