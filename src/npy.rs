//! numpy's `.npy` format: a validating, memory-mapped reader and a writer.
//!
//! Versions 1.0–3.0 are read. Dtypes `<f4 <f8 <i4 <i2` (and `|i1`-free: no
//! others). The header is validated completely — magic, version, dict keys,
//! dtype, order, shape, and that the file holds exactly the bytes the shape
//! implies — before the mapping is cast to a typed slice.
//!
//! # The mmap contract
//! A mapped file must not be truncated or rewritten in place by another
//! process while it is read. What a mapping can and cannot protect against:
//! - **Truncated before open**: caught. The size is checked against the
//!   header once the file is mapped, so a short file is an error naming it.
//! - **Truncated while mapped**: not catchable. Touching a page past the new
//!   end makes the kernel deliver `SIGBUS`, which kills the process; no size
//!   re-check can close that window, and safe Rust cannot recover from the
//!   signal. Guard: set `SPINOFF_NO_MMAP=1` (or call [`NpyFile::open_read`]),
//!   and the file is read into memory instead, its size re-checked after the
//!   read, so a file that shrinks or grows while read is an error, never a
//!   crash. It costs memory equal to the file and one copy.
//! - **Replaced by a rename** (write a new file, rename it over the old
//!   name: what spinoff's own writers and most tools do): safe. The mapping
//!   holds the old inode, which lives until it is unmapped, so the numbers
//!   read are the old file's, consistently (a test pins this on Linux).
//! - **Rewritten in place**: the numbers change under the reader, mapped or
//!   read (a read may see half of each). Outside the contract; spinoff never
//!   writes into recordings.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The element types spinoff reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Dtype {
    /// Little-endian IEEE f32 (`<f4`).
    F32,
    /// Little-endian IEEE f64 (`<f8`).
    F64,
    /// Little-endian i32 (`<i4`).
    I32,
    /// Little-endian i16 (`<i2`).
    I16,
}

impl Dtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::F64 => 8,
            Dtype::I16 => 2,
        }
    }

    /// numpy's descriptor string, e.g. `<f4`.
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
            Dtype::I32 => "<i4",
            Dtype::I16 => "<i2",
        }
    }

    /// Parses a descriptor (`<f4`, `<f8`, `<i4`, `<i2`; `<i2` may be written `|i2` never).
    pub fn from_descr(descr: &str) -> Option<Dtype> {
        match descr {
            "<f4" => Some(Dtype::F32),
            "<f8" => Some(Dtype::F64),
            "<i4" => Some(Dtype::I32),
            "<i2" => Some(Dtype::I16),
            _ => None,
        }
    }
}

/// A parsed `.npy` header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NpyHeader {
    /// The format version (major, minor).
    pub version: (u8, u8),
    /// Element type.
    pub dtype: Dtype,
    /// Fortran (column-major) order.
    pub fortran_order: bool,
    /// The array's shape.
    pub shape: Vec<usize>,
    /// Offset of the first data byte from the start of the file.
    pub data_offset: usize,
}

impl NpyHeader {
    /// Number of data bytes the header implies, or `None` on overflow.
    pub fn data_len(&self) -> Option<u64> {
        self.shape
            .iter()
            .try_fold(self.dtype.size() as u64, |acc, &d| {
                acc.checked_mul(d as u64)
            })
    }
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// A header whose dtype is not yet interpreted (timestamps use `<f8`/`<i8`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawHeader {
    /// The format version (major, minor).
    pub version: (u8, u8),
    /// The dtype descriptor as written, e.g. `<i8`.
    pub descr: String,
    /// Fortran (column-major) order.
    pub fortran_order: bool,
    /// The array's shape.
    pub shape: Vec<usize>,
    /// Offset of the first data byte from the start of the file.
    pub data_offset: usize,
}

