//! What a recording's results were made from, so a re-run can skip it.
//!
//! An [`Identity`] names everything that determines the bytes of a
//! recording's results: the manifest's text, each input file's size and
//! modification time (the `.npy` data and, when the manifest names one, the
//! timestamps file), spinoff's version, and the options that change results:
//! the backend that ran (with the CPU's SIMD path or the GPU adapter: the
//! backends agree to 0.01 µrad but are not bit-identical, so results made by
//! another backend are other bytes) and which optional files were written.
//! With `--rehash` each input file's content hash (XXH64) is recorded and
//! compared instead of its modification time.
//!
//! It is stored as `identity.json` inside the results directory, written
//! before the directory is renamed into place, so a results directory with a
//! matching `identity.json` is complete by construction.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::identity::{Fnv64, input_files};
use crate::manifest::Manifest;
use crate::output::OutputOptions;

pub use crate::identity::InputFile;

/// The file inside a results directory.
pub const FILE: &str = "identity.json";

/// Version of the identity's layout; a change makes every result stale.
/// 2: the options record `--full` and the CSV choice (results written under
/// format 1 hold full rows and every CSV, and are redone).
const FORMAT: u32 = 2;

/// What a recording's results were made from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Identity {
    /// Layout version of this record.
    pub format: u32,
    /// spinoff's version.
    pub spinoff_version: String,
    /// FNV-1a 64 of the manifest's bytes (hex).
    pub manifest_fnv1a64: String,
    /// The input files the manifest names, data first.
    pub inputs: Vec<InputFile>,
    /// The options that change the results' bytes.
    pub options: ResultOptions,
}

/// The options that change the bytes of the results.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResultOptions {
    /// `reference`, `cpu/<simd path>` or `gpu/<adapter>/<driver>`.
    pub backend: String,
    /// Whether the CSVs were asked for (not `--no-csv`).
    pub revolutions_csv: bool,
    /// Whether the row CSVs were written whatever their size (`--csv`).
    pub csv_always: bool,
    /// The most rows a row CSV had when written by default.
    pub csv_row_limit: usize,
    /// Whether the `.npy` files hold the full rows (`--full`).
    pub full: bool,
    /// Whether `tilt.svg` was written.
    pub plot: bool,
}

impl ResultOptions {
    /// The options of a run on `engine` with `output`.
    pub fn new(engine: &Engine, output: &OutputOptions) -> ResultOptions {
        ResultOptions {
            backend: backend_key(engine),
            revolutions_csv: output.revolutions_csv,
            csv_always: output.csv_always,
            csv_row_limit: output.csv_row_limit,
            full: output.full,
            plot: output.plot,
        }
    }
}

/// The part of the backend that decides the result's bits: the backend, and
/// for the CPU its instruction-set path, for the GPU its adapter and driver
/// (not the thread count: results do not depend on it).
pub fn backend_key(engine: &Engine) -> String {
    match engine {
        Engine::Reference(_) => "reference".into(),
        Engine::Cpu(cpu) => format!("cpu/{}", cpu.path().name()),
        Engine::Gpu(gpu) => {
            let a = gpu.adapter();
            format!("gpu/{}/{}", a.name, a.driver)
        }
    }
}

/// A recording as found on disk, before processing.
#[derive(Clone, Debug)]
pub struct Inputs {
    /// The parsed manifest.
    pub manifest: Manifest,
    /// The identity without content hashes.
    pub identity: Identity,
    /// Absolute-or-as-given paths of the input files, in `identity.inputs` order.
    pub paths: Vec<PathBuf>,
}

