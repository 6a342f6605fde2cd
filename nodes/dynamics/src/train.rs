//! Training with candle (the report: Adam, learning rate 1e-3, 1000 epochs, the SE(2) loss
//! dx^2 + dy^2 + r_g dtheta^2): weights drawn from a seeded generator, mini-batches in a seeded
//! order, and after every epoch the loss over the whole training and validation sets.
use crate::config::TrainConfig;
use crate::data::Transition;
use crate::model::{Architecture, Epoch, ModelKind, Normalisation, Weights};
use crate::{Error, Result};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Features and targets of a set, normalised.
pub struct Set {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub n: usize,
}

pub(crate) fn mean_std(rows: &[f32], n: usize, d: usize) -> (Vec<f32>, Vec<f32>) {
    let mut mean = vec![0.0f64; d];
    let mut var = vec![0.0f64; d];
    for r in rows.chunks_exact(d) {
        for j in 0..d {
            mean[j] += r[j] as f64 / n as f64;
        }
    }
    for r in rows.chunks_exact(d) {
        for j in 0..d {
            var[j] += (r[j] as f64 - mean[j]).powi(2) / n as f64;
        }
    }
    // A constant input (the cube's l, say) keeps scale 1.
    (
        mean.iter().map(|m| *m as f32).collect(),
        var.iter()
            .map(|v| if *v > 1e-12 { v.sqrt() as f32 } else { 1.0 })
            .collect(),
    )
}

/// The raw features and targets of `ts` for `kind`.
pub fn raw(kind: ModelKind, ts: &[Transition]) -> (Vec<f32>, Vec<f32>) {
    let d = kind.input_dim();
    let mut x = vec![0.0f32; ts.len() * d];
    let mut y = Vec::with_capacity(ts.len() * 3);
    for (k, t) in ts.iter().enumerate() {
        kind.features(&t.before, &t.action, &mut x[k * d..(k + 1) * d]);
        y.extend(kind.target(&t.before, &t.after).map(|v| v as f32));
    }
    (x, y)
}

/// The normalisation of the training set.
pub fn normalisation(kind: ModelKind, train: &[Transition]) -> Normalisation {
    let (x, y) = raw(kind, train);
    let (input_mean, input_std) = mean_std(&x, train.len(), kind.input_dim());
    let (om, os) = mean_std(&y, train.len(), 3);
    Normalisation {
        input_mean,
        input_std,
        output_mean: [om[0], om[1], om[2]],
        output_std: [os[0], os[1], os[2]],
    }
}

pub fn normalised(kind: ModelKind, ts: &[Transition], n: &Normalisation) -> Set {
    let (mut x, mut y) = raw(kind, ts);
    let d = kind.input_dim();
    for r in x.chunks_exact_mut(d) {
        for j in 0..d {
            r[j] = (r[j] - n.input_mean[j]) / n.input_std[j];
        }
    }
    for r in y.chunks_exact_mut(3) {
        for j in 0..3 {
            r[j] = (r[j] - n.output_mean[j]) / n.output_std[j];
        }
    }
    Set { x, y, n: ts.len() }
}

/// The candle network being trained.
struct Net {
    layers: Vec<(Var, Var)>,
}

