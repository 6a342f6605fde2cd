//! The mppi node on DDS: goals from `/goal_pose` and the `/push_to_goal` action, the contour and
//! poses it plans from, each planned push out on `/push/request`, its `/push/result` awaited,
//! `/mppi/status` and the action's feedback and result.
use crate::cli::{Args, Resolved};
use crate::episode::check_goal;
use crate::remote::RemoteModel;
use crate::tuning::Tuning;
use crate::{Controller, EpisodeConfig, Error, Model, Mppi, Output, Result, Source};
use graph::action::{ActionRequest, GoalEnd, PUSH_TO_GOAL};
use graph::topics::{
    GOAL_POSE, MPPI_STATUS, OBJECT_POSE2D, PUSH_REQUEST, PUSH_RESULT, SURFACE_CONTOUR,
};
use graph::{GraphNode, Next, NodeConfig, WaitSet};
use nerfpush_msgs::{
    ControllerStatus, PolygonStamped, Pose2D, PoseStamped, PushRequest, PushResult,
    PushToGoalFeedback, PushToGoalGoal, PushToGoalResult,
};
use planar::Pose2;
use std::collections::HashMap;
use std::time::{Duration, Instant};

fn goal_of(msg: &PoseStamped) -> Result<Pose2, String> {
    if !(msg.header.frame_id.is_empty() || msg.header.frame_id == "world") {
        return Err(format!(
            "the goal is in frame {:?}; goals are in frame \"world\"",
            msg.header.frame_id
        ));
    }
    Ok(Pose2::new(
        msg.pose.position.x,
        msg.pose.position.y,
        msg.pose.orientation.yaw(),
    ))
}

