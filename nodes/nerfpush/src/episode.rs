//! `nerfpush run` (the main job: every stage made or reused, the graph launched, one goal pushed
//! to, the run's bag and a report) and `nerfpush eval` (seeded random starts and goals per
//! object, the success rate beside the report's).
use crate::launch::{prepare, run_name, Graph, LaunchArgs};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use graph::action::{GoalClient, PUSH_TO_GOAL};
use graph::service::{ParamValue, ParameterClient};
use graph::topics::OBJECT_POSE2D;
use nerfpush_msgs::{ControllerStatus, Pose2D, PushToGoalFeedback, PushToGoalGoal, PushToGoalResult};
use planar::{Pose2, OBJECT_WORKSPACE};
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn parse_pose(s: &str) -> Result<Pose2> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().with_context(|| format!("{s:?} is not x,y,theta"))?;
    let [x, y, t]: [f64; 3] = v.try_into().map_err(|_| anyhow!("{s:?} is not three numbers x,y,theta"))?;
    Ok(Pose2::new(x, y, t))
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[arg(long)]
    pub object: String,
    /// The goal pose x,y,theta (world frame, m and rad).
    #[arg(long, allow_hyphen_values = true)]
    pub goal: String,
    #[arg(long, default_value_t = 30)]
    pub max_pushes: u32,
    #[command(flatten)]
    pub launch: RunLaunch,
    #[arg(long)]
    pub json: bool,
}

/// The launch options `run` and `eval` share (the object comes separately).
#[derive(Args, Debug, Clone)]
pub struct RunLaunch {
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long, default_value = "bags")]
    pub bag_dir: PathBuf,
    #[arg(long, default_value = "0.5,0,0", allow_hyphen_values = true)]
    pub start: String,
    #[arg(long, default_value_t = 0.0)]
    pub real_time_factor: f64,
    #[arg(long, default_value_t = 120.0)]
    pub nerf_seconds: f64,
    #[arg(long, default_value_t = 5000)]
    pub pushes: usize,
    /// Use this NeRF model instead of the cached stage's.
    #[arg(long)]
    pub nerf_model: Option<PathBuf>,
    /// Use this dynamics model instead of the cached stage's.
    #[arg(long)]
    pub dynamics_model: Option<PathBuf>,
}

impl RunLaunch {
    fn for_object(&self, object: &str) -> LaunchArgs {
        LaunchArgs {
            object: object.to_string(),
            config: self.config.clone(),
            bag_dir: self.bag_dir.clone(),
            start: self.start.clone(),
            real_time_factor: self.real_time_factor,
            nerf_seconds: self.nerf_seconds,
            pushes: self.pushes,
            nerf_model: self.nerf_model.clone(),
            dynamics_model: self.dynamics_model.clone(),
        }
    }
}

type Client = GoalClient<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>;

