//! The panda_sim soak: a real `panda_sim` process driven over DDS with random pushes on the cube,
//! random idle gaps between them and random resets of `object_reset_pose` (some of them off the
//! table, to be refused). Every command must be answered exactly once, and every answer must agree
//! with the world: its `pose_before` with the pose published before the push, its `pose_after`
//! with the pose published after it, and both, and its outcome, with the same resets and pushes
//! carried out headless in a library world beside it (to 1e-6 m and rad: the node settles the
//! world before each push and reset, so idle time changes nothing). `tests/run` runs a short
//! soak, `nerfpush bench soak` a long one.
use crate::{Error, Result};
use graph::process::ChildGuard;
use graph::service::{ParamValue, ParameterClient};
use graph::topics::{OBJECT_POSE2D, PUSH_COMMAND, PUSH_RESULT};
use graph::{DdsSettings, GraphNode, NodeConfig, TypedSubscription};
use nerfpush_msgs::{Point, Pose2D, PushCommand, PushResult};
use panda_sim::push::{self, PushParams};
use panda_sim::world::{World, WorldConfig};
use planar::Pose2;
use rand::{Rng, SeedableRng};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub pushes: usize,
    /// Idle gaps are 0 (a quarter of them) or uniform in [0, max_gap_s].
    pub max_gap_s: f64,
    /// Chance of a reset before a push (a tenth of the resets are off the table).
    pub reset_probability: f64,
    pub seed: u64,
    /// The `panda_sim` binary.
    pub panda_sim: PathBuf,
    /// The data directory (`nerfpush assets`).
    pub data: PathBuf,
    /// The ROS domain for the node and the driver (default: `ROS_DOMAIN_ID`).
    pub domain: Option<u16>,
}

/// What the soak saw. `problems` lists every disagreement; a clean soak has none.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SoakReport {
    pub pushes: usize,
    pub answered: usize,
    pub duplicate_answers: usize,
    pub resets: usize,
    pub resets_refused: usize,
    pub gaps_s: Vec<f64>,
    pub outcomes: std::collections::BTreeMap<String, usize>,
    /// Pushes the node answered without contact although the headless run made contact.
    pub no_contact_where_headless_contacts: usize,
    /// Pushes whose outcome or poses differ from the headless run's.
    pub outcome_mismatches: usize,
    pub pose_mismatches: usize,
    /// The largest difference between the node's and the headless run's poses (m or rad).
    pub max_headless_difference: f64,
    pub max_pose_before_error_m: f64,
    pub max_pose_after_error_m: f64,
    pub wall_s: f64,
    pub problems: Vec<String>,
}

/// The cube's half size: contacts are planned on its faces.
const CUBE_HALF_M: f64 = 0.05;

fn position_error(a: &Pose2D, b: &Pose2D) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

/// The newest pose on the topic, waiting up to `timeout` for one that `accept`s.
fn newest_pose(
    sub: &mut TypedSubscription<Pose2D>,
    timeout: Duration,
    accept: impl Fn(&Pose2D) -> bool,
) -> Option<Pose2D> {
    let deadline = Instant::now() + timeout;
    let mut newest = None;
    loop {
        while let Some((p, _)) = sub.try_take() {
            newest = Some(p);
        }
        if newest.as_ref().is_some_and(&accept) {
            return newest;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return None;
        }
        if let Some((p, _)) = sub.recv_timeout(left.min(Duration::from_millis(100))) {
            newest = Some(p);
        }
    }
}

/// A push at a random point of a random face of the cube at `pose`, within 0.4 rad of the face's
/// inward normal.
fn random_push(rng: &mut impl Rng, pose: &Pose2D, id: u64) -> PushCommand {
    let face = rng.random_range(0..4) as f64 * FRAC_PI_2;
    let along = rng.random_range(-0.03..0.03);
    let (nx, ny) = (face.cos(), face.sin());
    let (ox, oy) = (CUBE_HALF_M * nx - along * ny, CUBE_HALF_M * ny + along * nx);
    let (s, c) = pose.theta.sin_cos();
    let contact = Point {
        x: pose.x + c * ox - s * oy,
        y: pose.y + s * ox + c * oy,
        z: 0.0,
    };
    let direction = pose.theta + face + PI + rng.random_range(-0.4..0.4);
    PushCommand {
        push_id: id,
        source: "soak".into(),
        contact_point: contact,
        direction: (direction + PI).rem_euclid(2.0 * PI) - PI,
        length_m: rng.random_range(0.02..0.06),
        object_pose: pose.clone(),
        ..Default::default()
    }
}

