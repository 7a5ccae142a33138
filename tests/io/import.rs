//! `spinoff import`: CSV → recording round trips against the `.npy` input of
//! the same data, and malformed CSVs refused with their line numbers.
//!
//! Tolerances of the round trips: the CSV is written with Rust's shortest
//! round-trip formatting (`{}` of f64 / f32), so an `f8` import of f64 data
//! and an `f4` import of f32 data (parsed directly to f32, one rounding from
//! the decimal text) reproduce the samples bit for bit, and the per-revolution
//! results of the reference backend are identical. Importing f64 data as
//! `f4` rounds each sample by at most |θ|·2⁻²⁴; a second difference
//! `D/4 = (θ(t+T) − 2θ(t+T/2) + θ(t))/4` and the least-squares fit (weights
//! Σ|cos φ|/Σcos²φ ≈ 4/π) amplify that by less than 2, so tilt moves by at
//! most 2·max|θ|·2⁻²⁴ rad.

use crate::common;

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use spinoff::Error;
use spinoff::import::{ColumnRef, Delimiter, ImportOptions, import_csv};
use spinoff::manifest::{Layout, Manifest, PairEntry, Quantity, Unit};
use spinoff::npy::{Dtype, NpyFile, Samples};
use spinoff::sim::Simulated;

/// A noisy counter-rotating pair, wrapped degrees, as the patent's FOG logs it.
fn sim_config(dtype: &str) -> String {
    format!(
        r#"
sensor = "ta4265"
sample_rate_hz = 100.0
duration_s = 12.0
dtype = "{dtype}"
unit = "deg"
wrap = true
seed = 11
physics = "patent-eq1"
[site]
latitude_deg = 36.0
azimuth_deg = 20.0
[tilt]
x_urad = 40.0
z_urad = -25.0
[[gyro]]
name = "fwd"
rotation_hz = 2.0
phase0_deg = 10.0
[[gyro]]
name = "rev"
rotation_hz = -2.0
phase0_deg = 55.0
[[pair]]
forward = "fwd"
reverse = "rev"
"#
    )
}

/// Writes the simulated recording as `time,fwd,rev` CSV, shortest round-trip text.
fn write_csv(sim: &Simulated, path: &Path, as_f32: bool) {
    let fs = sim.manifest.sample_rate_hz;
    let n = sim.shape[1];
    let mut text = String::from("time,fwd,rev\n");
    for i in 0..n {
        let t = i as f64 / fs;
        let (a, b) = (sim.sample(0, i), sim.sample(1, i));
        if as_f32 {
            writeln!(text, "{t},{},{}", a as f32, b as f32).unwrap();
        } else {
            writeln!(text, "{t},{a},{b}").unwrap();
        }
    }
    std::fs::write(path, text).unwrap();
}

/// The import options matching `sim`'s manifest.
fn options_for(sim: &Simulated, dtype: Dtype) -> ImportOptions {
    let m = &sim.manifest;
    let mut o = ImportOptions::new(
        m.quantity,
        m.unit,
        m.gyro.iter().map(|g| g.rotation_hz).collect(),
    );
    o.phase0_deg = Some(m.gyro.iter().map(|g| g.phase0_deg).collect());
    o.wrap = m.wrap;
    o.site = m.site;
    o.pairs = m.pair.clone();
    o.time_column = Some(ColumnRef::Name("time".into()));
    o.columns = Some(vec![ColumnRef::Name("fwd".into()), ColumnRef::Index(3)]);
    o.dtype = dtype;
    o
}

fn samples_f64(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let f = NpyFile::open(path).unwrap();
    let s = f.samples().unwrap();
    (
        f.header().shape.clone(),
        (0..s.len()).map(|i| s.get_f64(i)).collect(),
    )
}

