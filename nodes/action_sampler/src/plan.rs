//! From an action to a push command: the report's grounding on the contour at the object's pose
//! (planar::action::ground), then, if the check is on, the finger's descent against the NeRF's
//! slices (an approach, or a refusal with the reason), and, with the object's body from its
//! slices, a push height per push ([`HeightSearch`]): the lowest at which the hand comes down
//! clear, its pads touch first and the push slides rather than tips.
use crate::descent::{DescentCheck, Overhang};
use nerfpush_msgs::{Header, Point, Pose2D, PushCommand, Time};
use planar::action::{ground, GroundedPush};
use planar::pusher::Touch;
use planar::{Contour, Pose2, PushAction, TipCheck};

/// How a push's height is chosen from the NeRF's slices: from `lowest_m` up in `step_m`, the
/// first height at which the finger comes down clear of the object, the pads (not the mount
/// block or the palm) touch it first, within the push, and the tip check passes.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightSearch {
    /// The lowest tip height tried: the pads' bottom (9.5 mm under the tip) 5 mm above the
    /// table (m).
    pub lowest_m: f64,
    pub step_m: f64,
    /// The tip check; `None` chooses the height by the hand's geometry alone.
    pub tip: Option<TipCheck>,
}

impl Default for HeightSearch {
    fn default() -> Self {
        HeightSearch {
            lowest_m: 0.0145,
            step_m: 0.005,
            tip: Some(TipCheck::default()),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlanParams {
    pub max_push_length_m: f64,
    /// World height of the finger tip while pushing (m).
    pub push_z_m: f64,
    /// The descent check; `None` pushes where the report's rule says, as the report did.
    pub check: Option<DescentCheck>,
    /// A push height per push (with the descent check and the object's body); `None` pushes
    /// every push at `push_z_m`.
    pub height: Option<HeightSearch>,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            max_push_length_m: planar::MAX_PUSH_LENGTH_M,
            push_z_m: 0.05,
            check: Some(DescentCheck::default()),
            height: None,
        }
    }
}

/// A grounded push and how far behind the contact the finger comes down (0: where the
/// simulator puts it, with the check off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedPush {
    pub grounded: GroundedPush,
    pub descent_offset_m: f64,
    /// World height of the finger tip while pushing (m).
    pub push_z_m: f64,
    /// What the hand is expected to touch first, where the height was searched.
    pub touch: Option<Touch>,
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
    let (check, o) = match (&params.check, overhang) {
        (None, _) => {
            return Ok(PlannedPush {
                grounded,
                descent_offset_m: 0.0,
                push_z_m: params.push_z_m,
                touch: None,
            })
        }
        (Some(_), None) => {
            return Err(
                "the descent check has no slices of the object above push height yet".into(),
            )
        }
        (Some(check), Some(o)) => (check, o),
    };
    if let (Some(search), Some(body)) = (&params.height, &o.body) {
        return search_height(search, body, check, o, grounded);
    }
    // The finger comes down exactly where the check found it clear.
    let approach = check.clear_approach(o, grounded.contact_object, grounded.direction_object)?;
    Ok(PlannedPush {
        grounded,
        descent_offset_m: o.reach(&check.pusher) + check.pusher.standoff_m + approach,
        push_z_m: params.push_z_m,
        touch: None,
    })
}

