//! `nerfpush bench dynamics` and `nerfpush bench mppi`: the learned model's prediction and one
//! MPPI update, in process and through `/dynamics/predict` (a dynamics node started for it, on
//! loopback, as the graph runs it).
use crate::procs::Procs;
use crate::{Error, Result};
use dynamics::predictor::Kernel;
use graph::service::PREDICT_BATCH;
use graph::{GraphNode, NodeConfig};
use mppi::remote::RemoteModel;
use mppi::{Mppi, MppiConfig};
use nerfpush_msgs::{Pose2D, PredictBatchRequest, PredictBatchResponse};
use planar::{Pose2, PushAction};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The median, 10th and 90th percentiles of `v` (not empty).
pub(crate) fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize];
    (at(0.5), at(0.1), at(0.9))
}

fn random_batch(n: usize, seed: u64) -> (Vec<Pose2>, Vec<PushAction>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let states = (0..n)
        .map(|_| {
            Pose2::new(
                rng.random_range(0.3..0.8),
                rng.random_range(-0.35..0.35),
                rng.random_range(-3.0..3.0),
            )
        })
        .collect();
    let actions = (0..n)
        .map(|_| PushAction::from_unit([rng.random(), rng.random(), rng.random()]))
        .collect();
    (states, actions)
}

/// A dynamics node serving `model`, and a client that has matched it.
fn serve(
    model: &Path,
) -> Result<(
    Procs,
    GraphNode,
    graph::service::ServiceClient<PredictBatchRequest, PredictBatchResponse>,
)> {
    let mut procs = Procs::new();
    procs.spawn(
        "dynamics",
        "dynamics",
        &["--model".to_string(), model.display().to_string()],
        &[],
    )?;
    let mut node = GraphNode::new("bench_dynamics", &NodeConfig::default())?;
    let client = node.client::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH)?;
    if !client.wait_for_service(&node, Duration::from_secs(60)) {
        return Err(Error::Timeout(
            "the dynamics node did not come up within 60 s".to_string(),
        ));
    }
    // The first calls only wait for the last discovery messages.
    let (s, a) = random_batch(10, 1);
    for _ in 0..5 {
        client.call(
            &node,
            PredictBatchRequest {
                model: String::new(),
                states: s.iter().map(|x| (*x).into()).collect(),
                actions: a.iter().map(|x| (*x).into()).collect(),
                ..Default::default()
            },
            Duration::from_secs(30),
        )?;
    }
    Ok((procs, node, client))
}

/// `bench dynamics`: medians and p10/p90 (ms) of `runs` runs.
#[derive(Debug, Clone, Serialize)]
pub struct DynamicsBench {
    pub model: PathBuf,
    pub kind: String,
    pub hidden: Vec<usize>,
    /// 10,000 predictions in process.
    pub predict_10000_ms: f64,
    pub predict_10000_ms_p10: f64,
    pub predict_10000_ms_p90: f64,
    /// The `/dynamics/predict` round trip for 1,000 states.
    pub service_1000_ms: f64,
    pub service_1000_ms_p10: f64,
    pub service_1000_ms_p90: f64,
    pub runs: usize,
    /// The kernel the predictor ran on (`Avx512`, `Avx2`, `Gemm`).
    pub kernel: String,
    /// The 10,000 predictions' flops, the machine's measured FMA peak on the same threads, the
    /// time the flops take at that peak, and the measured median over it.
    pub predict_10000_mflop: f64,
    pub fma_peak_gflops: Option<f64>,
    pub predict_10000_ms_at_peak: Option<f64>,
    pub ratio_to_peak: Option<f64>,
    /// The model's tip head, where it has one: 10,000 probabilities in process (median).
    pub tip_10000_ms: Option<f64>,
}

