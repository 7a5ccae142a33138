//! Revolution boundaries, partial revolutions and pick instants (DESIGN §1).

use spinoff::manifest::{GyroEntry, Quantity};
use spinoff::plan::{Lag, Pick, Plan, PlanError, Revolution};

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
        let n = p.samples_per_revolution();
        let last = p.last_window_start().unwrap();
        assert_eq!(last, len - 1 - p.full().reach());
        // Contiguous, ordered, starting at 0; every complete one holds n or n+1 starts.
        let revs: Vec<Revolution> = p.revolutions().iter().collect();
        assert_eq!(revs[0].start, 0);
        for w in revs.windows(2) {
            assert_eq!(w[0].end, w[1].start);
            assert_eq!(w[0].index + 1, w[1].index);
        }
        for r in p.revolutions() {
            assert!(r.end <= last + 1);
            if r.complete {
                let k = (r.end - r.start) as f64;
                assert!(k == n.floor() || k == n.ceil(), "{k} starts for n = {n}");
            }
            // The phase at the first start of revolution k ≥ 0 lies in [0, 2π) (signed).
            if r.index >= 0 {
                let phi = p.phase_rad(&r, r.start);
                assert!(
                    phi.abs() < std::f64::consts::TAU / n * 1.000001 + 1e-12,
                    "phase {phi}"
                );
            }
        }
        // Leading partial exactly when the first phase-0 instant is after sample 0.
        assert_eq!(revs[0].index == -1, p.first_phase_zero() > 0.0);
        // Phase zero: φ0 + ωr·p0/fs ≡ 0 (mod 2π).
        let phase = phase0.to_radians() + p.omega_r() * p.first_phase_zero() / fs;
        let r = phase.rem_euclid(std::f64::consts::TAU);
        assert!(
            r < 1e-9 || std::f64::consts::TAU - r < 1e-9,
            "phase at p0: {phase}"
        );
        // Every revolution before the last is complete, the last may be a partial one.
        let complete: Vec<bool> = p
            .revolutions()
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
        let rev = p.revolutions().iter().find(|r| r.index == 1).unwrap();
        for (q, pick) in rev.picks.iter().enumerate() {
            let pick = pick.expect("interior revolution has all picks");
            let x = pick.sample as f64 + pick.frac;
            let phi = p.phase_rad(&rev, 0) + p.omega_r() * x / fs;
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
    let l = Lag::new(100.0 / 0.1);
    assert_eq!((l.whole(), l.frac()), (1000, 0.0));
    let l = Lag::new(12.5);
    assert_eq!((l.whole(), l.frac()), (12, 0.5));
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
    assert!(p.revolutions().is_empty());
    assert_eq!(p.complete_revolutions(), 0);
}

/// The revolutions as a sequential walk finds them (DESIGN §1 read
/// literally): the leading partial one, then k = 0, 1, … until a first
/// window start leaves the data or a revolution is incomplete. `Plan` computes
/// them on demand instead; this is the oracle it is checked against.
fn walk(p: &Plan) -> Vec<Revolution> {
    let Some(last) = p.last_window_start() else {
        return Vec::new();
    };
    let n = p.samples_per_revolution();
    let reach = p.full().reach();
    let ceil = |x: f64| x.ceil().max(0.0) as usize;
    // With a whole n, positions are split exactly: p_k = (⌊p₀⌋ + k·n) + frac(p₀).
    let whole_n = (n.fract() == 0.0).then_some(n as usize);
    let p0 = p.first_phase_zero();
    let (p0_whole, p0_frac) = (p0.floor() as usize, p0 - p0.floor());
    let position = |index: i64, pz: f64, offset: f64| match whole_n {
        Some(n) if index >= 0 => {
            let y = p0_frac + offset;
            (
                p0_whole + index as usize * n + y.floor() as usize,
                y - y.floor(),
            )
        }
        _ => {
            let x = pz + offset;
            (x.floor() as usize, x - x.floor())
        }
    };
    let make = |index: i64, start: usize, end: usize, complete: bool, pz: f64, lead: f64| {
        let mut picks = [None; 4];
        for (q, pick) in picks.iter_mut().enumerate() {
            let quarters = if p.rotation_hz() > 0.0 {
                q
            } else {
                (4 - q) % 4
            };
            let x = pz + quarters as f64 * n / 4.0;
            if x < 0.0 {
                continue;
            }
            let (sample, frac) = position(index, pz, quarters as f64 * n / 4.0);
            // On a sample: y there. Between: the cubic at sample − 1 … sample + 2.
            let ok = if frac == 0.0 {
                sample <= last
            } else {
                sample >= 1 && sample + 2 <= last
            };
            if ok {
                *pick = Some(Pick { sample, frac });
            }
        }
        let mut lo = start;
        let mut hi = end.saturating_sub(1) + reach;
        for pk in picks.iter().flatten() {
            let (before, after) = if pk.frac == 0.0 { (0, 0) } else { (1, 2) };
            lo = lo.min(pk.sample - before);
            hi = hi.max(pk.sample + after + reach);
        }
        Revolution {
            index,
            start,
            end,
            complete,
            phase_zero: pz,
            lead,
            picks,
            footprint: (lo, hi),
        }
    };
    let mut out = Vec::new();
    let first = ceil(p0);
    if first > 0 {
        out.push(make(-1, 0, first.min(last + 1), false, p0 - n, n - p0));
    }
    let mut k = 0i64;
    loop {
        let (pk, start, end_full, lead) = match whole_n {
            Some(n) => {
                let whole = p0_whole + k as usize * n;
                let start = whole + usize::from(p0_frac > 0.0);
                let lead = if p0_frac > 0.0 { 1.0 - p0_frac } else { 0.0 };
                (whole as f64 + p0_frac, start, start + n, lead)
            }
            None => {
                let pk = p0 + k as f64 * n;
                (pk, ceil(pk), ceil(pk + n), ceil(pk) as f64 - pk)
            }
        };
        if start > last {
            break;
        }
        let complete = end_full - 1 <= last;
        out.push(make(k, start, end_full.min(last + 1), complete, pk, lead));
        if !complete {
            break;
        }
        k += 1;
    }
    out
}