/// Simulate → `.npy` and CSV of the same data → import → process both.
fn round_trip(sim_dtype: &str, import_dtype: Dtype, csv_f32: bool) -> RoundTrip {
    let dir = tempfile::tempdir().unwrap();
    let (sim, manifest) = common::simulate_into(&dir.path().join("npy"), &sim_config(sim_dtype));
    let csv = dir.path().join("log.csv");
    write_csv(&sim, &csv, csv_f32);
    let out = dir.path().join("imported");
    let report = import_csv(&csv, &out, &options_for(&sim, import_dtype)).unwrap();
    assert_eq!(report.samples, sim.shape[1]);
    assert_eq!(report.gyros, ["fwd", "rev"]);
    assert_eq!(report.gyro_columns, [2, 3]);
    assert_eq!(report.time_column, Some(1));
    assert!(report.header);
    assert_eq!(report.delimiter, ",");
    assert_eq!(report.lines, sim.shape[1] as u64 + 1);
    // The rate is measured from the time column: exactly 100 Hz.
    assert_eq!(report.sample_rate_hz, 100.0);

    let imported = Manifest::load(&report.manifest_path).unwrap();
    assert_eq!(imported.layout, Layout::SampleMajor);
    assert_eq!(
        imported.timestamps.as_deref(),
        Some(Path::new("timestamps.npy"))
    );
    let mut expected = sim.manifest.clone();
    expected.data = "data.npy".into();
    expected.layout = Layout::SampleMajor;
    expected.timestamps = imported.timestamps.clone();
    assert_eq!(imported, expected);

    let (shape, data) = samples_f64(&out.join("data.npy"));
    assert_eq!(shape, [sim.shape[1], 2]);
    let (tshape, times) = samples_f64(&out.join("timestamps.npy"));
    assert_eq!(tshape, [sim.shape[1]]);
    assert_eq!(times[7], 7.0 / 100.0);

    RoundTrip {
        original: common::process_reference(&manifest),
        imported: common::process_reference(&report.manifest_path),
        sim,
        data,
        _dir: dir,
    }
}

struct RoundTrip {
    original: spinoff::process::Results,
    imported: spinoff::process::Results,
    sim: Simulated,
    /// The imported samples, sample-major.
    data: Vec<f64>,
    _dir: tempfile::TempDir,
}

fn assert_identical(rt: &RoundTrip) {
    let n = rt.sim.shape[1];
    for i in 0..n {
        for g in 0..2 {
            assert_eq!(
                rt.data[i * 2 + g].to_bits(),
                rt.sim.sample(g, i).to_bits(),
                "sample {i} of gyro {g}"
            );
        }
    }
    // Debug prints every f64 in shortest round-trip form (NaN as NaN): equal
    // text is equal bits.
    assert_eq!(
        format!("{:?}", rt.original.rows),
        format!("{:?}", rt.imported.rows)
    );
    assert_eq!(
        format!("{:?}", rt.original.pairs),
        format!("{:?}", rt.imported.pairs)
    );
    assert!(rt.imported.rows.iter().filter(|r| r.valid).count() > 40);
}

#[test]
fn f8_round_trip_is_exact() {
    assert_identical(&round_trip("f8", Dtype::F64, false));
}

#[test]
fn f4_round_trip_is_exact() {
    assert_identical(&round_trip("f4", Dtype::F32, true));
}

#[test]
fn f8_data_imported_as_f4_is_within_the_f32_rounding() {
    let rt = round_trip("f8", Dtype::F32, false);
    let max_theta_rad = (0..rt.sim.shape[1])
        .flat_map(|i| [rt.sim.sample(0, i), rt.sim.sample(1, i)])
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .to_radians();
    let tol_urad = 2.0 * max_theta_rad * 2f64.powi(-24) * 1e6;
    assert!(tol_urad < 0.5, "{tol_urad}");
    let (a, b) = (&rt.original.rows, &rt.imported.rows);
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        assert_eq!(
            (x.gyro, x.revolution, x.valid),
            (y.gyro, y.revolution, y.valid)
        );
        if x.valid {
            for (p, q) in [
                (x.tilt_z_urad, y.tilt_z_urad),
                (x.tilt_x_urad, y.tilt_x_urad),
            ] {
                worst = worst.max((p - q).abs());
            }
        }
    }
    assert!(worst <= tol_urad, "worst {worst} µrad > {tol_urad}");
    assert!(worst > 0.0, "f4 rounding should show");
}

