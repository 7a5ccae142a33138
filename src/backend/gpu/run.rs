//! The streaming pipeline: two slots of buffers alternate over the chunks of
//! every channel, so that the host's copy from the mmap and read-back of one
//! chunk overlap the device's work on the other; then the f64 host assembly
//! of each revolution's statistics.

use std::sync::{Arc, Mutex};

use super::chunks::{BLOCK, Chunk, SERIAL_TILE, TILE, plan_chunks};
use super::context::{Context, Item, Params, Partial};
use super::host::{Format, native_bytes, theta_df};
use super::{GpuOptions, Reduction};
use crate::error::{Error, Result};
use crate::phase::{self, PhaseTable, Rotation};
use crate::plan::{Lag, Plan};
use crate::progress::Progress;
use crate::recording::Channel;
use crate::stats::RevStats;

/// What a run does (benchmarks time the parts apart).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    /// Everything: host copy, upload, compute, read-back, assembly.
    Full,
    /// Compute and read-back only, on whatever the device buffers hold (the
    /// data-resident kernel time); results are discarded.
    KernelOnly,
    /// Host copy and upload only.
    UploadOnly,
}

/// A run's results.
pub(crate) struct RunOutput {
    /// Per channel, per revolution (empty unless [`Mode::Full`]).
    pub stats: Vec<Vec<RevStats>>,
    /// Bytes copied to the device.
    pub uploaded_bytes: u64,
}

/// Buffer capacities, from the adapter's limits and the options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Caps {
    /// Bytes of the samples and staging buffers (and of the wrap counts).
    pub bytes: u64,
    /// A forced limit on samples per chunk.
    pub forced: Option<usize>,
    /// Work items per chunk.
    pub items: usize,
    /// Pick positions per chunk.
    pub picks: usize,
    /// Blocks per chunk.
    pub blocks: usize,
}

impl Caps {
    pub fn new(ctx: &Context, options: &GpuOptions) -> Caps {
        let mut bytes = options
            .chunk_bytes
            .map_or(ctx.chunk_bytes, |b| ctx.clamp_chunk_bytes(b));
        if let Some(n) = options.chunk_samples {
            bytes = bytes.min(((n.max(1) * 8) as u64).next_multiple_of(2048));
        }
        let words = (bytes / 4) as usize;
        let items = words / 64 + 64;
        Caps {
            bytes,
            forced: options.chunk_samples,
            items,
            picks: 8 * (items + 2),
            blocks: words.div_ceil(BLOCK),
        }
    }

    /// Samples per chunk for `format`.
    pub fn samples(&self, format: Format) -> usize {
        let n = (self.bytes / format.bytes_per_sample().max(4) as u64) as usize;
        self.forced.map_or(n, |f| f.min(n))
    }

    fn readback_offsets(&self) -> (u64, u64, u64) {
        let picks = ((self.items * std::mem::size_of::<Partial>()) as u64).next_multiple_of(256);
        let blocks = picks + ((self.picks * 4) as u64).next_multiple_of(256);
        (picks, blocks, blocks + (self.blocks * 4) as u64)
    }
}

type MapFlag = Arc<Mutex<Option<std::result::Result<(), wgpu::BufferAsyncError>>>>;

/// One slot's buffers and bind groups.
pub(crate) struct Slot {
    params: wgpu::Buffer,
    staging: wgpu::Buffer,
    samples: wgpu::Buffer,
    wrap_local: wgpu::Buffer,
    block_wraps: wgpu::Buffer,
    wrap_prefix: wgpu::Buffer,
    block_invalid: wgpu::Buffer,
    trig: wgpu::Buffer,
    items: wgpu::Buffer,
    partials: wgpu::Buffer,
    pick_pos: wgpu::Buffer,
    pick_out: wgpu::Buffer,
    readback: wgpu::Buffer,
    prep_bg: wgpu::BindGroup,
    reduce_bg: wgpu::BindGroup,
    picks_bg: wgpu::BindGroup,
    /// Pending re-map of the staging buffer (None: mapped now).
    staging_pending: Option<(MapFlag, wgpu::SubmissionIndex)>,
    /// The channel whose phase table `trig` holds.
    table_of: Option<usize>,
}