#[test]
fn on_demand_revolutions_equal_the_sequential_walk() {
    let (mut cases, mut shifted) = (0, 0);
    for &f in &[2.0, -2.0, 1.96, -0.7, 0.3, 4.0, 0.05, 25.0, -3.3] {
        for &phase0 in &[0.0, 10.0, 90.0, 200.0, -33.0, 359.9] {
            // Lengths around the one-stencil minimum, around whole
            // revolutions, and long enough for the estimate to matter.
            let n = 100.0 / f64::abs(f);
            let mut lens: Vec<usize> = vec![1, 5, 100, 2345, 100_003];
            for m in [1.0, 2.0, 3.0, 50.0] {
                let base = (m * n) as usize;
                lens.extend(base.saturating_sub(3)..base + 4);
            }
            for len in lens {
                let p = Plan::new(&gyro(f, phase0), 100.0, len, Quantity::Angle).unwrap();
                let want = walk(&p);
                let got: Vec<Revolution> = p.revolutions().iter().collect();
                assert_eq!(got, want, "rate {f}, phase {phase0}, {len} samples");
                assert_eq!(p.revolutions().len(), want.len());
                assert_eq!(
                    p.complete_revolutions(),
                    want.iter().filter(|r| r.complete).count()
                );
                // The search by first window start (sample-major segments)
                // is the partition point of the revolutions themselves.
                let revs = p.revolutions();
                let mut probes = vec![0, 1, len / 3, len / 2, len, len + 5];
                probes.extend(want.iter().flat_map(|r| [r.start, r.start + 1]).step_by(3));
                for t in probes {
                    assert_eq!(
                        revs.first_starting_at(t),
                        revs.partition_point(|v| v.start < t),
                        "rate {f}, phase {phase0}, {len} samples: t = {t}"
                    );
                }
                let longest = want.iter().map(|r| r.end - r.start).max().unwrap_or(0);
                assert!(longest <= p.revolutions().max_window_starts());
                // Reverse iteration and positions agree too.
                let back: Vec<Revolution> = p.revolutions().iter().rev().collect();
                assert!(back.iter().rev().eq(want.iter()));
                // chain[i]: how many successors by a whole-n shift follow
                // revolution i one after another.
                let mut chain = vec![0usize; want.len() + 1];
                for i in (0..want.len()).rev() {
                    if p.revolutions().shifted_successor(&want[i]).is_some() {
                        chain[i] = 1 + chain[i + 1];
                    }
                }
                for (i, r) in want.iter().enumerate() {
                    assert_eq!(
                        p.revolutions().label(i),
                        (r.index, r.phase_zero, r.complete)
                    );
                    assert_eq!(p.revolutions().end_of(i), r.end);
                    if i % 7 == 0 {
                        assert_eq!(&p.revolutions().get(i), r);
                    }
                    // The kernels' shortcut: a successor by a whole-n shift
                    // is exactly the next revolution, and offered only then.
                    if let Some(next) = p.revolutions().shifted_successor(r) {
                        assert_eq!(Some(&next), want.get(i + 1), "{f} {phase0} {len}: {i}");
                        shifted += 1;
                    }
                    // The run of shifts: each the revolution that many
                    // positions on, and the run as long as the chain of
                    // successors (no longer, no shorter).
                    let revs = p.revolutions();
                    let run = revs.shift_run(r);
                    assert_eq!(run, chain[i], "{f} {phase0} {len}: {i}");
                    for k in [1, 2, run / 2, run]
                        .into_iter()
                        .filter(|&k| k >= 1 && k <= run)
                    {
                        assert_eq!(
                            Some(&revs.shifted(r, k)),
                            want.get(i + k),
                            "{f} {phase0} {len}: {i} + {k}"
                        );
                    }
                }
                cases += 1;
            }
        }
    }
    assert!(cases > 500, "{cases} cases");
    // Whole n (2, 4, 25, 0.05 rotations/s …) over long lengths shift often.
    assert!(shifted > 10_000, "{shifted} shifted successors");
}

