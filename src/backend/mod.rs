//! The backends behind one interface, chosen once at start-up.
//!
//! A backend turns one gyro's channel and plan into a [`RevStats`] per
//! revolution of the plan, in the plan's order. The f64 [`reference`] is the
//! oracle; fast paths are tested against it.

pub mod cpu;
pub mod reference;

use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;

pub use cpu::CpuBackend;
pub use reference::ReferenceBackend;

/// What every backend does.
pub trait Backend: Send + Sync {
    /// A short name (`reference`, `cpu`, `gpu`).
    fn name(&self) -> &'static str;

    /// One line saying what runs (SIMD path, adapter…), for summaries.
    fn describe(&self) -> String;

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
                let cpu = CpuBackend::new();
                let why = format!("auto: no GPU backend available, using the cpu backend ({})", cpu.path().detail());
                Ok((Engine::Cpu(cpu), why))
            }
            BackendKind::Cpu => {
                let cpu = CpuBackend::new();
                let why = format!("cpu backend ({}), as asked", cpu.path().detail());
                Ok((Engine::Cpu(cpu), why))
            }
            BackendKind::Gpu => Err(Error::BackendUnavailable {
                backend: "gpu".into(),
                reason: "the GPU backend is not implemented yet; use --backend reference".into(),
            }),
        }
    }

    /// The backend as a trait object.
    pub fn backend(&self) -> &dyn Backend {
        match self {
            Engine::Reference(b) => b,
            Engine::Cpu(b) => b,
        }
    }
}
