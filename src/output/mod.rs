//! Writing [`Results`] as a results directory (DESIGN §2 "Results").
//!
//! [`write_results`] writes, into a directory that appears only when
//! complete ([`AtomicDir`]):
//!
//! | file | content |
//! | --- | --- |
//! | `revolutions.npy` | 1-D structured array, one record per [`RevolutionRow`]: the lean row by default, the full row with [`OutputOptions::full`]; fields named like the struct's (`np.load(p)['frame_rate_x_deg_h']`) |
//! | `revolutions.csv` | every column plus `gyro_name` after `gyro`, when asked and at most [`OutputOptions::csv_row_limit`] rows, or always with [`OutputOptions::csv_always`] |
//! | `pairs.npy`, `pairs.csv` | the same for [`PairRow`], with `pair_name` = `forward/reverse` in the CSV |
//! | `allan.csv` | Allan deviation of each gyro's and pair's per-revolution series ([`crate::allan::revolutions`]; unless [`OutputOptions::revolutions_csv`] is off) |
//! | `summary.json` | [`Summary`], non-finite numbers as `null`, and [`Outputs`] as `outputs` |
//! | `tilt.svg` | θz, θx and rate offset over time per rotation rate and pair, as min/max bands and means (optional: [`OutputOptions::plot`]) |
//!
//! **The full row** (`--full`): integers `<u4`/`<i8`, every measurement
//! `<f8`, flags `|u1` (0/1), packed, little-endian, C order: 197 bytes.
//!
//! **The lean row** (the default): 59 bytes, 30 % of the 200 bytes of input
//! a revolution has at h = 25 (50 f32 samples). Kept, of the full row's
//! columns:
//!
//! | column | type | why that type is safe |
//! | --- | --- | --- |
//! | `gyro` | `<u2` | checked ≤ 65535 |
//! | `revolution` | `<i4` | checked to fit (2³¹ revolutions: 34 years at 2 rotations/s) |
//! | `start_s` | `<f8` | a time over a long recording: f32 would step by 0.06 s at 10 days |
//! | `frame_rate_x_deg_h`, `frame_rate_z_deg_h` | `<f4` | a rate is −ωr·C, so its f32 rounding (2⁻²⁴ relative) is 2⁻²⁴·\|θ\| of tilt; checked ≤ [`LEAN_F32_MAX_URAD`] = 10⁴ µrad of tilt equivalent, that is ≤ 6·10⁻⁴ µrad, 17× below the 0.01 µrad to which the backends agree |
//! | `frame_rate_x_sigma_deg_h`, `frame_rate_z_sigma_deg_h` | `<f4` | a 1σ is itself uncertain by percents (its N² comes from 17 revolutions), 10⁵× f32's rounding, at any size |
//! | `attitude_x_urad`, `attitude_z_urad` | `<f8` | a running integral: without a `[site]` it integrates the Earth rate to 10⁸ µrad over days, where f32 steps by 8 µrad |
//! | `attitude_x_sigma_urad`, `attitude_z_sigma_urad` | `<f4` | a 1σ, as above |
//! | `rate_offset_deg_h` | `<f4` | the bias enters the fit as ω0/ωr of tilt: checked like the rates |
//! | `flags` | `\|u1` | bit 0 `complete`, 1 `valid`, 2 `timing_ok`, 3 `earth_corrected`, 4 `attitude_bridged` (`(a['flags'] >> 1) & 1` is `valid`) |
//!
//! Left out, derivable (f = the gyro's `rotation_hz`, K = 3600·180/π, n its
//! samples per revolution, fs the sample rate; `tests/io/lean.rs` checks
//! each): `mid_s = start_s + n/fs`, `tilt_z_urad = −frame_rate_x_deg_h/(2πf·K)·10⁶`,
//! `tilt_x_urad = frame_rate_z_deg_h/(2πf·K)·10⁶`, their σ with |2πf|. Left
//! out, in `--full` only: the uncorrected tilts, the quarter-phase picks,
//! `residual_urad`, `samples`. The lean pair row (71 bytes) keeps `pair`
//! `<u2`, `revolution` `<i4`, `time_s` `<f8`, the frame rates and their σ
//! `<f4`, the attitudes `<f8` (σ `<f4`), `tilt_*_urad` and `omega_*_deg_h`
//! `<f4` (checked like the rates; a pair's tilt directly against 10⁴ µrad)
//! and `flags` (bit 0 `valid`, 1 `attitude_bridged`); the latitude and
//! azimuth follow from ω (`spinoff north`; `summary.json` has them). A row
//! that does not pass a check gets the whole file written as full rows,
//! with a note ([`Written::notes`]) and `outputs` saying so.
//!
//! In the CSV files floats are the shortest text that reads back to the
//! same f64, `NaN`/`inf`/`-inf` where not finite, and flags 0/1. A row CSV
//! skipped for its size ([`CSV_ROW_LIMIT`]) is a note and `"skipped"` in
//! `outputs`.
//!
//! [`RevolutionRow`]: crate::solve::RevolutionRow
//! [`PairRow`]: crate::solve::PairRow

mod atomic;
mod plot;
pub mod stream;
mod table;

use std::fs::{self, File};
use std::io::{self, BufWriter, ErrorKind, Write};
use std::path::{Path, PathBuf};

pub use atomic::{AtomicDir, write_file_atomic};
pub use plot::tilt_svg;
pub(crate) use plot::{PALETTE, xml_escape};
pub use table::{Format, LEAN_F32_MAX_URAD};
pub(crate) use table::{csv_field, float_text};

use crate::error::{Error, Result};
use crate::process::{Results, Summary};
use crate::solve::{PairRow, RevolutionRow};

/// `revolutions.csv` and `pairs.csv` are written by default only up to this
/// many rows (each file its own count): 10⁵ rows are about 30 MB of CSV and a
/// few seconds of parsing; beyond, the `.npy` holds the rows and `--csv`
/// still writes the CSV.
pub const CSV_ROW_LIMIT: usize = 100_000;

