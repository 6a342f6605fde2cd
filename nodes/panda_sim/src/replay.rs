//! Recorded pushes carried out again, each from rest (`nerfpush bench replay`): the `/push/result`
//! messages of collection bags give the object's pose before the push and the command; every push
//! starts from a fresh world with the object resting at that pose and the arm at its ready pose.
//! The report lists each push's waypoints and hand yaw as well, so that another simulator
//! (`bench/pybullet_replay.py`) can carry out the very same finger path and the two engines'
//! outcomes can be set side by side.
use crate::push::{self, Outcome, PushParams, PushSpec};
use crate::world::{World, WorldConfig, WorldError};
use graph::bag::BagReader;
use nerfpush_msgs::{cdr, PushResult, RosMessage};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{}: {message}", path.display())]
    Bag { path: PathBuf, message: String },
    #[error(transparent)]
    World(#[from] WorldError),
}

/// The simulator settings a replay may change from the defaults of [`WorldConfig::from_assets`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhysicsOverrides {
    pub solver_substeps: Option<usize>,
    pub pgs_iterations: Option<usize>,
    pub contact_recycling: Option<bool>,
    pub ccd: Option<bool>,
    /// The arm's joint servo gains (N m / rad, N m s / rad).
    pub motor_stiffness: Option<f32>,
    pub motor_damping: Option<f32>,
    /// The physics step (s) and rapier's predictive contact distance (m).
    pub dt_s: Option<f64>,
    pub prediction_distance_m: Option<f64>,
    /// Every collider's friction coefficient.
    pub friction: Option<f32>,
    /// Every push with the finger tip at this height instead of the recorded one (m): how the
    /// push height alone changes the outcomes.
    pub push_z_m: Option<f64>,
}

impl PhysicsOverrides {
    /// `cfg` with every setting given here in place of its own.
    pub fn apply(&self, cfg: &mut WorldConfig) {
        cfg.solver_substeps = self.solver_substeps.unwrap_or(cfg.solver_substeps);
        cfg.pgs_iterations = self.pgs_iterations.unwrap_or(cfg.pgs_iterations);
        cfg.contact_recycling = self.contact_recycling.unwrap_or(cfg.contact_recycling);
        cfg.ccd = self.ccd.unwrap_or(cfg.ccd);
        cfg.motor_stiffness = self.motor_stiffness.unwrap_or(cfg.motor_stiffness);
        cfg.motor_damping = self.motor_damping.unwrap_or(cfg.motor_damping);
        cfg.dt = self.dt_s.unwrap_or(cfg.dt);
        cfg.prediction_distance_m = self
            .prediction_distance_m
            .unwrap_or(cfg.prediction_distance_m);
        cfg.friction = self.friction.unwrap_or(cfg.friction);
    }
}

/// One recorded push and what it did this time.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayedPush {
    pub push_id: u64,
    /// Where the object rested before the push (x, y, theta).
    pub before: [f64; 3],
    /// The push as commanded.
    pub contact: [f64; 2],
    pub direction: f64,
    pub length_m: f64,
    pub push_z_m: f64,
    /// The hand's yaw while it pushes (its tip frame's x axis), and the finger tip's path after
    /// its start: above the pre-contact point, the pre-contact point, the push's end, the back-off
    /// point and above it (world, m).
    pub hand_yaw: f64,
    pub waypoints: [[f64; 3]; 5],
    /// How the object rested once settled, before the push: its tilt from the object frame's
    /// upright (rad) and its centre of mass's height above the table (m).
    pub rest_tilt_rad: f64,
    pub rest_com_z_m: f64,
    /// The outcome the bag recorded and the outcome now.
    pub recorded_outcome: String,
    pub outcome: String,
    pub after: [f64; 3],
    pub recorded_after: [f64; 3],
    pub wall_s: f64,
}

/// A replay's totals.
#[derive(Debug, Clone, Serialize)]
pub struct ReplaySummary {
    pub pushes: usize,
    /// Tipped or rocked while pushed (lifted > 5 mm or tilted > 0.1 rad), as a share of the pushes.
    pub tipped: usize,
    pub tipped_rate: f64,
    pub squeezed: usize,
    pub no_contact: usize,
    pub refused: usize,
    /// The same outcome as the bag recorded (a check that the replay reproduces the collection).
    pub same_outcome_as_recorded: usize,
    pub wall_s: f64,
    pub solver_substeps: usize,
    pub pgs_iterations: usize,
    pub contact_recycling: bool,
    pub ccd: bool,
    pub motor_stiffness: f32,
    pub motor_damping: f32,
    pub dt_s: f64,
    pub prediction_distance_m: f64,
    pub friction: f32,
}

#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    pub engine: String,
    pub object: String,
    pub summary: ReplaySummary,
    pub pushes: Vec<ReplayedPush>,
}

