//! The direct sums: O(N) per τ, read like SP 1065.
//!
//! With phase x (N points, τ0 apart) and averaging factor m (τ = m·τ0):
//!
//! - overlapping Allan variance (SP 1065 eq 11):
//!   σ² = Σ_{i=0}^{N−2m−1} (x[i+2m] − 2x[i+m] + x[i])² / (2 (N−2m) τ²)
//! - non-overlapping (eq 7): the same terms at i = 0, m, 2m, …
//! - modified (eq 14): σ² = Σ_j (Σ_{i=j}^{j+m−1} x[i+2m] − 2x[i+m] + x[i])²
//!   / (2 m² τ² (N−3m+1)); the inner sum is kept as a running sum updated by
//!   the third difference x[j+3m] − 3x[j+2m] + 3x[j+m] − x[j], i.e. a prefix
//!   sum of the phase's second differences: O(N) for every m.
//!
//! The overlapping sum of f64 phase runs over three shifted slices with
//! `LANES` independent accumulators, which the compiler vectorises (and
//! which sums more accurately than one running total); f32 angle samples go
//! through ladders (`ladder`), which serve a run of doubling factors at once.

use super::Kind;

/// How many terms the estimator of `kind` has at factor `m` over `n` phase
/// points (0: none).
pub fn terms(kind: Kind, n: usize, m: usize) -> usize {
    if m == 0 {
        return 0;
    }
    match kind {
        Kind::Oadev => n.saturating_sub(2 * m),
        Kind::Adev => {
            if n > 2 * m {
                (n - 1 - 2 * m) / m + 1
            } else {
                0
            }
        }
        Kind::Mdev => (n + 1).saturating_sub(3 * m),
    }
}

/// Σ of the squared terms of `kind` at factor `m` (divide by
/// `2·terms·m²·τ0²`, times m² for MDEV, for the variance). Needs
/// `terms(kind, x.len(), m) ≥ 1`.
pub fn sum_of_squares(kind: Kind, x: &[f64], m: usize) -> f64 {
    let t = terms(kind, x.len(), m);
    assert!(t > 0, "no term at m = {m} over {} points", x.len());
    match kind {
        Kind::Oadev => overlapping(x, m, t),
        Kind::Adev => {
            let mut s = 0.0;
            for k in 0..t {
                let i = k * m;
                let d = x[i + 2 * m] - 2.0 * x[i + m] + x[i];
                s += d * d;
            }
            s
        }
        Kind::Mdev => modified(x, m, t),
    }
}

/// The instruction set the sums run on, detected once per call of the
/// public entry points (`is_x86_feature_detected!` caches its answer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Isa {
    /// AVX-512F + FMA: the kernels compiled for 8-lane f64 vectors.
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// AVX2 + FMA: 4-lane f64 vectors.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// Whatever the build target has (SSE2 on x86-64), no FMA.
    Portable,
}

pub(super) fn isa() -> Isa {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx2") && has!("fma") {
            return Isa::Avx512;
        }
        if has!("avx2") && has!("fma") {
            return Isa::Avx2;
        }
    }
    Isa::Portable
}

/// Independent accumulator lanes of the kernels: 32 f64 are four AVX-512
/// or eight AVX2 registers, enough chains to hide the 4-cycle latency of
/// the FMA on both of its ports (with 8 lanes, as before, the AVX2 build
/// had two chains and ran at a quarter of its throughput).
const LANES: usize = 32;

/// `acc + d·d`: fused (one rounding) where the ISA has FMA, else two
/// roundings. Either way each term's error is ≤ ε relative to the partial
/// sum, the bound the tests use.
#[inline(always)]
fn mac<const FMA: bool>(acc: f64, d: f64) -> f64 {
    if FMA { d.mul_add(d, acc) } else { acc + d * d }
}

