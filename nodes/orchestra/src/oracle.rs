//! The oracle planner of `nerfpush eval --planner oracle`: a diagnostic that says what success the
//! physics, the grounding and the tolerances allow with a perfect one-step model.
//!
//! An oracle episode has the learned planner's rules (mppi's `EpisodeConfig`: the tolerances, the
//! budget, refusals in a row, off the table) and acts through the same grounding and the same
//! simulator: each candidate action (phi, theta, l) is grounded as action_sampler grounds a
//! request (`action_sampler::plan` on the NeRF's contour and slices, with the launch's
//! action_sampler arguments), turned into a push as panda_sim turns a command into one
//! (`panda_sim::node::spec_of`), and carried out in a copy of the world (the headless lockstep
//! world panda_sim runs, as the soak checks it: reset by a restart and a settle, settled before
//! every push). The candidate whose copy ends nearest the goal by the SE(2) cost (the report's
//! loss, r_g from the NeRF contour) is kept: its copy becomes the world. The only privileged
//! thing is that copy of the simulator's state; the candidates are drawn from a generator seeded
//! by (seed, object, trial) and tried side by side (rayon), the first of the lowest cost kept, so a
//! trial gives the same pushes on every run, in every job and on any number of cores.
use crate::eval_report::{seed_of, Failure, PoseJson, PushRecord, Trial};
use crate::{Error, Result};
use action_sampler::{plan, Overhang, PlanParams};
use mppi::episode::EpisodeConfig;
use nerfpush_msgs::{ControllerStatus, Time};
use panda_sim::push::{self, Outcome, PushParams, PushReport};
use panda_sim::world::{World, WorldConfig};
use planar::{Contour, Pose2};
use rand::SeedableRng;
use rayon::prelude::*;
use std::time::Instant;

/// Candidate actions tried before each push, unless told otherwise.
pub const DEFAULT_CANDIDATES: usize = 64;

/// What the oracle grounds its candidates on: the NeRF's contour at push height and its slices
/// above, as action_sampler has them, and its planning settings.
pub struct Surface {
    pub contour: Contour,
    pub overhang: Overhang,
    pub plan: PlanParams,
    /// The SE(2) cost's r_g, from the contour's extents (as mppi takes it).
    pub r_g: f64,
}

impl Surface {
    /// The surface action_sampler, started with `argv` (its own arguments, without ROS ones),
    /// grounds requests on, answered from the NeRF at `nerf_model` in process.
    pub fn from_nerf(nerf_model: &std::path::Path, argv: &[String]) -> Result<Surface> {
        use clap::Parser;
        let args = action_sampler::cli::Args::try_parse_from(argv).map_err(|cause| Error::Cli {
            what: format!("action_sampler's arguments {argv:?}"),
            cause,
        })?;
        let (nerf, _) =
            nerf::Nerf::load(nerf_model, &candle_core::Device::Cpu).map_err(|cause| {
                Error::NerfModel {
                    path: nerf_model.to_path_buf(),
                    cause: Box::new(cause),
                }
            })?;
        let (contour, overhang) = action_sampler::cli::fetch_surface(
            |req| Ok(surface_server::node::answer(&nerf, &req, Time::default())),
            &args,
        )?;
        let plan = args.sampler_config().plan;
        let r_g = contour.radius_of_gyration();
        Ok(Surface {
            contour,
            overhang,
            plan,
            r_g,
        })
    }
}

/// One candidate, grounded and tried.
struct Tried {
    record: PushRecord,
    report: PushReport,
    world: World,
    cost: f64,
}

/// Grounds `action` at `pose` as action_sampler would and carries it out in a copy of `world`
/// as panda_sim would; `Err` with the reason where either refuses it.
fn try_push(
    world: &World,
    surface: &Surface,
    action: &planar::PushAction,
    pose: &Pose2,
    goal: &Pose2,
) -> Result<Tried, String> {
    let planned = plan(
        action,
        pose,
        &surface.contour,
        Some(&surface.overhang),
        &surface.plan,
    )?;
    let cmd =
        action_sampler::plan::command(0, "oracle", 0, action, pose, &planned, Time::default());
    let spec = panda_sim::node::spec_of(&cmd, world.object_push_z());
    let mut copy = world.clone();
    let report = push::execute(&mut copy, &spec, &PushParams::default(), &mut |_| {});
    if report.outcome == Outcome::Refused {
        return Err(report.reason);
    }
    // Off the table ends the episode: never the best.
    let cost = if report.outcome == Outcome::OffTable {
        f64::INFINITY
    } else {
        mppi::controller::cost(&report.after, goal, surface.r_g)
    };
    // Recorded as the eval records the graph's pushes: from the PushResult panda_sim would send.
    let record = PushRecord::from(&panda_sim::node::result_of(&copy, cmd, &report, 0.0));
    Ok(Tried {
        record,
        report,
        world: copy,
        cost,
    })
}

