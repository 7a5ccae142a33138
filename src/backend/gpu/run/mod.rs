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
            // Up to 4 picks of 4 positions per revolution with a window
            // start in the chunk, plus the two neighbours whose picks spill in.
            picks: 16 * (items + 2),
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

mod assemble;
mod slots;

use assemble::{assemble, trig};
pub(crate) use slots::Slots;
use slots::{MapFlag, Slot, await_map, gpu_err, request_map};

/// Per-revolution sums gathered from the partials, in stored units.
#[derive(Clone, Copy, Debug)]
struct RevAcc {
    y_cos: f64,
    y_sin: f64,
    y2: f64,
    rate: f64,
    /// y at each pick's points `sample − 1 … sample + 2` ([`super::chunks::PickSlot`]).
    picks: [[f64; 4]; 4],
}

impl Default for RevAcc {
    fn default() -> Self {
        RevAcc {
            y_cos: 0.0,
            y_sin: 0.0,
            y2: 0.0,
            rate: 0.0,
            picks: [[f64::NAN; 4]; 4],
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
    let mut jobs = make_jobs(ctx, &caps, options, channels, plans)?;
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
        if mode != Mode::KernelOnly {
            uploaded_bytes += stage(ctx, slot, job, c, options, &mut scratch, &mut df)?;
        }
        let job = &jobs[j];
        let chunk = &job.chunks[c];
        let data_bytes = job.format.bytes(chunk.len) as u64;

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

        let encoder = encode(ctx, slot, &caps, job, chunk, mode, data_bytes);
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

/// Each channel's job: its device format, reduction, chunks and tables.
fn make_jobs<'c, 'a>(
    ctx: &Context,
    caps: &Caps,
    options: &GpuOptions,
    channels: &'c [Channel<'a>],
    plans: &'c [Plan],
) -> Result<Vec<Job<'c, 'a>>> {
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
        if let Some(c) = chunks.iter().find(|c| c.picks.len() > caps.picks) {
            return Err(Error::Gpu(format!(
                "internal: gyro {}: a chunk lists {} pick positions, more than its buffer's {}",
                channel.index,
                c.picks.len(),
                caps.picks
            )));
        }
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
    Ok(jobs)
}

/// Copies chunk `c` of `job` from the mmap (or the host-rebuilt θ) into
/// `slot`'s staging buffer, once the device is done with its last upload;
/// returns the bytes staged.
fn stage(
    ctx: &Context,
    slot: &mut Slot,
    job: &mut Job<'_, '_>,
    c: usize,
    options: &GpuOptions,
    scratch: &mut Vec<u8>,
    df: &mut Vec<[f32; 2]>,
) -> Result<u64> {
    let chunk = &job.chunks[c];
    let data_bytes = job.format.bytes(chunk.len) as u64;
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
                df,
                &mut blocks,
            );
            job.blocks[c] = blocks;
            bytemuck::cast_slice(df)
        } else {
            native_bytes(job.channel, chunk.lo, chunk.len, scratch)
        };
        view.slice(..bytes.len()).copy_from_slice(bytes);
        if (bytes.len() as u64) < data_bytes {
            view.slice(bytes.len()..data_bytes as usize).fill(0);
        }
    }
    slot.staging.unmap();
    Ok(data_bytes)
}

/// The commands of one chunk: the upload from staging, the passes (prep and
/// block scan for native input, reduce, picks) and the copies into the
/// read-back buffer, as `mode` asks.
fn encode(
    ctx: &Context,
    slot: &Slot,
    caps: &Caps,
    job: &Job<'_, '_>,
    chunk: &Chunk,
    mode: Mode,
    data_bytes: u64,
) -> wgpu::CommandEncoder {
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
                    Reduction::Thread => (&ctx.reduce_serial, chunk.items.len().div_ceil(BLOCK)),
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
    encoder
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
            job.acc[slot.rev as usize].picks[slot.quarter as usize][slot.point as usize] = v as f64;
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