/// Pairwise sum of the lanes (the same tree at every ISA).
#[inline(always)]
fn reduce(acc: &[f64; LANES]) -> f64 {
    let mut v = *acc;
    let mut w = LANES;
    while w > 1 {
        w /= 2;
        for k in 0..w {
            v[k] += v[k + w];
        }
    }
    v[0]
}

/// Σ (c − 2b + a)² over equal-length f64 slices, in f64 (the second
/// difference rounded as `(c − 2b) + a`: 2b is exact, then two roundings).
#[inline(always)]
fn sum_sq_f64<const FMA: bool>(a: &[f64], b: &[f64], c: &[f64]) -> f64 {
    let t = a.len();
    let (b, c) = (&b[..t], &c[..t]);
    let body = t - t % LANES;
    let mut acc = [0.0f64; LANES];
    for ((a, b), c) in a[..body]
        .chunks_exact(LANES)
        .zip(b[..body].chunks_exact(LANES))
        .zip(c[..body].chunks_exact(LANES))
    {
        for k in 0..LANES {
            let d = c[k] - 2.0 * b[k] + a[k];
            acc[k] = mac::<FMA>(acc[k], d);
        }
    }
    let mut tail = 0.0;
    for ((a, b), c) in a[body..].iter().zip(&b[body..]).zip(&c[body..]) {
        let d = c - 2.0 * b + a;
        tail = mac::<FMA>(tail, d);
    }
    reduce(&acc) + tail
}

/// A sample type and its kernel (a trait rather than a closure, so that the
/// kernel is inlined into each `#[target_feature]` entry point and compiled
/// with its features: through a closure it was called as a separate,
/// feature-less function whose `mul_add` was a software FMA).
trait Sample: Copy {
    fn sum_sq<const FMA: bool>(a: &[Self], b: &[Self], c: &[Self]) -> f64;
}

impl Sample for f64 {
    #[inline(always)]
    fn sum_sq<const FMA: bool>(a: &[f64], b: &[f64], c: &[f64]) -> f64 {
        sum_sq_f64::<FMA>(a, b, c)
    }
}

/// The blocked sweep over `[lo, hi)`.
#[inline(always)]
fn sweep<T: Sample, const FMA: bool>(
    x: &[T],
    ms: &[usize],
    lo: usize,
    hi: usize,
    block: usize,
) -> Vec<f64> {
    let n = x.len();
    let mut sums = vec![0.0; ms.len()];
    let mut start = lo;
    while start < hi {
        for (s, &m) in sums.iter_mut().zip(ms) {
            let t = n.saturating_sub(2 * m).min(hi);
            if start >= t {
                continue;
            }
            let len = (start + block).min(t) - start;
            *s += T::sum_sq::<FMA>(
                &x[start..start + len],
                &x[start + m..start + m + len],
                &x[start + 2 * m..start + 2 * m + len],
            );
        }
        start += block;
    }
    sums
}

/// Σ_{i<t} (x[i+2m] − 2x[i+m] + x[i])².
///
/// The kernel is portable code compiled three times (AVX-512 + FMA,
/// AVX2 + FMA, the build target) and picked at run time; the FMA builds
/// accumulate with one rounding per term instead of two.
pub fn overlapping(x: &[f64], m: usize, t: usize) -> f64 {
    assert!(
        2 * m + t <= x.len(),
        "m = {m}, t = {t} past {} points",
        x.len()
    );
    overlapping_many_isa(isa(), x, &[m], 0, t, t.max(1))[0]
}

/// [`overlapping`] at every factor of `ms` in one sweep, for the terms
/// that start in `[lo, hi)`: the range is cut into blocks of 4096, and each
/// block serves every m before the next, so the regions each m reads (at
/// offsets 0, m, 2m) come from memory once for all m and then from the
/// cache. Same arithmetic as one [`overlapping`] per m, O(N) per τ.
pub fn overlapping_many(x: &[f64], ms: &[usize], lo: usize, hi: usize) -> Vec<f64> {
    overlapping_many_isa(isa(), x, ms, lo, hi, 4096)
}