/// Both slots and their capacities.
pub(crate) struct Slots {
    caps: Caps,
    table_len: usize,
    slot: [Slot; 2],
}

impl Slots {
    fn new(ctx: &Context, caps: Caps, table_len: usize) -> Result<Slots> {
        let a = Slot::new(ctx, &caps, table_len, 0)?;
        let b = Slot::new(ctx, &caps, table_len, 1)?;
        Ok(Slots {
            caps,
            table_len,
            slot: [a, b],
        })
    }
}

impl Slot {
    fn new(ctx: &Context, caps: &Caps, table_len: usize, index: usize) -> Result<Slot> {
        let d = &ctx.device;
        let mib = |b: u64| b as f64 / (1 << 20) as f64;
        ctx.scoped(
            &format!(
                "allocating GPU slot {index} ({:.1} MiB of samples)",
                mib(caps.bytes)
            ),
            || {
                use wgpu::BufferUsages as U;
                let buf = |name: &str, size: u64, usage: U, mapped: bool| {
                    d.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(&format!("slot {index} {name}")),
                        size: size.max(16).next_multiple_of(16),
                        usage,
                        mapped_at_creation: mapped,
                    })
                };
                let storage = U::STORAGE | U::COPY_DST;
                let (_, _, readback_len) = caps.readback_offsets();
                let params = buf(
                    "params",
                    std::mem::size_of::<Params>() as u64,
                    U::UNIFORM | U::COPY_DST,
                    false,
                );
                let staging = buf("staging", caps.bytes, U::MAP_WRITE | U::COPY_SRC, true);
                let samples = buf("samples", caps.bytes, storage, false);
                let wrap_local = buf("wrap_local", caps.bytes, storage, false);
                let block_wraps = buf("block_wraps", (caps.blocks * 4) as u64, storage, false);
                let wrap_prefix = buf("wrap_prefix", (caps.blocks * 4) as u64, storage, false);
                let block_invalid = buf(
                    "block_invalid",
                    (caps.blocks * 4) as u64,
                    storage | U::COPY_SRC,
                    false,
                );
                let trig = buf("trig", (table_len * 8) as u64, storage, false);
                let items = buf(
                    "items",
                    (caps.items * std::mem::size_of::<Item>()) as u64,
                    storage,
                    false,
                );
                let partials = buf(
                    "partials",
                    (caps.items * std::mem::size_of::<Partial>()) as u64,
                    storage | U::COPY_SRC,
                    false,
                );
                let pick_pos = buf("pick_pos", (caps.picks * 4) as u64, storage, false);
                let pick_out = buf(
                    "pick_out",
                    (caps.picks * 4) as u64,
                    storage | U::COPY_SRC,
                    false,
                );
                let readback = buf("readback", readback_len, U::MAP_READ | U::COPY_DST, false);
                fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
                    wgpu::BindGroupEntry {
                        binding,
                        resource: b.as_entire_binding(),
                    }
                }
                let prep_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(&format!("slot {index} prep")),
                    layout: &ctx.prep_layout,
                    entries: &[
                        entry(0, &params),
                        entry(1, &samples),
                        entry(2, &wrap_local),
                        entry(3, &block_wraps),
                        entry(4, &block_invalid),
                        entry(5, &wrap_prefix),
                    ],
                });
                let reduce_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(&format!("slot {index} reduce")),
                    layout: &ctx.reduce_layout,
                    entries: &[
                        entry(0, &params),
                        entry(1, &samples),
                        entry(2, &wrap_local),
                        entry(3, &wrap_prefix),
                        entry(4, &trig),
                        entry(5, &items),
                        entry(6, &partials),
                    ],
                });
                let picks_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(&format!("slot {index} picks")),
                    layout: &ctx.picks_layout,
                    entries: &[
                        entry(0, &params),
                        entry(1, &samples),
                        entry(2, &wrap_local),
                        entry(3, &wrap_prefix),
                        entry(7, &pick_pos),
                        entry(8, &pick_out),
                    ],
                });
                Slot {
                    params,
                    staging,
                    samples,
                    wrap_local,
                    block_wraps,
                    wrap_prefix,
                    block_invalid,
                    trig,
                    items,
                    partials,
                    pick_pos,
                    pick_out,
                    readback,
                    prep_bg,
                    reduce_bg,
                    picks_bg,
                    staging_pending: None,
                    table_of: None,
                }
            },
        )
    }

    /// The storage buffers a poisoned run fills with NaN before each chunk.
    fn storage_buffers(&self) -> [&wgpu::Buffer; 10] {
        [
            &self.samples,
            &self.wrap_local,
            &self.block_wraps,
            &self.wrap_prefix,
            &self.block_invalid,
            &self.trig,
            &self.items,
            &self.partials,
            &self.pick_pos,
            &self.pick_out,
        ]
    }
}

