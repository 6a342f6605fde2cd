//! The rapier3d world: a table (top at z = 0), the Panda from its URDF as a multibody with joint
//! motors tracking joint targets (the arm is gravity-compensated, as the real controller is), and
//! one object from its URDF. Fixed time step, no parallelism: the same inputs give the same
//! bits.
use crate::kinematics::{Chain, IkOptions, PANDA_READY};
use crate::lump::lump_fixed_links;
use crate::tf::Tree;
use nalgebra::Point3;
use planar::{Pose2, TABLE};
use rapier3d::prelude::*;
use rapier3d_urdf::{urdf_rs, UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use std::path::Path;

pub const DEFAULT_DT: f64 = 1.0 / 240.0;

/// How far out rapier makes predictive contacts (m).
pub const PREDICTION_DISTANCE_M: f64 = 0.005;

/// Coulomb friction of the object on the table and of the finger on the object.
pub const OBJECT_FRICTION: f32 = 0.4;

const G_TABLE: Group = Group::GROUP_1;
const G_OBJECT: Group = Group::GROUP_2;
const G_ARM: Group = Group::GROUP_3;
const G_HAND: Group = Group::GROUP_4;

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("loading {path}: {message}")]
    Load { path: String, message: String },
    #[error("{0}")]
    Kinematics(#[from] crate::kinematics::ChainError),
    #[error("the URDF has no link or joint named {0}")]
    Missing(String),
    #[error("{0}")]
    Tree(#[from] crate::tf::TreeError),
}

/// Where to find the robot and the object.
#[derive(Debug, Clone)]
pub struct WorldConfig {
    /// `panda_local.urdf` (mesh paths resolved) from `nerfpush assets`.
    pub panda_urdf: std::path::PathBuf,
    /// The object's URDF (link frame = object frame).
    pub object_urdf: std::path::PathBuf,
    /// Height of the object's centre of mass above the table when resting.
    pub object_com_height: f64,
    /// Default finger-tip height for pushes on this object (its `push_z_m`).
    pub object_push_z: f64,
    /// The object's height when resting (its `extents_m[2]`): the finger travels above it.
    pub object_height: f64,
    /// Decompose each collision mesh into convex parts at load time (V-HACD); otherwise each is
    /// taken as its convex hull. The asset URDFs list convex parts already.
    pub convex_decomposition: bool,
    pub dt: f64,
    /// Solver substeps per step (rapier's `num_solver_iterations`) and PGS iterations in each.
    pub solver_substeps: usize,
    pub pgs_iterations: usize,
    /// Let rapier keep a contact pair's points while the pair moved less than its recycle
    /// distance (5 cm by default) instead of finding them again every step. Off: a pushed object
    /// slides millimetres a step, and stale support points under it rocked it. Over the same 300
    /// recorded pushes per object, replayed from rest (`bench/pybullet_replay.py`), turning it off
    /// took rapier's tip rate from 37.3 to 21.3 % on the clamp, 46.3 to 38.0 % on link6 and 16.7
    /// to 1.0 % on link7 (PyBullet: 8.0, 21.3, 8.3 %), and the median final-pose difference to
    /// PyBullet from 6.4 to 3.2 mm on the clamp; a push's simulation takes about 1.5x as long.
    pub contact_recycling: bool,
    /// rapier's continuous collision detection: every step, each dynamic body moving faster than
    /// half its thinnest collider's extent a step is swept against the fixed colliders (here the
    /// table), and rapier 0.36 integrates each swept convex part's mass properties again for it
    /// (V-HACD parts are thin, so the objects are always "fast"). A body here moves at most
    /// 0.5 m/s, 2 mm a step, against a 5 cm slab, so the sweep can find nothing the contacts do
    /// not: off, the first 300 recorded pushes of the clamp, link6 and link7 replayed to
    /// bit-identical poses and outcomes (`nerfpush bench replay --ccd` against without), in
    /// 1.53x, 1.17x and 1.29x less time (clamp 42.9 -> 28.1 s).
    pub ccd: bool,
    /// Joint motor stiffness (N m / rad) and damping (N m s / rad).
    pub motor_stiffness: f32,
    pub motor_damping: f32,
    /// How far rapier makes predictive contacts ([`PREDICTION_DISTANCE_M`] by default).
    pub prediction_distance_m: f64,
    /// Coulomb friction of the table, the hand and the object ([`OBJECT_FRICTION`] by default;
    /// rapier averages two colliders' coefficients, so this is also every pair's).
    pub friction: f32,
}

impl WorldConfig {
    /// The Panda and object `name` as `nerfpush assets` wrote them into `data`.
    pub fn from_assets(data: &Path, name: &str) -> Result<WorldConfig, WorldError> {
        let info = assets::ObjectInfo::load(data, name)
            .map_err(|e| load_err(&data.join("objects").join(name), format!("{e:#}")))?;
        let (com, push_z) = (info.com_height_m, info.push_z_m);
        Ok(WorldConfig {
            panda_urdf: data.join("robots/panda_description/urdf/panda_local.urdf"),
            object_urdf: info.urdf_path(data),
            object_com_height: com,
            object_push_z: push_z,
            object_height: info.extents_m[2],
            // `nerfpush assets` decomposed the object already: every collision element is convex.
            convex_decomposition: false,
            dt: DEFAULT_DT,
            solver_substeps: 1,
            pgs_iterations: 4,
            contact_recycling: false,
            ccd: false,
            motor_stiffness: DEFAULT_STIFFNESS,
            motor_damping: DEFAULT_DAMPING,
            prediction_distance_m: PREDICTION_DISTANCE_M,
            friction: OBJECT_FRICTION,
        })
    }
}

/// The simulator's revision: raised whenever a change to it changes what a push does, so that
/// push collections made before are remade by `nerfpush run` (with the models trained on them).
/// 2: a polyhedron face's support feature is its largest quadrilateral (`vendor/parry3d`).
pub const WORLD_REVISION: u32 = 2;

/// The gripper's joints, held closed (at 0 m) and lumped into link 7.
pub const FINGER_JOINTS: [&str; 2] = ["panda_finger_joint1", "panda_finger_joint2"];

/// Joint servo gains: stiff enough that contact forces barely deflect the tip.
pub const DEFAULT_STIFFNESS: f32 = 1.0e5;
pub const DEFAULT_DAMPING: f32 = 2.0e3;

#[derive(Clone)]
struct ArmJoint {
    /// Index of the joint's link in the multibody.
    link: usize,
}

/// The simulated scene. Reached through its methods; the rapier sets stay inside the crate.
pub struct World {
    pub(crate) physics: PhysicsWorld,
    chain: Chain,
    /// The URDF's whole tree, before the hand and fingers were lumped into link 7.
    tree: Tree,
    arm: MultibodyJointHandle,
    /// The table's fixed body.
    table: RigidBodyHandle,
    joints: Vec<ArmJoint>,
    pub(crate) hand_colliders: Vec<ColliderHandle>,
    pub(crate) arm_bodies: Vec<(String, RigidBodyHandle)>,
    pub(crate) object: RigidBodyHandle,
    pub(crate) object_colliders: Vec<ColliderHandle>,
    object_com_height: f64,
    object_push_z: f64,
    object_height: f64,
    q_target: [f64; 7],
    /// Yaw the finger is held at while commanded (None: free).
    tip_yaw: Option<f64>,
    /// How far the fingers reach ahead of the finger-tip point along the tip frame's x axis.
    pusher_reach: f64,
    /// Each hand part's reach (either side) and the height of its bottom above the tip.
    pusher_parts: Vec<(f64, f64)>,
    stiffness: f32,
    damping: f32,
    ik: IkOptions,
    time: f64,
    steps: u64,
}

/// A copy of the world as it is, for trying a push without touching the original: stepped alike,
/// the copy and the original stay bit-identical (rapier's pipelines hold scratch buffers only, so
/// the copy starts fresh ones; the contact manifolds, with their warm-start impulses, are copied).
impl Clone for World {
    fn clone(&self) -> World {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        World {
            physics,
            chain: self.chain.clone(),
            tree: self.tree.clone(),
            arm: self.arm,
            table: self.table,
            joints: self.joints.clone(),
            hand_colliders: self.hand_colliders.clone(),
            arm_bodies: self.arm_bodies.clone(),
            object: self.object,
            object_colliders: self.object_colliders.clone(),
            object_com_height: self.object_com_height,
            object_push_z: self.object_push_z,
            object_height: self.object_height,
            q_target: self.q_target,
            tip_yaw: self.tip_yaw,
            pusher_reach: self.pusher_reach,
            pusher_parts: self.pusher_parts.clone(),
            stiffness: self.stiffness,
            damping: self.damping,
            ik: self.ik.clone(),
            time: self.time,
            steps: self.steps,
        }
    }
}

fn load_err(path: &Path, e: impl std::fmt::Display) -> WorldError {
    WorldError::Load {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

impl World {
    pub fn new(cfg: &WorldConfig) -> Result<World, WorldError> {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = cfg.dt as f32;
        // One substep with four PGS iterations: the multibody's mass matrix is rebuilt once per
        // substep, and it is most of a step's cost (4 substeps, rapier's default, ran the arm
        // at 13,000 steps/s, 1 at 30,000; the pushes' outcomes did not change).
        physics.integration_parameters.num_solver_iterations = cfg.solver_substeps;
        physics.integration_parameters.num_internal_pgs_iterations = cfg.pgs_iterations;
        physics.integration_parameters.contact_recycling = cfg.contact_recycling;
        if !cfg.ccd {
            // rapier: no CCD substeps means no continuous collision detection.
            physics.integration_parameters.max_ccd_substeps = 0;
        }
        // Predictive contacts reach this far (rapier's default is 2 cm): a body here moves at
        // most 0.5 m/s, 2 mm a step. At 2 cm the solver gave impulses across gaps of 6 mm: the
        // palm, 5.7 mm above the cube, pushed it before the fingers reached its face.
        physics
            .integration_parameters
            .normalized_prediction_distance = cfg.prediction_distance_m as f32;
        // Coulomb friction at every contact point. rapier's default ("Simplified") solves one
        // friction constraint per manifold plus a "twist" constraint that removes the rotation
        // in the contact plane: a flat face on the table (the cube's) could then not turn at
        // all, whatever the push (0.000 rad after a 10 cm push 4 cm off its centre).
        physics.integration_parameters.friction_model = rapier3d::dynamics::FrictionModel::Coulomb;

        // Table: a fixed slab whose top is z = 0.
        let half = [
            (TABLE.x[1] - TABLE.x[0]) / 2.0,
            (TABLE.y[1] - TABLE.y[0]) / 2.0,
        ];
        let centre = Vector::new(
            (TABLE.x[0] + half[0]) as f32,
            (TABLE.y[0] + half[1]) as f32,
            -0.025,
        );
        let table = physics
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(centre));
        let table_collider = ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, 0.025)
            .friction(cfg.friction)
            .collision_groups(InteractionGroups::new(
                G_TABLE,
                G_OBJECT | G_HAND,
                InteractionTestMode::And,
            ))
            .build();
        physics
            .colliders
            .insert_with_parent(table_collider, table, &mut physics.bodies);

        // The arm.
        let options = UrdfLoaderOptions {
            create_colliders_from_collision_shapes: true,
            create_colliders_from_visual_shapes: false,
            make_roots_fixed: true,
            apply_imported_mass_props: true,
            mesh_converter: Some(MeshConverter::ConvexHull),
            ..Default::default()
        };
        let urdf = urdf_rs::read_file(&cfg.panda_urdf)
            .map_err(|e| load_err(&cfg.panda_urdf, format!("{e:#}")))?;
        let chain = Chain::from_robot(&urdf, "panda_link0", "panda_hand_tcp")?;
        let tree = Tree::from_robot(&urdf)?;
        // The hand and the closed fingers ride on link 7 as one body (see `lump`): the
        // multibody has the 7 arm joints and nothing else.
        let lumped = lump_fixed_links(&urdf, &FINGER_JOINTS);
        let mesh_dir = cfg.panda_urdf.parent().unwrap_or(Path::new("."));
        let robot = UrdfRobot::from_robot(&lumped.robot, options, mesh_dir);
        let urdf_links: Vec<usize> = robot.links.iter().map(|l| l.urdf_link_index).collect();
        let link_names: Vec<String> = urdf_links
            .iter()
            .map(|&i| lumped.robot.links[i].name.clone())
            .collect();
        let handles = robot.insert_using_multibody_joints(
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let mut hand_colliders = Vec::new();
        let mut arm_bodies = Vec::new();
        for ((name, link), urdf_link) in link_names.iter().zip(&handles.links).zip(urdf_links) {
            let sources = &lumped.collision_sources[urdf_link];
            if sources.len() != link.colliders.len() {
                return Err(load_err(
                    &cfg.panda_urdf,
                    format!(
                        "link {name}: {} collision elements gave {} colliders",
                        sources.len(),
                        link.colliders.len()
                    ),
                ));
            }
            for (c, source) in link.colliders.iter().zip(sources) {
                let is_hand = source.contains("hand") || source.contains("finger");
                let groups = if is_hand {
                    InteractionGroups::new(G_HAND, G_OBJECT | G_TABLE, InteractionTestMode::And)
                } else {
                    InteractionGroups::new(G_ARM, G_OBJECT, InteractionTestMode::And)
                };
                let col = physics.colliders.get_mut(c.handle).unwrap();
                col.set_collision_groups(groups);
                col.set_friction(cfg.friction);
                if is_hand {
                    hand_colliders.push(c.handle);
                }
            }
            // The controller compensates gravity.
            physics
                .bodies
                .get_mut(link.body)
                .unwrap()
                .set_gravity_scale(0.0, true);
            arm_bodies.push((name.clone(), link.body));
        }
        let arm = handles
            .joints
            .iter()
            .find_map(|j| j.joint)
            .ok_or_else(|| WorldError::Missing("multibody joints".into()))?;
        // Map each URDF joint name to its link inside the multibody.
        let body_of = |name: &str| -> Option<RigidBodyHandle> {
            link_names
                .iter()
                .position(|n| n == name)
                .map(|i| handles.links[i].body)
        };
        let (mb, _) = physics.multibody_joints.get(arm).unwrap();
        let link_index =
            |body: RigidBodyHandle| mb.links().position(|l| l.rigid_body_handle() == body);
        let mut joints = Vec::new();
        for j in lumped.robot.joints.iter().filter(|j| {
            j.name.starts_with("panda_joint") && j.joint_type == urdf_rs::JointType::Revolute
        }) {
            let body =
                body_of(&j.child.link).ok_or_else(|| WorldError::Missing(j.child.link.clone()))?;
            joints.push(ArmJoint {
                link: link_index(body).ok_or_else(|| WorldError::Missing(j.name.clone()))?,
            });
        }
        if joints.len() != 7 {
            return Err(WorldError::Missing(format!(
                "7 revolute panda_joint* (found {})",
                joints.len()
            )));
        }

        // The object, resting at the default pose.
        let mesh_converter = if cfg.convex_decomposition {
            MeshConverter::ConvexDecomposition
        } else {
            MeshConverter::ConvexHull
        };
        let obj_options = UrdfLoaderOptions {
            create_colliders_from_collision_shapes: true,
            create_colliders_from_visual_shapes: false,
            make_roots_fixed: false,
            apply_imported_mass_props: true,
            mesh_converter: Some(mesh_converter),
            ..Default::default()
        };
        let (obj, _) = UrdfRobot::from_file(&cfg.object_urdf, obj_options, None)
            .map_err(|e| load_err(&cfg.object_urdf, format!("{e:#}")))?;
        let obj_handles = obj.insert_using_multibody_joints(
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
            UrdfMultibodyOptions::empty(),
        );
        let object = obj_handles
            .links
            .first()
            .ok_or_else(|| WorldError::Missing("object link".into()))?
            .body;
        let object_colliders: Vec<ColliderHandle> = obj_handles.links[0]
            .colliders
            .iter()
            .map(|c| c.handle)
            .collect();
        for c in &object_colliders {
            let col = physics.colliders.get_mut(*c).unwrap();
            col.set_collision_groups(InteractionGroups::new(
                G_OBJECT,
                G_TABLE | G_ARM | G_HAND,
                InteractionTestMode::And,
            ));
            col.set_friction(cfg.friction);
        }
        let mut world = World {
            physics,
            chain,
            tree,
            arm,
            table,
            joints,
            hand_colliders,
            arm_bodies,
            object,
            object_colliders,
            object_com_height: cfg.object_com_height,
            object_push_z: cfg.object_push_z,
            object_height: cfg.object_height,
            q_target: PANDA_READY,
            tip_yaw: None,
            pusher_reach: 0.0,
            pusher_parts: Vec::new(),
            stiffness: cfg.motor_stiffness,
            damping: cfg.motor_damping,
            ik: IkOptions::default(),
            time: 0.0,
            steps: 0,
        };
        world.set_arm_configuration(&PANDA_READY);
        // The hand is symmetric under a half turn about the tip's axis, so it pushes alike with
        // either side: the larger reach of the two is the pusher's front.
        world.pusher_reach = world
            .measure_pusher_reach(1.0)
            .max(world.measure_pusher_reach(-1.0));
        let boxes = world.hand_boxes();
        world.pusher_parts = world
            .hand_colliders
            .clone()
            .iter()
            .zip(&boxes)
            .map(|(c, b)| {
                (
                    world
                        .collider_reach(*c, 1.0)
                        .max(world.collider_reach(*c, -1.0)),
                    b.bottom_m,
                )
            })
            .collect();
        world.reset_object(0.5, 0.0, 0.0);
        Ok(world)
    }

    /// Places the arm at `q` at rest (joint coordinates set directly), targets included.
    pub fn set_arm_configuration(&mut self, q: &[f64; 7]) {
        let (mb, _) = self.physics.multibody_joints.get_mut(self.arm).unwrap();
        let mut disp = vec![0.0f32; mb.ndofs()];
        // (offset in the generalized coordinates, current angle) of every link's joint.
        let mut offset = 0;
        let current: Vec<(usize, f32)> = mb
            .links()
            .map(|l| {
                let n = l.joint.ndofs();
                let r = (offset, if n > 0 { l.joint.coords()[3] } else { 0.0 });
                offset += n;
                r
            })
            .collect();
        for (j, &target) in self.joints.iter().zip(q) {
            let (off, now) = current[j.link];
            disp[off] = target as f32 - now;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.physics.bodies, true);
        mb.update_rigid_bodies(&mut self.physics.bodies, false);
        self.q_target = *q;
        self.set_joint_targets(q);
    }

    /// The hand's farthest point (fingers or palm) ahead of the tip along the tip frame's x
    /// axis (`sign` 1) or behind it (`sign` -1), from the collision shapes. With the tip pointing
    /// down and yawed to the push direction, that is the pusher's front. (The palm is only 37 mm
    /// above the tip, so at half the height of a 10 cm cube it is the palm that meets the object.)
    pub fn measure_pusher_reach(&self, sign: f64) -> f64 {
        self.hand_colliders
            .iter()
            .map(|c| self.collider_reach(*c, sign))
            .fold(0.0, f64::max)
    }

    /// How far hand collider `c` reaches ahead of the tip along the tip frame's x (`sign` 1) or
    /// behind it (-1): the support point of its shape in that direction.
    fn collider_reach(&self, c: ColliderHandle, sign: f64) -> f64 {
        let tip = self.chain.forward(&self.joint_positions());
        let dir = tip.rotation * (nalgebra::Vector3::x() * sign);
        let world_dir = Vector::new(dir.x as f32, dir.y as f32, dir.z as f32);
        let col = &self.physics.colliders[c];
        let Some(support) = col.shape().as_support_map() else {
            return 0.0;
        };
        let pose = self.collider_pose(col);
        let local_dir = pose.rotation.inverse() * world_dir;
        let w = pose.transform_point(support.local_support_point(local_dir));
        let local = tip.inverse() * Point3::new(w.x as f64, w.y as f64, w.z as f64);
        local.x * sign
    }

    /// The hand's collision shapes as boxes in the push frame at the tip (x along the tip frame's
    /// x, y along its y, heights above the tip; each box's top is its own, not the arm's): what
    /// `planar::PANDA_HAND` models.
    pub fn hand_boxes(&self) -> Vec<planar::PusherBox> {
        let tip = self.chain.forward(&self.joint_positions());
        let inv = tip.inverse();
        self.hand_colliders
            .iter()
            .map(|c| {
                let col = &self.physics.colliders[*c];
                let pose = self.collider_pose(col);
                let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
                for v in col.shape().compute_local_aabb().vertices() {
                    let w = pose.transform_point(v);
                    let l = inv * Point3::new(w.x as f64, w.y as f64, w.z as f64);
                    for k in 0..3 {
                        lo[k] = lo[k].min(l[k]);
                        hi[k] = hi[k].max(l[k]);
                    }
                }
                // The tip frame's z points down: a height above the tip is -z.
                planar::PusherBox {
                    x: [lo[0], hi[0]],
                    y: [lo[1], hi[1]],
                    bottom_m: -hi[2],
                    top_m: -lo[2],
                }
            })
            .collect()
    }

    /// How far hand shape `k` (an index into [`Self::hand_boxes`]) reaches ahead of the tip
    /// along the tip frame's x (`sign` 1) or behind it (`sign` -1), at `height` above the tip and
    /// `y` to its side (tip frame): the shape itself, not its bounding box, by a ray cast towards
    /// the tip. `None` where the shape is not at that height and side. The palm is a hull that
    /// narrows towards its bottom, which its box in [`Self::hand_boxes`] does not show.
    pub fn hand_front_at(&self, k: usize, height: f64, y: f64, sign: f64) -> Option<f64> {
        const FROM_M: f64 = 0.3;
        let tip = self.chain.forward(&self.joint_positions());
        let col = &self.physics.colliders[*self.hand_colliders.get(k)?];
        let o = tip * Point3::new(sign * FROM_M, y, -height);
        let d = tip.rotation * (nalgebra::Vector3::x() * -sign);
        let ray = Ray::new(
            Vector::new(o.x as f32, o.y as f32, o.z as f32),
            Vector::new(d.x as f32, d.y as f32, d.z as f32),
        );
        col.shape()
            .cast_ray(&self.collider_pose(col), &ray, 2.0 * FROM_M as f32, true)
            .map(|t| FROM_M - t as f64)
    }

    /// Where a collider is now. Collider poses follow their bodies only at the next step, so
    /// this composes the body's pose with the collider's: right after a reset too.
    pub fn collider_pose(&self, col: &Collider) -> Pose {
        let body = col.parent().and_then(|b| self.physics.bodies.get(b));
        body.map_or(*col.position(), |b| {
            *b.position() * col.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY)
        })
    }

    /// The larger of [`Self::measure_pusher_reach`] ahead and behind.
    pub fn pusher_reach(&self) -> f64 {
        self.pusher_reach
    }

    /// The reach of the hand parts that come below the object's top with the tip at `push_z`:
    /// on the cube pushed under the palm only the fingers push. With no part below the top, the
    /// lowest part's.
    pub fn pusher_reach_at(&self, push_z: f64) -> f64 {
        let top = self.object_height;
        let touching = self
            .pusher_parts
            .iter()
            .filter(|(_, bottom)| push_z + bottom < top)
            .map(|(r, _)| *r)
            .fold(f64::NEG_INFINITY, f64::max);
        if touching.is_finite() {
            touching
        } else {
            self.pusher_parts
                .iter()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(self.pusher_reach, |p| p.0)
        }
    }

    /// Hold the tip at this yaw from now on (None: free).
    pub fn set_tip_yaw(&mut self, yaw: Option<f64>) {
        self.tip_yaw = yaw;
    }

    /// Degrees of freedom of the arm's multibody (7: the hand and fingers are lumped into link 7).
    pub fn arm_dofs(&self) -> usize {
        self.physics
            .multibody_joints
            .get(self.arm)
            .map_or(0, |(mb, _)| mb.ndofs())
    }

    /// The arm's joint angles as simulated.
    pub fn joint_positions(&self) -> [f64; 7] {
        let (mb, _) = self.physics.multibody_joints.get(self.arm).unwrap();
        let mut q = [0.0; 7];
        for (i, j) in self.joints.iter().enumerate() {
            q[i] = mb.link(j.link).unwrap().joint.coords()[3] as f64;
        }
        q
    }

    pub fn joint_targets(&self) -> [f64; 7] {
        self.q_target
    }

    /// Sets new joint targets (clamped to the limits).
    pub fn set_joint_targets(&mut self, q: &[f64; 7]) {
        let (k, d) = (self.stiffness, self.damping);
        let dt = self.physics.integration_parameters.dt as f64;
        let (mb, _) = self.physics.multibody_joints.get_mut(self.arm).unwrap();
        for (i, (j, qt)) in self.joints.iter().zip(q).enumerate() {
            let jl = &self.chain.joints[i];
            let v = qt.clamp(jl.lower, jl.upper);
            // Velocity feed-forward: the target's own rate, so a moving target is tracked
            // without the lag a pure position servo has.
            let rate = (v - self.q_target[i]) / dt;
            self.q_target[i] = v;
            mb.link_mut(j.link).unwrap().joint.data.set_motor(
                JointAxis::AngX,
                v as f32,
                rate as f32,
                k,
                d,
            );
        }
        // A multibody reached through `MultibodyJointSet::get_mut` is not woken (impulse joints'
        // `get_mut` takes a `wake_up` flag, multibodies' has none), and a sleeping multibody's
        // links are left out of the solver: new motor targets would never move the arm.
        self.wake_arm();
    }

    /// Wakes every link of the arm (a multibody sleeps and wakes as a whole).
    pub fn wake_arm(&mut self) {
        for (_, h) in &self.arm_bodies {
            if let Some(b) = self.physics.bodies.get_mut(*h) {
                b.wake_up(true);
            }
        }
    }

    /// Wakes the object, so that what touches it next moves it at once.
    pub fn wake_object(&mut self) {
        if let Some(b) = self.physics.bodies.get_mut(self.object) {
            b.wake_up(true);
        }
    }

    /// Whether the arm and the object are asleep: rapier found them at rest, and stepping
    /// changes nothing until something wakes them.
    pub fn at_rest(&self) -> bool {
        // The arm's root is fixed, and rapier never puts a fixed body to sleep.
        let asleep = |h: &RigidBodyHandle| {
            self.physics
                .bodies
                .get(*h)
                .is_none_or(|b| b.is_fixed() || b.is_sleeping())
        };
        self.arm_bodies.iter().all(|(_, h)| asleep(h)) && asleep(&self.object)
    }

    /// Finger-tip position commanded by IK: solves for `tip` (pointing down) from the current
    /// targets and sets the new targets. Returns false (targets unchanged) if IK fails.
    pub fn command_tip(&mut self, tip: [f64; 3]) -> bool {
        match self.chain.solve_ik(
            Point3::new(tip[0], tip[1], tip[2]),
            self.tip_yaw,
            &self.q_target,
            &self.ik,
        ) {
            Ok(sol) => {
                let q: [f64; 7] = sol.q.try_into().unwrap();
                self.set_joint_targets(&q);
                true
            }
            Err(_) => false,
        }
    }

    /// The yaw of the tip frame's x axis in the world, at the joint targets.
    pub fn tip_yaw(&self) -> f64 {
        let x = self.chain.forward(&self.q_target).rotation * nalgebra::Vector3::x();
        x.y.atan2(x.x)
    }

    /// The finger tip's simulated position (forward kinematics of the simulated joints).
    pub fn tip_position(&self) -> [f64; 3] {
        let p = self
            .chain
            .forward(&self.joint_positions())
            .translation
            .vector;
        [p.x, p.y, p.z]
    }

    /// A new world from `cfg` with the object at (x, y, theta) and the arm at its ready pose, as
    /// at start-up; only the clock goes on. What happens after a restart does not depend on what
    /// happened before it (rapier's contact caches, islands and pair order are new too), so a
    /// trial started by a reset plays out the same wherever it runs in a sequence of trials.
    pub fn restart(
        &mut self,
        cfg: &WorldConfig,
        x: f64,
        y: f64,
        theta: f64,
    ) -> Result<(), WorldError> {
        let (time, steps) = (self.time, self.steps);
        *self = World::new(cfg)?;
        (self.time, self.steps) = (time, steps);
        self.reset_object(x, y, theta);
        Ok(())
    }

    /// Puts the object at rest at (x, y, theta) on the table.
    pub fn reset_object(&mut self, x: f64, y: f64, theta: f64) {
        let body = self.physics.bodies.get_mut(self.object).unwrap();
        let pose = Pose::from_parts(
            Vector::new(x as f32, y as f32, self.object_com_height as f32 + 1e-4),
            Rotation::from_rotation_z(theta as f32),
        );
        body.set_position(pose, true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(Vector::ZERO, true);
    }

    /// Object pose: position, and the rotation as a quaternion (x, y, z, w).
    pub fn object_pose(&self) -> ([f64; 3], [f64; 4]) {
        let b = self.physics.bodies.get(self.object).unwrap();
        let t = b.translation();
        let r = b.rotation();
        (
            [t.x as f64, t.y as f64, t.z as f64],
            [r.x as f64, r.y as f64, r.z as f64, r.w as f64],
        )
    }

    /// SE(2) state (x, y, yaw) of the object.
    pub fn object_pose2d(&self) -> Pose2 {
        let (p, q) = self.object_pose();
        let [x, y, z, w] = q;
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        Pose2::new(p[0], p[1], yaw)
    }

    /// Tilt of the object's z axis from the world's z (rad).
    pub fn object_tilt(&self) -> f64 {
        let b = self.physics.bodies.get(self.object).unwrap();
        let z = *b.rotation() * Vector::Z;
        (z.z as f64).clamp(-1.0, 1.0).acos()
    }

    /// Whether rapier found the object moving fast enough this step for a continuous sweep (it
    /// sweeps only where [`WorldConfig::ccd`] is on).
    pub fn object_ccd_active(&self) -> bool {
        self.physics
            .bodies
            .get(self.object)
            .unwrap()
            .is_ccd_active()
    }

    pub fn object_com_height(&self) -> f64 {
        self.object_com_height
    }

    /// The object's height when resting on the table.
    pub fn object_height(&self) -> f64 {
        self.object_height
    }

    /// The default finger-tip height for pushes on this object.
    pub fn object_push_z(&self) -> f64 {
        self.object_push_z
    }

    /// Whether the hand pressed on the object in the last step: a contact that carried an
    /// impulse. rapier makes predictive contacts out to [`PREDICTION_DISTANCE_M`], so a hand part
    /// that close to the object counts as touching it.
    pub fn hand_touches_object(&self) -> bool {
        self.hand_colliders
            .iter()
            .any(|h| self.presses_on_object(*h))
    }

    /// Which of the hand's collision shapes pressed on the object in the last step (as
    /// [`World::hand_touches_object`] counts it), by their index in [`World::hand_boxes`].
    pub fn hand_shapes_touching_object(&self) -> Vec<usize> {
        (0..self.hand_colliders.len())
            .filter(|&k| self.presses_on_object(self.hand_colliders[k]))
            .collect()
    }

    /// Where the table holds the object up: the world (x, y) of every object-table contact point
    /// that carried an impulse in the last step.
    pub fn object_support_points(&self) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for o in &self.object_colliders {
            for pair in self.physics.narrow_phase.contact_pairs_with(*o) {
                let other = if pair.collider1 == *o {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if self.physics.colliders.get(other).and_then(|c| c.parent()) != Some(self.table) {
                    continue;
                }
                let col = &self.physics.colliders[pair.collider1];
                for m in pair.manifolds() {
                    for c in m.points.iter().filter(|c| c.data.impulse > 0.0) {
                        let p = col.position().transform_point(c.local_p1);
                        out.push([p.x as f64, p.y as f64]);
                    }
                }
            }
        }
        out
    }

    /// Whether collider `c` pressed on any of the object's colliders in the last step.
    fn presses_on_object(&self, c: ColliderHandle) -> bool {
        self.object_colliders.iter().any(|o| {
            self.physics
                .narrow_phase
                .contact_pair(c, *o)
                .is_some_and(|p| p.total_impulse_magnitude() > 1e-6)
        })
    }

    /// Simulated time (s) and steps since the world was made.
    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The fixed time step (s).
    pub fn dt(&self) -> f64 {
        self.physics.integration_parameters.dt as f64
    }

    /// The arm's kinematic chain (base to finger tip) from the URDF.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Every link and joint of the arm's URDF (the simulated bodies are the links left after
    /// lumping; see [`Self::arm_link_poses`]).
    pub fn tree(&self) -> &Tree {
        &self.tree
    }

    /// Each arm link's name and pose in the world: position and rotation (x, y, z, w).
    pub fn arm_link_poses(&self) -> Vec<(&str, [f64; 3], [f64; 4])> {
        self.arm_bodies
            .iter()
            .map(|(name, h)| {
                let b = &self.physics.bodies[*h];
                let (t, r) = (b.translation(), b.rotation());
                (
                    name.as_str(),
                    [t.x as f64, t.y as f64, t.z as f64],
                    [r.x as f64, r.y as f64, r.z as f64, r.w as f64],
                )
            })
            .collect()
    }

    /// The arm's simulated mass without its fixed base link (kg).
    pub fn arm_mass(&self) -> f64 {
        self.arm_bodies
            .iter()
            .filter(|(_, h)| !self.physics.bodies[*h].is_fixed())
            .map(|(_, h)| self.physics.bodies[*h].mass() as f64)
            .sum()
    }

    /// How many collision shapes make up the hand and fingers (the pusher).
    pub fn hand_shape_count(&self) -> usize {
        self.hand_colliders.len()
    }

    /// Keeps every body awake from now on (`bench sim`'s figure for a scene about to move).
    pub fn never_sleep(&mut self) {
        for (_, b) in self.physics.bodies.iter_mut() {
            *b.activation_mut() = RigidBodyActivation::cannot_sleep();
        }
    }

    pub fn step(&mut self) {
        self.physics.step();
        self.steps += 1;
        self.time = self.steps as f64 * self.physics.integration_parameters.dt as f64;
    }

    /// A step of an idle node: with the world at rest only the clock moves; a world not at rest
    /// is stepped. Stepping a world at rest still changed what the next push did (with Coulomb
    /// friction, a 5 cm cube push after 3 s of idle steps ended 5e-4 rad and 2e-5 m from the same
    /// push without them), and a push must not depend on how long the node sat idle.
    pub fn idle_step(&mut self) {
        if self.at_rest() {
            self.steps += 1;
            self.time = self.steps as f64 * self.physics.integration_parameters.dt as f64;
        } else {
            self.step();
        }
    }

    /// A hash of every body's pose bits: equal hashes mean bit-identical states.
    pub fn state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf29ce484222325;
        let mut eat = |v: f32| {
            for b in v.to_bits().to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        for (_, b) in self.physics.bodies.iter() {
            let p = b.position();
            for v in [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
            ] {
                eat(v);
            }
        }
        h
    }
}