/// Parses the header at the start of `bytes` (the whole file or its first few KiB).
///
/// `path` only names the file in errors.
pub fn parse_header(path: &Path, bytes: &[u8]) -> Result<NpyHeader> {
    let raw = parse_raw_header(path, bytes)?;
    let bad = |reason: String| Error::NpyHeader {
        path: path.to_path_buf(),
        reason,
    };
    let descr = &raw.descr;
    let dtype = Dtype::from_descr(descr).ok_or_else(|| {
        bad(format!(
            "dtype `{descr}` is not supported (use <f4, <f8, <i4 or <i2)"
        ))
    })?;
    let header = NpyHeader {
        version: raw.version,
        dtype,
        fortran_order: raw.fortran_order,
        shape: raw.shape,
        data_offset: raw.data_offset,
    };
    if header.data_len().is_none() {
        return Err(bad("the shape's size overflows".into()));
    }
    Ok(header)
}

/// Parses and validates everything of a header but the meaning of its dtype.
pub fn parse_raw_header(path: &Path, bytes: &[u8]) -> Result<RawHeader> {
    let bad = |reason: String| Error::NpyHeader {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad(
            "the file does not start with numpy's magic \\x93NUMPY".into()
        ));
    }
    let version = (bytes[6], bytes[7]);
    let (header_len, prefix): (usize, usize) = match version.0 {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad("the header is truncated".into()));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => {
            return Err(bad(format!(
                "format version {v}.{} is not supported (1.0–3.0 are)",
                version.1
            )));
        }
    };
    let data_offset = prefix
        .checked_add(header_len)
        .ok_or_else(|| bad("header length overflows".into()))?;
    if bytes.len() < data_offset {
        return Err(bad(format!(
            "the header claims {header_len} bytes but the file ends before them"
        )));
    }
    let text = std::str::from_utf8(&bytes[prefix..data_offset])
        .map_err(|_| bad("the header is not valid text".into()))?;
    if version.0 < 3 && !text.is_ascii() {
        return Err(bad("a version 1/2 header must be ASCII".into()));
    }
    let dict = parse_dict(text).map_err(bad)?;
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    for (key, value) in dict {
        match (key.as_str(), value) {
            ("descr", Literal::Str(s)) => descr = Some(s),
            ("descr", _) => {
                return Err(bad(
                    "`descr` is not a simple dtype (structured arrays are not recordings)".into(),
                ));
            }
            ("fortran_order", Literal::Bool(b)) => fortran = Some(b),
            ("shape", Literal::Tuple(t)) => shape = Some(t),
            (k @ ("fortran_order" | "shape"), _) => {
                return Err(bad(format!("`{k}` has the wrong type")));
            }
            (k, _) => return Err(bad(format!("unexpected header key `{k}`"))),
        }
    }
    Ok(RawHeader {
        version,
        descr: descr.ok_or_else(|| bad("the header has no `descr`".into()))?,
        fortran_order: fortran.ok_or_else(|| bad("the header has no `fortran_order`".into()))?,
        shape: shape.ok_or_else(|| bad("the header has no `shape`".into()))?,
        data_offset,
    })
}

