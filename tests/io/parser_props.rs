//! Property tests of the `.npy` header parser and the manifest parser (the
//! same parsers `fuzz/` fuzzes), bounded for CI: `PROPTEST_CASES` cases per
//! property (default 256), seeded by proptest's default (deterministic per
//! failure-persistence file; none is kept). Then files that change under a
//! reader: truncated before open, read instead of mapped, replaced by a
//! rename while mapped.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::Config;
use spinoff::manifest::{GyroEntry, Layout, Manifest, PairEntry, Quantity, Site, Unit};
use spinoff::npy::{Dtype, NpyFile, Samples, header_bytes, parse_header, write_array};

fn config() -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(256);
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

const DTYPES: [Dtype; 4] = [Dtype::F32, Dtype::F64, Dtype::I32, Dtype::I16];

/// A shape whose byte size does not overflow: mostly 1–3 small dimensions,
/// sometimes large ones, sometimes thousands of 1s (a header past 64 KiB,
/// which needs version 2).
fn shape() -> impl Strategy<Value = Vec<usize>> {
    prop_oneof![
        8 => prop::collection::vec(0usize..100_000, 0..4),
        2 => prop::collection::vec(0usize..(1 << 20), 1..3),
        1 => (0usize..usize::MAX >> 4).prop_map(|d| vec![d]),
        1 => (22_000usize..23_000).prop_map(|n| vec![1; n]),
    ]
}