/// Runs the node until `stop` (SIGINT/SIGTERM).
pub fn run(args: Args) -> Result<()> {
    let Resolved {
        mppi: mut cfg,
        mut episode,
        mut local,
    } = args.resolve()?;
    if let Some(dir) = &args.model {
        tracing::info!(
            "rolling out in process through {} (r_g {:.4})",
            dir.display(),
            cfg.r_g
        );
    }
    let stop = graph::process::stop_flag()?;
    let parameters = crate::tuning::parameters(&cfg, &episode);
    let (mut node, changes) =
        GraphNode::with_parameters("mppi", &NodeConfig::default(), parameters)?;
    // The command line's `--ros-args -p` values win over the flags and the config file.
    for name in crate::tuning::SETTABLE {
        if let Some(t) = changes.take::<Tuning>(name) {
            t.apply(&mut cfg, &mut episode);
        }
    }
    cfg.seed = node.parameter::<i64>("seed")? as u64;
    cfg.r_g = node.parameter::<f64>("r_g")?;
    let mut goals = node.subscription::<PoseStamped>(GOAL_POSE)?;
    let mut poses = node.subscription::<Pose2D>(OBJECT_POSE2D)?;
    let mut contours = node.subscription::<PolygonStamped>(SURFACE_CONTOUR)?;
    let mut results = node.subscription::<PushResult>(PUSH_RESULT)?;
    let requests = node.publisher::<PushRequest>(PUSH_REQUEST)?;
    let status = node.publisher::<ControllerStatus>(MPPI_STATUS)?;
    let mut action =
        node.action_server::<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>(PUSH_TO_GOAL)?;
    let mut set = WaitSet::new()?;
    set.add(&mut goals)?
        .add(&mut poses)?
        .add(&mut contours)?
        .add(&mut results)?;
    action.add_to(&mut set)?;
    set.add_changes(&changes);
    let predict = if args.remote.is_some() {
        Some(crate::remote::client(&mut node)?)
    } else {
        None
    };
    let mut controller = Controller::new(Mppi::new(cfg.clone()), episode);
    tracing::info!(
        "mppi ready: K = {}, H = {}, lambda = {}, {} iteration(s) per push",
        cfg.samples,
        cfg.horizon_steps,
        cfg.temperature,
        cfg.iterations
    );
    // Action goal ids by the bytes the episode keeps.
    let mut action_goals: HashMap<[u8; 16], ros2_client::action::GoalId> = HashMap::new();
    let mut last_status = Instant::now() - Duration::from_secs(10);

    graph::spin(&mut set, &stop, || {
        let mut model: Box<dyn Model + '_> = match (&mut local, &predict) {
            (Some(p), _) => Box::new(p),
            (None, Some(c)) => Box::new(RemoteModel {
                node: &node,
                client: c,
                model: args.remote.clone().unwrap_or_default(),
                timeout: Duration::from_secs(10),
                with_tips: cfg.tip_penalty > 0.0,
                tips: Vec::new(),
            }),
            (None, None) => unreachable!(),
        };
        let mut out = Vec::new();
        // Settings set while the node runs, for the next plan.
        for name in crate::tuning::SETTABLE {
            if let Some(t) = changes.take::<Tuning>(name) {
                tracing::info!("{name} set to {t:?}: from the next plan");
                controller.retune(t);
            }
        }
        // The NeRF's contour: rollouts then keep to pushes the arm can make.
        while let Some((c, _)) = contours.try_take() {
            match planar::Contour::try_from(&c.polygon) {
                Ok(contour) => {
                    tracing::info!(
                        "contour: {} points; pushes out of the arm's reach are penalised",
                        contour.len()
                    );
                    controller.mppi.set_contour(Some(&contour));
                }
                Err(e) => tracing::warn!("ignoring /surface/contour: {e}"),
            }
        }
        // Poses first: a goal plans its first push from the first pose heard after it.
        while let Some((p, _)) = poses.try_take() {
            out.extend(controller.on_pose(Pose2::from(&p), model.as_mut(), node.now()));
        }
        while let Some((g, _, check)) = goals.try_take_checked() {
            let now = node.now();
            match check
                .map_err(|e| format!("invalid goal: {e}"))
                .and_then(|()| goal_of(&g))
            {
                Ok(goal) => {
                    tracing::info!(
                        "goal from /goal_pose: ({:.3}, {:.3}, {:.3})",
                        goal.x,
                        goal.y,
                        goal.theta
                    );
                    out.extend(controller.start(
                        goal,
                        EpisodeConfig {
                            max_pushes: 0,
                            position_tolerance_m: 0.0,
                            angle_tolerance_rad: 0.0,
                            max_refusals: 0,
                        },
                        Source::Topic,
                        model.as_mut(),
                        now,
                    ));
                }
                Err(reason) => {
                    tracing::warn!("goal refused: {reason}");
                    let s = ControllerStatus {
                        header: nerfpush_msgs::Header::new(now, "world"),
                        state: ControllerStatus::REFUSED,
                        reason,
                        ..Default::default()
                    };
                    let _ = status.publish(s);
                }
            }
        }
        for req in action.poll() {
            let now = node.now();
            match req {
                ActionRequest::Goal { id, goal } => {
                    let g = Pose2::from(&goal.goal);
                    let limits = EpisodeConfig {
                        max_pushes: goal.max_pushes,
                        position_tolerance_m: goal.position_tolerance_m,
                        angle_tolerance_rad: goal.angle_tolerance_rad,
                        max_refusals: 0,
                    };
                    // A goal that would be refused is accepted and ended at once, aborted with
                    // state REFUSED and the reason in its result (a rejected goal has no result
                    // for the client to read); accepted goals start an episode.
                    if let Err(reason) = check_goal(&g) {
                        tracing::warn!("action goal refused: {reason}");
                        action.accept(&id, now.clone())?;
                        let result = PushToGoalResult {
                            state: ControllerStatus::REFUSED,
                            reason: reason.clone(),
                            ..Default::default()
                        };
                        action.finish(&id, GoalEnd::Aborted, result)?;
                        let s = ControllerStatus {
                            header: nerfpush_msgs::Header::new(now, "world"),
                            goal: goal.goal.clone(),
                            state: ControllerStatus::REFUSED,
                            reason,
                            ..Default::default()
                        };
                        let _ = status.publish(s);
                        continue;
                    }
                    action.accept(&id, now.clone())?;
                    let key = *id.uuid.as_bytes();
                    action_goals.insert(key, id);
                    tracing::info!(
                        "goal from /push_to_goal: ({:.3}, {:.3}, {:.3})",
                        g.x,
                        g.y,
                        g.theta
                    );
                    out.extend(controller.start(
                        g,
                        limits,
                        Source::Action(key),
                        model.as_mut(),
                        now,
                    ));
                }
                ActionRequest::Cancel { id } => {
                    out.extend(controller.cancel(Source::Action(*id.uuid.as_bytes()), now))
                }
            }
        }
        while let Some((r, _)) = results.try_take() {
            out.extend(controller.on_result(&r, model.as_mut(), node.now()));
        }
        drop(model);
        let worked = !out.is_empty();
        for o in out {
            match o {
                Output::Request(r) => requests
                    .publish(r)
                    .map_err(|e| Error::Dds(format!("publishing a request: {e:?}")))?,
                Output::Status(s) => {
                    let _ = status.publish(s);
                    last_status = Instant::now();
                }
                Output::Feedback(Source::Action(k), f) => {
                    if let Some(id) = action_goals.get(&k) {
                        let _ = action.feedback(id, f);
                    }
                }
                Output::Feedback(Source::Topic, _) => {}
                Output::Finished(src, result) => {
                    tracing::info!(
                        "episode ended: {} ({})",
                        ControllerStatus::state_name(result.state),
                        result.reason
                    );
                    if let Source::Action(k) = src {
                        if let Some(id) = action_goals.remove(&k) {
                            let end = match result.state {
                                ControllerStatus::SUCCEEDED => GoalEnd::Succeeded,
                                ControllerStatus::CANCELED => GoalEnd::Canceled,
                                _ => GoalEnd::Aborted,
                            };
                            action.finish(&id, end, result)?;
                        }
                    }
                }
            }
        }
        // The status once a second besides every change.
        if last_status.elapsed() > Duration::from_secs(1) {
            let _ = status.publish(controller.status(node.now()));
            last_status = Instant::now();
        }
        Ok(match worked {
            // What it sent may have been answered already.
            true => Next::Within(Duration::ZERO),
            false => Next::Within(Duration::from_secs(1).saturating_sub(last_status.elapsed())),
        })
    })
}
