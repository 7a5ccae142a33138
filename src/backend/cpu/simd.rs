//! The vector type the f32 kernels are written over (pulp's `WithSimd` idea,
//! reduced to what the kernels use).
//!
//! A kernel is written once, generic over [`Simd`], and instantiated per
//! instruction set inside a `#[target_feature]` entry point
//! ([`super::dispatch`]). Every method is `#[inline(always)]`, so after
//! inlining the intrinsics sit in a function compiled for their features.
//! The same generic code runs with [`Scalar`] (one lane) for the tails, so the
//! body and the tail cannot disagree.
//!
//! Tokens for instruction sets ([`Avx2`], [`Avx512`]) can only be made after
//! runtime detection: holding one proves the CPU supports the intrinsics its
//! methods call. That is the safety argument of every `unsafe` block below.

/// A vector of `LANES` f32 with the operations the kernels need.
pub trait Simd: Copy {
    /// Lanes per vector.
    const LANES: usize;
    /// The vector.
    type V: Copy;
    /// All lanes `x`.
    fn splat(self, x: f32) -> Self::V;
    /// Loads `s[..LANES]` (panics if `s` is shorter).
    fn load(self, s: &[f32]) -> Self::V;
    /// Loads `LANES` values from `p`.
    ///
    /// # Safety
    /// `p .. p + LANES` must be readable f32 (any alignment).
    unsafe fn load_ptr(self, p: *const f32) -> Self::V;
    /// Stores `LANES` values at `p`.
    ///
    /// # Safety
    /// `p .. p + LANES` must be writable f32 (any alignment) that nothing else borrows.
    unsafe fn store_ptr(self, p: *mut f32, v: Self::V);
    /// `a + b`.
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a − b`.
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a · b`.
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a·b + c`, fused where the instruction set has FMA. Only used where
    /// either rounding is acceptable (accumulation) or both are exact.
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `c − a·b`, fused where the instruction set has FMA (as [`Simd::mul_add`]).
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// Bitwise `a & m` (lane masks of all-ones or all-zero bits: a select
    /// that also clears NaN, unlike a multiplication by 0).
    fn and(self, a: Self::V, m: Self::V) -> Self::V;
    /// Whether some lane of `v` is not `≤ hi` (the comparison is
    /// unordered: a NaN lane counts).
    fn any_above(self, v: Self::V, hi: Self::V) -> bool;
    /// [`Simd::any_above`] of `(v, hi)` or of `(w, hi2)`, in one test.
    fn any_above2(self, v: Self::V, hi: Self::V, w: Self::V, hi2: Self::V) -> bool;
    /// The lane sums of four vectors, each as f64 (the f32 lanes are added
    /// pairwise: log2(LANES) roundings, then converted exactly).
    fn reduce4(self, v: [Self::V; 4]) -> [f64; 4];
    /// `acc[l] += v[l]` for every lane `l < LANES`, each f32 widened exactly
    /// to f64 (the flush of the lanes-across-revolutions sums; `acc` has
    /// room for the widest path).
    #[inline(always)]
    fn widen_add(self, v: Self::V, acc: &mut [f64; 16]) {
        const { assert!(Self::LANES <= 16) };
        let mut t = [0.0f32; 16];
        // SAFETY: LANES ≤ 16 (the const assert above): `t` holds the whole
        // vector, and nothing else borrows it.
        unsafe { self.store_ptr(t.as_mut_ptr(), v) };
        for (a, x) in acc.iter_mut().zip(&t[..Self::LANES]) {
            *a += f64::from(*x);
        }
    }
    /// Copies the `LANES × LANES` tile whose row `r` is `src + r·stride ..
    /// + LANES` to `dst`, transposed: column `c` of the tile becomes
    /// `dst + c·dst_stride .. + LANES`.
    ///
    /// # Safety
    /// Every row of the tile readable, every destination run writable and
    /// borrowed by nothing else, the two disjoint. (One value at a time
    /// unless the instruction set does better.)
    #[inline(always)]
    unsafe fn transpose_tile(
        self,
        src: *const f32,
        stride: usize,
        dst: *mut f32,
        dst_stride: usize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { transpose_tile_scalar(Self::LANES, src, stride, dst, dst_stride) }
    }
}