/// Which optional files to write, and in which form.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputOptions {
    /// Write the row CSVs (`revolutions.csv`, `pairs.csv`, up to
    /// [`OutputOptions::csv_row_limit`] rows unless [`OutputOptions::csv_always`])
    /// and `allan.csv`; `false` is `--no-csv`: none of them.
    pub revolutions_csv: bool,
    /// Write the row CSVs whatever their size (`--csv`).
    pub csv_always: bool,
    /// The most rows a row CSV has when written by default ([`CSV_ROW_LIMIT`];
    /// a parameter so that tests can exceed it with a small recording).
    pub csv_row_limit: usize,
    /// Write the full f64 rows in `revolutions.npy` and `pairs.npy`
    /// (`--full`) instead of the lean rows (module docs).
    pub full: bool,
    /// Write `tilt.svg`.
    pub plot: bool,
    /// Make the results durable before they appear: every file and the
    /// folder are synced to disk (`fsync`) before the rename. Without it the
    /// results are still atomic (a reader sees the old folder or the whole
    /// new one, never a part), as with `np.save`; with it they also survive
    /// a power cut once `write_results` returns. `batch` always syncs, since
    /// its resume trusts the results it finds; `process` on request
    /// (`--fsync`): at 5 M revolutions the sync is most of the run.
    pub durable: bool,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            revolutions_csv: true,
            csv_always: false,
            csv_row_limit: CSV_ROW_LIMIT,
            full: false,
            plot: true,
            durable: false,
        }
    }
}

/// What [`write_results`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Written {
    /// The results directory.
    pub dir: PathBuf,
    /// Every file written in it, in the order written.
    pub files: Vec<PathBuf>,
    /// One line per choice the user should hear of (a CSV skipped for its
    /// size, a full row written where the lean one would not hold it), for
    /// stdout; `summary.json`'s `outputs` records the same.
    pub notes: Vec<String>,
}

/// The file that marks a directory as spinoff's results, so replacing it is safe.
const MARKER: &str = "summary.json";

/// How the files were written: `summary.json`'s `outputs`.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Outputs {
    /// `lean` or `full`: which row `revolutions.npy` holds.
    pub revolutions_npy: &'static str,
    /// `lean` or `full`, for `pairs.npy`.
    pub pairs_npy: &'static str,
    /// `written`, `skipped` (over the row limit) or `not asked` (`--no-csv`).
    pub revolutions_csv: &'static str,
    /// The same for `pairs.csv`.
    pub pairs_csv: &'static str,
    /// The row limit of a CSV written by default.
    pub csv_row_limit: usize,
    /// The flags in the lean `revolutions.npy`'s `flags` byte, bit 0 first.
    pub revolutions_flags: &'static [&'static str],
    /// The same for `pairs.npy`.
    pub pairs_flags: &'static [&'static str],
}

/// Which row `name` holds (`revolutions.npy` or `pairs.npy`): the lean one
/// unless `full` or a row that it would not hold within its bounds
/// ([`table::Record::lean_fits`]; a note then says why).
fn npy_format<R: table::Record>(
    name: &str,
    rows: &[R],
    full: bool,
    deg_h_per_urad: impl Fn(&R) -> f64 + Sync,
    notes: &mut Vec<String>,
) -> Format {
    use rayon::prelude::*;
    if full {
        return Format::Full;
    }
    let first_unfit = rows
        .par_iter()
        .position_first(|r| !r.lean_fits(deg_h_per_urad(r)));
    npy_format_of(name, first_unfit, full, notes)
}

/// [`npy_format`] from the index of the first row the lean row would not
/// hold (found by the caller).
fn npy_format_of(
    name: &str,
    first_unfit: Option<usize>,
    full: bool,
    notes: &mut Vec<String>,
) -> Format {
    if full {
        return Format::Full;
    }
    match first_unfit {
        None => Format::Lean,
        Some(k) => {
            notes.push(format!(
                "{name}: the full f64 row, since row {k} has a value beyond the lean row's range (index > 65535, revolution beyond i32, or a rate over {} µrad of tilt equivalent)",
                table::LEAN_F32_MAX_URAD
            ));
            Format::Full
        }
    }
}

/// Whether a row CSV of `rows` rows is written (and what `outputs` says).
fn csv_choice(
    name: &str,
    rows: usize,
    opts: &OutputOptions,
    notes: &mut Vec<String>,
) -> &'static str {
    if !opts.revolutions_csv {
        "not asked"
    } else if opts.csv_always || rows <= opts.csv_row_limit {
        "written"
    } else {
        notes.push(format!(
            "{name} not written: {rows} rows > {} (the .npy holds the same rows; --csv writes it)",
            opts.csv_row_limit
        ));
        "skipped"
    }
}

/// |ωr| in °/h per µrad of tilt for a nominal rate of `rotation_hz` (0 when
/// unknown: then only non-finite rates fit the lean row).
fn deg_h_per_urad(rotation_hz: Option<f64>) -> f64 {
    rotation_hz.map_or(0.0, |f| {
        (std::f64::consts::TAU * f).abs() * crate::earth::RAD_S_TO_DEG_H * 1e-6
    })
}

