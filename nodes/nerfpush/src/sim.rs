//! `nerfpush sim push` and `nerfpush bench sim`: the panda_sim world headless, without DDS.
use anyhow::Result;
use clap::{Args, Subcommand};
use panda_sim::push::{self, PushParams, PushReport, PushSpec};
use panda_sim::snapshot;
use panda_sim::world::{World, WorldConfig};
use std::time::Instant;

#[derive(Subcommand, Debug)]
pub enum SimCommand {
    /// Run one push headless and print the poses before and after.
    Push(PushArgs),
    /// Draw the scene from above (the object resting at --start, the arm at its ready pose).
    Snapshot(SnapshotArgs),
}

#[derive(Args, Debug)]
pub struct SnapshotArgs {
    #[arg(long, default_value = "cube")]
    pub object: String,
    /// Object pose x,y,theta (m, m, rad).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true, default_value = "0.5,0,0")]
    pub start: [f64; 3],
    /// The PNG to write.
    #[arg(long)]
    pub png: std::path::PathBuf,
}

#[derive(Args, Debug)]
pub struct PushArgs {
    #[arg(long, default_value = "cube")]
    pub object: String,
    /// Object start pose x,y,theta (m, m, rad).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true, default_value = "0.5,0,0")]
    pub start: [f64; 3],
    /// Contact point x,y on the object's surface (world, m).
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub contact: [f64; 2],
    /// Push direction (world, rad).
    #[arg(long, allow_hyphen_values = true)]
    pub direction: f64,
    /// Push length (m).
    #[arg(long)]
    pub length: f64,
    /// Finger-tip height (world, m); the object's push_z_m by default.
    #[arg(long)]
    pub z: Option<f64>,
    /// How far behind the contact the finger comes down (m); 0: the pusher's reach and the
    /// standoff.
    #[arg(long, default_value_t = 0.0)]
    pub descent_offset: f64,
    /// Also draw the scene from above after the push: the object where it ended (filled) and
    /// where it began (outline), the arm, and the finger tip's path.
    #[arg(long)]
    pub png: Option<std::path::PathBuf>,
    #[arg(long)]
    pub json: bool,
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    planar::parse_numbers::<3>(s)
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    planar::parse_numbers::<2>(s)
}

pub fn load_world(object: &str) -> Result<World> {
    let data = assets::data_dir();
    let cfg = WorldConfig::from_assets(&data, object)?;
    Ok(World::new(&cfg)?)
}

fn pose_json(p: planar::Pose2) -> serde_json::Value {
    serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta})
}

fn outcome_name(r: &PushReport) -> &'static str {
    r.outcome.name()
}

pub fn run(command: SimCommand) -> Result<()> {
    match command {
        SimCommand::Push(a) => {
            planar::check_placement(&planar::Pose2::from_array(a.start))
                .map_err(|e| anyhow::anyhow!("--start {e}"))?;
            let mut world = load_world(&a.object)?;
            let push_z = a.z.unwrap_or(world.object_push_z());
            world.reset_object(a.start[0], a.start[1], a.start[2]);
            // The push starts from a world at rest, as the panda_sim node's pushes do: the
            // two give the same poses for the same start and command.
            if !push::settle(&mut world, push::MAX_SETTLE_S, &mut |_| {}) {
                anyhow::bail!(
                    "the world did not come to rest within {} s of the reset",
                    push::MAX_SETTLE_S
                );
            }
            let spec = PushSpec {
                contact: a.contact,
                direction: a.direction,
                length: a.length,
                push_z,
                descent_offset: a.descent_offset,
            };
            let mut tip_path = Vec::new();
            let record = a.png.is_some();
            let t0 = Instant::now();
            let r = push::execute(&mut world, &spec, &PushParams::default(), &mut |w| {
                if record {
                    let t = w.tip_position();
                    tip_path.push([t[0], t[1]]);
                }
            });
            let wall = t0.elapsed().as_secs_f64();
            if let Some(png) = &a.png {
                let overlay = snapshot::Overlay {
                    object_before: Some(r.before),
                    tip_path,
                };
                snapshot::write_png(&world, &overlay, png).map_err(anyhow::Error::msg)?;
            }
            let out = serde_json::json!({
                "object": a.object,
                "before": pose_json(r.before),
                "after": pose_json(r.after),
                "outcome": outcome_name(&r),
                "reason": r.reason,
                "contact": r.contact,
                "squeezed": r.squeezed,
                "pushed_length_m": r.pushed_length_m,
                "sim_duration_s": r.sim_duration_s,
                "max_tracking_error_m": r.max_tracking_error_m,
                "wall_s": wall,
            });
            if a.json {
                println!("{out}");
            } else {
                println!(
                    "{}: ({:.4}, {:.4}, {:.4}) -> ({:.4}, {:.4}, {:.4}); {}{}; {:.2} s simulated in {:.3} s",
                    a.object,
                    r.before.x,
                    r.before.y,
                    r.before.theta,
                    r.after.x,
                    r.after.y,
                    r.after.theta,
                    outcome_name(&r),
                    if r.reason.is_empty() { String::new() } else { format!(" ({})", r.reason) },
                    r.sim_duration_s,
                    wall
                );
            }
            Ok(())
        }
        SimCommand::Snapshot(a) => {
            planar::check_placement(&planar::Pose2::from_array(a.start))
                .map_err(|e| anyhow::anyhow!("--start {e}"))?;
            let mut world = load_world(&a.object)?;
            world.reset_object(a.start[0], a.start[1], a.start[2]);
            for _ in 0..60 {
                world.step();
            }
            snapshot::write_png(&world, &snapshot::Overlay::default(), &a.png)
                .map_err(anyhow::Error::msg)?;
            println!("{}", a.png.display());
            Ok(())
        }
    }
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

/// `bench sim`: stepping with the arm holding still (medians of 5 runs of 5000 steps), and the
/// standard 5 cm cube push (median of 5), on one thread.
pub fn bench(json: bool) -> Result<()> {
    let mut world = load_world("cube")?;
    for _ in 0..200 {
        world.step();
    }
    let steps_per_s_asleep = steps_per_s(&mut world, 5000, 5);
    // Resting bodies go to sleep in rapier; the awake figure keeps every body simulated, as a
    // scene that is about to move is. That is the figure to compare with PyBullet's.
    world.never_sleep();
    let steps_per_s_awake = steps_per_s(&mut world, 5000, 5);
    let mut walls = Vec::new();
    let mut last = None;
    for _ in 0..5 {
        let mut w = load_world("cube")?;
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
    let r = last.unwrap();
    let push_wall_s = median(walls);
    let rtf = r.sim_duration_s / push_wall_s;
    if json {
        println!(
            "{}",
            serde_json::json!({"steps_per_s": steps_per_s_awake, "steps_per_s_asleep": steps_per_s_asleep, "push_wall_s": push_wall_s, "real_time_factor": rtf,
                "push_sim_s": r.sim_duration_s, "push_moved_m": r.after.x - r.before.x, "push_tracking_error_m": r.max_tracking_error_m,
                "dt_s": world.dt() as f32})
        );
    } else {
        println!(
            "holding still: {steps_per_s_awake:.0} steps/s ({steps_per_s_asleep:.0} once the bodies sleep); 5 cm cube push: {push_wall_s:.3} s wall for {:.2} s simulated ({rtf:.1}x real time), moved {:.4} m",
            r.sim_duration_s,
            r.after.x - r.before.x
        );
    }
    Ok(())
}
