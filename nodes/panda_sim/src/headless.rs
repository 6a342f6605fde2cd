//! The world without DDS (`nerfpush sim push|snapshot`, `nerfpush bench sim`): one push from a
//! world at rest, as the node's pushes start, a picture of the scene, and the simulator's speed.
use crate::push::{self, PushParams, PushReport, PushSpec};
use crate::snapshot::{self, Overlay};
use crate::world::{World, WorldConfig, WorldError};
use planar::{PlacementError, Pose2};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum HeadlessError {
    #[error("--start {0}")]
    Start(#[from] PlacementError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("the world did not come to rest within {0} s of the reset")]
    Unsettled(f64),
    #[error("{0}")]
    Picture(String),
}

/// The world of `object` (from the assets in `data`) with the object at rest at `start`.
fn world_at(data: &Path, object: &str, start: Pose2) -> Result<World, HeadlessError> {
    planar::check_placement(&start)?;
    let cfg = WorldConfig::from_assets(data, object)?;
    let mut world = World::new(&cfg)?;
    world.reset_object(start.x, start.y, start.theta);
    Ok(world)
}

/// One push, as `nerfpush sim push` reports it.
#[derive(Debug, Clone)]
pub struct HeadlessPush {
    pub report: PushReport,
    /// The finger tip's (x, y), every step, when asked for.
    pub tip_path: Vec<[f64; 2]>,
    pub wall_s: f64,
}

/// `spec` on `object` resting at `start` (`spec.push_z` NaN: the object's push height): the world
/// settles first, as the panda_sim node's pushes do, so the two give the same poses for the same
/// start and command. With `png`, the scene after the push, the object's start outlined and the
/// finger tip's path drawn.
pub fn push_from_rest(
    data: &Path,
    object: &str,
    start: Pose2,
    mut spec: PushSpec,
    png: Option<&Path>,
) -> Result<HeadlessPush, HeadlessError> {
    let mut world = world_at(data, object, start)?;
    if spec.push_z.is_nan() {
        spec.push_z = world.object_push_z();
    }
    if !push::settle(&mut world, push::MAX_SETTLE_S, &mut |_| {}) {
        return Err(HeadlessError::Unsettled(push::MAX_SETTLE_S));
    }
    let mut tip_path = Vec::new();
    let record = png.is_some();
    let t0 = Instant::now();
    let report = push::execute(&mut world, &spec, &PushParams::default(), &mut |w| {
        if record {
            let t = w.tip_position();
            tip_path.push([t[0], t[1]]);
        }
    });
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some(png) = png {
        let overlay = Overlay {
            object_before: Some(report.before),
            tip_path: tip_path.clone(),
        };
        snapshot::write_png(&world, &overlay, png).map_err(HeadlessError::Picture)?;
    }
    Ok(HeadlessPush {
        report,
        tip_path,
        wall_s,
    })
}

/// The scene from above, `object` resting at `start` (60 steps) and the arm at its ready pose.
pub fn picture(data: &Path, object: &str, start: Pose2, png: &Path) -> Result<(), HeadlessError> {
    let mut world = world_at(data, object, start)?;
    for _ in 0..60 {
        world.step();
    }
    snapshot::write_png(&world, &Overlay::default(), png).map_err(HeadlessError::Picture)
}

/// `nerfpush bench sim`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct SimBench {
    /// Steps per second with every body awake (the figure to compare with PyBullet's).
    pub steps_per_s: f64,
    /// Steps per second once the resting bodies sleep.
    pub steps_per_s_asleep: f64,
    /// The standard 5 cm cube push: its wall time (median of 5), simulated time, and so its
    /// real-time factor.
    pub push_wall_s: f64,
    pub real_time_factor: f64,
    pub push_sim_s: f64,
    pub push_moved_m: f64,
    pub push_tracking_error_m: f64,
    pub dt_s: f32,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Steps per second over `n` steps, the median of `runs` runs.
fn steps_per_s(world: &mut World, n: usize, runs: usize) -> f64 {
    median(
        (0..runs)
            .map(|_| {
                let t0 = Instant::now();
                for _ in 0..n {
                    world.step();
                }
                n as f64 / t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Stepping with the arm holding still (medians of 5 runs of 5000 steps), and the standard 5 cm
/// cube push (median of 5), on one thread.
pub fn bench(data: &Path) -> Result<SimBench, HeadlessError> {
    let cube = || -> Result<World, HeadlessError> {
        Ok(World::new(&WorldConfig::from_assets(data, "cube")?)?)
    };
    let mut world = cube()?;
    for _ in 0..200 {
        world.step();
    }
    let steps_per_s_asleep = steps_per_s(&mut world, 5000, 5);
    // Resting bodies go to sleep in rapier; the awake figure keeps every body simulated, as a
    // scene that is about to move is.
    world.never_sleep();
    let steps_per_s_awake = steps_per_s(&mut world, 5000, 5);
    let mut walls = Vec::new();
    let mut last = None;
    for _ in 0..5 {
        let mut w = cube()?;
        let spec = PushSpec {
            contact: [0.45, 0.0],
            direction: 0.0,
            length: 0.05,
            push_z: 0.05,
            descent_offset: 0.0,
        };
        let t = Instant::now();
        let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        walls.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    let r = last.expect("five pushes ran");
    let push_wall_s = median(walls);
    Ok(SimBench {
        steps_per_s: steps_per_s_awake,
        steps_per_s_asleep,
        push_wall_s,
        real_time_factor: r.sim_duration_s / push_wall_s,
        push_sim_s: r.sim_duration_s,
        push_moved_m: r.after.x - r.before.x,
        push_tracking_error_m: r.max_tracking_error_m,
        dt_s: world.dt() as f32,
    })
}