/// The lowest push height for `grounded` by `search`, or why there is none: the tip check's
/// reason at the lowest height it was asked, else the reason at the lowest height the hand came
/// down clear, else at the lowest tried.
fn search_height(
    search: &HeightSearch,
    body: &planar::Body,
    check: &DescentCheck,
    o: &Overhang,
    grounded: GroundedPush,
) -> Result<PlannedPush, String> {
    let pusher = &check.pusher;
    let (contact, direction) = (grounded.contact_object, grounded.direction_object);
    let top = o.top_m();
    // Above this the pads' bottom is over the object's top.
    let highest = top - pusher.boxes[pusher.touching.start].bottom_m;
    let steps = ((highest - search.lowest_m) / search.step_m)
        .floor()
        .max(0.0) as usize;
    let (mut first_why, mut clear_why, mut tip_why) = (None, None, None);
    for k in 0..=steps {
        let z = search.lowest_m + k as f64 * search.step_m;
        let approach = match check.clear_approach_at(o, z, contact, direction) {
            Ok(a) => a,
            Err(e) => {
                first_why.get_or_insert(format!("at {:.1} mm: {e}", z * 1e3));
                continue;
            }
        };
        let reach = o.reach_at(pusher, z);
        let offset = reach + pusher.standoff_m + approach;
        let tip = pusher.descent_point(contact, direction, reach, approach);
        let why = match pusher.first_touch(&o.slices, tip, direction, z) {
            None => "the hand would touch nothing".to_string(),
            Some(t) if t.travel_m > offset + grounded.length_m => format!(
                "the hand would touch the object {:.1} mm past the push's end",
                (t.travel_m - offset - grounded.length_m) * 1e3
            ),
            Some(t) if !pusher.touching.contains(&t.part) => {
                format!("the {} would touch first", pusher.names[t.part])
            }
            Some(t) => match search.tip.map(|tc| tc.check(body, t.height_m, direction)) {
                Some(Err(e)) => {
                    tip_why.get_or_insert(format!("at {:.1} mm: {e}", z * 1e3));
                    continue;
                }
                _ => {
                    return Ok(PlannedPush {
                        grounded,
                        descent_offset_m: offset,
                        push_z_m: z,
                        touch: Some(t),
                    })
                }
            },
        };
        clear_why.get_or_insert(format!("at {:.1} mm: {why}", z * 1e3));
    }
    Err(format!(
        "no push height from {:.1} to {:.1} mm works; {}",
        search.lowest_m * 1e3,
        highest * 1e3,
        tip_why
            .or(clear_why)
            .or(first_why)
            .unwrap_or_else(|| "none tried".into())
    ))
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
            z: planned.push_z_m,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descent::Slice;
    use planar::Body;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Contour {
        Contour::new(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).unwrap()
    }

    /// A box of `half` x `half_y` half sides and `height`, sliced from 3 mm every 5 mm.
    fn boxed(half: f64, half_y: f64, height: f64) -> (Contour, Overhang) {
        let c = rect(-half, -half_y, half, half_y).resampled(128);
        let slices: Vec<Slice> = (0..)
            .map(|k| 0.003 + k as f64 * 0.005)
            .take_while(|z| *z < height)
            .map(|z| Slice {
                z_m: z,
                loops: vec![c.clone()],
            })
            .collect();
        let body = Body::from_slices(&slices).ok();
        (
            c,
            Overhang {
                push_z_m: height / 2.0,
                slices,
                body,
            },
        )
    }

    fn searching(tip: Option<TipCheck>, push_z_m: f64) -> PlanParams {
        PlanParams {
            push_z_m,
            height: Some(HeightSearch {
                tip,
                ..HeightSearch::default()
            }),
            ..PlanParams::default()
        }
    }

    #[test]
    fn on_a_tall_cube_the_pads_push_above_the_mount_blocks_reach() {
        // A 10 cm cube pushed straight at its -x face. Low, the palm meets it first; from 6.8 cm
        // up the mount block (2.4 cm above the tip, 11 mm ahead) would: the pads touch first
        // only once the block's bottom is over the top.
        let (c, o) = boxed(0.05, 0.05, 0.1);
        let p = plan(
            &PushAction::new(std::f64::consts::PI, 0.0, 0.5),
            &Pose2::new(0.5, 0.0, 0.0),
            &c,
            Some(&o),
            &searching(Some(TipCheck::default()), 0.05),
        )
        .unwrap();
        let t = p.touch.unwrap();
        assert!(
            planar::PANDA_HAND.touching.contains(&t.part),
            "{}",
            planar::PANDA_HAND.names[t.part]
        );
        assert!(p.push_z_m + 0.024 > o.top_m(), "{} m", p.push_z_m);
        assert!(p.push_z_m < o.top_m() + 0.0095, "{} m", p.push_z_m);
        // The command carries the height.
        let cmd = command(
            1,
            "t",
            0,
            &PushAction::new(0.0, 0.0, 0.5),
            &Pose2::IDENTITY,
            &p,
            Time::default(),
        );
        assert_eq!(cmd.contact_point.z, p.push_z_m);
    }

    #[test]
    fn a_narrow_slab_is_pushed_low_and_refused_where_any_push_would_tip_it() {
        // 1.4 cm deep along x, 10 cm wide, 3 cm tall: along x the support's edge is 7 mm from
        // the centre of mass, so a push slides only touching below 0.007 / (0.4 x 1.25) = 1.4 cm.
        let (c, o) = boxed(0.007, 0.05, 0.03);
        let tip = Some(TipCheck::default());
        let across = PushAction::new(std::f64::consts::PI, 0.0, 0.5);
        // Without the tip check the lowest height where the pads touch first is taken...
        let low = plan(
            &across,
            &Pose2::IDENTITY,
            &c,
            Some(&o),
            &searching(None, 0.015),
        )
        .unwrap();
        assert!((low.push_z_m - 0.0145).abs() < 1e-12, "{}", low.push_z_m);
        assert!(low.touch.unwrap().height_m > 0.014, "{:?}", low.touch);
        // ... and with it the push is refused: touching at the pads' height already tips it.
        let e = plan(
            &across,
            &Pose2::IDENTITY,
            &c,
            Some(&o),
            &searching(tip, 0.015),
        )
        .unwrap_err();
        assert!(e.contains("would tip"), "{e}");
        // Along y the edge is 5 cm out: the push slides.
        let along = PushAction::new(-std::f64::consts::FRAC_PI_2, 0.0, 0.5);
        assert!(plan(
            &along,
            &Pose2::IDENTITY,
            &c,
            Some(&o),
            &searching(tip, 0.015)
        )
        .is_ok());
    }
}