impl Net {
    /// PyTorch's default for a linear layer: weights and biases uniform in +-1/sqrt(inputs).
    fn new(arch: &Architecture, rng: &mut impl Rng) -> Result<Net> {
        let mut layers = Vec::new();
        for (din, dout) in arch.layers() {
            let bound = 1.0 / (din as f32).sqrt();
            let w: Vec<f32> = (0..din * dout)
                .map(|_| rng.random_range(-bound..bound))
                .collect();
            let b: Vec<f32> = (0..dout).map(|_| rng.random_range(-bound..bound)).collect();
            layers.push((
                Var::from_tensor(&Tensor::from_vec(w, (dout, din), &Device::Cpu)?)?,
                Var::from_tensor(&Tensor::from_vec(b, dout, &Device::Cpu)?)?,
            ));
        }
        Ok(Net { layers })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (i, (w, b)) in self.layers.iter().enumerate() {
            h = h
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(b.as_tensor())?;
            if i < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    fn weights(&self) -> Result<Weights> {
        let layers = self
            .layers
            .iter()
            .map(|(w, b)| {
                Ok((
                    w.as_tensor().flatten_all()?.to_vec1::<f32>()?,
                    b.as_tensor().to_vec1::<f32>()?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Weights { layers })
    }
}

/// The SE(2) loss of normalised outputs `o` against targets `t`, in metres and radians: the
/// per-column weights undo the output scaling (`w_j = s_j^2`, and r_g on the angle).
fn loss(o: &Tensor, t: &Tensor, weights: &Tensor) -> Result<Tensor> {
    Ok(o.sub(t)?.sqr()?.broadcast_mul(weights)?.sum(1)?.mean(0)?)
}

/// A trained network and its curve.
pub struct Trained {
    pub weights: Weights,
    pub normalisation: Normalisation,
    pub curve: Vec<Epoch>,
    pub seconds: f64,
}

/// Trains `kind` on `train`, validating on `val`; `progress(epoch, train, val)` after each epoch.
pub fn train(
    kind: ModelKind,
    train: &[Transition],
    val: &[Transition],
    r_g: f64,
    cfg: &TrainConfig,
    progress: impl FnMut(&Epoch),
) -> Result<Trained> {
    train_until(
        kind,
        train,
        val,
        r_g,
        cfg,
        &AtomicBool::new(false),
        progress,
    )
}

/// [`train()`], stopped with an error between two epochs once `stop` is set (a Ctrl-C's flag).
pub fn train_until(
    kind: ModelKind,
    train: &[Transition],
    val: &[Transition],
    r_g: f64,
    cfg: &TrainConfig,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Epoch),
) -> Result<Trained> {
    if train.is_empty() {
        return Err(Error::Invalid("no training transitions".into()));
    }
    if !(r_g.is_finite() && r_g > 0.0) {
        return Err(Error::Invalid(format!("r_g = {r_g} is not a radius")));
    }
    let arch = Architecture {
        kind,
        hidden: cfg.hidden.clone(),
    };
    let norm = normalisation(kind, train);
    let (tr, va) = (normalised(kind, train, &norm), normalised(kind, val, &norm));
    let dev = Device::Cpu;
    let d = kind.input_dim();
    let s = norm.output_std;
    let col = Tensor::from_vec(
        vec![s[0] * s[0], s[1] * s[1], r_g as f32 * s[2] * s[2]],
        (1, 3),
        &dev,
    )?;
    let xt = Tensor::from_vec(tr.x.clone(), (tr.n, d), &dev)?;
    let yt = Tensor::from_vec(tr.y.clone(), (tr.n, 3), &dev)?;
    let xv = (va.n > 0)
        .then(|| Tensor::from_vec(va.x.clone(), (va.n, d), &dev))
        .transpose()?;
    let yv = (va.n > 0)
        .then(|| Tensor::from_vec(va.y.clone(), (va.n, 3), &dev))
        .transpose()?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let net = Net::new(&arch, &mut rng)?;
    let mut opt = candle_nn::AdamW::new(
        net.vars(),
        ParamsAdamW {
            lr: cfg.learning_rate,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    let mut order: Vec<u32> = (0..tr.n as u32).collect();
    let mut curve = Vec::with_capacity(cfg.epochs);
    let t0 = Instant::now();
    for epoch in 1..=cfg.epochs {
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted(epoch - 1));
        }
        order.shuffle(&mut rng);
        for batch in order.chunks(cfg.batch_size.max(1)) {
            let idx = Tensor::from_slice(batch, batch.len(), &dev)?;
            let (x, y) = (xt.index_select(&idx, 0)?, yt.index_select(&idx, 0)?);
            let l = loss(&net.forward(&x)?, &y, &col)?;
            opt.backward_step(&l)?;
        }
        let train_loss = loss(&net.forward(&xt)?, &yt, &col)?.to_scalar::<f32>()? as f64;
        let val_loss = match (&xv, &yv) {
            (Some(x), Some(y)) => loss(&net.forward(x)?, y, &col)?.to_scalar::<f32>()? as f64,
            _ => f64::NAN,
        };
        let e = Epoch {
            epoch,
            train_loss,
            val_loss,
        };
        progress(&e);
        curve.push(e);
    }
    Ok(Trained {
        weights: net.weights()?,
        normalisation: norm,
        curve,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The candle network's outputs (de-normalised) for raw features, to check the predictor by.
pub fn candle_outputs(
    weights: &Weights,
    arch: &Architecture,
    norm: &Normalisation,
    raw_x: &[f32],
    n: usize,
) -> Result<Vec<f32>> {
    let dev = Device::Cpu;
    let d = arch.kind.input_dim();
    let mut h = Tensor::from_vec(raw_x.to_vec(), (n, d), &dev)?;
    h = h
        .broadcast_sub(&Tensor::from_vec(norm.input_mean.clone(), (1, d), &dev)?)?
        .broadcast_div(&Tensor::from_vec(norm.input_std.clone(), (1, d), &dev)?)?;
    let dims = arch.layers();
    for (i, ((w, b), (din, dout))) in weights.layers.iter().zip(&dims).enumerate() {
        let w = Tensor::from_vec(w.clone(), (*dout, *din), &dev)?;
        h = h
            .matmul(&w.t()?)?
            .broadcast_add(&Tensor::from_vec(b.clone(), *dout, &dev)?)?;
        if i + 1 < dims.len() {
            h = h.relu()?;
        }
    }
    let h = h
        .broadcast_mul(&Tensor::from_vec(norm.output_std.to_vec(), (1, 3), &dev)?)?
        .broadcast_add(&Tensor::from_vec(norm.output_mean.to_vec(), (1, 3), &dev)?)?;
    Ok(h.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?)
}
