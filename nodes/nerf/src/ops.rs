//! Fused candle custom ops for the two hot spots of Instant-NGP training, with hand-written backward
//! passes: the multiresolution hash encoding and the volume-rendering compositing of ray samples
//! (the report's equations (1)-(2)). CPU kernels, parallel with rayon; on a CUDA device candle runs
//! them on a host copy.
use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};
use rayon::prelude::*;
use std::sync::Arc;

/// One level of the hash grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    /// Grid cells per side; corners run 0..=res.
    pub res: u32,
    /// Whether (res + 1)^3 fits the table, so indices are dense rather than hashed.
    pub dense: bool,
}

/// Levels with resolution `base * b^l`, b chosen so the last level has `max_res` (Müller et al. eq. 3).
pub fn levels(n: usize, base: u32, max_res: u32, table_size: usize) -> Vec<Level> {
    let b = if n > 1 {
        ((max_res as f64).ln() - (base as f64).ln()) / (n as f64 - 1.0)
    } else {
        0.0
    };
    (0..n)
        .map(|l| {
            let res = ((base as f64) * (b * l as f64).exp()).floor() as u32;
            let corners = (res as u64 + 1).pow(3);
            Level {
                res,
                dense: corners <= table_size as u64,
            }
        })
        .collect()
}

/// Accumulate `scale` times the trilinear blend of the 8 corners of the cell holding `p` (in [0, 1]^3)
/// at `level` into `out`, or, with `grad`, scatter `g * weight` into the table's gradient.
#[inline(always)]
fn level_point<const F: usize>(
    level: &Level,
    mask: usize,
    p: &[f32],
    mut visit: impl FnMut(usize, f32),
) {
    let r = level.res as f32;
    let mut b = [0u32; 3];
    let mut w1 = [0f32; 3];
    for d in 0..3 {
        let s = p[d].clamp(0.0, 1.0) * r;
        // s >= 0, so truncation is floor (and cheaper than floorf without SSE4.1).
        let f = (s as u32).min(level.res - 1);
        b[d] = f;
        w1[d] = s - f as f32;
    }
    let w0 = [1.0 - w1[0], 1.0 - w1[1], 1.0 - w1[2]];
    if level.dense {
        let n = level.res as usize + 1;
        let base = b[0] as usize + n * (b[1] as usize + n * b[2] as usize);
        let off = [0, 1, n, n + 1, n * n, n * n + 1, n * n + n, n * n + n + 1];
        for (c, o) in off.iter().enumerate() {
            let w = (if c & 1 == 0 { w0[0] } else { w1[0] })
                * (if c & 2 == 0 { w0[1] } else { w1[1] })
                * (if c & 4 == 0 { w0[2] } else { w1[2] });
            visit(base + o, w);
        }
    } else {
        // The spatial hash of Teschner et al., as Instant-NGP uses it; the table size is a power of two.
        let hx = [b[0], b[0] + 1];
        let hy = [
            b[1].wrapping_mul(2_654_435_761),
            (b[1] + 1).wrapping_mul(2_654_435_761),
        ];
        let hz = [
            b[2].wrapping_mul(805_459_861),
            (b[2] + 1).wrapping_mul(805_459_861),
        ];
        for c in 0..8 {
            let (i, j, k) = (c & 1, (c >> 1) & 1, c >> 2);
            let w = (if i == 0 { w0[0] } else { w1[0] })
                * (if j == 0 { w0[1] } else { w1[1] })
                * (if k == 0 { w0[2] } else { w1[2] });
            visit(((hx[i] ^ hy[j] ^ hz[k]) as usize) & mask, w);
        }
    }
}

/// One level's features of every point ([N, F]).
fn encode_level(level: &Level, t: usize, f: usize, pos: &[f32], tab: &[f32]) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features the function is compiled for.
        return unsafe { encode_level_avx2(level, t, f, pos, tab) };
    }
    encode_level_generic(level, t, f, pos, tab)
}

