//! One training step as a fused pass: forward and backward through the hash encoding, the density
//! and colour MLPs, the compositing and the losses, with hand-written gradients, in buffers that are
//! reused from step to step. The network is tiny (64 wide), so candle's autograd spent most of a step
//! allocating, page-faulting and mapping elementwise closures; tiny-cuda-nn fuses its MLPs for the
//! same reason. The matrix products go through `gemm`, the kernel candle's CPU matmul uses.
//! `Nerf::graph_loss` builds the same loss with candle ops and autograd; a test checks the two agree.
//! It depends on the encodings alone (`ops`, `sh`), not on the model; the training loop depends on it.
use crate::ops::{Composite, HashEncode};
use crate::sh::sh4;
use rayon::prelude::*;

/// The network's parameters, row-major: `w1` [E, H], `w2` [H, G], `c1` [G + 16, H], `c2` [H, H],
/// `c3` [H, 3] (E = levels x features, G = geo features).
pub struct Net<'a> {
    pub encoder: &'a HashEncode,
    pub table: &'a [f32],
    pub w1: &'a [f32],
    pub w2: &'a [f32],
    pub c1: &'a [f32],
    pub c2: &'a [f32],
    pub c3: &'a [f32],
    pub hidden: usize,
    pub geo: usize,
    pub density_bias: f32,
}

/// One batch: samples in the hash grid's unit cube with their view directions and ray layout, each
/// ray's target colour (over its background), background and alpha, and the solid prior's points.
pub struct Batch<'a> {
    pub pos: &'a [f32],
    pub dirs: &'a [f32],
    pub composite: &'a Composite,
    pub target: &'a [f32],
    pub bg: &'a [f32],
    pub alpha: &'a [f32],
    pub inside: &'a [f32],
    /// Each sample's photo-consistency cost (empty: none), composited along its ray.
    pub photo: &'a [f32],
}

/// The loss terms' weights (see `nerf::TrainConfig`); `haze_dt` is the ray step the haze penalty scales by.
#[derive(Debug, Clone, Copy)]
pub struct LossWeights {
    pub alpha: f64,
    pub haze: f64,
    pub haze_dt: f32,
    pub solid: f64,
    pub photo: f64,
}

/// The density the solid prior asks for just inside a surface (well above the report's tau = 1).
pub const SOLID_SIGMA: f32 = 20.0;

/// Densities below this count as haze for `haze_weight`.
pub const HAZE_SIGMA: f32 = 10.0;

/// Gradients, in the parameters' layouts.
#[derive(Debug, Default, Clone)]
pub struct Grads {
    pub table: Vec<f32>,
    pub w1: Vec<f32>,
    pub w2: Vec<f32>,
    pub c1: Vec<f32>,
    pub c2: Vec<f32>,
    pub c3: Vec<f32>,
}

/// Activations and their gradients, kept between steps so their pages are not mapped afresh.
#[derive(Default)]
pub struct Workspace {
    all: Vec<f32>,
    enc: Vec<f32>,
    a1: Vec<f32>,
    head: Vec<f32>,
    x: Vec<f32>,
    a2: Vec<f32>,
    a3: Vec<f32>,
    rgb: Vec<f32>,
    sigma: Vec<f32>,
    d_a3: Vec<f32>,
    d_a2: Vec<f32>,
    d_x: Vec<f32>,
    d_head: Vec<f32>,
    d_a1: Vec<f32>,
    d_enc: Vec<f32>,
    pub grads: Grads,
}

/// Rows per task of the row-parallel products.
const ROWS: usize = 2048;

/// `v` at length `n`, its old values left in place: every caller overwrites them all (or zeroes).
fn resize(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    v.resize(n, 0.0);
    v
}

/// The elements a `rows` x `cols` operand with row stride `rs` and column stride `cs` spans.
fn span(rows: usize, cols: usize, rs: isize, cs: isize) -> usize {
    assert!(rs >= 0 && cs >= 0, "gemm: negative strides ({rs}, {cs})");
    if rows == 0 || cols == 0 {
        0
    } else {
        (rows - 1) * rs as usize + (cols - 1) * cs as usize + 1
    }
}