/// `header_bytes`' dict re-wrapped as version `major`.0 (1, 2 or 3), padded
/// so the data start at a multiple of 64 as numpy writes them.
fn with_version(v1: &[u8], major: u8) -> Vec<u8> {
    let prefix_in = if v1[6] == 1 { 10 } else { 12 };
    let dict = std::str::from_utf8(&v1[prefix_in..]).unwrap().trim_end();
    let prefix = if major == 1 { 10 } else { 12 };
    let unpadded = prefix + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let mut text = dict.to_string();
    text.extend(std::iter::repeat_n(' ', pad));
    text.push('\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[major, 0]);
    if major == 1 {
        out.extend_from_slice(&(text.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(text.as_bytes());
    out
}

/// Overwrites, inserts or deletes a few bytes, or truncates.
fn mutate(mut bytes: Vec<u8>, edits: &[(u8, usize, u8)]) -> Vec<u8> {
    for &(kind, at, byte) in edits {
        if bytes.is_empty() {
            break;
        }
        let i = at % bytes.len();
        match kind % 4 {
            0 => bytes[i] = byte,
            1 => bytes.insert(i, byte),
            2 => {
                bytes.remove(i);
            }
            _ => bytes.truncate(i),
        }
    }
    bytes
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn header_parser_never_panics_on_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = parse_header(Path::new("p.npy"), &bytes);
    }

    #[test]
    fn header_parser_never_panics_on_magic_prefixed_text(
        major in 0u8..5,
        len in any::<u16>(),
        text in "[{}()'\":, a-z_<>0-9TrueFals\\[\\]L\n\t]{0,200}",
    ) {
        let mut bytes = b"\x93NUMPY".to_vec();
        bytes.extend_from_slice(&[major, 0]);
        bytes.extend_from_slice(&len.to_le_bytes());
        if major >= 2 {
            bytes.extend_from_slice(&[0, 0]);
        }
        bytes.extend_from_slice(text.as_bytes());
        let _ = parse_header(Path::new("p.npy"), &bytes);
    }

    #[test]
    fn valid_headers_round_trip(
        shape in shape(),
        dtype in prop::sample::select(&DTYPES[..]),
        major in 1u8..4,
        trailing in prop::collection::vec(any::<u8>(), 0..16),
    ) {
        let v1 = header_bytes(&format!("'{}'", dtype.descr()), &shape);
        // header_bytes promises a 64-byte-aligned data offset, whatever
        // version it has to use.
        prop_assert_eq!(v1.len() % 64, 0, "header_bytes length {}", v1.len());
        let mut bytes = if major == 1 && v1[6] == 1 { v1.clone() } else { with_version(&v1, major.max(v1[6])) };
        let header_len = bytes.len();
        bytes.extend_from_slice(&trailing);
        let h = parse_header(Path::new("p.npy"), &bytes).unwrap();
        prop_assert_eq!(&h.shape, &shape);
        prop_assert_eq!(h.dtype, dtype);
        prop_assert!(!h.fortran_order);
        prop_assert_eq!(h.data_offset, header_len);
        prop_assert_eq!(h.data_offset % 64, 0);
        prop_assert_eq!(
            h.data_len(),
            Some(shape.iter().fold(dtype.size() as u64, |a, &d| a * d as u64))
        );
    }

    #[test]
    fn mutated_headers_give_ok_or_err(
        shape in prop::collection::vec(0usize..1000, 0..3),
        dtype in prop::sample::select(&DTYPES[..]),
        edits in prop::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..6),
    ) {
        let bytes = mutate(header_bytes(&format!("'{}'", dtype.descr()), &shape), &edits);
        if let Ok(h) = parse_header(Path::new("p.npy"), &bytes) {
            prop_assert!(h.data_offset <= bytes.len());
            prop_assert!(h.data_len().is_some());
        }
    }

    #[test]
    fn manifest_parser_never_panics_on_text(text in "\\PC{0,300}") {
        let _ = Manifest::parse(Path::new("p.toml"), &text);
    }

    #[test]
    fn manifest_parser_never_panics_on_toml_like_text(
        text in "(data|layout|sample_rate_hz|quantity|unit|wrap|counts_scale|timestamps|\\[site\\]|\\[\\[gyro\\]\\]|\\[\\[pair\\]\\]|name|rotation_hz|phase0_deg|forward|reverse|latitude_deg| = |\"|'|[0-9.e+-]{1,8}|true|nan|inf|\n|\\[|\\]|\\{|\\}|,){0,60}",
    ) {
        let _ = Manifest::parse(Path::new("p.toml"), &text);
    }

    #[test]
    fn valid_manifests_round_trip(m in manifest()) {
        m.validate(Path::new("p.toml")).unwrap();
        let text = m.to_toml();
        let again = Manifest::parse(Path::new("p.toml"), &text)
            .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(again, m);
    }

    #[test]
    fn mutated_manifests_give_ok_or_err(
        m in manifest(),
        edits in prop::collection::vec((any::<u8>(), any::<usize>(), 32u8..127), 1..6),
    ) {
        let bytes = mutate(m.to_toml().into_bytes(), &edits);
        if let Ok(text) = std::str::from_utf8(&bytes)
            && let Ok(m2) = Manifest::parse(Path::new("p.toml"), text)
        {
            let again = Manifest::parse(Path::new("p.toml"), &m2.to_toml()).unwrap();
            prop_assert_eq!(again, m2);
        }
    }
}

/// A finite, non-zero f64 of any magnitude, or a "typical" one.
fn rate() -> impl Strategy<Value = f64> {
    prop_oneof![
        (-20.0f64..20.0).prop_filter("non-zero", |r| *r != 0.0),
        any::<f64>().prop_filter("finite, non-zero", |r| r.is_finite() && *r != 0.0),
    ]
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -720.0f64..720.0,
        any::<f64>().prop_filter("finite", |x| x.is_finite())
    ]
}

fn positive() -> impl Strategy<Value = f64> {
    prop_oneof![
        1e-3f64..1e6,
        any::<f64>().prop_filter("positive", |x| x.is_finite() && *x > 0.0)
    ]
}

/// A valid manifest: any unit/quantity combination the validator allows,
/// unique names of any text, pairs of equal and opposite rates.
fn manifest() -> impl Strategy<Value = Manifest> {
    let gyros = prop::collection::vec(("\\PC{1,12}", rate(), finite()), 1..6);
    (
        "[a-zA-Z0-9_./ -]{1,20}\\.npy",
        prop::bool::ANY,
        positive(),
        prop::sample::select(vec![Quantity::Angle, Quantity::Rate, Quantity::DeltaAngle]),
        prop::sample::select(vec![Unit::Rad, Unit::Deg, Unit::Urad, Unit::Counts]),
        positive(),
        prop::bool::ANY,
        prop::option::of((-90.0f64..=90.0, finite())),
        gyros,
        prop::option::of(("[a-z0-9_.]{1,10}\\.npy", prop::option::of(positive()))),
        prop::bool::ANY,
    )
        .prop_map(
            |(data, gyro_major, fs, quantity, unit, scale, wrap, site, gyros, timestamps, pair)| {
                let mut gyro: Vec<GyroEntry> = Vec::new();
                for (i, (name, rotation_hz, phase0_deg)) in gyros.into_iter().enumerate() {
                    let name = if gyro.iter().any(|g| g.name == name) {
                        format!("{name}#{i}")
                    } else {
                        name
                    };
                    gyro.push(GyroEntry {
                        name,
                        rotation_hz,
                        phase0_deg,
                    });
                }
                let mut pairs = Vec::new();
                if pair && gyro.len() >= 2 {
                    // Make gyro 1 the reverse of gyro 0.
                    gyro[0].rotation_hz = gyro[0].rotation_hz.abs();
                    gyro[1].rotation_hz = -gyro[0].rotation_hz;
                    pairs.push(PairEntry {
                        forward: gyro[0].name.clone(),
                        reverse: gyro[1].name.clone(),
                    });
                }
                let (timestamps, timestamp_tolerance_s) = match timestamps {
                    Some((t, tol)) => (Some(t.into()), tol),
                    None => (None, None),
                };
                Manifest {
                    data: data.into(),
                    layout: if gyro_major {
                        Layout::GyroMajor
                    } else {
                        Layout::SampleMajor
                    },
                    timestamps,
                    timestamp_tolerance_s,
                    sample_rate_hz: fs,
                    quantity,
                    unit,
                    counts_scale: (unit == Unit::Counts).then_some(scale),
                    wrap: wrap && quantity == Quantity::Angle,
                    site: site.map(|(latitude_deg, azimuth_deg)| Site {
                        latitude_deg,
                        azimuth_deg,
                    }),
                    gyro,
                    pair: pairs,
                }
            },
        )
}

// ---- files that change under a reader ----------------------------------

fn write_f32(path: &Path, shape: [usize; 2], first: f32) {
    let data: Vec<f32> = (0..shape[0] * shape[1]).map(|i| first + i as f32).collect();
    let mut f = std::fs::File::create(path).unwrap();
    write_array(&mut f, Dtype::F32, &shape, bytemuck::cast_slice(&data)).unwrap();
}

fn first_values(f: &NpyFile) -> Vec<f32> {
    match f.samples().unwrap() {
        Samples::F32(s) => s.iter().take(4).copied().collect(),
        other => panic!("dtype {:?}", other.dtype()),
    }
}

#[test]
fn a_file_truncated_before_open_is_refused_at_every_length() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.npy");
    write_f32(&good, [3, 5], 1.0);
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.npy");
    for len in 0..bytes.len() {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        for f in [NpyFile::open(&cut), NpyFile::open_read(&cut)] {
            let e = f.expect_err("a truncated file opened");
            let msg = e.to_string();
            assert!(msg.contains("cut.npy"), "{len}: {msg}");
        }
    }
    // One byte too many is as wrong as one too few.
    let mut long = bytes.clone();
    long.push(0);
    std::fs::write(&cut, &long).unwrap();
    assert!(NpyFile::open(&cut).is_err());
    assert!(NpyFile::open_read(&cut).is_err());
}