/// Eight points at a time for F = 2: the cell, weights and hashes in vector lanes, the table
/// read with gathers; the remaining points (and other F) go through the scalar code.
///
/// # Safety
///
/// The CPU must support AVX2 and FMA (check with `is_x86_feature_detected!`, as `encode_level`
/// does). The gathers read `pos` and `tab` unchecked; the indices they form are bounded by the
/// asserts before the loop, which panic on a level or table that does not fit (as the scalar code's
/// bounds checks would), so no argument makes them read out of bounds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn encode_level_avx2(
    level: &Level,
    t: usize,
    f: usize,
    pos: &[f32],
    tab: &[f32],
) -> Vec<f32> {
    use std::arch::x86_64::*;
    let n = pos.len() / 3;
    if f != 2 || n < 8 || tab.len() > i32::MAX as usize {
        return encode_level_generic(level, t, f, pos, tab);
    }
    // Bounds for the unchecked gathers, checked once here rather than per element. The cell corner
    // coordinates lie in 0..=res (positions are clamped to [0, 1], NaN to 0), so a hashed index is
    // masked below t and a dense one is below (res + 1)^3; each reads features 2 idx and 2 idx + 1.
    assert!(
        level.res >= 1 && t >= 1,
        "hash level: resolution {} and table size {t} must be positive",
        level.res
    );
    assert!(
        tab.len() >= 2 * t,
        "hash level: table of {} values for {t} entries of 2 features",
        tab.len()
    );
    assert!(
        !level.dense
            || (level.res as u64 + 1)
                .checked_pow(3)
                .is_some_and(|c| c <= t as u64),
        "hash level: a dense level of resolution {} does not fit {t} entries",
        level.res
    );
    let mut o = vec![0f32; n * 2];
    let r = _mm256_set1_ps(level.res as f32);
    let rmax = _mm256_set1_epi32(level.res as i32 - 1);
    let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
    let mask = _mm256_set1_epi32((t - 1) as i32);
    let nside = level.res as i32 + 1;
    let (p1, p2) = (
        _mm256_set1_epi32(2_654_435_761u32 as i32),
        _mm256_set1_epi32(805_459_861),
    );
    let stride = _mm256_set_epi32(21, 18, 15, 12, 9, 6, 3, 0);
    let full = n / 8 * 8;
    // The position gathers read 3 i + d + (0..=21) for i + 8 <= full (below 3 full), the stores
    // write 2 i..2 i + 16 (below 2 full).
    debug_assert!(3 * full <= pos.len() && 2 * full <= o.len());
    let mut i = 0;
    while i < full {
        let base = pos.as_ptr().add(3 * i);
        let mut b = [_mm256_setzero_si256(); 3];
        let mut w1 = [zero; 3];
        for d in 0..3 {
            let p = _mm256_i32gather_ps::<4>(base.add(d), stride);
            let sc = _mm256_mul_ps(_mm256_min_ps(_mm256_max_ps(p, zero), one), r);
            let fl = _mm256_min_epi32(_mm256_cvttps_epi32(sc), rmax);
            b[d] = fl;
            w1[d] = _mm256_sub_ps(sc, _mm256_cvtepi32_ps(fl));
        }
        let w0 = [
            _mm256_sub_ps(one, w1[0]),
            _mm256_sub_ps(one, w1[1]),
            _mm256_sub_ps(one, w1[2]),
        ];
        let (mut a0, mut a1) = (zero, zero);
        for c in 0..8 {
            let (ci, cj, ck) = (c & 1, (c >> 1) & 1, c >> 2);
            let bx = _mm256_add_epi32(b[0], _mm256_set1_epi32(ci));
            let by = _mm256_add_epi32(b[1], _mm256_set1_epi32(cj));
            let bz = _mm256_add_epi32(b[2], _mm256_set1_epi32(ck));
            let idx = if level.dense {
                let ns = _mm256_set1_epi32(nside);
                _mm256_add_epi32(
                    bx,
                    _mm256_mullo_epi32(ns, _mm256_add_epi32(by, _mm256_mullo_epi32(ns, bz))),
                )
            } else {
                _mm256_and_si256(
                    _mm256_xor_si256(
                        _mm256_xor_si256(bx, _mm256_mullo_epi32(by, p1)),
                        _mm256_mullo_epi32(bz, p2),
                    ),
                    mask,
                )
            };
            let w = _mm256_mul_ps(
                _mm256_mul_ps(
                    if ci == 0 { w0[0] } else { w1[0] },
                    if cj == 0 { w0[1] } else { w1[1] },
                ),
                if ck == 0 { w0[2] } else { w1[2] },
            );
            let i2 = _mm256_slli_epi32::<1>(idx);
            a0 = _mm256_fmadd_ps(w, _mm256_i32gather_ps::<4>(tab.as_ptr(), i2), a0);
            a1 = _mm256_fmadd_ps(w, _mm256_i32gather_ps::<4>(tab.as_ptr().add(1), i2), a1);
        }
        // Interleave the two features: o[2i + 2k] = a0[k], o[2i + 2k + 1] = a1[k].
        let lo = _mm256_unpacklo_ps(a0, a1);
        let hi = _mm256_unpackhi_ps(a0, a1);
        _mm256_storeu_ps(
            o.as_mut_ptr().add(2 * i),
            _mm256_permute2f128_ps::<0x20>(lo, hi),
        );
        _mm256_storeu_ps(
            o.as_mut_ptr().add(2 * i + 8),
            _mm256_permute2f128_ps::<0x31>(lo, hi),
        );
        i += 8;
    }
    let rest = encode_level_generic(level, t, f, &pos[3 * full..], tab);
    o[2 * full..].copy_from_slice(&rest);
    o
}