/// [`Simd::transpose_tile`] one value at a time.
///
/// # Safety
/// As [`Simd::transpose_tile`] for a `lanes × lanes` tile.
#[inline(always)]
unsafe fn transpose_tile_scalar(
    lanes: usize,
    src: *const f32,
    stride: usize,
    dst: *mut f32,
    dst_stride: usize,
) {
    for r in 0..lanes {
        for c in 0..lanes {
            // SAFETY: inside the tile and its destination (the caller's contract).
            unsafe { *dst.add(c * dst_stride + r) = *src.add(r * stride + c) };
        }
    }
}

/// Whether `v` is not `≤ hi`: greater, or either is NaN (unordered).
#[inline(always)]
fn above(v: f32, hi: f32) -> bool {
    !matches!(
        v.partial_cmp(&hi),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// One lane: the tails of every kernel, and the reference for the others.
#[derive(Clone, Copy, Debug, Default)]
pub struct Scalar;

impl Simd for Scalar {
    const LANES: usize = 1;
    type V = f32;
    #[inline(always)]
    fn splat(self, x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> f32 {
        s[0]
    }
    #[inline(always)]
    unsafe fn load_ptr(self, p: *const f32) -> f32 {
        // SAFETY: the caller guarantees `p` is readable.
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn store_ptr(self, p: *mut f32, v: f32) {
        // SAFETY: the caller guarantees `p` is writable and unaliased.
        unsafe { *p = v }
    }
    #[inline(always)]
    fn add(self, a: f32, b: f32) -> f32 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: f32, b: f32) -> f32 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: f32, b: f32) -> f32 {
        a * b
    }
    #[inline(always)]
    fn mul_add(self, a: f32, b: f32, c: f32) -> f32 {
        // Not `f32::mul_add`: without hardware FMA that is a slow libm call.
        a * b + c
    }
    #[inline(always)]
    fn neg_mul_add(self, a: f32, b: f32, c: f32) -> f32 {
        c - a * b
    }
    #[inline(always)]
    fn any_above(self, v: f32, hi: f32) -> bool {
        above(v, hi)
    }
    #[inline(always)]
    fn any_above2(self, v: f32, hi: f32, w: f32, hi2: f32) -> bool {
        above(v, hi) | above(w, hi2)
    }
    #[inline(always)]
    fn and(self, a: f32, m: f32) -> f32 {
        f32::from_bits(a.to_bits() & m.to_bits())
    }
    #[inline(always)]
    fn reduce4(self, v: [f32; 4]) -> [f64; 4] {
        v.map(f64::from)
    }
}

/// Eight lanes in plain arrays: the portable fallback, vectorised by the
/// compiler for whatever the build targets (SSE2 on any x86-64).
#[derive(Clone, Copy, Debug, Default)]
pub struct Portable;

const PL: usize = 8;

impl Simd for Portable {
    const LANES: usize = PL;
    type V = [f32; PL];
    #[inline(always)]
    fn splat(self, x: f32) -> Self::V {
        [x; PL]
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> Self::V {
        let mut v = [0.0; PL];
        v.copy_from_slice(&s[..PL]);
        v
    }
    #[inline(always)]
    unsafe fn load_ptr(self, p: *const f32) -> Self::V {
        // SAFETY: the caller guarantees `PL` readable f32 at `p`; unaligned read.
        unsafe { std::ptr::read_unaligned(p.cast::<[f32; PL]>()) }
    }
    #[inline(always)]
    unsafe fn store_ptr(self, p: *mut f32, v: Self::V) {
        // SAFETY: the caller guarantees `PL` writable, unaliased f32 at `p`.
        unsafe { std::ptr::write_unaligned(p.cast::<[f32; PL]>(), v) }
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] + b[l])
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] - b[l])
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] * b[l])
    }
    #[inline(always)]
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] * b[l] + c[l])
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        std::array::from_fn(|l| c[l] - a[l] * b[l])
    }
    #[inline(always)]
    fn and(self, a: Self::V, m: Self::V) -> Self::V {
        std::array::from_fn(|l| f32::from_bits(a[l].to_bits() & m[l].to_bits()))
    }
    #[inline(always)]
    fn any_above(self, v: Self::V, hi: Self::V) -> bool {
        v.iter()
            .zip(&hi)
            .fold(false, |any, (&x, &h)| any | above(x, h))
    }
    #[inline(always)]
    fn any_above2(self, v: Self::V, hi: Self::V, w: Self::V, hi2: Self::V) -> bool {
        self.any_above(v, hi) | self.any_above(w, hi2)
    }
    #[inline(always)]
    fn reduce4(self, v: [Self::V; 4]) -> [f64; 4] {
        v.map(|mut x| {
            let mut w = PL;
            while w > 1 {
                w /= 2;
                for l in 0..w {
                    x[l] += x[l + w];
                }
            }
            f64::from(x[0])
        })
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::Simd;

    /// AVX2 + FMA, 8 lanes of `__m256`. Made only by [`Avx2::new`].
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2(());

    impl Avx2 {
        /// The token, when the CPU has AVX2 and FMA.
        pub fn new() -> Option<Avx2> {
            (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
                .then_some(Avx2(()))
        }
    }

    impl Simd for Avx2 {
        const LANES: usize = 8;
        type V = __m256;
        #[inline(always)]
        fn splat(self, x: f32) -> __m256 {
            // SAFETY: an `Avx2` token exists only where AVX2 and FMA were detected.
            unsafe { _mm256_set1_ps(x) }
        }
        #[inline(always)]
        fn load(self, s: &[f32]) -> __m256 {
            let s = &s[..8];
            // SAFETY: `s` holds 8 f32 (checked by the slice above); the load
            // is unaligned; the token proves AVX is available.
            unsafe { _mm256_loadu_ps(s.as_ptr()) }
        }
        #[inline(always)]
        unsafe fn load_ptr(self, p: *const f32) -> __m256 {
            // SAFETY: the caller guarantees 8 readable f32 at `p`; AVX detected (token).
            unsafe { _mm256_loadu_ps(p) }
        }
        #[inline(always)]
        unsafe fn store_ptr(self, p: *mut f32, v: __m256) {
            // SAFETY: the caller guarantees 8 writable f32 at `p`; AVX detected (token).
            unsafe { _mm256_storeu_ps(p, v) }
        }
        #[inline(always)]
        fn add(self, a: __m256, b: __m256) -> __m256 {
            // SAFETY: AVX detected (token).
            unsafe { _mm256_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(self, a: __m256, b: __m256) -> __m256 {
            // SAFETY: AVX detected (token).
            unsafe { _mm256_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(self, a: __m256, b: __m256) -> __m256 {
            // SAFETY: AVX detected (token).
            unsafe { _mm256_mul_ps(a, b) }
        }
        #[inline(always)]
        fn mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
            // SAFETY: FMA detected (token).
            unsafe { _mm256_fmadd_ps(a, b, c) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
            // SAFETY: FMA detected (token).
            unsafe { _mm256_fnmadd_ps(a, b, c) }
        }
        #[inline(always)]
        fn and(self, a: __m256, m: __m256) -> __m256 {
            // SAFETY: AVX detected (token).
            unsafe { _mm256_and_ps(a, m) }
        }
        #[inline(always)]
        fn any_above(self, v: __m256, hi: __m256) -> bool {
            // SAFETY: AVX detected (token). NLE_UQ: not ≤, true for NaN.
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NLE_UQ>(v, hi)) != 0 }
        }
        #[inline(always)]
        fn any_above2(self, v: __m256, hi: __m256, w: __m256, hi2: __m256) -> bool {
            // SAFETY: AVX detected (token); as `any_above`, both masks or-ed.
            unsafe {
                let m = _mm256_or_ps(
                    _mm256_cmp_ps::<_CMP_NLE_UQ>(v, hi),
                    _mm256_cmp_ps::<_CMP_NLE_UQ>(w, hi2),
                );
                _mm256_movemask_ps(m) != 0
            }
        }
        #[inline(always)]
        fn reduce4(self, v: [__m256; 4]) -> [f64; 4] {
            // SAFETY: AVX detected (token); pure register arithmetic and one
            // store into a local array of exactly 4 f64.
            unsafe {
                // hadd pairs lanes within 128-bit halves: after two rounds
                // lane q of each half holds part of v[q]'s sum.
                let ab = _mm256_hadd_ps(v[0], v[1]);
                let cd = _mm256_hadd_ps(v[2], v[3]);
                let abcd = _mm256_hadd_ps(ab, cd);
                let sum = _mm_add_ps(
                    _mm256_castps256_ps128(abcd),
                    _mm256_extractf128_ps::<1>(abcd),
                );
                let mut out = [0.0f64; 4];
                _mm256_storeu_pd(out.as_mut_ptr(), _mm256_cvtps_pd(sum));
                out
            }
        }
        #[inline(always)]
        fn widen_add(self, v: __m256, acc: &mut [f64; 16]) {
            // SAFETY: AVX2 detected (token); `acc` holds 16 f64, of which
            // the first 8 are read and written (unaligned).
            unsafe {
                let p = acc.as_mut_ptr();
                let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(v));
                let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
                _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), lo));
                _mm256_storeu_pd(p.add(4), _mm256_add_pd(_mm256_loadu_pd(p.add(4)), hi));
            }
        }
        #[inline(always)]
        unsafe fn transpose_tile(
            self,
            src: *const f32,
            stride: usize,
            dst: *mut f32,
            dst_stride: usize,
        ) {
            // SAFETY: AVX detected (token); 8 rows of 8 readable f32 and 8
            // writable runs of 8 (the caller's contract); unaligned access.
            unsafe {
                let r: [__m256; 8] = std::array::from_fn(|i| _mm256_loadu_ps(src.add(i * stride)));
                // Pairs of rows interleaved, then pairs of pairs, then halves.
                let t = [
                    _mm256_unpacklo_ps(r[0], r[1]),
                    _mm256_unpackhi_ps(r[0], r[1]),
                    _mm256_unpacklo_ps(r[2], r[3]),
                    _mm256_unpackhi_ps(r[2], r[3]),
                    _mm256_unpacklo_ps(r[4], r[5]),
                    _mm256_unpackhi_ps(r[4], r[5]),
                    _mm256_unpacklo_ps(r[6], r[7]),
                    _mm256_unpackhi_ps(r[6], r[7]),
                ];
                let u = [
                    _mm256_shuffle_ps::<0x44>(t[0], t[2]),
                    _mm256_shuffle_ps::<0xEE>(t[0], t[2]),
                    _mm256_shuffle_ps::<0x44>(t[1], t[3]),
                    _mm256_shuffle_ps::<0xEE>(t[1], t[3]),
                    _mm256_shuffle_ps::<0x44>(t[4], t[6]),
                    _mm256_shuffle_ps::<0xEE>(t[4], t[6]),
                    _mm256_shuffle_ps::<0x44>(t[5], t[7]),
                    _mm256_shuffle_ps::<0xEE>(t[5], t[7]),
                ];
                for c in 0..4 {
                    let lo = _mm256_permute2f128_ps::<0x20>(u[c], u[c + 4]);
                    let hi = _mm256_permute2f128_ps::<0x31>(u[c], u[c + 4]);
                    _mm256_storeu_ps(dst.add(c * dst_stride), lo);
                    _mm256_storeu_ps(dst.add((c + 4) * dst_stride), hi);
                }
            }
        }
    }

    /// AVX-512F, 16 lanes of `__m512`. Made only by [`Avx512::new`].
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512(());

    impl Avx512 {
        /// The token, when the CPU has AVX-512F (and AVX2 + FMA, used by the reduction).
        pub fn new() -> Option<Avx512> {
            (is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma"))
            .then_some(Avx512(()))
        }
    }

    impl Simd for Avx512 {
        const LANES: usize = 16;
        type V = __m512;
        #[inline(always)]
        fn splat(self, x: f32) -> __m512 {
            // SAFETY: an `Avx512` token exists only where AVX-512F was detected.
            unsafe { _mm512_set1_ps(x) }
        }
        #[inline(always)]
        fn load(self, s: &[f32]) -> __m512 {
            let s = &s[..16];
            // SAFETY: `s` holds 16 f32 (checked above); unaligned load; AVX-512F detected.
            unsafe { _mm512_loadu_ps(s.as_ptr()) }
        }
        #[inline(always)]
        unsafe fn load_ptr(self, p: *const f32) -> __m512 {
            // SAFETY: the caller guarantees 16 readable f32 at `p`; AVX-512F detected (token).
            unsafe { _mm512_loadu_ps(p) }
        }
        #[inline(always)]
        unsafe fn store_ptr(self, p: *mut f32, v: __m512) {
            // SAFETY: the caller guarantees 16 writable f32 at `p`; AVX-512F detected (token).
            unsafe { _mm512_storeu_ps(p, v) }
        }
        #[inline(always)]
        fn add(self, a: __m512, b: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token).
            unsafe { _mm512_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(self, a: __m512, b: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token).
            unsafe { _mm512_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(self, a: __m512, b: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token).
            unsafe { _mm512_mul_ps(a, b) }
        }
        #[inline(always)]
        fn mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token).
            unsafe { _mm512_fmadd_ps(a, b, c) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token).
            unsafe { _mm512_fnmadd_ps(a, b, c) }
        }
        #[inline(always)]
        fn any_above(self, v: __m512, hi: __m512) -> bool {
            // SAFETY: AVX-512F detected (token). NLE_UQ: not ≤, true for NaN.
            unsafe { _mm512_cmp_ps_mask::<_CMP_NLE_UQ>(v, hi) != 0 }
        }
        #[inline(always)]
        fn any_above2(self, v: __m512, hi: __m512, w: __m512, hi2: __m512) -> bool {
            // SAFETY: AVX-512F detected (token); as `any_above`, both masks or-ed.
            unsafe {
                (_mm512_cmp_ps_mask::<_CMP_NLE_UQ>(v, hi)
                    | _mm512_cmp_ps_mask::<_CMP_NLE_UQ>(w, hi2))
                    != 0
            }
        }
        #[inline(always)]
        fn and(self, a: __m512, m: __m512) -> __m512 {
            // SAFETY: AVX-512F detected (token); the bitwise and of the
            // integer view (`_mm512_and_ps` needs AVX-512DQ).
            unsafe {
                _mm512_castsi512_ps(_mm512_and_si512(
                    _mm512_castps_si512(a),
                    _mm512_castps_si512(m),
                ))
            }
        }
        #[inline(always)]
        fn reduce4(self, v: [__m512; 4]) -> [f64; 4] {
            // SAFETY: AVX-512F, AVX2 and FMA detected (token); register
            // arithmetic, then the AVX2 reduction on the folded halves.
            unsafe {
                let fold = |x: __m512| {
                    let lo = _mm512_castps512_ps256(x);
                    let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(x)));
                    _mm256_add_ps(lo, hi)
                };
                let avx2 = Avx2(());
                avx2.reduce4([fold(v[0]), fold(v[1]), fold(v[2]), fold(v[3])])
            }
        }
        #[inline(always)]
        fn widen_add(self, v: __m512, acc: &mut [f64; 16]) {
            // SAFETY: AVX-512F detected (token); `acc` holds exactly the 16
            // f64 read and written (unaligned).
            unsafe {
                let p = acc.as_mut_ptr();
                let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(v));
                let hi = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(
                    _mm512_castps_pd(v),
                )));
                _mm512_storeu_pd(p, _mm512_add_pd(_mm512_loadu_pd(p), lo));
                _mm512_storeu_pd(p.add(8), _mm512_add_pd(_mm512_loadu_pd(p.add(8)), hi));
            }
        }
        #[inline(always)]
        unsafe fn transpose_tile(
            self,
            src: *const f32,
            stride: usize,
            dst: *mut f32,
            dst_stride: usize,
        ) {
            // SAFETY: AVX-512F detected (token); 16 rows of 16 readable f32
            // and 16 writable runs of 16 (the caller's contract); unaligned
            // access. Plain loops, no closures: a closure is compiled
            // without the entry point's features and its intrinsics would
            // not inline.
            //
            // The tile as four 8 × 8 quarters A (rows 0..8, columns 0..8),
            // B (rows 0..8, columns 8..16), C, D (rows 8..16): register i <
            // 8 holds row i of A then row i of C, register 8 + i row i of B
            // then of D, each made by one load and one load-and-insert (the
            // first round of the transpose, done by the load ports). Then
            // the 8 × 8 transpose in both 256-bit halves at once, three
            // rounds of 16 shuffles: register c < 8 ends as column c of A
            // then of C, i.e. column c of the tile, register 8 + c as
            // column 8 + c. (Against four 8-lane 8 × 8 tiles: 48 shuffles
            // and 16 stores instead of 96 and 64.)
            unsafe {
                let mut r = [_mm512_setzero_ps(); 16];
                for (i, r) in r.iter_mut().enumerate() {
                    let (row, column) = (i % 8, i / 8 * 8);
                    let top = _mm256_loadu_ps(src.add(row * stride + column));
                    let bottom = _mm256_loadu_ps(src.add((8 + row) * stride + column));
                    *r = _mm512_castpd_ps(_mm512_insertf64x4::<1>(
                        _mm512_castpd256_pd512(_mm256_castps_pd(top)),
                        _mm256_castps_pd(bottom),
                    ));
                }
                // Per 128-bit quarter of rows a, b (registers 2k, 2k + 1
                // of a set of 8): (a0 b0 a1 b1), (a2 b2 a3 b3).
                let mut t = [_mm512_setzero_ps(); 16];
                for k in 0..8 {
                    t[2 * k] = _mm512_unpacklo_ps(r[2 * k], r[2 * k + 1]);
                    t[2 * k + 1] = _mm512_unpackhi_ps(r[2 * k], r[2 * k + 1]);
                }
                // u[4m + c], per quarter q: column 4q' + c (q' = q mod 2) of
                // the 4 rows of register set m.
                let mut u = [_mm512_setzero_ps(); 16];
                for m in 0..4 {
                    for h in 0..2 {
                        let (a, b) = (t[4 * m + h], t[4 * m + 2 + h]);
                        u[4 * m + 2 * h] = _mm512_shuffle_ps::<0x44>(a, b);
                        u[4 * m + 2 * h + 1] = _mm512_shuffle_ps::<0xEE>(a, b);
                    }
                }
                // Quarters (0, 2) of u[x] and u[x + 4] interleaved as (x.0,
                // (x+4).0, x.2, (x+4).2), resp. quarters (1, 3): per 256-bit
                // half, AVX's permute2f128 0x20 / 0x31.
                let low =
                    _mm512_setr_epi32(0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27);
                let high =
                    _mm512_setr_epi32(4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31);
                for set in 0..2 {
                    for c in 0..4 {
                        let (a, b) = (u[8 * set + c], u[8 * set + 4 + c]);
                        let lo = _mm512_permutex2var_ps(a, low, b);
                        let hi = _mm512_permutex2var_ps(a, high, b);
                        _mm512_storeu_ps(dst.add((8 * set + c) * dst_stride), lo);
                        _mm512_storeu_ps(dst.add((8 * set + 4 + c) * dst_stride), hi);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `transpose_tile` of token `s` puts source row r, column c at
    /// destination column c, row r, for a tile inside larger strided arrays
    /// (distinct values: any misplaced one shows), and writes nothing else.
    fn check_transpose<S: Simd>(s: S) {
        let l = S::LANES;
        let (stride, dst_stride) = (l + 5, l + 3);
        let src: Vec<f32> = (0..(l + 2) * stride).map(|i| i as f32).collect();
        let mut dst = vec![-1.0f32; (l + 2) * dst_stride];
        let (r0, c0) = (1, 2);
        // SAFETY: the tile's l rows of l values start at (r0 + r)·stride + c0
        // and end inside `src`; the l destination runs start at
        // (1 + c)·dst_stride + 1 and end inside `dst`.
        unsafe {
            s.transpose_tile(
                src.as_ptr().add(r0 * stride + c0),
                stride,
                dst.as_mut_ptr().add(dst_stride + 1),
                dst_stride,
            )
        };
        for (i, &v) in dst.iter().enumerate() {
            let (c, r) = (i / dst_stride, i % dst_stride);
            let inside = (1..=l).contains(&c) && (1..=l).contains(&r);
            let want = if inside {
                src[(r0 + r - 1) * stride + c0 + c - 1]
            } else {
                -1.0
            };
            assert_eq!(v, want, "{} lanes: destination column {c}, row {r}", l);
        }
    }

    /// `neg_mul_add` of token `s` is `c − a·b` in every lane: values whose
    /// product and difference are exact in f32 (so fused or not, the
    /// result is one number), with a sign per lane.
    fn check_neg_mul_add<S: Simd>(s: S) {
        let a: Vec<f32> = (0..16).map(|i| 1.5 + i as f32 * 0.25).collect();
        let b: Vec<f32> = (0..16)
            .map(|i| if i % 2 == 0 { -2.0 } else { 0.75 })
            .collect();
        let c: Vec<f32> = (0..16).map(|i| 100.0 - i as f32).collect();
        let mut got = [f32::NAN; 16];
        // SAFETY: `got` holds 16 ≥ LANES f32, borrowed by nothing else.
        unsafe {
            s.store_ptr(
                got.as_mut_ptr(),
                s.neg_mul_add(s.load(&a), s.load(&b), s.load(&c)),
            )
        };
        for l in 0..S::LANES {
            assert_eq!(got[l], c[l] - a[l] * b[l], "{} lanes: lane {l}", S::LANES);
        }
    }

    #[test]
    fn neg_mul_add_on_every_available_path() {
        check_neg_mul_add(Scalar);
        check_neg_mul_add(Portable);
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(t) = Avx2::new() {
                check_neg_mul_add(t);
            }
            if let Some(t) = Avx512::new() {
                check_neg_mul_add(t);
            }
        }
    }

    /// `widen_add` of token `s` adds each lane, widened, to its own entry
    /// and leaves the entries past LANES alone (values whose f32 → f64
    /// widening and sum are exact, so equality is the right test).
    fn check_widen_add<S: Simd>(s: S) {
        let l = S::LANES;
        let lanes: Vec<f32> = (0..16).map(|i| 0.5 + i as f32 * 1.25e-3).collect();
        let mut acc: [f64; 16] = std::array::from_fn(|i| 1000.0 * i as f64);
        s.widen_add(s.load(&lanes), &mut acc);
        for (i, &a) in acc.iter().enumerate() {
            let want = 1000.0 * i as f64 + if i < l { f64::from(lanes[i]) } else { 0.0 };
            assert_eq!(a, want, "{l} lanes: entry {i}");
        }
    }

    #[test]
    fn widen_add_on_every_available_path() {
        check_widen_add(Scalar);
        check_widen_add(Portable);
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(t) = Avx2::new() {
                check_widen_add(t);
            }
            if let Some(t) = Avx512::new() {
                check_widen_add(t);
            }
        }
    }

    #[test]
    fn transpose_tile_on_every_available_path() {
        check_transpose(Scalar);
        check_transpose(Portable);
        #[cfg(target_arch = "x86_64")]
        {
            match Avx2::new() {
                Some(t) => check_transpose(t),
                None => eprintln!("skipped: no AVX2 + FMA on this CPU"),
            }
            match Avx512::new() {
                Some(t) => check_transpose(t),
                None => eprintln!("skipped: no AVX-512F on this CPU"),
            }
        }
    }
}
