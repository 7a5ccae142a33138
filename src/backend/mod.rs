//! The backends behind one interface, chosen once at start-up.
//!
//! A backend turns one gyro's channel and plan into a [`RevStats`] per
//! revolution of the plan, in the plan's order. The f64 [`reference`](mod@reference) is the
//! oracle; fast paths are tested against it.

pub mod cpu;
pub mod gpu;
pub mod reference;
pub mod sink;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;

pub use cpu::CpuBackend;
pub use gpu::{AdapterSummary, GpuBackend};
pub use reference::ReferenceBackend;
pub use sink::{Digest, StatsSink, StatsWriter};

/// What runs, for summaries and logs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BackendInfo {
    /// `reference`, `cpu` or `gpu`.
    pub name: &'static str,
    /// One line: the SIMD path and threads, or the adapter.
    pub detail: String,
    /// The cpu backend's instruction-set path (`avx512`, `avx2`, `portable`).
    pub simd_path: Option<&'static str>,
    /// The gpu backend's adapter.
    pub adapter: Option<AdapterSummary>,
    /// Why this path or adapter (detected, forced by an environment variable…).
    pub why: String,
}

/// What every backend does: stream each revolution's statistics into the
/// caller's sink ([`sink`]). Everything else — solving, keeping, comparing
/// — is the caller's, through the sink it passes.
pub trait Backend: Send + Sync {
    /// What runs, and why.
    fn info(&self) -> BackendInfo;

    /// Streams the [`RevStats`] of every revolution of every `plans[g]`
    /// (made for `channels[g]`) into writers from `sink`, each gyro's
    /// revolutions in order within a part. `progress` advances by each
    /// channel's bytes as its work completes.
    fn stream(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        sink: &mut dyn StatsSink,
        progress: &Progress,
    ) -> Result<()>;

    /// A short name (`reference`, `cpu`, `gpu`).
    fn name(&self) -> &'static str {
        self.info().name
    }

    /// Every gyro's statistics, kept ([`sink::collect`]).
    fn all_revolution_stats(
        &self,
        channels: &[Channel<'_>],
        plans: &[Plan],
        progress: &Progress,
    ) -> Result<Vec<Vec<RevStats>>> {
        sink::collect(plans, |s| self.stream(channels, plans, s, progress))
    }

    /// One gyro's statistics, kept.
    fn revolution_stats(&self, channel: &Channel<'_>, plan: &Plan) -> Result<Vec<RevStats>> {
        let mut all = self.all_revolution_stats(
            std::slice::from_ref(channel),
            std::slice::from_ref(plan),
            &Progress::hidden(),
        )?;
        Ok(all.pop().unwrap_or_default())
    }
}

/// Checks that a backend was given one plan per channel, each made for its
/// channel's length.
pub(crate) fn check_jobs(backend: &str, channels: &[Channel<'_>], plans: &[Plan]) -> Result<()> {
    if channels.len() != plans.len() {
        return Err(Error::Usage(format!(
            "{backend} backend: {} channels but {} plans",
            channels.len(),
            plans.len()
        )));
    }
    for (c, p) in channels.iter().zip(plans) {
        if c.len != p.channel_len() {
            return Err(Error::Usage(format!(
                "{backend} backend: gyro {} has {} samples but its plan was made for {}",
                c.index,
                c.len,
                p.channel_len()
            )));
        }
    }
    Ok(())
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
    Gpu(GpuBackend),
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
                let found = match gpu::probe() {
                    Ok(adapter) if !adapter.is_cpu => match GpuBackend::new() {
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
                let gpu = GpuBackend::new().map_err(|e| Error::BackendUnavailable {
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