#[inline(always)]
fn encode_level_generic(level: &Level, t: usize, f: usize, pos: &[f32], tab: &[f32]) -> Vec<f32> {
    let n = pos.len() / 3;
    let mut o = vec![0f32; n * f];
    if f == 2 {
        for (i, p) in pos.chunks_exact(3).enumerate() {
            let (mut a, mut b) = (0f32, 0f32);
            level_point::<2>(level, t - 1, p, |idx, w| {
                a += w * tab[2 * idx];
                b += w * tab[2 * idx + 1];
            });
            o[2 * i] = a;
            o[2 * i + 1] = b;
        }
    } else {
        for (i, p) in pos.chunks_exact(3).enumerate() {
            level_point::<0>(level, t - 1, p, |idx, w| {
                for k in 0..f {
                    o[i * f + k] += w * tab[idx * f + k];
                }
            });
        }
    }
    o
}

/// `encode(positions [N, 3] in [0,1]^3, table [L * T, F]) -> features [N, L * F]`; the gradient flows to
/// the table only.
#[derive(Debug, Clone)]
pub struct HashEncode {
    pub levels: Arc<Vec<Level>>,
    pub table_size: usize,
    pub features: usize,
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let data = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => Err(candle_core::Error::Msg(format!(
            "{what} must be contiguous"
        ))),
    }
}

impl HashEncode {
    /// Features of `pos` (flattened [N, 3]), written level-major into `out` ([N, L * F]).
    pub fn forward_slice(&self, pos: &[f32], table: &[f32], out: &mut [f32]) {
        let (f, t, nl) = (self.features, self.table_size, self.levels.len());
        // One level per task: each level's table stays in cache. Then interleave.
        let per_level: Vec<Vec<f32>> = self
            .levels
            .par_iter()
            .enumerate()
            .map(|(l, level)| encode_level(level, t, f, pos, &table[l * t * f..(l + 1) * t * f]))
            .collect();
        out.par_chunks_mut(nl * f).enumerate().for_each(|(i, row)| {
            for (l, o) in per_level.iter().enumerate() {
                row[l * f..(l + 1) * f].copy_from_slice(&o[i * f..(i + 1) * f]);
            }
        });
    }

    /// d loss / d table given d loss / d features.
    pub fn backward_slice(&self, pos: &[f32], grad_out: &[f32]) -> Vec<f32> {
        let mut grad = vec![0f32; self.levels.len() * self.table_size * self.features];
        self.backward_into(pos, grad_out, &mut grad);
        grad
    }

