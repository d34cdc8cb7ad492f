//! The AVX2 versions of the walk kernel, picked at run time.

use super::*;
use std::arch::x86_64::*;

/// [`argmin_sum`] with two independent 8-lane chains of values and indices: for short
/// rows (a pruned subtree's few poses), where [`argmin_sum_rows`]'s last look at the
/// winning block costs more than the blends it saves.
#[target_feature(enable = "avx2")]
pub(super) fn argmin_sum(a: &[f32], b: &[f32]) -> (u32, f32) {
    sum_argmin::<false>(&mut [], a, b)
}

/// The first minimum of `a + b` (two 8-lane chains), storing the sums in `out` when
/// `STORE` (an inner node that is ranked itself).
#[inline]
#[target_feature(enable = "avx2")]
fn sum_argmin<const STORE: bool>(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
    let n = a.len().min(b.len());
    debug_assert!(n.is_multiple_of(8));
    assert!(!STORE || out.len() >= n);
    let mut best0 = _mm256_set1_ps(f32::INFINITY);
    let mut best1 = best0;
    let mut bi0 = _mm256_setzero_si256();
    let mut bi1 = bi0;
    let mut idx0 = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mut idx1 = _mm256_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15);
    let step = _mm256_set1_epi32(16);
    let mut k = 0;
    while k + 16 <= n {
        // SAFETY: k + 16 <= n, both inputs hold at least n values and, when storing, `out`
        // too (asserted above).
        unsafe {
            let v0 = _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
            let v1 =
                _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k + 8)), _mm256_loadu_ps(b.as_ptr().add(k + 8)));
            if STORE {
                _mm256_storeu_ps(out.as_mut_ptr().add(k), v0);
                _mm256_storeu_ps(out.as_mut_ptr().add(k + 8), v1);
            }
            let lt0 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v0, best0));
            let lt1 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v1, best1));
            best0 = _mm256_min_ps(v0, best0);
            best1 = _mm256_min_ps(v1, best1);
            bi0 = _mm256_blendv_epi8(bi0, idx0, lt0);
            bi1 = _mm256_blendv_epi8(bi1, idx1, lt1);
        }
        idx0 = _mm256_add_epi32(idx0, step);
        idx1 = _mm256_add_epi32(idx1, step);
        k += 16;
    }
    if k + 8 <= n {
        // SAFETY: k + 8 <= n, as above.
        unsafe {
            let v0 = _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
            if STORE {
                _mm256_storeu_ps(out.as_mut_ptr().add(k), v0);
            }
            let lt0 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v0, best0));
            best0 = _mm256_min_ps(v0, best0);
            bi0 = _mm256_blendv_epi8(bi0, idx0, lt0);
        }
    }
    reduce(best0, bi0, best1, bi1)
}

