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
//! The overlapping sum runs over three shifted slices with eight
//! independent accumulators, which the compiler vectorises (and which sums
//! more accurately than one running total).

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

/// Σ_{i<t} (x[i+2m] − 2x[i+m] + x[i])².
///
/// On x86-64 with AVX2 the same code is compiled for 4-lane vectors
/// (Rust does not contract to FMA, so the result is bit-identical to the
/// portable build's).
pub fn overlapping(x: &[f64], m: usize, t: usize) -> f64 {
    assert!(
        2 * m + t <= x.len(),
        "m = {m}, t = {t} past {} points",
        x.len()
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: `overlapping_avx2` only needs AVX2, detected just above.
        return unsafe { overlapping_avx2(x, m, t) };
    }
    overlapping_portable(x, m, t)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn overlapping_avx2(x: &[f64], m: usize, t: usize) -> f64 {
    overlapping_portable(x, m, t)
}

#[inline(always)]
fn overlapping_portable(x: &[f64], m: usize, t: usize) -> f64 {
    let a = &x[..t];
    let b = &x[m..m + t];
    let c = &x[2 * m..2 * m + t];
    const L: usize = 8;
    let mut acc = [0.0f64; L];
    let (a8, ar) = a.split_at(t - t % L);
    let (b8, br) = b.split_at(t - t % L);
    let (c8, cr) = c.split_at(t - t % L);
    for ((a, b), c) in a8
        .chunks_exact(L)
        .zip(b8.chunks_exact(L))
        .zip(c8.chunks_exact(L))
    {
        for k in 0..L {
            let d = c[k] - 2.0 * b[k] + a[k];
            acc[k] += d * d;
        }
    }
    let mut tail = 0.0;
    for ((a, b), c) in ar.iter().zip(br).zip(cr) {
        let d = c - 2.0 * b + a;
        tail += d * d;
    }
    let s4 = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (s4[0] + s4[2]) + (s4[1] + s4[3]) + tail
}

/// [`overlapping`] at every factor of `ms` in one sweep, for the terms
/// that start in `[lo, hi)`: the range is cut into blocks of 2048, and each
/// block serves every m before the next, so the regions each m reads (at
/// offsets 0, m, 2m) come from memory once for all m and then from the
/// cache. Same arithmetic as one [`overlapping`] per m, O(N) per τ.
pub fn overlapping_many(x: &[f64], ms: &[usize], lo: usize, hi: usize) -> Vec<f64> {
    const B: usize = 2048;
    let n = x.len();
    let mut sums = vec![0.0; ms.len()];
    let mut start = lo;
    while start < hi {
        for (s, &m) in sums.iter_mut().zip(ms) {
            let t = n.saturating_sub(2 * m).min(hi);
            if start >= t {
                continue;
            }
            let end = (start + B).min(t);
            *s += overlapping(&x[start..], m, end - start);
        }
        start += B;
    }
    sums
}

/// [`overlapping_many`] over f32 samples: Σ (r[i+2m] − 2r[i+m] + r[i])² in
/// f64 (each second difference of f32 values is exact in f64).
pub fn overlapping_many_f32(r: &[f32], ms: &[usize], lo: usize, hi: usize) -> Vec<f64> {
    const B: usize = 4096;
    let n = r.len();
    let mut sums = vec![0.0; ms.len()];
    let mut start = lo;
    while start < hi {
        for (s, &m) in sums.iter_mut().zip(ms) {
            let t = n.saturating_sub(2 * m).min(hi);
            if start >= t {
                continue;
            }
            let end = (start + B).min(t);
            *s += overlapping_f32(&r[start..], m, end - start);
        }
        start += B;
    }
    sums
}

/// Σ_{i<t} (r[i+2m] − 2r[i+m] + r[i])² in f64.
pub fn overlapping_f32(r: &[f32], m: usize, t: usize) -> f64 {
    assert!(
        2 * m + t <= r.len(),
        "m = {m}, t = {t} past {} points",
        r.len()
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: `overlapping_f32_avx2` only needs AVX2, detected just above.
        return unsafe { overlapping_f32_avx2(r, m, t) };
    }
    overlapping_f32_portable(r, m, t)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn overlapping_f32_avx2(r: &[f32], m: usize, t: usize) -> f64 {
    overlapping_f32_portable(r, m, t)
}

#[inline(always)]
fn overlapping_f32_portable(r: &[f32], m: usize, t: usize) -> f64 {
    let a = &r[..t];
    let b = &r[m..m + t];
    let c = &r[2 * m..2 * m + t];
    const L: usize = 8;
    let mut acc = [0.0f64; L];
    let body = t - t % L;
    for ((a, b), c) in a[..body]
        .chunks_exact(L)
        .zip(b[..body].chunks_exact(L))
        .zip(c[..body].chunks_exact(L))
    {
        for k in 0..L {
            let d = c[k] as f64 - 2.0 * b[k] as f64 + a[k] as f64;
            acc[k] += d * d;
        }
    }
    let mut tail = 0.0;
    for ((a, b), c) in a[body..].iter().zip(&b[body..]).zip(&c[body..]) {
        let d = *c as f64 - 2.0 * *b as f64 + *a as f64;
        tail += d * d;
    }
    let s4 = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (s4[0] + s4[2]) + (s4[1] + s4[3]) + tail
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
