//! The panda_sim node on DDS: its command line, the world stepped and published at its rates,
//! `/push/command`s carried out (one at a time; one that comes mid-push is refused) and answered
//! on `/push/result`, and the `object_reset_pose` parameter.
use crate::node::{NodeState, Rates};
use crate::world::{World, WorldConfig};
use crate::{Error, Result};
use clap::Parser;
use graph::topics::{
    CLOCK, JOINT_STATES, OBJECT_POSE, OBJECT_POSE2D, PUSH_COMMAND, PUSH_RESULT, ROBOT_DESCRIPTION,
    TF, TF_STATIC,
};
use graph::{GraphNode, NodeConfig, Parameters, WaitSet};
use nerfpush_msgs::{
    Clock, JointState, Pose2D, PoseStamped, PushCommand, PushResult, StringMsg, TFMessage,
};
use ros2_client::ParameterValue;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "panda_sim",
    about = "The simulated Panda pushing an object on a table"
)]
pub struct Args {
    /// Object to load (cube, clamp, link6, link7).
    #[arg(long, default_value = "cube")]
    pub object: String,
    /// Object start pose x,y,theta.
    #[arg(long, default_value = "0.5,0,0", allow_hyphen_values = true)]
    pub start: String,
    /// Simulated seconds per wall second while idle and pushing; 0 runs pushes as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub real_time_factor: f64,
    #[arg(long, default_value_t = 100.0)]
    pub clock_hz: f64,
    #[arg(long, default_value_t = 100.0)]
    pub joint_states_hz: f64,
    #[arg(long, default_value_t = 50.0)]
    pub pose_hz: f64,
    #[arg(long, default_value_t = 30.0)]
    pub tf_hz: f64,
}

struct Pubs {
    clock: ros2_client::Publisher<Clock>,
    joints: ros2_client::Publisher<JointState>,
    tf: ros2_client::Publisher<TFMessage>,
    pose: ros2_client::Publisher<PoseStamped>,
    pose2d: ros2_client::Publisher<Pose2D>,
}

fn publish_due(state: &mut NodeState, world: &World, pubs: &Pubs) {
    let due = state.due(world.time());
    let stamp = nerfpush_msgs::Time::from_secs_f64(world.time());
    if due.clock {
        let _ = pubs.clock.publish(Clock {
            clock: stamp.clone(),
        });
    }
    if due.joint_states {
        let _ = pubs
            .joints
            .publish(crate::node::joint_state(world, stamp.clone()));
    }
    if due.pose {
        let _ = pubs
            .pose
            .publish(crate::node::object_pose(world, stamp.clone()));
        let _ = pubs.pose2d.publish(Pose2D::from(world.object_pose2d()));
    }
    if due.tf {
        let _ = pubs.tf.publish(crate::node::transforms(world, stamp));
    }
}

