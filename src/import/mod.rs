//! `spinoff import`: a logged CSV becomes a recording (`data.npy` +
//! `manifest.toml`, and `timestamps.npy` when the CSV has a time column).
//!
//! # Streaming
//! The CSV is read one line at a time and every sample goes straight into a
//! sample-major `.npy` (`[samples, gyros]`, C order) whose header is written
//! last (see [`writer`]): memory is a few buffers whatever the file's size. A
//! line longer than [`MAX_LINE_BYTES`] is refused, so a file without newlines
//! cannot exhaust memory either. The output directory is written atomically
//! ([`AtomicDir`]): a failed import leaves nothing behind.
//!
//! # What a line may hold
//! - Fields split by a delimiter (guessed from the first lines unless given,
//!   see [`csv::sniff`]); quoted fields, spaces around fields, CRLF line ends
//!   and a UTF-8 byte-order mark are accepted.
//! - Blank lines and lines whose first non-blank character is `#` are
//!   skipped, but still counted: every error names the 1-based line number
//!   in the file, header and comments included.
//! - A header (first line) is detected when one of its fields is not a
//!   number, unless `header` is forced either way. Columns are selected by
//!   1-based index or, with a header, by name.
//! - Every data line has as many fields as the first line; each selected
//!   field is a number (`NaN` marks a missing sample: it invalidates only
//!   the revolutions that read it); an empty field is an error.
//!
//! # The time column
//! Optional. Its values (seconds, any epoch) are written to
//! `timestamps.npy` (`<f8`) and named in the manifest, so `process` flags
//! revolutions that span timing faults (see [`crate::timestamps`]). Each
//! step must be positive and lie within `time_tolerance` (a fraction of the
//! nominal step, by default [`DEFAULT_TOLERANCE_FRACTION`], the same as
//! `process` uses) of the nominal step: `1/rate_hz` when the rate is given,
//! else the median of the first [`MEDIAN_STEPS`] steps. The first step that
//! is not is refused with its line number, unless `keep_irregular` is set.
//! Without a given rate, the rate is the mean of the regular steps over the
//! whole file (exact for quantised timestamps, where the median is not),
//! rounded to 9 significant digits so that `0.01`-second steps give 100 Hz,
//! not 99.99999999999991 Hz.

pub mod csv;
pub mod writer;

use std::fs::{self, File};
use std::io::{BufRead, BufReader, ErrorKind, Read};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::Serialize;

pub use csv::Delimiter;

use crate::error::{Error, Result};
use crate::manifest::{GyroEntry, Layout, Manifest, PairEntry, Quantity, Site, Unit};
use crate::npy::Dtype;
use crate::output::AtomicDir;
pub use crate::timestamps::DEFAULT_TOLERANCE_FRACTION;
use writer::NpyStream;

/// The data file written into the recording directory.
pub const DATA_FILE: &str = "data.npy";
/// The timestamps file (with a time column).
pub const TIMESTAMPS_FILE: &str = "timestamps.npy";
/// The manifest.
pub const MANIFEST_FILE: &str = "manifest.toml";
/// What was imported from where, and how (also marks a directory that an
/// import may replace).
pub const PROVENANCE_FILE: &str = "import.json";
/// The longest line accepted, bytes.
pub const MAX_LINE_BYTES: usize = 1 << 20;
/// Steps of the time column whose median is the nominal step (when no rate is given).
pub const MEDIAN_STEPS: usize = 1024;
/// Lines (blank lines and comments aside) the delimiter is guessed from.
const SNIFF_LINES: usize = 16;

/// A column of the CSV: a 1-based index or a header name.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum ColumnRef {
    /// 1-based column number (1 is the first column).
    Index(usize),
    /// The column's name in the header.
    Name(String),
}

impl FromStr for ColumnRef {
    type Err = String;

    /// Digits are a 1-based index, anything else a header name.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let s = s.trim();
        if s.is_empty() {
            return Err("an empty column reference".into());
        }
        if s.bytes().all(|b| b.is_ascii_digit()) {
            match s.parse::<usize>() {
                Ok(0) => Err("columns are numbered from 1".into()),
                Ok(i) => Ok(ColumnRef::Index(i)),
                Err(_) => Err(format!("column number {s} is too large")),
            }
        } else {
            Ok(ColumnRef::Name(s.to_string()))
        }
    }
}