/// The carried-out pushes (`/push/result` with outcome other than refused) of the bags at or
/// under `path`, in bag order then recording order.
pub fn recorded_pushes(path: &Path) -> Result<Vec<PushResult>, ReplayError> {
    let bags = graph::bag::bags_under(path);
    let err = |p: &Path, message: String| ReplayError::Bag {
        path: p.to_path_buf(),
        message,
    };
    if bags.is_empty() {
        return Err(err(
            path,
            "holds no bag (no metadata.yaml and no .mcap)".into(),
        ));
    }
    let mut out = Vec::new();
    for bag in &bags {
        let reader = BagReader::open(bag).map_err(|e| err(bag, e.to_string()))?;
        let Some(ch) = reader
            .channels()
            .find(|c| c.topic == "/push/result" && c.type_name == PushResult::TYPE_NAME)
            .map(|c| c.id)
        else {
            return Err(err(bag, "has no /push/result: not a bag of pushes".into()));
        };
        for m in reader.messages().filter(|m| m.channel_id == ch) {
            let r: PushResult = cdr::from_cdr(m.data)
                .map_err(|e| err(bag, format!("a /push/result does not decode: {e}")))?;
            if r.outcome != PushResult::OUTCOME_REFUSED {
                out.push(r);
            }
        }
    }
    Ok(out)
}

/// The first `limit` carried-out pushes of the bags under `bags`, each replayed from rest on
/// `object` with the simulator settings `physics`.
pub fn replay(
    data: &Path,
    object: &str,
    bags: &Path,
    limit: usize,
    physics: PhysicsOverrides,
) -> Result<Replay, ReplayError> {
    let mut cfg = WorldConfig::from_assets(data, object)?;
    physics.apply(&mut cfg);
    let template = World::new(&cfg)?;
    let params = PushParams::default();
    let t_all = Instant::now();
    let mut pushes = Vec::new();
    for r in recorded_pushes(bags)?.into_iter().take(limit) {
        let c = &r.command;
        let spec = PushSpec {
            contact: [c.contact_point.x, c.contact_point.y],
            direction: c.direction,
            length: c.length_m,
            push_z: physics.push_z_m.unwrap_or(c.contact_point.z),
            descent_offset: c.descent_offset_m,
        };
        let before = &r.pose_before;
        let mut world = template.clone();
        world.reset_object(before.x, before.y, before.theta);
        let t0 = Instant::now();
        let rested = push::settle(&mut world, push::MAX_SETTLE_S, &mut |_| {});
        let waypoints = push::check(&world, &spec, &params).unwrap_or([[f64::NAN; 3]; 5]);
        let (rest_tilt_rad, rest_com_z_m) = (world.object_tilt(), world.object_pose().0[2]);
        let report = if rested {
            push::execute(&mut world, &spec, &params, &mut |_| {})
        } else {
            push::PushReport::refused(world.object_pose2d(), "did not come to rest".into())
        };
        pushes.push(ReplayedPush {
            push_id: r.push_id,
            before: [before.x, before.y, before.theta],
            contact: spec.contact,
            direction: spec.direction,
            length_m: spec.length,
            push_z_m: spec.push_z,
            hand_yaw: push::hand_yaw(spec.direction, spec.contact),
            waypoints,
            rest_tilt_rad,
            rest_com_z_m,
            recorded_outcome: PushResult::outcome_name(r.outcome).to_string(),
            outcome: report.outcome.name().to_string(),
            after: [report.after.x, report.after.y, report.after.theta],
            recorded_after: [r.pose_after.x, r.pose_after.y, r.pose_after.theta],
            wall_s: t0.elapsed().as_secs_f64(),
        });
    }
    let count = |o: Outcome| pushes.iter().filter(|p| p.outcome == o.name()).count();
    let tipped = count(Outcome::Tilted);
    let summary = ReplaySummary {
        pushes: pushes.len(),
        tipped,
        tipped_rate: tipped as f64 / pushes.len().max(1) as f64,
        squeezed: count(Outcome::Squeezed),
        no_contact: count(Outcome::NoContact),
        refused: count(Outcome::Refused),
        same_outcome_as_recorded: pushes
            .iter()
            .filter(|p| p.outcome == p.recorded_outcome)
            .count(),
        wall_s: t_all.elapsed().as_secs_f64(),
        solver_substeps: cfg.solver_substeps,
        pgs_iterations: cfg.pgs_iterations,
        contact_recycling: cfg.contact_recycling,
        ccd: cfg.ccd,
        motor_stiffness: cfg.motor_stiffness,
        motor_damping: cfg.motor_damping,
        dt_s: cfg.dt,
        prediction_distance_m: cfg.prediction_distance_m,
        friction: cfg.friction,
    };
    Ok(Replay {
        engine: "rapier3d".into(),
        object: object.into(),
        summary,
        pushes,
    })
}
