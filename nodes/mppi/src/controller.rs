//! MPPI (model predictive path integral control) over the report's push actions: K sequences of
//! H pushes sampled around a nominal plan with Gaussian noise on (phi, theta, l), phi wrapped
//! and theta, l kept in their ranges; each rolled out through the learned dynamics; costs from
//! the SE(2) distance to the goal (r_g from the contour) at every step plus a terminal weight;
//! the plan moved by the exponentially weighted noise (temperature lambda); warm-started by
//! shifting the plan one push after each command. Seeded, so a replay gives the same commands.
use planar::action::{LENGTH_RANGE, THETA_RANGE};
use planar::{wrap_angle, Contour, Pose2, PushAction, ARM_REACH_M, MAX_PUSH_LENGTH_M};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Why a model could not predict (the graph path: `/dynamics/predict` failed, refused, or
/// answered the wrong number of states).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ModelError(pub String);

/// Why MPPI could not plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("every rollout's cost is NaN or infinite")]
    NonFiniteCost,
}

/// A dynamics model MPPI rolls out through.
pub trait Model {
    /// The next state of each (state, action) pair, into `next`.
    fn step(
        &mut self,
        states: &[Pose2],
        actions: &[PushAction],
        next: &mut [Pose2],
    ) -> Result<(), ModelError>;

    /// Whether the next state is the state composed with a motion of the action alone (the
    /// absolute model): then all K x H actions go through the model in one batch.
    fn state_free(&self) -> bool {
        false
    }

    /// The probability that each of `actions`, the actions of the last [`Model::step`], tips
    /// the object, one per push, where the model has a tip head ([`dynamics::TipHead`]); `None`
    /// where it has none. Asked only when the tip penalty is on.
    fn tip_probabilities(&mut self, actions: &[PushAction]) -> Option<&[f32]> {
        let _ = actions;
        None
    }
}

/// The in-process model: the predictor and, where its directory has one, its tip head.
pub struct Local {
    pub predictor: dynamics::Predictor,
    pub tip: Option<dynamics::TipHead>,
    tips: Vec<f32>,
}

impl Local {
    pub fn new(predictor: dynamics::Predictor, tip: Option<dynamics::TipHead>) -> Local {
        Local {
            predictor,
            tip,
            tips: Vec::new(),
        }
    }
}

impl Model for Local {
    fn step(
        &mut self,
        states: &[Pose2],
        actions: &[PushAction],
        next: &mut [Pose2],
    ) -> Result<(), ModelError> {
        self.predictor.step(states, actions, next)
    }

    fn state_free(&self) -> bool {
        self.predictor.state_free()
    }

    fn tip_probabilities(&mut self, actions: &[PushAction]) -> Option<&[f32]> {
        let head = self.tip.as_ref()?;
        self.tips.resize(actions.len(), 0.0);
        head.probabilities_into(actions, &mut self.tips);
        Some(&self.tips)
    }
}

/// A model behind a `&mut` is the model (the node boxes either path from a borrow).
impl<M: Model + ?Sized> Model for &mut M {
    fn step(
        &mut self,
        states: &[Pose2],
        actions: &[PushAction],
        next: &mut [Pose2],
    ) -> Result<(), ModelError> {
        (**self).step(states, actions, next)
    }

    fn state_free(&self) -> bool {
        (**self).state_free()
    }

    fn tip_probabilities(&mut self, actions: &[PushAction]) -> Option<&[f32]> {
        (**self).tip_probabilities(actions)
    }
}

impl Model for dynamics::Predictor {
    fn step(
        &mut self,
        states: &[Pose2],
        actions: &[PushAction],
        next: &mut [Pose2],
    ) -> Result<(), ModelError> {
        self.predict_into(states, actions, next);
        Ok(())
    }

