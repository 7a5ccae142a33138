//! Stage 2 for short revolutions: lanes across revolutions.
//!
//! At 2 rotations/s a revolution has 50 window starts, so summing each
//! revolution's starts in its own vectors spends most of the time on the
//! revolution, not on the samples: a horizontal reduction, a masked tail,
//! scalar picks and a predictor per revolution. Here one vector holds the
//! same window-start offset `j` of `LANES` consecutive revolutions instead:
//!
//! - A *uniform group* is `LANES` consecutive complete revolutions of a
//!   whole `n`, each the previous shifted by `n` samples ([`is_uniform`]):
//!   the same phase table, the same rotation, the same pick offsets and
//!   weights. Revolution `r`'s window start `j` is `start₀ + r·n + j`, so
//!   the difference arrays, read with row stride `n`, form a `LANES × cols`
//!   matrix whose transpose (tiles through registers,
//!   [`Simd::transpose_tile`]) has one vector per offset.
//! - The picks and the predictor are the horizontal path's arithmetic
//!   ([`super::span`]), lane by lane in f64: the same numbers.
//! - The sums take the same f32 terms `e·c, e·s, e², D1 + D2` as
//!   [`super::reduce::accumulate`] and add them *vertically*: two
//!   accumulator sets of at most 8 terms each per lane, added once and
//!   flushed to f64 every [`FLUSH`] window starts. A lane's f32 partial sum
//!   thus rounds at most 9 times (8 additions into a set, one of the two
//!   sets), against the horizontal path's 12 (8 + log₂ 16), so its error
//!   bound, 9·2⁻²⁴ of the sum of |terms|, is below the one DESIGN §3's
//!   argument uses. The order differs from the horizontal path's, so the
//!   sums agree with it to that bound, not bitwise.
//! - The solve's inputs are [`super::super::finish`]'s arithmetic
//!   ([`fitted_sums`]) lane by lane, with the group's shared length and
//!   rotation looked up once; the push is per revolution as before.

use super::exact::prefetch_l2;
use super::reduce::View;
use super::*;
use crate::backend::cpu::fitted_sums;
use crate::stats::RevStats;

/// Revolutions of at most this many window starts take the vertical path
/// (beyond it the horizontal path's per-revolution costs are amortised over
/// the starts, and the transposed columns would leave L1).
pub const MAX_N: usize = 256;

/// Window starts summed in f32 (two sets of ≤ 8) before a flush to f64:
/// the horizontal path's 8 terms per lane and set (module docs). (Every 8,
/// the flushes — 4 sums × 16 lanes read, widened, added and stored — were
/// 5 % of the kernel at h = 25.)
const FLUSH: usize = 16;

/// Whether `revs` (exactly `LANES` of them) form a uniform group of `n`
/// window starts each (module docs): all complete with every pick present,
/// each the first shifted by `k·n` in its window starts and picks, with the
/// same lead and pick fractions (bitwise, so the rotation and the pick
/// weights are the first's).
///
/// Every member is compared, without an early exit (`&`, not `&&`): on a
/// span's revolutions the test almost always holds, and the branch-free
/// comparisons pipeline.
#[inline(always)]
pub fn is_uniform(revs: &[Revolution], n: usize) -> bool {
    let head = &revs[0];
    if !head.complete || head.end - head.start != n || head.picks.iter().any(Option::is_none) {
        return false;
    }
    let mut uniform = true;
    for (k, v) in revs.iter().enumerate().skip(1) {
        let shift = k * n;
        uniform &= v.complete
            & (v.start == head.start + shift)
            & (v.end == head.end + shift)
            & (v.lead.to_bits() == head.lead.to_bits());
        for (p, h) in v.picks.iter().zip(&head.picks) {
            uniform &= match (p, h) {
                (Some(p), Some(h)) => {
                    (p.sample == h.sample + shift) & (p.frac.to_bits() == h.frac.to_bits())
                }
                _ => false,
            };
        }
    }
    uniform
}