/// Waits for a map requested after `submission`.
fn await_map(
    ctx: &Context,
    flag: &MapFlag,
    submission: wgpu::SubmissionIndex,
    what: &str,
) -> Result<()> {
    ctx.wait(submission)?;
    for _ in 0..1000 {
        let state = flag
            .lock()
            .map_err(|_| Error::Gpu("map state poisoned".into()))?
            .take();
        match state {
            Some(Ok(())) => return Ok(()),
            Some(Err(e)) => {
                return Err(Error::Gpu(format!("mapping the {what} buffer failed: {e}")));
            }
            None => {
                ctx.device
                    .poll(wgpu::PollType::wait_indefinitely())
                    .map_err(|e| Error::Gpu(format!("waiting for the GPU: {e}")))?;
                ctx.check()?;
            }
        }
    }
    Err(Error::Gpu(format!("the {what} buffer never became mapped")))
}

fn request_map(buffer: &wgpu::Buffer, mode: wgpu::MapMode) -> MapFlag {
    let flag: MapFlag = Arc::default();
    let f = flag.clone();
    buffer.map_async(mode, .., move |r| {
        if let Ok(mut s) = f.lock() {
            *s = Some(r);
        }
    });
    flag
}

fn gpu_err(what: &str) -> impl Fn(wgpu::MapRangeError) -> Error + '_ {
    move |e| Error::Gpu(format!("{what}: {e}"))
}

/// Per-revolution sums gathered from the partials, in stored units.
#[derive(Clone, Copy, Debug)]
struct RevAcc {
    y_cos: f64,
    y_sin: f64,
    y2: f64,
    rate: f64,
    picks: [[f64; 2]; 4],
}

impl Default for RevAcc {
    fn default() -> Self {
        RevAcc {
            y_cos: 0.0,
            y_sin: 0.0,
            y2: 0.0,
            rate: 0.0,
            picks: [[f64::NAN; 2]; 4],
        }
    }
}

/// One channel's state during a run.
struct Job<'c, 'a> {
    channel: &'c Channel<'a>,
    plan: &'c Plan,
    format: Format,
    reduction: Reduction,
    /// The host phase tables (rotation of the sums).
    table: PhaseTable,
    /// The weights uploaded to the device.
    trig: Vec<[f32; 2]>,
    chunks: Vec<Chunk>,
    acc: Vec<RevAcc>,
    /// Per chunk, its blocks' non-finite counts.
    blocks: Vec<Vec<u32>>,
}

struct InFlight {
    job: usize,
    chunk: usize,
    submission: wgpu::SubmissionIndex,
    readback: MapFlag,
}

fn weights(lag: &Lag) -> [f32; 4] {
    if lag.is_fractional() {
        lag.cubic_weights().map(|w| w as f32)
    } else {
        [0.0, 1.0, 0.0, 0.0]
    }
}

