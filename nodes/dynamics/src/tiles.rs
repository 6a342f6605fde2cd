//! What the fused predictor kernels share ([`crate::avx512`], [`crate::avx2`]): a layer's
//! weights, and the walk over a batch in tiles of `T` rows, each tile feature-major (a row's
//! value of one feature in one lane) through every layer while it is in registers and L1.

/// One layer: `w` `[dout][din]` row-major, `b` `[dout]`.
pub struct Layer<'a> {
    pub w: &'a [f32],
    pub b: &'a [f32],
    pub din: usize,
    pub dout: usize,
}

/// One tile through one layer: `dst[o * T + r] = relu?(b[o] + sum_i w[o][i] src[i * T + r])`,
/// `src` `din * T` values, `dst` `dout * T`.
pub type TileFn<'f> = dyn Fn(&Layer, &[f32], &mut [f32], bool) + 'f;

/// The network's outputs for `rows` (row-major, `rows.len() / din` rows, a multiple of `T` or
/// not) into `out` (row-major, 3 a row); `cur`/`nxt` are scratch, grown to `widest * T`. Every
/// layer's weights are checked against its shape once, here, so `tile` may index unchecked.
pub fn forward<const T: usize>(
    layers: &[Layer],
    rows: &[f32],
    out: &mut [f32],
    cur: &mut Vec<f32>,
    nxt: &mut Vec<f32>,
    tile: &TileFn,
) {
    let din = layers[0].din;
    let dlast = layers.last().map_or(0, |l| l.dout);
    let n = rows.len() / din;
    assert!(
        out.len() >= n * dlast,
        "forward: {n} rows need {} outputs",
        n * dlast
    );
    for (k, l) in layers.iter().enumerate() {
        assert!(
            l.w.len() >= l.din * l.dout && l.b.len() >= l.dout,
            "layer {k}'s weights are shorter than {}x{}",
            l.dout,
            l.din
        );
        assert!(
            k == 0 || layers[k - 1].dout == l.din,
            "layer {k} takes {} inputs, layer {} gives {}",
            l.din,
            k - 1,
            layers[k - 1].dout
        );
    }
    let widest = layers.iter().map(|l| l.din.max(l.dout)).max().unwrap_or(0);
    cur.resize(widest * T, 0.0);
    nxt.resize(widest * T, 0.0);
    let last = layers.len() - 1;
    let mut start = 0;
    while start < n {
        let m = (n - start).min(T);
        // Feature-major input tile; rows past the end are zeros.
        for i in 0..din {
            for r in 0..T {
                cur[i * T + r] = if r < m {
                    rows[(start + r) * din + i]
                } else {
                    0.0
                };
            }
        }
        for (k, l) in layers.iter().enumerate() {
            // The tiles hold widest * T values, which covers din and dout of every layer.
            tile(l, &cur[..l.din * T], &mut nxt[..l.dout * T], k < last);
            std::mem::swap(cur, nxt);
        }
        for r in 0..m {
            for j in 0..dlast {
                out[(start + r) * dlast + j] = cur[j * T + r];
            }
        }
        start += m;
    }
}
