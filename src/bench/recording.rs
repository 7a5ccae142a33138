//! The synthetic bench recording: deterministic, generated in memory
//! ([`synthesize`]) or written once into the work directory and reused
//! ([`generate`]).

use std::io::Write as _;
use std::path::PathBuf;

use rayon::prelude::*;

use super::BenchOptions;
use crate::error::{Error, Result};
use crate::manifest::{GyroEntry, Layout, Manifest, Quantity, Unit};
use crate::npy::{self, Dtype};

/// A generated recording held in memory: the manifest (its `data` names the
/// file [`generate`] writes) and the typed array.
pub struct Synthetic {
    /// The manifest.
    pub manifest: Manifest,
    /// The array, in the manifest's layout.
    pub data: SyntheticData,
    /// Samples per gyro.
    pub samples: usize,
}

/// A typed array.
pub enum SyntheticData {
    /// `<f4`.
    F32(Vec<f32>),
    /// `<f8`.
    F64(Vec<f64>),
    /// `<i4`.
    I32(Vec<i32>),
    /// `<i2`.
    I16(Vec<i16>),
}

impl SyntheticData {
    /// The typed view.
    pub fn samples(&self) -> crate::npy::Samples<'_> {
        use crate::npy::Samples;
        match self {
            SyntheticData::F32(v) => Samples::F32(v),
            SyntheticData::F64(v) => Samples::F64(v),
            SyntheticData::I32(v) => Samples::I32(v),
            SyntheticData::I16(v) => Samples::I16(v),
        }
    }

    /// The little-endian bytes.
    pub fn bytes(&self) -> &[u8] {
        match self {
            SyntheticData::F32(v) => bytemuck::cast_slice(v),
            SyntheticData::F64(v) => bytemuck::cast_slice(v),
            SyntheticData::I32(v) => bytemuck::cast_slice(v),
            SyntheticData::I16(v) => bytemuck::cast_slice(v),
        }
    }
}

impl Synthetic {
    /// The channels of gyro `0..gyros` over the array (what [`Recording::channel`](crate::recording::Recording::channel) would give).
    pub fn channels(&self) -> Vec<crate::recording::Channel<'_>> {
        let g = self.manifest.gyro.len();
        (0..g)
            .map(|k| {
                crate::recording::Channel::strided(
                    self.data.samples(),
                    &self.manifest,
                    self.manifest.layout,
                    k,
                    self.samples,
                )
            })
            .collect()
    }

    /// The plans of every gyro.
    pub fn plans(&self) -> Vec<crate::plan::Plan> {
        let m = &self.manifest;
        m.gyro
            .iter()
            .map(|g| {
                crate::plan::Plan::new(g, m.sample_rate_hz, self.samples, m.quantity)
                    .expect("bench recordings rotate at a plannable rate")
            })
            .collect()
    }
}

/// The file stem of the recording `opts` describes.
fn stem(opts: &BenchOptions) -> String {
    let layout = match opts.layout {
        Layout::GyroMajor => "gm",
        Layout::SampleMajor => "sm",
    };
    format!(
        "bench-v1-{}x{}-{}-{layout}-{}hz",
        opts.gyros.max(1),
        opts.samples.max(16),
        opts.dtype.descr().trim_start_matches('<'),
        opts.rotation_hz
    )
}

