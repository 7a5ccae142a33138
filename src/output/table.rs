//! The row tables: `revolutions.{npy,csv}` and `pairs.{npy,csv}`.
//!
//! Each row type lists its columns once ([`Record::COLUMNS`]) and visits its
//! values in the same order ([`Record::visit`]); the `.npy` structured dtype,
//! the packed records and the CSV lines are all derived from those two, so
//! the formats cannot drift apart (a test also checks the names against the
//! struct's own field names).
//!
//! The default `.npy` holds the *lean* row instead ([`Record::LEAN_COLUMNS`],
//! [`Record::visit_lean`]; [`Format::Lean`]): small integers, the flags
//! packed in one byte, f32 for the columns whose rounding is far below the
//! agreement tolerance, and none of the columns derivable from the others
//! (the module docs of [`super`] list them, with the reasons and formulas).
//!
//! At the target workload `revolutions.csv` has millions of rows, so rows are
//! formatted with `ryu`/`itoa` into reusable buffers, chunk by chunk in
//! parallel with rayon, while the previous group of chunks is written out.
//! Chunks are concatenated in order, so the bytes equal a serial run's.

use std::io::{self, Write};

use rayon::prelude::*;

use crate::solve::{PairRow, RevolutionRow};

/// Rows formatted per parallel task (about 2 MB of CSV).
const CHUNK_ROWS: usize = 8192;

/// Which row an `.npy` file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// [`Record::LEAN_COLUMNS`]: the default.
    Lean,
    /// [`Record::COLUMNS`]: every field of the struct, integers `<u4`/`<i8`,
    /// measurements `<f8`, flags `|u1` (`--full`).
    Full,
}

/// A column's storage type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    /// `<u2`.
    U16,
    /// `<u4`.
    U32,
    /// `<i4`.
    I32,
    /// `<i8`.
    I64,
    /// `<f4`.
    F32,
    /// `<f8`.
    F64,
    /// `|u1`, 0 or 1.
    Bool,
    /// `|u1`, a bit field of flags.
    Bits,
}

impl Kind {
    /// numpy's descriptor.
    fn descr(self) -> &'static str {
        match self {
            Kind::U16 => "<u2",
            Kind::U32 => "<u4",
            Kind::I32 => "<i4",
            Kind::I64 => "<i8",
            Kind::F32 => "<f4",
            Kind::F64 => "<f8",
            Kind::Bool | Kind::Bits => "|u1",
        }
    }

    /// Bytes in a packed record.
    pub(super) fn size(self) -> usize {
        match self {
            Kind::U16 => 2,
            Kind::U32 | Kind::I32 | Kind::F32 => 4,
            Kind::I64 | Kind::F64 => 8,
            Kind::Bool | Kind::Bits => 1,
        }
    }
}

/// One value of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Value {
    /// A small index (lean row; [`Record::lean_fits`] checked the range).
    U16(u16),
    /// An unsigned index or count.
    U32(u32),
    /// A revolution number in the lean row.
    I32(i32),
    /// A signed revolution number.
    I64(i64),
    /// A measurement rounded to f32 (lean row).
    F32(f32),
    /// A measurement.
    F64(f64),
    /// A flag.
    Bool(bool),
    /// Flags packed in one byte (lean row; bit `i` is flag `i`).
    Bits(u8),
}

#[cfg(test)]
impl Value {
    /// The column kind this value belongs to.
    pub(super) fn kind(self) -> Kind {
        match self {
            Value::U16(_) => Kind::U16,
            Value::U32(_) => Kind::U32,
            Value::I32(_) => Kind::I32,
            Value::I64(_) => Kind::I64,
            Value::F32(_) => Kind::F32,
            Value::F64(_) => Kind::F64,
            Value::Bool(_) => Kind::Bool,
            Value::Bits(_) => Kind::Bits,
        }
    }
}

/// The largest magnitude, in µrad of tilt equivalent, that a lean f32 column
/// may hold: its f32 rounding (relative 2⁻²⁴ = 5.96·10⁻⁸) is then at most
/// 10⁴ · 2⁻²⁴ = 6.0·10⁻⁴ µrad, 17× below the 0.01 µrad to which the backends
/// agree with the reference. A rate in °/h is converted to tilt equivalent by
/// dividing by |ωr| (the fit's C = −Ωx/ωr; the rate offset enters as ω0/ωr):
/// at 2 rotations/s 10⁴ µrad is 2.6·10⁴ °/h, at 0.05 rotations/s 650 °/h.
pub const LEAN_F32_MAX_URAD: f64 = 1e4;

/// Packs flags into one byte, `flags[i]` as bit `i`.
pub(super) fn pack_flags(flags: &[bool]) -> u8 {
    debug_assert!(flags.len() <= 8);
    flags
        .iter()
        .enumerate()
        .fold(0u8, |acc, (i, &f)| acc | (u8::from(f) << i))
}

