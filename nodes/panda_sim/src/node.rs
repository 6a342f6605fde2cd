//! What the panda_sim node publishes, as functions of the world (no DDS here): message
//! conversion, publishing rates in sim time, and PushCommand <-> push conversion.
use crate::push::{PushReport, PushSpec};
use crate::world::World;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use nerfpush_msgs::{
    Header, JointState, Point, Pose, Pose2D, PoseStamped, PushCommand, PushResult, Quaternion,
    TFMessage, Time, Transform, TransformStamped, Vector3,
};
use std::collections::HashMap;

pub const WORLD_FRAME: &str = "world";
pub const OBJECT_FRAME: &str = "object";

#[derive(Debug, Clone, Copy)]
pub struct Rates {
    pub clock_hz: f64,
    pub joint_states_hz: f64,
    pub pose_hz: f64,
    pub tf_hz: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Due {
    pub clock: bool,
    pub joint_states: bool,
    pub pose: bool,
    pub tf: bool,
}

/// Decides, from sim time, which topics are due.
pub struct NodeState {
    periods: [f64; 4],
    next: [f64; 4],
}

impl NodeState {
    pub fn new(rates: Rates, dt: f64) -> NodeState {
        let period = |hz: f64| {
            if hz > 0.0 && hz.is_finite() {
                (1.0 / hz).max(dt)
            } else {
                f64::INFINITY
            }
        };
        let periods = [
            period(rates.clock_hz),
            period(rates.joint_states_hz),
            period(rates.pose_hz),
            period(rates.tf_hz),
        ];
        // A topic with rate 0 is never due.
        NodeState {
            periods,
            next: periods.map(|p| if p.is_finite() { 0.0 } else { f64::INFINITY }),
        }
    }

    pub fn due(&mut self, t: f64) -> Due {
        let mut d = [false; 4];
        for i in 0..4 {
            // Half a step of slack so a period that is a multiple of dt fires on time.
            if t + 1e-9 >= self.next[i] {
                d[i] = true;
                self.next[i] = if self.next[i] + self.periods[i] > t {
                    self.next[i] + self.periods[i]
                } else {
                    t + self.periods[i]
                };
            }
        }
        Due {
            clock: d[0],
            joint_states: d[1],
            pose: d[2],
            tf: d[3],
        }
    }
}

pub fn joint_state(world: &World, stamp: Time) -> JointState {
    let q = world.joint_positions();
    // Every movable joint of the URDF, so robot_state_publisher can place every link: the
    // fingers are held closed.
    let fingers = crate::world::FINGER_JOINTS;
    JointState {
        header: Header::new(stamp, ""),
        name: world
            .chain()
            .joints
            .iter()
            .map(|j| j.name.clone())
            .chain(fingers.iter().map(|f| f.to_string()))
            .collect(),
        position: q
            .iter()
            .copied()
            .chain(fingers.iter().map(|_| 0.0))
            .collect(),
        velocity: Vec::new(),
        effort: Vec::new(),
    }
}

pub fn object_pose(world: &World, stamp: Time) -> PoseStamped {
    let (p, q) = world.object_pose();
    PoseStamped {
        header: Header::new(stamp, WORLD_FRAME),
        pose: Pose {
            position: Point {
                x: p[0],
                y: p[1],
                z: p[2],
            },
            orientation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    }
}

fn transform_stamped(
    stamp: Time,
    parent: &str,
    child: &str,
    t: &Isometry3<f64>,
) -> TransformStamped {
    let (v, r) = (t.translation.vector, t.rotation);
    TransformStamped {
        header: Header::new(stamp, parent),
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: v.x,
                y: v.y,
                z: v.z,
            },
            rotation: Quaternion {
                x: r.i,
                y: r.j,
                z: r.k,
                w: r.w,
            },
        },
    }
}

fn isometry(t: [f64; 3], r: [f64; 4]) -> Isometry3<f64> {
    let [x, y, z, w] = r;
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}

/// Every joint's position as /joint_states gives it, so /tf and what robot_state_publisher
/// makes of /joint_states agree.
pub fn joint_positions(world: &World) -> HashMap<String, f64> {
    let js = joint_state(world, Time::from_nanos(0));
    js.name.into_iter().zip(js.position).collect()
}

