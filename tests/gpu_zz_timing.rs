use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::npy::Samples;
use spinoff::plan::Plan;
use spinoff::recording::Channel;
#[test]
fn timing() {
    let n = 16usize << 20;
    for hz in [2.0, 1.7] {
        let data: Vec<f32> = (0..n).map(|i| ((i as f64 * 0.001).sin() * 3.0) as f32).collect();
        let ch = Channel::contiguous(Samples::F32(&data), Quantity::Angle, 1.0, true);
        let g = GyroEntry { name: "g".into(), rotation_hz: hz, phase0_deg: 0.0 };
        let plan = Plan::new(&g, 100.0, n, Quantity::Angle).unwrap();
        let t = std::time::Instant::now();
        let r = spinoff::gpu::bench_gpu(&[ch], &[plan.clone()]).unwrap();
        eprintln!("hz {hz}: {:?} total {:.2}s", r, t.elapsed().as_secs_f64());
        let t = std::time::Instant::now();
        use spinoff::backend::Backend;
        spinoff::backend::ReferenceBackend::new().revolution_stats(&ch, &plan).unwrap();
        eprintln!("reference {:.2}s", t.elapsed().as_secs_f64());
    }
}
