//! The CSV's physical lines: read one at a time with a length limit,
//! numbered from 1, blank lines and `#` comments skipped; and the shape of
//! the errors that name a line.

use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use super::MAX_LINE_BYTES;
use crate::error::{Error, Result};

/// Physical lines of the CSV, numbered from 1, with blank lines and `#`
/// comments skipped.
pub(super) struct Lines<R> {
    reader: R,
    path: PathBuf,
    buf: Vec<u8>,
    /// The number of the line in `buf`.
    pub(super) number: u64,
}

impl<R: BufRead> Lines<R> {
    pub(super) fn new(reader: R, path: &Path) -> Self {
        Lines {
            reader,
            path: path.to_path_buf(),
            buf: Vec::new(),
            number: 0,
        }
    }

    /// The next line that is neither blank nor a comment, without its line
    /// end; `None` at the end of the file.
    pub(super) fn next_content(&mut self) -> Result<Option<(u64, &[u8])>> {
        loop {
            self.buf.clear();
            let limit = MAX_LINE_BYTES as u64 + 2;
            let n = (&mut self.reader)
                .take(limit)
                .read_until(b'\n', &mut self.buf)
                .map_err(|e| Error::io(&self.path, e))?;
            if n == 0 {
                return Ok(None);
            }
            self.number += 1;
            let complete = self.buf.last() == Some(&b'\n');
            if complete {
                self.buf.pop();
                if self.buf.last() == Some(&b'\r') {
                    self.buf.pop();
                }
            }
            if self.buf.len() > MAX_LINE_BYTES || (!complete && n as u64 == limit) {
                return Err(line_error(
                    &self.path,
                    self.number,
                    format!("longer than {MAX_LINE_BYTES} bytes; is this a text CSV?"),
                ));
            }
            let start = if self.number == 1 && self.buf.starts_with(b"\xEF\xBB\xBF") {
                3
            } else {
                0
            };
            let line = &self.buf[start..];
            let first = line.iter().position(|b| !matches!(b, b' ' | b'\t' | b'\r'));
            match first {
                None => continue,
                Some(i) if line[i] == b'#' => continue,
                Some(_) => return Ok(Some((self.number, &self.buf[start..]))),
            }
        }
    }
}

/// An error about line `line` of the CSV at `path`.
pub(super) fn line_error(path: &Path, line: u64, reason: impl std::fmt::Display) -> Error {
    Error::recording(path, format!("line {line}: {reason}"))
}

/// A field as it may appear in a message: lossy UTF-8, at most 40 characters.
pub(super) fn shown(field: &[u8]) -> String {
    let s = String::from_utf8_lossy(field);
    let mut out: String = s.chars().take(40).collect();
    if s.chars().count() > 40 {
        out.push('…');
    }
    format!("{out:?}")
}