/// `summary.json`'s `input_identity` covers the timestamps file an import
/// writes: processing again gives the same identity, touching the
/// timestamps (data and manifest untouched) gives another.
#[test]
fn input_identity_covers_the_timestamps_file() {
    let rt = round_trip("f8", Dtype::F64, false);
    let out = rt._dir.path().join("imported");
    let manifest = out.join("manifest.toml");
    let before = &rt.imported.summary.input_identity;
    assert_eq!(
        &common::process_reference(&manifest).summary.input_identity,
        before
    );
    std::fs::File::options()
        .write(true)
        .open(out.join("timestamps.npy"))
        .unwrap()
        .set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(3600))
        .unwrap();
    assert_ne!(
        &common::process_reference(&manifest).summary.input_identity,
        before
    );
}

// ---- dialects ----------------------------------------------------------

fn opts(rotation: &[f64]) -> ImportOptions {
    let mut o = ImportOptions::new(Quantity::Angle, Unit::Rad, rotation.to_vec());
    o.sample_rate_hz = Some(100.0);
    o
}

fn import_text(
    text: &[u8],
    o: &ImportOptions,
) -> (
    Result<spinoff::import::ImportReport, Error>,
    tempfile::TempDir,
) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("in.csv");
    std::fs::write(&csv, text).unwrap();
    let r = import_csv(&csv, &dir.path().join("rec"), o);
    (r, dir)
}

fn data_of(dir: &Path) -> Vec<f64> {
    samples_f64(&dir.join("rec/data.npy")).1
}

#[test]
fn dialects_semicolon_tab_whitespace_bom_crlf_comments_quotes() {
    let cases: [(&[u8], &str); 6] = [
        (b"a;b\n1;2\n3;4\n", ";"),
        (b"a\tb\r\n1\t2\r\n3\t4\r\n", "tab"),
        (b"  1   2\n  3   4\n", "whitespace"),
        (b"\xEF\xBB\xBF\"a\",\"b\"\n\"1\",\"2\"\n3 , 4\n", ","),
        (b"# logger v2\n\na,b\n# calibration\n1,2\n\n3,4\n", ","),
        (b"1|2\n3|4\n", "|"),
    ];
    for (text, delim) in cases {
        let (r, dir) = import_text(text, &opts(&[1.0, -1.0]));
        let r = r.unwrap_or_else(|e| panic!("{}: {e}", String::from_utf8_lossy(text)));
        assert_eq!(r.delimiter, delim);
        assert_eq!(r.samples, 2);
        assert_eq!(data_of(dir.path()), [1.0, 2.0, 3.0, 4.0], "{delim}");
    }
}

#[test]
fn header_names_and_defaults() {
    let (r, _d) = import_text(b"1,2,3\n4,5,6\n", &{
        let mut o = opts(&[1.0, -1.0]);
        o.columns = Some(vec![ColumnRef::Index(3), ColumnRef::Index(1)]);
        o
    });
    let r = r.unwrap();
    assert!(!r.header);
    assert_eq!(r.gyros, ["col3", "col1"]);
    // Column order is the output order.
    assert_eq!(data_of(_d.path()), [3.0, 1.0, 6.0, 4.0]);

    let (r, _d) = import_text(b"t,gx,gy\n0,1,2\n0.01,3,4\n", &{
        let mut o = opts(&[2.0, -2.0]);
        o.sample_rate_hz = None;
        o.time_column = Some(ColumnRef::Index(1));
        o.names = Some(vec!["fwd".into(), "rev".into()]);
        o.pairs = vec![PairEntry {
            forward: "fwd".into(),
            reverse: "rev".into(),
        }];
        o
    });
    let r = r.unwrap();
    assert_eq!(r.gyros, ["fwd", "rev"]);
    assert_eq!(r.sample_rate_hz, 100.0);

    // A forced header on numeric names.
    let (r, _d) = import_text(b"1,2\n5,6\n7,8\n", &{
        let mut o = opts(&[1.0, -1.0]);
        o.header = Some(true);
        o
    });
    let r = r.unwrap();
    assert_eq!(
        (r.samples, r.gyros.clone()),
        (2, vec!["1".into(), "2".into()])
    );
}