/// Sends `goal` to `/push_to_goal` and waits for the result, printing the feedback.
fn push_to(g: &Graph, client: &Client, goal: &Pose2, max_pushes: u32, stop: &AtomicBool) -> Result<PushToGoalResult> {
    let req = PushToGoalGoal { goal: (*goal).into(), max_pushes, ..Default::default() };
    let (id, accepted) = client.send_goal(&g.node, req, Duration::from_secs(60))?;
    if !accepted {
        bail!("mppi rejected the goal ({:.3}, {:.3}, {:.3}): see its log and /mppi/status", goal.x, goal.y, goal.theta);
    }
    let deadline = Instant::now() + Duration::from_secs(1800);
    loop {
        while let Some(f) = client.feedback(id) {
            eprintln!("push {:2}: ({:.3}, {:.3}, {:.3}), {:.1} mm and {:.3} rad to go", f.pushes_used, f.pose.x, f.pose.y, f.pose.theta, f.position_error_m * 1e3, f.angle_error_rad.abs());
        }
        if stop.load(Ordering::Relaxed) {
            let _ = client.cancel(id, Duration::from_secs(10));
            bail!("interrupted");
        }
        match client.result(id, Duration::from_millis(500)) {
            Ok((_, r)) => return Ok(r),
            Err(_) if Instant::now() < deadline => continue,
            Err(e) => return Err(e),
        }
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let goal = parse_pose(&a.goal)?;
    mppi::episode::check_goal(&goal).map_err(|e| anyhow!("--goal: {e}"))?;
    let t0 = Instant::now();
    let stop = graph::process::stop_flag()?;
    let name = run_name(&format!("run_{}", a.object));
    let (desc, vars, bag) = prepare(&a.launch.for_object(&a.object), &name)?;
    let prepared_s = t0.elapsed().as_secs_f64();
    let mut g = Graph::start(&desc, &vars, bag.clone(), &stop)?;
    let client: Client = g.node.action_client(PUSH_TO_GOAL)?;
    let t1 = Instant::now();
    let result = push_to(&g, &client, &goal, a.max_pushes, &stop);
    let episode_s = t1.elapsed().as_secs_f64();
    // Let the last messages reach the recorder.
    std::thread::sleep(Duration::from_millis(500));
    g.stop()?;
    let result = result?;
    let report_png = bag.join("report.png");
    let episode = crate::report::Episode::from_bag(&bag)?;
    crate::report::draw(&episode, &goal).save(&report_png).with_context(|| format!("writing {}", report_png.display()))?;
    let out = serde_json::json!({
        "object": a.object,
        "goal": {"x": goal.x, "y": goal.y, "theta": goal.theta},
        "start": a.launch.start,
        "state": ControllerStatus::state_name(result.state),
        "reason": result.reason,
        "final_pose": {"x": result.final_pose.x, "y": result.final_pose.y, "theta": result.final_pose.theta},
        "position_error_m": result.position_error_m,
        "angle_error_rad": result.angle_error_rad,
        "pushes_used": result.pushes_used,
        "success": result.state == ControllerStatus::SUCCEEDED,
        "prepare_s": prepared_s,
        "episode_s": episode_s,
        "wall_s": t0.elapsed().as_secs_f64(),
        "bag": bag,
        "report_png": report_png,
    });
    std::fs::write(bag.join("report.json"), serde_json::to_string_pretty(&out)? + "\n")?;
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{}: {} after {} pushes ({}); at ({:.3}, {:.3}, {:.3}), {:.1} mm and {:.3} rad from the goal; {:.0} s in all; bag and report in {}",
            a.object,
            ControllerStatus::state_name(result.state),
            result.pushes_used,
            result.reason,
            result.final_pose.x,
            result.final_pose.y,
            result.final_pose.theta,
            result.position_error_m * 1e3,
            result.angle_error_rad.abs(),
            t0.elapsed().as_secs_f64(),
            bag.display()
        );
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[arg(long, value_delimiter = ',', default_value = "cube,clamp,link6,link7")]
    pub objects: Vec<String>,
    #[arg(long, default_value_t = 10)]
    pub trials: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 30)]
    pub max_pushes: u32,
    /// Write the JSON report here (and print it).
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub launch: RunLaunch,
}