#[derive(Debug)]
enum Literal {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// Parses the Python dict literal numpy writes: `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }`.
fn parse_dict(text: &str) -> std::result::Result<Vec<(String, Literal)>, String> {
    let mut p = Parser {
        s: text.trim_end_matches(['\n', ' ', '\0']).as_bytes(),
        i: 0,
    };
    p.ws();
    p.expect(b'{')?;
    let mut out = Vec::new();
    loop {
        p.ws();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.ws();
        p.expect(b':')?;
        p.ws();
        let value = p.literal()?;
        out.push((key, value));
        p.ws();
        if p.eat(b',') {
            continue;
        }
        p.ws();
        p.expect(b'}')?;
        break;
    }
    p.ws();
    if p.i != p.s.len() {
        return Err("trailing characters after the header dict".into());
    }
    Ok(out)
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && matches!(self.s[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, c: u8) -> std::result::Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!(
                "malformed header dict: expected `{}` at character {}",
                c as char, self.i
            ))
        }
    }
    fn string(&mut self) -> std::result::Result<String, String> {
        let quote = match self.s.get(self.i) {
            Some(&q @ (b'\'' | b'"')) => q,
            _ => {
                return Err(format!(
                    "malformed header dict: expected a string at character {}",
                    self.i
                ));
            }
        };
        self.i += 1;
        let start = self.i;
        while self.i < self.s.len() && self.s[self.i] != quote {
            self.i += 1;
        }
        if self.i == self.s.len() {
            return Err("malformed header dict: unterminated string".into());
        }
        let s = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
        self.i += 1;
        Ok(s)
    }
    fn literal(&mut self) -> std::result::Result<Literal, String> {
        match self.s.get(self.i) {
            Some(b'\'' | b'"') => Ok(Literal::Str(self.string()?)),
            Some(b'(') => {
                self.i += 1;
                let mut dims = Vec::new();
                loop {
                    self.ws();
                    if self.eat(b')') {
                        break;
                    }
                    let start = self.i;
                    while self.i < self.s.len() && self.s[self.i].is_ascii_digit() {
                        self.i += 1;
                    }
                    if start == self.i {
                        return Err(format!(
                            "malformed shape: expected a non-negative integer at character {start}"
                        ));
                    }
                    let digits = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
                    let d: usize = digits
                        .parse()
                        .map_err(|_| format!("shape dimension {digits} is too large"))?;
                    dims.push(d);
                    self.ws();
                    // A trailing `L` (Python 2 longs) is tolerated.
                    self.eat(b'L');
                    self.ws();
                    if self.eat(b',') {
                        continue;
                    }
                    self.ws();
                    self.expect(b')')?;
                    break;
                }
                Ok(Literal::Tuple(dims))
            }
            Some(b'T') if self.s[self.i..].starts_with(b"True") => {
                self.i += 4;
                Ok(Literal::Bool(true))
            }
            Some(b'F') if self.s[self.i..].starts_with(b"False") => {
                self.i += 5;
                Ok(Literal::Bool(false))
            }
            Some(b'[') => Err("structured dtypes are not recordings".into()),
            _ => Err(format!(
                "malformed header dict: unexpected value at character {}",
                self.i
            )),
        }
    }
}

/// A typed view of an array's elements.
#[derive(Clone, Copy, Debug)]
pub enum Samples<'a> {
    /// `<f4` elements.
    F32(&'a [f32]),
    /// `<f8` elements.
    F64(&'a [f64]),
    /// `<i4` elements.
    I32(&'a [i32]),
    /// `<i2` elements.
    I16(&'a [i16]),
}

impl Samples<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            Samples::F32(s) => s.len(),
            Samples::F64(s) => s.len(),
            Samples::I32(s) => s.len(),
            Samples::I16(s) => s.len(),
        }
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Element `i` as f64 (exact for every supported dtype).
    #[inline]
    pub fn get_f64(&self, i: usize) -> f64 {
        match self {
            Samples::F32(s) => s[i] as f64,
            Samples::F64(s) => s[i],
            Samples::I32(s) => s[i] as f64,
            Samples::I16(s) => s[i] as f64,
        }
    }

    /// The element type.
    pub fn dtype(&self) -> Dtype {
        match self {
            Samples::F32(_) => Dtype::F32,
            Samples::F64(_) => Dtype::F64,
            Samples::I32(_) => Dtype::I32,
            Samples::I16(_) => Dtype::I16,
        }
    }
}

/// A memory-mapped, validated `.npy` file.
pub struct NpyFile {
    path: PathBuf,
    header: NpyHeader,
    storage: Storage,
}

/// Where the file's bytes are.
enum Storage {
    /// Memory-mapped (the default).
    Map(memmap2::Mmap),
    /// Read into memory: `len` bytes in 8-byte words, so any data offset
    /// that is a multiple of the element size is aligned for the cast.
    Read { words: Vec<u64>, len: usize },
}

impl Storage {
    fn bytes(&self) -> &[u8] {
        match self {
            Storage::Map(map) => map,
            Storage::Read { words, len } => &bytemuck::cast_slice(words)[..*len],
        }
    }
}

/// Whether `SPINOFF_NO_MMAP` asks [`NpyFile::open`] to read instead of map
/// (set, and neither empty nor `0`).
pub fn read_instead_of_map() -> bool {
    std::env::var_os("SPINOFF_NO_MMAP").is_some_and(|v| !v.is_empty() && v != "0")
}

impl std::fmt::Debug for NpyFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NpyFile")
            .field("path", &self.path)
            .field("header", &self.header)
            .finish()
    }
}