/// [`super::argmin_sum`] of `a` (`n` values, a multiple of 16) against each of `R` rows,
/// the r-th `rows[r · stride..][..n]`, the loads of `a` shared: the leaves of one parent,
/// most of the walk at small m.
///
/// Each lane keeps the smallest sum of its pair of values in every block of 16 and the
/// first block where that was smallest: a compare and a blend per 16 values, not per 8.
/// The winning block (smallest sum, then the smallest block, as [`reduce`] picks) holds
/// the first minimum, which a last look at its 16 sums finds: the sums are computed the
/// same way twice, so the minimum is found bit for bit.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn argmin_sum_rows<const R: usize>(a: &[f32], rows: &[f32], stride: usize) -> [(u32, f32); R] {
    let n = a.len();
    assert!(n.is_multiple_of(16) && n <= stride && rows.len() >= (R - 1) * stride + n);
    let mut best = [_mm256_set1_ps(f32::INFINITY); R];
    let mut bi = [_mm256_setzero_si256(); R];
    let mut blk = _mm256_setzero_si256();
    let one = _mm256_set1_epi32(1);
    let (pa, pr) = (a.as_ptr(), rows.as_ptr());
    let mut k = 0;
    while k + 16 <= n {
        // SAFETY: k + 16 <= n; `a` holds n values and row r n from r · stride (asserted).
        unsafe {
            let p0 = _mm256_loadu_ps(pa.add(k));
            let p1 = _mm256_loadu_ps(pa.add(k + 8));
            for r in 0..R {
                let v0 = _mm256_add_ps(p0, _mm256_loadu_ps(pr.add(r * stride + k)));
                let v1 = _mm256_add_ps(p1, _mm256_loadu_ps(pr.add(r * stride + k + 8)));
                // ties within the block: either is the block's value, the same bits
                let v = _mm256_min_ps(v0, v1);
                let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v, best[r]));
                best[r] = _mm256_min_ps(v, best[r]);
                bi[r] = _mm256_blendv_epi8(bi[r], blk, lt);
            }
        }
        blk = _mm256_add_epi32(blk, one);
        k += 16;
    }
    let mut out = reduce_rows(best, bi);
    for (r, o) in out.iter_mut().enumerate() {
        let (b, v) = *o;
        let at = b as usize * 16;
        // SAFETY: block b starts at a multiple of 16 below n (n ≥ 16: the loop ran).
        let mask = unsafe {
            let m = _mm256_set1_ps(v);
            let s0 = _mm256_add_ps(_mm256_loadu_ps(pa.add(at)), _mm256_loadu_ps(pr.add(r * stride + at)));
            let s1 =
                _mm256_add_ps(_mm256_loadu_ps(pa.add(at + 8)), _mm256_loadu_ps(pr.add(r * stride + at + 8)));
            let e0 = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(s0, m)) as u32;
            let e1 = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(s1, m)) as u32;
            e0 | (e1 << 8)
        };
        debug_assert!(mask != 0, "the block's minimum is one of its sums");
        *o = ((at as u32) + mask.trailing_zeros().min(15), v);
    }
    out
}

/// [`argmin_sum_rows`] for short rows (a pruned subtree's few poses): per-lane index
/// chains as [`argmin_sum`], one per row, the loads of `a` shared, the rows' reductions
/// independent.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn argmin_sum_rows_short<const R: usize>(
    a: &[f32],
    rows: &[f32],
    stride: usize,
) -> [(u32, f32); R] {
    let n = a.len();
    assert!(n.is_multiple_of(8) && n <= stride && rows.len() >= (R - 1) * stride + n);
    let mut best = [_mm256_set1_ps(f32::INFINITY); R];
    let mut bi = [_mm256_setzero_si256(); R];
    let mut idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let step = _mm256_set1_epi32(8);
    let (pa, pr) = (a.as_ptr(), rows.as_ptr());
    let mut k = 0;
    while k + 8 <= n {
        // SAFETY: k + 8 <= n; `a` holds n values and row r n from r · stride (asserted).
        unsafe {
            let p = _mm256_loadu_ps(pa.add(k));
            for r in 0..R {
                let v = _mm256_add_ps(p, _mm256_loadu_ps(pr.add(r * stride + k)));
                let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v, best[r]));
                best[r] = _mm256_min_ps(v, best[r]);
                bi[r] = _mm256_blendv_epi8(bi[r], idx, lt);
            }
        }
        idx = _mm256_add_epi32(idx, step);
        k += 8;
    }
    reduce_rows(best, bi)
}

/// [`reduce`] of each of `R` chains, up to four at a time in one tournament of their
/// lanes (the same first minimum of each, in fewer steps).
#[inline]
#[target_feature(enable = "avx2")]
fn reduce_rows<const R: usize>(best: [__m256; R], bi: [__m256i; R]) -> [(u32, f32); R] {
    if R == 1 {
        return std::array::from_fn(|r| reduce(best[r], bi[r], best[r], bi[r]));
    }
    let g = |r: usize| if r < R { (best[r], bi[r]) } else { (best[0], bi[0]) };
    let mut out = [(0u32, 0f32); R];
    for c in (0..R).step_by(4) {
        let four = reduce4([g(c), g(c + 1), g(c + 2), g(c + 3)]);
        for (r, o) in out.iter_mut().enumerate().skip(c).take(4) {
            *o = four[r - c];
        }
    }
    out
}