fn params(ctx: &Context, job: &Job<'_, '_>, chunk: &Chunk) -> Params {
    let plan = job.plan;
    let native = job.format != Format::Df;
    let period = job.channel.wrap_period_raw().filter(|_| native);
    let p = period.unwrap_or(1.0);
    let period_hi = p as f32;
    Params {
        half_w: weights(&plan.half()),
        full_w: weights(&plan.full()),
        len: chunk.len as u32,
        owned: chunk.owned as u32,
        blocks: chunk.blocks() as u32,
        format: job.format as u32,
        wrap: u32::from(period.is_some()),
        half_whole: plan.half().whole() as u32,
        full_whole: plan.full().whole() as u32,
        frac_mask: u32::from(plan.half().is_fractional())
            | (u32::from(plan.full().is_fractional()) << 1),
        n_items: chunk.items.len() as u32,
        n_picks: chunk.picks.len() as u32,
        groups_x: ctx.groups_x(),
        pad0: 0,
        period_hi,
        period_lo: (p - period_hi as f64) as f32,
        inv_period: (1.0 / p) as f32,
        one: 1.0,
    }
}

/// Runs `mode` over every channel.
pub(crate) fn run(
    ctx: &Context,
    options: &GpuOptions,
    channels: &[Channel<'_>],
    plans: &[Plan],
    mode: Mode,
    progress: &Progress,
) -> Result<RunOutput> {
    if channels.len() != plans.len() {
        return Err(Error::Gpu(format!(
            "{} channels but {} plans",
            channels.len(),
            plans.len()
        )));
    }
    let caps = Caps::new(ctx, options);
    let mut jobs = Vec::with_capacity(channels.len());
    for (channel, plan) in channels.iter().zip(plans) {
        let format = Format::of(channel);
        if plan.channel_len() != channel.len {
            return Err(Error::Gpu(format!(
                "gyro {}: the plan is for {} samples, the channel has {}",
                channel.index,
                plan.channel_len(),
                channel.len
            )));
        }
        let reduction = options.reduction.unwrap_or(
            if ctx.adapter.is_cpu || plan.samples_per_revolution() < TILE as f64 {
                Reduction::Thread
            } else {
                Reduction::Workgroup
            },
        );
        let tile = match reduction {
            Reduction::Thread => SERIAL_TILE,
            Reduction::Workgroup => TILE,
        };
        let chunks = plan_chunks(plan, caps.samples(format), caps.items, tile)
            .map_err(|e| Error::Gpu(format!("gyro {}: {e}", channel.index)))?;
        let table = PhaseTable::new(plan);
        jobs.push(Job {
            channel,
            plan,
            format,
            reduction,
            trig: trig(&table, plan),
            table,
            acc: vec![RevAcc::default(); plan.revolutions().len()],
            blocks: vec![Vec::new(); chunks.len()],
            chunks,
        });
    }
    let table_len = jobs.iter().map(|j| j.trig.len()).max().unwrap_or(1);
    let max_binding = ctx.limits.max_storage_buffer_binding_size;
    if (table_len * 8) as u64 > max_binding {
        return Err(Error::Gpu(format!(
            "a revolution of {table_len} samples needs a phase table larger than the adapter's largest storage binding ({max_binding} bytes)"
        )));
    }

    let mut guard = ctx
        .slots
        .lock()
        .map_err(|_| Error::Gpu("GPU slots poisoned".into()))?;
    let rebuild = match guard.as_ref() {
        Some(s) => s.caps != caps || s.table_len < table_len,
        None => true,
    };
    if rebuild {
        *guard = None;
        *guard = Some(Slots::new(ctx, caps, table_len)?);
    }
    let slots = guard.as_mut().expect("slots were just made");
    for slot in &mut slots.slot {
        slot.table_of = None;
    }

    let order: Vec<(usize, usize)> = jobs
        .iter()
        .enumerate()
        .flat_map(|(j, job)| (0..job.chunks.len()).map(move |c| (j, c)))
        .collect();
    let poison = if options.poison {
        let largest = slots.slot[0]
            .storage_buffers()
            .iter()
            .map(|b| b.size())
            .max()
            .unwrap_or(0);
        vec![0xFFu8; largest as usize]
    } else {
        Vec::new()
    };
    let mut inflight: [Option<InFlight>; 2] = [None, None];
    let mut scratch = Vec::new();
    let mut df = Vec::new();
    let mut uploaded_bytes = 0u64;

    for (n, &(j, c)) in order.iter().enumerate() {
        let s = n % 2;
        if let Some(f) = inflight[s].take() {
            finish(ctx, &slots.slot[s], &caps, &mut jobs, f, mode, progress)?;
        }
        let slot = &mut slots.slot[s];
        let job = &mut jobs[j];
        let chunk = &job.chunks[c];
        let data_bytes = job.format.bytes(chunk.len) as u64;

        if mode != Mode::KernelOnly {
            if let Some((flag, submission)) = slot.staging_pending.take() {
                await_map(ctx, &flag, submission, "staging")?;
            }
            {
                let mut view = slot
                    .staging
                    .get_mapped_range_mut(..)
                    .map_err(gpu_err("writing the staging buffer"))?;
                if options.poison {
                    view.slice(..).fill(0xFF);
                }
                let bytes: &[u8] = if job.format == Format::Df {
                    let mut blocks = Vec::new();
                    theta_df(
                        job.channel,
                        job.plan.sample_rate_hz(),
                        chunk.lo,
                        chunk.len,
                        chunk.owned,
                        &mut df,
                        &mut blocks,
                    );
                    job.blocks[c] = blocks;
                    bytemuck::cast_slice(&df)
                } else {
                    native_bytes(job.channel, chunk.lo, chunk.len, &mut scratch)
                };
                view.slice(..bytes.len()).copy_from_slice(bytes);
                if (bytes.len() as u64) < data_bytes {
                    view.slice(bytes.len()..data_bytes as usize).fill(0);
                }
            }
            slot.staging.unmap();
            uploaded_bytes += data_bytes;
        }

        let q = &ctx.queue;
        if options.poison {
            for b in slot.storage_buffers() {
                q.write_buffer(b, 0, &poison[..b.size() as usize]);
            }
            slot.table_of = None;
        }
        if slot.table_of != Some(j) {
            q.write_buffer(&slot.trig, 0, bytemuck::cast_slice(&job.trig));
            slot.table_of = Some(j);
        }
        q.write_buffer(
            &slot.params,
            0,
            bytemuck::bytes_of(&params(ctx, job, chunk)),
        );
        if !chunk.items.is_empty() {
            q.write_buffer(&slot.items, 0, bytemuck::cast_slice(&chunk.items));
        }
        if !chunk.picks.is_empty() {
            q.write_buffer(&slot.pick_pos, 0, bytemuck::cast_slice(&chunk.picks));
        }

        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("spinoff chunk"),
            });
        if mode != Mode::KernelOnly {
            encoder.copy_buffer_to_buffer(&slot.staging, 0, &slot.samples, 0, data_bytes);
        }
        let (picks_off, blocks_off, _) = caps.readback_offsets();
        if mode != Mode::UploadOnly {
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("spinoff stencil"),
                    timestamp_writes: None,
                });
                if job.format != Format::Df {
                    let (pipeline, groups) = match job.reduction {
                        Reduction::Workgroup => (&ctx.prep, chunk.blocks()),
                        Reduction::Thread => (&ctx.prep_serial, chunk.blocks().div_ceil(BLOCK)),
                    };
                    let (x, y) = ctx.dispatch_dims(groups as u32);
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &slot.prep_bg, &[]);
                    pass.dispatch_workgroups(x, y, 1);
                    if job.channel.wrap {
                        pass.set_pipeline(&ctx.block_scan);
                        pass.dispatch_workgroups(1, 1, 1);
                    }
                }
                if !chunk.items.is_empty() {
                    let (pipeline, groups) = match job.reduction {
                        Reduction::Workgroup => (&ctx.reduce, chunk.items.len()),
                        Reduction::Thread => {
                            (&ctx.reduce_serial, chunk.items.len().div_ceil(BLOCK))
                        }
                    };
                    let (x, y) = ctx.dispatch_dims(groups as u32);
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &slot.reduce_bg, &[]);
                    pass.dispatch_workgroups(x, y, 1);
                }
                if !chunk.picks.is_empty() {
                    let (x, y) = ctx.dispatch_dims(chunk.picks.len().div_ceil(BLOCK) as u32);
                    pass.set_pipeline(&ctx.picks);
                    pass.set_bind_group(0, &slot.picks_bg, &[]);
                    pass.dispatch_workgroups(x, y, 1);
                }
            }
            let partial_bytes = (chunk.items.len() * std::mem::size_of::<Partial>()) as u64;
            if partial_bytes > 0 {
                encoder.copy_buffer_to_buffer(&slot.partials, 0, &slot.readback, 0, partial_bytes);
            }
            if !chunk.picks.is_empty() {
                encoder.copy_buffer_to_buffer(
                    &slot.pick_out,
                    0,
                    &slot.readback,
                    picks_off,
                    (chunk.picks.len() * 4) as u64,
                );
            }
            if job.format != Format::Df {
                encoder.copy_buffer_to_buffer(
                    &slot.block_invalid,
                    0,
                    &slot.readback,
                    blocks_off,
                    (chunk.blocks() * 4) as u64,
                );
            }
        }
        let submission = q.submit([encoder.finish()]);
        if mode != Mode::KernelOnly {
            slot.staging_pending = Some((
                request_map(&slot.staging, wgpu::MapMode::Write),
                submission.clone(),
            ));
        }
        if mode != Mode::UploadOnly {
            inflight[s] = Some(InFlight {
                job: j,
                chunk: c,
                readback: request_map(&slot.readback, wgpu::MapMode::Read),
                submission,
            });
        } else {
            progress.advance((chunk.owned * job.channel.samples.dtype().size()) as u64);
        }
        ctx.check()?;
    }
    // Drain in submission order.
    let first = order.len() % 2;
    for s in [first, 1 - first] {
        if let Some(f) = inflight[s].take() {
            finish(ctx, &slots.slot[s], &caps, &mut jobs, f, mode, progress)?;
        }
    }
    // Leave the staging buffers mapped for the next run.
    for slot in &mut slots.slot {
        if let Some((flag, submission)) = slot.staging_pending.take() {
            await_map(ctx, &flag, submission, "staging")?;
        }
    }

    let stats = if mode == Mode::Full {
        jobs.iter().map(assemble).collect()
    } else {
        Vec::new()
    };
    Ok(RunOutput {
        stats,
        uploaded_bytes,
    })
}

