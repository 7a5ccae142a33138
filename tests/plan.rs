//! Revolution boundaries, partial revolutions and pick instants (DESIGN §1).

use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::plan::{Lag, Plan, PlanError};

fn gyro(rotation_hz: f64, phase0_deg: f64) -> GyroEntry {
    GyroEntry {
        name: "g".into(),
        rotation_hz,
        phase0_deg,
    }
}

#[test]
fn revolutions_tile_the_window_starts() {
    for &(f, phase0) in &[
        (2.0, 0.0),
        (2.0, 90.0),
        (-2.0, 90.0),
        (4.0, 10.0),
        (0.3, 200.0),
        (-0.7, -33.0),
    ] {
        let fs = 100.0;
        let len = 2345;
        let p = Plan::new(&gyro(f, phase0), fs, len, Quantity::Angle).unwrap();
        let n = p.samples_per_revolution;
        let last = p.last_window_start.unwrap();
        assert_eq!(last, len - 1 - p.full.reach());
        // Contiguous, ordered, starting at 0; every complete one holds n or n+1 starts.
        assert_eq!(p.revolutions[0].start, 0);
        for w in p.revolutions.windows(2) {
            assert_eq!(w[0].end, w[1].start);
            assert_eq!(w[0].index + 1, w[1].index);
        }
        for r in &p.revolutions {
            assert!(r.end <= last + 1);
            if r.complete {
                let k = (r.end - r.start) as f64;
                assert!(k == n.floor() || k == n.ceil(), "{k} starts for n = {n}");
            }
            // The phase at the first start of revolution k ≥ 0 lies in [0, 2π) (signed).
            if r.index >= 0 {
                let phi = p.phase_rad(r, r.start);
                assert!(
                    phi.abs() < std::f64::consts::TAU / n * 1.000001 + 1e-12,
                    "phase {phi}"
                );
            }
        }
        // Leading partial exactly when the first phase-0 instant is after sample 0.
        assert_eq!(p.revolutions[0].index == -1, p.first_phase_zero > 0.0);
        // Phase zero: φ0 + ωr·p0/fs ≡ 0 (mod 2π).
        let phase = phase0.to_radians() + p.omega_r() * p.first_phase_zero / fs;
        let r = phase.rem_euclid(std::f64::consts::TAU);
        assert!(
            r < 1e-9 || std::f64::consts::TAU - r < 1e-9,
            "phase at p0: {phase}"
        );
        // Every revolution before the last is complete, the last may be a partial one.
        let complete: Vec<bool> = p
            .revolutions
            .iter()
            .filter(|r| r.index >= 0)
            .map(|r| r.complete)
            .collect();
        assert!(complete.windows(2).all(|w| w[0] || !w[1]));
    }
}

#[test]
fn picks_fall_at_quarter_phases_for_both_directions() {
    let fs = 100.0;
    for &f in &[1.0, -1.0, 4.0, -4.0] {
        let p = Plan::new(&gyro(f, 0.0), fs, 2000, Quantity::Angle).unwrap();
        let rev = p.revolutions.iter().find(|r| r.index == 1).unwrap();
        for (q, pick) in rev.picks.iter().enumerate() {
            let pick = pick.expect("interior revolution has all picks");
            let x = pick.sample as f64 + pick.frac;
            let phi = p.phase_rad(rev, 0) + p.omega_r() * x / fs;
            // The revolution's own phase at the pick is q·π/2 (mod 2π).
            let target = q as f64 * std::f64::consts::FRAC_PI_2;
            let d = (phi - target).rem_euclid(std::f64::consts::TAU);
            assert!(
                d < 1e-9 || std::f64::consts::TAU - d < 1e-9,
                "rate {f} pick {q}: phase {phi}"
            );
        }
    }
}

#[test]
fn lags_and_refusals() {
    assert_eq!(
        Lag::new(100.0 / 0.1),
        Lag {
            whole: 1000,
            frac: 0.0
        }
    );
    let l = Lag::new(12.5);
    assert_eq!((l.whole, l.frac), (12, 0.5));
    assert_eq!(l.reach(), 14);
    let w = l.cubic_weights();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert!(matches!(
        Plan::new(&gyro(30.0, 0.0), 100.0, 1000, Quantity::Angle),
        Err(PlanError::TooFast { .. })
    ));
    assert_eq!(
        Plan::new(&gyro(0.0, 0.0), 100.0, 1000, Quantity::Angle),
        Err(PlanError::BadRate)
    );
    // Shorter than one stencil: no revolutions at all.
    let p = Plan::new(&gyro(1.0, 0.0), 100.0, 50, Quantity::Angle).unwrap();
    assert!(p.revolutions.is_empty());
    assert_eq!(p.complete_revolutions(), 0);
}
