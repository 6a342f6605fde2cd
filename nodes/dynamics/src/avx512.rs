//! The predictor's MLP on AVX-512: 32 rows at a time through every layer, the activations kept
//! feature-major (a row's value of one feature in one lane of a 16-wide register), each layer's
//! outputs 8 at a time in 16 accumulators (2 tiles of 16 rows x 8 outputs), ReLU on the way out.
//! For the report's network (3 hidden layers of 100) that is 2 FMAs per cycle from registers and
//! L1, where gemm's AVX2 kernels pack and unpack each small product. [`supported`] says whether
//! the CPU has AVX-512F; the predictor falls back to gemm otherwise, and a test checks the two
//! agree.
use crate::tiles::Layer;
use std::arch::x86_64::*;

/// Rows per tile: two registers of 16 lanes.
pub const TILE: usize = 32;

pub fn supported() -> bool {
    std::is_x86_feature_detected!("avx512f")
}

/// `dst[o][r] = relu?(b[o] + sum_i w[o][i] src[i][r])` for one tile of [`TILE`] rows, feature-major
/// (`src[i * TILE + r]`).
///
/// # Safety
/// The CPU must have AVX-512F ([`supported`]), and `src` must hold `din * TILE` values, `dst`
/// `dout * TILE`, `w` `dout * din` and `b` `dout` (the caller asserts them once per call of
/// [`forward`]).
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn layer_tile(l: &Layer, src: &[f32], dst: &mut [f32], relu: bool) {
    let (din, dout) = (l.din, l.dout);
    let zero = _mm512_setzero_ps();
    let mut o = 0;
    while o < dout {
        let k = (dout - o).min(8);
        let mut acc = [[zero; 2]; 8];
        for (j, a) in acc.iter_mut().enumerate().take(k) {
            let b = _mm512_set1_ps(*l.b.get_unchecked(o + j));
            *a = [b, b];
        }
        let wrow = l.w.as_ptr().add(o * din);
        for i in 0..din {
            let x0 = _mm512_loadu_ps(src.as_ptr().add(i * TILE));
            let x1 = _mm512_loadu_ps(src.as_ptr().add(i * TILE + 16));
            for (j, a) in acc.iter_mut().enumerate().take(k) {
                let w = _mm512_set1_ps(*wrow.add(j * din + i));
                a[0] = _mm512_fmadd_ps(w, x0, a[0]);
                a[1] = _mm512_fmadd_ps(w, x1, a[1]);
            }
        }
        for (j, a) in acc.iter().enumerate().take(k) {
            let (mut y0, mut y1) = (a[0], a[1]);
            if relu {
                y0 = _mm512_max_ps(y0, zero);
                y1 = _mm512_max_ps(y1, zero);
            }
            _mm512_storeu_ps(dst.as_mut_ptr().add((o + j) * TILE), y0);
            _mm512_storeu_ps(dst.as_mut_ptr().add((o + j) * TILE + 16), y1);
        }
        o += k;
    }
}

/// The network's outputs for `rows` (row-major, `rows.len() / din` rows) into `out` (row-major,
/// 3 a row); `cur`/`nxt` are scratch.
///
/// # Safety
/// The CPU must have AVX-512F ([`supported`]).
pub unsafe fn forward(
    layers: &[Layer],
    rows: &[f32],
    out: &mut [f32],
    cur: &mut Vec<f32>,
    nxt: &mut Vec<f32>,
) {
    // SAFETY: the caller vouches for AVX-512F; `tiles::forward` gives the tile function buffers
    // of `din * TILE` and `dout * TILE` values and checked the weights' lengths.
    crate::tiles::forward::<TILE>(layers, rows, out, cur, nxt, &|l, src, dst, relu| unsafe {
        layer_tile(l, src, dst, relu)
    })
}