/// Whether `x` (a rate, °/h) is within [`LEAN_F32_MAX_URAD`] of tilt
/// equivalent at `deg_h_per_urad` (|ωr| in °/h per µrad); NaN fits (f32
/// holds it exactly), ±∞ does not need to (also exact) and fits.
fn rate_fits(x: f64, deg_h_per_urad: f64) -> bool {
    !x.is_finite() || x.abs() <= LEAN_F32_MAX_URAD * deg_h_per_urad
}

/// A row type written as a table.
pub(super) trait Record: Sync {
    /// Column names (exactly the struct's field names) and kinds, in order.
    /// The first column is the index that [`Record::LABEL_COLUMN`] names.
    const COLUMNS: &'static [(&'static str, Kind)];
    /// The CSV-only name column inserted after the first column.
    const LABEL_COLUMN: &'static str;
    /// Which label this row carries (its first column's value).
    fn label_index(&self) -> usize;
    /// Calls `f` with each value, in [`Record::COLUMNS`] order.
    fn visit(&self, f: impl FnMut(Value));
    /// The lean row's columns ([`Format::Lean`]), in order.
    const LEAN_COLUMNS: &'static [(&'static str, Kind)];
    /// The names of the flags packed in the lean row's `flags`, bit 0 first.
    const LEAN_FLAGS: &'static [&'static str];
    /// Calls `f` with each lean value, in [`Record::LEAN_COLUMNS`] order.
    fn visit_lean(&self, f: impl FnMut(Value));
    /// Whether the lean row holds this row within its stated bounds: the
    /// index and revolution fit their small integers, and every f32 column
    /// is within [`LEAN_F32_MAX_URAD`] of tilt equivalent (`deg_h_per_urad`:
    /// |ωr| of the row's gyro in °/h per µrad of tilt).
    fn lean_fits(&self, deg_h_per_urad: f64) -> bool;
    /// Appends the packed lean records of `rows` to `out`: the bytes of
    /// [`Record::visit_lean`]'s values, which this default writes one by
    /// one; a row type may write its fixed layout directly (a test checks
    /// the two).
    fn lean_records(rows: &[Self], out: &mut Vec<u8>)
    where
        Self: Sized,
    {
        rows.iter()
            .for_each(|r| r.visit_lean(|v| put_value(out, v)));
    }
}

