//! The device check's large run (benches/gpu_device_check.sh): generates a
//! recording of `SPINOFF_DEVICE_GIB` GiB (default 8; f32 wrapped angle, 16
//! gyros, gyro-major) on the machine, maps it, checks the GPU against the
//! reference on one gyro, and times the GPU (kernel-only, end-to-end, upload)
//! beside the cpu backend. Ignored by default: it needs a real GPU and disk.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use crate::harness;
use rayon::prelude::*;
use spinoff::backend::gpu::GpuBackend;
use spinoff::backend::{Backend, CpuBackend, ReferenceBackend};
use spinoff::progress::Progress;
use spinoff::recording::Recording;

const GYROS: usize = 16;
const FS: f64 = 1000.0;

fn generate(dir: &std::path::Path, samples: usize) -> PathBuf {
    let data = dir.join("large.npy");
    let header = spinoff::npy::header_bytes("'<f4'", &[GYROS, samples]);
    let total = header.len() as u64 + (GYROS * samples * 4) as u64;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(&data)
        .expect("create the recording");
    file.set_len(total).expect("size the recording");
    // SAFETY: the file was just created by this process and nothing else
    // writes it while it is mapped.
    let mut map = unsafe { memmap2::MmapMut::map_mut(&file) }.expect("map the recording");
    map[..header.len()].copy_from_slice(&header);
    let body: &mut [f32] = bytemuck::cast_slice_mut(&mut map[header.len()..]);
    body.par_chunks_mut(1 << 20)
        .enumerate()
        .for_each(|(c, out)| {
            for (k, v) in out.iter_mut().enumerate() {
                let flat = c * (1 << 20) + k;
                let (g, i) = (flat / samples, flat % samples);
                let hz = if g % 2 == 0 { 2.0 } else { -1.7 };
                let t = i as f64 / FS;
                let phi = std::f64::consts::TAU * hz * t + g as f64;
                let theta = 0.22 * t + 1e-4 * phi.cos() - 6e-5 * phi.sin()
                    + 1e-6 * ((i * 7919 % 1000) as f64 / 1000.0);
                *v = (theta - std::f64::consts::TAU * (theta / std::f64::consts::TAU + 0.5).floor())
                    as f32;
            }
        });
    map.flush().expect("flush the recording");
    let mut manifest = std::fs::File::create(dir.join("manifest.toml")).expect("manifest");
    let mut text = String::from(
        "data = \"large.npy\"\nlayout = \"gyro-major\"\nsample_rate_hz = 1000.0\nquantity = \"angle\"\nunit = \"rad\"\nwrap = true\n",
    );
    for g in 0..GYROS {
        let hz = if g % 2 == 0 { 2.0 } else { -1.7 };
        text += &format!(
            "\n[[gyro]]\nname = \"g{g}\"\nrotation_hz = {hz}\nphase0_deg = {}\n",
            (g as f64).to_degrees()
        );
    }
    manifest.write_all(text.as_bytes()).expect("write manifest");
    dir.join("manifest.toml")
}

#[test]
#[ignore = "needs a real GPU and ≥ 8 GiB: run by benches/gpu_device_check.sh on a device machine"]
fn large_recording_bench() {
    let gib: f64 = std::env::var("SPINOFF_DEVICE_GIB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8.0);
    let samples = ((gib * (1u64 << 30) as f64) / (GYROS * 4) as f64) as usize;
    let dir = match std::env::var("SPINOFF_DEVICE_DIR") {
        Ok(d) => PathBuf::from(d),
        Err(_) => std::env::temp_dir().join("spinoff-device-check"),
    };
    std::fs::create_dir_all(&dir).expect("output folder");
    let t = Instant::now();
    let manifest = generate(&dir, samples);
    let gen_s = t.elapsed().as_secs_f64();

    let recording = Recording::open(&manifest).expect("open the recording");
    let plans = spinoff::process::plan_recording(&recording).expect("plans");
    let channels: Vec<_> = (0..GYROS)
        .map(|g| recording.channel(g).expect("channel"))
        .collect();
    let bytes: u64 = channels.iter().map(|c| c.bytes()).sum();
    // Page the file in once so every timing below reads the page cache.
    let t = Instant::now();
    let touched: f64 = recording
        .npy
        .data_bytes()
        .par_chunks(1 << 20)
        .map(|c| c[0] as f64)
        .sum();
    let cache_s = t.elapsed().as_secs_f64();
    assert!(touched >= 0.0);

    let gpu = GpuBackend::new().expect("a GPU adapter");
    eprintln!("adapter: {}", gpu.adapter());

    // Agreement on the large recording: gyros 0 and 1 against the
    // reference, in the shared harness's terms (every µrad column within
    // 0.01 µrad; the case describes the data for the rate offset's floor).
    let described = harness::Case {
        drift: 0.22,
        amplitude: 1e-4,
        ..harness::Case::new(2.0, samples)
    };
    let mut compared = 0;
    for g in 0..2 {
        let want = ReferenceBackend::new()
            .revolution_stats(&channels[g], &plans[g])
            .expect("reference");
        let got = gpu.revolution_stats(&channels[g], &plans[g]).expect("gpu");
        compared += harness::compare(&described, &plans[g], &want, &got, &format!("gyro {g}"));
    }
    assert!(compared > 0, "no revolution compared");

    let times = spinoff::backend::gpu::bench_gpu(&channels, &plans).expect("gpu bench");
    let t = Instant::now();
    CpuBackend::new()
        .all_revolution_stats(&channels, &plans, &Progress::hidden())
        .expect("cpu");
    let cpu_s = t.elapsed().as_secs_f64();

    let gbs = |s: f64| bytes as f64 / s / 1e9;
    println!(
        "\n== gpu device check: {:.2} GiB f32, {GYROS} gyros, adapter {}",
        bytes as f64 / (1u64 << 30) as f64,
        times.adapter
    );
    println!("| what                         | seconds | GB/s of input |");
    println!("|------------------------------|---------|---------------|");
    println!("| generate (16 cores)          | {gen_s:7.2} |               |");
    println!(
        "| page in (16 cores)           | {cache_s:7.2} | {:13.2} |",
        gbs(cache_s)
    );
    println!(
        "| gpu kernel only (resident)   | {:7.3} | {:13.2} |",
        times.kernel_s,
        gbs(times.kernel_s)
    );
    println!(
        "| gpu upload only              | {:7.3} | {:13.2} |",
        times.upload_s, times.upload_gb_per_s
    );
    println!(
        "| gpu end-to-end from mmap     | {:7.3} | {:13.2} |",
        times.end_to_end_s,
        gbs(times.end_to_end_s)
    );
    println!(
        "| cpu backend                  | {cpu_s:7.3} | {:13.2} |",
        gbs(cpu_s)
    );
    println!("| gpu vs reference              | {compared} revolutions within 0.01 µrad |  |");
    if std::env::var("SPINOFF_DEVICE_KEEP").is_err() {
        let _ = std::fs::remove_file(dir.join("large.npy"));
    }
}
