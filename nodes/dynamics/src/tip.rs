//! The tip head: the probability that a push tips the object (lifts it > 5 mm or tilts it > 0.1
//! rad, panda_sim's `tilted` outcome), learned from the same bags as the dynamics.
//!
//! Whether a push rocks the object depends on where it touches and in which direction it goes in
//! the object's frame: the action (cos φ, sin φ, θ, l), which is all it sees, as the absolute
//! model. A quasi-static rule needs the support polygon the object rests on, and for the clamp
//! that is decided by tenths of a millimetre the NeRF cannot resolve (its lowest parts within 0.5
//! mm of the table give a polygon 6 mm from the centre of mass on one side; within 2 mm, 14 mm);
//! the recorded outcomes say it directly. One hidden layer (ReLU), a logistic output, binary cross
//! entropy, Adam; stored beside the model it belongs to (`tip.safetensors`, `tip.json`), so a
//! model directory without one still loads and predicts no probabilities.
use crate::config::TrainConfig;
use crate::data::Transition;
use crate::model::{f32_tensor, write_files, ModelError, ModelKind};
use crate::{Error, Result};
use candle_core::{Device, Tensor, Var};
use candle_nn::{Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const TIP_FORMAT: &str = "nerfpush-tip-1";
pub const TIP_WEIGHTS_FILE: &str = "tip.safetensors";
pub const TIP_SIDECAR_FILE: &str = "tip.json";
/// Inputs: the absolute model's features of the action.
const INPUTS: usize = 4;

/// How well the head predicts the held-out trajectories' outcomes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TipScore {
    pub pushes: usize,
    pub tipped: usize,
    /// Mean binary cross entropy (nats) of the head, and of the base rate (the training set's
    /// share of tipped pushes, the same for every push): the head pays where it is lower.
    pub bce: f64,
    pub bce_base_rate: f64,
    /// Share of pushes on the right side of p = 0.5.
    pub accuracy: f64,
    /// Area under the ROC curve: the chance that a tipped push gets a higher probability than
    /// one that did not (0.5: no better than chance; none without both kinds).
    pub auc: Option<f64>,
    /// Of the pushes with p >= 0.5, the share that tipped; and the share of tipped pushes among
    /// those with p < 0.2 (what a planner that avoids p >= 0.2 would still meet).
    pub precision_at_half: f64,
    pub tipped_below_0_2: f64,
}

/// `tip.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipSidecar {
    pub format: String,
    pub hidden: usize,
    pub input_mean: Vec<f32>,
    pub input_std: Vec<f32>,
    /// The training set's share of tipped pushes.
    pub base_rate: f64,
    pub train: TrainConfig,
    pub train_pushes: usize,
    pub validation: Option<TipScore>,
    pub train_seconds: f64,
}

/// The head's weights and input scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct TipHead {
    hidden: usize,
    mean: [f32; INPUTS],
    std: [f32; INPUTS],
    /// `[hidden][INPUTS]`, row-major.
    w1: Vec<f32>,
    b1: Vec<f32>,
    w2: Vec<f32>,
    b2: f32,
    /// `w1` by input: `[INPUTS][hidden]`, so a push's hidden layer is four scaled adds of
    /// `hidden` lanes.
    w1_by_input: Vec<f32>,
}

fn features(a: &planar::PushAction) -> [f32; INPUTS] {
    let mut f = [0.0f32; INPUTS];
    ModelKind::Absolute.features(&planar::Pose2::IDENTITY, a, &mut f);
    f
}

impl TipHead {
    fn new(
        mean: [f32; INPUTS],
        std: [f32; INPUTS],
        w1: Vec<f32>,
        b1: Vec<f32>,
        w2: Vec<f32>,
        b2: f32,
    ) -> TipHead {
        let hidden = b1.len();
        let w1_by_input = (0..INPUTS)
            .flat_map(|j| (0..hidden).map(move |i| (i, j)))
            .map(|(i, j)| w1[i * INPUTS + j])
            .collect();
        TipHead {
            hidden,
            mean,
            std,
            w1,
            b1,
            w2,
            b2,
            w1_by_input,
        }
    }

