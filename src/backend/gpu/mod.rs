//! The `gpu` backend: the reference's [`RevStats`] computed by WGSL compute
//! shaders (`shaders/prep.wgsl`, `shaders/stencil.wgsl`) through wgpu, for
//! recordings far larger than GPU memory.
//!
//! # What runs where
//! - **Host, once per gyro** (f64): the phase tables `cos βk`, `sin βk`
//!   (`β = ωr/fs`, `k` the window's offset in its revolution) and their
//!   products' prefix sums. `Σcos²φ`, `Σsin²φ`, `Σcos φ sin φ` never touch the
//!   GPU: they do not depend on the data. WGSL's `sin`/`cos` are never used.
//! - **GPU, per chunk**: `prep` (wrap counts and non-finite counts per block of
//!   256 samples), `block_scan` (the blocks' prefix), `reduce` (one workgroup
//!   per run of ≤ 1024 window starts of one revolution: Σ y·cos βk, Σ y·sin βk,
//!   Σ y², Σ (θ(t+2h) − θ(t)) by tree reduction) or `reduce_serial` (the
//!   same, one thread per run of ≤ 256, no barriers: see [`Reduction`]),
//!   `picks` (y at the quarter-phase window starts).
//! - **Host, per revolution** (f64): partials summed, rotated by the
//!   revolution's start phase α (`cos(α+βk) = cos α cos βk − sin α sin βk`),
//!   scaled to radians; picks interpolated; invalid counts from the per-block
//!   counts (exact host counts only in blocks that hold a non-finite sample).
//!
//! # Streaming
//! Each gyro's window starts are cut into chunks at revolution starts (a
//! revolution longer than a chunk is split; its partials add up on the host).
//! A chunk holds its window starts plus a halo of the stencil's reach
//! (2h, + 2 for a fractional lag). Its size comes from the adapter's limits
//! (`max_storage_buffer_binding_size`, `max_buffer_size`), capped at
//! [`GpuOptions::chunk_bytes`]; dispatches past
//! `max_compute_workgroups_per_dimension` groups go 2-D. Two slots, each with
//! a mapped staging buffer, device buffers, bind groups and a read-back
//! buffer, alternate: while the GPU uploads and computes chunk c, the host
//! copies chunk c+1 from the mmap into the other slot's staging buffer and
//! then reads chunk c−1's results. (wgpu has one queue, so on the device the
//! copy of chunk c+1 follows the compute of chunk c; what overlaps is the
//! host's mmap reads and read-back handling with the device's work.)
//!
//! # Inputs on the device, and why they are exact
//! WGSL has no f64, so no global f32 angle is ever formed.
//! - `<f4`, `<i4`, `<i2` **angle** samples go up as stored (`<i2` two per
//!   word). The shader forms each first difference `θ[a] − θ[b]` as an
//!   unevaluated sum hi + lo that is exact: TwoSum for f32; a wrapping i32
//!   difference split at bit 8 for integers. Wrapped input is unwrapped
//!   exactly as the reference does, with integer wrap counts
//!   `m[i] = floor((x[i] − x[i−1])/P + ½)` scanned per chunk (exact), and the
//!   correction −k·P applied through the split period P = P_hi + P_lo (DESIGN
//!   §3: `hi − k·P_hi` is exact by Sterbenz when the true difference is small).
//!   Units are converted to radians on the host, after the cancellation.
//! - `<f8` angle, and **rate** and **delta-angle** input of any dtype: the host
//!   rebuilds θ relative to the chunk's first sample in f64 exactly as the
//!   reference does (unwrap, trapezoid, running sum; non-finite samples
//!   contribute 0) and uploads it as (hi, lo) f32 pairs (8 bytes a sample, no
//!   more than the `<f8` input). This costs one host pass; it is the price of
//!   matching the reference, and it is measured by `spinoff bench`.
//!
//! # Precision against the targets (tilt 0.01 µrad, rate offset 10⁻⁶ relative)
//! Let d be the largest first difference |θ(t+h) − θ(t)| of a revolution (the
//! rate offset times T/2, plus the signal). Per window start:
//! - native input: each difference is exact as hi + lo; `D = B − 2A` is formed
//!   with TwoSum, so y carries one f32 rounding of itself plus the f32 rounding
//!   of lo terms: |δy| ≤ 2⁻²⁴·|y| + 2⁻²⁴·d·2⁻²⁴ (if a compiler nonetheless
//!   folded TwoSum's error terms, y would still be within 2⁻²⁴·d/2:
//!   0.01 µrad up to d ≈ 0.3 rad, against d = 0.055 rad for the patent's
//!   ψ = 1° misalignment at 2 rotations/s);
//! - fractional lags add the interpolation terms `w·(θ[j±1] − θ[j])` in f32:
//!   ≤ 3·2⁻²⁴ of a one-sample step;
//! - DF input (hi, lo) represents chunk-relative θ to 2⁻⁴⁸·|θ|: 1.2·10⁻¹⁰ rad
//!   at |θ| = 3.5·10⁴ rad, far past any chunk's drift.
//!
//! Sums: each product `y·cos βk`, `y·sin βk`, `y²` is formed exactly as a
//! (hi, lo) pair (Dekker's product on Veltkamp's split) and summed in
//! double-f32 (TwoSum at every step, 4 terms per thread then a 256-way tree;
//! or, in [`Reduction::Thread`], up to 256 terms in one thread): relative
//! 2⁻⁴⁰ of `Σ|y|`; partials add in f64. The weights are the f32 table's,
//! whose sums the host turns into the f64 table's
//! ([`crate::phase::PhaseTable::to_f64_weights`]) before the solve, so that
//! `Σy²` and the fitted energy refer to the same weights: the residual, their
//! near-complete difference, then carries no first-order rounding (products
//! rounded each on its own left ~10⁻⁴ of the tilt in it: 0.95 µrad at
//! 0.01 rad, `tests/backends/large_tilt.rs`). The tilt `C ≈ (2/n)Σ y cos φ`
//! errs by ≤ (4/π)·max|δy|: 10⁻¹⁰ rad for a 100 µrad signal. The rate sums
//! are reduced in double-f32 as well.
//! The tests assert the 0.01 µrad and 10⁻⁶ targets directly.
//!
//! # Selection
//! `GpuBackend::new` takes the adapter named by `WGPU_ADAPTER_NAME` (a
//! case-insensitive substring) when set, else the best one (discrete,
//! integrated, virtual, other, then CPU emulation), from the backends
//! `WGPU_BACKEND` allows. [`probe`] says what exists without making a device,
//! so `--backend auto` can prefer a real GPU and otherwise use the CPU.
//!
//! Without the `gpu` cargo feature the API exists and returns
//! [`Error::GpuDisabled`].