/// A seeded start and goal: the start in the workspace away from its edges, the goal 5 to 20 cm
/// from it and up to 1 rad turned, in the workspace too.
pub fn trial_poses(rng: &mut impl Rng) -> (Pose2, Pose2) {
    let inner = OBJECT_WORKSPACE.shrunk(0.08);
    loop {
        let start = Pose2::new(rng.random_range(inner.x[0]..inner.x[1]), rng.random_range(inner.y[0]..inner.y[1]), rng.random_range(-std::f64::consts::PI..std::f64::consts::PI));
        let (d, dir, turn) = (rng.random_range(0.05..0.2), rng.random_range(-std::f64::consts::PI..std::f64::consts::PI), rng.random_range(-1.0..1.0));
        let goal = Pose2::new(start.x + d * f64::cos(dir), start.y + d * f64::sin(dir), planar::wrap_angle(start.theta + turn));
        if OBJECT_WORKSPACE.shrunk(0.05).contains(goal.x, goal.y) {
            return (start, goal);
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn eval(a: EvalArgs) -> Result<()> {
    let stop = graph::process::stop_flag()?;
    let mut objects = serde_json::Map::new();
    for object in &a.objects {
        let name = run_name(&format!("eval_{object}"));
        let (desc, vars, bag) = prepare(&a.launch.for_object(object), &name)?;
        let mut g = Graph::start(&desc, &vars, bag.clone(), &stop)?;
        let client: Client = g.node.action_client(PUSH_TO_GOAL)?;
        let params = ParameterClient::new(&mut g.node, "/panda_sim")?;
        let mut poses = g.node.subscription::<Pose2D>(OBJECT_POSE2D)?;
        let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed);
        let mut trials = Vec::new();
        for k in 0..a.trials {
            let (start, goal) = trial_poses(&mut rng);
            match params.set(&g.node, "object_reset_pose", &ParamValue::DoubleArray(vec![start.x, start.y, start.theta]), Duration::from_secs(30))? {
                Ok(()) => {}
                Err(reason) => bail!("panda_sim refused the start {start:?}: {reason}"),
            }
            // Wait until the object is there.
            let deadline = Instant::now() + Duration::from_secs(30);
            while Instant::now() < deadline {
                if poses.recv_timeout(Duration::from_millis(100)).is_some_and(|(p, _)| Pose2::from(&p).distance(&start) < 0.005) {
                    break;
                }
            }
            let t0 = Instant::now();
            let r = push_to(&g, &client, &goal, a.max_pushes, &stop)?;
            let success = r.state == ControllerStatus::SUCCEEDED;
            eprintln!(
                "{object} trial {k}: {} in {} pushes, {:.1} mm, {:.3} rad ({})",
                ControllerStatus::state_name(r.state),
                r.pushes_used,
                r.position_error_m * 1e3,
                r.angle_error_rad.abs(),
                r.reason
            );
            trials.push(serde_json::json!({
                "start": {"x": start.x, "y": start.y, "theta": start.theta},
                "goal": {"x": goal.x, "y": goal.y, "theta": goal.theta},
                "state": ControllerStatus::state_name(r.state),
                "success": success,
                "pushes": r.pushes_used,
                "final_pos_err_m": r.position_error_m,
                "final_ang_err_rad": r.angle_error_rad.abs(),
                "wall_s": t0.elapsed().as_secs_f64(),
            }));
        }
        std::thread::sleep(Duration::from_millis(500));
        g.stop()?;
        let successes = trials.iter().filter(|t| t["success"] == true).count();
        let get = |k: &str| trials.iter().filter_map(|t| t[k].as_f64()).collect::<Vec<_>>();
        let succeeded_pushes: Vec<f64> = trials.iter().filter(|t| t["success"] == true).filter_map(|t| t["pushes"].as_f64()).collect();
        let mut entry = serde_json::json!({
            "trials": a.trials,
            "successes": successes,
            "success_rate": successes as f64 / a.trials.max(1) as f64,
            "median_pushes": median(get("pushes")),
            "median_pushes_succeeded": median(succeeded_pushes),
            "final_pos_err_m": median(get("final_pos_err_m")),
            "final_ang_err_rad": median(get("final_ang_err_rad")),
            "bag": bag,
            "runs": trials,
        });
        if object == "link6" {
            entry["report_successes"] = 5.into();
            entry["report_trials"] = 10.into();
        }
        objects.insert(object.clone(), entry);
    }
    let out = serde_json::json!({ "seed": a.seed, "max_pushes": a.max_pushes, "objects": objects });
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&out)? + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    for (o, e) in out["objects"].as_object().unwrap() {
        println!(
            "{o:6}: {}/{} succeeded, median {} pushes, final error {:.1} mm, {:.3} rad (medians){}",
            e["successes"],
            e["trials"],
            e["median_pushes"],
            e["final_pos_err_m"].as_f64().unwrap_or(f64::NAN) * 1e3,
            e["final_ang_err_rad"].as_f64().unwrap_or(f64::NAN),
            if o == "link6" { "; the report: 5/10" } else { "" }
        );
    }
    Ok(())
}