fn overlapping_many_isa(
    isa: Isa,
    x: &[f64],
    ms: &[usize],
    lo: usize,
    hi: usize,
    block: usize,
) -> Vec<f64> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx512 only after detecting avx512f, avx2 and fma.
        Isa::Avx512 => unsafe { many_f64_avx512(x, ms, lo, hi, block) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx2 only after detecting avx2 and fma.
        Isa::Avx2 => unsafe { many_f64_avx2(x, ms, lo, hi, block) },
        Isa::Portable => sweep::<f64, false>(x, ms, lo, hi, block),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn many_f64_avx512(x: &[f64], ms: &[usize], lo: usize, hi: usize, block: usize) -> Vec<f64> {
    sweep::<f64, true>(x, ms, lo, hi, block)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn many_f64_avx2(x: &[f64], ms: &[usize], lo: usize, hi: usize, block: usize) -> Vec<f64> {
    sweep::<f64, true>(x, ms, lo, hi, block)
}

/// [`overlapping_many`] over f32 samples: Σ (r[i+2m] − 2r[i+m] + r[i])² in
/// f64 (see [`ladder`] for when each term is exact). Blocks of 8192
/// samples: the ≤ 24 windows one block reads (offsets 0, 2^k) take
/// ≤ 800 KiB, inside a core's L2.
pub fn overlapping_many_f32(r: &[f32], ms: &[usize], lo: usize, hi: usize) -> Vec<f64> {
    overlapping_many_f32_isa(isa(), r, ms, lo, hi, 8192)
}

fn overlapping_many_f32_isa(
    isa: Isa,
    r: &[f32],
    ms: &[usize],
    lo: usize,
    hi: usize,
    block: usize,
) -> Vec<f64> {
    let n = r.len();
    let pieces = ladders(ms, group(isa));
    let mut sums = vec![0.0; ms.len()];
    let mut start = lo;
    while start < hi {
        let end = (start + block).min(hi);
        for &(k0, count) in &pieces {
            let m0 = ms[k0];
            // Positions below `limit(j)` have a term at factor m0·2^j.
            let limit = |j: usize| n.saturating_sub(2 * (m0 << j));
            for c in (1..=count).rev() {
                let from = if c == count {
                    start
                } else {
                    start.max(limit(c))
                };
                let to = end.min(limit(c - 1));
                if from < to {
                    ladder_into(isa, r, m0, c, from, to, &mut sums[k0..k0 + c]);
                }
            }
        }
        start = end;
    }
    sums
}

/// Most factors one ladder serves on `isa`: its accumulators, the widened
/// base window, the two differences it carries and the constant −2 take
/// C + 5 vector registers, ≤ 13 of AVX2's 16 at C = 8 and ≤ 27 of
/// AVX-512's 32 at C = 22 (the 21 octave factors of a 4 Mi-sample channel
/// in one ladder: one widened base per position instead of one per piece).
fn group(isa: Isa) -> usize {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => 22,
        _ => 8,
    }
}

/// The runs of `ms` in which each factor is twice the one before, cut into
/// pieces of at most `group`: (index of the first factor, count). Octave
/// τ are one run; decade τ are runs of three (1, 2, 4; 10, 20, 40; …).
fn ladders(ms: &[usize], group: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < ms.len() {
        let mut c = 1;
        while c < group && k + c < ms.len() && ms[k + c] == 2 * ms[k + c - 1] {
            c += 1;
        }
        out.push((k, c));
        k += c;
    }
    out
}

/// Adds the `c` sums (1 ≤ c ≤ [`group`]) of the ladder m0·2^j, j < c, over
/// `[lo, hi)` to `out`, on `isa`'s kernel.
fn ladder_into(isa: Isa, r: &[f32], m0: usize, c: usize, lo: usize, hi: usize, out: &mut [f64]) {
    let mut add = |v: &[f64]| {
        for (o, v) in out.iter_mut().zip(v) {
            *o += v;
        }
    };
    macro_rules! by_count {
        (unsafe $kernel:ident: $($c:literal)*) => {
            match c {
                $($c => add(&unsafe { $kernel::<$c>(r, m0, lo, hi) }),)*
                _ => unreachable!("a ladder on {isa:?} has at most {} factors, not {c}", group(isa)),
            }
        };
        ($kernel:ident: $($c:literal)*) => {
            match c {
                $($c => add(&$kernel::<$c>(r, m0, lo, hi)),)*
                _ => unreachable!("a ladder on {isa:?} has at most {} factors, not {c}", group(isa)),
            }
        };
    }
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx512 only after detecting avx512f, avx2 and fma.
        Isa::Avx512 => {
            by_count!(unsafe ladder_avx512: 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22)
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returned Avx2 only after detecting avx2 and fma.
        Isa::Avx2 => by_count!(unsafe ladder_avx2: 1 2 3 4 5 6 7 8),
        Isa::Portable => by_count!(ladder: 1 2 3 4 5 6 7 8),
    }
}

/// The bound every ladder kernel asserts before it reads: positions
/// `[lo, hi)` at offsets up to m0·2^C stay inside `r`.
#[inline(always)]
fn check_ladder(r: &[f32], m0: usize, c: usize, lo: usize, hi: usize) {
    assert!(
        lo <= hi && hi + (m0 << c) <= r.len(),
        "ladder m0 = {m0}, {c} factors over [{lo}, {hi}) past {} samples",
        r.len()
    );
}

/// The scalar terms of a ladder at positions `[from, hi)` (the columns'
/// remainder), added to the lane sums `lanes`.
#[inline(always)]
fn ladder_tail<const C: usize, const FMA: bool>(
    r: &[f32],
    m0: usize,
    from: usize,
    hi: usize,
    lanes: [f64; C],
) -> [f64; C] {
    std::array::from_fn(|j| {
        let m = m0 << j;
        let mut s = lanes[j];
        for p in from..hi {
            let d = (r[p + 2 * m] as f64 + r[p] as f64) - 2.0 * r[p + m] as f64;
            s = mac::<FMA>(s, d);
        }
        s
    })
}

/// Pairwise sum of V lanes (V a power of two).
#[inline(always)]
fn lane_sum<const V: usize>(mut v: [f64; V]) -> f64 {
    let mut w = V;
    while w > 1 {
        w /= 2;
        for k in 0..w {
            v[k] += v[k + w];
        }
    }
    v[0]
}

/// Σ_{i ∈ [lo, hi)} (r[i+2m] − 2r[i+m] + r[i])² at the `C` factors
/// m = m0·2^j (j < C) at once (needs hi + m0·2^C ≤ r.len()), portable
/// code (4 lanes, no FMA). A column of lanes reads r at offsets 0 and
/// m0·2^k (k = 0…C): the first differences e_k = r[i + m0·2^k] − r[i] are
/// exact in f64 (two 24-bit significands within 2²⁹ of each other fit in
/// 53 bits), and so is each second difference e_{j+1} − 2e_j (2e_j is
/// exact, the difference of two such values fits too): the exact second
/// difference for any angle record whose samples are not 2²⁹ apart in
/// magnitude (otherwise one or two roundings, ≤ 2ε relative, as the f64
/// path). A term costs (C+1)/C
/// conversions, (C+1)/C subtractions and two multiply-adds. The C
/// accumulator vectors are summed pairwise at the end (partial sums of
/// ≤ (hi − lo)/lanes terms each). [`ladder_avx512`] and [`ladder_avx2`]
/// are the same arithmetic in intrinsics (auto-vectorised, this loop came
/// out transposed across the factors at some C) with each second
/// difference as one fused multiply-add: 2e_j is exact, so the FMA's single
/// rounding of the exact value is the same number.
fn ladder<const C: usize>(r: &[f32], m0: usize, lo: usize, hi: usize) -> [f64; C] {
    const V: usize = 4;
    check_ladder(r, m0, C, lo, hi);
    let columns = (hi - lo) / V;
    // Each window is cut to exactly `columns` chunks, so the indexing below
    // needs no bounds check (every window lies inside r by the assert).
    let window = |off: usize| &r[lo + off..].as_chunks::<V>().0[..columns];
    let base = window(0);
    let first = window(m0);
    let rungs: [&[[f32; V]]; C] = std::array::from_fn(|j| window(m0 << (j + 1)));
    let mut acc = [[0.0f64; V]; C];
    for (q, w) in base.iter().enumerate() {
        let w0: [f64; V] = w.map(f64::from);
        let diff = |v: &[f32; V]| -> [f64; V] { std::array::from_fn(|l| v[l] as f64 - w0[l]) };
        let mut prev = diff(&first[q]);
        for (a, rung) in acc.iter_mut().zip(&rungs) {
            let cur = diff(&rung[q]);
            for l in 0..V {
                let d = cur[l] - 2.0 * prev[l];
                a[l] = mac::<false>(a[l], d);
            }
            prev = cur;
        }
    }
    ladder_tail::<C, false>(r, m0, lo + columns * V, hi, acc.map(lane_sum))
}

/// [`ladder`] on AVX-512 (8 lanes) with FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn ladder_avx512<const C: usize>(r: &[f32], m0: usize, lo: usize, hi: usize) -> [f64; C] {
    use std::arch::x86_64::*;
    const V: usize = 8;
    check_ladder(r, m0, C, lo, hi);
    let columns = (hi - lo) / V;
    let p = r.as_ptr();
    let minus_two = _mm512_set1_pd(-2.0);
    let mut acc = [_mm512_setzero_pd(); C];
    for q in 0..columns {
        let i = lo + q * V;
        // SAFETY: i + V ≤ hi, and every offset read is ≤ m0·2^C, so each
        // load of V samples ends at ≤ hi + m0·2^C ≤ r.len() (check_ladder).
        let w0 = unsafe { _mm512_cvtps_pd(_mm256_loadu_ps(p.add(i))) };
        // SAFETY: as above (offset m0).
        let first = unsafe { _mm512_cvtps_pd(_mm256_loadu_ps(p.add(i + m0))) };
        let mut prev = _mm512_sub_pd(first, w0);
        for (j, a) in acc.iter_mut().enumerate() {
            // SAFETY: as above (offset m0·2^(j+1) ≤ m0·2^C).
            let v = unsafe { _mm512_cvtps_pd(_mm256_loadu_ps(p.add(i + (m0 << (j + 1))))) };
            let cur = _mm512_sub_pd(v, w0);
            let d = _mm512_fmadd_pd(minus_two, prev, cur);
            *a = _mm512_fmadd_pd(d, d, *a);
            prev = cur;
        }
    }
    let lanes = acc.map(|a| {
        let mut v = [0.0f64; V];
        // SAFETY: `v` holds V = 8 f64, the 64 bytes the unaligned store writes.
        unsafe { _mm512_storeu_pd(v.as_mut_ptr(), a) };
        lane_sum(v)
    });
    ladder_tail::<C, true>(r, m0, lo + columns * V, hi, lanes)
}