/// Marks in `grouped` the revolutions of `revs` that the vertical path
/// takes (when `allowed`: the span's samples finite, `lanes` ≥ 8): from the
/// first on, each run of `lanes` uniform revolutions of at most [`MAX_N`]
/// (and at least `lanes`) window starts. Returns the number of groups.
/// Inlined into the SIMD entry points, where the comparisons vectorise.
#[inline(always)]
pub fn mark_groups(
    revs: &[Revolution],
    allowed: bool,
    lanes: usize,
    grouped: &mut [bool],
) -> usize {
    let mut groups = 0;
    let mut r = 0;
    while r < revs.len() {
        let n = revs[r].end - revs[r].start;
        let take = allowed
            && (lanes..=MAX_N).contains(&n)
            && r + lanes <= revs.len()
            && is_uniform(&revs[r..r + lanes], n);
        let width = if take { lanes } else { 1 };
        grouped[r..r + width].fill(take);
        groups += usize::from(take);
        r += width;
    }
    groups
}

/// The transposed columns of one group: `cols` rows of `LANES` f32 per
/// array, row `c − first` holding offset `c` of every revolution.
#[derive(Clone, Debug, Default)]
pub struct Columns {
    hi1: Grow<f32>,
    lo1: Grow<f32>,
    hi2: Grow<f32>,
    lo2: Grow<f32>,
}

impl Columns {
    /// Fills every buffer with NaN (the dirty-scratch tests).
    pub fn poison(&mut self) {
        for v in [&mut self.hi1, &mut self.lo1, &mut self.hi2, &mut self.lo2] {
            v.poison(f32::NAN);
        }
    }
}

/// Transposes columns `first .. first + cols` (offsets from each
/// revolution's first window start, `first` ≤ 0 allowed) of the `l`
/// revolutions whose offset 0 is `src[o + r·n]` into `dst`.
#[inline(always)]
fn transpose<S: Simd>(
    s: S,
    src: &[f32],
    o: usize,
    n: usize,
    first: isize,
    cols: usize,
    dst: &mut Grow<f32>,
) {
    let l = S::LANES;
    let dst = dst.sized(cols * l);
    // The first value read is src[o + first], the last src[o + (l − 1)·n +
    // first + cols − 1]: both inside `src` (asserted); every tile below
    // reads only rows r < l and columns inside 0 .. cols.
    let lo = o
        .checked_add_signed(first)
        .expect("a group's columns start inside the span");
    assert!(cols >= l && lo + (l - 1) * n + cols <= src.len());
    let mut c = 0;
    loop {
        let c0 = c.min(cols - l);
        // SAFETY: the tile's rows are src[lo + r·n + c0 .. + l] for r < l,
        // inside `src` (c0 + l ≤ cols and the assert above); its columns go
        // to dst[(c0 + k)·l .. + l] for k < l, inside `dst` (sized cols·l),
        // which nothing else borrows, and `src` is another allocation.
        unsafe {
            s.transpose_tile(
                src.as_ptr().add(lo + c0),
                n,
                dst.as_mut_ptr().add(c0 * l),
                l,
            )
        };
        if c0 + l == cols {
            break;
        }
        c += l;
    }
}

/// One uniform group `revs` (exactly `LANES` revolutions of `n` window
/// starts, [`is_uniform`]) from the span's difference arrays `view`
/// (offset 0 at channel sample `base`): pushes each revolution's
/// [`RevStats`](crate::stats::RevStats), in order. The span's samples are
/// finite (the caller's check). `twice_offset` is the compact form's `2R`.
/// `ahead` (possibly empty) is what the next span reads from the group's
/// first window start on: its lines are asked for as the sums go (the
/// horizontal path's hint, [`super::span`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn group<S: Simd>(
    s: S,
    k: &Angle32,
    table: &PhaseTable,
    view: &View<'_>,
    columns: &mut Columns,
    base: usize,
    revs: &[Revolution],
    weights: &mut phase::PickWeights,
    rotation: &mut Rotation,
    twice_offset: f64,
    ahead: &[f32],
    out: &mut Sink<'_>,
) {
    if view.compact {
        group_for::<S, true>(
            s,
            k,
            table,
            view,
            columns,
            base,
            revs,
            weights,
            rotation,
            twice_offset,
            ahead,
            out,
        )
    } else {
        group_for::<S, false>(
            s,
            k,
            table,
            view,
            columns,
            base,
            revs,
            weights,
            rotation,
            twice_offset,
            ahead,
            out,
        )
    }
}

