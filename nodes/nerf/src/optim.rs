//! Adam (Kingma and Ba) with Instant-NGP's betas and eps: on host copies of the parameters with
//! gradients from candle's autograd, or in place on the parameters' storage with gradients from the
//! fused step.
use crate::Result;
use candle_core::{Tensor, Var};
use rayon::prelude::*;

const ADAM_B1: f32 = 0.9;
const ADAM_B2: f32 = 0.99;
const ADAM_EPS: f32 = 1e-15;

/// One Adam update of parameters `p` with moments `m`, `v`, gradient `g` and bias corrections `c1`, `c2`.
fn adam_update(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], lr: f32, c1: f32, c2: f32) {
    p.par_iter_mut()
        .zip(m.par_iter_mut())
        .zip(v.par_iter_mut())
        .zip(g.par_iter())
        .with_min_len(4096)
        .for_each(|(((p, m), v), g)| {
            *m = ADAM_B1 * *m + (1.0 - ADAM_B1) * g;
            *v = ADAM_B2 * *v + (1.0 - ADAM_B2) * g * g;
            *p -= lr * (*m / c1) / ((*v / c2).sqrt() + ADAM_EPS);
        });
}

/// Adam with bias correction (Kingma and Ba); eps 1e-15 and betas (0.9, 0.99) as Instant-NGP uses.
#[derive(Default)]
pub(crate) struct Adam {
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    t: i32,
}

impl Adam {
    pub(crate) fn step(
        &mut self,
        vars: &[&Var],
        grads: &candle_core::backprop::GradStore,
        lr: f64,
    ) -> Result<()> {
        self.t += 1;
        let (c1, c2) = (1.0 - ADAM_B1.powi(self.t), 1.0 - ADAM_B2.powi(self.t));
        for (i, var) in vars.iter().enumerate() {
            let Some(g) = grads.get(var) else { continue };
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut p = var.flatten_all()?.to_vec1::<f32>()?;
            if self.m.len() <= i {
                self.m.push(vec![0.0; p.len()]);
                self.v.push(vec![0.0; p.len()]);
            }
            adam_update(
                &mut p,
                &mut self.m[i],
                &mut self.v[i],
                &g,
                lr as f32,
                c1,
                c2,
            );
            var.set(&Tensor::from_vec(p, var.shape(), var.device())?)?;
        }
        Ok(())
    }

    /// The same update on each parameter's storage in place, from gradients in host vectors.
    pub(crate) fn step_in_place(
        &mut self,
        vars: &[&Var],
        grads: [&[f32]; 6],
        lr: f64,
    ) -> Result<()> {
        self.t += 1;
        let (c1, c2) = (1.0 - ADAM_B1.powi(self.t), 1.0 - ADAM_B2.powi(self.t));
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            if self.m.len() <= i {
                self.m.push(vec![0.0; g.len()]);
                self.v.push(vec![0.0; g.len()]);
            }
            let op = AdamInPlace {
                grad: g,
                m: std::cell::RefCell::new(&mut self.m[i]),
                v: std::cell::RefCell::new(&mut self.v[i]),
                lr: lr as f32,
                c1,
                c2,
            };
            var.inplace_op1(&op)?;
        }
        Ok(())
    }
}

/// One parameter's Adam update as a candle in-place op, so the parameter is never copied.
struct AdamInPlace<'a> {
    grad: &'a [f32],
    m: std::cell::RefCell<&'a mut Vec<f32>>,
    v: std::cell::RefCell<&'a mut Vec<f32>>,
    lr: f32,
    c1: f32,
    c2: f32,
}

impl candle_core::InplaceOp1 for AdamInPlace<'_> {
    fn name(&self) -> &'static str {
        "adam"
    }

    fn cpu_fwd(
        &self,
        storage: &mut candle_core::CpuStorage,
        layout: &candle_core::Layout,
    ) -> candle_core::Result<()> {
        let candle_core::CpuStorage::F32(data) = storage else {
            return Err(candle_core::Error::Msg(
                "adam: parameters must be f32".into(),
            ));
        };
        let Some((a, b)) = layout.contiguous_offsets() else {
            return Err(candle_core::Error::Msg(
                "adam: parameters must be contiguous".into(),
            ));
        };
        let p = &mut data[a..b];
        let (mut m, mut v) = (self.m.borrow_mut(), self.v.borrow_mut());
        if p.len() != self.grad.len() || m.len() != p.len() {
            return Err(candle_core::Error::Msg(format!(
                "adam: {} parameters, {} gradients",
                p.len(),
                self.grad.len()
            )));
        }
        adam_update(p, &mut m, &mut v, self.grad, self.lr, self.c1, self.c2);
        Ok(())
    }
}