/// One oracle episode from `start` to `goal`, `candidates` actions tried before each push.
/// `world` is any world of the object (it is restarted at `start`).
#[allow(clippy::too_many_arguments)]
pub fn trial(
    world: &mut World,
    cfg: &WorldConfig,
    surface: &Surface,
    candidates: usize,
    seed: u64,
    object: &str,
    k: usize,
    start: Pose2,
    goal: Pose2,
    max_pushes: u32,
) -> Result<Trial> {
    let t0 = Instant::now();
    let episode = EpisodeConfig {
        max_pushes,
        ..EpisodeConfig::default()
    };
    // As panda_sim resets: the world built anew at the start, then settled.
    world.restart(cfg, start.x, start.y, start.theta)?;
    push::settle(world, push::MAX_SETTLE_S, &mut |_| {});
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed_of(&[
        &seed.to_le_bytes(),
        object.as_bytes(),
        &(k as u64).to_le_bytes(),
        b"oracle",
    ]));
    let (mut pushes, mut refusals) = (0u32, 0u32);
    let mut log: Vec<PushRecord> = Vec::new();
    let (state, reason) = loop {
        let pose = world.object_pose2d();
        // The episode ends where the mppi node's would.
        if let Some(end) = episode.verdict(&pose, &goal, pushes, refusals) {
            break end;
        }
        // panda_sim settles the world before every push; a settled world stays as it is.
        push::settle(world, push::MAX_SETTLE_S, &mut |_| {});
        let actions: Vec<planar::PushAction> = (0..candidates)
            .map(|_| action_sampler::explore::random_action(&mut rng))
            .collect();
        // The candidates side by side (each in a copy of its own); the best is the first of the
        // lowest cost in candidate order, whatever thread tried it, and is tried again here for
        // its world (the same bits: a push from the same state ends in the same state).
        let costs: Vec<Result<f64, String>> = actions
            .par_iter()
            .map(|a| try_push(world, surface, a, &pose, &goal).map(|t| t.cost))
            .collect();
        let lowest = costs
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_ref().ok().map(|c| (i, *c)))
            .min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        let best = match lowest {
            Some((i, _)) => Some(try_push(world, surface, &actions[i], &pose, &goal).map_err(
                |e| Error::Refused(format!("candidate {i} was refused when tried again: {e}")),
            )?),
            None => None,
        };
        let last_refusal = match costs
            .iter()
            .enumerate()
            .rev()
            .find_map(|(i, c)| c.as_ref().err().map(|e| (i, e.clone())))
        {
            Some((i, why)) => (actions[i], why),
            None => (actions.first().copied().unwrap_or_default(), String::new()),
        };
        match best {
            None => {
                refusals += 1;
                // Logged as the last candidate refused, with its reason.
                let (a, why) = &last_refusal;
                log.push(PushRecord {
                    action: [a.phi, a.theta, a.length_fraction],
                    outcome: "refused".into(),
                    contact: false,
                    contact_point: [0.0; 3],
                    direction: 0.0,
                    length_m: 0.0,
                    pose_before: pose.into(),
                    pose_after: pose.into(),
                    reason: format!("all {candidates} candidates were refused (the last: {why})"),
                });
            }
            Some(t) => {
                refusals = 0;
                pushes += 1;
                *world = t.world;
                log.push(t.record);
                if t.report.outcome == Outcome::OffTable {
                    break (
                        ControllerStatus::FAILED,
                        "the object left the table".to_string(),
                    );
                }
            }
        }
    };
    let final_pose = world.object_pose2d();
    let pos_err = final_pose.distance(&goal);
    let failure = Failure::classify(state, &reason, &log, pos_err);
    Ok(Trial {
        trial: k,
        start: start.into(),
        goal: goal.into(),
        state: ControllerStatus::state_name(state).to_string(),
        reason,
        success: state == ControllerStatus::SUCCEEDED,
        failure,
        pushes,
        final_pose: PoseJson::from(final_pose),
        final_pos_err_m: pos_err,
        final_ang_err_rad: planar::wrap_angle(final_pose.theta - goal.theta).abs(),
        push_log: log,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}
