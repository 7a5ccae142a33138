//! The wgpu context: adapter choice, device, queue, the four pipelines with
//! explicit bind-group layouts, and error capture (validation, out of memory,
//! device loss become [`Error::Gpu`], never panics).

use std::sync::{Arc, Mutex};

use super::{AdapterSummary, GpuOptions};
use crate::error::{Error, Result};

/// The uniform every pass reads; the layout of `Params` in the shaders.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Params {
    /// Cubic weights (w0, w1, w2, w3) of the lag h.
    pub half_w: [f32; 4],
    /// Cubic weights of the lag 2h.
    pub full_w: [f32; 4],
    /// Samples loaded in the chunk.
    pub len: u32,
    /// Samples (from the chunk's first) whose invalid flags this chunk reports.
    pub owned: u32,
    /// Blocks of 256 samples in the chunk.
    pub blocks: u32,
    /// Sample format on the device ([`super::host::Format`]).
    pub format: u32,
    /// 1 when native angle input wraps.
    pub wrap: u32,
    /// Whole samples of h.
    pub half_whole: u32,
    /// Whole samples of 2h.
    pub full_whole: u32,
    /// Bit 0: h is fractional; bit 1: 2h is.
    pub frac_mask: u32,
    /// Work items of `reduce`.
    pub n_items: u32,
    /// Positions of `picks`.
    pub n_picks: u32,
    /// Workgroups per row of a 2-D dispatch.
    pub groups_x: u32,
    /// Padding.
    pub pad0: u32,
    /// The wrap period in stored units, split: P = P_hi + P_lo.
    pub period_hi: f32,
    /// See `period_hi`.
    pub period_lo: f32,
    /// 1/P.
    pub inv_period: f32,
    /// 1.0 (keeps TwoSum from being folded, see stencil.wgsl).
    pub one: f32,
}

/// A work item of `reduce`: a run of window starts of one revolution.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Item {
    /// First window start, chunk-local.
    pub start: u32,
    /// Window starts.
    pub count: u32,
    /// Offset of the first in its revolution (index into the phase table).
    pub table_offset: u32,
    /// Padding.
    pub pad: u32,
}

/// One work item's sums, in stored units, each as an unevaluated f32 pair
/// `hi + lo` (compensated sums: stencil.wgsl says why).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Partial {
    pub y_cos: [f32; 2],
    pub y_sin: [f32; 2],
    pub y2: [f32; 2],
    pub rate: [f32; 2],
}

impl Partial {
    /// A pair's value in f64.
    pub fn sum(pair: [f32; 2]) -> f64 {
        f64::from(pair[0]) + f64::from(pair[1])
    }
}

/// Device, queue, pipelines; made once.
pub(crate) struct Context {
    pub adapter: AdapterSummary,
    /// Why this adapter: named by `WGPU_ADAPTER_NAME`, or the best found.
    pub why: String,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub limits: wgpu::Limits,
    pub prep_layout: wgpu::BindGroupLayout,
    pub reduce_layout: wgpu::BindGroupLayout,
    pub picks_layout: wgpu::BindGroupLayout,
    pub prep: wgpu::ComputePipeline,
    pub prep_serial: wgpu::ComputePipeline,
    pub block_scan: wgpu::ComputePipeline,
    pub reduce: wgpu::ComputePipeline,
    pub reduce_serial: wgpu::ComputePipeline,
    pub picks: wgpu::ComputePipeline,
    /// Default device bytes of samples per chunk.
    pub chunk_bytes: u64,
    /// The buffers of the two slots, grown on demand, reused across calls.
    pub slots: Mutex<Option<super::run::Slots>>,
    errors: Arc<Mutex<Vec<String>>>,
    lost: Arc<Mutex<Option<String>>>,
}

fn summary(info: &wgpu::AdapterInfo) -> AdapterSummary {
    let device_type = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => "discrete",
        wgpu::DeviceType::IntegratedGpu => "integrated",
        wgpu::DeviceType::VirtualGpu => "virtual",
        wgpu::DeviceType::Cpu => "cpu",
        wgpu::DeviceType::Other => "other",
    };
    let driver = match (info.driver.is_empty(), info.driver_info.is_empty()) {
        (true, true) => "unknown".to_string(),
        (false, true) => info.driver.clone(),
        (true, false) => info.driver_info.clone(),
        (false, false) => format!("{} {}", info.driver, info.driver_info),
    };
    AdapterSummary {
        name: info.name.clone(),
        backend: info.backend.to_str().to_string(),
        device_type: device_type.to_string(),
        driver,
        is_cpu: info.device_type == wgpu::DeviceType::Cpu,
    }
}

