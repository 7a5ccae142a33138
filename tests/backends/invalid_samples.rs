//! A NaN or infinite sample invalidates only the revolutions whose footprint
//! touches it; every other revolution is unchanged.

use spinoff::backend::{Backend, ReferenceBackend};
use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::npy::Samples;
use spinoff::plan::Plan;
use spinoff::recording::Channel;
use spinoff::solve::gyro_rows;

#[test]
fn nan_invalidates_only_the_revolutions_that_read_it() {
    let fs = 100.0;
    for quantity in [Quantity::Angle, Quantity::Rate, Quantity::DeltaAngle] {
        for &(rate, wrap) in &[(2.0, false), (2.0, true), (-4.0, false), (0.3, true)] {
            let wrap = wrap && quantity == Quantity::Angle;
            let len = 4000;
            let clean: Vec<f64> = (0..len)
                .map(|i| {
                    let t = i as f64 / fs;
                    let phi = std::f64::consts::TAU * rate * t;
                    let theta = 3.0 + 0.9 * t + 4e-5 * phi.cos() - 2e-5 * phi.sin();
                    let v = match quantity {
                        Quantity::Angle => theta,
                        Quantity::Rate => {
                            0.9 - 4e-5
                                * std::f64::consts::TAU
                                * rate
                                * (phi.sin() + 0.5 * phi.cos())
                        }
                        Quantity::DeltaAngle => 0.009 + 1e-7 * phi.cos(),
                    };
                    if wrap {
                        (v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                            - std::f64::consts::PI
                    } else {
                        v
                    }
                })
                .collect();
            let g = GyroEntry {
                name: "g".into(),
                rotation_hz: rate,
                phase0_deg: 30.0,
            };
            let plan = Plan::new(&g, fs, len, quantity).unwrap();
            let stats = |data: &[f64]| {
                let ch = Channel::contiguous(Samples::F64(data), quantity, 1.0, wrap);
                let st = ReferenceBackend::new()
                    .revolution_stats(&ch, &plan)
                    .unwrap();
                (gyro_rows(0, &plan, &st, None), st)
            };
            let (base, _) = stats(&clean);
            for (bad_at, bad) in [
                (1234usize, f64::NAN),
                (2999, f64::INFINITY),
                (0, f64::NEG_INFINITY),
            ] {
                let mut dirty = clean.clone();
                dirty[bad_at] = bad;
                let (rows, st) = stats(&dirty);
                let ctx = format!("{quantity:?} rate {rate} wrap {wrap}, {bad} at {bad_at}");
                let mut hit = 0;
                for ((r, b), (s, rev)) in rows
                    .iter()
                    .zip(&base)
                    .zip(st.iter().zip(plan.revolutions()))
                {
                    let touches = (rev.footprint.0..=rev.footprint.1).contains(&bad_at);
                    assert_eq!(s.invalid, u64::from(touches), "{ctx}: rev {}", rev.index);
                    if touches {
                        hit += 1;
                        assert!(
                            !r.valid && r.tilt_z_urad.is_nan() && r.rate_offset_deg_h.is_nan(),
                            "{ctx}"
                        );
                    } else {
                        assert_eq!(r.valid, b.valid, "{ctx}");
                        if b.valid {
                            // Bit-identical is too strict for rate/delta input: past
                            // the bad sample the rebuilt θ is shifted by the skipped
                            // increment, a constant that cancels up to rounding of
                            // ~16 ulps of max|θ| (≤ 40 rad here): 1.4·10⁻⁷ µrad.
                            let tol = 16.0 * f64::EPSILON * 40.0 * 1e6;
                            assert!(
                                (r.tilt_z_urad - b.tilt_z_urad).abs() < tol,
                                "{ctx}: rev {}",
                                rev.index
                            );
                            assert!(
                                (r.tilt_x_urad - b.tilt_x_urad).abs() < tol,
                                "{ctx}: rev {}",
                                rev.index
                            );
                            assert!(
                                (r.rate_offset_deg_h - b.rate_offset_deg_h).abs()
                                    < 1e-9 * b.rate_offset_deg_h.abs().max(1.0)
                            );
                        }
                    }
                }
                assert!((1..=3).contains(&hit), "{ctx}: {hit} revolutions hit");
            }
        }
    }
}
