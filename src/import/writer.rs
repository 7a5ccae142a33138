//! A `.npy` file written one element at a time, its shape filled in at the end.
//!
//! The header is a fixed [`HEADER_LEN`] bytes: a placeholder while the data
//! streams out behind it, rewritten in place with the real shape (padded with
//! spaces to the same length) by [`NpyStream::finish`]. Memory stays one
//! buffer, whatever the array's size.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::npy::Dtype;

/// Bytes reserved for the header: room for a 2-D shape of two 20-digit
/// dimensions, and a multiple of 64 so the data are aligned for any dtype.
pub const HEADER_LEN: usize = 128;

/// A version 1.0 C-order header for `dtype` and `shape`, exactly `len`
/// bytes long (magic and length prefix included); `None` if it does not fit
/// or `len` is not a multiple of 64.
pub fn header_exact(dtype: Dtype, shape: &[usize], len: usize) -> Option<Vec<u8>> {
    let shape_text = crate::npy::shape_literal(shape);
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_text}, }}",
        dtype.descr()
    );
    let dict_len = len.checked_sub(10)?;
    if !len.is_multiple_of(64) || dict_len > u16::MAX as usize || dict.len() + 1 > dict_len {
        return None;
    }
    dict.extend(std::iter::repeat_n(' ', dict_len - 1 - dict.len()));
    dict.push('\n');
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(dict_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    Some(out)
}

/// An `.npy` file being written element by element.
pub struct NpyStream {
    path: PathBuf,
    dtype: Dtype,
    w: BufWriter<File>,
    elements: u64,
}

impl NpyStream {
    /// Creates `path` with a placeholder header.
    pub fn create(path: &Path, dtype: Dtype) -> Result<NpyStream> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        w.write_all(&[0u8; HEADER_LEN])
            .map_err(|e| Error::io(path, e))?;
        Ok(NpyStream {
            path: path.to_path_buf(),
            dtype,
            w,
            elements: 0,
        })
    }

    /// Appends one element (as f32 or f64, whichever the stream's dtype is).
    #[inline]
    pub fn push_f64(&mut self, v: f64) -> Result<()> {
        let r = match self.dtype {
            Dtype::F64 => self.w.write_all(&v.to_le_bytes()),
            _ => self.w.write_all(&(v as f32).to_le_bytes()),
        };
        self.elements += 1;
        r.map_err(|e| Error::io(&self.path, e))
    }

    /// Appends one f32 element to an `<f4` stream.
    #[inline]
    pub fn push_f32(&mut self, v: f32) -> Result<()> {
        debug_assert_eq!(self.dtype, Dtype::F32);
        self.elements += 1;
        self.w
            .write_all(&v.to_le_bytes())
            .map_err(|e| Error::io(&self.path, e))
    }

    /// Writes the real header for `shape` (which must account for every
    /// element pushed), flushes and syncs the file.
    pub fn finish(mut self, shape: &[usize]) -> Result<()> {
        let implied = shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d as u64));
        if implied != Some(self.elements) {
            return Err(Error::Output {
                path: self.path,
                reason: format!(
                    "internal: shape {shape:?} does not hold the {} elements written",
                    self.elements
                ),
            });
        }
        let header = header_exact(self.dtype, shape, HEADER_LEN).ok_or_else(|| Error::Output {
            path: self.path.clone(),
            reason: format!("shape {shape:?} does not fit the reserved header"),
        })?;
        let path = self.path;
        self.w
            .flush()
            .and_then(|()| {
                let file = self.w.get_mut();
                file.seek(SeekFrom::Start(0))?;
                file.write_all(&header)?;
                file.sync_all()
            })
            .map_err(|e| Error::io(&path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::{NpyFile, Samples, parse_raw_header};

    #[test]
    fn the_largest_two_d_shape_fits_and_parses() {
        for shape in [vec![0, 0], vec![usize::MAX, usize::MAX], vec![7]] {
            let h = header_exact(Dtype::F64, &shape, HEADER_LEN).unwrap();
            assert_eq!(h.len(), HEADER_LEN);
            let parsed = parse_raw_header(Path::new("t"), &h).unwrap();
            assert_eq!(parsed.shape, shape);
            assert_eq!(parsed.data_offset, HEADER_LEN);
        }
        assert!(header_exact(Dtype::F32, &[1, 2], 100).is_none());
        assert!(header_exact(Dtype::F32, &[1; 12], 64).is_none());
    }

    #[test]
    fn streams_and_patches_the_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let mut s = NpyStream::create(&p, Dtype::F32).unwrap();
        for i in 0..6 {
            s.push_f64(i as f64 * 0.5).unwrap();
        }
        s.finish(&[3, 2]).unwrap();
        let f = NpyFile::open(&p).unwrap();
        assert_eq!(f.header().shape, [3, 2]);
        let Samples::F32(v) = f.samples().unwrap() else {
            panic!("dtype")
        };
        assert_eq!(v, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
        let mut s = NpyStream::create(&p, Dtype::F64).unwrap();
        s.push_f64(1.0).unwrap();
        assert!(s.finish(&[2]).is_err());
    }
}