impl NpyFile {
    /// Opens and maps `path`, validating the header and the file's size.
    ///
    /// This is the one place spinoff maps a file. See the module docs for the
    /// contract (no concurrent writer). With `SPINOFF_NO_MMAP=1` in the
    /// environment this is [`NpyFile::open_read`].
    pub fn open(path: &Path) -> Result<NpyFile> {
        if read_instead_of_map() {
            return NpyFile::open_read(path);
        }
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if file_len == 0 {
            return Err(Error::NpyHeader {
                path: path.to_path_buf(),
                reason: "the file is empty".into(),
            });
        }
        // SAFETY: the mapping is read-only and spinoff never writes to
        // recordings; the contract (module docs) is that no other process
        // truncates or rewrites the file while it is mapped. The size is
        // re-checked against the header below before any typed access.
        let map =
            unsafe { memmap2::MmapOptions::new().map(&file) }.map_err(|e| Error::io(path, e))?;
        #[cfg(unix)]
        {
            // Advice only: a failure changes speed, not results.
            let _ = map.advise(memmap2::Advice::Sequential);
        }
        NpyFile::validated(path, Storage::Map(map))
    }

    /// Reads `path` into memory instead of mapping it, then validates it as
    /// [`NpyFile::open`] does. A file truncated or extended while it is read
    /// is an error (the size is checked before, during and after the read),
    /// not a `SIGBUS`. Needs memory for the whole file.
    pub fn open_read(path: &Path) -> Result<NpyFile> {
        use std::io::Read;
        let changed = |what: &str| Error::Recording {
            path: path.to_path_buf(),
            reason: format!(
                "the file {what} while it was read: another process is writing or truncating it"
            ),
        };
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if file_len == 0 {
            return Err(Error::NpyHeader {
                path: path.to_path_buf(),
                reason: "the file is empty".into(),
            });
        }
        let len = usize::try_from(file_len).map_err(|_| Error::Recording {
            path: path.to_path_buf(),
            reason: "the file is too large to read into memory".into(),
        })?;
        let mut words = vec![0u64; len.div_ceil(8)];
        let bytes = &mut bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..len];
        file.read_exact(bytes).map_err(|e| match e.kind() {
            std::io::ErrorKind::UnexpectedEof => changed("shrank"),
            _ => Error::io(path, e),
        })?;
        let mut probe = [0u8; 1];
        let more = file.read(&mut probe).map_err(|e| Error::io(path, e))?;
        let now = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if more != 0 || now > file_len {
            return Err(changed("grew"));
        }
        if now < file_len {
            return Err(changed("shrank"));
        }
        NpyFile::validated(path, Storage::Read { words, len })
    }

    /// Checks the header, the size and the alignment of a file's bytes.
    fn validated(path: &Path, storage: Storage) -> Result<NpyFile> {
        let bytes = storage.bytes();
        let header = parse_header(path, bytes)?;
        let expected = header.data_len().unwrap_or(u64::MAX);
        let actual = bytes.len() as u64 - header.data_offset as u64;
        if expected != actual {
            return Err(Error::ShapeMismatch {
                path: path.to_path_buf(),
                expected,
                actual,
            });
        }
        if header.data_offset % header.dtype.size() != 0 {
            return Err(Error::NpyHeader {
                path: path.to_path_buf(),
                reason: format!(
                    "data offset {} is not aligned to the {}-byte element size",
                    header.data_offset,
                    header.dtype.size()
                ),
            });
        }
        Ok(NpyFile {
            path: path.to_path_buf(),
            header,
            storage,
        })
    }

    /// Whether the bytes are memory-mapped (else they were read into memory).
    pub fn is_mapped(&self) -> bool {
        matches!(self.storage, Storage::Map(_))
    }

    /// The validated header.
    pub fn header(&self) -> &NpyHeader {
        &self.header
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The data bytes after the header.
    pub fn data_bytes(&self) -> &[u8] {
        &self.storage.bytes()[self.header.data_offset..]
    }

    /// The elements, typed. Fails only if the mapping is misaligned, which
    /// `open` already rules out.
    pub fn samples(&self) -> Result<Samples<'_>> {
        let bytes = self.data_bytes();
        let cast_err = |e: bytemuck::PodCastError| Error::NpyHeader {
            path: self.path.clone(),
            reason: format!(
                "cannot view the data as {}: {e:?}",
                self.header.dtype.descr()
            ),
        };
        Ok(match self.header.dtype {
            Dtype::F32 => Samples::F32(bytemuck::try_cast_slice(bytes).map_err(cast_err)?),
            Dtype::F64 => Samples::F64(bytemuck::try_cast_slice(bytes).map_err(cast_err)?),
            Dtype::I32 => Samples::I32(bytemuck::try_cast_slice(bytes).map_err(cast_err)?),
            Dtype::I16 => Samples::I16(bytemuck::try_cast_slice(bytes).map_err(cast_err)?),
        })
    }
}