/// Appends one packed value.
#[inline]
fn put_value(out: &mut Vec<u8>, v: Value) {
    match v {
        Value::U16(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::U32(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::I32(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::I64(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::F32(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::F64(x) => out.extend_from_slice(&x.to_le_bytes()),
        Value::Bool(x) => out.push(x as u8),
        Value::Bits(x) => out.push(x),
    }
}

/// A fixed-size record filled field by field, little-endian.
struct Packed<const N: usize> {
    bytes: [u8; N],
    at: usize,
}

impl<const N: usize> Packed<N> {
    #[inline]
    fn new() -> Self {
        Packed {
            bytes: [0; N],
            at: 0,
        }
    }

    #[inline]
    fn put<const K: usize>(&mut self, b: [u8; K]) {
        self.bytes[self.at..self.at + K].copy_from_slice(&b);
        self.at += K;
    }

    /// The record, every byte written (checked).
    #[inline]
    fn done(self) -> [u8; N] {
        assert_eq!(self.at, N, "a packed record of {N} bytes got {}", self.at);
        self.bytes
    }
}

impl Record for RevolutionRow {
    const COLUMNS: &'static [(&'static str, Kind)] = &[
        ("gyro", Kind::U32),
        ("revolution", Kind::I64),
        ("start_s", Kind::F64),
        ("mid_s", Kind::F64),
        ("frame_rate_x_deg_h", Kind::F64),
        ("frame_rate_z_deg_h", Kind::F64),
        ("frame_rate_x_sigma_deg_h", Kind::F64),
        ("frame_rate_z_sigma_deg_h", Kind::F64),
        ("attitude_x_urad", Kind::F64),
        ("attitude_z_urad", Kind::F64),
        ("attitude_x_sigma_urad", Kind::F64),
        ("attitude_z_sigma_urad", Kind::F64),
        ("tilt_z_urad", Kind::F64),
        ("tilt_x_urad", Kind::F64),
        ("tilt_z_sigma_urad", Kind::F64),
        ("tilt_x_sigma_urad", Kind::F64),
        ("tilt_z_uncorrected_urad", Kind::F64),
        ("tilt_x_uncorrected_urad", Kind::F64),
        ("tilt_z_q0_urad", Kind::F64),
        ("tilt_x_q1_urad", Kind::F64),
        ("tilt_z_q2_urad", Kind::F64),
        ("tilt_x_q3_urad", Kind::F64),
        ("rate_offset_deg_h", Kind::F64),
        ("residual_urad", Kind::F64),
        ("samples", Kind::U32),
        ("complete", Kind::Bool),
        ("valid", Kind::Bool),
        ("timing_ok", Kind::Bool),
        ("earth_corrected", Kind::Bool),
        ("attitude_bridged", Kind::Bool),
    ];
    const LABEL_COLUMN: &'static str = "gyro_name";

    fn label_index(&self) -> usize {
        self.gyro as usize
    }

    #[inline]
    fn visit(&self, mut f: impl FnMut(Value)) {
        f(Value::U32(self.gyro));
        f(Value::I64(self.revolution));
        for x in [
            self.start_s,
            self.mid_s,
            self.frame_rate_x_deg_h,
            self.frame_rate_z_deg_h,
            self.frame_rate_x_sigma_deg_h,
            self.frame_rate_z_sigma_deg_h,
            self.attitude_x_urad,
            self.attitude_z_urad,
            self.attitude_x_sigma_urad,
            self.attitude_z_sigma_urad,
            self.tilt_z_urad,
            self.tilt_x_urad,
            self.tilt_z_sigma_urad,
            self.tilt_x_sigma_urad,
            self.tilt_z_uncorrected_urad,
            self.tilt_x_uncorrected_urad,
            self.tilt_z_q0_urad,
            self.tilt_x_q1_urad,
            self.tilt_z_q2_urad,
            self.tilt_x_q3_urad,
            self.rate_offset_deg_h,
            self.residual_urad,
        ] {
            f(Value::F64(x));
        }
        f(Value::U32(self.samples));
        f(Value::Bool(self.complete));
        f(Value::Bool(self.valid));
        f(Value::Bool(self.timing_ok));
        f(Value::Bool(self.earth_corrected));
        f(Value::Bool(self.attitude_bridged));
    }

    const LEAN_COLUMNS: &'static [(&'static str, Kind)] = &[
        ("gyro", Kind::U16),
        ("revolution", Kind::I32),
        ("start_s", Kind::F64),
        ("frame_rate_x_deg_h", Kind::F32),
        ("frame_rate_z_deg_h", Kind::F32),
        ("frame_rate_x_sigma_deg_h", Kind::F32),
        ("frame_rate_z_sigma_deg_h", Kind::F32),
        ("attitude_x_urad", Kind::F64),
        ("attitude_z_urad", Kind::F64),
        ("attitude_x_sigma_urad", Kind::F32),
        ("attitude_z_sigma_urad", Kind::F32),
        ("rate_offset_deg_h", Kind::F32),
        ("flags", Kind::Bits),
    ];
    const LEAN_FLAGS: &'static [&'static str] = &[
        "complete",
        "valid",
        "timing_ok",
        "earth_corrected",
        "attitude_bridged",
    ];

    #[inline]
    fn visit_lean(&self, mut f: impl FnMut(Value)) {
        f(Value::U16(self.gyro as u16));
        f(Value::I32(self.revolution as i32));
        f(Value::F64(self.start_s));
        for x in [
            self.frame_rate_x_deg_h,
            self.frame_rate_z_deg_h,
            self.frame_rate_x_sigma_deg_h,
            self.frame_rate_z_sigma_deg_h,
        ] {
            f(Value::F32(x as f32));
        }
        f(Value::F64(self.attitude_x_urad));
        f(Value::F64(self.attitude_z_urad));
        for x in [
            self.attitude_x_sigma_urad,
            self.attitude_z_sigma_urad,
            self.rate_offset_deg_h,
        ] {
            f(Value::F32(x as f32));
        }
        f(Value::Bits(pack_flags(&[
            self.complete,
            self.valid,
            self.timing_ok,
            self.earth_corrected,
            self.attitude_bridged,
        ])));
    }

    fn lean_records(rows: &[Self], out: &mut Vec<u8>) {
        // The layout of LEAN_COLUMNS / visit_lean, 59 bytes.
        out.reserve(rows.len() * 59);
        for r in rows {
            let mut p = Packed::<59>::new();
            p.put((r.gyro as u16).to_le_bytes());
            p.put((r.revolution as i32).to_le_bytes());
            p.put(r.start_s.to_le_bytes());
            p.put((r.frame_rate_x_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_z_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_x_sigma_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_z_sigma_deg_h as f32).to_le_bytes());
            p.put(r.attitude_x_urad.to_le_bytes());
            p.put(r.attitude_z_urad.to_le_bytes());
            p.put((r.attitude_x_sigma_urad as f32).to_le_bytes());
            p.put((r.attitude_z_sigma_urad as f32).to_le_bytes());
            p.put((r.rate_offset_deg_h as f32).to_le_bytes());
            p.put([pack_flags(&[
                r.complete,
                r.valid,
                r.timing_ok,
                r.earth_corrected,
                r.attitude_bridged,
            ])]);
            out.extend_from_slice(&p.done());
        }
    }

    fn lean_fits(&self, deg_h_per_urad: f64) -> bool {
        // (σ columns are exempt: a 1σ is itself uncertain by percents, far
        // above f32's relative 6·10⁻⁸, at any magnitude.)
        self.gyro <= u32::from(u16::MAX)
            && i32::try_from(self.revolution).is_ok()
            && [
                self.frame_rate_x_deg_h,
                self.frame_rate_z_deg_h,
                self.rate_offset_deg_h,
            ]
            .into_iter()
            .all(|x| rate_fits(x, deg_h_per_urad))
    }
}

