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
use crate::episode::Client;
use crate::error::chain;
use crate::eval_report::{trial_spec, EvalReport, Failure, ObjectReport, PushRecord, Trial};
use crate::launch::LaunchOptions;
use crate::launch::{prepare, run_name, Graph, LaunchDescription};
use crate::{Error, Result};
use clap::Args;
use graph::action::PUSH_TO_GOAL;
use graph::service::{ParamValue, ParameterClient};
use graph::topics::{OBJECT_POSE2D, PUSH_RESULT};
use graph::TypedSubscription;
use nerfpush_msgs::{ControllerStatus, Pose2D, PushResult, PushToGoalGoal};
use panda_sim::world::{World, WorldConfig};
use planar::Pose2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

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
    pub launch: LaunchOptions,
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
        let entry = desc.nodes.iter().find(|n| n.executable == "action_sampler").ok_or_else(|| Error::Invalid("the launch description has no action_sampler to ground the oracle's pushes as it does".to_string()))?;
        let args = LaunchDescription::arguments(entry, vars)?;
        let (plain, _) = graph::ros_args::split(
            std::iter::once("action_sampler".into()).chain(args.iter().map(Into::into)),
        )
        .map_err(|cause| Error::RosArgs {
            what: "action_sampler's arguments".to_string(),
            cause,
        })?;
        let argv: Vec<String> = plain
            .into_iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        let nerf = vars
            .get("nerf_model")
            .ok_or_else(|| Error::Invalid(format!("no NeRF model for {object}")))?;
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
        launch: &LaunchOptions,
        object: &str,
        name: &str,
        domain: Option<u16>,
        stop: &AtomicBool,
    ) -> Result<Job> {
        let (desc, vars, bag) = prepare(&launch.for_object(object), name, stop)?;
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
                return Err(Error::Timeout(
                    "/push/result of panda_sim and action_sampler not matched within 60 s"
                        .to_string(),
                ));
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
        let before = self.newest_pose(Duration::from_secs(30)).ok_or_else(|| {
            Error::Timeout("no /object/pose2d from panda_sim within 30 s".to_string())
        })?;
        if let Err(reason) = self.params.set(
            &self.g.node,
            "object_reset_pose",
            &ParamValue::DoubleArray(vec![start.x, start.y, start.theta]),
            Duration::from_secs(30),
        )? {
            return Err(Error::Refused(format!(
                "panda_sim refused the start ({:.3}, {:.3}, {:.3}): {reason}",
                start.x, start.y, start.theta
            )));
        }
        // panda_sim publishes nothing between a reset and the world's rest after it: the first
        // pose near the start that differs from the one before the reset is where it settled.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if Instant::now() > deadline {
                return Err(Error::Timeout(format!("the object did not come to its start ({:.3}, {:.3}, {:.3}) within 30 s of the reset", start.x, start.y, start.theta)));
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
            return Err(Error::Refused(format!(
                "mppi rejected the goal ({:.3}, {:.3}, {:.3})",
                goal.x, goal.y, goal.theta
            )));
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
                return Err(Error::Interrupted("interrupted".to_string()));
            }
            if let Some(dead) = self.g.procs.dead() {
                return Err(Error::Process(format!("{} exited ({})", dead.0, dead.1)));
            }
            match self.client.result(id, Duration::from_millis(500)) {
                Ok((_, r)) => break r,
                Err(_) if Instant::now() < deadline => continue,
                Err(e) => return Err(e.into()),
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
        return Err(invalid(
            "--trials 0: an evaluation needs at least one trial",
        ));
    }
    if a.trials > 100_000 {
        return Err(invalid(format!(
            "--trials {}: more than 100,000 trials per object is not an evaluation that ends",
            a.trials
        )));
    }
    if a.jobs == 0 {
        return Err(invalid("--jobs 0: at least one graph must run the trials"));
    }
    if a.jobs > 16 {
        return Err(invalid(format!(
            "--jobs {}: at most 16 graphs (each is six processes)",
            a.jobs
        )));
    }
    if a.max_pushes == 0 {
        return Err(invalid("--max-pushes 0: an episode needs a push budget"));
    }
    if a.planner == Planner::Oracle && !(1..=4096).contains(&a.candidates) {
        return Err(invalid(format!(
            "--candidates {}: the oracle tries 1 to 4096 candidate pushes before each push",
            a.candidates
        )));
    }
    if a.objects.is_empty() || a.objects.iter().any(|o| o.trim().is_empty()) {
        return Err(invalid(format!(
            "--objects {:?}: name at least one object, without empty names",
            a.objects.join(",")
        )));
    }
    Ok(())
}

/// A refused argument, in `message`'s words.
fn invalid(message: impl Into<String>) -> Error {
    Error::Invalid(message.into())
}

fn write_report(path: &Option<PathBuf>, report: &EvalReport) -> Result<()> {
    if let Some(path) = path {
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, serde_json::to_string_pretty(report)? + "\n").map_err(|cause| {
            Error::Io {
                what: "writing".into(),
                path: tmp.clone(),
                cause,
            }
        })?;
        std::fs::rename(&tmp, path).map_err(|cause| Error::Io {
            what: "writing".into(),
            path: path.clone(),
            cause,
        })?;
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
        return Err(invalid(format!(
            "--jobs {} from domain {base}: domains past 232 are not ROS domains",
            a.jobs
        )));
    }
    // The evaluations to draw beside this one, read before the trials so a bad file fails at once.
    let beside = crate::eval_figure::read(&a.beside).map_err(|cause| Error::Beside {
        cause: Box::new(cause),
    })?;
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
            &a.launch.for_object(object),
            &run_name(&format!("eval_{object}")),
            &stop,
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
                        Some(o) => World::new(&o.world).map(|w| Runner::Oracle(Box::new(w))).map_err(Error::from),
                    };
                    let mut job = match started {
                        Ok(job) => job,
                        Err(e) => {
                            failed.lock().unwrap().get_or_insert(format!("job {j} did not start: {}", chain(&e)));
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
                                    failed.lock().unwrap().get_or_insert(chain(&e).to_string());
                                }
                            }
                            Err(e) => {
                                let on = if oracle.is_some() { format!("job {j}") } else { format!("job {j}, domain {}", base + j as u16) };
                                failed.lock().unwrap().get_or_insert(format!("trial {k} ({on}): {}", chain(&e)));
                            }
                        }
                    }
                    if let Runner::Graph(mut g) = job {
                        std::thread::sleep(Duration::from_millis(500));
                        if let Err(e) = g.g.stop() {
                            eprintln!("eval: stopping job {j}'s graph: {}", chain(&e));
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
            return Err(Error::Evaluation {
                object: object.clone(),
                failure: e.clone(),
            });
        }
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted(
                "interrupted; the trials finished so far are in the report".to_string(),
            ));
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
            .map_err(|cause| Error::Png {
                path: png.clone(),
                cause,
            })?;
        println!("figure: {}", png.display());
    }
    println!(
        "{} trial(s) in {:.0} s",
        r.objects.values().map(|o| o.finished).sum::<usize>(),
        r.wall_s
    );
    Ok(())
}