    /// The probability that each push tips the object, into `out`.
    pub fn probabilities_into(&self, actions: &[planar::PushAction], out: &mut [f32]) {
        let h = self.hidden;
        let mut hid = vec![0.0f32; h];
        for (o, a) in out.iter_mut().zip(actions) {
            let f = features(a);
            hid.copy_from_slice(&self.b1);
            for (j, col) in self.w1_by_input.chunks_exact(h).enumerate() {
                let x = (f[j] - self.mean[j]) / self.std[j];
                for (v, w) in hid.iter_mut().zip(col) {
                    *v += w * x;
                }
            }
            let z = self.b2
                + hid
                    .iter()
                    .zip(&self.w2)
                    .map(|(v, w)| v.max(0.0) * w)
                    .sum::<f32>();
            *o = 1.0 / (1.0 + (-z).exp());
        }
    }

    pub fn probabilities(&self, actions: &[planar::PushAction]) -> Vec<f32> {
        let mut out = vec![0.0; actions.len()];
        self.probabilities_into(actions, &mut out);
        out
    }

    /// Whether `dir` holds a tip head.
    pub fn exists(dir: &Path) -> bool {
        dir.join(TIP_SIDECAR_FILE).exists()
    }

    pub fn save(&self, dir: &Path, sidecar: &TipSidecar) -> Result<(), ModelError> {
        let h = self.hidden;
        let b2 = [self.b2];
        let tensors = [
            ("tip.layer0.weight", vec![h, INPUTS], &self.w1[..]),
            ("tip.layer0.bias", vec![h], &self.b1[..]),
            ("tip.layer1.weight", vec![1, h], &self.w2[..]),
            ("tip.layer1.bias", vec![1], &b2[..]),
        ]
        .map(|(n, shape, v)| (n.to_string(), shape, v));
        write_files(dir, TIP_WEIGHTS_FILE, &tensors, TIP_SIDECAR_FILE, sidecar)
    }

    /// Loads the tip head of a model directory; another format, missing tensors or shapes other
    /// than the sidecar says are errors that name the file.
    pub fn load(dir: &Path) -> Result<(TipHead, TipSidecar), ModelError> {
        let err = |path: &Path, message: String| ModelError::File {
            path: path.to_path_buf(),
            message,
        };
        let sp = dir.join(TIP_SIDECAR_FILE);
        let text = std::fs::read_to_string(&sp).map_err(|e| err(&sp, e.to_string()))?;
        let side: TipSidecar = serde_json::from_str(&text)
            .map_err(|e| err(&sp, format!("not a tip head sidecar: {e}")))?;
        if side.format != TIP_FORMAT {
            return Err(err(
                &sp,
                format!("format {:?}, expected {TIP_FORMAT:?}", side.format),
            ));
        }
        let scale_ok = side.input_mean.len() == INPUTS
            && side.input_std.len() == INPUTS
            && side.input_std.iter().all(|s| *s > 0.0 && s.is_finite())
            && side.hidden > 0;
        if !scale_ok {
            return Err(err(
                &sp,
                "the input scaling does not fit 4 inputs or has a zero scale".into(),
            ));
        }
        let wp = dir.join(TIP_WEIGHTS_FILE);
        let raw = std::fs::read(&wp).map_err(|e| err(&wp, e.to_string()))?;
        let st = safetensors::SafeTensors::deserialize(&raw)
            .map_err(|e| err(&wp, format!("not a safetensors file: {e}")))?;
        let get =
            |name: &str, shape: &[usize]| f32_tensor(&st, &wp, name, shape, "the sidecar needs");
        let h = side.hidden;
        let head = TipHead::new(
            std::array::from_fn(|j| side.input_mean[j]),
            std::array::from_fn(|j| side.input_std[j]),
            get("tip.layer0.weight", &[h, INPUTS])?,
            get("tip.layer0.bias", &[h])?,
            get("tip.layer1.weight", &[1, h])?,
            get("tip.layer1.bias", &[1])?[0],
        );
        let finite = head
            .w1
            .iter()
            .chain(&head.b1)
            .chain(&head.w2)
            .chain([&head.b2])
            .all(|v| v.is_finite());
        if !finite {
            return Err(err(&wp, "the tip head's weights are not all finite".into()));
        }
        Ok((head, side))
    }