/// The deterministic bench recording of `opts` (gyros, samples, rotation,
/// layout, dtype), in memory.
pub fn synthesize(opts: &BenchOptions) -> Synthetic {
    let (g, n) = (opts.gyros.max(1), opts.samples.max(16));
    let (unit, counts_scale) = match opts.dtype {
        Dtype::F32 | Dtype::F64 => (Unit::Rad, None),
        Dtype::I32 => (Unit::Counts, Some(1e-9)),
        Dtype::I16 => (Unit::Counts, Some(1e-4)),
    };
    let fs = 100.0;
    let manifest = Manifest {
        data: PathBuf::from(format!("{}.npy", stem(opts))),
        timestamps: None,
        timestamp_tolerance_s: None,
        layout: opts.layout,
        sample_rate_hz: fs,
        quantity: Quantity::Angle,
        unit,
        counts_scale,
        wrap: true,
        site: None,
        gyro: (0..g)
            .map(|k| GyroEntry {
                name: format!("g{k}"),
                rotation_hz: if k % 2 == 0 {
                    opts.rotation_hz
                } else {
                    -opts.rotation_hz
                },
                phase0_deg: (k * 37 % 360) as f64,
            })
            .collect(),
        pair: Vec::new(),
    };
    let scale = counts_scale.unwrap_or(1.0);
    let gyros = &manifest.gyro;
    // One gyro's wrapped angle in radians at sample i.
    let angle = |k: usize, i: usize| {
        let t = i as f64 / fs;
        let w = std::f64::consts::TAU * gyros[k].rotation_hz;
        let phi = w * t + gyros[k].phase0_deg.to_radians();
        let drift = 2e-3 * (1.0 + k as f64 * 0.1);
        // splitmix64 of (gyro, sample): ±1 µrad, deterministic and order-free.
        let mut z = ((k as u64) << 40 ^ i as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        let noise = ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-6;
        let v = 0.3 + drift * t + 50e-6 * phi.cos() - 30e-6 * phi.sin() + noise;
        ((v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI)
            / scale
    };
    macro_rules! fill {
        ($t:ty, $conv:expr) => {{
            let mut v: Vec<$t> = vec![Default::default(); g * n];
            let conv = $conv;
            match opts.layout {
                Layout::GyroMajor => v.par_chunks_mut(n).enumerate().for_each(|(k, row)| {
                    for (i, x) in row.iter_mut().enumerate() {
                        *x = conv(angle(k, i));
                    }
                }),
                Layout::SampleMajor => v.par_chunks_mut(g).enumerate().for_each(|(i, row)| {
                    for (k, x) in row.iter_mut().enumerate() {
                        *x = conv(angle(k, i));
                    }
                }),
            }
            v
        }};
    }
    let data = match opts.dtype {
        Dtype::F32 => SyntheticData::F32(fill!(f32, |x: f64| x as f32)),
        Dtype::F64 => SyntheticData::F64(fill!(f64, |x: f64| x)),
        Dtype::I32 => SyntheticData::I32(fill!(i32, |x: f64| x.round() as i32)),
        Dtype::I16 => SyntheticData::I16(fill!(i16, |x: f64| x.round() as i16)),
    };
    Synthetic {
        manifest,
        data,
        samples: n,
    }
}

/// Writes the deterministic bench recording into `opts.work_dir` (or reuses
/// one with the same parameters); returns its manifest.
pub fn generate(opts: &BenchOptions) -> Result<PathBuf> {
    let stem = stem(opts);
    let manifest_path = opts.work_dir.join(format!("{stem}.toml"));
    let data_path = opts.work_dir.join(format!("{stem}.npy"));
    let (g, n) = (opts.gyros.max(1), opts.samples.max(16));
    let size = opts.dtype.size() as u64 * (g * n) as u64;
    // The manifest text depends only on the parameters: compare it to reuse.
    let probe = BenchOptions {
        samples: 16,
        gyros: g,
        ..opts.clone()
    };
    let mut manifest = synthesize_manifest_only(&probe);
    manifest.data = PathBuf::from(format!("{stem}.npy"));
    let toml = manifest.to_toml();
    let fresh = std::fs::read_to_string(&manifest_path).ok().as_deref() == Some(toml.as_str())
        && std::fs::metadata(&data_path)
            .map(|m| m.len() > size)
            .unwrap_or(false);
    if fresh {
        return Ok(manifest_path);
    }
    let syn = synthesize(opts);
    let shape = match opts.layout {
        Layout::GyroMajor => [g, n],
        Layout::SampleMajor => [n, g],
    };
    let tmp = data_path.with_extension("npy.tmp-bench");
    {
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 22, file);
        npy::write_array(&mut w, opts.dtype, &shape, syn.data.bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        w.flush().map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, &data_path).map_err(|e| Error::io(&data_path, e))?;
    std::fs::write(&manifest_path, toml).map_err(|e| Error::io(&manifest_path, e))?;
    Ok(manifest_path)
}

fn synthesize_manifest_only(opts: &BenchOptions) -> Manifest {
    synthesize(opts).manifest
}
