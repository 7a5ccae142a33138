//! What an import wrote and found: the report returned to the caller and
//! written as the provenance file.

use std::path::PathBuf;

use serde::Serialize;

/// What an import wrote and found.
#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    /// spinoff's version.
    pub spinoff_version: &'static str,
    /// The CSV read.
    pub source: PathBuf,
    /// Its size, bytes.
    pub source_bytes: u64,
    /// The recording directory.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest_path: PathBuf,
    /// Lines in the file (header, comments and blank lines included).
    pub lines: u64,
    /// Samples per gyro.
    pub samples: usize,
    /// Gyro names, in array order.
    pub gyros: Vec<String>,
    /// The 1-based CSV column of each gyro.
    pub gyro_columns: Vec<usize>,
    /// The 1-based CSV column of the times.
    pub time_column: Option<usize>,
    /// The delimiter used (`,`, `;`, `tab`, `whitespace`…).
    pub delimiter: String,
    /// Whether line 1 (the first non-comment line) was a header.
    pub header: bool,
    /// The output dtype.
    pub dtype: &'static str,
    /// The manifest's sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Regular steps ÷ their total time, Hz (with a time column).
    pub measured_sample_rate_hz: Option<f64>,
    /// Time steps outside the tolerance (kept with `keep_irregular`).
    pub irregular_steps: u64,
    /// The line of the first irregular step.
    pub first_irregular_line: Option<u64>,
}
