//! `nerfpush eval`: seeded trials per object through the real graph, as a measuring instrument.
//!
//! Each trial is in lockstep with the graph, so its outcome depends only on the code, the models
//! and the seed: its start and goal come from a generator seeded by (seed, object, trial), the
//! reset starts panda_sim's world anew and lets it settle before publishing, mppi plans its first
//! push from the first pose after the goal and every later one from the pose the last
//! `/push/result` reports, and MPPI's noise restarts from a seed of the goal. So the same seed
//! gives the same trials, and `--jobs N` (N graphs, each on its own ROS domain) gives what
//! `--jobs 1` gives. Each object's report has the success rate with its 95 % Wilson interval, the
//! medians, and each failure's class; the JSON is rewritten after every trial, so a graph that
//! dies mid-evaluation leaves the trials finished so far. `--planner oracle` runs the same trials
//! with the oracle of [`crate::oracle`] in process instead of the graph, and `--png` draws the
//! figure of [`crate::eval_figure`].
use crate::episode::{trial_poses, Client, RunLaunch};
use crate::launch::{prepare, run_name, Graph, LaunchDescription};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use graph::action::PUSH_TO_GOAL;
use graph::service::{ParamValue, ParameterClient};
use graph::topics::{OBJECT_POSE2D, PUSH_RESULT};
use graph::TypedSubscription;
use nerfpush_msgs::{ControllerStatus, Pose2D, PushResult, PushToGoalGoal};
use panda_sim::world::{World, WorldConfig};
use planar::Pose2;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The report's own success figures, beside ours where it has one: (object, successes, trials).
pub const REPORT_SUCCESS: &[(&str, u32, u32)] = &[("link6", 5, 10)];

/// A failure this far from the goal or nearer, with the budget spent, is "near" (m).
pub const NEAR_M: f64 = 0.05;

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[arg(long, value_delimiter = ',', default_value = "cube,clamp,link6,link7")]
    pub objects: Vec<String>,
    /// Trials per object.
    #[arg(long, default_value_t = 50)]
    pub trials: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 30)]
    pub max_pushes: u32,
    /// Graphs run side by side, each on its own ROS domain (domain base + k); the results are
    /// those of --jobs 1.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Job k's ROS domain is this + k (default: ROS_DOMAIN_ID).
    #[arg(long)]
    pub domain_base: Option<u16>,
    /// Write the JSON report here, after every trial.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Who chooses the pushes: mppi with the learned model over the real graph, or the oracle
    /// (a diagnostic: candidate pushes tried in copies of the simulator's world, in process).
    #[arg(long, value_enum, default_value_t = Planner::Learned)]
    pub planner: Planner,
    /// Draw the figure here: per object the success rate with its interval (beside the
    /// evaluations given with --beside), and the failed trials' final poses against their goals.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Another evaluation's JSON (e.g. the learned planner's, when this one is the oracle's) to
    /// draw beside this one in --png.
    #[arg(long)]
    pub beside: Vec<PathBuf>,
    /// The oracle's candidate actions per push.
    #[arg(long, default_value_t = crate::oracle::DEFAULT_CANDIDATES)]
    pub candidates: usize,
    #[command(flatten)]
    pub launch: RunLaunch,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planner {
    Learned,
    Oracle,
}

