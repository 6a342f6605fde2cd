//! From an action to a push command: the report's grounding on the contour at the object's pose
//! (planar::action::ground), then, if the check is on, the finger's descent against the NeRF's
//! slices (an approach, or a refusal with the reason).
use crate::descent::{DescentCheck, Overhang};
use nerfpush_msgs::{Header, Point, Pose2D, PushCommand, Time};
use planar::action::{ground, GroundedPush};
use planar::{Contour, Pose2, PushAction};

#[derive(Debug, Clone, PartialEq)]
pub struct PlanParams {
    pub max_push_length_m: f64,
    /// World height of the finger tip while pushing (m).
    pub push_z_m: f64,
    /// The descent check; `None` pushes where the report's rule says, as the report did.
    pub check: Option<DescentCheck>,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            max_push_length_m: planar::MAX_PUSH_LENGTH_M,
            push_z_m: 0.05,
            check: Some(DescentCheck::default()),
        }
    }
}

/// A grounded push and how far behind the contact the finger comes down (0: where the
/// simulator puts it, with the check off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedPush {
    pub grounded: GroundedPush,
    pub descent_offset_m: f64,
}

/// Grounds `action` with the object at `pose`, and checks the descent if asked to.
pub fn plan(
    action: &PushAction,
    pose: &Pose2,
    contour: &Contour,
    overhang: Option<&Overhang>,
    params: &PlanParams,
) -> Result<PlannedPush, String> {
    if !pose.is_finite() {
        return Err(format!(
            "the planned-from pose ({}, {}, {}) is not finite",
            pose.x, pose.y, pose.theta
        ));
    }
    let grounded = ground(action, pose, contour, params.max_push_length_m)
        .map_err(|e| format!("cannot ground the action: {e}"))?;
    let descent_offset_m = match (&params.check, overhang) {
        (None, _) => 0.0,
        (Some(_), None) => {
            return Err(
                "the descent check has no slices of the object above push height yet".into(),
            )
        }
        // The finger comes down exactly where the check found it clear.
        (Some(check), Some(o)) => {
            o.reach(&check.pusher)
                + check.pusher.standoff_m
                + check.clear_approach(o, grounded.contact_object, grounded.direction_object)?
        }
    };
    Ok(PlannedPush {
        grounded,
        descent_offset_m,
    })
}

/// The `/push/command` for a planned push.
#[allow(clippy::too_many_arguments)]
pub fn command(
    push_id: u64,
    source: &str,
    trajectory_id: u64,
    action: &PushAction,
    pose: &Pose2,
    planned: &PlannedPush,
    push_z_m: f64,
    stamp: Time,
) -> PushCommand {
    let g = &planned.grounded;
    let object_z = 0.0;
    PushCommand {
        header: Header::new(stamp, "world"),
        push_id,
        source: source.to_string(),
        action: (*action).into(),
        contact_point: Point {
            x: g.contact_world[0],
            y: g.contact_world[1],
            z: push_z_m,
        },
        contact_point_object: Point {
            x: g.contact_object[0],
            y: g.contact_object[1],
            z: object_z,
        },
        direction: g.direction,
        length_m: g.length_m,
        object_pose: Pose2D::from(*pose),
        trajectory_id,
        descent_offset_m: planned.descent_offset_m,
    }
}