    /// Scores the head on `ts` against the base rate `base`.
    pub fn score(&self, ts: &[Transition], base: f64) -> Option<TipScore> {
        if ts.is_empty() {
            return None;
        }
        let actions: Vec<planar::PushAction> = ts.iter().map(|t| t.action).collect();
        let p = self.probabilities(&actions);
        Some(score(&p, ts, base))
    }
}

fn bce(p: f64, y: bool) -> f64 {
    let p = p.clamp(1e-7, 1.0 - 1e-7);
    if y {
        -p.ln()
    } else {
        -(1.0 - p).ln()
    }
}

fn score(p: &[f32], ts: &[Transition], base: f64) -> TipScore {
    let n = ts.len();
    let tipped = ts.iter().filter(|t| t.tipped).count();
    let mean = |f: &dyn Fn(usize) -> f64| (0..n).map(f).sum::<f64>() / n as f64;
    let bce_head = mean(&|i| bce(p[i] as f64, ts[i].tipped));
    let bce_base = mean(&|i| bce(base, ts[i].tipped));
    let accuracy = mean(&|i| ((p[i] >= 0.5) == ts[i].tipped) as u8 as f64);
    // AUC by ranks (ties count a half).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| p[*a].total_cmp(&p[*b]));
    let (mut rank_sum, mut i) = (0.0, 0);
    while i < n {
        let mut j = i;
        while j + 1 < n && p[order[j + 1]] == p[order[i]] {
            j += 1;
        }
        let rank = 0.5 * ((i + 1) + (j + 1)) as f64;
        rank_sum += rank * order[i..=j].iter().filter(|k| ts[**k].tipped).count() as f64;
        i = j + 1;
    }
    let (pos, neg) = (tipped as f64, (n - tipped) as f64);
    let auc = (pos > 0.0 && neg > 0.0).then(|| (rank_sum - pos * (pos + 1.0) / 2.0) / (pos * neg));
    let share = |sel: &dyn Fn(usize) -> bool| {
        let k: Vec<usize> = (0..n).filter(|i| sel(*i)).collect();
        k.iter().filter(|i| ts[**i].tipped).count() as f64 / k.len().max(1) as f64
    };
    TipScore {
        pushes: n,
        tipped,
        bce: bce_head,
        bce_base_rate: bce_base,
        accuracy,
        auc,
        precision_at_half: share(&|i| p[i] >= 0.5),
        tipped_below_0_2: share(&|i| p[i] < 0.2),
    }
}

/// Width of the head's hidden layer.
pub const TIP_HIDDEN: usize = 32;