/// [`ladder`] on AVX2 (4 lanes) with FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn ladder_avx2<const C: usize>(r: &[f32], m0: usize, lo: usize, hi: usize) -> [f64; C] {
    use std::arch::x86_64::*;
    const V: usize = 4;
    check_ladder(r, m0, C, lo, hi);
    let columns = (hi - lo) / V;
    let p = r.as_ptr();
    let minus_two = _mm256_set1_pd(-2.0);
    let mut acc = [_mm256_setzero_pd(); C];
    for q in 0..columns {
        let i = lo + q * V;
        // SAFETY: i + V ≤ hi, and every offset read is ≤ m0·2^C, so each
        // load of V samples ends at ≤ hi + m0·2^C ≤ r.len() (check_ladder).
        let w0 = unsafe { _mm256_cvtps_pd(_mm_loadu_ps(p.add(i))) };
        // SAFETY: as above (offset m0).
        let first = unsafe { _mm256_cvtps_pd(_mm_loadu_ps(p.add(i + m0))) };
        let mut prev = _mm256_sub_pd(first, w0);
        for (j, a) in acc.iter_mut().enumerate() {
            // SAFETY: as above (offset m0·2^(j+1) ≤ m0·2^C).
            let v = unsafe { _mm256_cvtps_pd(_mm_loadu_ps(p.add(i + (m0 << (j + 1))))) };
            let cur = _mm256_sub_pd(v, w0);
            let d = _mm256_fmadd_pd(minus_two, prev, cur);
            *a = _mm256_fmadd_pd(d, d, *a);
            prev = cur;
        }
    }
    let lanes = acc.map(|a| {
        let mut v = [0.0f64; V];
        // SAFETY: `v` holds V = 4 f64, the 32 bytes the unaligned store writes.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr(), a) };
        lane_sum(v)
    });
    ladder_tail::<C, true>(r, m0, lo + columns * V, hi, lanes)
}