    /// Add d loss / d table into `grad` (the table's shape), given d loss / d features.
    pub fn backward_into(&self, pos: &[f32], grad_out: &[f32], grad: &mut [f32]) {
        let (f, t, nl) = (self.features, self.table_size, self.levels.len());
        let n = pos.len() / 3;
        grad.par_chunks_mut(t * f)
            .zip(self.levels.par_iter())
            .enumerate()
            .for_each(|(l, (g, level))| {
                for i in 0..n {
                    let go = &grad_out[i * nl * f + l * f..i * nl * f + (l + 1) * f];
                    level_point::<0>(level, t - 1, &pos[3 * i..3 * i + 3], |idx, w| {
                        for k in 0..f {
                            g[idx * f + k] += w * go[k];
                        }
                    });
                }
            });
    }
}

impl CustomOp2 for HashEncode {
    fn name(&self) -> &'static str {
        "hash-encode"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let pos = contiguous(s1, l1, "positions")?;
        let table = contiguous(s2, l2, "hash table")?;
        let nl = self.levels.len();
        if l1.dims().len() != 2 || l1.dims()[1] != 3 {
            return Err(candle_core::Error::Msg(format!(
                "positions must be [N, 3], got {:?}",
                l1.dims()
            )));
        }
        if table.len() != nl * self.table_size * self.features {
            return Err(candle_core::Error::Msg(format!(
                "hash table has {} values, expected {}",
                table.len(),
                nl * self.table_size * self.features
            )));
        }
        let n = l1.dims()[0];
        let mut out = vec![0f32; n * nl * self.features];
        self.forward_slice(pos, table, &mut out);
        Ok((CpuStorage::F32(out), Shape::from((n, nl * self.features))))
    }

    #[cfg(feature = "cuda")]
    fn cuda_fwd(
        &self,
        s1: &candle_core::CudaStorage,
        l1: &Layout,
        s2: &candle_core::CudaStorage,
        l2: &Layout,
    ) -> Result<(candle_core::CudaStorage, Shape)> {
        on_host(self, s1, l1, s2, l2)
    }

    fn bwd(
        &self,
        pos: &Tensor,
        table: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let p = pos.flatten_all()?.to_vec1::<f32>()?;
        let g = grad_res.flatten_all()?.to_vec1::<f32>()?;
        let grad = self.backward_slice(&p, &g);
        Ok((
            None,
            Some(Tensor::from_vec(grad, table.shape(), table.device())?),
        ))
    }
}

/// The density MLP's forward pass for sigma alone, fused: `exp(clamp(relu(enc W1) . w2 + bias))` per
/// row of `enc` ([N, E]); `w1` is [E, H] row-major and `w2` the first column of the second layer ([H]).
pub fn density_mlp(enc: &[f32], e: usize, w1: &[f32], w2: &[f32], bias: f32) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features the function is compiled for.
        return unsafe { density_mlp_avx2(enc, e, w1, w2, bias) };
    }
    density_mlp_generic(enc, e, w1, w2, bias)
}

/// The same loops, compiled for AVX2 + FMA: the compiler vectorises the hidden layer 8 wide.
///
/// # Safety
///
/// The CPU must support AVX2 and FMA (check with `is_x86_feature_detected!`, as `density_mlp`
/// does). The body is the safe, bounds-checked scalar code; only the target features are unsafe.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn density_mlp_avx2(enc: &[f32], e: usize, w1: &[f32], w2: &[f32], bias: f32) -> Vec<f32> {
    density_mlp_generic(enc, e, w1, w2, bias)
}

#[inline(always)]
fn density_mlp_generic(enc: &[f32], e: usize, w1: &[f32], w2: &[f32], bias: f32) -> Vec<f32> {
    let h = w2.len();
    let n = enc.len() / e;
    let mut out = vec![0f32; n];
    out.par_chunks_mut(1024)
        .zip(enc.par_chunks(1024 * e))
        .for_each(|(o, rows)| {
            let mut hid = vec![0f32; h];
            for (k, x) in rows.chunks_exact(e).enumerate() {
                hid.iter_mut().for_each(|v| *v = 0.0);
                for (i, &xi) in x.iter().enumerate() {
                    let wr = &w1[i * h..(i + 1) * h];
                    for (v, &w) in hid.iter_mut().zip(wr) {
                        *v += xi * w;
                    }
                }
                let logit: f32 = hid
                    .iter()
                    .zip(w2)
                    .map(|(&v, &w)| v.max(0.0) * w)
                    .sum::<f32>()
                    + bias;
                o[k] = logit.clamp(-15.0, 15.0).exp();
            }
        });
    out
}