impl std::fmt::Display for ColumnRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ColumnRef::Index(i) => write!(f, "column {i}"),
            ColumnRef::Name(n) => write!(f, "column `{n}`"),
        }
    }
}

/// How to read the CSV and what the recording is.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// The gyro columns, in output order; `None`: every column but the time column.
    pub columns: Option<Vec<ColumnRef>>,
    /// Gyro names; `None`: the header's names, else `col<N>` (N 1-based).
    pub names: Option<Vec<String>>,
    /// Samples per second; required without a time column.
    pub sample_rate_hz: Option<f64>,
    /// Signed rotations per second, one per gyro.
    pub rotation_hz: Vec<f64>,
    /// Turntable angle at sample 0, degrees, one per gyro (`None`: 0).
    pub phase0_deg: Option<Vec<f64>>,
    /// What the samples are.
    pub quantity: Quantity,
    /// Their unit.
    pub unit: Unit,
    /// Radians per count (with `unit = counts`).
    pub counts_scale: Option<f64>,
    /// Angle output wraps at ±180°.
    pub wrap: bool,
    /// `None`: guess from the first lines.
    pub delimiter: Option<Delimiter>,
    /// `None`: a header when the first line holds a non-number.
    pub header: Option<bool>,
    /// A column of times in seconds.
    pub time_column: Option<ColumnRef>,
    /// Step tolerance as a fraction of the nominal step (`None`: the default).
    pub time_tolerance: Option<f64>,
    /// Import despite irregular time steps (`process` flags what they touch).
    pub keep_irregular: bool,
    /// `<f4` or `<f8` output.
    pub dtype: Dtype,
    /// The site, for the single-gyro Earth correction.
    pub site: Option<Site>,
    /// Counter-rotating pairs.
    pub pairs: Vec<PairEntry>,
}

impl ImportOptions {
    /// Options with everything optional left out: all columns but a time
    /// column, guessed delimiter and header, `<f8` output.
    pub fn new(quantity: Quantity, unit: Unit, rotation_hz: Vec<f64>) -> ImportOptions {
        ImportOptions {
            columns: None,
            names: None,
            sample_rate_hz: None,
            rotation_hz,
            phase0_deg: None,
            quantity,
            unit,
            counts_scale: None,
            wrap: false,
            delimiter: None,
            header: None,
            time_column: None,
            time_tolerance: None,
            keep_irregular: false,
            dtype: Dtype::F64,
            site: None,
            pairs: Vec::new(),
        }
    }
}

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

/// Imports `csv_path` into the recording directory `out_dir`.
///
/// `out_dir` is replaced only if it is empty or holds an earlier import's
/// [`PROVENANCE_FILE`]. Errors about the file's content are
/// [`Error::Recording`] naming the CSV and starting `line N:`; inconsistent
/// options are [`Error::Usage`].
pub fn import_csv(csv_path: &Path, out_dir: &Path, opts: &ImportOptions) -> Result<ImportReport> {
    check_options(opts)?;
    check_replaceable(csv_path, out_dir)?;
    let file = File::open(csv_path).map_err(|e| Error::io(csv_path, e))?;
    let source_bytes = file.metadata().map_err(|e| Error::io(csv_path, e))?.len();
    let mut lines = Lines::new(BufReader::with_capacity(1 << 20, file), csv_path);
    import_lines(&mut lines, csv_path, source_bytes, out_dir, opts)
}