impl Record for PairRow {
    const COLUMNS: &'static [(&'static str, Kind)] = &[
        ("pair", Kind::U32),
        ("revolution", Kind::I64),
        ("time_s", Kind::F64),
        ("frame_rate_x_deg_h", Kind::F64),
        ("frame_rate_z_deg_h", Kind::F64),
        ("frame_rate_x_sigma_deg_h", Kind::F64),
        ("frame_rate_z_sigma_deg_h", Kind::F64),
        ("attitude_x_urad", Kind::F64),
        ("attitude_z_urad", Kind::F64),
        ("attitude_x_sigma_urad", Kind::F64),
        ("attitude_z_sigma_urad", Kind::F64),
        ("tilt_z_urad", Kind::F64),
        ("tilt_x_urad", Kind::F64),
        ("tilt_z_sigma_urad", Kind::F64),
        ("tilt_x_sigma_urad", Kind::F64),
        ("omega_x_deg_h", Kind::F64),
        ("omega_z_deg_h", Kind::F64),
        ("latitude_deg", Kind::F64),
        ("azimuth_deg", Kind::F64),
        ("azimuth_alt_deg", Kind::F64),
        ("valid", Kind::Bool),
        ("attitude_bridged", Kind::Bool),
    ];
    const LABEL_COLUMN: &'static str = "pair_name";

    fn label_index(&self) -> usize {
        self.pair as usize
    }

    #[inline]
    fn visit(&self, mut f: impl FnMut(Value)) {
        f(Value::U32(self.pair));
        f(Value::I64(self.revolution));
        for x in [
            self.time_s,
            self.frame_rate_x_deg_h,
            self.frame_rate_z_deg_h,
            self.frame_rate_x_sigma_deg_h,
            self.frame_rate_z_sigma_deg_h,
            self.attitude_x_urad,
            self.attitude_z_urad,
            self.attitude_x_sigma_urad,
            self.attitude_z_sigma_urad,
            self.tilt_z_urad,
            self.tilt_x_urad,
            self.tilt_z_sigma_urad,
            self.tilt_x_sigma_urad,
            self.omega_x_deg_h,
            self.omega_z_deg_h,
            self.latitude_deg,
            self.azimuth_deg,
            self.azimuth_alt_deg,
        ] {
            f(Value::F64(x));
        }
        f(Value::Bool(self.valid));
        f(Value::Bool(self.attitude_bridged));
    }

    const LEAN_COLUMNS: &'static [(&'static str, Kind)] = &[
        ("pair", Kind::U16),
        ("revolution", Kind::I32),
        ("time_s", Kind::F64),
        ("frame_rate_x_deg_h", Kind::F32),
        ("frame_rate_z_deg_h", Kind::F32),
        ("frame_rate_x_sigma_deg_h", Kind::F32),
        ("frame_rate_z_sigma_deg_h", Kind::F32),
        ("attitude_x_urad", Kind::F64),
        ("attitude_z_urad", Kind::F64),
        ("attitude_x_sigma_urad", Kind::F32),
        ("attitude_z_sigma_urad", Kind::F32),
        ("tilt_z_urad", Kind::F32),
        ("tilt_x_urad", Kind::F32),
        ("omega_x_deg_h", Kind::F32),
        ("omega_z_deg_h", Kind::F32),
        ("flags", Kind::Bits),
    ];
    const LEAN_FLAGS: &'static [&'static str] = &["valid", "attitude_bridged"];

    #[inline]
    fn visit_lean(&self, mut f: impl FnMut(Value)) {
        f(Value::U16(self.pair as u16));
        f(Value::I32(self.revolution as i32));
        f(Value::F64(self.time_s));
        for x in [
            self.frame_rate_x_deg_h,
            self.frame_rate_z_deg_h,
            self.frame_rate_x_sigma_deg_h,
            self.frame_rate_z_sigma_deg_h,
        ] {
            f(Value::F32(x as f32));
        }
        f(Value::F64(self.attitude_x_urad));
        f(Value::F64(self.attitude_z_urad));
        for x in [
            self.attitude_x_sigma_urad,
            self.attitude_z_sigma_urad,
            self.tilt_z_urad,
            self.tilt_x_urad,
            self.omega_x_deg_h,
            self.omega_z_deg_h,
        ] {
            f(Value::F32(x as f32));
        }
        f(Value::Bits(pack_flags(&[
            self.valid,
            self.attitude_bridged,
        ])));
    }

    fn lean_records(rows: &[Self], out: &mut Vec<u8>) {
        // The layout of LEAN_COLUMNS / visit_lean, 71 bytes.
        out.reserve(rows.len() * 71);
        for r in rows {
            let mut p = Packed::<71>::new();
            p.put((r.pair as u16).to_le_bytes());
            p.put((r.revolution as i32).to_le_bytes());
            p.put(r.time_s.to_le_bytes());
            p.put((r.frame_rate_x_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_z_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_x_sigma_deg_h as f32).to_le_bytes());
            p.put((r.frame_rate_z_sigma_deg_h as f32).to_le_bytes());
            p.put(r.attitude_x_urad.to_le_bytes());
            p.put(r.attitude_z_urad.to_le_bytes());
            for x in [
                r.attitude_x_sigma_urad,
                r.attitude_z_sigma_urad,
                r.tilt_z_urad,
                r.tilt_x_urad,
                r.omega_x_deg_h,
                r.omega_z_deg_h,
            ] {
                p.put((x as f32).to_le_bytes());
            }
            p.put([pack_flags(&[r.valid, r.attitude_bridged])]);
            out.extend_from_slice(&p.done());
        }
    }

    fn lean_fits(&self, deg_h_per_urad: f64) -> bool {
        let tilt_fits = |x: f64| !x.is_finite() || x.abs() <= LEAN_F32_MAX_URAD;
        self.pair <= u32::from(u16::MAX)
            && i32::try_from(self.revolution).is_ok()
            && tilt_fits(self.tilt_z_urad)
            && tilt_fits(self.tilt_x_urad)
            && [
                self.frame_rate_x_deg_h,
                self.frame_rate_z_deg_h,
                self.omega_x_deg_h,
                self.omega_z_deg_h,
            ]
            .into_iter()
            .all(|x| rate_fits(x, deg_h_per_urad))
    }
}