/// Reads back one chunk's results into its job's accumulators.
fn finish(
    ctx: &Context,
    slot: &Slot,
    caps: &Caps,
    jobs: &mut [Job<'_, '_>],
    f: InFlight,
    mode: Mode,
    progress: &Progress,
) -> Result<()> {
    await_map(ctx, &f.readback, f.submission, "read-back")?;
    let job = &mut jobs[f.job];
    let chunk = &job.chunks[f.chunk];
    if mode == Mode::Full {
        let view = slot
            .readback
            .get_mapped_range(..)
            .map_err(gpu_err("reading the read-back buffer"))?;
        let (picks_off, blocks_off, _) = caps.readback_offsets();
        let partials: &[Partial] =
            bytemuck::cast_slice(&view[..chunk.items.len() * std::mem::size_of::<Partial>()]);
        for (p, &r) in partials.iter().zip(&chunk.item_rev) {
            let a = &mut job.acc[r as usize];
            a.y_cos += Partial::sum(p.y_cos);
            a.y_sin += Partial::sum(p.y_sin);
            a.y2 += Partial::sum(p.y2);
            a.rate += Partial::sum(p.rate);
        }
        let picks_at = picks_off as usize;
        let picks: &[f32] = bytemuck::cast_slice(&view[picks_at..picks_at + chunk.picks.len() * 4]);
        for (&v, slot) in picks.iter().zip(&chunk.pick_slots) {
            job.acc[slot.rev as usize].picks[slot.quarter as usize][usize::from(slot.second)] =
                v as f64;
        }
        if job.format != Format::Df {
            let at = blocks_off as usize;
            job.blocks[f.chunk] = bytemuck::cast_slice(&view[at..at + chunk.blocks() * 4]).to_vec();
        }
    }
    slot.readback.unmap();
    progress.advance((chunk.owned * job.channel.samples.dtype().size()) as u64);
    Ok(())
}