impl Planner {
    pub fn name(self) -> &'static str {
        match self {
            Planner::Learned => "learned",
            Planner::Oracle => "oracle",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl From<Pose2> for PoseJson {
    fn from(p: Pose2) -> Self {
        PoseJson {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

impl From<&Pose2D> for PoseJson {
    fn from(p: &Pose2D) -> Self {
        PoseJson {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

/// One push of a trial, as `/push/result` reported it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PushRecord {
    /// (phi, theta, l) as mppi planned it.
    pub action: [f64; 3],
    pub outcome: String,
    pub contact: bool,
    pub contact_point: [f64; 3],
    pub direction: f64,
    pub length_m: f64,
    pub pose_before: PoseJson,
    pub pose_after: PoseJson,
    pub reason: String,
}

impl From<&PushResult> for PushRecord {
    fn from(r: &PushResult) -> Self {
        let c = &r.command;
        PushRecord {
            action: [c.action.phi, c.action.theta, c.action.length_fraction],
            outcome: outcome_name(r.outcome).to_string(),
            contact: r.contact,
            contact_point: [c.contact_point.x, c.contact_point.y, c.contact_point.z],
            direction: c.direction,
            length_m: c.length_m,
            pose_before: (&r.pose_before).into(),
            pose_after: (&r.pose_after).into(),
            reason: r.reason.clone(),
        }
    }
}

pub fn outcome_name(o: u8) -> &'static str {
    match o {
        PushResult::OUTCOME_OK => "ok",
        PushResult::OUTCOME_NO_CONTACT => "no_contact",
        PushResult::OUTCOME_SQUEEZED => "squeezed",
        PushResult::OUTCOME_REFUSED => "refused",
        PushResult::OUTCOME_OFF_TABLE => "off_table",
        PushResult::OUTCOME_TILTED => "tilted",
        _ => "unknown",
    }
}

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The object left the table.
    OffTable,
    /// A push tipped the object (lifted > 5 mm or tilted > 0.1 rad) during the episode.
    Tipped,
    /// Pushes in a row were refused.
    Refused,
    /// The budget was spent within [`NEAR_M`] of the goal.
    BudgetNear,
    /// The budget was spent farther away.
    BudgetFar,
    /// Anything else (the goal refused, the episode canceled).
    Other,
}

impl Failure {
    pub fn name(self) -> &'static str {
        match self {
            Failure::OffTable => "off_table",
            Failure::Tipped => "tipped",
            Failure::Refused => "refused",
            Failure::BudgetNear => "budget_near",
            Failure::BudgetFar => "budget_far",
            Failure::Other => "other",
        }
    }

    /// The class of an episode that ended in `state` with `reason`, its pushes and final error.
    pub fn classify(
        state: u8,
        reason: &str,
        pushes: &[PushRecord],
        final_pos_err_m: f64,
    ) -> Option<Failure> {
        if state == ControllerStatus::SUCCEEDED {
            return None;
        }
        Some(
            if pushes.iter().any(|p| p.outcome == "off_table") || reason.contains("left the table")
            {
                Failure::OffTable
            } else if pushes.iter().any(|p| p.outcome == "tilted") {
                Failure::Tipped
            } else if state == ControllerStatus::FAILED && reason.contains("refused") {
                Failure::Refused
            } else if state == ControllerStatus::FAILED && final_pos_err_m <= NEAR_M {
                Failure::BudgetNear
            } else if state == ControllerStatus::FAILED {
                Failure::BudgetFar
            } else {
                Failure::Other
            },
        )
    }
}

/// One trial: where it started and was to go, how it ended, and every push.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub trial: usize,
    pub start: PoseJson,
    pub goal: PoseJson,
    pub state: String,
    pub reason: String,
    pub success: bool,
    pub failure: Option<Failure>,
    /// Pushes carried out (refused ones not counted).
    pub pushes: u32,
    pub final_pose: PoseJson,
    pub final_pos_err_m: f64,
    pub final_ang_err_rad: f64,
    /// Every push mppi requested, in order, refused ones included.
    pub push_log: Vec<PushRecord>,
    /// The only field that depends on timing.
    pub wall_s: f64,
}

/// 95 % Wilson score interval of `successes` in `trials`.
pub fn wilson_95(successes: usize, trials: usize) -> [f64; 2] {
    if trials == 0 {
        return [0.0, 1.0];
    }
    let (z, n) = (1.959_963_984_540_054_f64, trials as f64);
    let p = successes as f64 / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    // The interval holds the observed rate; at 0 and n successes its ends are 0 and 1 exactly
    // (centre - half is 0 only up to rounding there).
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).clamp(0.0, p)
    };
    let hi = if successes == trials {
        1.0
    } else {
        (centre + half).clamp(p, 1.0)
    };
    [lo, hi]
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The report's figure for one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub successes: u32,
    pub trials: u32,
}

/// One object's trials and what they add up to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectReport {
    /// Trials asked for.
    pub trials: usize,
    /// Trials finished (fewer than asked only if the evaluation stopped).
    pub finished: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// 95 % Wilson interval of the success rate.
    pub success_interval_95: [f64; 2],
    pub median_pushes: Option<f64>,
    pub median_pushes_succeeded: Option<f64>,
    /// Medians over the finished trials.
    pub final_pos_err_m: Option<f64>,
    pub final_ang_err_rad: Option<f64>,
    /// Failed trials by class.
    pub failures: BTreeMap<String, usize>,
    /// Trials in which at least one push tipped the object, successful ones included.
    pub trials_with_tipping: usize,
    pub reference: Option<Reference>,
    /// The bag of each job's graph.
    pub bags: Vec<PathBuf>,
    pub wall_s: f64,
    /// What stopped the evaluation of this object early, with the trial it was on.
    pub error: Option<String>,
    pub runs: Vec<Trial>,
}

