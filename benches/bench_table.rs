//! `cargo bench --bench bench_table -- [gyros=64] [samples=4194304] [rotation_hz=2]
//! [layout=gyro-major|sample-major] [dtype=f4|f8|i4|i2] [runs=5] [numpy] [json] [no-reference]`:
//! the `spinoff bench` report (src/bench.rs) without the CLI, for CI and for
//! machines where only cargo is at hand.

use spinoff::backend::BackendKind;
use spinoff::bench::{BenchOptions, run_bench};
use spinoff::manifest::Layout;
use spinoff::npy::Dtype;

fn main() {
    let mut o = BenchOptions::default();
    for arg in std::env::args().skip(1) {
        let (k, v) = arg.split_once('=').unwrap_or((arg.as_str(), ""));
        match k {
            "gyros" => o.gyros = v.parse().expect("gyros"),
            "samples" => o.samples = v.parse().expect("samples"),
            "rotation_hz" => o.rotation_hz = v.parse().expect("rotation_hz"),
            "runs" => o.runs = v.parse().expect("runs"),
            "layout" => {
                o.layout = match v {
                    "sample-major" => Layout::SampleMajor,
                    _ => Layout::GyroMajor,
                }
            }
            "dtype" => o.dtype = Dtype::from_descr(&format!("<{v}")).expect("dtype f4|f8|i4|i2"),
            "numpy" => o.vs_numpy = true,
            "json" => o.json = true,
            "no-reference" => o.backends = vec![BackendKind::Cpu],
            "input" => o.input = Some(v.into()),
            _ => {} // cargo's own `--bench`
        }
    }
    match run_bench(&o) {
        Ok(r) if o.json => println!("{}", serde_json::to_string_pretty(&r).expect("json")),
        Ok(r) => println!("{r}"),
        Err(e) => {
            eprintln!("bench: {e}");
            std::process::exit(1);
        }
    }
}