/// Every sample a pick reads — y at the window starts [`Pick::points`], each
/// with its stencil up to `+ reach` — lies in the revolution's footprint and
/// in the data; a pick is missing only where one of those window starts
/// is not in the data. Over rates (whole, odd, fractional n; n = 4 included;
/// both senses), phases that put the picks on and between samples, and
/// lengths around whole revolutions and the one-stencil minimum.
#[test]
fn footprints_cover_every_sample_the_picks_read() {
    let fs = 100.0;
    let (mut cases, mut between, mut on_sample, mut missing) = (0, 0, 0, 0);
    for &f in &[
        2.0,
        -2.0,
        1.96,
        2.5,
        -0.7,
        0.3,
        4.0,
        25.0,
        -25.0,
        100.0 / 51.0,
        -3.3,
    ] {
        for &phase0 in &[0.0, -1.8, 1.8, 10.0, 90.0, 200.0, -33.0, 359.9, 0.001] {
            let n = fs / f64::abs(f);
            let mut lens: Vec<usize> = vec![1, 7, 60, 2345];
            for m in [1.0, 2.0, 3.0] {
                let base = (m * n) as usize;
                lens.extend(base.saturating_sub(4)..base + 5);
            }
            for len in lens {
                let p = Plan::new(&gyro(f, phase0), fs, len, Quantity::Angle).unwrap();
                let reach = p.full().reach();
                for rev in p.revolutions() {
                    let last = p.last_window_start().unwrap();
                    let (lo, hi) = rev.footprint;
                    assert!(
                        hi < len,
                        "rate {f}, phase {phase0}, {len}: footprint past the data"
                    );
                    // The windows too.
                    assert!(lo <= rev.start && rev.end - 1 + reach <= hi);
                    for (q, pick) in rev.picks.iter().enumerate() {
                        let quarters = if f > 0.0 { q } else { (4 - q) % 4 };
                        let x = rev.phase_zero + quarters as f64 * n / 4.0;
                        let Some(pk) = pick else {
                            // Before the data, or a point it would read is not a window start.
                            let sample = x.floor();
                            let frac = x - sample;
                            assert!(
                                x < 0.0
                                    || (frac == 0.0 && sample as usize > last)
                                    || (frac != 0.0
                                        && (sample < 1.0 || sample as usize + 2 > last)),
                                "rate {f}, phase {phase0}, {len}: pick {q} at {x} dropped"
                            );
                            missing += 1;
                            continue;
                        };
                        // The plan splits a whole n's positions exactly; `x`
                        // here is the f64 sum `p_k + offset`, rounded twice
                        // (p_k itself is rounded): a few ulps of x apart.
                        let err = (pk.sample as f64 + pk.frac - x).abs();
                        assert!(err <= 4.0 * f64::EPSILON * x.max(1.0), "{err:e}");
                        assert!((0.0..1.0).contains(&pk.frac));
                        let points: Vec<usize> = pk.points().collect();
                        if pk.frac == 0.0 {
                            assert_eq!(points, [pk.sample]);
                            on_sample += 1;
                        } else {
                            assert_eq!(points, (pk.sample - 1..=pk.sample + 2).collect::<Vec<_>>());
                            between += 1;
                        }
                        for i in points {
                            assert!(i <= last, "pick {q} reads window start {i} > {last}");
                            assert!(
                                lo <= i && i + reach <= hi,
                                "rate {f}, phase {phase0}, {len}: pick {q} reads {i}..={} outside {lo}..={hi}",
                                i + reach
                            );
                        }
                    }
                }
                cases += 1;
            }
        }
    }
    assert!(cases > 1000, "{cases} cases");
    assert!(
        between > 1000 && on_sample > 1000 && missing > 100,
        "{between} picks between samples, {on_sample} on one, {missing} missing"
    );
}
