//! Batched prediction without candle: the normalisation folded into the first and last layers,
//! the batch cut into chunks that go through every layer while they are in cache, each layer one
//! `gemm` call (the kernel candle's CPU matmul uses) writing onto its bias, ReLU in place, the
//! chunks on rayon's threads. A test checks it against the candle network it was trained as.
use crate::model::{ModelError, ModelKind, Sidecar, Weights};
use planar::{Pose2, PushAction};
use rayon::prelude::*;
use std::path::Path;

thread_local! {
    /// Each thread's two activation buffers, kept between calls.
    static SCRATCH: std::cell::RefCell<(Vec<f32>, Vec<f32>)> = const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// Rows per chunk: 256 rows of 100 activations are 100 kB, in L2 with the weights.
const CHUNK: usize = 256;

#[derive(Debug, Clone)]
struct Layer {
    /// `[out][in]`, row-major.
    w: Vec<f32>,
    b: Vec<f32>,
    din: usize,
    dout: usize,
}

/// Which kernel runs the layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// One `gemm` call a layer (any CPU).
    Gemm,
    /// The fused AVX-512 tiles of [`crate::avx512`] (CPUs with AVX-512F).
    Avx512,
    /// The fused AVX2 + FMA tiles of [`crate::avx2`] (CPUs with both).
    Avx2,
}

