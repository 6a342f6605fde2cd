//! The action_sampler node on DDS: its parameters (`explore`, `squeeze_check` and the stale
//! request's tolerances settable, the others read-only),
//! the surface fetched from surface_server, `/push/request`s grounded into `/push/command`s or
//! refused on `/push/result`, and in explore mode its own random pushes, resets through
//! panda_sim's parameters between trajectories.
use crate::cli::{fetch_surface, Args};
use crate::{Error, Output, Result, Sampler};
use graph::service::{ParamValue, ParameterClient, GET_SURFACE};
use graph::topics::{OBJECT_POSE2D, PUSH_COMMAND, PUSH_REQUEST, PUSH_RESULT};
use graph::{GraphNode, Next, NodeConfig, Parameters, Range, WaitSet};
use nerfpush_msgs::{
    GetSurfaceRequest, GetSurfaceResponse, Pose2D, PushCommand, PushRequest, PushResult, Validate,
};
use planar::Pose2;
use ros2_client::ParameterValue;
use std::time::{Duration, Instant};

/// A number in (0, `max`], or why not.
const STALE_POSITION: Range = Range::above(0.0, 1.0);
const STALE_ANGLE: Range = Range::above(0.0, std::f64::consts::PI);
const TIP_LIMIT: Range = Range::closed(0.0, 1.0);

/// A read-only parameter that takes any value of its declared type.
fn any_value(_: &ParameterValue) -> Result<(), String> {
    Ok(())
}