/// [`group`] for the form of `view` (`COMPACT`: no low parts).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn group_for<S: Simd, const COMPACT: bool>(
    s: S,
    k: &Angle32,
    table: &PhaseTable,
    view: &View<'_>,
    columns: &mut Columns,
    base: usize,
    revs: &[Revolution],
    weights: &mut phase::PickWeights,
    rotation: &mut Rotation,
    twice_offset: f64,
    ahead: &[f32],
    out: &mut Sink<'_>,
) {
    let l = S::LANES;
    assert!(revs.len() == l && l <= 16 && view.compact == COMPACT);
    let head = &revs[0];
    let n = head.end - head.start;
    let o = head.start - base;
    let q = 0.25 * k.scale;
    // The offsets (from the first window start) the sums and picks read.
    let rel = |i: usize| i as isize - head.start as isize;
    let (mut first, mut last) = (0isize, n as isize - 1);
    for p in head.picks.iter().flatten() {
        first = first.min(rel(*p.points().start()));
        last = last.max(rel(*p.points().end()));
    }
    let width = (last - first + 1) as usize;
    // The second difference's arrays: for even lags D1 itself `h` further
    // on (one transpose serves both), else their own.
    let even = k.mode == LagMode::Even;
    let shift = if even { k.w1 } else { 0 };
    let cols = width + shift;
    transpose(s, view.d1h, o, n, first, cols, &mut columns.hi1);
    if !COMPACT {
        transpose(s, view.d1l, o, n, first, cols, &mut columns.lo1);
    }
    if !even {
        transpose(s, view.d2h, o, n, first, cols, &mut columns.hi2);
        if !COMPACT {
            transpose(s, view.d2l, o, n, first, cols, &mut columns.lo2);
        }
    }
    let (hi1, lo1) = (&columns.hi1[..cols * l], &columns.lo1[..]);
    let (hi2, lo2) = if even {
        (hi1, lo1)
    } else {
        (&columns.hi2[..cols * l], &columns.lo2[..])
    };
    // Row of offset `c` (from the first window start) of a transposed array.
    let at = |c: isize| (c - first) as usize * l;
    let at2 = |c: isize| at(c) + shift * l;

    // The picks and each revolution's predictor, lane by lane in f64: the
    // horizontal path's arithmetic ([`super::picks_at`], [`super::span`]).
    let mut picks = [[f64::NAN; 16]; 4];
    let mut predictor = [[0.0f64; 16]; 2];
    for (kq, p) in head.picks.iter().enumerate() {
        let p = p.as_ref().expect("a uniform group has every pick");
        let w = weights.of(kq, p);
        let mut values = [[0.0f64; 16]; 4];
        for (v, i) in values.iter_mut().zip(p.points()) {
            let (r1, r2) = (at(rel(i)), at2(rel(i)));
            let (h1, h2) = (&hi1[r1..r1 + l], &hi2[r2..r2 + l]);
            let f = f64::from;
            if COMPACT {
                for ((v, &a), &b) in v[..l].iter_mut().zip(h2).zip(h1) {
                    *v = q * (f(a) - f(b));
                }
            } else {
                let (l1, l2) = (&lo1[r1..r1 + l], &lo2[r2..r2 + l]);
                for (lane, v) in v[..l].iter_mut().enumerate() {
                    *v = q * ((f(h2[lane]) - f(h1[lane])) + (f(l2[lane]) - f(l1[lane])));
                }
            }
        }
        phase::interpolate_lanes(p, &w, &values, &mut picks[kq][..l]);
        // The predictor's sums as [`super::picks_at`] makes them (0 + v, then −v).
        for (s, &v) in predictor[kq & 1][..l].iter_mut().zip(&picks[kq][..l]) {
            *s += if kq < 2 { v } else { -v };
        }
    }
    let (sd, cd) = rotation.of(table, head);
    let mut ab = [[0.0f32; 16]; 2];
    for lane in 0..l {
        // Both components of every lane come from two picks (the mean).
        let [c_p, s_p] = [0, 1].map(|c| {
            let x = 0.5 * predictor[c][lane];
            if x.is_finite() { x / q } else { 0.0 }
        });
        let v = [(c_p * cd + s_p * sd) as f32, (s_p * cd - c_p * sd) as f32];
        if v.iter().all(|x| x.is_finite()) {
            ab[0][lane] = v[0];
            ab[1][lane] = v[1];
        }
    }
    let (pa, pb) = (s.load(&ab[0]), s.load(&ab[1]));

    // The sums: [e·c, e·s, e², D1 + D2] per lane, vertically.
    let (cos, sin) = (table.cos32(), table.sin32());
    let t = Transposed {
        hi1,
        lo1,
        hi2,
        lo2,
        first,
        shift,
    };
    let mut sums = [[0.0f64; 16]; 4];
    let mut j = 0;
    while j < n {
        let end = (j + FLUSH).min(n);
        let mut a = [s.splat(0.0); 4];
        let mut b = [s.splat(0.0); 4];
        while j + 2 <= end {
            // The next span's samples at the group's place, one line per
            // 16 values (the group's n·LANES values in its n starts).
            for line in (0..2 * l).step_by(16) {
                if let Some(v) = ahead.get(j * l + line) {
                    prefetch_l2(v);
                }
            }
            term::<S, COMPACT>(s, &t, &mut a, j, cos[j], sin[j], (pa, pb));
            term::<S, COMPACT>(s, &t, &mut b, j + 1, cos[j + 1], sin[j + 1], (pa, pb));
            j += 2;
        }
        if j < end {
            term::<S, COMPACT>(s, &t, &mut a, j, cos[j], sin[j], (pa, pb));
            j += 1;
        }
        for (m, sum) in sums.iter_mut().enumerate() {
            s.widen_add(s.add(a[m], b[m]), sum);
        }
    }
    // The solve's inputs, lane by lane ([`fitted_sums`], as [`finish`]
    // makes them): every lane has the group's length and rotation, so
    // they are looked up once and the lanes' f64 arithmetic is one loop.
    let mut fitted = [[0.0f64; 16]; 3];
    for lane in 0..l {
        let (c, s, y2) = fitted_sums(
            table,
            n,
            (sd, cd),
            [sums[0][lane], sums[1][lane], sums[2][lane]],
            k.scale,
            [ab[0][lane], ab[1][lane]],
        );
        (fitted[0][lane], fitted[1][lane], fitted[2][lane]) = (c, s, y2);
    }
    let rate = twice_offset * n as f64;
    for (lane, rev) in revs.iter().enumerate() {
        let st = RevStats {
            sum_y_cos: fitted[0][lane],
            sum_y_sin: fitted[1][lane],
            sum_y2: fitted[2][lane],
            picks: [
                picks[0][lane],
                picks[1][lane],
                picks[2][lane],
                picks[3][lane],
            ],
            rate_sum: k.scale * (sums[3][lane] + rate),
            invalid: 0,
        };
        out.push(rev, st);
    }
}