impl Kernel {
    /// Whether this CPU runs it.
    pub fn supported(self) -> bool {
        match self {
            Kernel::Gemm => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => crate::avx512::supported(),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => crate::avx2::supported(),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// This machine's single-precision FMA peak on all of rayon's threads (GFLOP/s): independent
/// AVX2 FMA chains from registers, the median of 5 runs of `iters` rounds a thread; `None` on a
/// CPU without AVX2 and FMA. What [`Predictor::flops_per_row`] rows should take at best.
pub fn fma_peak_gflops(iters: usize) -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    if crate::avx2::supported() {
        let threads = rayon::current_num_threads();
        let mut runs: Vec<f64> = (0..5)
            .map(|_| {
                let t = std::time::Instant::now();
                let s: f32 = (0..threads)
                    .into_par_iter()
                    // SAFETY: `avx2::supported` said the CPU has AVX2 and FMA.
                    .map(|_| unsafe { crate::avx2::fma_rounds(iters) })
                    .sum();
                std::hint::black_box(s);
                let flops = (threads * iters * crate::avx2::FMA_ROUND_FLOPS) as f64;
                flops / t.elapsed().as_secs_f64() / 1e9
            })
            .collect();
        runs.sort_by(f64::total_cmp);
        return Some(runs[2]);
    }
    let _ = iters;
    None
}

/// A loaded model, ready to predict batches.
#[derive(Debug, Clone)]
pub struct Predictor {
    kind: ModelKind,
    layers: Vec<Layer>,
    widest: usize,
    r_g: f64,
    kernel: Kernel,
    features: Vec<f32>,
    outputs: Vec<f32>,
}

/// `dst[m, n] = dst + lhs[m, k] w^T` with `w` `[n][k]` row-major, one thread.
fn gemm_onto(m: usize, n: usize, k: usize, dst: &mut [f32], lhs: &[f32], w: &[f32]) {
    assert!(
        dst.len() >= m * n && lhs.len() >= m * k && w.len() >= n * k,
        "gemm operands too short for {m}x{k} by {k}x{n}"
    );
    // SAFETY: the asserts above bound every address the strides reach: dst m x n (row stride n),
    // lhs m x k (row stride k), w^T k x n read as w[j * k + i]; dst is a distinct &mut.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            true,
            lhs.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            k as isize,
            1,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

impl Predictor {
    /// The network of `weights`, with the sidecar's normalisation folded in.
    pub fn new(weights: &Weights, sidecar: &Sidecar) -> Predictor {
        let dims = sidecar.architecture.layers();
        let n = &sidecar.normalisation;
        let mut layers: Vec<Layer> = weights
            .layers
            .iter()
            .zip(&dims)
            .map(|((w, b), (din, dout))| Layer {
                w: w.clone(),
                b: b.clone(),
                din: *din,
                dout: *dout,
            })
            .collect();
        // (x - m) / s into the first layer: w' = w / s, b' = b - w' m.
        let first = &mut layers[0];
        for o in 0..first.dout {
            for i in 0..first.din {
                let w = &mut first.w[o * first.din + i];
                *w /= n.input_std[i];
                first.b[o] -= *w * n.input_mean[i];
            }
        }
        // y s + m out of the last: w'' = w s, b'' = b s + m.
        let last = layers.last_mut().unwrap();
        for o in 0..last.dout {
            for i in 0..last.din {
                last.w[o * last.din + i] *= n.output_std[o];
            }
            last.b[o] = last.b[o] * n.output_std[o] + n.output_mean[o];
        }
        let widest = dims.iter().map(|d| d.1.max(d.0)).max().unwrap_or(3);
        Predictor {
            kind: sidecar.architecture.kind,
            layers,
            widest,
            r_g: sidecar.r_g,
            kernel: Self::best_kernel(),
            features: Vec::new(),
            outputs: Vec::new(),
        }
    }

    /// AVX-512 where the CPU has it, else AVX2 + FMA, else gemm.
    pub fn best_kernel() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.supported())
            .unwrap_or(Kernel::Gemm)
    }

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Runs on `kernel` from now on, where the CPU has it, else on gemm (returns the kernel used).
    pub fn set_kernel(&mut self, kernel: Kernel) -> Kernel {
        self.kernel = if kernel.supported() {
            kernel
        } else {
            Kernel::Gemm
        };
        self.kernel
    }

    pub fn load(dir: &Path) -> Result<(Predictor, Sidecar), ModelError> {
        let (w, s) = Weights::load(dir)?;
        Ok((Predictor::new(&w, &s), s))
    }

    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// The r_g the model was trained with.
    pub fn r_g(&self) -> f64 {
        self.r_g
    }

    pub fn input_dim(&self) -> usize {
        self.kind.input_dim()
    }

    /// Multiply-adds counted twice, over every layer, for one row.
    pub fn flops_per_row(&self) -> usize {
        self.layers.iter().map(|l| 2 * l.din * l.dout).sum()
    }

    /// Network outputs for `n` rows of features (`inputs` n x input_dim) into `out` (n x 3).
    pub fn forward(&self, inputs: &[f32], n: usize, out: &mut [f32]) {
        let din = self.input_dim();
        assert!(
            inputs.len() >= n * din && out.len() >= n * 3,
            "forward: {n} rows need {} inputs and {} outputs",
            n * din,
            n * 3
        );
        let kernel = self.kernel;
        let run = |(rows_in, rows_out): (&[f32], &mut [f32])| {
            let m = rows_in.len() / din;
            #[cfg(target_arch = "x86_64")]
            if kernel != Kernel::Gemm {
                let layers: Vec<crate::tiles::Layer> = self
                    .layers
                    .iter()
                    .map(|l| crate::tiles::Layer {
                        w: &l.w,
                        b: &l.b,
                        din: l.din,
                        dout: l.dout,
                    })
                    .collect();
                SCRATCH.with(|scratch| {
                    let (cur, nxt) = &mut *scratch.borrow_mut();
                    let out = &mut rows_out[..m * 3];
                    // SAFETY: `set_kernel` and `best_kernel` choose a fused kernel only where its
                    // `supported` said the CPU has it.
                    unsafe {
                        match kernel {
                            Kernel::Avx512 => {
                                crate::avx512::forward(&layers, rows_in, out, cur, nxt)
                            }
                            _ => crate::avx2::forward(&layers, rows_in, out, cur, nxt),
                        }
                    };
                });
                return;
            }
            SCRATCH.with(|scratch| {
                let (cur, nxt) = &mut *scratch.borrow_mut();
                cur.resize(m * self.widest, 0.0);
                nxt.resize(m * self.widest, 0.0);
                let last = self.layers.len() - 1;
                for (li, l) in self.layers.iter().enumerate() {
                    let src: &[f32] = if li == 0 { rows_in } else { &cur[..m * l.din] };
                    let dst: &mut [f32] = if li == last {
                        &mut rows_out[..m * 3]
                    } else {
                        &mut nxt[..m * l.dout]
                    };
                    for row in dst.chunks_exact_mut(l.dout) {
                        row.copy_from_slice(&l.b);
                    }
                    gemm_onto(m, l.dout, l.din, dst, src, &l.w);
                    if li < last {
                        for v in dst.iter_mut() {
                            *v = v.max(0.0);
                        }
                        std::mem::swap(cur, nxt);
                    }
                }
            });
        };
        let pairs = inputs[..n * din]
            .par_chunks(CHUNK * din)
            .zip(out[..n * 3].par_chunks_mut(CHUNK * 3));
        if n > CHUNK {
            pairs.for_each(run);
        } else {
            pairs.with_min_len(usize::MAX).for_each(run);
        }
    }

    /// The next state of each (state, action) pair.
    pub fn predict(&mut self, states: &[Pose2], actions: &[PushAction]) -> Vec<Pose2> {
        let mut out = vec![Pose2::IDENTITY; states.len()];
        self.predict_into(states, actions, &mut out);
        out
    }

    /// [`Self::predict`] into a buffer of the same length.
    pub fn predict_into(&mut self, states: &[Pose2], actions: &[PushAction], next: &mut [Pose2]) {
        assert!(
            states.len() == actions.len() && next.len() == states.len(),
            "states, actions and outputs differ in length"
        );
        let (n, din) = (states.len(), self.input_dim());
        self.features.resize(n * din, 0.0);
        self.outputs.resize(n * 3, 0.0);
        for (k, (s, a)) in states.iter().zip(actions).enumerate() {
            self.kind
                .features(s, a, &mut self.features[k * din..(k + 1) * din]);
        }
        let (features, mut outputs) = (
            std::mem::take(&mut self.features),
            std::mem::take(&mut self.outputs),
        );
        self.forward(&features, n, &mut outputs);
        for (k, s) in states.iter().enumerate() {
            let o = &outputs[k * 3..k * 3 + 3];
            next[k] = self.kind.apply(s, [o[0] as f64, o[1] as f64, o[2] as f64]);
        }
        (self.features, self.outputs) = (features, outputs);
    }
}