/// `kernel`: the predictor's kernel (where the CPU has it, else gemm); `None`: the best one.
pub fn dynamics(model: &Path, runs: usize, kernel: Option<Kernel>) -> Result<DynamicsBench> {
    let (mut p, side) = dynamics::Predictor::load(model)?;
    if let Some(k) = kernel {
        p.set_kernel(k);
    }
    let (states, actions) = random_batch(10_000, 2);
    let mut next = vec![Pose2::IDENTITY; states.len()];
    p.predict_into(&states, &actions, &mut next);
    let local: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            p.predict_into(&states, &actions, &mut next);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let tip_10000_ms = if dynamics::TipHead::exists(model) {
        let (head, _) = dynamics::TipHead::load(model)?;
        let mut out = vec![0.0f32; actions.len()];
        let times: Vec<f64> = (0..runs.max(1))
            .map(|_| {
                let t = Instant::now();
                head.probabilities_into(&actions, &mut out);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        Some(percentiles(times).0)
    } else {
        None
    };
    let (procs, node, client) = serve(model)?;
    let req = PredictBatchRequest {
        model: String::new(),
        states: states[..1000].iter().map(|x| Pose2D::from(*x)).collect(),
        actions: actions[..1000].iter().map(|x| (*x).into()).collect(),
        ..Default::default()
    };
    let mut remote = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let r = client.call(&node, req.clone(), Duration::from_secs(30))?;
        remote.push(t.elapsed().as_secs_f64() * 1e3);
        if !r.success || r.next_states.len() != 1000 {
            return Err(Error::Refused(format!("/dynamics/predict: {}", r.message)));
        }
    }
    drop(procs);
    let (l50, l10, l90) = percentiles(local);
    let (r50, r10, r90) = percentiles(remote);
    let mflop = (p.flops_per_row() * states.len()) as f64 / 1e6;
    let peak = dynamics::predictor::fma_peak_gflops(20_000_000);
    // MFLOP over GFLOP/s is milliseconds.
    let at_peak = peak.map(|g| mflop / g);
    Ok(DynamicsBench {
        kernel: format!("{:?}", p.kernel()),
        predict_10000_mflop: mflop,
        fma_peak_gflops: peak,
        predict_10000_ms_at_peak: at_peak,
        ratio_to_peak: at_peak.map(|t| l50 / t),
        tip_10000_ms,
        model: model.to_path_buf(),
        kind: side.architecture.kind.to_string(),
        hidden: side.architecture.hidden.clone(),
        predict_10000_ms: l50,
        predict_10000_ms_p10: l10,
        predict_10000_ms_p90: l90,
        service_1000_ms: r50,
        service_1000_ms_p10: r10,
        service_1000_ms_p90: r90,
        runs,
    })
}

/// `bench mppi`: one update, medians and p10/p90 (ms), in process and over the graph.
#[derive(Debug, Clone, Serialize)]
pub struct MppiBench {
    pub model: PathBuf,
    pub kind: String,
    pub hidden: Vec<usize>,
    pub samples: usize,
    pub horizon: usize,
    /// The in-process predictor's kernel.
    pub kernel: String,
    pub step_ms: f64,
    pub step_ms_p10: f64,
    pub step_ms_p90: f64,
    /// Rolled out through `/dynamics/predict`.
    pub graph_step_ms: f64,
    pub graph_step_ms_p10: f64,
    pub graph_step_ms_p90: f64,
    /// Each run's update through `/dynamics/predict` over the in-process update run just
    /// before it (the two alternate, so a drift of the machine's speed hits both): median,
    /// p10, p90.
    pub graph_ratio: f64,
    pub graph_ratio_p10: f64,
    pub graph_ratio_p90: f64,
}

/// `kernel` as for [`dynamics`] (the in-process rollouts').
pub fn mppi(
    model: &Path,
    samples: usize,
    horizon: usize,
    runs: usize,
    kernel: Option<Kernel>,
) -> Result<MppiBench> {
    let (mut p, side) = dynamics::Predictor::load(model)?;
    if let Some(k) = kernel {
        p.set_kernel(k);
    }
    let kernel_used = format!("{:?}", p.kernel());
    // The tip head where the model has one, in process as the dynamics node serves it.
    let tip = if dynamics::TipHead::exists(model) {
        Some(dynamics::TipHead::load(model)?.0)
    } else {
        None
    };
    let mut p = mppi::controller::Local::new(p, tip);
    let cfg = MppiConfig {
        samples,
        horizon_steps: horizon,
        iterations: 1,
        r_g: side.r_g,
        ..MppiConfig::default()
    };
    let (x0, goal) = (Pose2::new(0.5, 0.0, 0.0), Pose2::new(0.62, 0.08, 0.6));
    let once = |m: &mut Mppi, model: &mut dyn mppi::Model| -> Result<f64> {
        let t = Instant::now();
        m.command(model, &x0, &goal)?;
        Ok(t.elapsed().as_secs_f64() * 1e3)
    };
    let (procs, node, client) = serve(model)?;
    let mut remote_model = RemoteModel {
        node: &node,
        client: &client,
        model: side.architecture.kind.to_string(),
        timeout: Duration::from_secs(30),
        with_tips: cfg.tip_penalty > 0.0,
        tips: Vec::new(),
    };
    let (mut m_local, mut m_remote) = (Mppi::new(cfg.clone()), Mppi::new(cfg));
    // One of each first (allocations, the first round trip), then the two paths in turn.
    once(&mut m_local, &mut p)?;
    once(&mut m_remote, &mut remote_model)?;
    let (mut local, mut remote, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs.max(1) {
        let l = once(&mut m_local, &mut p)?;
        let r = once(&mut m_remote, &mut remote_model)?;
        local.push(l);
        remote.push(r);
        ratio.push(r / l);
    }
    drop(procs);
    let (l50, l10, l90) = percentiles(local);
    let (r50, r10, r90) = percentiles(remote);
    let (q50, q10, q90) = percentiles(ratio);
    Ok(MppiBench {
        model: model.to_path_buf(),
        kind: side.architecture.kind.to_string(),
        hidden: side.architecture.hidden.clone(),
        samples,
        horizon,
        kernel: kernel_used,
        step_ms: l50,
        step_ms_p10: l10,
        step_ms_p90: l90,
        graph_step_ms: r50,
        graph_step_ms_p10: r10,
        graph_step_ms_p90: r90,
        graph_ratio: q50,
        graph_ratio_p10: q10,
        graph_ratio_p90: q90,
    })
}