/// Option checks that need no file.
fn check_options(opts: &ImportOptions) -> Result<()> {
    let usage = |m: String| Err(Error::Usage(m));
    if !matches!(opts.dtype, Dtype::F32 | Dtype::F64) {
        return usage(format!(
            "import writes <f4 or <f8, not {}",
            opts.dtype.descr()
        ));
    }
    if let Some(r) = opts.sample_rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return usage(format!("--rate-hz must be a positive number, got {r}"));
        }
    } else if opts.time_column.is_none() {
        return usage("give --rate-hz, or a --time-column to measure the rate from".into());
    }
    if let Some(t) = opts.time_tolerance {
        if !(t.is_finite() && t > 0.0 && t < 0.5) {
            return usage(format!(
                "--time-tolerance is a fraction of the sample step in (0, 0.5), got {t}"
            ));
        }
        if opts.time_column.is_none() {
            return usage("--time-tolerance needs --time-column".into());
        }
    }
    if opts.keep_irregular && opts.time_column.is_none() {
        return usage("--keep-irregular needs --time-column".into());
    }
    if opts.rotation_hz.is_empty() {
        return usage("give --rotation-hz, one signed rate per gyro".into());
    }
    Ok(())
}

/// Refuses to replace a directory that is not an earlier import, or one that
/// holds the CSV itself.
fn check_replaceable(csv_path: &Path, out_dir: &Path) -> Result<()> {
    let refuse = |reason: String| {
        Err(Error::Output {
            path: out_dir.to_path_buf(),
            reason,
        })
    };
    match fs::symlink_metadata(out_dir) {
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(out_dir, e)),
        Ok(meta) if !meta.is_dir() => return refuse("it exists and is not a directory".into()),
        Ok(_) => {}
    }
    if let (Ok(csv), Ok(out)) = (csv_path.canonicalize(), out_dir.canonicalize())
        && csv.starts_with(&out)
    {
        return refuse(
            "the CSV being imported lies inside it; choose another output directory".into(),
        );
    }
    let empty = fs::read_dir(out_dir)
        .map_err(|e| Error::io(out_dir, e))?
        .next()
        .is_none();
    if empty || out_dir.join(PROVENANCE_FILE).is_file() {
        Ok(())
    } else {
        refuse(format!(
            "the directory exists and holds no {PROVENANCE_FILE}, so it is not an earlier import; refusing to replace it"
        ))
    }
}

/// Physical lines of the CSV, numbered from 1, with blank lines and `#`
/// comments skipped.
struct Lines<R> {
    reader: R,
    path: PathBuf,
    buf: Vec<u8>,
    /// The number of the line in `buf`.
    number: u64,
}

impl<R: BufRead> Lines<R> {
    fn new(reader: R, path: &Path) -> Self {
        Lines {
            reader,
            path: path.to_path_buf(),
            buf: Vec::new(),
            number: 0,
        }
    }