impl Inputs {
    /// Reads the manifest at `manifest_path` and stats the files it names.
    pub fn read(manifest_path: &Path, options: &ResultOptions) -> Result<Inputs> {
        let bytes = std::fs::read(manifest_path).map_err(|e| Error::io(manifest_path, e))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| Error::Manifest {
            path: manifest_path.to_path_buf(),
            reason: format!("not UTF-8 text: {e}"),
        })?;
        let (manifest, timing) = Manifest::parse_with_timing(manifest_path, text)?;
        let phase = timing.phase.as_ref().map(|p| p.data.as_path());
        let (inputs, paths): (Vec<InputFile>, Vec<PathBuf>) =
            input_files(manifest_path, &manifest, phase)?
                .into_iter()
                .unzip();
        let mut manifest_hash = Fnv64::new();
        manifest_hash.write(&bytes);
        Ok(Inputs {
            manifest,
            identity: Identity {
                format: FORMAT,
                spinoff_version: env!("CARGO_PKG_VERSION").into(),
                manifest_fnv1a64: format!("{:016x}", manifest_hash.0),
                inputs,
                options: options.clone(),
            },
            paths,
        })
    }

    /// Bytes of the input files.
    pub fn bytes(&self) -> u64 {
        self.identity.inputs.iter().map(|f| f.bytes).sum()
    }

    /// Fills in every input's content hash (reads each file once).
    pub fn rehash(&mut self) -> Result<()> {
        for (file, path) in self.identity.inputs.iter_mut().zip(&self.paths) {
            file.xxh64 = Some(format!("{:016x}", xxh64_file(path)?));
        }
        Ok(())
    }
}

impl Identity {
    /// Whether results made from `stored` are results of `self`.
    ///
    /// Without content hashes in `self` the modification times must match;
    /// with them (`--rehash`), the hashes must match and the times are not
    /// looked at, so an archive copied with new times is still recognised
    /// and a file rewritten with its old time is not.
    pub fn matches(&self, stored: &Identity) -> bool {
        let same_head = self.format == stored.format
            && self.spinoff_version == stored.spinoff_version
            && self.manifest_fnv1a64 == stored.manifest_fnv1a64
            && self.options == stored.options
            && self.inputs.len() == stored.inputs.len();
        same_head
            && self.inputs.iter().zip(&stored.inputs).all(|(now, then)| {
                now.name == then.name
                    && now.bytes == then.bytes
                    && match &now.xxh64 {
                        Some(h) => then.xxh64.as_ref() == Some(h),
                        None => now.mtime_ns.is_some() && now.mtime_ns == then.mtime_ns,
                    }
            })
    }

    /// The stored identity of the results in `dir`: `None` when there is no
    /// readable `identity.json` beside a `summary.json` (not done).
    pub fn load(dir: &Path) -> Option<Identity> {
        if !dir.join("summary.json").is_file() {
            return None;
        }
        let text = std::fs::read(dir.join(FILE)).ok()?;
        serde_json::from_slice(&text).ok()
    }

    /// The JSON text written as `identity.json`.
    pub fn to_json(&self) -> Vec<u8> {
        let mut v = serde_json::to_vec_pretty(self).expect("an identity always serialises");
        v.push(b'\n');
        v
    }
}