/// The first minimum of each of four chains: the lanes of two chains halved into one
/// register, then within each half, as [`reduce`] does for one.
#[inline]
#[target_feature(enable = "avx2")]
fn reduce4(c: [(__m256, __m256i); 4]) -> [(u32, f32); 4] {
    let ps = _mm256_castsi256_ps;
    let si = _mm256_castps_si256;
    // [0.lo, 1.lo] against [0.hi, 1.hi]; [2.lo, 3.lo] against [2.hi, 3.hi]
    let half = |(a, ia): (__m256, __m256i), (b, ib): (__m256, __m256i)| {
        pick(
            _mm256_permute2f128_ps::<0x20>(a, b),
            _mm256_permute2f128_si256::<0x20>(ia, ib),
            _mm256_permute2f128_ps::<0x31>(a, b),
            _mm256_permute2f128_si256::<0x31>(ia, ib),
        )
    };
    let (v01, i01) = half(c[0], c[1]);
    let (v23, i23) = half(c[2], c[3]);
    // per 128-bit half: [01.0, 01.1, 23.0, 23.1] against [01.2, 01.3, 23.2, 23.3]
    let (w, iw) = pick(
        _mm256_shuffle_ps::<0b01_00_01_00>(v01, v23),
        si(_mm256_shuffle_ps::<0b01_00_01_00>(ps(i01), ps(i23))),
        _mm256_shuffle_ps::<0b11_10_11_10>(v01, v23),
        si(_mm256_shuffle_ps::<0b11_10_11_10>(ps(i01), ps(i23))),
    );
    // [w0, w2] against [w1, w3]: lanes 0, 1, 4, 5 hold chains 0, 2, 1, 3
    let (z, iz) = pick(
        _mm256_shuffle_ps::<0b10_00_10_00>(w, w),
        si(_mm256_shuffle_ps::<0b10_00_10_00>(ps(iw), ps(iw))),
        _mm256_shuffle_ps::<0b11_01_11_01>(w, w),
        si(_mm256_shuffle_ps::<0b11_01_11_01>(ps(iw), ps(iw))),
    );
    let (mut v, mut i) = ([0f32; 8], [0u32; 8]);
    // SAFETY: two stores of 8 lanes into arrays of 8.
    unsafe {
        _mm256_storeu_ps(v.as_mut_ptr(), z);
        _mm256_storeu_si256(i.as_mut_ptr().cast(), iz);
    }
    [(i[0], v[0]), (i[4], v[4]), (i[1], v[1]), (i[5], v[5])]
}

/// Left-packing permutations: `PACK[m]` lists the set bits of `m`, then zeros.
static PACK: [[u32; 8]; 256] = {
    let mut t = [[0u32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut b, mut k) = (0, 0);
        while b < 8 {
            if m & (1 << b) != 0 {
                t[m][k] = b as u32;
                k += 1;
            }
            b += 1;
        }
        m += 1;
    }
    t
};

/// [`super::keep_poses`], eight poses at a time: the bounds gathered by pose, the kept
/// positions packed with a permutation; the same f32 operations, so the same poses.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn keep_poses(c: &Check<'_>, keep: &mut [u32]) -> usize {
    let Check { sums, sj, idx, n, bounds, at, pp, margin } = *c;
    let n8 = n.div_ceil(8) * 8;
    assert!(sums.len() >= n8 && idx.len() >= n8 && keep.len() >= n8 && pp > 0);
    assert!(at.iter().all(|&a| a + pp <= bounds.len()));
    let (vsj, vm) = (_mm256_set1_ps(sj), _mm256_set1_ps(margin));
    let top = _mm256_set1_epi32(pp as i32 - 1);
    let mut kept = 0;
    let mut q = 0;
    while q < n {
        // SAFETY: q + 8 ≤ n8 ≤ the lengths of sums, idx and keep (asserted), kept ≤ q; the
        // gathered indices are clamped below pp and each bound row holds pp values.
        unsafe {
            let base = _mm256_sub_ps(_mm256_loadu_ps(sums.as_ptr().add(q)), vsj);
            let iv = _mm256_min_epu32(_mm256_loadu_si256(idx.as_ptr().add(q).cast()), top);
            let mut loses = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
            for &a in at {
                let b = _mm256_i32gather_ps::<4>(bounds.as_ptr().add(a), iv);
                loses = _mm256_and_ps(loses, _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_add_ps(base, b), vm));
            }
            let mut m = !(_mm256_movemask_ps(loses) as u32) & 0xff;
            if n - q < 8 {
                m &= (1 << (n - q)) - 1;
            }
            let lanes = _mm256_add_epi32(
                _mm256_set1_epi32(q as i32),
                _mm256_loadu_si256(PACK[m as usize].as_ptr().cast()),
            );
            _mm256_storeu_si256(keep.as_mut_ptr().add(kept).cast(), lanes);
            kept += m.count_ones() as usize;
        }
        q += 8;
    }
    kept
}

