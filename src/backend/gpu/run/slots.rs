//! The two slots of device buffers a run alternates between (each with its
//! mapped staging buffer, storage buffers, bind groups and read-back), made
//! once per context and grown on demand, and the map requests that hand
//! buffers between host and device.

use super::*;

pub(super) type MapFlag = Arc<Mutex<Option<std::result::Result<(), wgpu::BufferAsyncError>>>>;

/// One slot's buffers and bind groups.
pub(crate) struct Slot {
    pub(super) params: wgpu::Buffer,
    pub(super) staging: wgpu::Buffer,
    pub(super) samples: wgpu::Buffer,
    pub(super) wrap_local: wgpu::Buffer,
    pub(super) block_wraps: wgpu::Buffer,
    pub(super) wrap_prefix: wgpu::Buffer,
    pub(super) block_invalid: wgpu::Buffer,
    pub(super) trig: wgpu::Buffer,
    pub(super) items: wgpu::Buffer,
    pub(super) partials: wgpu::Buffer,
    pub(super) pick_pos: wgpu::Buffer,
    pub(super) pick_out: wgpu::Buffer,
    pub(super) readback: wgpu::Buffer,
    pub(super) prep_bg: wgpu::BindGroup,
    pub(super) reduce_bg: wgpu::BindGroup,
    pub(super) picks_bg: wgpu::BindGroup,
    /// Pending re-map of the staging buffer (None: mapped now).
    pub(super) staging_pending: Option<(MapFlag, wgpu::SubmissionIndex)>,
    /// The channel whose phase table `trig` holds.
    pub(super) table_of: Option<usize>,
}

/// Both slots and their capacities.
pub(crate) struct Slots {
    pub(super) caps: Caps,
    pub(super) table_len: usize,
    pub(super) slot: [Slot; 2],
}

impl Slots {
    pub(super) fn new(ctx: &Context, caps: Caps, table_len: usize) -> Result<Slots> {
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
    pub(super) fn new(ctx: &Context, caps: &Caps, table_len: usize, index: usize) -> Result<Slot> {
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
    pub(super) fn storage_buffers(&self) -> [&wgpu::Buffer; 10] {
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
pub(super) fn await_map(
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

pub(super) fn request_map(buffer: &wgpu::Buffer, mode: wgpu::MapMode) -> MapFlag {
    let flag: MapFlag = Arc::default();
    let f = flag.clone();
    buffer.map_async(mode, .., move |r| {
        if let Ok(mut s) = f.lock() {
            *s = Some(r);
        }
    });
    flag
}

pub(super) fn gpu_err(what: &str) -> impl Fn(wgpu::MapRangeError) -> Error + '_ {
    move |e| Error::Gpu(format!("{what}: {e}"))
}