/// A CUDA build runs the CPU kernel on a host copy of the arguments and uploads the result.
#[cfg(feature = "cuda")]
fn on_host(
    op: &impl CustomOp2,
    s1: &candle_core::CudaStorage,
    l1: &Layout,
    s2: &candle_core::CudaStorage,
    l2: &Layout,
) -> Result<(candle_core::CudaStorage, Shape)> {
    use candle_core::backend::BackendStorage;
    let dev = s1.device().clone();
    let (c1, c2) = (s1.to_cpu_storage()?, s2.to_cpu_storage()?);
    let (out, shape) = op.cpu_fwd(&c1, l1, &c2, l2)?;
    Ok((dev.storage_from_cpu_storage(&out)?, shape))
}

/// Where each ray's samples lie in the flat sample arrays, and each sample's step length.
#[derive(Debug, Clone)]
pub struct RaySamples {
    /// (first sample, number of samples) per ray.
    pub rays: Vec<(u32, u32)>,
    /// delta_i: the length of ray each sample stands for.
    pub deltas: Vec<f32>,
}

/// `composite(sigma [M], rgb [M, 3]) -> [R, 4]`: per ray the colour sum_i T_i alpha_i c_i and the opacity
/// sum_i T_i alpha_i, with alpha_i = 1 - exp(-sigma_i delta_i), T_i = prod_{j<i} (1 - alpha_j)
/// (eqs. (1)-(2) of the report).
#[derive(Debug, Clone)]
pub struct Composite {
    pub samples: Arc<RaySamples>,
}

impl Composite {
    pub fn forward_slice(&self, sigma: &[f32], rgb: &[f32]) -> Vec<f32> {
        let s = &self.samples;
        let mut out = vec![0f32; s.rays.len() * 4];
        out.par_chunks_mut(4)
            .zip(s.rays.par_iter())
            .for_each(|(o, &(start, count))| {
                let mut t = 1f32;
                for i in start as usize..(start + count) as usize {
                    let a = 1.0 - (-sigma[i] * s.deltas[i]).exp();
                    let w = t * a;
                    for c in 0..3 {
                        o[c] += w * rgb[3 * i + c];
                    }
                    t *= 1.0 - a;
                }
                o[3] = 1.0 - t;
            });
        out
    }

    /// Gradients with respect to sigma and rgb.
    pub fn backward_slice(
        &self,
        sigma: &[f32],
        rgb: &[f32],
        out: &[f32],
        grad_out: &[f32],
    ) -> (Vec<f32>, Vec<f32>) {
        let s = &self.samples;
        let m = sigma.len();
        let mut gs = vec![0f32; m];
        let mut gc = vec![0f32; 3 * m];
        // Rays own disjoint sample ranges; split the outputs by ray.
        let mut gs_parts: Vec<&mut [f32]> = Vec::with_capacity(s.rays.len());
        let mut gc_parts: Vec<&mut [f32]> = Vec::with_capacity(s.rays.len());
        {
            let (mut rs, mut rc) = (&mut gs[..], &mut gc[..]);
            let mut pos = 0usize;
            for &(start, count) in &s.rays {
                let skip = start as usize - pos;
                let (_, a) = std::mem::take(&mut rs).split_at_mut(skip);
                let (x, b) = a.split_at_mut(count as usize);
                let (_, c) = std::mem::take(&mut rc).split_at_mut(3 * skip);
                let (y, d) = c.split_at_mut(3 * count as usize);
                gs_parts.push(x);
                gc_parts.push(y);
                rs = b;
                rc = d;
                pos = (start + count) as usize;
            }
        }
        gs_parts
            .into_par_iter()
            .zip(gc_parts.into_par_iter())
            .zip(s.rays.par_iter().enumerate())
            .for_each(|((gs, gc), (r, &(start, count)))| {
                let total = [out[4 * r], out[4 * r + 1], out[4 * r + 2]];
                let t_final = 1.0 - out[4 * r + 3];
                let g = [grad_out[4 * r], grad_out[4 * r + 1], grad_out[4 * r + 2]];
                let g_a = grad_out[4 * r + 3];
                let mut t = 1f32;
                let mut prefix = [0f32; 3];
                for (k, i) in (start as usize..(start + count) as usize).enumerate() {
                    let a = 1.0 - (-sigma[i] * s.deltas[i]).exp();
                    let w = t * a;
                    let t_next = t * (1.0 - a);
                    let mut d = g_a * t_final;
                    for c in 0..3 {
                        prefix[c] += w * rgb[3 * i + c];
                        d += g[c] * (t_next * rgb[3 * i + c] - (total[c] - prefix[c]));
                        gc[3 * k + c] = g[c] * w;
                    }
                    gs[k] = s.deltas[i] * d;
                    t = t_next;
                }
            });
        (gs, gc)
    }
}