/// One gemm call, single-threaded: `dst[m, n] = (accumulate ? dst : 0) + lhs[m, k] rhs[k, n]`, every
/// operand given by its row and column strides. Panics if an operand's slice is shorter than its
/// shape and strides span.
#[allow(clippy::too_many_arguments)]
fn gemm_into(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    lhs: &[f32],
    lhs_rs: isize,
    lhs_cs: isize,
    rhs: &[f32],
    rhs_rs: isize,
    rhs_cs: isize,
    accumulate: bool,
) {
    // gemm reads and writes through raw pointers, unchecked: bound all three operands once per call.
    assert!(
        dst.len() >= span(m, n, dst_rs as isize, 1),
        "gemm: dst of {} values for [{m}, {n}] at row stride {dst_rs}",
        dst.len()
    );
    assert!(
        lhs.len() >= span(m, k, lhs_rs, lhs_cs),
        "gemm: lhs of {} values for [{m}, {k}] at strides ({lhs_rs}, {lhs_cs})",
        lhs.len()
    );
    assert!(
        rhs.len() >= span(k, n, rhs_rs, rhs_cs),
        "gemm: rhs of {} values for [{k}, {n}] at strides ({rhs_rs}, {rhs_cs})",
        rhs.len()
    );
    // SAFETY: the asserts above keep every element the strides address inside its slice, and dst
    // does not alias lhs or rhs (it is a distinct &mut).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs,
            lhs_rs,
            rhs.as_ptr(),
            rhs_cs,
            rhs_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

/// `c[m, n] = a[m, k] b[k, n]`, rows in parallel.
fn mm(c: &mut [f32], a: &[f32], b: &[f32], k: usize, n: usize) {
    c.par_chunks_mut(ROWS * n)
        .zip(a.par_chunks(ROWS * k))
        .for_each(|(c, a)| {
            gemm_into(
                a.len() / k,
                n,
                k,
                c,
                n,
                a,
                k as isize,
                1,
                b,
                n as isize,
                1,
                false,
            )
        });
}

/// `c[m, n] = a[m, k] b^T` for `b` stored [n, k], rows in parallel.
fn mm_nt(c: &mut [f32], a: &[f32], b: &[f32], k: usize, n: usize) {
    c.par_chunks_mut(ROWS * n)
        .zip(a.par_chunks(ROWS * k))
        .for_each(|(c, a)| {
            gemm_into(
                a.len() / k,
                n,
                k,
                c,
                n,
                a,
                k as isize,
                1,
                b,
                1,
                k as isize,
                false,
            )
        });
}

/// `c[m, n] = a^T b` for `a` stored [r, m] and `b` [r, n] (a weight's gradient: the sum over rows r),
/// partial sums over row blocks in parallel.
fn mm_tn(c: &mut Vec<f32>, a: &[f32], b: &[f32], m: usize, n: usize) {
    let part = |(a, b): (&[f32], &[f32])| {
        let mut p = vec![0f32; m * n];
        gemm_into(
            m,
            n,
            a.len() / m,
            &mut p,
            n,
            a,
            1,
            m as isize,
            b,
            n as isize,
            1,
            false,
        );
        p
    };
    let sum = a
        .par_chunks(4 * ROWS * m)
        .zip(b.par_chunks(4 * ROWS * n))
        .map(part)
        .reduce(
            || vec![0f32; m * n],
            |mut x, y| {
                x.iter_mut().zip(&y).for_each(|(x, y)| *x += y);
                x
            },
        );
    *c = sum;
}

/// Elements per task of the elementwise loops.
const CHUNK: usize = 1 << 14;

/// Backward through `out = input w` (`input` [rows, k], `w` [k, n]): the weight's gradient into
/// `grad_w` and the input's into `d_in`.
fn linear_back(
    grad_w: &mut Vec<f32>,
    d_in: &mut Vec<f32>,
    input: &[f32],
    d_out: &[f32],
    w: &[f32],
    k: usize,
    n: usize,
) {
    mm_tn(grad_w, input, d_out, k, n);
    let d = resize(d_in, input.len());
    mm_nt(d, d_out, w, n, k);
}

fn relu_in_place(v: &mut [f32]) {
    v.par_chunks_mut(CHUNK)
        .for_each(|c| c.iter_mut().for_each(|x| *x = x.max(0.0)));
}

/// `d *= (a > 0)`: the gradient through a ReLU whose output is `a`.
fn relu_back(d: &mut [f32], a: &[f32]) {
    d.par_chunks_mut(CHUNK)
        .zip(a.par_chunks(CHUNK))
        .for_each(|(d, a)| {
            d.iter_mut().zip(a).for_each(|(d, &a)| {
                if a <= 0.0 {
                    *d = 0.0
                }
            })
        });
}

/// The losses of one step, with the photometric MSE alone (for the PSNR) and the total.
#[derive(Debug, Clone, Copy)]
pub struct StepLoss {
    pub mse: f64,
    pub total: f64,
}

/// Forward and backward for one batch; the gradients are left in `ws.grads`.
pub fn train_step(net: &Net, batch: &Batch, w: LossWeights, ws: &mut Workspace) -> StepLoss {
    let (h, g) = (net.hidden, net.geo);
    let e = net.w1.len() / h;
    let n = batch.pos.len() / 3;
    let mi = batch.inside.len() / 3;
    let p = n + mi;
    let r = batch.composite.samples.rays.len();
    let gx = g + 16;
    // The density MLP runs on the samples and the solid prior's points together.
    let all = resize(&mut ws.all, 3 * p);
    all[..3 * n].copy_from_slice(batch.pos);
    all[3 * n..].copy_from_slice(batch.inside);
    let enc = resize(&mut ws.enc, p * e);
    net.encoder.forward_slice(&ws.all, net.table, enc);
    let a1 = resize(&mut ws.a1, p * h);
    mm(a1, &ws.enc, net.w1, e, h);
    relu_in_place(a1);
    let head = resize(&mut ws.head, p * g);
    mm(head, &ws.a1, net.w2, h, g);
    let bias = net.density_bias;
    let logit = |v: f32| (v + bias).clamp(-15.0, 15.0);
    let sigma = resize(&mut ws.sigma, n);
    sigma
        .par_chunks_mut(CHUNK)
        .zip(ws.head.par_chunks(CHUNK * g))
        .for_each(|(s, hd)| {
            s.iter_mut()
                .zip(hd.chunks(g))
                .for_each(|(s, hd)| *s = logit(hd[0]).exp())
        });
    // Colour MLP on [geo features, SH(direction)].
    let x = resize(&mut ws.x, n * gx);
    x.par_chunks_mut(ROWS * gx)
        .zip(ws.head.par_chunks(ROWS * g))
        .zip(batch.dirs.par_chunks(ROWS * 3))
        .for_each(|((x, hd), d)| {
            for ((x, hd), d) in x.chunks_mut(gx).zip(hd.chunks(g)).zip(d.chunks(3)) {
                x[..g].copy_from_slice(hd);
                sh4([d[0], d[1], d[2]], &mut x[g..]);
            }
        });
    let a2 = resize(&mut ws.a2, n * h);
    mm(a2, &ws.x, net.c1, gx, h);
    relu_in_place(a2);
    let a3 = resize(&mut ws.a3, n * h);
    mm(a3, &ws.a2, net.c2, h, h);
    relu_in_place(a3);
    let rgb = resize(&mut ws.rgb, n * 3);
    mm(rgb, &ws.a3, net.c3, h, 3);
    rgb.par_chunks_mut(CHUNK).for_each(|c| {
        c.iter_mut()
            .for_each(|o| *o = 0.5 * ((0.5 * *o).tanh() + 1.0))
    });
    let comp = batch.composite;
    let out = comp.forward_slice(&ws.sigma, &ws.rgb);

    // Losses and their gradients with respect to each ray's colour and opacity.
    let mut d_out = vec![0f32; 4 * r];
    let (mut mse, mut alpha_l1) = (0f64, 0f64);
    for k in 0..r {
        let a = out[4 * k + 3];
        let mut d_a = 0f32;
        for c in 0..3 {
            let bg = batch.bg[3 * k + c];
            let err = out[4 * k + c] + bg * (1.0 - a) - batch.target[3 * k + c];
            mse += (err as f64).powi(2);
            let d = 2.0 * err / (3 * r) as f32;
            d_out[4 * k + c] = d;
            d_a -= d * bg;
        }
        let da = a - batch.alpha[k];
        alpha_l1 += da.abs() as f64;
        let sign = if da > 0.0 {
            1.0
        } else if da < 0.0 {
            -1.0
        } else {
            0.0
        };
        d_out[4 * k + 3] = d_a + (w.alpha as f32) * sign / r as f32;
    }
    mse /= (3 * r) as f64;
    let mut total = mse + w.alpha * alpha_l1 / r as f64;
    let (mut d_sigma, d_rgb) = comp.backward_slice(&ws.sigma, &ws.rgb, &out, &d_out);
    if w.photo > 0.0 && batch.photo.len() == n {
        // The expected cost along each ray: the cost composited as a colour (no gradient to it).
        let cost: Vec<f32> = batch.photo.iter().flat_map(|&c| [c, 0.0, 0.0]).collect();
        let acc = comp.forward_slice(&ws.sigma, &cost);
        total += w.photo * (0..r).map(|k| acc[4 * k] as f64).sum::<f64>() / r as f64;
        let mut d_acc = vec![0f32; 4 * r];
        for k in 0..r {
            d_acc[4 * k] = (w.photo / r as f64) as f32;
        }
        let (d_s, _) = comp.backward_slice(&ws.sigma, &cost, &acc, &d_acc);
        d_sigma.iter_mut().zip(&d_s).for_each(|(a, b)| *a += b);
    }
    if w.haze > 0.0 {
        let scale = w.haze * w.haze_dt as f64;
        total += scale
            * ws.sigma
                .iter()
                .map(|&s| s.clamp(0.0, HAZE_SIGMA) as f64)
                .sum::<f64>()
            / n as f64;
        let d = (scale / n as f64) as f32;
        d_sigma.iter_mut().zip(&ws.sigma).for_each(|(ds, &s)| {
            if s < HAZE_SIGMA {
                *ds += d
            }
        });
    }

    // Colour MLP, backwards.
    let mut d_o = d_rgb;
    d_o.par_chunks_mut(CHUNK)
        .zip(ws.rgb.par_chunks(CHUNK))
        .for_each(|(d, c)| d.iter_mut().zip(c).for_each(|(d, &c)| *d *= c * (1.0 - c)));
    linear_back(&mut ws.grads.c3, &mut ws.d_a3, &ws.a3, &d_o, net.c3, h, 3);
    relu_back(&mut ws.d_a3, &ws.a3);
    linear_back(
        &mut ws.grads.c2,
        &mut ws.d_a2,
        &ws.a2,
        &ws.d_a3,
        net.c2,
        h,
        h,
    );
    relu_back(&mut ws.d_a2, &ws.a2);
    linear_back(
        &mut ws.grads.c1,
        &mut ws.d_x,
        &ws.x,
        &ws.d_a2,
        net.c1,
        gx,
        h,
    );

    // Density head: the colour MLP's share, sigma's logit, and the solid prior on the inside points.
    let d_head = resize(&mut ws.d_head, p * g);
    d_head[n * g..].fill(0.0);
    let solid_target = SOLID_SIGMA.ln();
    let mut solid = 0f64;
    for i in 0..p {
        // sigma = exp(clamp(raw, -15, 15)): no gradient where the clamp holds.
        let raw = ws.head[i * g] + bias;
        if i < n {
            d_head[i * g..(i + 1) * g].copy_from_slice(&ws.d_x[i * gx..i * gx + g]);
            if raw > -15.0 && raw < 15.0 {
                d_head[i * g] += d_sigma[i] * ws.sigma[i];
            }
        } else if w.solid > 0.0 {
            let short = (solid_target - raw).max(0.0);
            solid += (short as f64).powi(2);
            d_head[i * g] = -2.0 * (w.solid as f32) * short / mi as f32;
        }
    }
    if mi > 0 && w.solid > 0.0 {
        total += w.solid * solid / mi as f64;
    }
    linear_back(
        &mut ws.grads.w2,
        &mut ws.d_a1,
        &ws.a1,
        &ws.d_head,
        net.w2,
        h,
        g,
    );
    relu_back(&mut ws.d_a1, &ws.a1);
    linear_back(
        &mut ws.grads.w1,
        &mut ws.d_enc,
        &ws.enc,
        &ws.d_a1,
        net.w1,
        e,
        h,
    );
    let table = resize(&mut ws.grads.table, net.table.len());
    table.fill(0.0);
    net.encoder.backward_into(&ws.all, &ws.d_enc, table);
    StepLoss { mse, total }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gemm wrapper against a naive product in the three layouts the step uses, and its bounds
    /// asserts: an operand shorter than its shape and strides span is refused before gemm reads it.
    #[test]
    fn gemm_into_multiplies_and_refuses_short_operands() {
        let (m, k, n) = (37, 5, 6);
        let a: Vec<f32> = (0..m * k).map(|i| (i % 11) as f32 * 0.5 - 2.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| 1.0 - (i % 7) as f32 * 0.25).collect();
        let naive: Vec<f32> = (0..m * n)
            .map(|ij| (0..k).map(|p| a[ij / n * k + p] * b[p * n + ij % n]).sum())
            .collect();
        let close = |c: &[f32]| {
            c.len() == naive.len()
                && c.iter()
                    .zip(&naive)
                    .all(|(x, y)| (x - y).abs() <= 1e-5 * (1.0 + y.abs()))
        };
        let mut c = vec![0f32; m * n];
        mm(&mut c, &a, &b, k, n);
        assert!(close(&c), "mm {c:?}");
        // b stored transposed, [n, k].
        let bt: Vec<f32> = (0..n * k).map(|jp| b[(jp % k) * n + jp / k]).collect();
        mm_nt(&mut c, &a, &bt, k, n);
        assert!(close(&c), "mm_nt {c:?}");
        // a stored transposed, [k, m]: (a^T)^T b = a b.
        let at: Vec<f32> = (0..k * m).map(|pi| a[(pi % m) * k + pi / m]).collect();
        let mut c2 = Vec::new();
        mm_tn(&mut c2, &at, &b, m, n);
        assert!(close(&c2), "mm_tn {c2:?}");
        let short_lhs = std::panic::catch_unwind(|| {
            gemm_into(
                m,
                n,
                k,
                &mut vec![0f32; m * n],
                n,
                &a[..m * k - 1],
                k as isize,
                1,
                &b,
                n as isize,
                1,
                false,
            )
        });
        let short_rhs = std::panic::catch_unwind(|| {
            gemm_into(
                m,
                n,
                k,
                &mut vec![0f32; m * n],
                n,
                &a,
                k as isize,
                1,
                &b[..k * n - 1],
                n as isize,
                1,
                false,
            )
        });
        let short_dst = std::panic::catch_unwind(|| {
            gemm_into(
                m,
                n,
                k,
                &mut vec![0f32; m * n - 1],
                n,
                &a,
                k as isize,
                1,
                &b,
                n as isize,
                1,
                false,
            )
        });
        assert!(short_lhs.is_err() && short_rhs.is_err() && short_dst.is_err());
    }
}