/// Tie-aware reduction of two chains in registers: smaller value wins, equal values take
/// the smaller index (the first minimum, as the scalar loop).
#[inline]
#[target_feature(enable = "avx2")]
fn reduce(best0: __m256, bi0: __m256i, best1: __m256, bi1: __m256i) -> (u32, f32) {
    let (mut best, mut bi) = pick(best0, bi0, best1, bi1);
    let o = _mm256_permute2f128_ps::<1>(best, best);
    let oi = _mm256_permute2f128_si256::<1>(bi, bi);
    (best, bi) = pick(best, bi, o, oi);
    let o = _mm256_permute_ps::<0b0100_1110>(best);
    let oi = _mm256_castps_si256(_mm256_permute_ps::<0b0100_1110>(_mm256_castsi256_ps(bi)));
    (best, bi) = pick(best, bi, o, oi);
    let o = _mm256_permute_ps::<0b1011_0001>(best);
    let oi = _mm256_castps_si256(_mm256_permute_ps::<0b1011_0001>(_mm256_castsi256_ps(bi)));
    (best, bi) = pick(best, bi, o, oi);
    (_mm256_cvtsi256_si32(bi) as u32, _mm256_cvtss_f32(best))
}

/// Lane-wise: `(b, i)` where `b < a` or (`b == a` and `ib < ia`), else `(a, ia)`.
#[inline]
#[target_feature(enable = "avx2")]
fn pick(a: __m256, ia: __m256i, b: __m256, ib: __m256i) -> (__m256, __m256i) {
    let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(b, a));
    let eq = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_EQ_OQ>(b, a));
    let i = _mm256_blendv_epi8(ia, ib, lt);
    let i = _mm256_blendv_epi8(i, _mm256_min_epu32(ia, ib), eq);
    (_mm256_min_ps(a, b), i)
}

/// [`super::add_into`] with AVX2 intrinsics: the same sums (one f32 add each). The
/// portable loop is not vectorised where it is inlined into the walk (its output and
/// inputs are parts of one buffer there), and at m = 3 the inner nodes' adds took a
/// quarter of the search.
#[target_feature(enable = "avx2")]
pub(super) fn add_into(out: &mut [f32], a: &[f32], b: &[f32]) {
    let n = out.len().min(a.len()).min(b.len());
    let mut k = 0;
    while k + 8 <= n {
        // SAFETY: k + 8 <= n and the three slices hold at least n values.
        unsafe {
            let v = _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
            _mm256_storeu_ps(out.as_mut_ptr().add(k), v);
        }
        k += 8;
    }
}

/// [`super::add_argmin`] with AVX2 intrinsics: the same sums and the same first minimum.
#[target_feature(enable = "avx2")]
pub(super) fn add_argmin(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
    sum_argmin::<true>(out, a, b)
}

#[target_feature(enable = "avx2,fma")]
pub(super) fn walk_block_avx2(
    w: &mut Walk,
    t: &PoseTable,
    pass: &Pass,
    block: &Block,
    sink: &mut Sink<'_>,
    q: &[[f32; 3]],
) {
    walk_block::<true>(w, t, pass, block, sink, q)
}