impl ObjectReport {
    pub fn new(object: &str, trials: usize) -> ObjectReport {
        let reference = REPORT_SUCCESS
            .iter()
            .find(|(o, ..)| *o == object)
            .map(|&(_, successes, trials)| Reference { successes, trials });
        ObjectReport {
            trials,
            finished: 0,
            successes: 0,
            success_rate: 0.0,
            success_interval_95: wilson_95(0, 0),
            median_pushes: None,
            median_pushes_succeeded: None,
            final_pos_err_m: None,
            final_ang_err_rad: None,
            failures: BTreeMap::new(),
            trials_with_tipping: 0,
            reference,
            bags: Vec::new(),
            wall_s: 0.0,
            error: None,
            runs: Vec::new(),
        }
    }

    /// Adds a finished trial (kept in trial order) and updates the figures.
    pub fn add(&mut self, t: Trial) {
        let at = self.runs.partition_point(|r| r.trial < t.trial);
        self.runs.insert(at, t);
        let runs = &self.runs;
        self.finished = runs.len();
        self.successes = runs.iter().filter(|r| r.success).count();
        self.success_rate = self.successes as f64 / self.finished as f64;
        self.success_interval_95 = wilson_95(self.successes, self.finished);
        self.median_pushes = median(runs.iter().map(|r| r.pushes as f64).collect());
        self.median_pushes_succeeded = median(
            runs.iter()
                .filter(|r| r.success)
                .map(|r| r.pushes as f64)
                .collect(),
        );
        self.final_pos_err_m = median(runs.iter().map(|r| r.final_pos_err_m).collect());
        self.final_ang_err_rad = median(runs.iter().map(|r| r.final_ang_err_rad).collect());
        self.failures = BTreeMap::new();
        for f in runs.iter().filter_map(|r| r.failure) {
            *self.failures.entry(f.name().to_string()).or_default() += 1;
        }
        self.trials_with_tipping = runs
            .iter()
            .filter(|r| r.push_log.iter().any(|p| p.outcome == "tilted"))
            .count();
    }