/// Writes `results` into `out_dir` (created, or replaced whole if it holds
/// earlier results); on any error nothing is left at `out_dir` beyond what
/// was there before.
///
/// An existing `out_dir` is replaced only if it is empty or holds a
/// `summary.json`: a typo in `--out` must not delete unrelated files.
pub fn write_results(results: &Results, out_dir: &Path, opts: &OutputOptions) -> Result<Written> {
    use rayon::prelude::*;
    let manifest = &results.summary.manifest;
    let gyro_rate: Vec<f64> = manifest
        .gyro
        .iter()
        .map(|g| deg_h_per_urad(Some(g.rotation_hz)))
        .collect();
    // One pass over the rows for the labels' check, each gyro's range of
    // the rows (for the Allan series and the plot) and the first row the
    // lean row would not hold.
    let (scan, first_unfit) = crate::process::GyroScan::and_first(&results.rows, |r| {
        use table::Record;
        !opts.full && !r.lean_fits(gyro_rate.get(r.gyro as usize).copied().unwrap_or(0.0))
    });
    let gyro_labels = labels(out_dir, "gyro", &results.gyro_names, scan.max)?;
    let ranges = scan.ranges(&results.rows, results.gyro_names.len());
    let pair_names: Vec<String> = manifest
        .pair
        .iter()
        .map(|p| format!("{}/{}", p.forward, p.reverse))
        .collect();
    let pair_labels = labels(
        out_dir,
        "pair",
        &pair_names,
        results.pairs.par_iter().map(|p| p.pair).max(),
    )?;
    check_replaceable(out_dir, MARKER)?;

    let pair_rate: Vec<f64> = manifest
        .pair
        .iter()
        .map(|p| {
            let forward = manifest.gyro.iter().find(|g| g.name == p.forward);
            deg_h_per_urad(forward.map(|g| g.rotation_hz))
        })
        .collect();
    let mut notes = Vec::new();
    let rev_format = npy_format_of("revolutions.npy", first_unfit, opts.full, &mut notes);
    let pair_format = npy_format(
        "pairs.npy",
        &results.pairs,
        opts.full,
        |p| pair_rate.get(p.pair as usize).copied().unwrap_or(0.0),
        &mut notes,
    );
    let outputs = Outputs {
        revolutions_npy: format_name(rev_format),
        pairs_npy: format_name(pair_format),
        revolutions_csv: csv_choice("revolutions.csv", results.rows.len(), opts, &mut notes),
        pairs_csv: csv_choice("pairs.csv", results.pairs.len(), opts, &mut notes),
        csv_row_limit: opts.csv_row_limit,
        revolutions_flags: <RevolutionRow as table::Record>::LEAN_FLAGS,
        pairs_flags: <PairRow as table::Record>::LEAN_FLAGS,
    };

    let dir = AtomicDir::create(out_dir)?;
    let mut names: Vec<&str> = Vec::new();
    let mut file =
        |name: &'static str, body: &mut dyn FnMut(&mut BufWriter<File>) -> io::Result<()>| {
            write_file(&dir, name, body, opts.durable)?;
            names.push(name);
            Ok::<(), Error>(())
        };
    file("revolutions.npy", &mut |w| {
        table::write_npy_file(w, &results.rows, rev_format)
    })?;
    if outputs.revolutions_csv == "written" {
        file("revolutions.csv", &mut |w| {
            table::write_csv(w, &results.rows, &gyro_labels)
        })?;
    }
    file("pairs.npy", &mut |w| {
        table::write_npy(w, &results.pairs, pair_format)
    })?;
    if outputs.pairs_csv == "written" {
        file("pairs.csv", &mut |w| {
            table::write_csv(w, &results.pairs, &pair_labels)
        })?;
    }
    if opts.revolutions_csv {
        let allan = crate::allan::revolutions::csv_with(results, ranges.as_deref());
        file("allan.csv", &mut |w| w.write_all(allan.as_bytes()))?;
    }
    let json = summary_json_with(&results.summary, Some(&outputs))?;
    file("summary.json", &mut |w| w.write_all(&json))?;
    if opts.plot {
        let svg = plot::tilt_svg_with(results, ranges.as_deref());
        file("tilt.svg", &mut |w| w.write_all(svg.as_bytes()))?;
    }
    let dir = if opts.durable {
        dir.commit()?
    } else {
        dir.commit_atomic()?
    };
    let files = names.iter().map(|n| dir.join(n)).collect();
    Ok(Written { dir, files, notes })
}

fn format_name(format: Format) -> &'static str {
    match format {
        Format::Lean => "lean",
        Format::Full => "full",
    }
}

/// `summary.json`'s bytes: pretty JSON with a final newline.
///
/// JSON has no NaN: serde_json writes non-finite f64 as `null` (a test pins
/// this), which is what an empty statistic's NaN mean should read as.
pub fn summary_json(summary: &Summary) -> Result<Vec<u8>> {
    summary_json_with(summary, None)
}

/// [`summary_json`] with `outputs` (how the files were written) added as
/// the last key, `outputs`.
fn summary_json_with(summary: &Summary, outputs: Option<&Outputs>) -> Result<Vec<u8>> {
    let bad = |e: serde_json::Error| Error::Output {
        path: PathBuf::from(MARKER),
        reason: format!("cannot serialise the summary: {e}"),
    };
    let mut bytes = match outputs {
        None => serde_json::to_vec_pretty(summary).map_err(bad)?,
        Some(outputs) => {
            #[derive(serde::Serialize)]
            struct WithOutputs<'a> {
                #[serde(flatten)]
                summary: &'a Summary,
                outputs: &'a Outputs,
            }
            serde_json::to_vec_pretty(&WithOutputs { summary, outputs }).map_err(bad)?
        }
    };
    bytes.push(b'\n');
    Ok(bytes)
}

/// CSV-quoted names per index, checking that every index used (the
/// largest is `max_used`) has a name.
fn labels(
    out_dir: &Path,
    what: &str,
    names: &[String],
    max_used: Option<u32>,
) -> Result<Vec<Vec<u8>>> {
    if let Some(bad) = max_used.filter(|&i| i as usize >= names.len()) {
        return Err(Error::Output {
            path: out_dir.to_path_buf(),
            reason: format!(
                "a row refers to {what} {bad} but the results name only {} {what}(s)",
                names.len()
            ),
        });
    }
    Ok(names.iter().map(|n| table::csv_field(n)).collect())
}

/// Refuses to replace an existing directory that is neither empty nor
/// marked as spinoff's by holding `marker` (`summary.json` for results).
pub(crate) fn check_replaceable(out_dir: &Path, marker: &str) -> Result<()> {
    let meta = match fs::symlink_metadata(out_dir) {
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(out_dir, e)),
        Ok(meta) => meta,
    };
    if !meta.is_dir() {
        return Err(Error::Output {
            path: out_dir.to_path_buf(),
            reason: "it exists and is not a directory".into(),
        });
    }
    let empty = fs::read_dir(out_dir)
        .map_err(|e| Error::io(out_dir, e))?
        .next()
        .is_none();
    if empty || out_dir.join(marker).is_file() {
        Ok(())
    } else {
        Err(Error::Output {
            path: out_dir.to_path_buf(),
            reason: format!(
                "the directory exists and holds no {marker}, so it is not earlier spinoff results; refusing to replace it (choose another output directory)"
            ),
        })
    }
}