    /// The next line that is neither blank nor a comment, without its line
    /// end; `None` at the end of the file.
    fn next_content(&mut self) -> Result<Option<(u64, &[u8])>> {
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

fn line_error(path: &Path, line: u64, reason: impl std::fmt::Display) -> Error {
    Error::recording(path, format!("line {line}: {reason}"))
}

/// A field as it may appear in a message: lossy UTF-8, at most 40 characters.
fn shown(field: &[u8]) -> String {
    let s = String::from_utf8_lossy(field);
    let mut out: String = s.chars().take(40).collect();
    if s.chars().count() > 40 {
        out.push('…');
    }
    format!("{out:?}")
}

/// The selected columns, 0-based, resolved against the first line.
struct Selection {
    gyro_cols: Vec<usize>,
    time_col: Option<usize>,
    names: Vec<String>,
    fields: usize,
}

fn resolve(
    path: &Path,
    first_line: u64,
    header: Option<&[String]>,
    fields: usize,
    opts: &ImportOptions,
) -> Result<Selection> {
    let at = |reason: String| line_error(path, first_line, reason);
    let find = |c: &ColumnRef| -> Result<usize> {
        match c {
            ColumnRef::Index(i) if *i <= fields => Ok(i - 1),
            ColumnRef::Index(i) => Err(at(format!(
                "there is no column {i}: the line has {fields} field{}",
                if fields == 1 { "" } else { "s" }
            ))),
            ColumnRef::Name(n) => {
                let Some(names) = header else {
                    return Err(at(format!(
                        "column `{n}` is named, but the file has no header (its first line is numbers); name columns by number, or pass --header"
                    )));
                };
                names.iter().position(|h| h == n).ok_or_else(|| {
                    at(format!(
                        "no column named `{n}` in the header (it has {})",
                        names
                            .iter()
                            .map(|h| format!("`{h}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
            }
        }
    };
    let time_col = opts.time_column.as_ref().map(find).transpose()?;
    let gyro_cols: Vec<usize> = match &opts.columns {
        Some(cols) => cols.iter().map(find).collect::<Result<_>>()?,
        None => (0..fields).filter(|&c| Some(c) != time_col).collect(),
    };
    if gyro_cols.is_empty() {
        return Err(at(
            "no gyro columns: the only column is the time column".into()
        ));
    }
    for (k, c) in gyro_cols.iter().enumerate() {
        if Some(*c) == time_col {
            return Err(Error::Usage(format!(
                "column {} is both the time column and a gyro column",
                c + 1
            )));
        }
        if gyro_cols[..k].contains(c) {
            return Err(Error::Usage(format!(
                "column {} is selected twice in --columns",
                c + 1
            )));
        }
    }
    let g = gyro_cols.len();
    let names = match &opts.names {
        Some(n) if n.len() != g => {
            return Err(Error::Usage(format!(
                "{} names for {g} gyro columns",
                n.len()
            )));
        }
        Some(n) => n.clone(),
        None => gyro_cols
            .iter()
            .map(|&c| match header {
                Some(h) if !h[c].trim().is_empty() => h[c].trim().to_string(),
                _ => format!("col{}", c + 1),
            })
            .collect(),
    };
    if opts.rotation_hz.len() != g {
        return Err(Error::Usage(format!(
            "{} --rotation-hz values for {g} gyro columns ({})",
            opts.rotation_hz.len(),
            names.join(", ")
        )));
    }
    if let Some(p) = &opts.phase0_deg
        && p.len() != g
    {
        return Err(Error::Usage(format!(
            "{} --phase0-deg values for {g} gyro columns",
            p.len()
        )));
    }
    Ok(Selection {
        gyro_cols,
        time_col,
        names,
        fields,
    })
}

/// The manifest for `sel` at `rate` (timestamps named when there is a time column).
fn manifest(opts: &ImportOptions, sel: &Selection, rate: f64) -> Manifest {
    let phase0 = |i: usize| opts.phase0_deg.as_ref().map_or(0.0, |p| p[i]);
    let has_time = sel.time_col.is_some();
    Manifest {
        data: DATA_FILE.into(),
        layout: Layout::SampleMajor,
        timestamps: has_time.then(|| TIMESTAMPS_FILE.into()),
        timestamp_tolerance_s: opts.time_tolerance.filter(|_| has_time).map(|f| f / rate),
        sample_rate_hz: rate,
        quantity: opts.quantity,
        unit: opts.unit,
        counts_scale: opts.counts_scale,
        wrap: opts.wrap,
        site: opts.site,
        gyro: sel
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| GyroEntry {
                name: name.clone(),
                rotation_hz: opts.rotation_hz[i],
                phase0_deg: phase0(i),
            })
            .collect(),
        pair: opts.pairs.clone(),
    }
}

fn import_lines<R: BufRead>(
    lines: &mut Lines<R>,
    path: &Path,
    source_bytes: u64,
    out_dir: &Path,
    opts: &ImportOptions,
) -> Result<ImportReport> {
    // The first content lines, to guess the delimiter and the header from.
    let mut head: Vec<(u64, Vec<u8>)> = Vec::new();
    while head.len() < SNIFF_LINES {
        match lines.next_content()? {
            Some((n, l)) => head.push((n, l.to_vec())),
            None => break,
        }
    }
    let Some((first_no, first)) = head.first().cloned() else {
        return Err(if lines.number == 0 {
            line_error(path, 1, "the file is empty")
        } else {
            line_error(
                path,
                lines.number,
                "the file holds no data, only blank lines and # comments",
            )
        });
    };
    let delim = match opts.delimiter {
        Some(d) => d,
        None => {
            let refs: Vec<&[u8]> = head.iter().map(|(_, l)| l.as_slice()).collect();
            csv::sniff(&refs).ok_or_else(|| {
                Error::recording(
                    path,
                    format!(
                        "lines {}–{}: cannot tell the delimiter (no one of tab, `;`, `,`, `|` or whitespace gives every line the same number of fields); pass --delimiter",
                        first_no,
                        head.last().map_or(first_no, |h| h.0)
                    ),
                )
            })?
        }
    };
    let mut ranges = Vec::new();
    csv::split(&first, delim, &mut ranges).map_err(|e| line_error(path, first_no, e))?;
    let fields = ranges.len();
    let looks_like_header = ranges
        .iter()
        .any(|&(a, b)| csv::number_f64(&first[a..b]).is_none());
    let has_header = opts.header.unwrap_or(looks_like_header);
    let header: Option<Vec<String>> = if has_header {
        let names = ranges
            .iter()
            .map(|&(a, b)| csv::text(&first[a..b]).map(|t| t.trim().to_string()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| line_error(path, first_no, "the header is not UTF-8 text"))?;
        Some(names)
    } else {
        None
    };
    let sel = resolve(path, first_no, header.as_deref(), fields, opts)?;
    let manifest_path = out_dir.join(MANIFEST_FILE);
    // Fail on inconsistent options (pairs, names, counts_scale…) before
    // reading the data; the real rate is checked again at the end.
    manifest(opts, &sel, opts.sample_rate_hz.unwrap_or(1.0)).validate(&manifest_path)?;

    let dir = AtomicDir::create(out_dir)?;
    let mut data = NpyStream::create(&dir.path().join(DATA_FILE), opts.dtype)?;
    let mut times = match sel.time_col {
        Some(_) => Some(NpyStream::create(
            &dir.path().join(TIMESTAMPS_FILE),
            Dtype::F64,
        )?),
        None => None,
    };
    let mut timing = TimeCheck::new(
        opts.sample_rate_hz.map(|r| 1.0 / r),
        opts.time_tolerance.unwrap_or(DEFAULT_TOLERANCE_FRACTION),
        opts.keep_irregular,
    );
    let mut parser = LineParser {
        path,
        delim,
        sel: &sel,
        header_names: header.as_deref(),
        dtype: opts.dtype,
        exact_counts: opts.unit == Unit::Counts,
        ranges,
        first_data_line: None,
    };
    let mut samples = 0usize;
    let mut on_line = |number: u64, line: &[u8]| -> Result<()> {
        let t = parser.parse(number, line, &mut data)?;
        if let (Some(t), Some(ts)) = (t, times.as_mut()) {
            ts.push_f64(t)?;
            timing
                .push(number, t)
                .map_err(|(n, e)| line_error(path, n, e))?;
        }
        samples += 1;
        Ok(())
    };
    let skip = usize::from(has_header);
    for (number, line) in head.iter().skip(skip) {
        on_line(*number, line)?;
    }
    while let Some((number, line)) = lines.next_content()? {
        on_line(number, line)?;
    }
    let end = lines.number;
    if samples < 2 {
        let what = if samples == 0 {
            "no data lines".to_string()
        } else {
            "only one data line".to_string()
        };
        let after = if has_header {
            format!(" after the header on line {first_no}")
        } else {
            String::new()
        };
        return Err(line_error(
            path,
            end + 1,
            format!("{what}{after}: a recording needs at least 2 samples"),
        ));
    }
    let timed = timing.finish().map_err(|(n, e)| line_error(path, n, e))?;
    let measured = times.is_some().then_some(timed.measured_rate_hz);
    let rate = match (opts.sample_rate_hz, measured) {
        (Some(r), _) => r,
        (None, Some(m)) if m.is_finite() && m > 0.0 => round_significant(m, 9),
        (None, _) => {
            return Err(Error::recording(
                path,
                "the time column gives no usable sample rate (no regular steps); pass --rate-hz",
            ));
        }
    };
    let g = sel.gyro_cols.len();
    data.finish(&[samples, g])?;
    if let Some(ts) = times {
        ts.finish(&[samples])?;
    }
    let m = manifest(opts, &sel, rate);
    m.validate(&manifest_path)?;
    write_small(&dir.path().join(MANIFEST_FILE), m.to_toml().as_bytes())?;
    let report = ImportReport {
        spinoff_version: env!("CARGO_PKG_VERSION"),
        source: path.to_path_buf(),
        source_bytes,
        dir: out_dir.to_path_buf(),
        manifest_path,
        lines: end,
        samples,
        gyros: sel.names.clone(),
        gyro_columns: sel.gyro_cols.iter().map(|c| c + 1).collect(),
        time_column: sel.time_col.map(|c| c + 1),
        delimiter: delim.name(),
        header: has_header,
        dtype: opts.dtype.descr(),
        sample_rate_hz: rate,
        measured_sample_rate_hz: measured,
        irregular_steps: timed.irregular,
        first_irregular_line: timed.first_irregular_line,
    };
    let json = serde_json::to_vec_pretty(&report).map_err(|e| Error::Output {
        path: dir.path().join(PROVENANCE_FILE),
        reason: e.to_string(),
    })?;
    write_small(&dir.path().join(PROVENANCE_FILE), &json)?;
    dir.commit()?;
    Ok(report)
}

fn write_small(path: &Path, bytes: &[u8]) -> Result<()> {
    fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// `x` to `digits` significant decimal digits.
fn round_significant(x: f64, digits: usize) -> f64 {
    format!("{x:.*e}", digits.saturating_sub(1))
        .parse()
        .unwrap_or(x)
}

/// Reads the selected fields of one data line.
struct LineParser<'a> {
    path: &'a Path,
    delim: Delimiter,
    sel: &'a Selection,
    header_names: Option<&'a [String]>,
    dtype: Dtype,
    /// Counts must survive the conversion to the output dtype exactly.
    exact_counts: bool,
    ranges: Vec<(usize, usize)>,
    first_data_line: Option<u64>,
}

impl LineParser<'_> {
    /// Writes the line's gyro samples to `data`; returns its time, if any.
    fn parse(&mut self, number: u64, line: &[u8], data: &mut NpyStream) -> Result<Option<f64>> {
        let at = |reason: String| line_error(self.path, number, reason);
        csv::split(line, self.delim, &mut self.ranges).map_err(at)?;
        if self.ranges.len() != self.sel.fields {
            let first = match (self.header_names, self.first_data_line) {
                (Some(_), _) => "the header".to_string(),
                (None, Some(n)) => format!("line {n}"),
                (None, None) => "the first line".to_string(),
            };
            return Err(at(format!(
                "{} fields, but {first} has {} (delimiter {})",
                self.ranges.len(),
                self.sel.fields,
                self.delim
            )));
        }
        self.first_data_line.get_or_insert(number);
        for &c in &self.sel.gyro_cols {
            let (a, b) = self.ranges[c];
            let field = &line[a..b];
            match self.dtype {
                Dtype::F32 => {
                    let v = csv::number_f32(field)
                        .ok_or_else(|| self.not_a_number(number, c, field))?;
                    // The f64 reading is needed only to tell overflow from
                    // `inf`, and to check counts: not on every field.
                    let wide = if v.is_infinite() || self.exact_counts {
                        csv::number_f64(field).unwrap_or(f64::NAN)
                    } else {
                        f64::from(v)
                    };
                    if v.is_infinite() && wide.is_finite() {
                        return Err(at(format!(
                            "{}: {} overflows <f4; use --dtype f8",
                            self.column(c),
                            shown(field)
                        )));
                    }
                    if self.exact_counts && wide.is_finite() && f64::from(v) != wide {
                        return Err(at(format!(
                            "{}: count {} is not exact in <f4; use --dtype f8",
                            self.column(c),
                            shown(field)
                        )));
                    }
                    data.push_f32(v)?;
                }
                _ => {
                    let v = csv::number_f64(field)
                        .ok_or_else(|| self.not_a_number(number, c, field))?;
                    data.push_f64(v)?;
                }
            }
        }
        let Some(c) = self.sel.time_col else {
            return Ok(None);
        };
        let (a, b) = self.ranges[c];
        let field = &line[a..b];
        let t = csv::number_f64(field).ok_or_else(|| self.not_a_number(number, c, field))?;
        if !t.is_finite() {
            return Err(at(format!(
                "{}: time {} is not a finite number",
                self.column(c),
                shown(field)
            )));
        }
        Ok(Some(t))
    }

    fn column(&self, c: usize) -> String {
        match self.header_names {
            Some(h) => format!("column {} (`{}`)", c + 1, h[c]),
            None => format!("column {}", c + 1),
        }
    }

    fn not_a_number(&self, number: u64, c: usize, field: &[u8]) -> Error {
        let trimmed = csv::text(field)
            .map(|t| t.trim().is_empty())
            .unwrap_or(false);
        let reason = if trimmed {
            format!(
                "{}: empty field (write NaN for a missing sample)",
                self.column(c)
            )
        } else {
            let hint = if self.delim != Delimiter::Byte(b',') && field.contains(&b',') {
                " (decimal commas are not supported)"
            } else {
                ""
            };
            format!(
                "{}: cannot read {} as a number{hint}",
                self.column(c),
                shown(field)
            )
        };
        line_error(self.path, number, reason)
    }
}

/// The regularity check of the time column (module docs).
struct TimeCheck {
    /// The nominal step, s, once known.
    nominal: Option<f64>,
    tolerance: f64,
    keep_irregular: bool,
    /// Times seen before the nominal step is known (no rate given).
    pending: Vec<(u64, f64)>,
    /// The previous (line, time).
    prev: Option<(u64, f64)>,
    /// The first time.
    first: Option<f64>,
    /// The sum of the irregular steps, s (the regular ones sum to the span less this).
    irregular_sum: f64,
    regular: u64,
    irregular: u64,
    first_irregular_line: Option<u64>,
}

/// What the time column gave.
struct Timed {
    measured_rate_hz: f64,
    irregular: u64,
    first_irregular_line: Option<u64>,
}

impl TimeCheck {
    fn new(nominal: Option<f64>, tolerance: f64, keep_irregular: bool) -> Self {
        TimeCheck {
            nominal,
            tolerance,
            keep_irregular,
            pending: Vec::new(),
            prev: None,
            first: None,
            irregular_sum: 0.0,
            regular: 0,
            irregular: 0,
            first_irregular_line: None,
        }
    }

    /// Takes the time on `line`. An error names its line: this one, or, when
    /// the median has just been fixed, the first pending one that breaks the
    /// tolerance.
    fn push(&mut self, line: u64, t: f64) -> std::result::Result<(), (u64, String)> {
        if self.nominal.is_some() {
            return self.step(line, t).map_err(|e| (line, e));
        }
        if let Some(&(pl, pt)) = self.pending.last()
            && t <= pt
            && !self.keep_irregular
        {
            return Err((line, not_increasing(t, pl, pt)));
        }
        self.pending.push((line, t));
        if self.pending.len() > MEDIAN_STEPS {
            self.settle()?;
        }
        Ok(())
    }

    /// Fixes the nominal step from the pending times and checks them.
    fn settle(&mut self) -> std::result::Result<(), (u64, String)> {
        let mut steps: Vec<f64> = self.pending.windows(2).map(|w| w[1].1 - w[0].1).collect();
        if steps.is_empty() {
            return Ok(());
        }
        let mid = steps.len() / 2;
        steps.select_nth_unstable_by(mid, f64::total_cmp);
        let median = steps[mid];
        if median.is_nan() || median <= 0.0 {
            let line = self.pending.get(mid + 1).map_or(0, |p| p.0);
            return Err((
                line,
                "the time column does not increase: its median step is not positive".into(),
            ));
        }
        self.nominal = Some(median);
        for (line, t) in std::mem::take(&mut self.pending) {
            self.step(line, t).map_err(|e| (line, e))?;
        }
        Ok(())
    }

    fn step(&mut self, line: u64, t: f64) -> std::result::Result<(), String> {
        let nominal = self.nominal.unwrap_or(f64::NAN);
        let prev = self.prev.replace((line, t));
        let Some((pl, pt)) = prev else {
            self.first = Some(t);
            return Ok(());
        };
        let s = t - pt;
        let regular = s > 0.0 && (s - nominal).abs() <= self.tolerance * nominal;
        if regular {
            self.regular += 1;
            return Ok(());
        }
        self.irregular += 1;
        self.irregular_sum += s;
        self.first_irregular_line.get_or_insert(line);
        if self.keep_irregular {
            return Ok(());
        }
        if s <= 0.0 {
            return Err(not_increasing(t, pl, pt));
        }
        let kind = if s > 1.5 * nominal {
            format!("a gap of {:.2} steps (missing samples?)", s / nominal)
        } else {
            format!("off by {:.1} % of the step", 100.0 * (s / nominal - 1.0))
        };
        Err(format!(
            "time step {s:e} s from line {pl} is {kind}: the nominal step is {nominal:e} s ({} Hz) and the tolerance {} % of it; check the log for dropped samples, raise --time-tolerance for a jittery clock, or pass --keep-irregular to import anyway (process then flags the revolutions that span it)",
            round_significant(1.0 / nominal, 9),
            100.0 * self.tolerance
        ))
    }

    fn finish(mut self) -> std::result::Result<Timed, (u64, String)> {
        if self.nominal.is_none() {
            self.settle()?;
        }
        // The span less the irregular steps: no rounding that grows with the
        // number of steps, as a running sum of 10⁹ steps would have.
        let span = match (self.first, self.prev) {
            (Some(first), Some((_, last))) => last - first,
            _ => f64::NAN,
        };
        Ok(Timed {
            measured_rate_hz: self.regular as f64 / (span - self.irregular_sum),
            irregular: self.irregular,
            first_irregular_line: self.first_irregular_line,
        })
    }
}

fn not_increasing(t: f64, prev_line: u64, prev_t: f64) -> String {
    format!(
        "time {t} does not increase from {prev_t} on line {prev_line} (repeated or backwards time); pass --keep-irregular to import anyway"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_refs() {
        assert_eq!("3".parse(), Ok(ColumnRef::Index(3)));
        assert_eq!(" gx ".parse(), Ok(ColumnRef::Name("gx".into())));
        assert!("0".parse::<ColumnRef>().is_err());
        assert!("".parse::<ColumnRef>().is_err());
        assert!("99999999999999999999999".parse::<ColumnRef>().is_err());
    }

    #[test]
    fn rounds_to_significant_digits() {
        assert_eq!(round_significant(99.999_999_999_999_91, 9), 100.0);
        assert_eq!(round_significant(100.003, 9), 100.003);
        assert_eq!(round_significant(127.999_999_999_7, 9), 128.0);
    }

    #[test]
    fn time_check_uses_the_median_and_names_the_first_bad_line() {
        let mut c = TimeCheck::new(None, 0.01, false);
        for i in 0..10 {
            c.push(i + 2, i as f64 * 0.01).unwrap();
        }
        // A gap between line 11 and 12 (pending: reported at finish).
        c.push(12, 0.2).unwrap();
        let (line, msg) = c.finish().err().unwrap();
        assert_eq!(line, 12);
        assert!(msg.contains("gap"), "{msg}");

        let mut c = TimeCheck::new(Some(0.01), 0.01, false);
        c.push(2, 0.0).unwrap();
        let (line, msg) = c.push(3, 0.0).unwrap_err();
        assert_eq!(line, 3);
        assert!(msg.contains("does not increase"), "{msg}");

        let mut c = TimeCheck::new(None, 0.01, true);
        for (i, t) in [0.0, 0.01, 0.02, 0.05, 0.06].iter().enumerate() {
            c.push(i as u64 + 1, *t).unwrap();
        }
        let t = c.finish().unwrap();
        assert_eq!((t.irregular, t.first_irregular_line), (1, Some(4)));
        assert!((t.measured_rate_hz - 100.0).abs() < 1e-9);
    }
}
