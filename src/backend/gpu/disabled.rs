//! The gpu backend's API without the `gpu` feature: every entry point
//! exists and returns [`Error::GpuDisabled`]; a [`GpuBackend`] cannot be made.

use super::{AdapterSummary, GpuBenchTimes, GpuOptions};
use crate::backend::{Backend, BackendInfo, StatsSink};
use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::progress::Progress;
use crate::recording::Channel;

/// Every adapter that can run the shaders: none without the feature.
pub fn adapters() -> Result<Vec<AdapterSummary>> {
    Err(Error::GpuDisabled)
}

/// The adapter `GpuBackend::new` would use: none without the feature.
pub fn probe() -> Result<AdapterSummary> {
    Err(Error::GpuDisabled)
}

/// The GPU backend; without the `gpu` feature no value of it exists.
#[derive(Debug)]
pub struct GpuBackend {
    never: std::convert::Infallible,
}

impl GpuBackend {
    /// Always [`Error::GpuDisabled`].
    pub fn new() -> Result<GpuBackend> {
        Err(Error::GpuDisabled)
    }

    /// Always [`Error::GpuDisabled`].
    pub fn with_options(_: GpuOptions) -> Result<GpuBackend> {
        Err(Error::GpuDisabled)
    }

    /// Unreachable: no backend exists.
    pub fn set_options(&mut self, _: GpuOptions) {
        match self.never {}
    }

    /// Unreachable: no backend exists.
    pub fn adapter(&self) -> &AdapterSummary {
        match self.never {}
    }

    /// Unreachable: no backend exists.
    pub fn chunk_samples(&self, _: &Channel<'_>) -> usize {
        match self.never {}
    }
}

impl Backend for GpuBackend {
    fn info(&self) -> BackendInfo {
        match self.never {}
    }

    fn stream(
        &self,
        _: &[Channel<'_>],
        _: &[Plan],
        _: &mut dyn StatsSink,
        _: &Progress,
    ) -> Result<()> {
        match self.never {}
    }
}

/// Always [`Error::GpuDisabled`].
pub fn bench_gpu(_: &[Channel<'_>], _: &[Plan]) -> Result<GpuBenchTimes> {
    Err(Error::GpuDisabled)
}