/// Trains a tip head on `train` (Adam at the config's rate, its epochs, batch size and seed),
/// scored on `val`; stopped with an error between two epochs once `stop` is set.
pub fn train_tip(
    train: &[Transition],
    val: &[Transition],
    cfg: &TrainConfig,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(TipHead, TipSidecar)> {
    if train.is_empty() {
        return Err(Error::Invalid("no training transitions".into()));
    }
    let t0 = std::time::Instant::now();
    let n = train.len();
    let raw: Vec<[f32; INPUTS]> = train.iter().map(|t| features(&t.action)).collect();
    let (m, sd) = crate::train::mean_std(raw.as_flattened(), n, INPUTS);
    let mean: [f32; INPUTS] = std::array::from_fn(|j| m[j]);
    let std: [f32; INPUTS] = std::array::from_fn(|j| sd[j]);
    let x: Vec<f32> = raw
        .iter()
        .flat_map(|r| (0..INPUTS).map(move |j| (r[j] - mean[j]) / std[j]))
        .collect();
    let y: Vec<f32> = train.iter().map(|t| t.tipped as u8 as f32).collect();
    let base_rate = y.iter().map(|v| *v as f64).sum::<f64>() / n as f64;
    let dev = Device::Cpu;
    let xt = Tensor::from_vec(x, (n, INPUTS), &dev)?;
    let yt = Tensor::from_vec(y, (n, 1), &dev)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let h = TIP_HIDDEN;
    let uniform = |rng: &mut rand::rngs::StdRng, len: usize, fan_in: usize| -> Vec<f32> {
        let b = 1.0 / (fan_in as f32).sqrt();
        (0..len).map(|_| rng.random_range(-b..b)).collect()
    };
    let w1 = Var::from_tensor(&Tensor::from_vec(
        uniform(&mut rng, h * INPUTS, INPUTS),
        (h, INPUTS),
        &dev,
    )?)?;
    let b1 = Var::from_tensor(&Tensor::from_vec(uniform(&mut rng, h, INPUTS), h, &dev)?)?;
    let w2 = Var::from_tensor(&Tensor::from_vec(uniform(&mut rng, h, h), (1, h), &dev)?)?;
    // The output starts at the base rate's logit.
    let b0 = (base_rate.clamp(1e-3, 1.0 - 1e-3) / (1.0 - base_rate.clamp(1e-3, 1.0 - 1e-3))).ln();
    let b2 = Var::from_tensor(&Tensor::from_vec(vec![b0 as f32], 1, &dev)?)?;
    let forward = |x: &Tensor| -> Result<Tensor> {
        let hid = x
            .matmul(&w1.as_tensor().t()?)?
            .broadcast_add(b1.as_tensor())?
            .relu()?;
        Ok(hid
            .matmul(&w2.as_tensor().t()?)?
            .broadcast_add(b2.as_tensor())?)
    };
    // Binary cross entropy of logits z: max(z, 0) - z y + log(1 + exp(-|z|)).
    let loss = |z: &Tensor, y: &Tensor| -> Result<Tensor> {
        let soft = z.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?;
        Ok(z.relu()?.sub(&z.mul(y)?)?.add(&soft)?.mean_all()?)
    };
    let mut opt = candle_nn::AdamW::new(
        vec![w1.clone(), b1.clone(), w2.clone(), b2.clone()],
        ParamsAdamW {
            lr: cfg.learning_rate,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    let mut order: Vec<u32> = (0..n as u32).collect();
    for epoch in 1..=cfg.epochs {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(Error::Interrupted(epoch - 1));
        }
        order.shuffle(&mut rng);
        for batch in order.chunks(cfg.batch_size.max(1)) {
            let idx = Tensor::from_slice(batch, batch.len(), &dev)?;
            let l = loss(
                &forward(&xt.index_select(&idx, 0)?)?,
                &yt.index_select(&idx, 0)?,
            )?;
            opt.backward_step(&l)?;
        }
    }
    let head = TipHead::new(
        mean,
        std,
        w1.as_tensor().flatten_all()?.to_vec1()?,
        b1.as_tensor().to_vec1()?,
        w2.as_tensor().flatten_all()?.to_vec1()?,
        b2.as_tensor().to_vec1::<f32>()?[0],
    );
    let side = TipSidecar {
        format: TIP_FORMAT.into(),
        hidden: h,
        input_mean: mean.to_vec(),
        input_std: std.to_vec(),
        base_rate,
        train: TrainConfig {
            hidden: vec![h],
            ..cfg.clone()
        },
        train_pushes: n,
        validation: head.score(val, base_rate),
        train_seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((head, side))
}

#[cfg(test)]
mod tests {
    use super::*;
    use planar::{Pose2, PushAction};

    /// Pushes that tip exactly when they go along +x in the object's frame (phi near pi, the
    /// contact on the -x side, pushed towards +x): a rule the head must find from the outcomes.
    fn pushes(n: usize, seed: u64) -> Vec<Transition> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|k| {
                let a = PushAction::from_unit([rng.random(), rng.random(), rng.random()]);
                let dir = a.phi + std::f64::consts::PI + a.theta;
                Transition {
                    trajectory: (0, k as u64 / 10),
                    push_id: k as u64,
                    before: Pose2::IDENTITY,
                    action: a,
                    after: Pose2::IDENTITY,
                    tipped: dir.cos() > 0.7,
                }
            })
            .collect()
    }

    #[test]
    fn the_head_learns_which_pushes_tip_and_round_trips_through_its_files() {
        let (train, val) = (pushes(2000, 1), pushes(500, 2));
        let cfg = TrainConfig {
            epochs: 60,
            learning_rate: 1e-2,
            ..TrainConfig::default()
        };
        let (head, side) = train_tip(
            &train,
            &val,
            &cfg,
            &std::sync::atomic::AtomicBool::new(false),
        )
        .unwrap();
        let s = side.validation.clone().unwrap();
        assert!(s.auc.unwrap() > 0.97, "{s:?}");
        assert!(s.bce < 0.5 * s.bce_base_rate, "{s:?}");
        assert!(s.accuracy > 0.93, "{s:?}");
        let dir = tempfile::tempdir().unwrap();
        head.save(dir.path(), &side).unwrap();
        assert!(TipHead::exists(dir.path()));
        let (back, back_side) = TipHead::load(dir.path()).unwrap();
        assert_eq!(back, head);
        assert_eq!(back_side, side);
        let acts: Vec<PushAction> = val.iter().map(|t| t.action).collect();
        assert_eq!(back.probabilities(&acts), head.probabilities(&acts));
        // The layer by input gives what the stored row-major weights give, push by push.
        for (a, p) in acts.iter().zip(head.probabilities(&acts)) {
            let f = features(a);
            let x: Vec<f32> = (0..INPUTS)
                .map(|j| (f[j] - head.mean[j]) / head.std[j])
                .collect();
            let z: f32 = head.b2
                + (0..head.hidden)
                    .map(|i| {
                        let row = &head.w1[i * INPUTS..(i + 1) * INPUTS];
                        let v = head.b1[i] + row.iter().zip(&x).map(|(w, x)| w * x).sum::<f32>();
                        head.w2[i] * v.max(0.0)
                    })
                    .sum::<f32>();
            let reference = 1.0 / (1.0 + (-z).exp());
            assert!((p - reference).abs() < 1e-5, "{p} against {reference}");
        }
        // A corrupt weights file is an error naming it, not a panic.
        std::fs::write(dir.path().join(TIP_WEIGHTS_FILE), b"not safetensors").unwrap();
        let e = TipHead::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(TIP_WEIGHTS_FILE), "{e}");
    }

    #[test]
    fn the_score_ranks_and_counts() {
        let t = |tipped| Transition {
            trajectory: (0, 0),
            push_id: 0,
            before: Pose2::IDENTITY,
            action: PushAction::new(0.0, 0.0, 0.5),
            after: Pose2::IDENTITY,
            tipped,
        };
        let ts = [t(false), t(true), t(false), t(true)];
        let s = score(&[0.1, 0.9, 0.6, 0.4], &ts, 0.5);
        // Pairs (tipped, not): (0.9, 0.1) (0.9, 0.6) (0.4, 0.1) right, (0.4, 0.6) wrong.
        assert!((s.auc.unwrap() - 0.75).abs() < 1e-12, "{s:?}");
        assert_eq!(score(&[0.1, 0.2], &ts[..1].repeat(2), 0.5).auc, None);
        assert!((s.accuracy - 0.5).abs() < 1e-12);
        assert!((s.precision_at_half - 0.5).abs() < 1e-12);
        assert!((s.bce_base_rate - std::f64::consts::LN_2).abs() < 1e-9);
    }
}