/// A group's transposed columns (row `c − first` of each holds offset `c`).
struct Transposed<'a> {
    hi1: &'a [f32],
    lo1: &'a [f32],
    hi2: &'a [f32],
    lo2: &'a [f32],
    first: isize,
    /// Rows from D1's offset to D2's in `hi2`/`lo2` (h when they are D1's).
    shift: usize,
}

/// One window-start offset `j` of the vertical sums (the terms of
/// [`super::reduce::accumulate`], one revolution per lane): with
/// `e = y₄ − (a·c + b·s)`, `acc += [e·c, e·s, e², D1 + D2]`. A function,
/// not a closure: a closure is not inlined into the SIMD entry point.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn term<S: Simd, const COMPACT: bool>(
    s: S,
    t: &Transposed<'_>,
    acc: &mut [S::V; 4],
    j: usize,
    cos: f32,
    sin: f32,
    predictor: (S::V, S::V),
) {
    let l = S::LANES;
    let r1 = (j as isize - t.first) as usize * l;
    let r2 = r1 + t.shift * l;
    let (h1, h2) = (s.load(&t.hi1[r1..]), s.load(&t.hi2[r2..]));
    let (y, r) = if COMPACT {
        (s.sub(h2, h1), s.add(h1, h2))
    } else {
        let (l1, l2) = (s.load(&t.lo1[r1..]), s.load(&t.lo2[r2..]));
        (
            s.add(s.sub(h2, h1), s.sub(l2, l1)),
            s.add(s.add(h1, h2), s.add(l1, l2)),
        )
    };
    let (cj, sj) = (s.splat(cos), s.splat(sin));
    let e = s.sub(y, s.mul_add(predictor.0, cj, s.mul(predictor.1, sj)));
    acc[0] = s.mul_add(e, cj, acc[0]);
    acc[1] = s.mul_add(e, sj, acc[1]);
    acc[2] = s.mul_add(e, e, acc[2]);
    acc[3] = s.add(acc[3], r);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{GyroEntry, Quantity};

    fn revolutions(n: usize, phase0_deg: f64, sign: f64, len: usize) -> Vec<Revolution> {
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz: sign * 100.0 / n as f64,
            phase0_deg,
        };
        let plan = Plan::new(&g, 100.0, len, Quantity::Angle).unwrap();
        plan.revolutions().iter().collect()
    }

    /// The configurations of `tests/backends/cpu_groups.rs` do take the
    /// vertical path, on 8 and on 16 lanes, up to and not past `MAX_N`; a
    /// group is `lanes` consecutive revolutions and never holds a partial one.
    #[test]
    fn the_integration_cases_form_groups() {
        for n in [
            8usize, 10, 16, 17, 24, 49, 50, 51, 64, 101, 128, 255, 256, 257, 258,
        ] {
            for phase in [0.0, 90.0, 133.7, 359.0] {
                for sign in [1.0, -1.0] {
                    let revs = revolutions(n, phase, sign, 37 * n + n + 3 + n / 3);
                    for lanes in [8usize, 16] {
                        let mut grouped = vec![false; revs.len()];
                        let groups = mark_groups(&revs, true, lanes, &mut grouped);
                        let what = format!("n {n}, phase {phase}, sign {sign}, {lanes} lanes");
                        if n >= lanes && n <= MAX_N {
                            assert!(groups >= 2, "{what}: {groups} groups");
                        } else {
                            assert_eq!(groups, 0, "{what}");
                        }
                        assert_eq!(grouped.iter().filter(|&&g| g).count(), groups * lanes);
                        for (r, rev) in revs.iter().enumerate() {
                            assert!(!grouped[r] || rev.complete, "{what}: {r}");
                        }
                        // Not allowed (non-finite samples): none.
                        assert_eq!(mark_groups(&revs, false, lanes, &mut grouped), 0);
                        assert!(grouped.iter().all(|&g| !g));
                    }
                }
            }
        }
    }

    /// A run broken anywhere (a shifted start, another lead, a moved pick)
    /// is not uniform.
    #[test]
    fn a_broken_run_is_not_uniform() {
        let revs = revolutions(50, 17.0, 1.0, 60 * 50);
        let start = revs
            .iter()
            .position(|r| r.complete && r.index >= 1)
            .unwrap();
        let run = &revs[start..start + 16];
        assert!(is_uniform(run, 50));
        assert!(!is_uniform(run, 49));
        for k in [1usize, 7, 15] {
            let mut broken = run.to_vec();
            broken[k].start += 1;
            assert!(!is_uniform(&broken, 50), "start of {k}");
            let mut broken = run.to_vec();
            broken[k].lead += 1e-15;
            assert!(!is_uniform(&broken, 50), "lead of {k}");
            let mut broken = run.to_vec();
            broken[k].picks[2].as_mut().unwrap().sample += 1;
            assert!(!is_uniform(&broken, 50), "pick of {k}");
            let mut broken = run.to_vec();
            broken[k].complete = false;
            assert!(!is_uniform(&broken, 50), "completeness of {k}");
        }
    }
}
