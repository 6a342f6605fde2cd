//! One quasi-static push: above a pre-contact point behind the contact, down to push height,
//! along the push direction for the push length, back off a little, and up; with the checks that make a push
//! refused, squeezed (the hand came down on the object), tipped while pushed, contact-free or off
//! the table.
use crate::world::World;
use nalgebra::Point3;
use nerfpush_msgs::PushResult;
use planar::{Pose2, Workspace, CONTACT_WORKSPACE, TABLE};

/// A push in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushSpec {
    /// Contact point on the object's surface (x, y), m.
    pub contact: [f64; 2],
    /// Push direction, rad.
    pub direction: f64,
    /// Push length past the contact point, m.
    pub length: f64,
    /// Finger-tip height while pushing, m.
    pub push_z: f64,
    /// How far behind the contact, along the push, the finger tip comes down, m; 0 for the
    /// pusher's reach and the standoff (a planner sets it where that would put the finger on
    /// the object).
    pub descent_offset: f64,
}

#[derive(Debug, Clone)]
pub struct PushParams {
    /// Gap between the finger's front and the contact point where the finger comes down.
    pub standoff_m: f64,
    /// Height above push_z from which the finger comes down and to which it retracts.
    pub clearance_m: f64,
    /// Between pushes the finger travels at least this far above the object's top, so that it
    /// never sweeps across the object on its way to the next contact.
    pub travel_clearance_m: f64,
    /// How far the finger backs away from the object at push height before it rises.
    pub back_off_m: f64,
    pub travel_speed_m_s: f64,
    pub descent_speed_m_s: f64,
    pub push_speed_m_s: f64,
    /// How fast the hand turns to the push's yaw while it travels (rad/s).
    pub turn_speed_rad_s: f64,
    /// Time to let the object come to rest after retracting.
    pub settle_s: f64,
    /// The simulator's own limit on a push's length; the action space's pushes are at most
    /// `planar::MAX_PUSH_LENGTH_M`.
    pub max_length_m: f64,
    /// Contact points must lie within this box.
    pub workspace: Workspace,
    /// The farthest behind the contact a command may have the finger come down.
    pub max_descent_offset_m: f64,
}