#[test]
fn irregular_time_steps_are_kept_when_asked_and_rate_is_measured() {
    // 128 Hz printed to 1 µs: steps are 7812 or 7813 µs. With a tolerance of
    // 1 % they pass, and the mean gives 128 Hz where the median would not.
    let mut text = String::from("t,g\n");
    for i in 0..3001 {
        writeln!(text, "{:.6},{}", i as f64 / 128.0, i % 7).unwrap();
    }
    let (r, d) = import_text(text.as_bytes(), &{
        let mut o = opts(&[0.5]);
        o.sample_rate_hz = None;
        o.time_column = Some(ColumnRef::Name("t".into()));
        o
    });
    let r = r.unwrap();
    assert_eq!(r.sample_rate_hz, 128.0);
    let m = Manifest::load(&d.path().join("rec/manifest.toml")).unwrap();
    assert_eq!(m.sample_rate_hz, 128.0);
    assert_eq!(m.timestamp_tolerance_s, None);

    // A gap, kept: the rate comes from the regular steps only.
    let mut text = String::from("t,g\n");
    for i in (0..2000).filter(|&i| i != 1500) {
        writeln!(text, "{},{}", i as f64 / 100.0, i).unwrap();
    }
    let (r, d) = import_text(text.as_bytes(), &{
        let mut o = opts(&[0.5]);
        o.sample_rate_hz = None;
        o.time_column = Some(ColumnRef::Index(1));
        o.keep_irregular = true;
        o.time_tolerance = Some(0.02);
        o
    });
    let r = r.unwrap();
    assert_eq!(r.sample_rate_hz, 100.0);
    assert_eq!((r.irregular_steps, r.first_irregular_line), (1, Some(1502)));
    let m = Manifest::load(&d.path().join("rec/manifest.toml")).unwrap();
    assert_eq!(m.timestamp_tolerance_s, Some(0.02 / 100.0));
}

#[test]
fn replaces_an_earlier_import_but_not_other_directories() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("in.csv");
    std::fs::write(&csv, "1,2\n3,4\n").unwrap();
    let out = dir.path().join("rec");
    import_csv(&csv, &out, &opts(&[1.0, -1.0])).unwrap();
    std::fs::write(&csv, "5,6\n7,8\n9,10\n").unwrap();
    import_csv(&csv, &out, &opts(&[1.0, -1.0])).unwrap();
    assert_eq!(samples_f64(&out.join("data.npy")).0, [3, 2]);

    let other = dir.path().join("photos");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("cat.jpg"), b"meow").unwrap();
    let e = import_csv(&csv, &other, &opts(&[1.0, -1.0])).unwrap_err();
    assert!(e.to_string().contains("not an earlier import"), "{e}");
    assert_eq!(std::fs::read(other.join("cat.jpg")).unwrap(), b"meow");

    // The CSV inside the output directory is never replaced.
    let inside = out.join("log.csv");
    std::fs::write(&inside, "1,2\n3,4\n").unwrap();
    let e = import_csv(&inside, &out, &opts(&[1.0, -1.0])).unwrap_err();
    assert!(e.to_string().contains("lies inside it"), "{e}");
    assert!(inside.exists());
}

// ---- malformed input: each names its line ------------------------------

struct Bad {
    what: &'static str,
    text: Vec<u8>,
    tweak: fn(&mut ImportOptions),
    /// Expected in the message, `line N: …` first.
    expect: &'static [&'static str],
}

fn none(_: &mut ImportOptions) {}

