//! The predictor's MLP on AVX2 + FMA, for CPUs without AVX-512 (AMD EPYC before Zen 4, most
//! laptops): 16 rows at a time through every layer, feature-major as in [`crate::avx512`], each
//! layer's outputs 6 at a time in 12 accumulators (2 registers of 8 rows x 6 outputs), so that the
//! accumulators, the two input registers and the broadcast weight fit AVX2's 16 registers. Where
//! gemm packs and unpacks each small product, this keeps every operand in registers and L1. A
//! test checks it against gemm.
use crate::tiles::Layer;
use std::arch::x86_64::*;

/// Rows per tile: two registers of 8 lanes.
pub const TILE: usize = 16;
/// Outputs per pass over a tile's inputs.
const OUTS: usize = 6;

pub fn supported() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// `dst[o][r] = relu?(b[o] + sum_i w[o][i] src[i][r])` for one tile of [`TILE`] rows,
/// feature-major (`src[i * TILE + r]`): [`OUTS`] outputs a pass, the last pass the rest.
///
/// # Safety
/// The CPU must have AVX2 and FMA ([`supported`]), and `src` must hold `din * TILE` values, `dst`
/// `dout * TILE`, `w` `dout * din` and `b` `dout` (`tiles::forward` checks them once a call).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn layer_tile(l: &Layer, src: &[f32], dst: &mut [f32], relu: bool) {
    let mut o = 0;
    while o + OUTS <= l.dout {
        outputs::<OUTS>(l, src, dst, relu, o);
        o += OUTS;
    }
    // K a constant in each call, so that the accumulators stay in registers.
    match l.dout - o {
        1 => outputs::<1>(l, src, dst, relu, o),
        2 => outputs::<2>(l, src, dst, relu, o),
        3 => outputs::<3>(l, src, dst, relu, o),
        4 => outputs::<4>(l, src, dst, relu, o),
        5 => outputs::<5>(l, src, dst, relu, o),
        _ => {}
    }
}

/// Outputs `o..o + K` of one tile, in 2K accumulators.
///
/// # Safety
/// As for [`layer_tile`], and `o + K <= dout`.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn outputs<const K: usize>(l: &Layer, src: &[f32], dst: &mut [f32], relu: bool, o: usize) {
    let din = l.din;
    let zero = _mm256_setzero_ps();
    let mut acc = [[zero; 2]; K];
    for (j, a) in acc.iter_mut().enumerate() {
        let b = _mm256_set1_ps(*l.b.get_unchecked(o + j));
        *a = [b, b];
    }
    let wrow = l.w.as_ptr().add(o * din);
    for i in 0..din {
        let x0 = _mm256_loadu_ps(src.as_ptr().add(i * TILE));
        let x1 = _mm256_loadu_ps(src.as_ptr().add(i * TILE + 8));
        for (j, a) in acc.iter_mut().enumerate() {
            let w = _mm256_broadcast_ss(&*wrow.add(j * din + i));
            a[0] = _mm256_fmadd_ps(w, x0, a[0]);
            a[1] = _mm256_fmadd_ps(w, x1, a[1]);
        }
    }
    for (j, a) in acc.iter().enumerate() {
        let (mut y0, mut y1) = (a[0], a[1]);
        if relu {
            y0 = _mm256_max_ps(y0, zero);
            y1 = _mm256_max_ps(y1, zero);
        }
        _mm256_storeu_ps(dst.as_mut_ptr().add((o + j) * TILE), y0);
        _mm256_storeu_ps(dst.as_mut_ptr().add((o + j) * TILE + 8), y1);
    }
}

/// The network's outputs for `rows` (row-major, `rows.len() / din` rows) into `out` (row-major,
/// 3 a row); `cur`/`nxt` are scratch.
///
/// # Safety
/// The CPU must have AVX2 and FMA ([`supported`]).
pub unsafe fn forward(
    layers: &[Layer],
    rows: &[f32],
    out: &mut [f32],
    cur: &mut Vec<f32>,
    nxt: &mut Vec<f32>,
) {
    // SAFETY: the caller vouches for AVX2 and FMA; `tiles::forward` gives the tile function
    // buffers of `din * TILE` and `dout * TILE` values and checked the weights' lengths.
    crate::tiles::forward::<TILE>(layers, rows, out, cur, nxt, &|l, src, dst, relu| unsafe {
        layer_tile(l, src, dst, relu)
    })
}

/// `iters` rounds of 10 independent 8-wide FMA chains (160 flops a round) from registers: this
/// core's FMA peak, against which the kernel's speed is measured.
///
/// # Safety
/// The CPU must have AVX2 and FMA ([`supported`]).
#[target_feature(enable = "avx2,fma")]
pub unsafe fn fma_rounds(iters: usize) -> f32 {
    let (a, b) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
    let mut acc = [_mm256_set1_ps(1.0); 10];
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm256_fmadd_ps(*x, a, b);
        }
    }
    let mut lanes = [0.0f32; 8];
    let mut sum = _mm256_setzero_ps();
    for x in acc {
        sum = _mm256_add_ps(sum, x);
    }
    _mm256_storeu_ps(lanes.as_mut_ptr(), sum);
    lanes.iter().sum()
}

/// Flops of one [`fma_rounds`] round.
pub const FMA_ROUND_FLOPS: usize = 160;