/// Writes `name` inside `dir` through one buffered writer, then syncs it.
/// Errors name the file's final path, not the temporary one.
fn write_file(
    dir: &AtomicDir,
    name: &str,
    body: &mut dyn FnMut(&mut BufWriter<File>) -> io::Result<()>,
    durable: bool,
) -> Result<()> {
    let shown = dir.target().join(name);
    let err = |e: io::Error| Error::io(&shown, e);
    let file = File::create(dir.path().join(name)).map_err(err)?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    body(&mut w).map_err(err)?;
    let file = w.into_inner().map_err(|e| err(e.into_error()))?;
    if durable {
        file.sync_all().map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::process::Command;

    use super::*;
    use crate::manifest::Manifest;
    use crate::process::{GyroSummary, PairSummary};
    use crate::solve::{PairRow, RevolutionRow, Stat};

    const MANIFEST: &str = r#"
data = "angles.npy"
layout = "gyro-major"
sample_rate_hz = 100.0
quantity = "angle"
unit = "deg"

[[gyro]]
name = "fwd"
rotation_hz = 0.5

[[gyro]]
name = "rev<&>"
rotation_hz = -0.5

[[pair]]
forward = "fwd"
reverse = "rev<&>"
"#;

    fn rev_row(gyro: u32, k: i64, n: i64) -> RevolutionRow {
        let complete = k >= 0 && k < n;
        let valid = complete && k % 7 != 3;
        let t = 2.0 * k as f64;
        let v = |x: f64| if valid { x } else { f64::NAN };
        RevolutionRow {
            gyro,
            revolution: k,
            start_s: t,
            mid_s: t + 2.0,
            tilt_z_urad: v(100.0 + gyro as f64 + 0.25 * (k as f64 * 0.1).sin()),
            tilt_x_urad: v(-40.0 + 0.5 * k as f64 / n as f64),
            tilt_z_uncorrected_urad: v(101.0),
            tilt_x_uncorrected_urad: v(-41.0),
            tilt_z_q0_urad: v(99.0),
            tilt_x_q1_urad: v(-39.0),
            tilt_z_q2_urad: v(100.5),
            tilt_x_q3_urad: v(-40.5),
            rate_offset_deg_h: if complete { 0.01 * k as f64 } else { f64::NAN },
            residual_urad: v(0.125),
            samples: if complete { 200 } else { 60 },
            complete,
            valid,
            timing_ok: true,
            earth_corrected: false,
            frame_rate_x_deg_h: v(-0.5),
            frame_rate_z_deg_h: v(0.25),
            attitude_x_urad: v(k as f64),
            ..RevolutionRow::default()
        }
    }

    fn pair_row(k: i64) -> PairRow {
        PairRow {
            pair: 0,
            revolution: k,
            time_s: 2.0 * k as f64 + 2.0,
            tilt_z_urad: 100.5,
            tilt_x_urad: -40.0,
            omega_x_deg_h: 1.0,
            omega_z_deg_h: 8.8,
            latitude_deg: 36.0,
            azimuth_deg: 10.0,
            azimuth_alt_deg: 170.0,
            valid: k % 7 != 3,
            ..PairRow::default()
        }
    }

    fn gyro_summary(name: &str, rows: &[RevolutionRow]) -> GyroSummary {
        let good = || rows.iter().filter(|r| r.complete && r.valid);
        GyroSummary {
            name: name.into(),
            rotation_hz: 0.5,
            phase: None,
            samples_per_revolution: 200.0,
            fractional_lag: false,
            revolutions_complete: rows.iter().filter(|r| r.complete).count(),
            revolutions_partial: rows.iter().filter(|r| !r.complete).count(),
            revolutions_invalid: rows.iter().filter(|r| !r.valid).count(),
            revolutions_timing_flagged: 0,
            frame_rate_x_deg_h: Stat::of(good().map(|r| r.frame_rate_x_deg_h)),
            frame_rate_z_deg_h: Stat::of(good().map(|r| r.frame_rate_z_deg_h)),
            attitude_x_urad: 1.0,
            attitude_z_urad: f64::NAN,
            attitude_x_sigma_urad: 0.5,
            attitude_z_sigma_urad: f64::NAN,
            tilt_z_urad: Stat::of(good().map(|r| r.tilt_z_urad)),
            tilt_x_urad: Stat::of(good().map(|r| r.tilt_x_urad)),
            tilt_z_uncorrected_urad: Stat::of(good().map(|r| r.tilt_z_uncorrected_urad)),
            tilt_x_uncorrected_urad: Stat::of(good().map(|r| r.tilt_x_uncorrected_urad)),
            rate_offset_deg_h: Stat::of(good().map(|r| r.rate_offset_deg_h)),
            // Empty on purpose: its NaN mean must come out as null.
            residual_urad: Stat::of(std::iter::empty()),
        }
    }

    /// Two gyros of `n` complete revolutions each, a leading and a trailing
    /// partial one, and one pair.
    fn results(n: i64) -> Results {
        let manifest = Manifest::parse(Path::new("m.toml"), MANIFEST).unwrap();
        let gyro_names: Vec<String> = manifest.gyro.iter().map(|g| g.name.clone()).collect();
        let rows: Vec<RevolutionRow> = (0..2)
            .flat_map(|g| (-1..=n).map(move |k| rev_row(g, k, n)))
            .collect();
        let pairs: Vec<PairRow> = (0..n).map(pair_row).collect();
        let per = (n + 2) as usize;
        let summary = Summary {
            spinoff_version: env!("CARGO_PKG_VERSION"),
            manifest_path: PathBuf::from("/data/run 1/m.toml"),
            data_path: PathBuf::from("/data/run 1/angles.npy"),
            gyros: vec![
                gyro_summary("fwd", &rows[..per]),
                gyro_summary("rev<&>", &rows[per..]),
            ],
            pairs: vec![PairSummary {
                forward: "fwd".into(),
                reverse: "rev<&>".into(),
                tilt_z_urad: Stat::of(pairs.iter().map(|p| p.tilt_z_urad)),
                tilt_x_urad: Stat::of(pairs.iter().map(|p| p.tilt_x_urad)),
                omega_x_deg_h: Stat::of(pairs.iter().map(|p| p.omega_x_deg_h)),
                omega_z_deg_h: Stat::of(pairs.iter().map(|p| p.omega_z_deg_h)),
                frame_rate_x_deg_h: Stat::of(pairs.iter().map(|p| p.frame_rate_x_deg_h)),
                frame_rate_z_deg_h: Stat::of(pairs.iter().map(|p| p.frame_rate_z_deg_h)),
                north: crate::process::North {
                    latitude_deg: f64::NAN,
                    latitude_sigma_deg: 0.5,
                    azimuth_candidates_deg: [f64::INFINITY, 170.0],
                    azimuth_sigma_deg: f64::NAN,
                },
            }],
            manifest,
            input_identity: "0123456789abcdef".into(),
            backend: "reference".into(),
            backend_detail: "f64 loops".into(),
            backend_selection: "asked for".into(),
            bytes_processed: 1234,
            kernel_s: 0.5,
            wall_s: 0.75,
            kernel_gb_per_s: 2.5e-6,
            earth_corrected: false,
            timing: None,
            adapter: None,
        };
        Results {
            gyro_names,
            plans: Vec::new(),
            rows,
            pairs,
            summary,
        }
    }

    /// Splits an `.npy` file into its header dict text and data bytes.
    fn npy_parts(bytes: &[u8]) -> (String, &[u8]) {
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0, "data must start aligned");
        (
            String::from_utf8(bytes[10..10 + len].to_vec()).unwrap(),
            &bytes[10 + len..],
        )
    }

    #[test]
    fn writes_every_file() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("results");
        let r = results(50);
        let written = write_results(&r, &out, &OutputOptions::default()).unwrap();
        assert_eq!(written.dir, out);
        let names: Vec<String> = written
            .files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "revolutions.npy",
                "revolutions.csv",
                "pairs.npy",
                "pairs.csv",
                "allan.csv",
                "summary.json",
                "tilt.svg"
            ]
        );
        assert!(written.files.iter().all(|p| p.is_file()));
        let left: Vec<_> = fs::read_dir(root.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["results"], "no temporary sibling left");
    }

    #[test]
    fn revolutions_csv_reads_back() {
        let root = tempfile::tempdir().unwrap();
        let r = results(50);
        let w = write_results(&r, &root.path().join("o"), &OutputOptions::default()).unwrap();
        let text = fs::read_to_string(w.dir.join("revolutions.csv")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(&header[..4], ["gyro", "gyro_name", "revolution", "start_s"]);
        // The label column and the 30 of the row.
        assert_eq!(header.len(), 31);
        assert_eq!(lines.len() - 1, r.rows.len());
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        for (line, row) in lines[1..].iter().zip(&r.rows) {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), header.len(), "{line}");
            assert_eq!(f[col("gyro_name")], r.gyro_names[row.gyro as usize]);
            assert_eq!(f[col("revolution")].parse::<i64>().unwrap(), row.revolution);
            let z: f64 = f[col("tilt_z_urad")].parse().unwrap();
            assert!(
                z == row.tilt_z_urad || (z.is_nan() && row.tilt_z_urad.is_nan()),
                "{line}"
            );
            assert_eq!(f[col("mid_s")].parse::<f64>().unwrap(), row.mid_s);
            assert_eq!(f[col("valid")], if row.valid { "1" } else { "0" });
        }
        assert!(text.contains(",NaN,"));

        let pairs = fs::read_to_string(w.dir.join("pairs.csv")).unwrap();
        let mut plines = pairs.lines();
        let pheader = plines.next().unwrap();
        assert!(pheader.starts_with("pair,pair_name,revolution,time_s,frame_rate_x_deg_h"));
        let tilt = pheader.split(',').position(|h| h == "tilt_z_urad").unwrap();
        let first: Vec<&str> = plines.next().unwrap().split(',').collect();
        assert_eq!(first[1], "fwd/rev<&>");
        assert_eq!(first[tilt].parse::<f64>().unwrap(), 100.5);
        assert_eq!(pairs.lines().count() - 1, r.pairs.len());
    }

    fn full() -> OutputOptions {
        OutputOptions {
            full: true,
            ..OutputOptions::default()
        }
    }

    #[test]
    fn revolutions_npy_is_a_packed_structured_array() {
        let root = tempfile::tempdir().unwrap();
        let r = results(20);
        let w = write_results(&r, &root.path().join("o"), &full()).unwrap();
        let bytes = fs::read(w.dir.join("revolutions.npy")).unwrap();
        let (header, data) = npy_parts(&bytes);
        assert!(
            header.contains(&format!("'shape': ({},)", r.rows.len())),
            "{header}"
        );
        assert!(header.contains("'fortran_order': False"));
        for (name, _) in <RevolutionRow as table::Record>::COLUMNS {
            assert!(
                header.contains(&format!("('{name}', ")),
                "{name} missing from {header}"
            );
        }
        let size = table::record_size::<RevolutionRow>(Format::Full);
        assert_eq!(data.len(), r.rows.len() * size);
        // Field offsets are the running sum of the sizes (packed).
        let offset_of = |field: &str| -> usize {
            let cols = <RevolutionRow as table::Record>::COLUMNS;
            cols.iter()
                .take_while(|(n, _)| *n != field)
                .map(|(_, k)| k.size())
                .sum()
        };
        let k = 5;
        let rec = &data[k * size..(k + 1) * size];
        let f64_at = |o: usize| f64::from_le_bytes(rec[o..o + 8].try_into().unwrap());
        assert_eq!(f64_at(offset_of("mid_s")), r.rows[k].mid_s);
        assert_eq!(f64_at(offset_of("tilt_z_urad")), r.rows[k].tilt_z_urad);
        assert_eq!(rec[offset_of("complete")], r.rows[k].complete as u8);

        let pbytes = fs::read(w.dir.join("pairs.npy")).unwrap();
        let (pheader, pdata) = npy_parts(&pbytes);
        assert!(pheader.contains("('pair', '<u4')") && pheader.contains("('valid', '|u1')"));
        assert_eq!(
            pdata.len(),
            r.pairs.len() * table::record_size::<PairRow>(Format::Full)
        );
        let json = fs::read_to_string(w.dir.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["outputs"]["revolutions_npy"], "full");
        assert_eq!(v["outputs"]["pairs_npy"], "full");
    }

    /// The lean record's fields: (offset, kind) by name.
    fn lean_field<R: table::Record>(name: &str) -> (usize, table::Kind) {
        let cols = R::LEAN_COLUMNS;
        let at = cols.iter().position(|(n, _)| *n == name).unwrap();
        (cols[..at].iter().map(|(_, k)| k.size()).sum(), cols[at].1)
    }

    /// The value of lean field `name` of record `rec`, widened to f64.
    fn lean_value<R: table::Record>(rec: &[u8], name: &str) -> f64 {
        let (o, kind) = lean_field::<R>(name);
        let b = |n: usize| &rec[o..o + n];
        match kind {
            table::Kind::U16 => f64::from(u16::from_le_bytes(b(2).try_into().unwrap())),
            table::Kind::I32 => f64::from(i32::from_le_bytes(b(4).try_into().unwrap())),
            table::Kind::F32 => f64::from(f32::from_le_bytes(b(4).try_into().unwrap())),
            table::Kind::F64 => f64::from_le_bytes(b(8).try_into().unwrap()),
            table::Kind::Bits => f64::from(rec[o]),
            k => panic!("no {k:?} in a lean row"),
        }
    }

    /// Checks a lean value against the full one: f64 columns and integers
    /// exact, f32 columns within half an f32 ulp (relative 2⁻²⁴), NaN as NaN.
    fn assert_lean_value(kind: table::Kind, lean: f64, full: f64, what: &str) {
        if full.is_nan() {
            assert!(lean.is_nan(), "{what}: {lean} for NaN");
        } else if kind == table::Kind::F32 {
            let bound = full.abs() * 2f64.powi(-24);
            assert!((lean - full).abs() <= bound, "{what}: {lean} vs {full}");
        } else {
            assert_eq!(lean, full, "{what}");
        }
    }

    #[test]
    fn lean_npy_holds_the_rows_within_the_stated_bounds() {
        let root = tempfile::tempdir().unwrap();
        let r = results(40);
        let w = write_results(&r, &root.path().join("o"), &OutputOptions::default()).unwrap();
        assert!(w.notes.is_empty(), "{:?}", w.notes);
        let bytes = fs::read(w.dir.join("revolutions.npy")).unwrap();
        let (header, data) = npy_parts(&bytes);
        assert!(header.contains(&table::npy_descr::<RevolutionRow>(Format::Lean)));
        let size = table::record_size::<RevolutionRow>(Format::Lean);
        assert_eq!(data.len(), r.rows.len() * size);
        let full_value = |row: &RevolutionRow, name: &str| -> f64 {
            serde_json::to_value(row).unwrap()[name]
                .as_f64()
                .unwrap_or(f64::NAN)
        };
        for (k, row) in r.rows.iter().enumerate() {
            let rec = &data[k * size..(k + 1) * size];
            for (name, kind) in <RevolutionRow as table::Record>::LEAN_COLUMNS {
                if *name == "flags" {
                    continue;
                }
                let full = match *name {
                    "gyro" => f64::from(row.gyro),
                    "revolution" => row.revolution as f64,
                    _ => full_value(row, name),
                };
                let lean = lean_value::<RevolutionRow>(rec, name);
                assert_lean_value(*kind, lean, full, &format!("row {k} {name}"));
            }
            // Bit i of `flags` is LEAN_FLAGS[i].
            let flags = rec[lean_field::<RevolutionRow>("flags").0];
            let want = [
                row.complete,
                row.valid,
                row.timing_ok,
                row.earth_corrected,
                row.attitude_bridged,
            ];
            for (bit, (name, want)) in <RevolutionRow as table::Record>::LEAN_FLAGS
                .iter()
                .zip(want)
                .enumerate()
            {
                assert_eq!(flags >> bit & 1 == 1, want, "row {k} {name}");
            }
            assert_eq!(flags >> 5, 0, "unused bits are 0");
        }
        // Both kinds of partial and invalid rows were checked.
        assert!(r.rows.iter().any(|x| !x.complete) && r.rows.iter().any(|x| !x.valid));

        let pbytes = fs::read(w.dir.join("pairs.npy")).unwrap();
        let (_, pdata) = npy_parts(&pbytes);
        let psize = table::record_size::<PairRow>(Format::Lean);
        assert_eq!(pdata.len(), r.pairs.len() * psize);
        for (k, p) in r.pairs.iter().enumerate() {
            let rec = &pdata[k * psize..(k + 1) * psize];
            let json = serde_json::to_value(p).unwrap();
            for (name, kind) in <PairRow as table::Record>::LEAN_COLUMNS {
                if *name == "flags" {
                    assert_eq!(
                        rec[lean_field::<PairRow>("flags").0],
                        u8::from(p.valid) | u8::from(p.attitude_bridged) << 1
                    );
                    continue;
                }
                let full = json[name].as_f64().unwrap_or(f64::NAN);
                let lean = lean_value::<PairRow>(rec, name);
                assert_lean_value(*kind, lean, full, &format!("pair row {k} {name}"));
            }
        }
        let json = fs::read_to_string(w.dir.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["outputs"]["revolutions_npy"], "lean");
        assert_eq!(v["outputs"]["revolutions_csv"], "written");
        assert_eq!(v["outputs"]["revolutions_flags"][1], "valid");
        assert_eq!(v["outputs"]["pairs_flags"][0], "valid");
        assert_eq!(v["gyros"][0]["name"], "fwd", "the summary is still flat");
    }

    #[test]
    fn a_row_beyond_the_lean_bounds_gets_the_full_row() {
        let root = tempfile::tempdir().unwrap();
        let mut r = results(10);
        // 0.5 rotations/s: 10⁴ µrad of tilt is 6480 °/h.
        r.rows[3].rate_offset_deg_h = 7000.0;
        let w = write_results(&r, &root.path().join("o"), &OutputOptions::default()).unwrap();
        let bytes = fs::read(w.dir.join("revolutions.npy")).unwrap();
        let (header, data) = npy_parts(&bytes);
        assert!(header.contains("('gyro', '<u4')"), "{header}");
        assert_eq!(
            data.len(),
            r.rows.len() * table::record_size::<RevolutionRow>(Format::Full)
        );
        assert_eq!(w.notes.len(), 1, "{:?}", w.notes);
        assert!(w.notes[0].starts_with("revolutions.npy: the full f64 row, since row 3"));
        // Just inside the bound: lean.
        r.rows[3].rate_offset_deg_h = 6000.0;
        let w = write_results(&r, &root.path().join("o"), &OutputOptions::default()).unwrap();
        assert!(w.notes.is_empty());
        let bytes = fs::read(w.dir.join("revolutions.npy")).unwrap();
        assert!(npy_parts(&bytes).0.contains("('gyro', '<u2')"));
    }

    #[test]
    fn csvs_beyond_the_row_limit_are_skipped_and_said_so() {
        let root = tempfile::tempdir().unwrap();
        let r = results(10);
        // 24 revolution rows, 10 pair rows: a limit between the two.
        let opts = OutputOptions {
            csv_row_limit: 12,
            ..OutputOptions::default()
        };
        let w = write_results(&r, &root.path().join("o"), &opts).unwrap();
        assert!(!w.dir.join("revolutions.csv").exists());
        assert!(w.dir.join("pairs.csv").exists() && w.dir.join("allan.csv").exists());
        assert_eq!(
            w.notes,
            [
                "revolutions.csv not written: 24 rows > 12 (the .npy holds the same rows; --csv writes it)"
            ]
        );
        let json = fs::read_to_string(w.dir.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["outputs"]["revolutions_csv"], "skipped");
        assert_eq!(v["outputs"]["pairs_csv"], "written");
        assert_eq!(v["outputs"]["csv_row_limit"], 12);
        // --csv forces both, whatever the limit.
        let forced = OutputOptions {
            csv_always: true,
            csv_row_limit: 0,
            ..opts
        };
        let w = write_results(&r, &root.path().join("o"), &forced).unwrap();
        assert!(w.notes.is_empty());
        let text = fs::read_to_string(w.dir.join("revolutions.csv")).unwrap();
        assert_eq!(text.lines().count(), 1 + r.rows.len());
        assert!(w.dir.join("pairs.csv").exists());
        // At the limit exactly: written.
        let at = OutputOptions {
            csv_row_limit: 24,
            ..opts
        };
        let w = write_results(&r, &root.path().join("o"), &at).unwrap();
        assert!(w.dir.join("revolutions.csv").exists() && w.notes.is_empty());
    }

    /// What `python3 -c script files...` prints (panics with its stderr if it fails).
    fn python(script: &str, files: &[PathBuf]) -> String {
        let out = Command::new("python3")
            .args(["-c", script])
            .args(files)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    }

    #[test]
    fn numpy_loads_the_npy_when_available() {
        let has_numpy = Command::new("python3")
            .args(["-c", "import numpy"])
            .output()
            .is_ok_and(|o| o.status.success());
        if !has_numpy {
            println!("skipped: python3 with numpy is not available");
            return;
        }
        let root = tempfile::tempdir().unwrap();
        let r = results(20);
        let w = write_results(&r, &root.path().join("o"), &full()).unwrap();
        let script = "import sys, numpy as np\n\
            a = np.load(sys.argv[1]); p = np.load(sys.argv[2])\n\
            print(a.shape[0], repr(float(a['tilt_z_urad'][5])), int(a['valid'].sum()), a.dtype.itemsize, p.shape[0], repr(float(p['omega_z_deg_h'][0])))";
        let text = python(
            script,
            &[w.dir.join("revolutions.npy"), w.dir.join("pairs.npy")],
        );
        let f: Vec<&str> = text.split_whitespace().collect();
        assert_eq!(f[0].parse::<usize>().unwrap(), r.rows.len());
        assert_eq!(f[1].parse::<f64>().unwrap(), r.rows[5].tilt_z_urad);
        assert_eq!(
            f[2].parse::<usize>().unwrap(),
            r.rows.iter().filter(|x| x.valid).count()
        );
        assert_eq!(
            f[3].parse::<usize>().unwrap(),
            table::record_size::<RevolutionRow>(Format::Full)
        );
        assert_eq!(f[4].parse::<usize>().unwrap(), r.pairs.len());
        assert_eq!(f[5].parse::<f64>().unwrap(), 8.8);

        // The lean file: the README's one-liners (a field, a flag unpacked).
        let w = write_results(&r, &root.path().join("o"), &OutputOptions::default()).unwrap();
        let script = "import sys, numpy as np\n\
            a = np.load(sys.argv[1])\n\
            valid = (a['flags'] & 2) != 0\n\
            bits = np.unpackbits(a['flags'][:, None], axis=1, bitorder='little')\n\
            assert (bits[:, 1] == valid).all()\n\
            print(a.shape[0], repr(float(a['frame_rate_z_deg_h'][5])), int(valid.sum()), a.dtype.itemsize)";
        let text = python(script, &[w.dir.join("revolutions.npy")]);
        let f: Vec<&str> = text.split_whitespace().collect();
        assert_eq!(f[0].parse::<usize>().unwrap(), r.rows.len());
        assert_eq!(
            f[1].parse::<f64>().unwrap(),
            f64::from(r.rows[5].frame_rate_z_deg_h as f32)
        );
        assert_eq!(
            f[2].parse::<usize>().unwrap(),
            r.rows.iter().filter(|x| x.valid).count()
        );
        assert_eq!(
            f[3].parse::<usize>().unwrap(),
            table::record_size::<RevolutionRow>(Format::Lean)
        );
    }

    #[test]
    fn summary_json_parses_with_nan_as_null() {
        let root = tempfile::tempdir().unwrap();
        let w = write_results(
            &results(10),
            &root.path().join("o"),
            &OutputOptions::default(),
        )
        .unwrap();
        let text = fs::read_to_string(w.dir.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let g = &v["gyros"][0];
        assert!(g["residual_urad"]["mean"].is_null(), "{g}");
        assert_eq!(g["residual_urad"]["count"], 0);
        assert!(g["tilt_z_urad"]["mean"].as_f64().unwrap().is_finite());
        assert!(v["pairs"][0]["latitude_deg"].is_null());
        assert!(v["pairs"][0]["azimuth_candidates_deg"][0].is_null());
        assert_eq!(v["manifest"]["gyro"][1]["name"], "rev<&>");
        assert!(!text.contains("NaN") && !text.contains("inf"));
    }

    #[test]
    fn svg_is_well_formed_and_has_no_nan() {
        let svg = tilt_svg(&results(200));
        assert!(svg.starts_with("<svg"));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(svg.contains("rev&lt;&amp;&gt;") && !svg.contains("rev<&>"));
        assert!(svg.contains("pair fwd/rev&lt;&amp;&gt;"));
        // One row per rotation rate (+0.5, −0.5) and one for the pair.
        assert!(svg.contains("1 gyro(s) at +0.5 rotations/s"));
        assert!(svg.contains("1 gyro(s) at -0.5 rotations/s"));
        assert_eq!(svg.matches("<g>").count(), 3);
        assert!(svg.contains("µrad") && svg.contains("°/h") && svg.contains("time (s)"));
        assert!(svg.contains("ωz (°/h)") && svg.contains("rate offset (°/h)"));
        assert_eq!(svg.matches("<g>").count(), svg.matches("</g>").count());
        // A band and a mean line per series run.
        assert_eq!(
            svg.matches("<polygon").count(),
            svg.matches("<polyline").count()
        );
    }

    #[test]
    fn svg_without_plottable_rows_has_no_nan() {
        let mut r = results(5);
        for row in &mut r.rows {
            row.valid = false;
        }
        r.pairs.clear();
        let svg = tilt_svg(&r);
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        assert!(svg.contains("no valid revolutions"));
        assert!(!svg.contains("<polygon"));
        r.rows.clear();
        assert!(!tilt_svg(&r).contains("NaN"));
        // A single plotted point still gives finite coordinates.
        let mut one = results(1);
        one.rows.retain(|x| x.revolution == 0 && x.gyro == 0);
        assert!(!tilt_svg(&one).contains("NaN"));
    }

    #[test]
    fn svg_of_a_long_run_stays_small() {
        let mut r = results(4);
        let n = 500_000;
        r.rows = (0..2)
            .flat_map(|g| (0..n).map(move |k| rev_row(g, k, n)))
            .collect();
        r.pairs = (0..n).map(pair_row).collect();
        // 10⁶ revolutions and 5·10⁵ pair rows: under the 200 kB bound.
        let svg = tilt_svg(&r);
        assert!(svg.len() < 200_000, "{} bytes", svg.len());
        assert!(!svg.contains("NaN"));
        // Many gyros at two rates, many pairs: still bounded (one band per
        // rate, at most MAX_ROWS rows, the rest named).
        let mut wide = results(4);
        let mut manifest = String::from(MANIFEST.split("[[gyro]]").next().unwrap());
        for g in 0..200 {
            let rate = if g % 2 == 0 { 0.5 } else { -0.5 };
            manifest.push_str(&format!(
                "[[gyro]]\nname = \"g{g}\"\nrotation_hz = {rate}\n"
            ));
        }
        for p in 0..50 {
            manifest.push_str(&format!(
                "[[pair]]\nforward = \"g{}\"\nreverse = \"g{}\"\n",
                2 * p,
                2 * p + 1
            ));
        }
        wide.summary.manifest = Manifest::parse(Path::new("m.toml"), &manifest).unwrap();
        wide.gyro_names = (0..200).map(|g| format!("g{g}")).collect();
        wide.rows = (0..200)
            .flat_map(|g| (0..5000).map(move |k| rev_row(g, k, 5000)))
            .collect();
        wide.pairs = (0..50)
            .flat_map(|p| {
                (0..5000).map(move |k| PairRow {
                    pair: p,
                    ..pair_row(k)
                })
            })
            .collect();
        let svg = tilt_svg(&wide);
        assert!(svg.len() < 200_000, "{} bytes", svg.len());
        assert!(svg.contains("100 gyro(s) at +0.5 rotations/s") && svg.contains("all 100 gyros"));
        assert!(svg.contains("40 more rotation rate(s) or pair(s) not drawn"));
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn options_skip_csv_and_plot() {
        let root = tempfile::tempdir().unwrap();
        // Durable or not, the same files with the same bytes.
        let mut contents = Vec::new();
        for durable in [false, true] {
            let opts = OutputOptions {
                revolutions_csv: false,
                plot: false,
                durable,
                ..OutputOptions::default()
            };
            let w = write_results(&results(5), &root.path().join("o"), &opts).unwrap();
            assert!(!w.dir.join("revolutions.csv").exists() && !w.dir.join("tilt.svg").exists());
            assert!(!w.dir.join("pairs.csv").exists() && !w.dir.join("allan.csv").exists());
            assert!(w.dir.join("revolutions.npy").exists() && w.dir.join("pairs.npy").exists());
            assert_eq!(w.files.len(), 3);
            contents.push(fs::read(w.dir.join("revolutions.npy")).unwrap());
        }
        assert_eq!(contents[0], contents[1]);
    }

    #[test]
    fn rewrite_replaces_earlier_results() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("o");
        write_results(&results(30), &out, &OutputOptions::default()).unwrap();
        let w = write_results(&results(5), &out, &OutputOptions::default()).unwrap();
        let text = fs::read_to_string(w.dir.join("revolutions.csv")).unwrap();
        assert_eq!(text.lines().count(), 1 + 2 * 7);
    }

    #[test]
    fn failure_leaves_no_directory() {
        let root = tempfile::tempdir().unwrap();
        let blocker = root.path().join("file");
        fs::write(&blocker, b"x").unwrap();
        let out = blocker.join("results");
        assert!(write_results(&results(5), &out, &OutputOptions::default()).is_err());
        assert!(!out.exists());

        // A row naming a gyro that does not exist is refused before writing.
        let mut bad = results(5);
        bad.rows[0].gyro = 9;
        let out = root.path().join("bad");
        let err = write_results(&bad, &out, &OutputOptions::default()).unwrap_err();
        assert!(matches!(err, Error::Output { .. }), "{err}");
        assert!(!out.exists());

        let entries: Vec<_> = fs::read_dir(root.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(entries, ["file"]);
    }

    #[test]
    fn refuses_to_replace_a_foreign_directory() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("home");
        fs::create_dir(&out).unwrap();
        fs::write(out.join("thesis.tex"), b"precious").unwrap();
        let err = write_results(&results(5), &out, &OutputOptions::default()).unwrap_err();
        assert!(err.to_string().contains("refusing to replace"), "{err}");
        assert_eq!(fs::read(out.join("thesis.tex")).unwrap(), b"precious");
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 1);
    }
}