#[test]
fn reading_instead_of_mapping_gives_the_same_samples() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.npy");
    for (dtype, shape) in [
        (Dtype::F64, [2, 7]),
        (Dtype::I16, [3, 3]),
        (Dtype::F32, [1, 5]),
    ] {
        let n = shape[0] * shape[1];
        let bytes: Vec<u8> = (0..n * dtype.size())
            .map(|i| (i * 37 % 251) as u8)
            .collect();
        let mut f = std::fs::File::create(&p).unwrap();
        write_array(&mut f, dtype, &shape, &bytes).unwrap();
        drop(f);
        let (mapped, read) = (NpyFile::open(&p).unwrap(), NpyFile::open_read(&p).unwrap());
        assert!(!read.is_mapped());
        assert_eq!(mapped.header(), read.header());
        assert_eq!(mapped.data_bytes(), read.data_bytes());
        let (a, b) = (mapped.samples().unwrap(), read.samples().unwrap());
        assert_eq!(a.len(), n);
        for i in 0..n {
            assert_eq!(a.get_f64(i).to_bits(), b.get_f64(i).to_bits());
        }
    }
}

/// Writing a new file and renaming it over the old name (what spinoff's
/// writers do) leaves an open mapping valid: it holds the old inode.
#[cfg(target_os = "linux")]
#[test]
fn a_file_replaced_by_rename_keeps_the_open_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rec.npy");
    write_f32(&p, [2, 1000], 1.0);
    let old = NpyFile::open(&p).unwrap();
    assert!(old.is_mapped() || spinoff::npy::read_instead_of_map());
    let next = dir.path().join("rec.npy.new");
    // Smaller than the old file: had the old one been truncated in place,
    // reading its tail would raise SIGBUS.
    write_f32(&next, [2, 10], 500.0);
    std::fs::rename(&next, &p).unwrap();
    assert_eq!(first_values(&old), [1.0, 2.0, 3.0, 4.0]);
    match old.samples().unwrap() {
        Samples::F32(s) => {
            assert_eq!(s.len(), 2000);
            assert_eq!(s[1999], 2000.0);
        }
        _ => unreachable!(),
    }
    let new = NpyFile::open(&p).unwrap();
    assert_eq!(new.header().shape, [2, 10]);
    assert_eq!(first_values(&new), [500.0, 501.0, 502.0, 503.0]);
}