/// The APIs spinoff looks for adapters on: Vulkan, Metal, DX12. Not OpenGL:
/// its compute is a downlevel subset, and wgpu's EGL probe connects to a
/// Wayland display, which prints `error: XDG_RUNTIME_DIR is invalid or not
/// set in the environment` on stderr on every headless machine (a
/// successful run must not print an `error` line).
const APIS: wgpu::Backends = wgpu::Backends::PRIMARY;

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    // `WGPU_BACKEND` may narrow the choice further, never widen it to GL.
    desc.backends &= APIS;
    wgpu::Instance::new(desc)
}

/// Adapters that can run the shaders, best first.
fn suitable(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    let mut adapters: Vec<wgpu::Adapter> = pollster::block_on(instance.enumerate_adapters(APIS))
        .into_iter()
        .filter(|a| {
            let down = a.get_downlevel_capabilities();
            let limits = a.limits();
            down.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
                && limits.max_storage_buffers_per_shader_stage >= 6
                && limits.max_compute_invocations_per_workgroup >= 256
        })
        .collect();
    let rank = |a: &wgpu::Adapter| {
        let info = a.get_info();
        let kind = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let api = match info.backend {
            wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
            _ => 1,
        };
        (kind, api)
    };
    adapters.sort_by_key(rank);
    adapters
}

/// The adapter to use: `WGPU_ADAPTER_NAME` (substring, any case) if set, else the best.
fn choose(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    let adapters = suitable(instance);
    let names = || {
        adapters
            .iter()
            .map(|a| summary(&a.get_info()).to_string())
            .collect::<Vec<_>>()
            .join("; ")
    };
    if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
        let lower = wanted.to_lowercase();
        return adapters
            .iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&lower))
            .cloned()
            .ok_or_else(|| {
                Error::NoAdapter(format!(
                    "WGPU_ADAPTER_NAME={wanted:?} matches none of the adapters found: [{}]",
                    names()
                ))
            });
    }
    adapters.into_iter().next().ok_or_else(|| {
        Error::NoAdapter(format!(
            "no adapter with compute shaders for the backends {} (WGPU_BACKEND); on Linux, install a Vulkan driver (mesa-vulkan-drivers provides lavapipe) and libvulkan1",
            std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "all".into())
        ))
    })
}

/// Every suitable adapter, best first.
pub(crate) fn adapters() -> Vec<AdapterSummary> {
    suitable(&instance())
        .iter()
        .map(|a| summary(&a.get_info()))
        .collect()
}

/// What [`Context::new`] would run on.
pub(crate) fn probe() -> Result<AdapterSummary> {
    Ok(summary(&choose(&instance())?.get_info()))
}

/// Blocks on an error scope's result.
fn scoped<T>(device: &wgpu::Device, what: &str, f: impl FnOnce() -> T) -> Result<T> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let value = f();
    let v = pollster::block_on(validation.pop());
    let o = pollster::block_on(oom.pop());
    match (o, v) {
        (Some(e), _) => Err(Error::Gpu(format!(
            "out of GPU memory {what}: {e} (lower SPINOFF_GPU_CHUNK_MIB, or use --backend cpu)"
        ))),
        (None, Some(e)) => Err(Error::Gpu(format!("{what}: {e}"))),
        (None, None) => Ok(value),
    }
}

/// `bytes` within the adapter's binding and buffer limits, at least 64 KiB, in whole 2 KiB.
fn clamp_chunk_bytes(limits: &wgpu::Limits, bytes: u64) -> u64 {
    let cap = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    bytes.min(cap).max(64 << 10) & !2047
}

impl Context {
    /// [`clamp_chunk_bytes`] for this adapter.
    pub fn clamp_chunk_bytes(&self, bytes: u64) -> u64 {
        clamp_chunk_bytes(&self.limits, bytes)
    }