fn timed(o: &mut ImportOptions) {
    o.sample_rate_hz = None;
    o.time_column = Some(ColumnRef::Index(1));
    o.rotation_hz = vec![1.0];
}

fn regular_times(n: usize, skip: Option<usize>, back: Option<usize>) -> Vec<u8> {
    let mut s = String::from("t,g\n");
    for i in 0..n {
        if Some(i) == skip {
            continue;
        }
        let t = if Some(i) == back {
            (i - 2) as f64
        } else {
            i as f64
        } / 100.0;
        writeln!(s, "{t},{i}").unwrap();
    }
    s.into_bytes()
}

fn bad_cases() -> Vec<Bad> {
    vec![
        Bad {
            what: "empty file",
            text: b"".to_vec(),
            tweak: none,
            expect: &["line 1: the file is empty"],
        },
        Bad {
            what: "comments only",
            text: b"# nothing\n\n".to_vec(),
            tweak: none,
            expect: &["line 2: the file holds no data"],
        },
        Bad {
            what: "header only",
            text: b"a,b\n".to_vec(),
            tweak: none,
            expect: &["line 2: no data lines after the header on line 1"],
        },
        Bad {
            what: "one data line",
            text: b"a,b\n1,2\n".to_vec(),
            tweak: none,
            expect: &["line 3: only one data line"],
        },
        Bad {
            what: "missing field",
            text: b"a,b\n1,2\n3,4\n5\n7,8\n".to_vec(),
            tweak: none,
            expect: &["line 4: 1 fields, but the header has 2"],
        },
        Bad {
            what: "extra field without header",
            text: b"1,2\n3,4\n5,6,7\n".to_vec(),
            tweak: none,
            expect: &["line 3: 3 fields, but line 1 has 2"],
        },
        Bad {
            what: "not a number, lines counted with comments",
            text: b"# c\na,b\n\n1,2\n# c\n3,x4\n".to_vec(),
            tweak: none,
            expect: &["line 6: column 2 (`b`): cannot read \"x4\" as a number"],
        },
        Bad {
            what: "empty field",
            text: b"1,2\n3,\n".to_vec(),
            tweak: none,
            expect: &["line 2: column 2: empty field"],
        },
        Bad {
            what: "decimal comma",
            text: b"a;b\n1,5;2\n".to_vec(),
            tweak: none,
            expect: &[
                "line 2: column 1 (`a`): cannot read \"1,5\"",
                "decimal commas",
            ],
        },
        Bad {
            what: "unterminated quote",
            text: b"a,b\n1,2\n\"3,4\n".to_vec(),
            tweak: |o| o.delimiter = Some(Delimiter::Byte(b',')),
            expect: &["line 3: unterminated quote"],
        },
        Bad {
            what: "not UTF-8",
            text: b"1,2\n3,\xff\n".to_vec(),
            tweak: none,
            expect: &["line 2: column 2: cannot read"],
        },
        Bad {
            what: "unknown column name",
            text: b"a,b\n1,2\n3,4\n".to_vec(),
            tweak: |o| o.columns = Some(vec![ColumnRef::Name("c".into()), ColumnRef::Index(1)]),
            expect: &["line 1: no column named `c` in the header (it has `a`, `b`)"],
        },
        Bad {
            what: "column out of range",
            text: b"# x\n1,2\n3,4\n".to_vec(),
            tweak: |o| o.columns = Some(vec![ColumnRef::Index(1), ColumnRef::Index(5)]),
            expect: &["line 2: there is no column 5: the line has 2 fields"],
        },
        Bad {
            what: "name without header",
            text: b"1,2\n3,4\n".to_vec(),
            tweak: |o| o.columns = Some(vec![ColumnRef::Name("a".into()), ColumnRef::Index(1)]),
            expect: &["line 1: column `a` is named, but the file has no header"],
        },
        Bad {
            what: "forced no header",
            text: b"a,b\n1,2\n".to_vec(),
            tweak: |o| o.header = Some(false),
            expect: &["line 1: column 1: cannot read \"a\" as a number"],
        },
        Bad {
            what: "f4 overflow",
            text: b"1,2\n3,1e39\n".to_vec(),
            tweak: |o| o.dtype = Dtype::F32,
            expect: &["line 2: column 2: \"1e39\" overflows <f4"],
        },
        Bad {
            what: "counts not exact in f4",
            text: b"1,2\n3,16777217\n".to_vec(),
            tweak: |o| {
                o.dtype = Dtype::F32;
                o.unit = Unit::Counts;
                o.counts_scale = Some(1e-8);
            },
            expect: &["line 2: column 2: count \"16777217\" is not exact in <f4"],
        },
        Bad {
            what: "ragged delimiter",
            text: b"1,2\n3;4;5\n".to_vec(),
            tweak: none,
            expect: &["lines 1–2: cannot tell the delimiter"],
        },
        Bad {
            what: "a line too long",
            text: {
                let mut t = b"1,2\n".to_vec();
                t.extend(std::iter::repeat_n(b'7', (1 << 20) + 10));
                t.extend_from_slice(b",2\n");
                t
            },
            tweak: none,
            expect: &["line 2: longer than 1048576 bytes"],
        },
        Bad {
            what: "time not a number",
            text: b"t,g\n0,1\nnow,2\n".to_vec(),
            tweak: timed,
            expect: &["line 3: column 1 (`t`): cannot read \"now\""],
        },
        Bad {
            what: "time infinite",
            text: b"t,g\n0,1\ninf,2\n".to_vec(),
            tweak: timed,
            expect: &["line 3: column 1 (`t`): time \"inf\" is not a finite number"],
        },
        Bad {
            what: "time backwards, early",
            text: regular_times(50, None, Some(20)),
            tweak: timed,
            expect: &["line 22: time 0.18 does not increase from 0.19 on line 21"],
        },
        Bad {
            what: "gap among the first steps (found once the median is known)",
            text: regular_times(40, Some(30), None),
            tweak: timed,
            expect: &[
                "line 32: time step",
                "a gap of 2.00 steps",
                "--keep-irregular",
            ],
        },
        Bad {
            what: "gap after the median (streamed)",
            text: regular_times(5000, Some(4000), None),
            tweak: timed,
            expect: &["line 4002: time step", "a gap of 2.00 steps", "(100 Hz)"],
        },
        Bad {
            what: "jitter against a given rate",
            text: b"t,g\n0,1\n0.01,2\n0.0205,3\n0.03,4\n".to_vec(),
            tweak: |o| {
                timed(o);
                o.sample_rate_hz = Some(100.0);
            },
            expect: &["line 4: time step", "off by 5.0 % of the step"],
        },
    ]
}