/// The world the node should be in, stepped through the same resets and pushes in process.
struct Headless {
    world: World,
    cfg: WorldConfig,
}

impl Headless {
    fn new(cfg: &WorldConfig, start: [f64; 3]) -> Result<Headless> {
        let mut world = World::new(cfg)?;
        world.reset_object(start[0], start[1], start[2]);
        Ok(Headless {
            world,
            cfg: cfg.clone(),
        })
    }

    fn reset(&mut self, p: &Pose2D) -> Result<()> {
        self.world.restart(&self.cfg, p.x, p.y, p.theta)?;
        push::settle(&mut self.world, push::MAX_SETTLE_S, &mut |_| {});
        Ok(())
    }

    fn push(&mut self, cmd: &PushCommand) -> push::PushReport {
        push::settle(&mut self.world, push::MAX_SETTLE_S, &mut |_| {});
        let spec = panda_sim::node::spec_of(cmd, self.world.object_push_z());
        push::execute(&mut self.world, &spec, &PushParams::default(), &mut |_| {})
    }
}

fn pose_difference(a: &Pose2D, b: Pose2) -> f64 {
    (a.x - b.x)
        .abs()
        .max((a.y - b.y).abs())
        .max(planar::wrap_angle(a.theta - b.theta).abs())
}