/// What goes once on /tf_static: world -> the URDF's root (where the simulator put the arm's
/// base), and every fixed joint of the URDF, parent -> child (link 8, the hand, the tool centre
/// point).
pub fn static_transforms(world: &World, stamp: Time) -> TFMessage {
    let tree = world.tree();
    let base = world
        .arm_link_poses()
        .into_iter()
        .find(|(name, ..)| *name == tree.root)
        .map(|(_, t, r)| isometry(t, r));
    // The root is never lumped away: it is the multibody's root body.
    let base = base.expect("the URDF's root is a simulated body");
    let mut transforms = vec![transform_stamped(
        stamp.clone(),
        WORLD_FRAME,
        &tree.root,
        &base,
    )];
    transforms.extend(
        tree.fixed()
            .map(|j| transform_stamped(stamp.clone(), &j.parent, &j.child, &j.origin)),
    );
    TFMessage { transforms }
}

/// What goes on /tf each time: every moving joint of the URDF, parent -> child at the simulated
/// joint positions (the fingers held closed), and world -> object.
pub fn transforms(world: &World, stamp: Time) -> TFMessage {
    let tree = world.tree();
    let q = tree.positions(&joint_positions(world));
    let bodies: HashMap<&str, Isometry3<f64>> = world
        .arm_link_poses()
        .into_iter()
        .map(|(name, t, r)| (name, isometry(t, r)))
        .collect();
    let mut transforms: Vec<TransformStamped> = tree
        .moving()
        .map(|j| {
            let t = match (bodies.get(j.parent.as_str()), bodies.get(j.child.as_str())) {
                // Both links simulated: the child's pose relative to the parent's, so the chain
                // from world is where the bodies are. (Origin and angle agree with it only to
                // rapier's f32, 6e-7 m and rad at the hand.)
                (Some(parent), Some(child)) => parent.inverse() * child,
                // The fingers, lumped into the hand: the URDF at their held position.
                _ => j.transform(q[&j.name]),
            };
            transform_stamped(stamp.clone(), &j.parent, &j.child, &t)
        })
        .collect();
    let (p, r) = world.object_pose();
    transforms.push(transform_stamped(
        stamp,
        WORLD_FRAME,
        OBJECT_FRAME,
        &isometry(p, r),
    ));
    TFMessage { transforms }
}

/// Refuses an object pose (a reset or a start) that is not where an object can rest
/// ([`planar::check_placement`]), with the reason.
pub fn check_object_pose(p: [f64; 3]) -> Result<(), String> {
    planar::check_placement(&planar::Pose2::from_array(p)).map_err(|e| format!("object pose {e}"))
}

/// The push a command asks for; a contact point at z <= 0 means "at the object's push height"
/// (`default_push_z`, half its resting height).
pub fn spec_of(cmd: &PushCommand, default_push_z: f64) -> PushSpec {
    let z = if cmd.contact_point.z > 0.0 {
        cmd.contact_point.z
    } else {
        default_push_z
    };
    PushSpec {
        contact: [cmd.contact_point.x, cmd.contact_point.y],
        direction: cmd.direction,
        length: cmd.length_m,
        push_z: z,
        descent_offset: cmd.descent_offset_m,
    }
}

pub fn result_of(world: &World, cmd: PushCommand, r: &PushReport, wall_s: f64) -> PushResult {
    PushResult {
        header: Header::new(Time::from_secs_f64(world.time()), WORLD_FRAME),
        push_id: cmd.push_id,
        command: cmd,
        pose_before: Pose2D::from(r.before),
        pose_after: Pose2D::from(r.after),
        pushed_length_m: r.pushed_length_m,
        contact: r.contact,
        squeezed: r.squeezed,
        outcome: r.outcome.code(),
        reason: r.reason.clone(),
        sim_duration_s: r.sim_duration_s,
        wall_s,
    }
}