/// Non-finite samples in `[a, b]`, counted on the host.
fn count_invalid(channel: &Channel<'_>, a: usize, b: usize) -> u64 {
    (a..=b).filter(|&i| !channel.raw(i).is_finite()).count() as u64
}

/// The channel's per-block invalid counts as sorted segments.
struct Segments {
    start: Vec<usize>,
    prefix: Vec<u64>,
    len: usize,
}

impl Segments {
    fn new(job: &Job<'_, '_>) -> Segments {
        let mut start = Vec::new();
        let mut prefix = vec![0u64];
        for (chunk, blocks) in job.chunks.iter().zip(&job.blocks) {
            let owned_blocks = chunk.owned.div_ceil(BLOCK);
            for b in 0..owned_blocks {
                start.push(chunk.lo + b * BLOCK);
                let n = blocks.get(b).copied().unwrap_or(0) as u64;
                prefix.push(prefix[prefix.len() - 1] + n);
            }
        }
        Segments {
            start,
            prefix,
            len: job.channel.len,
        }
    }

    fn count(&self, i: usize) -> u64 {
        self.prefix[i + 1] - self.prefix[i]
    }

    fn end(&self, i: usize) -> usize {
        self.start.get(i + 1).copied().unwrap_or(self.len)
    }

    /// Non-finite samples in `[a, b]`: block counts inside, exact host counts
    /// in the edge blocks that hold any.
    fn invalid(&self, channel: &Channel<'_>, a: usize, b: usize) -> u64 {
        if self.start.is_empty() {
            return count_invalid(channel, a, b);
        }
        let ia = self.start.partition_point(|&s| s <= a) - 1;
        let ib = self.start.partition_point(|&s| s <= b) - 1;
        let edge = |i: usize, lo: usize, hi: usize| {
            if self.count(i) == 0 {
                0
            } else {
                count_invalid(channel, lo, hi)
            }
        };
        if ia == ib {
            return edge(ia, a, b);
        }
        edge(ia, a, self.end(ia) - 1)
            + (self.prefix[ib] - self.prefix[ia + 1])
            + edge(ib, self.start[ib], b)
    }
}