/// The columns of `format`.
pub(super) fn columns<R: Record>(format: Format) -> &'static [(&'static str, Kind)] {
    match format {
        Format::Lean => R::LEAN_COLUMNS,
        Format::Full => R::COLUMNS,
    }
}

/// The numpy structured dtype literal, e.g. `[('gyro', '<u4'), ...]`.
pub(super) fn npy_descr<R: Record>(format: Format) -> String {
    let fields: Vec<String> = columns::<R>(format)
        .iter()
        .map(|(name, kind)| format!("('{name}', '{}')", kind.descr()))
        .collect();
    format!("[{}]", fields.join(", "))
}

/// Bytes per packed record.
pub(super) fn record_size<R: Record>(format: Format) -> usize {
    columns::<R>(format).iter().map(|(_, k)| k.size()).sum()
}

/// Writes `rows` as a 1-D `.npy` structured array (packed, little-endian).
pub(super) fn write_npy<R: Record, W: Write + Send>(
    w: &mut W,
    rows: &[R],
    format: Format,
) -> io::Result<()> {
    w.write_all(&crate::npy::header_bytes(
        &npy_descr::<R>(format),
        &[rows.len()],
    ))?;
    write_chunked(w, rows, |chunk, out| npy_records(chunk, out, format))
}

/// Writes `rows` as [`write_npy`] does into `w`, a newly created file
/// holding nothing yet, and leaves nothing to write after it. The records
/// are formatted and written (`pwrite`) chunk by chunk on every core: at
/// 5 M rows a single writer spends longer copying into the page cache than
/// the kernel took to compute them.
pub(super) fn write_npy_file<R: Record + Sync>(
    w: &mut io::BufWriter<std::fs::File>,
    rows: &[R],
    format: Format,
) -> io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileExt;
        let header = crate::npy::header_bytes(&npy_descr::<R>(format), &[rows.len()]);
        w.write_all(&header)?;
        w.flush()?;
        let file = w.get_ref();
        let (base, record) = (header.len() as u64, record_size::<R>(format) as u64);
        rows.par_chunks(CHUNK_ROWS)
            .enumerate()
            .try_for_each_init(Vec::new, |buf, (i, chunk)| {
                buf.clear();
                npy_records(chunk, buf, format);
                file.write_all_at(buf, base + (i * CHUNK_ROWS) as u64 * record)
            })
    }
    #[cfg(not(unix))]
    write_npy(w, rows, format)
}

/// Appends the packed records of `rows` in `format` to `out`.
pub(super) fn npy_records<R: Record>(rows: &[R], out: &mut Vec<u8>, format: Format) {
    out.reserve(rows.len() * record_size::<R>(format));
    match format {
        Format::Lean => R::lean_records(rows, out),
        Format::Full => rows.iter().for_each(|r| r.visit(|v| put_value(out, v))),
    }
}

