//! Timestamps beside a recording (`timestamps = "t.npy"` in the manifest):
//! checked against `sample_rate_hz`, so revolutions whose windows span a gap,
//! a duplicate or jitter beyond the tolerance can be flagged.
//!
//! The array is 1-D (or `[samples, 1]`), one entry per sample: `<f8` seconds
//! or `<i8` nanoseconds, from any epoch. The method assumes uniform sampling
//! (the lags h and 2h are counted in samples): a sample interval `s` is
//! - a **duplicate** when `s ≤ 0` (repeated or backwards time),
//! - a **gap** when `s > 1.5/fs` (at least one sample missing),
//! - **jitter** when `|s − 1/fs|` exceeds the tolerance,
//!
//! and every revolution whose footprint contains such an interval is flagged
//! (`timing_ok = 0`, `valid = 0`). The tolerance is `timestamp_tolerance_s`,
//! by default 1 % of the sample interval: at 2 rotations/s and 100 Hz a
//! 0.1 ms timing error shifts the phase by 1.3 mrad, 0.13 % of the tilt.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::npy::parse_raw_header;

/// Default jitter tolerance as a fraction of the sample interval.
pub const DEFAULT_TOLERANCE_FRACTION: f64 = 0.01;

/// What the timestamp check found.
#[derive(Clone, Debug, Serialize)]
pub struct TimingReport {
    /// The timestamp file.
    pub path: PathBuf,
    /// Intervals longer than 1.5 sample intervals.
    pub gaps: usize,
    /// Intervals ≤ 0.
    pub duplicates: usize,
    /// Other intervals off by more than the tolerance.
    pub jitter: usize,
    /// The tolerance used, s.
    pub tolerance_s: f64,
    /// `(samples − 1)/(t_last − t_first)`, Hz.
    pub measured_sample_rate_hz: f64,
    /// Revolutions flagged (all gyros).
    pub revolutions_flagged: usize,
    /// Sorted indices `i` of the bad intervals (between samples `i − 1` and `i`).
    #[serde(skip)]
    pub bad_intervals: Vec<usize>,
}

impl TimingReport {
    /// Whether the inclusive sample range `[lo, hi]` spans a bad interval.
    pub fn spans_bad_interval(&self, lo: usize, hi: usize) -> bool {
        let first_after_lo = self.bad_intervals.partition_point(|&i| i <= lo);
        self.bad_intervals
            .get(first_after_lo)
            .is_some_and(|&i| i <= hi)
    }
}

/// Reads and checks the timestamps at `path` for `samples` samples at `fs`.
pub fn check(
    path: &Path,
    samples: usize,
    fs: f64,
    tolerance_s: Option<f64>,
) -> Result<TimingReport> {
    let bad = |reason: String| Error::recording(path, reason);
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let header = parse_raw_header(path, &bytes)?;
    let n = match header.shape[..] {
        [n] | [n, 1] => n,
        _ => {
            return Err(bad(format!(
                "timestamps must be 1-D, found shape {:?}",
                header.shape
            )));
        }
    };
    if header.fortran_order && header.shape.len() > 1 {
        return Err(bad("timestamps must be in C order".into()));
    }
    if n != samples {
        return Err(bad(format!(
            "{n} timestamps for {samples} samples per gyro"
        )));
    }
    let data = &bytes[header.data_offset..];
    if data.len() != n * 8 {
        return Err(Error::ShapeMismatch {
            path: path.to_path_buf(),
            expected: (n * 8) as u64,
            actual: data.len() as u64,
        });
    }
    let words = data
        .chunks_exact(8)
        .map(|c| <[u8; 8]>::try_from(c).unwrap_or([0; 8]));
    // Seconds relative to the first timestamp: exact differences for i8 ns.
    let seconds: Vec<f64> = match header.descr.as_str() {
        "<f8" => {
            let t: Vec<f64> = words.map(f64::from_le_bytes).collect();
            if let Some(i) = t.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("timestamp {i} is not a finite number")));
            }
            let t0 = t.first().copied().unwrap_or(0.0);
            t.into_iter().map(|x| x - t0).collect()
        }
        "<i8" => {
            let t: Vec<i64> = words.map(i64::from_le_bytes).collect();
            let t0 = t.first().copied().unwrap_or(0);
            t.into_iter()
                .map(|x| x.wrapping_sub(t0) as f64 * 1e-9)
                .collect()
        }
        d => {
            return Err(bad(format!(
                "timestamp dtype `{d}` is not supported (use <f8 seconds or <i8 nanoseconds)"
            )));
        }
    };
    let dt = 1.0 / fs;
    let tolerance_s = tolerance_s.unwrap_or(DEFAULT_TOLERANCE_FRACTION * dt);
    let mut report = TimingReport {
        path: path.to_path_buf(),
        gaps: 0,
        duplicates: 0,
        jitter: 0,
        tolerance_s,
        measured_sample_rate_hz: f64::NAN,
        revolutions_flagged: 0,
        bad_intervals: Vec::new(),
    };
    let mut good = 0usize;
    for i in 1..n {
        let s = seconds[i] - seconds[i - 1];
        if s <= 0.0 {
            report.duplicates += 1;
        } else if s > 1.5 * dt {
            report.gaps += 1;
        } else if (s - dt).abs() > tolerance_s {
            report.jitter += 1;
        } else {
            good += 1;
            continue;
        }
        report.bad_intervals.push(i);
    }
    if n > 1 {
        report.measured_sample_rate_hz = (n - 1) as f64 / (seconds[n - 1] - seconds[0]);
        if good * 2 < n - 1 {
            return Err(bad(format!(
                "the timestamps do not match sample_rate_hz = {fs}: only {good} of {} intervals lie within {tolerance_s:e} s of 1/fs (measured rate {:.6} Hz)",
                n - 1,
                report.measured_sample_rate_hz
            )));
        }
    }
    Ok(report)
}