    fn state_free(&self) -> bool {
        self.kind() == dynamics::ModelKind::Absolute
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    /// K: sampled action sequences.
    pub samples: usize,
    /// H: pushes per sequence.
    pub horizon_steps: usize,
    /// lambda: the softmin's temperature, in units of the cost.
    pub temperature: f64,
    /// The noise's standard deviation on (phi, theta, l).
    pub noise_sigma: [f64; 3],
    /// The last step's cost counts this many times more.
    pub terminal_weight: f64,
    /// MPPI updates of the plan before each command.
    pub iterations: usize,
    /// The cost's weight of the squared angle error (the SE(2) loss's r_g).
    pub r_g: f64,
    pub seed: u64,
    /// Added to a rollout's cost for each push the arm could not make: the finger would come
    /// down, or the push end, outside [`planar::ARM_REACH_M`] (needs the contour, [`Mppi::set_contour`]).
    pub reach_penalty: f64,
    /// Added to a rollout's cost when its first push is predicted to move the object less than
    /// 2 mm and 0.02 rad: a push the model expects to miss or glance off spends the episode's
    /// budget for nothing (near the goal MPPI otherwise "waits" with such pushes).
    pub idle_penalty: f64,
    /// Added to a rollout's cost for each push, times the probability the model's tip head gives
    /// that it tips the object (nothing where the model has no tip head).
    pub tip_penalty: f64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        MppiConfig {
            samples: 1000,
            horizon_steps: 10,
            temperature: 0.002,
            noise_sigma: [1.0, 0.6, 0.3],
            terminal_weight: 5.0,
            iterations: 3,
            r_g: 0.04,
            seed: 1,
            reach_penalty: 1.0,
            idle_penalty: 1.0,
            tip_penalty: TIP_PENALTY,
        }
    }
}

/// The default [`MppiConfig::tip_penalty`]: off. On the clamp (seed 6161, 50 trials each) 0.2
/// halved the share of pushes that tipped it (14.1 % to 6.9 %, 5.6 % with a model trained on the
/// untipped pushes) but not the failures: 26/50 succeeded without it, 19/50 and 27/50 with it.
pub const TIP_PENALTY: f64 = 0.0;

/// Whether a predicted motion (in the object's frame) is no motion to speak of.
fn idle(motion: &Pose2) -> bool {
    motion.x.hypot(motion.y) < 0.002 && wrap_angle(motion.theta).abs() < 0.02
}

/// The SE(2) distance of `x` to `goal` (the report's loss, with r_g on the squared angle).
pub fn cost(x: &Pose2, goal: &Pose2, r_g: f64) -> f64 {
    planar::se2_loss(x, goal, r_g)
}

/// Where the finger comes down and where the push ends for an action, from the contour: phi in
/// 1024 bins, each with its contact point (the report's max-dot-product rule at the bin's
/// centre) and the direction from it to the centre of mass.
struct Reach {
    bins: Vec<([f64; 2], f64)>,
}

const REACH_BINS: usize = 1024;
/// How far behind the contact, along the push, the finger tip is taken to come down (m). With
/// nothing in the way it is 0.0315 (the closed fingers' half depth and the simulator's 2 cm
/// standoff); action_sampler's descent check moves it farther back over an overhang: in the
/// recorded pushes its median was 0.042-0.047 m and its 90th percentile 0.067-0.107 m.
const DESCENT_BEHIND_M: f64 = 0.055;