impl Default for PushParams {
    fn default() -> Self {
        PushParams {
            standoff_m: 0.02,
            clearance_m: 0.06,
            travel_clearance_m: 0.03,
            back_off_m: 0.02,
            travel_speed_m_s: 0.5,
            descent_speed_m_s: 0.2,
            push_speed_m_s: 0.1,
            turn_speed_rad_s: 2.0,
            settle_s: 0.25,
            max_length_m: 0.2,
            workspace: CONTACT_WORKSPACE,
            max_descent_offset_m: 0.25,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Ok,
    NoContact,
    Squeezed,
    Tilted,
    Refused,
    OffTable,
}

impl Outcome {
    /// The `PushResult.outcome` constant of this outcome.
    pub fn code(self) -> u8 {
        match self {
            Outcome::Ok => PushResult::OUTCOME_OK,
            Outcome::NoContact => PushResult::OUTCOME_NO_CONTACT,
            Outcome::Squeezed => PushResult::OUTCOME_SQUEEZED,
            Outcome::Tilted => PushResult::OUTCOME_TILTED,
            Outcome::Refused => PushResult::OUTCOME_REFUSED,
            Outcome::OffTable => PushResult::OUTCOME_OFF_TABLE,
        }
    }

    /// Its name, as `sim push --json` and `PushResult::outcome_name` give it.
    pub fn name(self) -> &'static str {
        PushResult::outcome_name(self.code())
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PushReport {
    pub before: Pose2,
    pub after: Pose2,
    /// How far the finger travelled past the contact point.
    pub pushed_length_m: f64,
    pub contact: bool,
    pub squeezed: bool,
    pub outcome: Outcome,
    pub reason: String,
    pub sim_duration_s: f64,
    /// Largest distance between commanded and simulated finger tip while pushing, m.
    pub max_tracking_error_m: f64,
}

impl PushReport {
    /// A push that was not carried out: the object stays at `pose`.
    pub fn refused(pose: Pose2, reason: String) -> PushReport {
        PushReport {
            before: pose,
            after: pose,
            pushed_length_m: 0.0,
            contact: false,
            squeezed: false,
            outcome: Outcome::Refused,
            reason,
            sim_duration_s: 0.0,
            max_tracking_error_m: 0.0,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Rise,
    Travel,
    Descend,
    Push,
    Retract,
}

/// The yaw the hand is held at for a push along `direction` at `contact`: the direction itself
/// or a half turn from it (the hand pushes alike with either side), whichever keeps joint 7 near
/// the middle of its range. With the tip pointing down, joint 7 sits mid-range when the hand's
/// yaw is about the base joint's angle plus a quarter turn of joint 7's offset at the ready
/// pose (pi/4); joint 7's range, 5.8 rad, is short of a full turn, so pushes towards the base
/// were out of reach with one side and not the other.
pub fn hand_yaw(direction: f64, contact: [f64; 2]) -> f64 {
    let reference = contact[1].atan2(contact[0]) + std::f64::consts::FRAC_PI_4;
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let flipped = wrap(direction + std::f64::consts::PI);
    if wrap(direction - reference).abs() <= wrap(flipped - reference).abs() {
        wrap(direction)
    } else {
        flipped
    }
}

/// The height the finger travels at between pushes.
pub fn travel_z(world: &World, spec: &PushSpec, params: &PushParams) -> f64 {
    (spec.push_z + params.clearance_m).max(world.object_height() + params.travel_clearance_m)
}

/// Checks a push without moving anything: numbers, workspace, length, reachability. Returns the
/// waypoints after the finger's start: above the pre-contact point at travel height, the
/// pre-contact point, the end of the push, the back-off point, and above it at travel height.
pub fn check(world: &World, spec: &PushSpec, params: &PushParams) -> Result<[[f64; 3]; 5], String> {
    let nums = [
        spec.contact[0],
        spec.contact[1],
        spec.direction,
        spec.length,
        spec.push_z,
        spec.descent_offset,
    ];
    if nums.iter().any(|v| !v.is_finite()) {
        return Err(format!("invalid numbers in the push: contact ({}, {}), direction {}, length {}, push_z {}, descent offset {}", nums[0], nums[1], nums[2], nums[3], nums[4], nums[5]));
    }
    if !(0.0..=params.max_descent_offset_m).contains(&spec.descent_offset) {
        return Err(format!(
            "descent offset {} m is outside [0, {}]",
            spec.descent_offset, params.max_descent_offset_m
        ));
    }
    let [x0, x1, y0, y1] = params.workspace.bounds();
    if !params.workspace.contains(spec.contact[0], spec.contact[1]) {
        return Err(format!(
            "contact ({:.3}, {:.3}) is outside the workspace x [{x0}, {x1}], y [{y0}, {y1}]",
            spec.contact[0], spec.contact[1]
        ));
    }
    if !(0.0..=params.max_length_m).contains(&spec.length) {
        return Err(format!(
            "push length {} m is outside [0, {}]",
            spec.length, params.max_length_m
        ));
    }
    if !(0.003..=0.3).contains(&spec.push_z) {
        return Err(format!(
            "push height {} m is outside [0.003, 0.3]",
            spec.push_z
        ));
    }
    // The finger's front touches the contact point when the tip is `reach` behind it; the push
    // then carries the object `length` further.
    let (dx, dy) = (spec.direction.cos(), spec.direction.sin());
    let reach = world.pusher_reach_at(spec.push_z);
    if spec.descent_offset > 0.0 && spec.descent_offset < reach {
        return Err(format!("descent offset {:.4} m is less than the pusher's reach, {reach:.4} m: the finger would come down on the contact", spec.descent_offset));
    }
    let back = if spec.descent_offset > 0.0 {
        spec.descent_offset
    } else {
        reach + params.standoff_m
    };
    let pre = [
        spec.contact[0] - dx * back,
        spec.contact[1] - dy * back,
        spec.push_z,
    ];
    let travel = travel_z(world, spec, params);
    let above = [pre[0], pre[1], travel];
    let ahead = spec.length - reach;
    let end = [
        spec.contact[0] + dx * ahead,
        spec.contact[1] + dy * ahead,
        spec.push_z,
    ];
    // Back off before lifting: a finger that rises while still pressing drags a light object's
    // edge up with it (the 125 g clamp tilted 0.15 rad).
    let back = [
        end[0] - dx * params.back_off_m,
        end[1] - dy * params.back_off_m,
        spec.push_z,
    ];
    let up = [back[0], back[1], travel];
    let yaw = hand_yaw(spec.direction, spec.contact);
    for p in [above, pre, end, back, up] {
        if world
            .chain()
            .solve_ik(
                Point3::new(p[0], p[1], p[2]),
                Some(yaw),
                &world.joint_targets(),
                &Default::default(),
            )
            .is_err()
        {
            return Err(format!(
                "unreachable: the finger cannot reach ({:.3}, {:.3}, {:.3}) pointing down",
                p[0], p[1], p[2]
            ));
        }
    }
    Ok([above, pre, end, back, up])
}

/// A push that lifts the object's centre of mass more than this, or tilts it more than
/// [`TILT_LIMIT_RAD`], squeezed it (on the way down) or tipped it (while pushing).
pub const LIFT_LIMIT_M: f64 = 0.005;
pub const TILT_LIMIT_RAD: f64 = 0.1;

/// The longest a settle waits for the world to come to rest (simulated seconds).
pub const MAX_SETTLE_S: f64 = 10.0;

/// Steps the world until rapier puts the arm and the object to sleep (at most `max_s`
/// simulated), calling `on_step` after every step; returns whether it came to rest.
///
/// A sleeping world does not change when stepped, so a push that starts from a settled world
/// starts from the same state however long the world sat idle before it.
pub fn settle(world: &mut World, max_s: f64, on_step: &mut dyn FnMut(&World)) -> bool {
    let dt = world.dt();
    let max_steps = (max_s / dt).ceil() as u64;
    let mut n = 0;
    while !world.at_rest() {
        if n >= max_steps {
            return false;
        }
        world.step();
        on_step(world);
        n += 1;
    }
    true
}

/// Carries out `spec`, stepping the world; `on_step` runs after every step (the node publishes
/// from it). A refused push leaves the world untouched.
pub fn execute(
    world: &mut World,
    spec: &PushSpec,
    params: &PushParams,
    on_step: &mut dyn FnMut(&World),
) -> PushReport {
    let [above, pre, end, back, up] = match check(world, spec, params) {
        Ok(w) => w,
        Err(reason) => return PushReport::refused(world.object_pose2d(), reason),
    };
    let before = world.object_pose2d();
    let t0 = world.time();
    // A push wakes what it moves: the arm wakes with its first new target, the object here.
    world.wake_object();
    // The hand turns to the push's yaw while it travels (its first step would otherwise swing
    // it round at once), and then faces the push direction (one side or the other), so
    // `pusher_reach` is its front.
    let (yaw0, yaw1) = (world.tip_yaw(), hand_yaw(spec.direction, spec.contact));
    let turn = (yaw1 - yaw0 + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
        - std::f64::consts::PI;
    world.set_tip_yaw(Some(yaw0));
    let dt = world.dt();
    let start = world.tip_position();
    // Up first, to travel height, and across above the object.
    let risen = [start[0], start[1], start[2].max(above[2])];
    let legs = [
        (Phase::Rise, start, risen, params.descent_speed_m_s),
        (Phase::Travel, risen, above, params.travel_speed_m_s),
        (Phase::Descend, above, pre, params.descent_speed_m_s),
        (Phase::Push, pre, end, params.push_speed_m_s),
        (Phase::Retract, end, back, params.push_speed_m_s),
        (Phase::Retract, back, up, params.descent_speed_m_s),
    ];
    let com_h = world.object_com_height();
    let (mut contact, mut squeezed, mut tilted, mut off_table) = (false, false, false, false);
    let mut max_err = 0.0f64;
    let mut reason = String::new();
    for (phase, a, b, speed) in legs {
        let dist = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
        let turning = phase == Phase::Travel;
        let duration = if turning {
            (dist / speed).max(turn.abs() / params.turn_speed_rad_s)
        } else {
            dist / speed
        };
        if duration == 0.0 {
            continue;
        }
        let n = (duration / dt).ceil().max(1.0) as usize;
        for i in 1..=n {
            let s = i as f64 / n as f64;
            if turning {
                world.set_tip_yaw(Some(yaw0 + turn * s));
            }
            let cmd = [
                a[0] + (b[0] - a[0]) * s,
                a[1] + (b[1] - a[1]) * s,
                a[2] + (b[2] - a[2]) * s,
            ];
            if !world.command_tip(cmd) {
                reason = format!("IK failed at ({:.3}, {:.3}, {:.3})", cmd[0], cmd[1], cmd[2]);
            }
            world.step();
            on_step(world);
            let touching = world.hand_touches_object();
            match phase {
                Phase::Rise | Phase::Travel | Phase::Descend if touching => {
                    squeezed = true;
                    reason = "the finger touched the object before reaching push height".into();
                }
                Phase::Push => {
                    contact |= touching;
                    let tip = world.tip_position();
                    let e = ((tip[0] - cmd[0]).powi(2)
                        + (tip[1] - cmd[1]).powi(2)
                        + (tip[2] - cmd[2]).powi(2))
                    .sqrt();
                    max_err = max_err.max(e);
                }
                _ => {}
            }
            let (p, _) = world.object_pose();
            if p[2] > com_h + LIFT_LIMIT_M || world.object_tilt() > TILT_LIMIT_RAD {
                // On the way down the hand pressed on it (a squeeze); while pushing it tipped.
                let down = matches!(phase, Phase::Rise | Phase::Travel | Phase::Descend);
                if !squeezed && !tilted {
                    let what = if down {
                        "pressed on the way down"
                    } else {
                        "tipped by the push"
                    };
                    reason = format!(
                        "the object was lifted or tilted (z {:.4} m, tilt {:.3} rad): {what}",
                        p[2],
                        world.object_tilt()
                    );
                }
                if down {
                    squeezed = true;
                } else {
                    tilted = true;
                }
            }
            if p[2] < com_h - 0.02 || !TABLE.contains(p[0], p[1]) {
                off_table = true;
            }
        }
    }
    world.set_tip_yaw(None);
    let settle = (params.settle_s / dt).ceil() as usize;
    for _ in 0..settle {
        world.step();
        on_step(world);
    }
    let after = world.object_pose2d();
    let outcome = if off_table {
        reason = "the object left the table".into();
        Outcome::OffTable
    } else if squeezed {
        Outcome::Squeezed
    } else if tilted {
        Outcome::Tilted
    } else if !contact {
        reason = "the finger never touched the object".into();
        Outcome::NoContact
    } else {
        Outcome::Ok
    };
    PushReport {
        before,
        after,
        pushed_length_m: spec.length,
        contact,
        squeezed,
        outcome,
        reason,
        sim_duration_s: world.time() - t0,
        max_tracking_error_m: max_err,
    }
}