/// Σ_{i<t} (r[i+2m] − 2r[i+m] + r[i])² in f64.
pub fn overlapping_f32(r: &[f32], m: usize, t: usize) -> f64 {
    assert!(
        2 * m + t <= r.len(),
        "m = {m}, t = {t} past {} points",
        r.len()
    );
    overlapping_many_f32_isa(isa(), r, &[m], 0, t, t.max(1))[0]
}

/// The modified variance's Σ of squared inner sums (allantools' running form).
fn modified(x: &[f64], m: usize, t: usize) -> f64 {
    let mut v = 0.0;
    for i in 0..m {
        v += x[i + 2 * m] - 2.0 * x[i + m] + x[i];
    }
    let mut s = v * v;
    for j in 0..t - 1 {
        v += x[j + 3 * m] - 3.0 * x[j + 2 * m] + 3.0 * x[j + m] - x[j];
        s += v * v;
    }
    s
}

/// The variance of `kind` at factor `m`, in (phase unit / s)².
pub fn variance(kind: Kind, x: &[f64], m: usize, tau0_s: f64) -> f64 {
    let t = terms(kind, x.len(), m) as f64;
    let tau = m as f64 * tau0_s;
    let s = sum_of_squares(kind, x, m);
    match kind {
        Kind::Mdev => s / (2.0 * (m as f64).powi(2) * tau * tau * t),
        _ => s / (2.0 * tau * tau * t),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// θ = a t² + b t + c: every second difference is exactly 2a(mτ0)², so
    /// σ² = (2a m² τ0²)²/(2 m² τ0²) = 2a² m² τ0² (METHOD §7's closed form).
    #[test]
    fn quadratic_phase_has_its_closed_form() {
        let (a, b, c) = (0.25, -3.0, 7.0);
        let x: Vec<f64> = (0..1000)
            .map(|i| {
                let t = i as f64;
                a * t * t + b * t + c
            })
            .collect();
        for m in [1, 2, 7, 64, 333] {
            let want = 2.0 * a * a * (m * m) as f64;
            for kind in [Kind::Oadev, Kind::Adev] {
                let got = variance(kind, &x, m, 1.0);
                // |x| ≤ 2.5e5; each difference loses ≤ 4·2.5e5·ε against a
                // term of 2a·m² ≥ 0.5: relative 1e-10 is 50× that margin.
                assert!(
                    ((got - want) / want).abs() < 1e-10,
                    "{kind:?} m={m}: {got} vs {want}"
                );
            }
            // MDEV: the inner sum of m equal terms 2a m² is 2a m³, over m²·τ².
            let got = variance(Kind::Mdev, &x, m, 1.0);
            assert!(
                ((got - want) / want).abs() < 1e-9,
                "mdev m={m}: {got} vs {want}"
            );
        }
    }

    /// The blocked sweep sums the same terms in another grouping: positive
    /// terms, so the difference is a few ε relative (≤ (L/2048 + 8)·ε).
    #[test]
    fn blocked_sweep_matches_one_pass_per_m() {
        let mut s = 7u64;
        let x: Vec<f64> = (0..50_000)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                (s >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        let ms: Vec<usize> = (0..15).map(|k| 1 << k).collect();
        let split = overlapping_many(&x, &ms, 0, 20_000);
        let rest = overlapping_many(&x, &ms, 20_000, x.len());
        for (k, &m) in ms.iter().enumerate() {
            let t = x.len() - 2 * m;
            let want = overlapping(&x, m, t);
            let got = split[k] + rest[k];
            assert!(
                ((got - want) / want).abs() < 64.0 * f64::EPSILON,
                "m={m}: {got} vs {want}"
            );
        }
    }

    /// The f32 sweep (ladders of ≤ 8 octave factors, the shorter ladders of
    /// their tails, the runs of three of decade τ) against the direct f64
    /// sum over the same values: the terms are the same exact second
    /// differences (f32 values in f64, see `ladder`), so only the grouping
    /// of positive terms differs. Each path's longest chain of additions is
    /// ≤ 8192/4 (a lane's block) + N/8192 + 8 (a factor's segments) + 32 <
    /// 2200 terms, a relative
    /// error ≤ 2200·ε ≈ 4.9e-13 each: 1e-12 holds both, and a wrong term or
    /// range (≥ 1/N ≈ 3e-6 relative) fails it.
    #[test]
    fn f32_sweep_matches_the_direct_sum() {
        let mut s = 3u64;
        let mut acc = 0.25f64;
        let n = 300_001;
        let r: Vec<f32> = (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                acc += ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-3;
                acc as f32
            })
            .collect();
        let x: Vec<f64> = r.iter().map(|&v| v as f64).collect();
        for taus in [super::super::Taus::Octave, super::super::Taus::Decade] {
            let ms = super::super::factors(taus, n, Kind::Oadev);
            for ((lo, hi), isa) in [(0, n), (0, 77_777), (77_777, n)]
                .into_iter()
                .flat_map(|range| isas().into_iter().map(move |isa| (range, isa)))
            {
                let got = overlapping_many_f32_isa(isa, &r, &ms, lo, hi, 8192);
                for (k, &m) in ms.iter().enumerate() {
                    let t = n - 2 * m;
                    let (a, b) = (lo.min(t), hi.min(t));
                    let want = overlapping(&x[a..], m, b - a);
                    let ok = if want == 0.0 {
                        got[k] == 0.0
                    } else {
                        ((got[k] - want) / want).abs() < 1e-12
                    };
                    assert!(
                        ok,
                        "{isa:?} {taus:?} m={m} [{lo}, {hi}): {} vs {want}",
                        got[k]
                    );
                }
            }
        }
    }

    /// Every kernel this machine can run: the detected one and those below it.
    fn isas() -> Vec<Isa> {
        let mut v = vec![Isa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            let best = isa();
            if best == Isa::Avx2 || best == Isa::Avx512 {
                v.push(Isa::Avx2);
            }
            if best == Isa::Avx512 {
                v.push(Isa::Avx512);
            }
        }
        v
    }

    #[test]
    fn term_counts() {
        assert_eq!(terms(Kind::Oadev, 10, 4), 2);
        assert_eq!(terms(Kind::Oadev, 10, 5), 0);
        // Non-overlapping at m = 3 over 10 points: i = 0, 3 (i + 6 ≤ 9).
        assert_eq!(terms(Kind::Adev, 10, 3), 2);
        assert_eq!(terms(Kind::Mdev, 10, 3), 2);
        assert_eq!(terms(Kind::Mdev, 10, 4), 0);
    }
}