/// A refusal for a command the node will not carry out (for example one that came mid-push).
pub fn refusal(world: &World, cmd: &PushCommand, reason: &str) -> PushResult {
    let report = PushReport::refused(world.object_pose2d(), reason.into());
    result_of(world, cmd.clone(), &report, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_follow_sim_time() {
        let mut s = NodeState::new(
            Rates {
                clock_hz: 100.0,
                joint_states_hz: 50.0,
                pose_hz: 0.0,
                tf_hz: 30.0,
            },
            1.0 / 240.0,
        );
        let mut counts = [0; 4];
        for i in 1..=2400 {
            let d = s.due(i as f64 / 240.0);
            for (k, v) in [d.clock, d.joint_states, d.pose, d.tf]
                .into_iter()
                .enumerate()
            {
                counts[k] += v as usize;
            }
        }
        // 10 simulated seconds.
        assert!((counts[0] as i64 - 1000).abs() <= 2, "{counts:?}");
        assert!((counts[1] as i64 - 500).abs() <= 2, "{counts:?}");
        assert_eq!(counts[2], 0);
        assert!((counts[3] as i64 - 300).abs() <= 2, "{counts:?}");
    }
}

#[cfg(test)]
mod tf_tests {
    use super::*;
    use crate::world::WorldConfig;
    use rapier3d_urdf::urdf_rs;
    use std::collections::HashSet;
    use std::path::{Path, PathBuf};

    fn data() -> PathBuf {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        std::env::var_os("NERFPUSH_DATA")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("data"))
    }

    fn iso(t: &TransformStamped) -> Isometry3<f64> {
        let (v, r) = (&t.transform.translation, &t.transform.rotation);
        isometry([v.x, v.y, v.z], [r.x, r.y, r.z, r.w])
    }

    fn gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
        (a.translation.vector - b.translation.vector)
            .norm()
            .max(a.rotation.angle_to(&b.rotation))
    }

    /// Every frame's pose in the world, composing parent -> child from `world`.
    fn compose(all: &[TransformStamped]) -> HashMap<String, Isometry3<f64>> {
        let mut at = HashMap::from([(WORLD_FRAME.to_string(), Isometry3::identity())]);
        while at.len() <= all.len() {
            let before = at.len();
            for t in all {
                if let (Some(p), false) = (
                    at.get(&t.header.frame_id).copied(),
                    at.contains_key(&t.child_frame_id),
                ) {
                    at.insert(t.child_frame_id.clone(), p * iso(t));
                }
            }
            let unreached: Vec<&String> = all
                .iter()
                .map(|t| &t.child_frame_id)
                .filter(|c| !at.contains_key(*c))
                .collect();
            assert!(
                at.len() > before,
                "frames not reached from {WORLD_FRAME}: {unreached:?}"
            );
        }
        at
    }

    #[test]
    fn tf_is_the_urdfs_tree_and_composes_to_the_simulated_links() {
        let mut w = World::new(&WorldConfig::from_assets(&data(), "cube").unwrap()).unwrap();
        // Away from the ready pose, every joint turned, and the arm moving.
        w.set_arm_configuration(&[0.4, -0.3, -0.5, -2.2, 0.6, 1.7, -0.9]);
        w.set_joint_targets(&[0.5, -0.2, -0.4, -2.0, 0.7, 1.8, -0.7]);
        for _ in 0..30 {
            w.step();
        }
        let stamp = Time::from_secs_f64(w.time());
        let statics = static_transforms(&w, stamp.clone()).transforms;
        let moving = transforms(&w, stamp.clone()).transforms;
        assert!(statics
            .iter()
            .chain(&moving)
            .all(|t| t.header.stamp == stamp));

        // The tree as the URDF gives it, read on its own.
        let urdf =
            urdf_rs::read_file(data().join("robots/panda_description/urdf/panda.urdf")).unwrap();
        let mut want: HashMap<String, String> = urdf
            .joints
            .iter()
            .map(|j| (j.child.link.clone(), j.parent.link.clone()))
            .collect();
        let roots: Vec<&str> = urdf
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !want.contains_key(*l))
            .collect();
        assert_eq!(roots, ["panda_link0"]);
        want.insert("panda_link0".into(), WORLD_FRAME.into());
        want.insert(OBJECT_FRAME.into(), WORLD_FRAME.into());
        for link in [
            "panda_link8",
            "panda_hand",
            "panda_hand_tcp",
            "panda_leftfinger",
            "panda_rightfinger",
        ] {
            assert!(want.contains_key(link), "{link} is not in the URDF");
        }

        // Each frame a child exactly once, of its URDF parent.
        let mut got: HashMap<String, String> = HashMap::new();
        for t in statics.iter().chain(&moving) {
            let before = got.insert(t.child_frame_id.clone(), t.header.frame_id.clone());
            assert!(
                before.is_none(),
                "{} has two parents: {before:?} and {}",
                t.child_frame_id,
                t.header.frame_id
            );
        }
        assert_eq!(got, want);

        // Fixed joints (and world -> the base) static; moving joints (and the object) not.
        let fixed: HashSet<String> = urdf
            .joints
            .iter()
            .filter(|j| j.joint_type == urdf_rs::JointType::Fixed)
            .map(|j| j.child.link.clone())
            .chain(["panda_link0".to_string()])
            .collect();
        let children = |ts: &[TransformStamped]| {
            ts.iter()
                .map(|t| t.child_frame_id.clone())
                .collect::<HashSet<_>>()
        };
        assert_eq!(children(&statics), fixed);
        assert!(
            fixed.contains("panda_link8")
                && fixed.contains("panda_hand")
                && fixed.contains("panda_hand_tcp")
        );
        assert!(children(&moving).is_disjoint(&fixed));
        for t in &statics {
            if let Some(j) = urdf
                .joints
                .iter()
                .find(|j| j.child.link == t.child_frame_id)
            {
                assert!(
                    gap(&iso(t), &crate::kinematics::pose(&j.origin)) < 1e-12,
                    "{}",
                    j.name
                );
            }
        }

        // The chain from world is where the simulated bodies are.
        let at = compose(&[statics.clone(), moving.clone()].concat());
        let links = w.arm_link_poses();
        assert_eq!(
            links.len(),
            8,
            "link 0 to 7 simulated, the hand lumped into 7"
        );
        for (name, t, r) in links {
            let g = gap(&at[name], &isometry(t, r));
            assert!(g < 1e-6, "{name}: {g:e}");
        }
        let (p, r) = w.object_pose();
        assert!(gap(&at[OBJECT_FRAME], &isometry(p, r)) < 1e-12);
        // The lumped links ride on link 7 as the URDF puts them: the tool centre point is the
        // IK chain's tip (f32 joint angles against f32 bodies: a micrometre).
        let base = at["panda_link0"];
        let tcp = base * w.chain().forward(&w.joint_positions());
        assert!(
            gap(&at["panda_hand_tcp"], &tcp) < 1e-5,
            "{:e}",
            gap(&at["panda_hand_tcp"], &tcp)
        );

        // What robot_state_publisher makes of /joint_states and the URDF agrees: every moving
        // joint has a position there, and its origin at that position is our transform.
        let q = joint_positions(&w);
        for j in urdf
            .joints
            .iter()
            .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
        {
            let v = q[&j.name];
            let axis = nalgebra::Unit::new_normalize(nalgebra::Vector3::from(j.axis.xyz.0));
            let motion = match j.joint_type {
                urdf_rs::JointType::Prismatic => Isometry3::from_parts(
                    Translation3::from(axis.into_inner() * v),
                    UnitQuaternion::identity(),
                ),
                _ => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&axis, v),
                ),
            };
            let t = moving
                .iter()
                .find(|t| t.child_frame_id == j.child.link)
                .unwrap();
            let g = gap(&iso(t), &(crate::kinematics::pose(&j.origin) * motion));
            assert!(g < 1e-5, "{}: {g:e}", j.name);
        }
    }

    #[test]
    fn the_description_names_every_mesh_by_a_file_uri_that_exists() {
        let text = crate::description::panda_description(&data()).unwrap();
        let original =
            std::fs::read_to_string(data().join("robots/panda_description/urdf/panda.urdf"))
                .unwrap();
        let uris = crate::description::mesh_uris(&text).unwrap();
        assert_eq!(
            uris.len(),
            crate::description::mesh_uris(&original).unwrap().len()
        );
        assert!(uris.len() >= 10, "{uris:?}");
        assert!(!text.contains("package://"));
        for uri in &uris {
            let path = uri
                .strip_prefix("file:///")
                .unwrap_or_else(|| panic!("{uri} is not an absolute file:// URI"));
            assert!(Path::new(&format!("/{path}")).is_file(), "{uri}");
        }
        // Still the same robot.
        let robot = urdf_rs::read_from_string(&text).unwrap();
        assert_eq!(
            robot.links.len(),
            urdf_rs::read_from_string(&original).unwrap().links.len()
        );
    }
}
