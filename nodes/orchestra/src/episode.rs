//! `nerfpush run` (the main job: every stage made or reused, the graph launched, one goal pushed
//! to, the run's bag and a report), and the seeded starts and goals `nerfpush eval` draws.
use crate::launch::{prepare, run_name, Graph, LaunchOptions};
use crate::{Error, Result};
use clap::Args;
use graph::action::{GoalClient, PUSH_TO_GOAL};
use nerfpush_msgs::{ControllerStatus, PushToGoalFeedback, PushToGoalGoal, PushToGoalResult};
use planar::{Pose2, OBJECT_WORKSPACE};
use rand::Rng;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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
    pub launch: LaunchOptions,
    #[arg(long)]
    pub json: bool,
}

pub type Client = GoalClient<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>;

/// Sends `goal` to `/push_to_goal` and waits for the result, printing the feedback.
fn push_to(
    g: &Graph,
    client: &Client,
    goal: &Pose2,
    max_pushes: u32,
    stop: &AtomicBool,
) -> Result<PushToGoalResult> {
    let req = PushToGoalGoal {
        goal: (*goal).into(),
        max_pushes,
        ..Default::default()
    };
    let (id, accepted) = client.send_goal(&g.node, req, Duration::from_secs(60))?;
    if !accepted {
        return Err(Error::Refused(format!(
            "mppi rejected the goal ({:.3}, {:.3}, {:.3}): see its log and /mppi/status",
            goal.x, goal.y, goal.theta
        )));
    }
    let deadline = Instant::now() + Duration::from_secs(1800);
    loop {
        while let Some(f) = client.feedback(id) {
            eprintln!(
                "push {:2}: ({:.3}, {:.3}, {:.3}), {:.1} mm and {:.3} rad to go",
                f.pushes_used,
                f.pose.x,
                f.pose.y,
                f.pose.theta,
                f.position_error_m * 1e3,
                f.angle_error_rad.abs()
            );
        }
        if stop.load(Ordering::Relaxed) {
            let _ = client.cancel(id, Duration::from_secs(10));
            return Err(Error::Interrupted("interrupted".to_string()));
        }
        match client.result(id, Duration::from_millis(500)) {
            Ok((_, r)) => return Ok(r),
            Err(_) if Instant::now() < deadline => continue,
            Err(e) => return Err(e.into()),
        }
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let goal: Pose2 = a
        .goal
        .parse()
        .map_err(|e| Error::Invalid(format!("--goal {e}")))?;
    mppi::episode::check_goal(&goal).map_err(|e| Error::Invalid(format!("--goal: {e}")))?;
    let t0 = Instant::now();
    let stop = graph::process::stop_flag()?;
    let name = run_name(&format!("run_{}", a.object));
    let (desc, vars, bag) = prepare(&a.launch.for_object(&a.object), &name, &stop)?;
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
    let caption = crate::report::Caption {
        object: a.object.clone(),
        outcome: ControllerStatus::state_name(result.state).to_string(),
        pushes: result.pushes_used,
        position_error_m: result.position_error_m,
        angle_error_rad: result.angle_error_rad,
    };
    crate::report::draw(&episode, &goal, &caption)
        .save(&report_png)
        .map_err(|cause| Error::Png {
            path: report_png.clone(),
            cause,
        })?;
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
    std::fs::write(
        bag.join("report.json"),
        serde_json::to_string_pretty(&out)? + "\n",
    )?;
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

/// A seeded start and goal: the start in the workspace away from its edges, the goal 5 to 20 cm
/// from it and up to 1 rad turned, in the workspace too.
pub fn trial_poses(rng: &mut impl Rng) -> (Pose2, Pose2) {
    let inner = OBJECT_WORKSPACE.shrunk(0.08);
    loop {
        let start = Pose2::new(
            rng.random_range(inner.x[0]..inner.x[1]),
            rng.random_range(inner.y[0]..inner.y[1]),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        let (d, dir, turn) = (
            rng.random_range(0.05..0.2),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            rng.random_range(-1.0..1.0),
        );
        let goal = Pose2::new(
            start.x + d * f64::cos(dir),
            start.y + d * f64::sin(dir),
            planar::wrap_angle(start.theta + turn),
        );
        if OBJECT_WORKSPACE.shrunk(0.05).contains(goal.x, goal.y) {
            return (start, goal);
        }
    }
}