    /// One line for people.
    pub fn summary(&self, object: &str) -> String {
        let pct = |v: f64| v * 100.0;
        let [lo, hi] = self.success_interval_95;
        let failures = if self.failures.is_empty() {
            "none".to_string()
        } else {
            self.failures
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let reference = self
            .reference
            .as_ref()
            .map(|r| format!("; the report: {}/{}", r.successes, r.trials))
            .unwrap_or_default();
        format!(
            "{object:6}: {}/{} succeeded ({:.0} %, 95 % interval {:.0}-{:.0} %), median {} pushes, final error {:.1} mm and {:.3} rad (medians); failures: {failures}; {} trial(s) tipped the object{reference}",
            self.successes,
            self.finished,
            pct(self.success_rate),
            pct(lo),
            pct(hi),
            self.median_pushes.map_or("-".into(), |m| format!("{m}")),
            self.final_pos_err_m.unwrap_or(f64::NAN) * 1e3,
            self.final_ang_err_rad.unwrap_or(f64::NAN),
            self.trials_with_tipping,
        )
    }
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub seed: u64,
    pub max_pushes: u32,
    pub planner: String,
    pub jobs: usize,
    pub objects: BTreeMap<String, ObjectReport>,
    pub wall_s: f64,
}

/// A seed from bytes (FNV-1a over the parts in order): the same parts give the same seed on
/// every machine and run.
pub fn seed_of(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in parts.iter().flat_map(|p| p.iter()) {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The start and goal of trial `k` of `object`: from a generator of its own, so a trial is the
/// same whichever job runs it and however many trials there are.
pub fn trial_spec(seed: u64, object: &str, k: usize) -> (Pose2, Pose2) {
    let h = seed_of(&[
        &seed.to_le_bytes(),
        object.as_bytes(),
        &(k as u64).to_le_bytes(),
    ]);
    trial_poses(&mut rand::rngs::StdRng::seed_from_u64(h))
}

/// What a job runs its trials on.
enum Runner {
    /// The real graph, mppi planning with the learned model.
    Graph(Box<Job>),
    /// A world of the object's, for the oracle.
    Oracle(Box<World>),
}

/// What the oracle needs of an object, made once: its world's configuration and the surface
/// action_sampler grounds on, with the launch's action_sampler arguments.
struct OracleSetup {
    world: WorldConfig,
    surface: crate::oracle::Surface,
}

impl OracleSetup {
    fn new(
        desc: &LaunchDescription,
        vars: &BTreeMap<String, String>,
        object: &str,
    ) -> Result<OracleSetup> {
        let entry = desc.nodes.iter().find(|n| n.executable == "action_sampler").ok_or_else(|| anyhow!("the launch description has no action_sampler to ground the oracle's pushes as it does"))?;
        let args = LaunchDescription::arguments(entry, vars)?;
        let (plain, _) = graph::ros_args::split(
            std::iter::once("action_sampler".into()).chain(args.iter().map(Into::into)),
        )
        .map_err(|e| anyhow!("action_sampler's arguments: {e}"))?;
        let argv: Vec<String> = plain
            .into_iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        let nerf = vars
            .get("nerf_model")
            .ok_or_else(|| anyhow!("no NeRF model for {object}"))?;
        let surface = crate::oracle::Surface::from_nerf(std::path::Path::new(nerf), &argv)?;
        Ok(OracleSetup {
            world: WorldConfig::from_assets(&assets::data_dir(), object)?,
            surface,
        })
    }
}

/// One graph of the evaluation, and what the trials need of it.
struct Job {
    g: Graph,
    client: Client,
    params: ParameterClient,
    poses: TypedSubscription<Pose2D>,
    results: TypedSubscription<PushResult>,
}

impl Job {
    fn start(
        launch: &RunLaunch,
        object: &str,
        name: &str,
        domain: Option<u16>,
        stop: &AtomicBool,
    ) -> Result<Job> {
        let (desc, vars, bag) = prepare(&launch.for_object(object)?, name)?;
        let mut g = Graph::start_on(&desc, &vars, bag, stop, domain)?;
        let client: Client = g.node.action_client(PUSH_TO_GOAL)?;
        let params = ParameterClient::new(&mut g.node, "/panda_sim")?;
        let poses = g.node.subscription::<Pose2D>(OBJECT_POSE2D)?;
        let results = g.node.subscription::<PushResult>(PUSH_RESULT)?;
        let deadline = Instant::now() + Duration::from_secs(60);
        // /push/result is volatile: the trials' pushes are heard only once it is matched.
        let writers = |g: &Graph| {
            g.node
                .context
                .domain_participant()
                .discovered_writers()
                .iter()
                .filter(|w| w.publication_topic_data.topic_name == "rt/push/result")
                .count()
        };
        while writers(&g) < 2 {
            if Instant::now() > deadline {
                bail!("/push/result of panda_sim and action_sampler not matched within 60 s");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(Job {
            g,
            client,
            params,
            poses,
            results,
        })
    }

    /// The newest pose heard, waiting up to `timeout` for the first.
    fn newest_pose(&mut self, timeout: Duration) -> Option<Pose2> {
        let mut last = self
            .poses
            .recv_timeout(timeout)
            .map(|(p, _)| Pose2::from(&p))?;
        while let Some((p, _)) = self.poses.try_take() {
            last = Pose2::from(&p);
        }
        Some(last)
    }

    fn trial(
        &mut self,
        k: usize,
        start: Pose2,
        goal: Pose2,
        max_pushes: u32,
        stop: &AtomicBool,
    ) -> Result<Trial> {
        let t0 = Instant::now();
        let before = self
            .newest_pose(Duration::from_secs(30))
            .ok_or_else(|| anyhow!("no /object/pose2d from panda_sim within 30 s"))?;
        if let Err(reason) = self.params.set(
            &self.g.node,
            "object_reset_pose",
            &ParamValue::DoubleArray(vec![start.x, start.y, start.theta]),
            Duration::from_secs(30),
        )? {
            bail!(
                "panda_sim refused the start ({:.3}, {:.3}, {:.3}): {reason}",
                start.x,
                start.y,
                start.theta
            );
        }
        // panda_sim publishes nothing between a reset and the world's rest after it: the first
        // pose near the start that differs from the one before the reset is where it settled.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if Instant::now() > deadline {
                bail!("the object did not come to its start ({:.3}, {:.3}, {:.3}) within 30 s of the reset", start.x, start.y, start.theta);
            }
            if let Some((p, _)) = self.poses.recv_timeout(Duration::from_millis(100)) {
                let p = Pose2::from(&p);
                if p != before && p.distance(&start) < 0.005 {
                    break;
                }
            }
        }
        while self.results.try_take().is_some() {}
        let req = PushToGoalGoal {
            goal: goal.into(),
            max_pushes,
            ..Default::default()
        };
        let (id, accepted) = self
            .client
            .send_goal(&self.g.node, req, Duration::from_secs(60))?;
        if !accepted {
            bail!(
                "mppi rejected the goal ({:.3}, {:.3}, {:.3})",
                goal.x,
                goal.y,
                goal.theta
            );
        }
        let mut heard: Vec<PushResult> = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(1800);
        let r = loop {
            while self.client.feedback(id).is_some() {}
            while let Some((r, _)) = self.results.try_take() {
                heard.push(r);
            }
            if stop.load(Ordering::Relaxed) {
                let _ = self.client.cancel(id, Duration::from_secs(10));
                bail!("interrupted");
            }
            if let Some(dead) = self.g.procs.dead() {
                bail!("{} exited ({})", dead.0, dead.1);
            }
            match self.client.result(id, Duration::from_millis(500)) {
                Ok((_, r)) => break r,
                Err(_) if Instant::now() < deadline => continue,
                Err(e) => return Err(e),
            }
        };
        // The last push's result may come after the action's.
        let deadline = Instant::now() + Duration::from_secs(10);
        let carried_out = |heard: &[PushResult]| {
            heard
                .iter()
                .filter(|h| h.command.source == "mppi" && h.outcome != PushResult::OUTCOME_REFUSED)
                .count()
        };
        while (carried_out(&heard) as u32) < r.pushes_used && Instant::now() < deadline {
            if let Some((x, _)) = self.results.recv_timeout(Duration::from_millis(50)) {
                heard.push(x);
            }
        }
        heard.retain(|h| h.command.source == "mppi");
        heard.sort_by_key(|h| h.push_id);
        heard.dedup_by_key(|h| h.push_id);
        let push_log: Vec<PushRecord> = heard.iter().map(PushRecord::from).collect();
        let failure = Failure::classify(r.state, &r.reason, &push_log, r.position_error_m);
        Ok(Trial {
            trial: k,
            start: start.into(),
            goal: goal.into(),
            state: ControllerStatus::state_name(r.state).to_string(),
            reason: r.reason.clone(),
            success: r.state == ControllerStatus::SUCCEEDED,
            failure,
            pushes: r.pushes_used,
            final_pose: (&r.final_pose).into(),
            final_pos_err_m: r.position_error_m,
            final_ang_err_rad: r.angle_error_rad.abs(),
            push_log,
            wall_s: t0.elapsed().as_secs_f64(),
        })
    }
}

fn check(a: &EvalArgs) -> Result<()> {
    if a.trials == 0 {
        bail!("--trials 0: an evaluation needs at least one trial");
    }
    if a.trials > 100_000 {
        bail!(
            "--trials {}: more than 100,000 trials per object is not an evaluation that ends",
            a.trials
        );
    }
    if a.jobs == 0 {
        bail!("--jobs 0: at least one graph must run the trials");
    }
    if a.jobs > 16 {
        bail!(
            "--jobs {}: at most 16 graphs (each is six processes)",
            a.jobs
        );
    }
    if a.max_pushes == 0 {
        bail!("--max-pushes 0: an episode needs a push budget");
    }
    if a.planner == Planner::Oracle && !(1..=4096).contains(&a.candidates) {
        bail!(
            "--candidates {}: the oracle tries 1 to 4096 candidate pushes before each push",
            a.candidates
        );
    }
    if a.objects.is_empty() || a.objects.iter().any(|o| o.trim().is_empty()) {
        bail!(
            "--objects {:?}: name at least one object, without empty names",
            a.objects.join(",")
        );
    }
    Ok(())
}

fn write_report(path: &Option<PathBuf>, report: &EvalReport) -> Result<()> {
    if let Some(path) = path {
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, serde_json::to_string_pretty(report)? + "\n")
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

pub fn eval(a: EvalArgs) -> Result<()> {
    check(&a)?;
    let t_all = Instant::now();
    let base = match a.domain_base {
        Some(b) => b,
        None => graph::DdsSettings::from_env()?.domain_id,
    };
    if base as usize + a.jobs - 1 > 232 {
        bail!(
            "--jobs {} from domain {base}: domains past 232 are not ROS domains",
            a.jobs
        );
    }
    // The evaluations to draw beside this one, read before the trials so a bad file fails at once.
    let beside = crate::eval_figure::read(&a.beside).map_err(|e| anyhow!("--beside {e:#}"))?;
    let stop = graph::process::stop_flag()?;
    let report = Mutex::new(EvalReport {
        seed: a.seed,
        max_pushes: a.max_pushes,
        planner: a.planner.name().into(),
        jobs: a.jobs,
        objects: BTreeMap::new(),
        wall_s: 0.0,
    });
    for object in &a.objects {
        let t_obj = Instant::now();
        report
            .lock()
            .unwrap()
            .objects
            .insert(object.clone(), ObjectReport::new(object, a.trials));
        // The stages first, once, so the jobs do not make them side by side (an object without
        // one gets it as `run` makes it).
        let (desc, vars, _) = prepare(
            &a.launch.for_object(object)?,
            &run_name(&format!("eval_{object}")),
        )?;
        let oracle = match a.planner {
            Planner::Learned => None,
            Planner::Oracle => Some(OracleSetup::new(&desc, &vars, object)?),
        };
        let next = AtomicUsize::new(0);
        let failed: Mutex<Option<String>> = Mutex::new(None);
        let name = run_name(&format!("eval_{object}"));
        std::thread::scope(|s| {
            for j in 0..a.jobs {
                let (next, failed, report, stop, name, oracle) =
                    (&next, &failed, &report, &stop, &name, &oracle);
                let a = &a;
                s.spawn(move || {
                    let job_name = if a.jobs == 1 { name.clone() } else { format!("{name}_job{j}") };
                    let started = match oracle {
                        None => Job::start(&a.launch, object, &job_name, Some(base + j as u16), stop).map(|g| Runner::Graph(Box::new(g))),
                        Some(o) => World::new(&o.world).map(|w| Runner::Oracle(Box::new(w))).map_err(anyhow::Error::from),
                    };
                    let mut job = match started {
                        Ok(job) => job,
                        Err(e) => {
                            failed.lock().unwrap().get_or_insert(format!("job {j} did not start: {e:#}"));
                            return;
                        }
                    };
                    if let Runner::Graph(g) = &job {
                        report.lock().unwrap().objects.get_mut(object).unwrap().bags.push(g.g.bag.clone());
                    }
                    loop {
                        if failed.lock().unwrap().is_some() || stop.load(Ordering::Relaxed) {
                            break;
                        }
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        if k >= a.trials {
                            break;
                        }
                        let (start, goal) = trial_spec(a.seed, object, k);
                        let done = match (&mut job, oracle) {
                            (Runner::Graph(g), _) => g.trial(k, start, goal, a.max_pushes, stop),
                            (Runner::Oracle(w), Some(o)) => crate::oracle::trial(w, &o.world, &o.surface, a.candidates, a.seed, object, k, start, goal, a.max_pushes),
                            (Runner::Oracle(_), None) => unreachable!("an oracle job without the oracle's setup"),
                        };
                        match done {
                            Ok(t) => {
                                eprintln!(
                                    "{object} trial {k}: {} in {} pushes, {:.1} mm, {:.3} rad{} ({:.1} s)",
                                    t.state,
                                    t.pushes,
                                    t.final_pos_err_m * 1e3,
                                    t.final_ang_err_rad,
                                    t.failure.map(|f| format!(", {}", f.name())).unwrap_or_default(),
                                    t.wall_s
                                );
                                let mut r = report.lock().unwrap();
                                r.objects.get_mut(object).unwrap().add(t);
                                r.wall_s = t_all.elapsed().as_secs_f64();
                                if let Err(e) = write_report(&a.json, &r) {
                                    failed.lock().unwrap().get_or_insert(format!("{e:#}"));
                                }
                            }
                            Err(e) => {
                                let on = if oracle.is_some() { format!("job {j}") } else { format!("job {j}, domain {}", base + j as u16) };
                                failed.lock().unwrap().get_or_insert(format!("trial {k} ({on}): {e:#}"));
                            }
                        }
                    }
                    if let Runner::Graph(mut g) = job {
                        std::thread::sleep(Duration::from_millis(500));
                        if let Err(e) = g.g.stop() {
                            eprintln!("eval: stopping job {j}'s graph: {e:#}");
                        }
                    }
                });
            }
        });
        let mut r = report.lock().unwrap();
        let o = r.objects.get_mut(object).unwrap();
        o.wall_s = t_obj.elapsed().as_secs_f64();
        o.error = failed.lock().unwrap().clone();
        r.wall_s = t_all.elapsed().as_secs_f64();
        write_report(&a.json, &r)?;
        if let Some(e) = &r.objects[object].error {
            bail!("{object}: {e}; the trials finished so far are in the report");
        }
        if stop.load(Ordering::Relaxed) {
            bail!("interrupted; the trials finished so far are in the report");
        }
    }
    let r = report.into_inner().unwrap();
    for object in &a.objects {
        println!("{}", r.objects[object].summary(object));
    }
    if let Some(png) = &a.png {
        let mut all = beside;
        all.push(r.clone());
        let all = crate::eval_figure::merged(&all);
        crate::eval_figure::draw(&all.iter().collect::<Vec<_>>())
            .save(png)
            .with_context(|| format!("writing {}", png.display()))?;
        println!("figure: {}", png.display());
    }
    println!(
        "{} trial(s) in {:.0} s",
        r.objects.values().map(|o| o.finished).sum::<usize>(),
        r.wall_s
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_textbook_values() {
        // Agresti and Coull (1998)-style checks: 0/10, 5/10, 10/10, 45/50.
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 5e-4 && (a[1] - b[1]).abs() < 5e-4;
        assert!(
            close(wilson_95(0, 10), [0.0, 0.2775]),
            "{:?}",
            wilson_95(0, 10)
        );
        assert!(
            close(wilson_95(5, 10), [0.2366, 0.7634]),
            "{:?}",
            wilson_95(5, 10)
        );
        assert!(
            close(wilson_95(10, 10), [0.7225, 1.0]),
            "{:?}",
            wilson_95(10, 10)
        );
        assert!(
            close(wilson_95(45, 50), [0.7864, 0.9565]),
            "{:?}",
            wilson_95(45, 50)
        );
        // Exactly 0 and 1 at the ends, and the rate always inside.
        assert_eq!(wilson_95(0, 3)[0], 0.0);
        assert_eq!(wilson_95(3, 3)[1], 1.0);
        for (s, n) in [(0, 3), (1, 3), (3, 3), (0, 50), (50, 50), (17, 50)] {
            let ([lo, hi], p) = (wilson_95(s, n), s as f64 / n as f64);
            assert!(lo <= p && p <= hi, "{s}/{n}: {lo} {p} {hi}");
        }
    }

    #[test]
    fn a_trial_is_the_same_whatever_runs_around_it() {
        // FNV-1a's published test vectors: the seeds do not depend on the machine.
        assert_eq!(seed_of(&[b"a"]), 0xaf63dc4c8601ec8c);
        assert_eq!(seed_of(&[b"fo", b"obar"]), 0x85944171f73967e8);
        assert_eq!(trial_spec(3, "cube", 7), trial_spec(3, "cube", 7));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(3, "cube", 8));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(3, "clamp", 7));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(4, "cube", 7));
    }

    fn push(outcome: &str) -> PushRecord {
        let p = PoseJson {
            x: 0.5,
            y: 0.0,
            theta: 0.0,
        };
        PushRecord {
            action: [0.0; 3],
            outcome: outcome.into(),
            contact: true,
            contact_point: [0.0; 3],
            direction: 0.0,
            length_m: 0.05,
            pose_before: p,
            pose_after: p,
            reason: String::new(),
        }
    }

    #[test]
    fn failures_are_classed_off_table_then_tipped_then_refused_then_by_distance() {
        let f = ControllerStatus::FAILED;
        assert_eq!(
            Failure::classify(ControllerStatus::SUCCEEDED, "", &[push("tilted")], 0.01),
            None
        );
        assert_eq!(
            Failure::classify(f, "the object left the table", &[push("ok")], 0.3),
            Some(Failure::OffTable)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance",
                &[push("ok"), push("tilted")],
                0.01
            ),
            Some(Failure::Tipped)
        );
        assert_eq!(
            Failure::classify(
                f,
                "10 pushes in a row were refused",
                &[push("refused")],
                0.2
            ),
            Some(Failure::Refused)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance after 30 pushes",
                &[push("ok")],
                0.049
            ),
            Some(Failure::BudgetNear)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance after 30 pushes",
                &[push("ok")],
                0.051
            ),
            Some(Failure::BudgetFar)
        );
        assert_eq!(
            Failure::classify(ControllerStatus::CANCELED, "canceled", &[], 0.1),
            Some(Failure::Other)
        );
    }

    #[test]
    fn a_report_keeps_trials_in_order_and_counts_them() {
        let mut r = ObjectReport::new("link6", 3);
        assert_eq!(
            r.reference,
            Some(Reference {
                successes: 5,
                trials: 10
            })
        );
        assert_eq!(ObjectReport::new("cube", 3).reference, None);
        let trial = |k: usize, success: bool, err: f64| Trial {
            trial: k,
            start: PoseJson {
                x: 0.5,
                y: 0.0,
                theta: 0.0,
            },
            goal: PoseJson {
                x: 0.6,
                y: 0.0,
                theta: 0.0,
            },
            state: if success { "SUCCEEDED" } else { "FAILED" }.into(),
            reason: String::new(),
            success,
            failure: if success {
                None
            } else {
                Some(Failure::BudgetFar)
            },
            pushes: k as u32 + 1,
            final_pose: PoseJson {
                x: 0.6,
                y: 0.0,
                theta: 0.0,
            },
            final_pos_err_m: err,
            final_ang_err_rad: 0.0,
            push_log: vec![push("ok")],
            wall_s: 1.0,
        };
        r.add(trial(2, false, 0.3));
        r.add(trial(0, true, 0.01));
        r.add(trial(1, true, 0.02));
        assert_eq!(
            r.runs.iter().map(|t| t.trial).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        assert_eq!((r.finished, r.successes), (3, 2));
        assert_eq!(r.median_pushes, Some(2.0));
        assert_eq!(r.final_pos_err_m, Some(0.02));
        assert_eq!(r.failures.get("budget_far"), Some(&1));
        assert!(r.summary("link6").contains("the report: 5/10"));
    }
}