    /// Chooses the adapter and makes the device and pipelines.
    pub fn new(options: &GpuOptions) -> Result<Context> {
        let instance = instance();
        let adapter = choose(&instance)?;
        let info = adapter.get_info();
        let summary = summary(&info);
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("spinoff"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            memory_hints: wgpu::MemoryHints::Performance,
            ..Default::default()
        }))
        .map_err(|e| Error::Gpu(format!("cannot open a device on {summary}: {e}")))?;

        let errors: Arc<Mutex<Vec<String>>> = Arc::default();
        let lost: Arc<Mutex<Option<String>>> = Arc::default();
        {
            let errors = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut v) = errors.lock() {
                    v.push(e.to_string());
                }
            }));
            let lost = lost.clone();
            device.set_device_lost_callback(move |reason, message| {
                if let Ok(mut l) = lost.lock() {
                    *l = Some(format!("{reason:?}: {message}"));
                }
            });
        }

        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let uniform = wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<Params>() as u64),
            },
            count: None,
        };
        let built = scoped(&device, "building the pipelines", || {
            let prep_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("prep layout"),
                entries: &[
                    uniform,
                    storage(1, true),
                    storage(2, false),
                    storage(3, false),
                    storage(4, false),
                    storage(5, false),
                ],
            });
            let reduce_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("reduce layout"),
                entries: &[
                    uniform,
                    storage(1, true),
                    storage(2, true),
                    storage(3, true),
                    storage(4, true),
                    storage(5, true),
                    storage(6, false),
                ],
            });
            let picks_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("picks layout"),
                entries: &[
                    uniform,
                    storage(1, true),
                    storage(2, true),
                    storage(3, true),
                    storage(7, true),
                    storage(8, false),
                ],
            });
            let module = |label: &str, wgsl: &'static str| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(wgsl.into()),
                })
            };
            let prep_module = module("prep.wgsl", super::PREP_WGSL);
            let stencil_module = module("stencil.wgsl", super::STENCIL_WGSL);
            let pipeline =
                |layout: &wgpu::BindGroupLayout, module: &wgpu::ShaderModule, entry: &str| {
                    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                        label: Some(entry),
                        bind_group_layouts: &[Some(layout)],
                        immediate_size: 0,
                    });
                    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(entry),
                        layout: Some(&pl),
                        module,
                        entry_point: Some(entry),
                        compilation_options: Default::default(),
                        cache: None,
                    })
                };
            let prep = pipeline(&prep_layout, &prep_module, "prep");
            let prep_serial = pipeline(&prep_layout, &prep_module, "prep_serial");
            let block_scan = pipeline(&prep_layout, &prep_module, "block_scan");
            let reduce = pipeline(&reduce_layout, &stencil_module, "reduce");
            let reduce_serial = pipeline(&reduce_layout, &stencil_module, "reduce_serial");
            let picks = pipeline(&picks_layout, &stencil_module, "picks");
            let layouts = (prep_layout, reduce_layout, picks_layout);
            (
                layouts,
                (prep, prep_serial, block_scan),
                (reduce, reduce_serial),
                picks,
            )
        })?;
        let (
            (prep_layout, reduce_layout, picks_layout),
            (prep, prep_serial, block_scan),
            (reduce, reduce_serial),
            picks,
        ) = built;

        let default_bytes = match std::env::var("SPINOFF_GPU_CHUNK_MIB")
            .ok()
            .and_then(|s| s.parse::<u64>().ok())
        {
            Some(mib) => mib.max(1) << 20,
            None if summary.is_cpu => 32 << 20,
            None => 256 << 20,
        };
        let chunk_bytes = clamp_chunk_bytes(&limits, options.chunk_bytes.unwrap_or(default_bytes));
        let why = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(name) => format!("named by WGPU_ADAPTER_NAME={name:?}"),
            Err(_) => "the best suitable adapter found (discrete, integrated, virtual, other, then CPU emulation)".into(),
        };
        Ok(Context {
            adapter: summary,
            why,
            device,
            queue,
            limits,
            prep_layout,
            reduce_layout,
            picks_layout,
            prep,
            prep_serial,
            block_scan,
            reduce,
            reduce_serial,
            picks,
            chunk_bytes,
            slots: Mutex::new(None),
            errors,
            lost,
        })
    }

    /// Workgroups per row of a 2-D dispatch.
    pub fn groups_x(&self) -> u32 {
        self.limits.max_compute_workgroups_per_dimension.min(65_535)
    }

    /// The 2-D dispatch size for `n` workgroups.
    pub fn dispatch_dims(&self, n: u32) -> (u32, u32) {
        let gx = self.groups_x();
        (n.min(gx), n.div_ceil(gx))
    }

    /// Returns the first error the device reported since the last check.
    pub fn check(&self) -> Result<()> {
        if let Some(reason) = self.lost.lock().ok().and_then(|l| l.clone()) {
            return Err(Error::Gpu(format!(
                "the device was lost ({reason}) on {}",
                self.adapter
            )));
        }
        let mut errors = self
            .errors
            .lock()
            .map_err(|_| Error::Gpu("error log poisoned".into()))?;
        if let Some(first) = errors.first().cloned() {
            let more = errors.len() - 1;
            errors.clear();
            return Err(Error::Gpu(if more > 0 {
                format!("{first} (and {more} more)")
            } else {
                first
            }));
        }
        Ok(())
    }

    /// Blocks until `submission` has completed and its callbacks have run.
    pub fn wait(&self, submission: wgpu::SubmissionIndex) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission),
                timeout: None,
            })
            .map_err(|e| Error::Gpu(format!("waiting for the GPU: {e}")))?;
        self.check()
    }

    /// Runs `f` inside out-of-memory and validation error scopes.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T> {
        scoped(&self.device, what, f)
    }
}
