//! The backends behind one interface, chosen once at start-up.
//!
//! A backend turns one gyro's channel and plan into a [`RevStats`] per
//! revolution of the plan, in the plan's order. The f64 [`reference`](mod@reference) is the
//! oracle; fast paths are tested against it.

pub mod cpu;
pub mod reference;

use std::ops::Range;

use crate::error::{Error, Result};
use crate::manifest::Site;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Channel;
use crate::solve::RevolutionRow;
use crate::stats::RevStats;

pub use cpu::CpuBackend;
pub use reference::ReferenceBackend;

/// What every backend does.
pub trait Backend: Send + Sync {
    /// A short name (`reference`, `cpu`, `gpu`).
    fn name(&self) -> &'static str;

    /// One line saying what runs (SIMD path, adapter…), for summaries.
    fn describe(&self) -> String;

    /// The GPU adapter the backend runs on, if it is a GPU backend.
    fn adapter(&self) -> Option<crate::gpu::AdapterSummary> {
        None
    }

    /// The statistics of every revolution of `plan`, in order.
    fn revolution_stats(&self, channel: &Channel<'_>, plan: &Plan) -> Result<Vec<RevStats>>;

    /// All gyros of a recording at once; backends that gain from seeing every
    /// channel (sample-major SIMD, GPU batching) override this.
    /// `progress` is advanced by each channel's bytes as it completes.
    fn all_revolution_stats(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        progress: &Progress,
    ) -> Result<Vec<Vec<RevStats>>> {
        channels
            .iter()
            .zip(plans)
            .map(|(c, p)| {
                let stats = self.revolution_stats(c, p);
                progress.advance(c.bytes());
                stats
            })
            .collect()
    }

    /// Every gyro's solved rows, gyro-major, and each gyro's range of them:
    /// [`Backend::all_revolution_stats`] through the shared solve
    /// ([`crate::solve::solve_rows`]). The cpu backend overrides it to solve
    /// each revolution as its statistics are made, with the same
    /// [`crate::solve::RowMaker`], so the rows are the same bits.
    fn all_revolution_rows(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        site: Option<&Site>,
        progress: &Progress,
    ) -> Result<(Vec<RevolutionRow>, Vec<Range<usize>>)> {
        let stats = self.all_revolution_stats(channels, plans, progress)?;
        Ok(crate::solve::solve_rows(plans, &stats, site))
    }
}

/// [`Backend::revolution_stats`] for a backend whose work is organised in
/// [`Backend::all_revolution_stats`]: the one channel as a recording of one.
pub(crate) fn one_channel_via_all<B: Backend + ?Sized>(
    backend: &B,
    channel: &Channel<'_>,
    plan: &Plan,
) -> Result<Vec<RevStats>> {
    let mut all = backend.all_revolution_stats(
        std::slice::from_ref(channel),
        std::slice::from_ref(plan),
        &Progress::hidden(),
    )?;
    Ok(all.pop().unwrap_or_default())
}

/// The backend asked for on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The best available: a real GPU, else the CPU backend, else the reference.
    Auto,
    /// The scalar f64 oracle.
    Reference,
    /// rayon + SIMD.
    Cpu,
    /// WGSL compute through wgpu.
    Gpu,
}

/// The chosen backend, made once.
pub enum Engine {
    /// The f64 reference.
    Reference(ReferenceBackend),
    /// rayon + SIMD on the CPU.
    Cpu(CpuBackend),
    /// WGSL compute through wgpu.
    Gpu(crate::gpu::GpuBackend),
}

impl Engine {
    /// Makes the backend `kind` names; returns it with a sentence saying what
    /// was chosen and why.
    pub fn select(kind: BackendKind) -> Result<(Engine, String)> {
        match kind {
            BackendKind::Reference => Ok((
                Engine::Reference(ReferenceBackend::new()),
                "reference backend (f64 scalar oracle), as asked".into(),
            )),
            BackendKind::Auto => {
                // Prefer a real GPU; a CPU emulation (lavapipe) is slower than the cpu backend.
                let found = match crate::gpu::probe() {
                    Ok(adapter) if !adapter.is_cpu => match crate::gpu::GpuBackend::new() {
                        Ok(gpu) => {
                            let why = format!(
                                "auto: found the GPU adapter {adapter}, using the gpu backend"
                            );
                            return Ok((Engine::Gpu(gpu), why));
                        }
                        Err(e) => format!("the GPU adapter {adapter} failed to open ({e})"),
                    },
                    Ok(adapter) => format!("the only GPU adapter is {adapter}, a CPU emulation"),
                    Err(e) => e.to_string(),
                };
                let cpu = CpuBackend::new();
                let why = format!(
                    "auto: {found}; using the cpu backend ({})",
                    cpu.path().detail()
                );
                Ok((Engine::Cpu(cpu), why))
            }
            BackendKind::Cpu => {
                let cpu = CpuBackend::new();
                let why = format!("cpu backend ({}), as asked", cpu.path().detail());
                Ok((Engine::Cpu(cpu), why))
            }
            BackendKind::Gpu => {
                let gpu = crate::gpu::GpuBackend::new().map_err(|e| Error::BackendUnavailable {
                    backend: "gpu".into(),
                    reason: format!("{e}; use --backend cpu"),
                })?;
                let why = format!("gpu backend on the adapter {}, as asked", gpu.adapter());
                Ok((Engine::Gpu(gpu), why))
            }
        }
    }

    /// The backend as a trait object.
    pub fn backend(&self) -> &dyn Backend {
        match self {
            Engine::Reference(b) => b,
            Engine::Cpu(b) => b,
            Engine::Gpu(b) => b,
        }
    }
}