/// Turns one channel's accumulators into the reference's statistics (f64),
/// rotated and interpolated by the host [`phase`] module.
fn assemble(job: &Job<'_, '_>) -> Vec<RevStats> {
    let plan = job.plan;
    let scale = job.format.scale(job.channel);
    let segments = Segments::new(job);
    let mut rotation = Rotation::default();
    plan.revolutions()
        .iter()
        .zip(&job.acc)
        .map(|(rev, acc)| {
            let r = rotation.of(&job.table, &rev);
            let [sum_y_cos, sum_y_sin] =
                PhaseTable::rotate([acc.y_cos * scale, acc.y_sin * scale], r);
            let mut picks = [f64::NAN; 4];
            for (q, pick) in rev.picks.iter().enumerate() {
                if let Some(p) = pick {
                    let [a, b] = acc.picks[q];
                    picks[q] = scale * phase::interpolate_pick(p, a, || b);
                }
            }
            RevStats {
                sum_y_cos,
                sum_y_sin,
                sum_y2: acc.y2 * scale * scale,
                picks,
                rate_sum: acc.rate * scale,
                invalid: segments.invalid(job.channel, rev.footprint.0, rev.footprint.1),
            }
        })
        .collect()
}

/// The phase table as (cos βk, sin βk) f32 pairs for the device, one per
/// window-start offset of the plan's longest revolution.
fn trig(table: &PhaseTable, plan: &Plan) -> Vec<[f32; 2]> {
    let len = plan.revolutions().max_window_starts().max(1);
    table.cos32()[..len]
        .iter()
        .zip(&table.sin32()[..len])
        .map(|(&c, &s)| [c, s])
        .collect()
}