/// Sleeps until the wall clock catches up with sim time at `rtf` (0: no sleeping).
fn pace(world: &World, wall0: Instant, sim0: f64, rtf: f64) {
    if rtf > 0.0 {
        let due = wall0 + Duration::from_secs_f64((world.time() - sim0) / rtf);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
}

fn settle(world: &mut World, on_step: &mut dyn FnMut(&World)) {
    if !crate::push::settle(world, crate::push::MAX_SETTLE_S, on_step) {
        tracing::warn!(
            "the world did not come to rest within {} s",
            crate::push::MAX_SETTLE_S
        );
    }
}

/// Runs the node until `stop` (SIGINT/SIGTERM): builds the world at `--start`, the node with its
/// `object_reset_pose` parameter, and steps, publishes and pushes.
pub fn run(args: Args) -> Result<()> {
    let start = args
        .start
        .parse::<planar::Pose2>()
        .map_err(|e| Error::Invalid(format!("--start: {e}")))?
        .to_array();
    crate::node::check_object_pose(start).map_err(|e| Error::Invalid(format!("--start: {e}")))?;
    let data = assets::data_dir();
    let cfg = WorldConfig::from_assets(&data, &args.object)?;
    let mut world = World::new(&cfg)?;
    world.reset_object(start[0], start[1], start[2]);

    let stop = graph::process::stop_flag()?;
    // `ros2 param set /panda_sim object_reset_pose "[x, y, theta]"` puts the object back; so
    // does a value from --ros-args (the declared one is `start`, where the object is already).
    let parameters = Parameters::new().settable(
        "object_reset_pose",
        ParameterValue::DoubleArray(start.to_vec()),
        |value| match value {
            ParameterValue::DoubleArray(v) if v.len() == 3 => {
                let p = [v[0], v[1], v[2]];
                crate::node::check_object_pose(p)?;
                Ok(p)
            }
            _ => Err("object_reset_pose takes three numbers [x, y, theta]".to_string()),
        },
    )
    .describe(
        "object_reset_pose",
        "setting it puts the object at this pose on the table: [x, y, theta], world frame, m and rad",
        None,
    );
    let (mut node, changes) =
        GraphNode::with_parameters("panda_sim", &NodeConfig::default(), parameters)?;
    let pubs = Pubs {
        clock: node.publisher(CLOCK)?,
        joints: node.publisher(JOINT_STATES)?,
        tf: node.publisher(TF)?,
        pose: node.publisher(OBJECT_POSE)?,
        pose2d: node.publisher(OBJECT_POSE2D)?,
    };
    // Once, latched: the fixed joints never move, and the arm's base stays where it is.
    let tf_static = node.publisher::<TFMessage>(TF_STATIC)?;
    tf_static
        .publish(crate::node::static_transforms(
            &world,
            nerfpush_msgs::Time::from_secs_f64(world.time()),
        ))
        .map_err(|e| Error::Dds(format!("{e:?}")))?;
    let description = node.publisher::<StringMsg>(ROBOT_DESCRIPTION)?;
    // The URDF's package:// mesh URIs resolve only in a ROS install with that package; viewers
    // (RViz, Foxglove) load the file:// URIs of the files here.
    let urdf = crate::description::panda_description(&data)
        .map_err(|cause| Error::Description { cause })?;
    description
        .publish(StringMsg { data: urdf })
        .map_err(|e| Error::Dds(format!("{e:?}")))?;
    let results = node.publisher::<PushResult>(PUSH_RESULT)?;
    let mut commands = node.subscription::<PushCommand>(PUSH_COMMAND)?;
    let mut set = WaitSet::new()?;
    set.add(&mut commands)?.add_changes(&changes);
    let mut state = NodeState::new(
        Rates {
            clock_hz: args.clock_hz,
            joint_states_hz: args.joint_states_hz,
            pose_hz: args.pose_hz,
            tf_hz: args.tf_hz,
        },
        cfg.dt,
    );
    tracing::info!(
        "panda_sim ready: {} at ({:.3}, {:.3}, {:.3})",
        args.object,
        start[0],
        start[1],
        start[2]
    );

    let rtf = args.real_time_factor;
    // Idle stepping is paced against this anchor, re-set after each push or reset.
    let (mut wall0, mut sim0) = (Instant::now(), world.time());
    while !stop.load(Ordering::Relaxed) {
        let command = commands.try_take();
        // A reset that came before the command is carried out first.
        let pending_reset = changes.take::<[f64; 3]>("object_reset_pose");
        if let Some(p) = pending_reset {
            // A reset starts the world anew (the arm at its ready pose, the object at p) and lets
            // it come to rest before anything is published, so the first pose after a reset is
            // the one every later push starts from: what follows depends on neither how long the
            // node sat idle nor what it did before.
            let (w0, s0) = (Instant::now(), world.time());
            world.restart(&cfg, p[0], p[1], p[2])?;
            settle(&mut world, &mut |w| pace(w, w0, s0, rtf));
            tracing::info!("object reset to ({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]);
            (wall0, sim0) = (Instant::now(), world.time());
        }
        if let Some((cmd, _)) = command {
            let t_wall = Instant::now();
            let (wall_push0, sim_push0) = (Instant::now(), world.time());
            let spec = crate::node::spec_of(&cmd, world.object_push_z());
            let mut on_step = |w: &World| {
                publish_due(&mut state, w, &pubs);
                // Commands that arrive mid-push are refused, with a reason, not queued.
                while let Some((late, _)) = commands.try_take() {
                    let mut r = crate::node::refusal(w, &late, "a push is already running");
                    r.header.stamp = nerfpush_msgs::Time::from_secs_f64(w.time());
                    let _ = results.publish(r);
                }
                pace(w, wall_push0, sim_push0, rtf);
            };
            // Every push starts from a world at rest, as `nerfpush sim push` does, so its outcome
            // does not depend on how long the node sat idle before it.
            settle(&mut world, &mut on_step);
            let report = crate::push::execute(&mut world, &spec, &Default::default(), &mut on_step);
            let result =
                crate::node::result_of(&world, cmd, &report, t_wall.elapsed().as_secs_f64());
            tracing::info!(
                "push {}: {:?} {}",
                result.push_id,
                report.outcome,
                report.reason
            );
            results
                .publish(result)
                .map_err(|e| Error::Dds(format!("{e:?}")))?;
            (wall0, sim0) = (Instant::now(), world.time());
            continue;
        }
        // Idle time always runs at the real-time factor (1 when pushes run flat out); a command or
        // a reset that comes while the next step is not yet due wakes the node at once.
        let idle_rtf = if rtf > 0.0 { rtf } else { 1.0 };
        let due = wall0 + Duration::from_secs_f64((world.time() - sim0) / idle_rtf);
        let now = Instant::now();
        if now < due {
            set.wait(due - now);
            continue;
        }
        world.idle_step();
        publish_due(&mut state, &world, &pubs);
    }
    Ok(())
}