use serde::Serialize;

use crate::recording::Channel;

#[cfg(feature = "gpu")]
mod chunks;
#[cfg(feature = "gpu")]
mod context;
#[cfg(feature = "gpu")]
mod device;
#[cfg(not(feature = "gpu"))]
mod disabled;
#[cfg(feature = "gpu")]
mod host;
#[cfg(feature = "gpu")]
mod run;

#[cfg(feature = "gpu")]
pub use device::{GpuBackend, PARAMS_SIZE, PARTIAL_SIZE, adapters, bench_gpu, probe};
#[cfg(not(feature = "gpu"))]
pub use disabled::{GpuBackend, adapters, bench_gpu, probe};

/// The WGSL of the `prep` passes: the shared declarations, then the passes.
pub const PREP_WGSL: &str = concat!(
    include_str!("../../../shaders/common.wgsl"),
    include_str!("../../../shaders/prep.wgsl")
);
/// The WGSL of the `reduce` and `picks` passes: the shared declarations, then the passes.
pub const STENCIL_WGSL: &str = concat!(
    include_str!("../../../shaders/common.wgsl"),
    include_str!("../../../shaders/stencil.wgsl")
);

/// How `reduce` sums a revolution's window starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduction {
    /// One workgroup per run of ≤ 1024 window starts, a shared-memory tree
    /// (coalesced loads; for long revolutions on a GPU).
    Workgroup,
    /// One thread per run of ≤ 256 window starts, no barriers (for short
    /// revolutions, and for CPU emulations where barriers are expensive).
    Thread,
}

/// Knobs of the GPU backend; the defaults suit production.
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Device bytes of samples per chunk (default: 256 MiB on a GPU, 32 MiB on
    /// a CPU emulation, or `SPINOFF_GPU_CHUNK_MIB`; always within the
    /// adapter's limits).
    pub chunk_bytes: Option<u64>,
    /// Force at most this many samples per chunk (tests: many chunks, halos).
    pub chunk_samples: Option<usize>,
    /// Force a reduction (default: [`Reduction::Thread`] on a CPU emulation
    /// or below 1024 samples per revolution, else [`Reduction::Workgroup`]).
    pub reduction: Option<Reduction>,
    /// Fill the staging and storage buffers with NaN (all-ones bytes) before
    /// every chunk, so that a read of anything not written fails loudly.
    pub poison: bool,
}

/// The adapter a GPU backend runs on (recorded in summaries).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct AdapterSummary {
    /// Adapter name, e.g. `NVIDIA H100 80GB HBM3` or `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Graphics API: `vulkan`, `metal`, `dx12`, `gl`.
    pub backend: String,
    /// Kind: `discrete`, `integrated`, `virtual`, `cpu`, `other`.
    pub device_type: String,
    /// Driver name and version as the driver reports them.
    pub driver: String,
    /// Whether this is a CPU emulation (lavapipe, WARP, SwiftShader).
    pub is_cpu: bool,
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}, driver {})",
            self.name, self.device_type, self.backend, self.driver
        )
    }
}

/// What [`bench_gpu`] measured, all in one run.
#[derive(Clone, Debug, Serialize)]
pub struct GpuBenchTimes {
    /// Compute passes over every chunk with the data already on the device, s.
    pub kernel_s: f64,
    /// The whole path from the mmap (host copy, upload, compute, read-back), s.
    pub end_to_end_s: f64,
    /// Host copy from the mmap plus upload, without compute, s.
    pub upload_s: f64,
    /// Bytes uploaded to the device (8 per sample for host-rebuilt θ).
    pub uploaded_bytes: u64,
    /// `uploaded_bytes / upload_s`, GB/s.
    pub upload_gb_per_s: f64,
    /// Input bytes.
    pub input_bytes: u64,
    /// The adapter.
    pub adapter: AdapterSummary,
}

/// Whether the GPU path matches the reference for this channel's input, and
/// how it uploads it (the `Err` says why not).
pub fn supports(channel: &Channel<'_>) -> std::result::Result<(), String> {
    if !(channel.scale_to_rad.is_finite() && channel.scale_to_rad > 0.0) {
        return Err(format!(
            "scale {} rad per unit is not usable",
            channel.scale_to_rad
        ));
    }
    Ok(())
}