impl CustomOp2 for Composite {
    fn name(&self) -> &'static str {
        "composite-rays"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let sigma = contiguous(s1, l1, "sigma")?;
        let rgb = contiguous(s2, l2, "rgb")?;
        if sigma.len() != self.samples.deltas.len() || rgb.len() != 3 * sigma.len() {
            return Err(candle_core::Error::Msg(format!(
                "composite: {} sigmas, {} rgb values, {} samples",
                sigma.len(),
                rgb.len(),
                self.samples.deltas.len()
            )));
        }
        let mut end = 0u32;
        for &(start, count) in &self.samples.rays {
            if start < end || (start + count) as usize > sigma.len() {
                return Err(candle_core::Error::Msg(
                    "composite: rays must own ordered, disjoint sample ranges".into(),
                ));
            }
            end = start + count;
        }
        let out = self.forward_slice(sigma, rgb);
        Ok((
            CpuStorage::F32(out),
            Shape::from((self.samples.rays.len(), 4)),
        ))
    }

    #[cfg(feature = "cuda")]
    fn cuda_fwd(
        &self,
        s1: &candle_core::CudaStorage,
        l1: &Layout,
        s2: &candle_core::CudaStorage,
        l2: &Layout,
    ) -> Result<(candle_core::CudaStorage, Shape)> {
        on_host(self, s1, l1, s2, l2)
    }

    fn bwd(
        &self,
        sigma: &Tensor,
        rgb: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let s = sigma.flatten_all()?.to_vec1::<f32>()?;
        let c = rgb.flatten_all()?.to_vec1::<f32>()?;
        let o = res.flatten_all()?.to_vec1::<f32>()?;
        let g = grad_res.flatten_all()?.to_vec1::<f32>()?;
        let (gs, gc) = self.backward_slice(&s, &c, &o, &g);
        Ok((
            Some(Tensor::from_vec(gs, sigma.shape(), sigma.device())?),
            Some(Tensor::from_vec(gc, rgb.shape(), rgb.device())?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32) / (1u64 << 24) as f32
    }

    #[test]
    fn levels_grow_geometrically_from_base_to_max() {
        let l = levels(16, 16, 512, 1 << 16);
        assert_eq!(l[0].res, 16);
        assert!((l[15].res as i64 - 512).abs() <= 1, "{:?}", l[15]);
        assert!(l[0].dense && !l[15].dense);
        let ratio = l[8].res as f64 / l[7].res as f64;
        assert!((ratio - (32f64.ln() / 15.0).exp()).abs() < 0.03, "{ratio}");
    }

    #[test]
    fn the_vector_encoder_matches_the_scalar_one() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            let mut seed = 7u64;
            let t = 1 << 12;
            let tab: Vec<f32> = (0..2 * t).map(|_| lcg(&mut seed) * 2.0 - 1.0).collect();
            // 37 points (a tail of 5), some outside [0, 1] to exercise the clamp.
            let pos: Vec<f32> = (0..3 * 37).map(|_| lcg(&mut seed) * 1.2 - 0.1).collect();
            for level in [
                Level {
                    res: 12,
                    dense: true,
                },
                Level {
                    res: 300,
                    dense: false,
                },
            ] {
                let v = unsafe { encode_level_avx2(&level, t, 2, &pos, &tab) };
                let g = encode_level_generic(&level, t, 2, &pos, &tab);
                for (a, b) in v.iter().zip(&g) {
                    assert!(
                        (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                        "{a} vs {b} at res {}",
                        level.res
                    );
                }
            }
        }
    }

    /// A dense level too fine for its table, or a table shorter than its entries, panics in the
    /// vector encoder's asserts rather than gathering out of bounds.
    #[test]
    fn the_vector_encoder_refuses_what_it_would_read_out_of_bounds() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            let mut seed = 11u64;
            let t = 1 << 12;
            let tab: Vec<f32> = (0..2 * t).map(|_| lcg(&mut seed)).collect();
            let pos: Vec<f32> = (0..3 * 16).map(|_| lcg(&mut seed)).collect();
            // 21^3 = 9261 corners for 4096 entries.
            let too_fine = std::panic::catch_unwind(|| unsafe {
                encode_level_avx2(
                    &Level {
                        res: 20,
                        dense: true,
                    },
                    t,
                    2,
                    &pos,
                    &tab,
                )
            });
            assert!(too_fine.is_err());
            let short = std::panic::catch_unwind(|| unsafe {
                encode_level_avx2(
                    &Level {
                        res: 300,
                        dense: false,
                    },
                    t,
                    2,
                    &pos,
                    &tab[..t],
                )
            });
            assert!(short.is_err());
            // At the limit it reads, and agrees with the scalar code.
            let fits = Level {
                res: 15,
                dense: true,
            };
            assert_eq!(
                unsafe { encode_level_avx2(&fits, t, 2, &pos, &tab) }.len(),
                encode_level_generic(&fits, t, 2, &pos, &tab).len()
            );
        }
    }

    #[test]
    fn hash_encoding_interpolates_trilinearly() {
        // One dense level of resolution 1: the feature is the trilinear blend of the 8 corner values.
        let op = HashEncode {
            levels: Arc::new(vec![Level {
                res: 1,
                dense: true,
            }]),
            table_size: 8,
            features: 1,
        };
        let table: Vec<f32> = (0..8).map(|i| i as f32).collect();
        let p = [0.25f32, 0.5, 0.75];
        let mut out = [0f32];
        op.forward_slice(&p, &table, &mut out);
        // Corner index x + 2y + 4z: the blend is linear, so it equals 0.25 + 2*0.5 + 4*0.75.
        assert!((out[0] - (0.25 + 1.0 + 3.0)).abs() < 1e-6, "{}", out[0]);
    }

    #[test]
    fn hash_encoding_gradient_matches_finite_differences() {
        let dev = Device::Cpu;
        let lv = levels(4, 2, 16, 64);
        let op = HashEncode {
            levels: Arc::new(lv.clone()),
            table_size: 64,
            features: 2,
        };
        let mut seed = 7u64;
        let n = 20;
        let pos: Vec<f32> = (0..3 * n).map(|_| lcg(&mut seed)).collect();
        let table0: Vec<f32> = (0..4 * 64 * 2).map(|_| lcg(&mut seed) - 0.5).collect();
        let proj: Vec<f32> = (0..n * 8).map(|_| lcg(&mut seed) - 0.5).collect();
        let pos_t = Tensor::from_vec(pos.clone(), (n, 3), &dev).unwrap();
        let table = Var::from_vec(table0.clone(), (4 * 64, 2), &dev).unwrap();
        let proj_t = Tensor::from_vec(proj.clone(), (n, 8), &dev).unwrap();
        // A nonlinear loss so the check is not trivially linear: sum(proj * f^2).
        let loss_of = |t: &[f32]| {
            let mut out = vec![0f32; n * 8];
            op.forward_slice(&pos, t, &mut out);
            out.iter()
                .zip(&proj)
                .map(|(f, p)| (*f as f64).powi(2) * *p as f64)
                .sum::<f64>()
        };
        let f = pos_t.apply_op2(table.as_tensor(), op.clone()).unwrap();
        let loss = (f.sqr().unwrap() * &proj_t).unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let g = grads
            .get(&table)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let mut checked = 0;
        for i in (0..table0.len()).step_by(7) {
            let h = 1e-3f32;
            let (mut a, mut b) = (table0.clone(), table0.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (loss_of(&a) - loss_of(&b)) / (2.0 * h as f64);
            assert!(
                (fd - g[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "entry {i}: fd {fd} vs {}",
                g[i]
            );
            checked += (fd.abs() > 1e-4) as usize;
        }
        assert!(checked > 10, "only {checked} entries had a gradient");
    }

    #[test]
    fn compositing_a_constant_density_matches_the_analytic_integral() {
        // sigma constant over length L: opacity 1 - exp(-sigma L), colour c times that.
        let n = 200;
        let (sigma, len) = (3.0f32, 0.5f32);
        let op = Composite {
            samples: Arc::new(RaySamples {
                rays: vec![(0, n)],
                deltas: vec![len / n as f32; n as usize],
            }),
        };
        let rgb: Vec<f32> = (0..n).flat_map(|_| [0.2f32, 0.4, 0.8]).collect();
        let out = op.forward_slice(&vec![sigma; n as usize], &rgb);
        let a = 1.0 - (-sigma * len).exp();
        assert!((out[3] - a).abs() < 1e-5, "{} vs {a}", out[3]);
        assert!((out[2] - 0.8 * a).abs() < 1e-5);
        // A colour ramp c(t) = t: integral of t sigma exp(-sigma t) dt over [0, L].
        let rgb: Vec<f32> = (0..n)
            .flat_map(|i| {
                let t = (i as f32 + 0.0) * len / n as f32;
                [t, t, t]
            })
            .collect();
        let out = op.forward_slice(&vec![sigma; n as usize], &rgb);
        let exact = (1.0 - (-sigma * len).exp() * (1.0 + sigma * len)) / sigma;
        assert!((out[0] - exact).abs() < 2e-3, "{} vs {exact}", out[0]);
    }

    #[test]
    fn compositing_gradients_match_finite_differences() {
        let dev = Device::Cpu;
        let mut seed = 3u64;
        let rays = vec![(0u32, 5u32), (5, 0), (5, 9), (14, 1)];
        let m = 15;
        let deltas: Vec<f32> = (0..m).map(|_| 0.05 + 0.1 * lcg(&mut seed)).collect();
        let op = Composite {
            samples: Arc::new(RaySamples { rays, deltas }),
        };
        let sigma0: Vec<f32> = (0..m).map(|_| 5.0 * lcg(&mut seed)).collect();
        let rgb0: Vec<f32> = (0..3 * m).map(|_| lcg(&mut seed)).collect();
        let wts: Vec<f32> = (0..16).map(|_| lcg(&mut seed) - 0.3).collect();
        let loss_of = |s: &[f32], c: &[f32]| {
            op.forward_slice(s, c)
                .iter()
                .zip(&wts)
                .map(|(o, w)| (*o as f64 - 0.3).powi(2) * *w as f64)
                .sum::<f64>()
        };
        let s = Var::from_vec(sigma0.clone(), m, &dev).unwrap();
        let c = Var::from_vec(rgb0.clone(), (m, 3), &dev).unwrap();
        let w = Tensor::from_vec(wts.clone(), (4, 4), &dev).unwrap();
        let out = s.as_tensor().apply_op2(c.as_tensor(), op.clone()).unwrap();
        let loss = ((out - 0.3).unwrap().sqr().unwrap() * w)
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let gs = grads.get(&s).unwrap().to_vec1::<f32>().unwrap();
        let gc = grads
            .get(&c)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let h = 1e-3f32;
        for i in 0..m {
            let (mut a, mut b) = (sigma0.clone(), sigma0.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (loss_of(&a, &rgb0) - loss_of(&b, &rgb0)) / (2.0 * h as f64);
            assert!(
                (fd - gs[i] as f64).abs() < 1e-3 * (1.0 + fd.abs()),
                "sigma {i}: fd {fd} vs {}",
                gs[i]
            );
        }
        for i in 0..3 * m {
            let (mut a, mut b) = (rgb0.clone(), rgb0.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (loss_of(&sigma0, &a) - loss_of(&sigma0, &b)) / (2.0 * h as f64);
            assert!(
                (fd - gc[i] as f64).abs() < 1e-3 * (1.0 + fd.abs()),
                "rgb {i}: fd {fd} vs {}",
                gc[i]
            );
        }
    }
}