/// Runs the node until `stop` (SIGINT/SIGTERM).
pub fn run(args: Args) -> Result<()> {
    if !args.push_z.is_finite() || !(0.001..=0.5).contains(&args.push_z) {
        return Err(Error::Invalid(format!(
            "--push-z {} m is not a push height in [0.001, 0.5]",
            args.push_z
        )));
    }
    let stop = graph::process::stop_flag()?;
    let defaults = crate::SamplerConfig::default();
    let parameters = Parameters::new()
        .settable(
            "explore",
            ParameterValue::Boolean(args.explore),
            |v: &ParameterValue| match v {
                ParameterValue::Boolean(b) => Ok(*b),
                _ => Err("explore takes a boolean".to_string()),
            },
        )
        .describe("explore", "draw random pushes, one per result (data collection)", None)
        .read_only(
            "push_z_m",
            ParameterValue::Double(args.push_z),
            |v: &ParameterValue| match v {
                ParameterValue::Double(z) if !(0.001..=0.5).contains(z) => Err(format!(
                    "push_z_m {z} m is not a push height in [0.001, 0.5]"
                )),
                _ => Ok(()),
            },
        )
        .describe("push_z_m", "world height of the finger tip while pushing, m", None)
        .settable(
            "squeeze_check",
            ParameterValue::Boolean(args.squeeze_check),
            |v: &ParameterValue| match v {
                ParameterValue::Boolean(b) => Ok(*b),
                _ => Err("squeeze_check takes a boolean".to_string()),
            },
        )
        .describe(
            "squeeze_check",
            "check the finger's descent against the NeRF's slices above push height (false: push where the report's rule says)",
            None,
        )
        .settable(
            "stale_position_m",
            ParameterValue::Double(defaults.stale_position_m),
            |v: &ParameterValue| STALE_POSITION.double_of("stale_position_m", v),
        )
        .describe(
            "stale_position_m",
            "a request planned from a pose farther than this from the object's last known pose is refused as stale, m",
            Some(STALE_POSITION),
        )
        .settable(
            "stale_angle_rad",
            ParameterValue::Double(defaults.stale_angle_rad),
            |v: &ParameterValue| STALE_ANGLE.double_of("stale_angle_rad", v),
        )
        .describe(
            "stale_angle_rad",
            "a request planned from a pose turned more than this from the object's last known pose is refused as stale, rad",
            Some(STALE_ANGLE),
        )
        .settable(
            "tip_limit",
            ParameterValue::Double(args.tip_limit),
            |v: &ParameterValue| TIP_LIMIT.double_of("tip_limit", v),
        )
        .describe(
            "tip_limit",
            "with --tip-model, a push its tip head gives this probability or more of tipping the object is refused (1: none is)",
            Some(TIP_LIMIT),
        )
        .read_only("seed", ParameterValue::Integer(args.seed as i64), any_value)
        .describe("seed", "the random pushes' seed (explore mode)", None)
        .read_only(
            "trajectory_length",
            ParameterValue::Integer(args.trajectory_length as i64),
            any_value,
        )
        .describe("trajectory_length", "pushes per random trajectory (explore mode)", None);
    let (mut node, changes) =
        GraphNode::with_parameters("action_sampler", &NodeConfig::default(), parameters)?;
    // The command line's values are the starting values, read below, not changes to make.
    changes.take::<bool>("explore");
    changes.take::<bool>("squeeze_check");
    changes.take::<f64>("stale_position_m");
    changes.take::<f64>("stale_angle_rad");
    changes.take::<f64>("tip_limit");
    let stale: (f64, f64) = (
        node.parameter("stale_position_m")?,
        node.parameter("stale_angle_rad")?,
    );
    // The node runs with its parameters: a --ros-args -p or params file wins over the flags.
    let (seed, length) = (
        node.parameter::<i64>("seed")?,
        node.parameter::<i64>("trajectory_length")?,
    );
    let args = Args {
        explore: node.parameter("explore")?,
        push_z: node.parameter("push_z_m")?,
        squeeze_check: node.parameter("squeeze_check")?,
        tip_limit: node.parameter("tip_limit")?,
        seed: u64::try_from(seed)
            .map_err(|_| Error::Invalid(format!("seed {seed} is negative")))?,
        trajectory_length: u32::try_from(length)
            .map_err(|_| Error::Invalid(format!("trajectory_length {length} is not a count")))?,
        ..args
    };
    let commands = node.publisher::<PushCommand>(PUSH_COMMAND)?;
    let results_out = node.publisher::<PushResult>(PUSH_RESULT)?;
    let mut requests = node.subscription::<PushRequest>(PUSH_REQUEST)?;
    let mut results = node.subscription::<PushResult>(PUSH_RESULT)?;
    let mut poses = node.subscription::<Pose2D>(OBJECT_POSE2D)?;
    let mut set = WaitSet::new()?;
    set.add(&mut requests)?
        .add(&mut results)?
        .add(&mut poses)?
        .add_changes(&changes);
    let surface = node.client::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE)?;
    let params = ParameterClient::new(&mut node, &args.sim_node)?;

    let mut cfg = args.sampler_config();
    cfg.tip = args.tip_veto()?;
    if let Some(t) = &cfg.tip {
        tracing::info!(
            "tip veto: pushes its tip head gives {} or more are refused",
            t.limit
        );
    }
    let mut sampler = Sampler::new(cfg);
    sampler.set_stale(stale.0, stale.1);
    let mut next_fetch = Instant::now();
    tracing::info!(
        "action_sampler ready: push height {} m, squeeze check {}, explore {}",
        args.push_z,
        args.squeeze_check,
        args.explore
    );

    graph::spin(&mut set, &stop, || {
        let mut outputs = std::collections::VecDeque::new();
        if !sampler.has_surface() && Instant::now() >= next_fetch {
            match fetch_surface(
                |req| Ok(surface.call(&node, req, Duration::from_secs(10))?),
                &args,
            ) {
                Ok((contour, overhang)) => {
                    let e = contour.extents();
                    tracing::info!(
                        "contour: {} points, {:.3} x {:.3} m; {} slices from the table up",
                        contour.len(),
                        e[0],
                        e[1],
                        overhang.slices.len()
                    );
                    sampler.set_surface(contour, Some(overhang));
                }
                Err(e) => {
                    tracing::warn!("no surface yet: {e:#}; asking again in 2 s");
                    next_fetch = Instant::now() + Duration::from_secs(2);
                }
            }
        }
        if let Some(on) = changes.take::<bool>("explore") {
            tracing::info!("explore {}", if on { "on" } else { "off" });
            sampler.set_explore(on);
        }
        if let Some(limit) = changes.take::<f64>("tip_limit") {
            tracing::info!("tip limit {limit}");
            sampler.set_tip_limit(limit);
        }
        if let Some(on) = changes.take::<bool>("squeeze_check") {
            tracing::info!("squeeze check {}", if on { "on" } else { "off" });
            sampler.set_squeeze_check(on, args.max_approach);
        }
        let (pos, ang) = (
            changes.take::<f64>("stale_position_m"),
            changes.take::<f64>("stale_angle_rad"),
        );
        if pos.is_some() || ang.is_some() {
            let c = sampler.config();
            let (pos, ang) = (
                pos.unwrap_or(c.stale_position_m),
                ang.unwrap_or(c.stale_angle_rad),
            );
            tracing::info!("stale requests: beyond {pos} m or {ang} rad");
            sampler.set_stale(pos, ang);
        }
        while let Some((p, _)) = poses.try_take() {
            sampler.set_pose(Pose2::from(&p));
        }
        while let Some((req, _, check)) = requests.try_take_checked() {
            let out = match check {
                Ok(()) => sampler.on_request(&req, node.now()),
                Err(e) => {
                    // Echoed without its bad numbers, which every subscriber would drop.
                    let mut clean = req.ungrounded();
                    clean.zero_non_finite();
                    let pose = Pose2::from(&clean.object_pose);
                    Output::Refusal(crate::node::refusal(
                        clean,
                        &pose,
                        format!("invalid request: {e}"),
                        node.now(),
                    ))
                }
            };
            outputs.push_back(out);
        }
        while let Some((r, _)) = results.try_take() {
            outputs.extend(sampler.on_result(&r, node.now()));
        }
        outputs.extend(sampler.tick(node.now()));
        let worked = !outputs.is_empty();
        while let Some(o) = outputs.pop_front() {
            match o {
                Output::Command(c) => {
                    tracing::debug!(
                        "push {}: contact ({:.3}, {:.3}), direction {:.3}, length {:.3}, descent offset {:.3}",
                        c.push_id,
                        c.contact_point.x,
                        c.contact_point.y,
                        c.direction,
                        c.length_m,
                        c.descent_offset_m
                    );
                    commands
                        .publish(c)
                        .map_err(|e| Error::Dds(format!("publishing a command: {e:?}")))?;
                }
                Output::Refusal(r) => {
                    tracing::info!("push {} refused: {}", r.push_id, r.reason);
                    results_out
                        .publish(r)
                        .map_err(|e| Error::Dds(format!("publishing a refusal: {e:?}")))?;
                }
                Output::Reset {
                    pose,
                    trajectory_id,
                } => {
                    let v = ParamValue::DoubleArray(vec![pose.x, pose.y, pose.theta]);
                    match params.set(&node, "object_reset_pose", &v, Duration::from_secs(20)) {
                        Ok(Ok(())) => tracing::info!(
                            "trajectory {trajectory_id} starts at ({:.3}, {:.3}, {:.3})",
                            pose.x,
                            pose.y,
                            pose.theta
                        ),
                        Ok(Err(reason)) => tracing::warn!(
                            "{} refused the reset to {pose:?}: {reason}",
                            args.sim_node
                        ),
                        Err(e) => tracing::warn!("resetting the object: {e:#}"),
                    }
                    outputs.extend(sampler.reset_done(pose, node.now()));
                }
            }
        }
        Ok(match (worked, sampler.has_surface()) {
            // What it sent may have been answered already, or the explorer has more to do.
            (true, _) => Next::Within(Duration::ZERO),
            (false, true) => Next::OnInput,
            (false, false) => Next::Within(next_fetch.saturating_duration_since(Instant::now())),
        })
    })
}