pub fn run(opts: &SoakOptions) -> Result<SoakReport> {
    let t0 = Instant::now();
    let mut settings = DdsSettings::from_env()?;
    if let Some(d) = opts.domain {
        settings.domain_id = d;
    }
    let _sim = ChildGuard::new(
        Command::new(&opts.panda_sim)
            .args(["--object", "cube", "--real-time-factor", "0"])
            .env("ROS_DOMAIN_ID", settings.domain_id.to_string())
            .env("NERFPUSH_DATA", &opts.data)
            .stdin(Stdio::null())
            .spawn()
            .map_err(|cause| Error::Io {
                what: "starting".into(),
                path: opts.panda_sim.clone(),
                cause,
            })?,
    );
    let cfg = WorldConfig::from_assets(&opts.data, "cube")?;
    let mut headless = Headless::new(&cfg, [0.5, 0.0, 0.0])?;
    let mut node =
        GraphNode::with_context(settings.context()?, "soak_driver", &NodeConfig::default())?;
    let cmds = node.publisher::<PushCommand>(PUSH_COMMAND)?;
    let mut results = node.subscription::<PushResult>(PUSH_RESULT)?;
    let mut poses = node.subscription::<Pose2D>(OBJECT_POSE2D)?;
    let params = ParameterClient::new(&mut node, "/panda_sim")?;
    newest_pose(&mut poses, Duration::from_secs(60), |_| true).ok_or_else(|| {
        Error::Timeout("no /object/pose2d from panda_sim within 60 s".to_string())
    })?;
    if !graph::node::wait_for_subscribers(&node, &cmds, 1, Duration::from_secs(30)) {
        return Err(Error::Timeout(
            "panda_sim did not subscribe to /push/command within 30 s".to_string(),
        ));
    }

    let mut rng = rand::rngs::StdRng::seed_from_u64(opts.seed);
    let mut report = SoakReport {
        pushes: opts.pushes,
        ..Default::default()
    };
    let mut need_reset = false;
    for i in 0..opts.pushes {
        if need_reset || rng.random_bool(opts.reset_probability) {
            if rng.random_bool(0.1) {
                // Off the table: refused with the reason, nothing moves.
                let r = params.set(
                    &node,
                    "object_reset_pose",
                    &ParamValue::DoubleArray(vec![5.0, 0.0, 0.0]),
                    Duration::from_secs(20),
                )?;
                match r {
                    Err(reason) if reason.contains("off the table") => report.resets_refused += 1,
                    other => report
                        .problems
                        .push(format!("a reset to (5, 0) was answered {other:?}")),
                }
            }
            let target = Pose2D::new(
                rng.random_range(0.42..0.62),
                rng.random_range(-0.15..0.15),
                rng.random_range(-PI..PI),
            );
            let r = params.set(
                &node,
                "object_reset_pose",
                &ParamValue::DoubleArray(vec![target.x, target.y, target.theta]),
                Duration::from_secs(20),
            )?;
            match r {
                Err(reason) => report
                    .problems
                    .push(format!("a reset to {target:?} was refused: {reason}")),
                Ok(()) => headless.reset(&target)?,
            }
            if newest_pose(&mut poses, Duration::from_secs(20), |p| {
                position_error(p, &target) < 0.005
            })
            .is_none()
            {
                report.problems.push(format!(
                    "the object never showed up at the reset pose {target:?}"
                ));
            }
            report.resets += 1;
            need_reset = false;
        }
        let gap = if rng.random_bool(0.25) {
            0.0
        } else {
            rng.random_range(0.0..opts.max_gap_s)
        };
        std::thread::sleep(Duration::from_secs_f64(gap));
        report.gaps_s.push(gap);
        let pose = newest_pose(&mut poses, Duration::from_secs(10), |_| true)
            .ok_or_else(|| Error::Timeout("/object/pose2d stopped".to_string()))?;
        let id = 1000 + i as u64;
        let cmd = random_push(&mut rng, &pose, id);
        cmds.publish(cmd.clone())
            .map_err(|e| Error::Dds(format!("publishing push {id}: {e:?}")))?;
        let Some((r, _)) = results.recv_timeout(Duration::from_secs(120)) else {
            report
                .problems
                .push(format!("push {id} was never answered"));
            continue;
        };
        if r.push_id != id {
            report
                .problems
                .push(format!("push {id} was answered with push_id {}", r.push_id));
            continue;
        }
        report.answered += 1;
        *report
            .outcomes
            .entry(PushResult::outcome_name(r.outcome).to_string())
            .or_default() += 1;
        let before_err = position_error(&r.pose_before, &pose);
        report.max_pose_before_error_m = report.max_pose_before_error_m.max(before_err);
        if before_err > 1e-3 {
            report.problems.push(format!(
                "push {id}: pose_before {:?}, but the object was at {pose:?}",
                r.pose_before
            ));
        }
        let after = newest_pose(&mut poses, Duration::from_secs(10), |p| {
            position_error(p, &r.pose_after) < 1e-3
        });
        let after_err = after
            .as_ref()
            .map_or(f64::INFINITY, |p| position_error(p, &r.pose_after));
        report.max_pose_after_error_m = report.max_pose_after_error_m.max(after_err);
        if after.is_none() {
            report.problems.push(format!(
                "push {id}: pose_after {:?} is not where the object was published after it",
                r.pose_after
            ));
        }
        if r.outcome == PushResult::OUTCOME_REFUSED
            && position_error(&r.pose_before, &r.pose_after) > 0.0
        {
            report
                .problems
                .push(format!("push {id} was refused but the object moved"));
        }
        let h = headless.push(&cmd);
        let (node_outcome, headless_outcome) =
            (PushResult::outcome_name(r.outcome), h.outcome.name());
        if node_outcome != headless_outcome {
            report.outcome_mismatches += 1;
            report.problems.push(format!("push {id}: the node says {node_outcome} ({}), headless says {headless_outcome} ({})", r.reason, h.reason));
            if r.outcome == PushResult::OUTCOME_NO_CONTACT && h.contact {
                report.no_contact_where_headless_contacts += 1;
            }
        }
        let diff =
            pose_difference(&r.pose_before, h.before).max(pose_difference(&r.pose_after, h.after));
        report.max_headless_difference = report.max_headless_difference.max(diff);
        if diff > 1e-6 {
            report.pose_mismatches += 1;
            report.problems.push(format!(
                "push {id}: the node went {:?} -> {:?}, headless {:?} -> {:?}",
                r.pose_before, r.pose_after, h.before, h.after
            ));
        }
        // An object pushed towards the workspace's edge is put back before the next push.
        need_reset = !planar::OBJECT_WORKSPACE
            .shrunk(0.1)
            .contains(r.pose_after.x, r.pose_after.y);
    }
    // Nothing more may come: each command is answered once.
    let deadline = Instant::now() + Duration::from_secs(1);
    while Instant::now() < deadline {
        if let Some((r, _)) = results.recv_timeout(Duration::from_millis(100)) {
            report.duplicate_answers += 1;
            report
                .problems
                .push(format!("an extra answer for push {}", r.push_id));
        }
    }
    report.wall_s = t0.elapsed().as_secs_f64();
    Ok(report)
}
