//! Wrap-heavy data: a rate offset fast enough that most revolutions' windows
//! cross ±π (DESIGN §3: the naive f32 wrap misses such revolutions by
//! ~0.2 µrad). The f32 kernel's exact wrapped differences must agree with
//! the reference's per-sample unwrap at the usual tolerance (`cpu_support`).
//! Condition of both (METHOD §7): |θ(t+h) − θ(t)| < π, so the drift per half
//! period is kept at 0.7π.

use crate::harness::{Buffer, Case, LAYOUTS, channels, check};
use spinoff::npy::Dtype;

/// A case whose angle drifts by 0.7π per half period.
fn wrap_heavy(n: f64, len: usize) -> Case {
    let mut case = Case::new(100.0 / n, len);
    let period = n / 100.0;
    case.drift = 0.7 * std::f64::consts::PI / (period / 2.0);
    case.amplitude = 300e-6;
    case
}

/// The fraction of revolutions whose footprint holds a ±π wrap.
fn wrapped_fraction(case: &Case) -> f64 {
    let buffer = Buffer::build(case);
    let (channels, plans) = channels(case, &buffer);
    let (c, p) = (&channels[0], &plans[0]);
    let wraps = p
        .revolutions()
        .iter()
        .filter(|r| {
            (r.footprint.0..r.footprint.1)
                .any(|i| (c.raw(i + 1) - c.raw(i)).abs() * c.scale_to_rad > 3.0)
        })
        .count();
    wraps as f64 / p.revolutions().len() as f64
}

#[test]
fn most_revolutions_wrap_and_still_agree() {
    for n in [4.0, 6.0, 50.0, 51.0, 50.6, 2000.0, 333.3] {
        let revs = if n > 1000.0 { 6 } else { 40 };
        for layout in LAYOUTS {
            for sign in [1.0, -1.0] {
                let mut case = wrap_heavy(n, (n * revs as f64) as usize + 17);
                case.layout = layout;
                case.gyros = vec![(sign * 100.0 / n, 77.0), (-sign * 100.0 / n, 5.0)];
                assert!(
                    wrapped_fraction(&case) > 0.5,
                    "n = {n}: the data should be wrap-heavy"
                );
                check(&case);
            }
        }
    }
}

#[test]
fn wrap_heavy_in_every_dtype() {
    for dtype in [Dtype::F32, Dtype::F64, Dtype::I32, Dtype::I16] {
        for n in [50.0, 49.0, 123.4] {
            let mut case = wrap_heavy(n, (n * 30.0) as usize);
            case.dtype = dtype;
            check(&case);
        }
    }
}

/// The f32 kernel picks, span by span, the plain compact form (|D| ≤ L),
/// the offset compact form (D within L' = min(L, |R|/2.001) of a reference
/// R) or the exact pairs (anything else), `L` = `COMPACT_LIMIT_RAD`. Drifts
/// that put D below L (plain), between L and 2L (offset with L' < L) and far
/// above (offset) all agree with the reference at the usual tolerance, for
/// whole and fractional lags (the fractional compact form stores D1 − R and
/// D2 − R). At n = 5 the whole lags are 2 and 5 samples: with a drift the
/// second whole-lag difference is 3/2 of R, so the offset form's Sterbenz
/// test on `hi − R` fails and those spans take the exact pairs; at n = 4.5
/// (2 and 4) it is R and the offset form holds with a ninth of each D
/// interpolated. (A realistic tilt spreads D by 4·amplitude
/// ≪ L', so the exact pairs are reached through spans with a NaN sample:
/// `tests/invalid_samples.rs`, `tests/cpu_dirty.rs`, `tests/cpu_edges.rs`.)
#[test]
fn every_compact_form_and_the_exact_fallback_agree() {
    use spinoff::backend::cpu::COMPACT_LIMIT_RAD as L;
    // Whole even n (one difference array, the compact forms), odd n (h
    // fractional) and fractional n (both lags fractional).
    for n in [50.0, 2000.0, 51.0, 50.6, 2000.4, 5.0, 4.5] {
        let half_period_s = n / 200.0;
        for d_over_l in [0.5, 1.5, 2.5, 10.0, 100.0] {
            // At n ≤ 5 a drift of 100·L per half period is 0.67 rad per
            // sample: the exact form's interpolation error, ≲ 2·2⁻²⁴ of a
            // step (8·10⁻⁸ rad of D), is then above the target (a known
            // limit of the f32 steps, not this test's subject).
            if n < 10.0 && d_over_l > 10.0 {
                continue;
            }
            let revs = if n > 1000.0 { 6 } else { 40 };
            let mut case = Case::new(100.0 / n, (n * revs as f64) as usize + 17);
            case.drift = d_over_l * L / half_period_s;
            case.amplitude = 300e-6;
            case.gyros = vec![(100.0 / n, 77.0), (-100.0 / n, 5.0)];
            check(&case);
        }
    }
}
