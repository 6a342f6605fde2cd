//! How good a model is: its SE(2) loss over a set, and the open-loop error of multi-push
//! predictions on held-out trajectories.
use crate::data::{windows, Transition};
use crate::predictor::Predictor;
use planar::{se2_loss, Pose2};
use serde::{Deserialize, Serialize};

/// The mean SE(2) loss of one-step predictions over `ts`.
pub fn mean_loss(p: &mut Predictor, ts: &[Transition]) -> f64 {
    if ts.is_empty() {
        return f64::NAN;
    }
    let states: Vec<Pose2> = ts.iter().map(|t| t.before).collect();
    let actions: Vec<_> = ts.iter().map(|t| t.action).collect();
    let next = p.predict(&states, &actions);
    let r_g = p.r_g();
    next.iter()
        .zip(ts)
        .map(|(n, t)| se2_loss(n, &t.after, r_g))
        .sum::<f64>()
        / ts.len() as f64
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenLoop {
    pub pushes: usize,
    pub windows: usize,
    pub pos_mm_mean: f64,
    pub pos_mm_median: f64,
    pub ang_deg_mean: f64,
    pub ang_deg_median: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Rolls the model `n` pushes from the true start of every unbroken run of `n` pushes in `ts`,
/// with the recorded actions, and compares with where the object ended.
pub fn open_loop(p: &mut Predictor, ts: &[Transition], n: usize) -> OpenLoop {
    let ws = windows(ts, n);
    let (mut pos, mut ang) = (Vec::new(), Vec::new());
    for w in &ws {
        let mut x = w[0].before;
        for t in w {
            x = p.predict(&[x], &[t.action])[0];
        }
        let end = w[n - 1].after;
        pos.push(x.distance(&end) * 1e3);
        ang.push(x.angle_distance(&end).to_degrees());
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    OpenLoop {
        pushes: n,
        windows: ws.len(),
        pos_mm_mean: mean(&pos),
        pos_mm_median: median(pos.clone()),
        ang_deg_mean: mean(&ang),
        ang_deg_median: median(ang),
    }
}