/// Quotes a CSV field (RFC 4180) only when it needs it.
pub(crate) fn csv_field(text: &str) -> Vec<u8> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into_bytes()
    } else {
        text.as_bytes().to_vec()
    }
}

/// The CSV header line: the columns, with the label column after the first.
pub(super) fn csv_header<R: Record>() -> String {
    let mut names: Vec<&str> = R::COLUMNS.iter().map(|(n, _)| *n).collect();
    names.insert(1.min(names.len()), R::LABEL_COLUMN);
    let mut line = names.join(",");
    line.push('\n');
    line
}

/// Writes `rows` as CSV; `labels[i]` is the already-quoted name of index `i`.
pub(super) fn write_csv<R: Record, W: Write + Send>(
    w: &mut W,
    rows: &[R],
    labels: &[Vec<u8>],
) -> io::Result<()> {
    w.write_all(csv_header::<R>().as_bytes())?;
    write_chunked(w, rows, |chunk, out| csv_lines(chunk, labels, out))
}

/// Appends one CSV line per row to `out`.
pub(super) fn csv_lines<R: Record>(rows: &[R], labels: &[Vec<u8>], out: &mut Vec<u8>) {
    let mut floats = ryu::Buffer::new();
    let mut ints = itoa::Buffer::new();
    out.reserve(rows.len() * 24 * R::COLUMNS.len());
    for row in rows {
        let mut first = true;
        row.visit(|v| {
            if !first {
                out.push(b',');
            }
            match v {
                Value::U16(x) => out.extend_from_slice(ints.format(x).as_bytes()),
                Value::U32(x) => out.extend_from_slice(ints.format(x).as_bytes()),
                Value::I32(x) => out.extend_from_slice(ints.format(x).as_bytes()),
                Value::I64(x) => out.extend_from_slice(ints.format(x).as_bytes()),
                Value::F32(x) => out.extend_from_slice(float_text(&mut floats, f64::from(x))),
                Value::F64(x) => out.extend_from_slice(float_text(&mut floats, x)),
                Value::Bool(x) => out.push(if x { b'1' } else { b'0' }),
                Value::Bits(x) => out.extend_from_slice(ints.format(x).as_bytes()),
            }
            if first {
                out.push(b',');
                if let Some(label) = labels.get(row.label_index()) {
                    out.extend_from_slice(label);
                }
                first = false;
            }
        });
        out.push(b'\n');
    }
}

/// Shortest round-trip text of `x`; `NaN`, `inf`, `-inf` for the rest
/// (accepted by numpy, pandas and MATLAB's readmatrix).
pub(crate) fn float_text(buf: &mut ryu::Buffer, x: f64) -> &[u8] {
    if x.is_finite() {
        buf.format_finite(x).as_bytes()
    } else if x.is_nan() {
        b"NaN"
    } else if x > 0.0 {
        b"inf"
    } else {
        b"-inf"
    }
}