impl Reach {
    fn new(contour: &Contour) -> Option<Reach> {
        let bins = (0..REACH_BINS)
            .map(|b| {
                let phi = -std::f64::consts::PI
                    + (b as f64 + 0.5) * std::f64::consts::TAU / REACH_BINS as f64;
                planar::action::contact_index(contour, phi).map(|k| {
                    let p = contour.points()[k];
                    (p, (-p[1]).atan2(-p[0]))
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Reach { bins })
    }

    /// Whether the arm can make `a` with the object at `x`.
    fn reachable(&self, x: &Pose2, a: &PushAction) -> bool {
        let b = (((a.phi + std::f64::consts::PI) / std::f64::consts::TAU * REACH_BINS as f64)
            as usize)
            .min(REACH_BINS - 1);
        let (p, to_com) = self.bins[b];
        let c = x.transform_point(p);
        let (sin, cos) = (x.theta + to_com + a.theta).sin_cos();
        let l = a.length_fraction * MAX_PUSH_LENGTH_M;
        let down = (c[0] - DESCENT_BEHIND_M * cos).hypot(c[1] - DESCENT_BEHIND_M * sin);
        let end = (c[0] + l * cos).hypot(c[1] + l * sin);
        let [near, far] = ARM_REACH_M;
        (near..=far).contains(&down) && (near..=far).contains(&end)
    }
}

/// The noise seed of an episode towards `goal` (FNV-1a over the seed's and the goal's bits).
pub fn episode_seed(seed: u64, goal: &Pose2) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for word in [
        seed,
        goal.x.to_bits(),
        goal.y.to_bits(),
        goal.theta.to_bits(),
    ] {
        for b in word.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

pub struct Mppi {
    cfg: MppiConfig,
    reach: Option<Reach>,
    /// First pushes refused from the current pose: samples that start like one pay the penalty.
    refused: Vec<PushAction>,
    rng: StdRng,
    nominal: Vec<PushAction>,
    // Preallocated: K x H noise, actions and states, K costs and weights.
    noise: Vec<[f64; 3]>,
    actions: Vec<PushAction>,
    motion: Vec<Pose2>,
    states: Vec<Pose2>,
    next: Vec<Pose2>,
    costs: Vec<f64>,
}

/// What one command found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub action: PushAction,
    /// The nominal plan's predicted cost and its predicted end.
    pub cost: f64,
    pub predicted_end: Pose2,
    pub best_cost: f64,
}

fn clamp(a: PushAction) -> PushAction {
    PushAction {
        phi: wrap_angle(a.phi),
        theta: a.theta.clamp(THETA_RANGE[0], THETA_RANGE[1]),
        length_fraction: a.length_fraction.clamp(LENGTH_RANGE[0], LENGTH_RANGE[1]),
    }
}

impl Mppi {
    pub fn new(cfg: MppiConfig) -> Mppi {
        let (k, h) = (cfg.samples.max(1), cfg.horizon_steps.max(1));
        Mppi {
            reach: None,
            refused: Vec::new(),
            rng: StdRng::seed_from_u64(cfg.seed),
            nominal: vec![PushAction::new(0.0, 0.0, 0.5); h],
            noise: vec![[0.0; 3]; k * h],
            actions: vec![PushAction::default(); k * h],
            motion: vec![Pose2::IDENTITY; k * h],
            states: vec![Pose2::IDENTITY; k],
            next: vec![Pose2::IDENTITY; k],
            costs: vec![0.0; k],
            cfg,
        }
    }

    pub fn config(&self) -> &MppiConfig {
        &self.cfg
    }

    /// New settings from the next update on (a parameter set while the node runs): the buffers
    /// take the new K and H, the plan keeps its first pushes (a longer horizon is padded as a
    /// new plan is), and the random stream goes on.
    pub fn reconfigure(&mut self, cfg: MppiConfig) {
        let (k, h) = (cfg.samples.max(1), cfg.horizon_steps.max(1));
        self.nominal.resize(h, PushAction::new(0.0, 0.0, 0.5));
        self.noise = vec![[0.0; 3]; k * h];
        self.actions = vec![PushAction::default(); k * h];
        self.motion = vec![Pose2::IDENTITY; k * h];
        self.states = vec![Pose2::IDENTITY; k];
        self.next = vec![Pose2::IDENTITY; k];
        self.costs = vec![0.0; k];
        self.cfg = cfg;
    }

    /// The object's contour (object frame): rollouts then pay `reach_penalty` for pushes the arm
    /// cannot make. `None` (or a contour without points) turns that off.
    pub fn set_contour(&mut self, contour: Option<&Contour>) {
        self.reach = contour.and_then(Reach::new);
    }

    /// The last command's push was refused (unreachable, say) and nothing moved: from this pose,
    /// first pushes within 0.35 rad of its phi and 0.5 rad of its theta pay `reach_penalty`, and
    /// the plan starts over. [`Mppi::moved`] forgets them.
    pub fn refused(&mut self, a: PushAction) {
        self.refused.push(a);
        self.nominal
            .iter_mut()
            .for_each(|a| *a = PushAction::new(0.0, 0.0, 0.5));
    }

    /// The object moved: refusals from the old pose no longer say anything.
    pub fn moved(&mut self) {
        self.refused.clear();
    }

    fn like_refused(&self, a: &PushAction) -> bool {
        self.refused
            .iter()
            .any(|r| wrap_angle(a.phi - r.phi).abs() < 0.35 && (a.theta - r.theta).abs() < 0.5)
    }

    /// A new episode towards `goal`: the plan starts over, and the noise stream restarts from a
    /// seed of the configured seed and the goal's bits, so an episode's pushes depend on its goal,
    /// its start and the models, not on the episodes that came before it.
    pub fn reset(&mut self, goal: &Pose2) {
        self.refused.clear();
        self.nominal
            .iter_mut()
            .for_each(|a| *a = PushAction::new(0.0, 0.0, 0.5));
        self.rng = StdRng::seed_from_u64(episode_seed(self.cfg.seed, goal));
    }

    /// The current plan (H actions).
    pub fn nominal(&self) -> &[PushAction] {
        &self.nominal
    }

    /// Rolls every sampled sequence from `x0`, filling `costs`.
    fn rollout(
        &mut self,
        model: &mut dyn Model,
        x0: &Pose2,
        goal: &Pose2,
    ) -> Result<(), ModelError> {
        let (k, h) = (self.cfg.samples.max(1), self.cfg.horizon_steps.max(1));
        let r_g = self.cfg.r_g;
        self.costs.iter_mut().for_each(|c| *c = 0.0);
        if !self.refused.is_empty() {
            for s in 0..k {
                if self.like_refused(&self.actions[s * h]) {
                    self.costs[s] += self.cfg.reach_penalty;
                }
            }
        }
        if model.state_free() {
            // One batch: each action's motion in the object's frame, then composed along.
            let origin = vec![Pose2::IDENTITY; k * h];
            model.step(&origin, &self.actions, &mut self.motion)?;
            let tips = match self.cfg.tip_penalty > 0.0 {
                true => model.tip_probabilities(&self.actions),
                false => None,
            };
            if let Some(tips) = tips.filter(|t| t.len() == k * h) {
                for (s, p) in tips.chunks_exact(h).enumerate() {
                    self.costs[s] +=
                        self.cfg.tip_penalty * p.iter().map(|p| *p as f64).sum::<f64>();
                }
            }
            for s in 0..k {
                if idle(&self.motion[s * h]) {
                    self.costs[s] += self.cfg.idle_penalty;
                }
                let mut x = *x0;
                for t in 0..h {
                    if let Some(reach) = &self.reach {
                        if !reach.reachable(&x, &self.actions[s * h + t]) {
                            self.costs[s] += self.cfg.reach_penalty;
                        }
                    }
                    x = x.compose(&self.motion[s * h + t]);
                    let w = if t + 1 == h {
                        self.cfg.terminal_weight
                    } else {
                        1.0
                    };
                    self.costs[s] += w * cost(&x, goal, r_g);
                }
            }
        } else {
            self.states.iter_mut().for_each(|x| *x = *x0);
            let mut step_actions = vec![PushAction::default(); k];
            for t in 0..h {
                for s in 0..k {
                    step_actions[s] = self.actions[s * h + t];
                    if let Some(reach) = &self.reach {
                        if !reach.reachable(&self.states[s], &step_actions[s]) {
                            self.costs[s] += self.cfg.reach_penalty;
                        }
                    }
                }
                model.step(&self.states, &step_actions, &mut self.next)?;
                let tips = match self.cfg.tip_penalty > 0.0 {
                    true => model.tip_probabilities(&step_actions),
                    false => None,
                };
                if let Some(tips) = tips.filter(|t| t.len() == k) {
                    for (c, p) in self.costs.iter_mut().zip(tips) {
                        *c += self.cfg.tip_penalty * *p as f64;
                    }
                }
                let w = if t + 1 == h {
                    self.cfg.terminal_weight
                } else {
                    1.0
                };
                for s in 0..k {
                    if t == 0 && idle(&self.states[s].inverse().compose(&self.next[s])) {
                        self.costs[s] += self.cfg.idle_penalty;
                    }
                    self.states[s] = self.next[s];
                    self.costs[s] += w * cost(&self.next[s], goal, r_g);
                }
            }
        }
        Ok(())
    }

    /// One update of the plan from `x0` towards `goal`.
    fn update(
        &mut self,
        model: &mut dyn Model,
        x0: &Pose2,
        goal: &Pose2,
    ) -> Result<f64, PlanError> {
        let (k, h) = (self.cfg.samples.max(1), self.cfg.horizon_steps.max(1));
        let sigma = self.cfg.noise_sigma;
        for s in 0..k {
            for t in 0..h {
                // The first sample is the plan itself.
                let e = if s == 0 {
                    [0.0; 3]
                } else {
                    [0, 1, 2].map(|j| {
                        sigma[j]
                            * <StandardNormal as Distribution<f64>>::sample(
                                &StandardNormal,
                                &mut self.rng,
                            )
                    })
                };
                let n = self.nominal[t];
                let a = clamp(PushAction {
                    phi: n.phi + e[0],
                    theta: n.theta + e[1],
                    length_fraction: n.length_fraction + e[2],
                });
                // The noise actually applied, after wrapping and clamping.
                self.noise[s * h + t] = [
                    wrap_angle(a.phi - n.phi),
                    a.theta - n.theta,
                    a.length_fraction - n.length_fraction,
                ];
                self.actions[s * h + t] = a;
            }
        }
        self.rollout(model, x0, goal)?;
        let best = self.costs.iter().cloned().fold(f64::INFINITY, f64::min);
        if !best.is_finite() {
            return Err(PlanError::NonFiniteCost);
        }
        let lambda = self.cfg.temperature.max(1e-12);
        let mut total = 0.0;
        let mut step = vec![[0.0f64; 3]; h];
        for s in 0..k {
            let w = (-(self.costs[s] - best) / lambda).exp();
            total += w;
            for t in 0..h {
                for j in 0..3 {
                    step[t][j] += w * self.noise[s * h + t][j];
                }
            }
        }
        for t in 0..h {
            let n = self.nominal[t];
            self.nominal[t] = clamp(PushAction {
                phi: n.phi + step[t][0] / total,
                theta: n.theta + step[t][1] / total,
                length_fraction: n.length_fraction + step[t][2] / total,
            });
        }
        Ok(best)
    }

    /// The cost and end of the nominal plan from `x0`.
    pub fn evaluate(
        &mut self,
        model: &mut dyn Model,
        x0: &Pose2,
        goal: &Pose2,
    ) -> Result<(f64, Pose2), ModelError> {
        let mut x = *x0;
        let mut c = 0.0;
        let h = self.nominal.len();
        // A state-free model's motions in one batch, composed along as the rollouts compose
        // theirs (through /dynamics/predict one round trip instead of one per push).
        let motions = if model.state_free() {
            let mut m = vec![Pose2::IDENTITY; h];
            model.step(&vec![Pose2::IDENTITY; h], &self.nominal, &mut m)?;
            Some(m)
        } else {
            None
        };
        for (t, a) in self.nominal.clone().iter().enumerate() {
            x = match &motions {
                Some(m) => x.compose(&m[t]),
                None => {
                    let mut next = [Pose2::IDENTITY];
                    model.step(&[x], &[*a], &mut next)?;
                    next[0]
                }
            };
            c += if t + 1 == h {
                self.cfg.terminal_weight
            } else {
                1.0
            } * cost(&x, goal, self.cfg.r_g);
        }
        Ok((c, x))
    }

    /// The push to make now from `x0` towards `goal`; the plan then moves on one push.
    pub fn command(
        &mut self,
        model: &mut dyn Model,
        x0: &Pose2,
        goal: &Pose2,
    ) -> Result<Plan, PlanError> {
        let mut best_cost = f64::INFINITY;
        for _ in 0..self.cfg.iterations.max(1) {
            best_cost = best_cost.min(self.update(model, x0, goal)?);
        }
        let (cost, predicted_end) = self.evaluate(model, x0, goal)?;
        let action = self.nominal[0];
        self.nominal.rotate_left(1);
        let last = self.nominal.len() - 1;
        self.nominal[last] = PushAction::new(0.0, 0.0, 0.5);
        Ok(Plan {
            action,
            cost,
            predicted_end,
            best_cost,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A push moves the object away from the contact, along the push, by 0.8 of its length.
    pub struct Law;
    impl Model for Law {
        fn step(
            &mut self,
            states: &[Pose2],
            actions: &[PushAction],
            next: &mut [Pose2],
        ) -> Result<(), ModelError> {
            for ((s, a), n) in states.iter().zip(actions).zip(next.iter_mut()) {
                let dir = a.phi + std::f64::consts::PI + a.theta;
                let d = 0.08 * a.length_fraction;
                *n = s.compose(&Pose2::new(
                    d * dir.cos(),
                    d * dir.sin(),
                    0.5 * a.theta * a.length_fraction,
                ));
            }
            Ok(())
        }

        fn state_free(&self) -> bool {
            true
        }
    }

    fn square() -> Contour {
        let mut pts = Vec::new();
        for side in 0..4 {
            for k in 0..16 {
                let t = -0.05 + 0.1 * k as f64 / 16.0;
                pts.push(match side {
                    0 => [t, -0.05],
                    1 => [0.05, t],
                    2 => [-t, 0.05],
                    _ => [-0.05, -t],
                });
            }
        }
        Contour::new(pts).unwrap()
    }

    #[test]
    fn with_the_contour_it_plans_pushes_the_arm_can_make() {
        // Near the far edge, the goal towards the robot: the straight push comes down beyond reach.
        let (x0, goal) = (Pose2::new(0.765, 0.0, 0.0), Pose2::new(0.64, 0.0, 0.0));
        let reach = Reach::new(&square()).unwrap();
        let mut blind = Mppi::new(MppiConfig {
            samples: 500,
            ..MppiConfig::default()
        });
        let a = blind.command(&mut Law, &x0, &goal).unwrap().action;
        assert!(!reach.reachable(&x0, &a), "{a:?}");
        let mut seeing = Mppi::new(MppiConfig {
            samples: 500,
            ..MppiConfig::default()
        });
        seeing.set_contour(Some(&square()));
        let plan = seeing.command(&mut Law, &x0, &goal).unwrap();
        assert!(reach.reachable(&x0, &plan.action), "{plan:?}");
        // And it still makes progress towards the goal.
        assert!(
            plan.predicted_end.distance(&goal) < x0.distance(&goal),
            "{plan:?}"
        );
    }

    /// [`Law`], with a tip head that says a push within 45 degrees of the object's +x tips it.
    struct Tippy {
        state_free: bool,
        tips: Vec<f32>,
    }
    fn tips(a: &PushAction) -> bool {
        (a.phi + std::f64::consts::PI + a.theta).cos() > 0.7
    }
    impl Model for Tippy {
        fn step(
            &mut self,
            states: &[Pose2],
            actions: &[PushAction],
            next: &mut [Pose2],
        ) -> Result<(), ModelError> {
            self.tips = actions.iter().map(|a| tips(a) as u8 as f32).collect();
            Law.step(states, actions, next)
        }

        fn state_free(&self) -> bool {
            self.state_free
        }

        fn tip_probabilities(&mut self, _: &[PushAction]) -> Option<&[f32]> {
            Some(&self.tips)
        }
    }

    #[test]
    fn with_a_tip_head_it_plans_around_the_pushes_that_tip() {
        // The goal straight along the object's +x: the direct push is the one that tips.
        let (x0, goal) = (Pose2::new(0.5, 0.0, 0.0), Pose2::new(0.6, 0.0, 0.0));
        for state_free in [true, false] {
            let mut model = Tippy {
                state_free,
                tips: Vec::new(),
            };
            let cfg = |tip_penalty| MppiConfig {
                samples: 500,
                tip_penalty,
                ..MppiConfig::default()
            };
            let blind = Mppi::new(cfg(0.0)).command(&mut model, &x0, &goal).unwrap();
            assert!(tips(&blind.action), "{state_free}: {blind:?}");
            let careful = Mppi::new(cfg(0.05))
                .command(&mut model, &x0, &goal)
                .unwrap();
            assert!(!tips(&careful.action), "{state_free}: {careful:?}");
            assert!(
                careful.predicted_end.distance(&goal) < 0.5 * x0.distance(&goal),
                "{state_free}: {careful:?}"
            );
        }
    }

    #[test]
    fn mppi_pushes_a_modelled_object_to_a_goal_pose() {
        let mut m = Mppi::new(MppiConfig {
            samples: 400,
            ..MppiConfig::default()
        });
        let goal = Pose2::new(0.65, 0.1, 0.8);
        let mut x = Pose2::new(0.5, 0.0, 0.0);
        let mut used = 0;
        while (x.distance(&goal) > 0.02 || x.angle_distance(&goal) > 0.1) && used < 30 {
            let p = m.command(&mut Law, &x, &goal).unwrap();
            assert!(p.action.check().is_ok());
            let mut next = [Pose2::IDENTITY];
            Law.step(&[x], &[p.action], &mut next).unwrap();
            x = next[0];
            used += 1;
        }
        assert!(
            x.distance(&goal) <= 0.02 && x.angle_distance(&goal) <= 0.1,
            "after {used} pushes at {x:?}"
        );
    }

    #[test]
    fn the_same_seed_gives_the_same_commands_and_state_free_rollouts_match_stepped_ones() {
        let goal = Pose2::new(0.6, -0.1, -0.5);
        let x = Pose2::new(0.5, 0.0, 0.3);
        let (mut a, mut b) = (
            Mppi::new(MppiConfig::default()),
            Mppi::new(MppiConfig::default()),
        );
        for _ in 0..3 {
            assert_eq!(
                a.command(&mut Law, &x, &goal).unwrap(),
                b.command(&mut Law, &x, &goal).unwrap()
            );
        }
        /// The same law, rolled step by step.
        struct Stepped;
        impl Model for Stepped {
            fn step(
                &mut self,
                s: &[Pose2],
                a: &[PushAction],
                n: &mut [Pose2],
            ) -> Result<(), ModelError> {
                Law.step(s, a, n)
            }
        }
        let (mut c, mut d) = (
            Mppi::new(MppiConfig::default()),
            Mppi::new(MppiConfig::default()),
        );
        let (pc, pd) = (
            c.command(&mut Law, &x, &goal).unwrap(),
            d.command(&mut Stepped, &x, &goal).unwrap(),
        );
        assert!(
            (pc.action.phi - pd.action.phi).abs() < 1e-9
                && (pc.best_cost - pd.best_cost).abs() < 1e-9,
            "{pc:?} {pd:?}"
        );
        // The plan's own cost and end: in one batch for the state-free model, as stepped.
        assert!(
            (pc.cost - pd.cost).abs() < 1e-9
                && pc.predicted_end.distance(&pd.predicted_end) < 1e-12
                && pc.predicted_end.angle_distance(&pd.predicted_end) < 1e-12,
            "{pc:?} {pd:?}"
        );
        /// The law, counting the batches asked of it.
        struct Counted(usize);
        impl Model for Counted {
            fn step(
                &mut self,
                s: &[Pose2],
                a: &[PushAction],
                n: &mut [Pose2],
            ) -> Result<(), ModelError> {
                self.0 += 1;
                Law.step(s, a, n)
            }
            fn state_free(&self) -> bool {
                true
            }
        }
        let mut counted = Counted(0);
        Mppi::new(MppiConfig::default())
            .command(&mut counted, &x, &goal)
            .unwrap();
        // Each update's rollouts in one batch, then the plan in one more (a round trip each
        // through /dynamics/predict).
        assert_eq!(counted.0, MppiConfig::default().iterations + 1);
    }
}