/// XXH64 (seed 0) of the file at `path`, read in 1 MiB blocks.
pub fn xxh64_file(path: &Path) -> Result<u64> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Xxh64::new(0);
    let mut buf = vec![0u8; 1 << 20];
    loop {
        match file.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => h.update(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    Ok(h.digest())
}

const P1: u64 = 0x9E37_79B1_85EB_CA87;
const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
const P3: u64 = 0x1656_67B1_9E37_79F9;
const P4: u64 = 0x85EB_CA77_C2B2_AE63;
const P5: u64 = 0x27D4_EB2F_1656_67C5;

/// Streaming XXH64 (Yann Collet's xxHash, 64-bit): a fast non-cryptographic
/// hash, several GB/s, that detects any accidental change of a file.
#[derive(Clone, Debug)]
pub struct Xxh64 {
    seed: u64,
    lanes: [u64; 4],
    /// Bytes of an incomplete 32-byte stripe.
    pending: [u8; 32],
    pending_len: usize,
    total: u64,
}

impl Xxh64 {
    /// A hasher with `seed`.
    pub fn new(seed: u64) -> Xxh64 {
        Xxh64 {
            seed,
            lanes: [
                seed.wrapping_add(P1).wrapping_add(P2),
                seed.wrapping_add(P2),
                seed,
                seed.wrapping_sub(P1),
            ],
            pending: [0; 32],
            pending_len: 0,
            total: 0,
        }
    }

    /// Feeds bytes.
    pub fn update(&mut self, mut bytes: &[u8]) {
        self.total += bytes.len() as u64;
        if self.pending_len > 0 {
            let take = (32 - self.pending_len).min(bytes.len());
            self.pending[self.pending_len..self.pending_len + take].copy_from_slice(&bytes[..take]);
            self.pending_len += take;
            bytes = &bytes[take..];
            if self.pending_len < 32 {
                return;
            }
            let stripe = self.pending;
            self.stripe(&stripe);
            self.pending_len = 0;
        }
        let mut stripes = bytes.chunks_exact(32);
        for s in &mut stripes {
            self.stripe(s);
        }
        let rest = stripes.remainder();
        self.pending[..rest.len()].copy_from_slice(rest);
        self.pending_len = rest.len();
    }

    fn stripe(&mut self, s: &[u8]) {
        for (lane, word) in self.lanes.iter_mut().zip(s.chunks_exact(8)) {
            *lane = round(*lane, u64_le(word));
        }
    }

    /// The hash of everything fed so far.
    pub fn digest(&self) -> u64 {
        let [v1, v2, v3, v4] = self.lanes;
        let mut h = if self.total >= 32 {
            let mut h = v1
                .rotate_left(1)
                .wrapping_add(v2.rotate_left(7))
                .wrapping_add(v3.rotate_left(12))
                .wrapping_add(v4.rotate_left(18));
            for v in self.lanes {
                h = merge(h, v);
            }
            h
        } else {
            self.seed.wrapping_add(P5)
        };
        h = h.wrapping_add(self.total);
        let mut rest = &self.pending[..self.pending_len];
        while rest.len() >= 8 {
            h ^= round(0, u64_le(&rest[..8]));
            h = h.rotate_left(27).wrapping_mul(P1).wrapping_add(P4);
            rest = &rest[8..];
        }
        if rest.len() >= 4 {
            let w = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as u64;
            h ^= w.wrapping_mul(P1);
            h = h.rotate_left(23).wrapping_mul(P2).wrapping_add(P3);
            rest = &rest[4..];
        }
        for &b in rest {
            h ^= (b as u64).wrapping_mul(P5);
            h = h.rotate_left(11).wrapping_mul(P1);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(P2);
        h ^= h >> 29;
        h = h.wrapping_mul(P3);
        h ^ (h >> 32)
    }
}

fn round(acc: u64, input: u64) -> u64 {
    acc.wrapping_add(input.wrapping_mul(P2))
        .rotate_left(31)
        .wrapping_mul(P1)
}

fn merge(acc: u64, lane: u64) -> u64 {
    (acc ^ round(0, lane)).wrapping_mul(P1).wrapping_add(P4)
}

fn u64_le(b: &[u8]) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[..8]);
    u64::from_le_bytes(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xxh64(bytes: &[u8]) -> u64 {
        let mut h = Xxh64::new(0);
        h.update(bytes);
        h.digest()
    }

    #[test]
    fn xxh64_matches_published_values() {
        // From the xxHash and python-xxhash documentation.
        assert_eq!(xxh64(b""), 0xEF46_DB37_51D8_E999);
        assert_eq!(xxh64(b"a"), 0xD24E_C4F1_A98C_6E5B);
        assert_eq!(xxh64(b"abc"), 0x44BC_2CF5_AD77_0999);
        assert_eq!(
            xxh64(b"Nobody inspects the spammish repetition"),
            0xFBCE_A83C_8A37_8BF1
        );
    }

    #[test]
    fn xxh64_streaming_equals_one_shot() {
        let data: Vec<u8> = (0..1000u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let whole = xxh64(&data);
        for split in [1, 7, 31, 32, 33, 64, 100, 999] {
            let mut h = Xxh64::new(0);
            for chunk in data.chunks(split) {
                h.update(chunk);
            }
            assert_eq!(h.digest(), whole, "chunks of {split}");
        }
    }
}