/// Formats `rows` chunk by chunk in parallel with `format` and writes the
/// chunks in order. Two sets of reusable buffers alternate: one is written
/// while the next group is formatted.
fn write_chunked<R: Sync, W: Write + Send>(
    w: &mut W,
    rows: &[R],
    format: impl Fn(&[R], &mut Vec<u8>) + Sync,
) -> io::Result<()> {
    let lanes = rayon::current_num_threads().max(1) * 2;
    let mut ready: Vec<Vec<u8>> = vec![Vec::new(); lanes];
    let mut spare: Vec<Vec<u8>> = vec![Vec::new(); lanes];
    let mut ready_len = 0;
    let format_group = |bufs: &mut [Vec<u8>], group: &[R]| -> usize {
        let chunks: Vec<&[R]> = group.chunks(CHUNK_ROWS).collect();
        bufs.par_iter_mut()
            .zip(chunks.par_iter())
            .for_each(|(buf, chunk)| {
                buf.clear();
                format(chunk, buf);
            });
        chunks.len()
    };
    for group in rows.chunks(CHUNK_ROWS * lanes) {
        let (written, formatted) = rayon::join(
            || ready[..ready_len].iter().try_for_each(|b| w.write_all(b)),
            || format_group(&mut spare, group),
        );
        written?;
        std::mem::swap(&mut ready, &mut spare);
        ready_len = formatted;
    }
    ready[..ready_len].iter().try_for_each(|b| w.write_all(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn rev_row(gyro: u32, k: i64) -> RevolutionRow {
        let t = k as f64 * 2.0;
        RevolutionRow {
            gyro,
            revolution: k,
            start_s: t,
            mid_s: t + 2.0,
            tilt_z_urad: 10.0 + 0.001 * k as f64,
            tilt_x_urad: -5.5,
            tilt_z_uncorrected_urad: 12.25,
            tilt_x_uncorrected_urad: f64::NAN,
            tilt_z_q0_urad: 1e-300,
            tilt_x_q1_urad: f64::INFINITY,
            tilt_z_q2_urad: f64::NEG_INFINITY,
            tilt_x_q3_urad: -0.0,
            rate_offset_deg_h: 1.5e20,
            residual_urad: 0.1,
            samples: 200,
            complete: k >= 0,
            valid: k % 3 != 0,
            timing_ok: k % 5 != 0,
            earth_corrected: true,
            frame_rate_x_deg_h: 0.25,
            attitude_x_urad: -3.0,
            attitude_bridged: k % 7 == 0,
            ..RevolutionRow::default()
        }
    }

    /// Field names in the order serde writes them (declaration order).
    fn serde_field_order<T: serde::Serialize>(value: &T) -> Vec<String> {
        let map = serde_json::to_value(value).unwrap();
        let text = serde_json::to_string(value).unwrap();
        let mut names: Vec<(usize, String)> = map
            .as_object()
            .unwrap()
            .keys()
            .map(|k| (text.find(&format!("\"{k}\":")).unwrap(), k.clone()))
            .collect();
        names.sort();
        names.into_iter().map(|(_, k)| k).collect()
    }

    fn check_record<R: Record + serde::Serialize>(row: &R) {
        let names: Vec<&str> = R::COLUMNS.iter().map(|(n, _)| *n).collect();
        assert_eq!(
            names,
            serde_field_order(row),
            "columns must be the struct's fields, in order"
        );
        let mut kinds = Vec::new();
        row.visit(|v| kinds.push(v.kind()));
        let declared: Vec<Kind> = R::COLUMNS.iter().map(|(_, k)| *k).collect();
        assert_eq!(kinds, declared, "visit order must match COLUMNS");
        let mut lean = Vec::new();
        row.visit_lean(|v| lean.push(v.kind()));
        let declared: Vec<Kind> = R::LEAN_COLUMNS.iter().map(|(_, k)| *k).collect();
        assert_eq!(lean, declared, "visit_lean order must match LEAN_COLUMNS");
        // The lean row's columns are the full row's (in its order), plus
        // `flags`, which packs flags of the full row.
        let lean_names: Vec<&str> = R::LEAN_COLUMNS.iter().map(|(n, _)| *n).collect();
        let kept: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| lean_names.contains(n))
            .collect();
        assert_eq!(lean_names[..lean_names.len() - 1], kept[..]);
        assert_eq!(lean_names.last(), Some(&"flags"));
        assert!(R::LEAN_FLAGS.iter().all(|f| names.contains(f)));
        for format in [Format::Lean, Format::Full] {
            let mut bytes = Vec::new();
            npy_records(std::slice::from_ref(row), &mut bytes, format);
            assert_eq!(bytes.len(), record_size::<R>(format));
        }
    }

    #[test]
    fn columns_match_struct_fields_and_kinds() {
        check_record(&rev_row(1, 4));
        check_record(&PairRow {
            pair: 0,
            revolution: 3,
            time_s: 1.0,
            tilt_z_urad: 2.0,
            tilt_x_urad: 3.0,
            omega_x_deg_h: 4.0,
            omega_z_deg_h: 5.0,
            latitude_deg: 6.0,
            azimuth_deg: 7.0,
            azimuth_alt_deg: 8.0,
            valid: true,
            ..PairRow::default()
        });
        // gyro, revolution, 22 f64 columns, samples, 5 flags.
        assert_eq!(
            record_size::<RevolutionRow>(Format::Full),
            4 + 8 + 22 * 8 + 4 + 5
        );
        assert!(
            npy_descr::<RevolutionRow>(Format::Full)
                .starts_with("[('gyro', '<u4'), ('revolution', '<i8'), ('start_s', '<f8')")
        );
        // Lean: gyro, revolution, start_s, 4 f32 rates, 2 f64 attitudes,
        // 3 f32 (attitude σ, rate offset), the flag byte: under the 60 B
        // budget of a revolution at h = 25 (issue 14: 30 % of its 200 B).
        assert_eq!(
            record_size::<RevolutionRow>(Format::Lean),
            2 + 4 + 8 + 16 + 16 + 12 + 1
        );
        assert_eq!(
            record_size::<PairRow>(Format::Lean),
            2 + 4 + 8 + 16 + 16 + 24 + 1
        );
        assert!(
            npy_descr::<RevolutionRow>(Format::Lean)
                .starts_with("[('gyro', '<u2'), ('revolution', '<i4'), ('start_s', '<f8')")
        );
        assert!(npy_descr::<RevolutionRow>(Format::Lean).ends_with("('flags', '|u1')]"));
    }

    #[test]
    fn direct_lean_records_are_the_visited_values() {
        // Every kind of value: NaN, ±∞, −0, subnormal, f32 overflow and
        // rounding, negative revolutions, every flag pattern.
        let rows: Vec<RevolutionRow> = (-3..40)
            .map(|k| {
                let mut r = rev_row((k % 4) as u32, k);
                r.frame_rate_z_deg_h = 1.0 / 3.0 * k as f64;
                r.frame_rate_x_sigma_deg_h = f64::MIN_POSITIVE;
                r.frame_rate_z_sigma_deg_h = 1e39;
                r.attitude_z_urad = -0.0;
                r.attitude_x_sigma_urad = f64::NAN;
                r.attitude_z_sigma_urad = -1e-46;
                r
            })
            .collect();
        let pairs: Vec<PairRow> = (-2..20)
            .map(|k| PairRow {
                pair: (k % 3) as u32,
                revolution: k,
                time_s: k as f64 * 0.5,
                frame_rate_x_deg_h: f64::NAN,
                frame_rate_z_deg_h: 0.1 * k as f64,
                attitude_x_urad: -0.0,
                attitude_z_urad: f64::INFINITY,
                tilt_z_urad: 1e39,
                omega_z_deg_h: -1.0 / 7.0,
                valid: k % 2 == 0,
                attitude_bridged: k % 3 == 0,
                ..PairRow::default()
            })
            .collect();
        fn visited<R: Record>(rows: &[R]) -> Vec<u8> {
            let mut out = Vec::new();
            rows.iter()
                .for_each(|r| r.visit_lean(|v| put_value(&mut out, v)));
            out
        }
        let mut direct = Vec::new();
        RevolutionRow::lean_records(&rows, &mut direct);
        assert!(direct == visited(&rows));
        assert_eq!(
            direct.len(),
            rows.len() * record_size::<RevolutionRow>(Format::Lean)
        );
        let mut direct = Vec::new();
        PairRow::lean_records(&pairs, &mut direct);
        assert!(direct == visited(&pairs));
        assert_eq!(
            direct.len(),
            pairs.len() * record_size::<PairRow>(Format::Lean)
        );
    }

    #[test]
    fn csv_line_formats_every_kind() {
        let labels = vec![b"a".to_vec(), csv_field("b,\"c\"")];
        let mut out = Vec::new();
        csv_lines(&[rev_row(1, 3)], &labels, &mut out);
        let line = String::from_utf8(out).unwrap();
        assert_eq!(
            line,
            "1,\"b,\"\"c\"\"\",3,6.0,8.0,0.25,0.0,0.0,0.0,-3.0,0.0,0.0,0.0,10.003,-5.5,0.0,0.0,12.25,NaN,1e-300,inf,-inf,-0.0,1.5e20,0.1,200,1,0,1,1,0\n"
        );
        assert_eq!(
            csv_header::<RevolutionRow>()
                .split(',')
                .take(3)
                .collect::<Vec<_>>(),
            ["gyro", "gyro_name", "revolution"]
        );
    }

    #[test]
    fn parallel_chunks_equal_serial_bytes() {
        let rows: Vec<RevolutionRow> = (0..(CHUNK_ROWS as i64 * 7 + 123))
            .map(|k| rev_row((k % 3) as u32, k - 1))
            .collect();
        let labels = vec![b"x".to_vec(), b"y".to_vec(), b"z".to_vec()];
        let mut serial = csv_header::<RevolutionRow>().into_bytes();
        csv_lines(&rows, &labels, &mut serial);
        let mut parallel = Vec::new();
        write_csv(&mut parallel, &rows, &labels).unwrap();
        assert!(serial == parallel, "parallel CSV differs from serial");

        for format in [Format::Lean, Format::Full] {
            let mut serial = Vec::new();
            npy_records(&rows, &mut serial, format);
            let mut parallel = Vec::new();
            write_chunked(&mut parallel, &rows, |c, o| npy_records(c, o, format)).unwrap();
            assert!(
                serial == parallel,
                "parallel npy records differ from serial"
            );

            // The positioned parallel writes into a file: the same bytes as the
            // serial stream, header included, for a partial last chunk and none.
            for rows in [&rows[..], &rows[..CHUNK_ROWS * 2], &[]] {
                let dir = tempfile::tempdir().unwrap();
                let path = dir.path().join("r.npy");
                let mut w = io::BufWriter::new(std::fs::File::create(&path).unwrap());
                write_npy_file(&mut w, rows, format).unwrap();
                drop(w.into_inner().unwrap());
                let mut serial = Vec::new();
                write_npy(&mut serial, rows, format).unwrap();
                assert!(
                    std::fs::read(&path).unwrap() == serial,
                    "{} rows",
                    rows.len()
                );
            }
        }

        let mut empty = Vec::new();
        write_csv::<RevolutionRow, _>(&mut empty, &[], &labels).unwrap();
        assert_eq!(empty, csv_header::<RevolutionRow>().as_bytes());
    }
}
