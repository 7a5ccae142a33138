//! Host-side data preparation: what goes into a chunk's staging buffer, the
//! θ rebuilt in f64 for input the shaders cannot difference exactly.

use crate::manifest::Quantity;
use crate::npy::Samples;
use crate::recording::Channel;
use crate::theta::Origin;

/// How a channel's samples sit on the device (the shaders' `FMT_*`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Format {
    /// `<f4` angle, as stored.
    F32 = 0,
    /// `<i4` angle, as stored.
    I32 = 1,
    /// `<i2` angle, as stored, two per word.
    I16 = 2,
    /// θ rebuilt on the host in f64 relative to the chunk start, as (hi, lo) f32 radians.
    Df = 3,
}

impl Format {
    /// The device format for `channel`.
    pub fn of(channel: &Channel<'_>) -> Format {
        match (channel.quantity, channel.samples) {
            (Quantity::Angle, Samples::F32(_)) => Format::F32,
            (Quantity::Angle, Samples::I32(_)) => Format::I32,
            (Quantity::Angle, Samples::I16(_)) => Format::I16,
            _ => Format::Df,
        }
    }

    /// Device bytes per sample.
    pub fn bytes_per_sample(self) -> usize {
        match self {
            Format::F32 | Format::I32 => 4,
            Format::I16 => 2,
            Format::Df => 8,
        }
    }

    /// Device bytes for `len` samples, padded to whole words.
    pub fn bytes(self, len: usize) -> usize {
        (len * self.bytes_per_sample()).next_multiple_of(4)
    }

    /// The factor from the sums' units to radians.
    pub fn scale(self, channel: &Channel<'_>) -> f64 {
        match self {
            Format::Df => 1.0,
            _ => channel.scale_to_rad,
        }
    }
}

/// Samples `[lo, lo + len)` of a native-format channel as bytes: borrowed
/// straight from the mmap when contiguous, else gathered into `scratch`.
pub(crate) fn native_bytes<'a>(
    channel: &Channel<'a>,
    lo: usize,
    len: usize,
    scratch: &'a mut Vec<u8>,
) -> &'a [u8] {
    let first = channel.offset + lo * channel.stride;
    let stride = channel.stride;
    fn gather<T: bytemuck::Pod>(
        s: &[T],
        first: usize,
        stride: usize,
        len: usize,
        scratch: &mut Vec<u8>,
    ) {
        scratch.clear();
        scratch.reserve(len * std::mem::size_of::<T>());
        for k in 0..len {
            scratch.extend_from_slice(bytemuck::bytes_of(&s[first + k * stride]));
        }
    }
    match channel.samples {
        Samples::F32(s) if stride == 1 => bytemuck::cast_slice(&s[first..first + len]),
        Samples::I32(s) if stride == 1 => bytemuck::cast_slice(&s[first..first + len]),
        Samples::I16(s) if stride == 1 => bytemuck::cast_slice(&s[first..first + len]),
        Samples::F32(s) => {
            gather(s, first, stride, len, scratch);
            scratch
        }
        Samples::I32(s) => {
            gather(s, first, stride, len, scratch);
            scratch
        }
        Samples::I16(s) => {
            gather(s, first, stride, len, scratch);
            scratch
        }
        Samples::F64(_) => unreachable!("f64 input is rebuilt on the host (Format::Df)"),
    }
}

/// Counts non-finite samples of `[lo, lo + owned)` per block of 256.
fn count_blocks(bad: impl Iterator<Item = bool>, blocks: &mut Vec<u32>) {
    blocks.clear();
    for (k, b) in bad.enumerate() {
        if k % super::chunks::BLOCK == 0 {
            blocks.push(0);
        }
        if b && let Some(last) = blocks.last_mut() {
            *last += 1;
        }
    }
}

/// θ (rad) of samples `[lo, lo + len)` relative to sample `lo`, rebuilt in
/// f64 exactly as the reference rebuilds it (unwrap / trapezoid / running
/// sum; a non-finite sample contributes 0), split into (hi, lo) f32 pairs.
/// `blocks` receives the non-finite counts of `[lo, lo + owned)` per block.
pub(crate) fn theta_df(
    channel: &Channel<'_>,
    sample_rate_hz: f64,
    lo: usize,
    len: usize,
    owned: usize,
    out: &mut Vec<[f32; 2]>,
    blocks: &mut Vec<u32>,
) {
    match channel.samples {
        Samples::F32(s) => theta_typed(channel, sample_rate_hz, lo, len, out, |i| s[i] as f64),
        Samples::F64(s) => theta_typed(channel, sample_rate_hz, lo, len, out, |i| s[i]),
        Samples::I32(s) => theta_typed(channel, sample_rate_hz, lo, len, out, |i| s[i] as f64),
        Samples::I16(s) => theta_typed(channel, sample_rate_hz, lo, len, out, |i| s[i] as f64),
    }
    count_blocks((0..owned).map(|k| !channel.raw(lo + k).is_finite()), blocks);
}

fn split(x: f64) -> [f32; 2] {
    let hi = x as f32;
    [hi, (x - hi as f64) as f32]
}

fn theta_typed(
    channel: &Channel<'_>,
    sample_rate_hz: f64,
    lo: usize,
    len: usize,
    out: &mut Vec<[f32; 2]>,
    get: impl Fn(usize) -> f64,
) {
    let mut theta: Vec<f64> = (0..len)
        .map(|k| get(channel.offset + (lo + k) * channel.stride))
        .collect();
    crate::backend::reference::rebuild(channel, sample_rate_hz).apply(&mut theta, Origin::Local);
    out.clear();
    out.extend(theta.into_iter().map(split));
}
