//! `nerfpush sim push` and `nerfpush bench sim`: the panda_sim world headless, without DDS.
use anyhow::Result;
use clap::{Args, Subcommand};
use panda_sim::headless;
use panda_sim::push::PushSpec;
use planar::Pose2;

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

fn pose_json(p: Pose2) -> serde_json::Value {
    serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta})
}

pub fn run(command: SimCommand) -> Result<()> {
    let data = assets::data_dir();
    match command {
        SimCommand::Push(a) => {
            let spec = PushSpec {
                contact: a.contact,
                direction: a.direction,
                length: a.length,
                push_z: a.z.unwrap_or(f64::NAN),
                descent_offset: a.descent_offset,
            };
            let start = Pose2::from_array(a.start);
            let p = headless::push_from_rest(&data, &a.object, start, spec, a.png.as_deref())?;
            let r = &p.report;
            if a.json {
                let out = serde_json::json!({
                    "object": a.object,
                    "before": pose_json(r.before),
                    "after": pose_json(r.after),
                    "outcome": r.outcome.name(),
                    "reason": r.reason,
                    "contact": r.contact,
                    "squeezed": r.squeezed,
                    "pushed_length_m": r.pushed_length_m,
                    "sim_duration_s": r.sim_duration_s,
                    "max_tracking_error_m": r.max_tracking_error_m,
                    "wall_s": p.wall_s,
                });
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
                    r.outcome.name(),
                    if r.reason.is_empty() { String::new() } else { format!(" ({})", r.reason) },
                    r.sim_duration_s,
                    p.wall_s
                );
            }
            Ok(())
        }
        SimCommand::Snapshot(a) => {
            headless::picture(&data, &a.object, Pose2::from_array(a.start), &a.png)?;
            println!("{}", a.png.display());
            Ok(())
        }
    }
}

/// `bench sim`: stepping with the arm holding still, and the standard 5 cm cube push.
pub fn bench(json: bool) -> Result<()> {
    let b = headless::bench(&assets::data_dir())?;
    if json {
        println!("{}", serde_json::to_string(&b)?);
    } else {
        println!(
            "holding still: {:.0} steps/s ({:.0} once the bodies sleep); 5 cm cube push: {:.3} s wall for {:.2} s simulated ({:.1}x real time), moved {:.4} m",
            b.steps_per_s, b.steps_per_s_asleep, b.push_wall_s, b.push_sim_s, b.real_time_factor, b.push_moved_m
        );
    }
    Ok(())
}

pub fn replay(
    object: &str,
    bags: &std::path::Path,
    limit: usize,
    physics: panda_sim::replay::PhysicsOverrides,
    json: bool,
) -> Result<()> {
    let r = panda_sim::replay::replay(&assets::data_dir(), object, bags, limit, physics)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        let s = &r.summary;
        println!(
            "{object}: {} pushes replayed from rest in {:.1} s ({} substep(s), {} PGS iterations, contact recycling {}, CCD {}): tipped {} ({:.1} %), squeezed {}, no contact {}, refused {}; same outcome as recorded {}",
            s.pushes, s.wall_s, s.solver_substeps, s.pgs_iterations, s.contact_recycling, s.ccd, s.tipped, 100.0 * s.tipped_rate,
            s.squeezed, s.no_contact, s.refused, s.same_outcome_as_recorded
        );
    }
    Ok(())
}
