//! Seeded property tests: random plans (whole, odd and fractional n, either
//! direction, any phase), lengths, layouts, dtypes, quantities, offsets and
//! drifts, each compared with the reference (tolerances: `cpu_support`).
//! Cases: `PROPTEST_CASES` (default 48); the seed is proptest's, fixed here
//! for reproducibility (RustFFT's `RNG_SEED`).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::harness::{Case, DTYPES, LAYOUTS, QUANTITIES, check};

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48)
}

#[test]
fn random_recordings_agree_with_the_reference() {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(
        RngAlgorithm::ChaCha,
        &crate::harness::SEED.to_le_bytes().repeat(4),
    );
    let mut runner = TestRunner::new_with_rng(config, rng);
    let strategy = (
        prop_oneof![
            (2usize..100).prop_map(|h| 2.0 * h as f64),
            (2usize..100).prop_map(|h| 2.0 * h as f64 + 1.0),
            4.0f64..300.0,
        ],
        1.5f64..6.0,
        0.0f64..360.0,
        any::<bool>(),
        (0usize..4, 0usize..2, 0usize..3, any::<bool>()),
        (0usize..5, 1usize..4, -0.5f64..0.5, any::<u64>()),
    );
    runner
        .run(
            &strategy,
            |(
                n,
                revs,
                phase,
                reverse,
                (dtype, layout, quantity, wrap),
                (offset, gyros, drift, seed),
            )| {
                let f = if reverse { -100.0 / n } else { 100.0 / n };
                let mut case = Case::new(f, (n * revs) as usize + 5);
                case.dtype = DTYPES[dtype];
                case.layout = LAYOUTS[layout];
                case.quantity = QUANTITIES[quantity];
                case.wrap = wrap && quantity == 0;
                case.start_offset = offset;
                case.gyros = (0..gyros)
                    .map(|k| (if k % 2 == 0 { f } else { -f }, phase + 45.0 * k as f64))
                    .collect();
                case.drift = drift;
                case.seed = seed;
                check(&case);
                Ok(())
            },
        )
        .unwrap();
}