/// A shape as the Python tuple literal numpy writes: `(5,)`, `(2, 3)`.
pub fn shape_literal(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        dims => format!(
            "({})",
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Builds a version 1.0 `.npy` header for `descr` (a Python literal, e.g.
/// `'<f4'` with quotes, or a structured list) and `shape`, padded so the data
/// starts at a multiple of 64 bytes.
pub fn header_bytes(descr_literal: &str, shape: &[usize]) -> Vec<u8> {
    let shape_text = shape_literal(shape);
    let mut dict =
        format!("{{'descr': {descr_literal}, 'fortran_order': False, 'shape': {shape_text}, }}");
    // Version 1 has a 2-byte header length (prefix 10 bytes); a longer
    // header needs version 2's 4-byte length, and its 12-byte prefix must
    // count in the padding or the data would start 2 bytes past the
    // 64-byte boundary (and fail the alignment check on open).
    let v1 = dict.len() + 1 + 63 <= u16::MAX as usize;
    let prefix = if v1 { 10 } else { 12 };
    let unpadded = prefix + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    dict.extend(std::iter::repeat_n(' ', pad));
    dict.push('\n');
    let (version, len_bytes): (u8, Vec<u8>) = if v1 {
        (1, (dict.len() as u16).to_le_bytes().to_vec())
    } else {
        (2, (dict.len() as u32).to_le_bytes().to_vec())
    };
    let mut out = Vec::with_capacity(12 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[version, 0]);
    out.extend_from_slice(&len_bytes);
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Writes a simple array (`dtype`, `shape`, little-endian `data`) to `w`.
pub fn write_array<W: Write>(
    w: &mut W,
    dtype: Dtype,
    shape: &[usize],
    data: &[u8],
) -> std::io::Result<()> {
    w.write_all(&header_bytes(&format!("'{}'", dtype.descr()), shape))?;
    w.write_all(data)
}