#[test]
fn malformed_csv_is_refused_with_the_line_number() {
    for case in bad_cases() {
        let mut o = opts(&[1.0, -1.0]);
        (case.tweak)(&mut o);
        let (r, dir) = import_text(&case.text, &o);
        let e = match r {
            Ok(_) => panic!("{}: imported", case.what),
            Err(e) => e,
        };
        assert!(matches!(e, Error::Recording { .. }), "{}: {e:?}", case.what);
        let msg = e.to_string();
        assert!(msg.contains("in.csv: "), "{}: {msg}", case.what);
        for want in case.expect {
            assert!(msg.contains(want), "{}: `{want}` not in\n{msg}", case.what);
        }
        // Nothing written: not the directory, no temporary sibling.
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["in.csv"], "{}", case.what);
    }
}

#[test]
fn inconsistent_options_are_usage_errors() {
    type Case = (&'static str, fn(&mut ImportOptions));
    let cases: [Case; 6] = [
        ("3 --rotation-hz values", |o| {
            o.rotation_hz = vec![1.0, -1.0, 2.0]
        }),
        ("1 names for 2 gyro", |o| o.names = Some(vec!["x".into()])),
        ("give --rate-hz", |o| o.sample_rate_hz = None),
        ("both the time column and a gyro column", |o| {
            o.time_column = Some(ColumnRef::Index(1));
            o.columns = Some(vec![ColumnRef::Index(1), ColumnRef::Index(2)]);
        }),
        ("selected twice", |o| {
            o.columns = Some(vec![ColumnRef::Index(2), ColumnRef::Index(2)])
        }),
        ("--keep-irregular needs --time-column", |o| {
            o.keep_irregular = true
        }),
    ];
    for (want, tweak) in cases {
        let mut o = opts(&[1.0, -1.0]);
        tweak(&mut o);
        let (r, _d) = import_text(b"1,2\n3,4\n", &o);
        let e = r.err().unwrap_or_else(|| panic!("{want}: imported"));
        assert!(matches!(e, Error::Usage(_)), "{want}: {e:?}");
        assert!(e.to_string().contains(want), "{want}: {e}");
    }
    // Manifest-level checks run before the data are read.
    let mut o = opts(&[1.0, 1.0]);
    o.pairs = vec![PairEntry {
        forward: "col1".into(),
        reverse: "col2".into(),
    }];
    let (r, _d) = import_text(b"1,2\n3,4\n", &o);
    assert!(r.unwrap_err().to_string().contains("same-direction pair"));
}

// ---- the command line --------------------------------------------------

fn spinoff(args: &[&str], dir: &Path) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn cli_imports_and_reports_bad_lines() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("idx;time;fwd;rev\n");
    for i in 0..400 {
        let t = i as f64 / 50.0;
        let phi = std::f64::consts::TAU * t;
        writeln!(text, "{i};{t};{};{}", 1e-5 * phi.cos(), 1e-5 * phi.cos()).unwrap();
    }
    std::fs::write(dir.path().join("log.csv"), &text).unwrap();
    let args = [
        "import",
        "log.csv",
        "-o",
        "rec",
        "--time-column",
        "time",
        "--columns",
        "fwd,rev",
        "--rotation-hz",
        "1,-1",
        "--phase0-deg",
        "0,-0",
        "--quantity",
        "angle",
        "--unit",
        "rad",
        "--pair",
        "fwd:rev",
        "--delimiter",
        ";",
        "--dtype",
        "f4",
        "--site-latitude-deg",
        "-36.5",
        "--site-azimuth-deg",
        "0",
    ];
    let (code, out, err) = spinoff(&args, dir.path());
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.contains("imported 400 samples × 2 gyros (fwd, rev)"),
        "{out}"
    );
    assert!(out.contains("sample_rate_hz = 50"), "{out}");
    let m = Manifest::load(&dir.path().join("rec/manifest.toml")).unwrap();
    assert_eq!(m.site.map(|s| s.latitude_deg), Some(-36.5));
    assert_eq!(m.pair.len(), 1);
    let f = NpyFile::open(&dir.path().join("rec/data.npy")).unwrap();
    assert!(matches!(f.samples().unwrap(), Samples::F32(_)));
    let (code, _, err) = spinoff(&["--quiet", "info", "rec/manifest.toml"], dir.path());
    assert_eq!(code, 0, "{err}");

    // A bad line: exit 1, the file and the line named.
    let broken = text.replacen("\n7;", "\n7;0.14;oops;", 1);
    std::fs::write(dir.path().join("bad.csv"), broken).unwrap();
    let mut bad_args = args;
    bad_args[1] = "bad.csv";
    bad_args[3] = "rec2";
    let (code, _, err) = spinoff(&bad_args, dir.path());
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("bad.csv") && err.contains("line 9:"), "{err}");
    assert!(!dir.path().join("rec2").exists());

    // Usage: a rate count that does not match the columns exits 2.
    let mut usage = args;
    usage[3] = "rec3";
    usage[9] = "1";
    let (code, _, err) = spinoff(&usage, dir.path());
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("1 --rotation-hz values for 2 gyro columns"),
        "{err}"
    );
}
