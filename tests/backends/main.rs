//! The fast paths against the f64 reference: the cpu backend on every SIMD
//! path and the gpu backend (lavapipe in CI), through one harness
//! (`tests/harness`), plus the shaders' validation and the backend choice.

#[path = "../common/mod.rs"]
mod common;
#[path = "../harness/mod.rs"]
mod harness;

mod cpu_dirty;
mod cpu_dispatch;
mod cpu_edges;
mod cpu_groups;
mod cpu_props;
mod cpu_rows;
mod cpu_wrap;
mod equivalence;
mod gpu;
mod gpu_device;
mod gpu_shaders;
mod invalid_samples;
mod large_tilt;
mod phase_channel;
