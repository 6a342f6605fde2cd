//! Kinematics of a serial URDF chain: forward kinematics, the geometric Jacobian, and
//! damped-least-squares inverse kinematics for the finger tip with joint limits, holding the tool
//! pointing down (yaw free or fixed).
use nalgebra::{
    DMatrix, DVector, Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3, Vector6,
};
use rapier3d_urdf::urdf_rs;
use std::collections::HashMap;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    #[error("URDF: {0}")]
    Urdf(String),
    #[error("no chain from {base} to {tip}: {why}")]
    NoChain {
        base: String,
        tip: String,
        why: String,
    },
    #[error(
        "joint {0} has type {1}; only revolute and fixed joints are supported in the arm chain"
    )]
    JointType(String, String),
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IkError {
    #[error("target has a non-finite coordinate")]
    NonFinite,
    #[error("no solution within {iterations} iterations: position error {position_error_m:.4} m, orientation error {orientation_error_rad:.4} rad")]
    NotConverged {
        iterations: usize,
        position_error_m: f64,
        orientation_error_rad: f64,
    },
}

/// One actuated joint of the chain.
#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    /// Transform from the previous joint's frame (after its rotation) to this joint's frame,
    /// fixed joints in between folded in.
    pub origin: Isometry3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub lower: f64,
    pub upper: f64,
    pub max_velocity: f64,
}

/// The actuated joints from `base` to `tip`, and the fixed transform from the last one to the tip.
#[derive(Debug, Clone)]
pub struct Chain {
    pub base: String,
    pub tip: String,
    pub joints: Vec<Joint>,
    pub tip_offset: Isometry3<f64>,
}

pub(crate) fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl Chain {
    pub fn from_urdf_file(path: &Path, base: &str, tip: &str) -> Result<Chain, ChainError> {
        let robot = urdf_rs::read_file(path)
            .map_err(|e| ChainError::Urdf(format!("{}: {e}", path.display())))?;
        Self::from_robot(&robot, base, tip)
    }

    pub fn from_robot(robot: &urdf_rs::Robot, base: &str, tip: &str) -> Result<Chain, ChainError> {
        let by_child: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let j = by_child.get(link).ok_or_else(|| ChainError::NoChain {
                base: base.into(),
                tip: tip.into(),
                why: format!("link {link} has no parent joint"),
            })?;
            path.push(*j);
            link = j.parent.link.as_str();
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut pending = Isometry3::identity();
        for j in path {
            let origin = pending * pose(&j.origin);
            match j.joint_type {
                urdf_rs::JointType::Fixed => pending = origin,
                urdf_rs::JointType::Revolute => {
                    let [ax, ay, az] = j.axis.xyz.0;
                    joints.push(Joint {
                        name: j.name.clone(),
                        origin,
                        axis: Unit::new_normalize(Vector3::new(ax, ay, az)),
                        lower: j.limit.lower,
                        upper: j.limit.upper,
                        max_velocity: j.limit.velocity,
                    });
                    pending = Isometry3::identity();
                }
                ref other => {
                    return Err(ChainError::JointType(j.name.clone(), format!("{other:?}")))
                }
            }
        }
        Ok(Chain {
            base: base.into(),
            tip: tip.into(),
            joints,
            tip_offset: pending,
        })
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn lower(&self) -> DVector<f64> {
        DVector::from_iterator(self.dof(), self.joints.iter().map(|j| j.lower))
    }

    pub fn upper(&self) -> DVector<f64> {
        DVector::from_iterator(self.dof(), self.joints.iter().map(|j| j.upper))
    }

    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.iter()
            .zip(&self.joints)
            .all(|(v, j)| *v >= j.lower - 1e-9 && *v <= j.upper + 1e-9)
    }

    /// Poses (in the base frame) of every joint frame, after its rotation, and of the tip.
    pub fn forward_all(&self, q: &[f64]) -> (Vec<Isometry3<f64>>, Isometry3<f64>) {
        assert_eq!(q.len(), self.dof(), "joint vector length");
        let mut t = Isometry3::identity();
        let mut frames = Vec::with_capacity(self.dof());
        for (j, &v) in self.joints.iter().zip(q) {
            t = t * j.origin * UnitQuaternion::from_axis_angle(&j.axis, v);
            frames.push(t);
        }
        (frames, t * self.tip_offset)
    }

    /// Pose of the tip in the base frame.
    pub fn forward(&self, q: &[f64]) -> Isometry3<f64> {
        self.forward_all(q).1
    }

    /// Geometric Jacobian of the tip (rows: linear x, y, z, then angular x, y, z), base frame.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let (frames, tip) = self.forward_all(q);
        let p = tip.translation.vector;
        let mut jac = DMatrix::zeros(6, self.dof());
        for (i, (f, j)) in frames.iter().zip(&self.joints).enumerate() {
            let a = f.rotation * j.axis.into_inner();
            let lin = a.cross(&(p - f.translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&a);
        }
        jac
    }

    /// Damped-least-squares IK for the tip position `target` with the tip's z axis along
    /// `-z` of the base (pointing down at the table). `yaw`, if given, also fixes the rotation
    /// about that axis. Starts from `q0`; joint limits always hold.
    pub fn solve_ik(
        &self,
        target: Point3<f64>,
        yaw: Option<f64>,
        q0: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        let first = self.solve_ik_from(target, yaw, q0, opts);
        if first.is_ok() || matches!(first, Err(IkError::NonFinite)) || self.dof() == 0 {
            return first;
        }
        // A local minimum against a joint limit: try again with the base joint turned toward the
        // target (deterministic, so the same inputs give the same answer).
        let mut seed = q0.to_vec();
        seed[0] = target
            .y
            .atan2(target.x)
            .clamp(self.joints[0].lower, self.joints[0].upper);
        self.solve_ik_from(target, yaw, &seed, opts).or(first)
    }

    fn solve_ik_from(
        &self,
        target: Point3<f64>,
        yaw: Option<f64>,
        q0: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        if !target.coords.iter().all(|v| v.is_finite())
            || yaw.is_some_and(|y| !y.is_finite())
            || q0.iter().any(|v| !v.is_finite())
        {
            return Err(IkError::NonFinite);
        }
        let n = self.dof();
        let (lo, hi) = (self.lower(), self.upper());
        let mut q = DVector::from_column_slice(q0);
        for i in 0..n {
            q[i] = q[i].clamp(lo[i], hi[i]);
        }
        let mid = (&lo + &hi) * 0.5;
        // Tool z down, rotated by yaw about the world z.
        let goal_rot = yaw.map(|y| {
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let mut last = (f64::INFINITY, f64::INFINITY);
        for it in 0..opts.max_iterations {
            let tip = self.forward(q.as_slice());
            let e_pos = target.coords - tip.translation.vector;
            let tool_z = tip.rotation * Vector3::z();
            let down = -Vector3::z();
            let e_rot = match goal_rot {
                // Yaw free: turn the tool's z onto -z about their common normal (no yaw component).
                None => {
                    let c = tool_z.cross(&down);
                    match (tool_z.dot(&down) >= 0.0, c.norm() > 1e-6) {
                        (true, _) => c,
                        (false, true) => c.normalize(),
                        (false, false) => Vector3::x(), // pointing straight up: any tilt axis will do
                    }
                }
                Some(g) => (g * tip.rotation.inverse()).scaled_axis(),
            };
            let ang_err = if goal_rot.is_some() {
                e_rot.norm()
            } else {
                tool_z.angle(&down)
            };
            last = (e_pos.norm(), ang_err);
            if last.0 < opts.position_tolerance_m && last.1 < opts.orientation_tolerance_rad {
                return Ok(IkSolution {
                    q: q.as_slice().to_vec(),
                    iterations: it,
                    position_error_m: last.0,
                    orientation_error_rad: last.1,
                });
            }
            // Bounded task-space step keeps the linearisation honest far from the target.
            let scale = (opts.max_step_m / e_pos.norm().max(1e-12)).min(1.0);
            let e = Vector6::new(
                e_pos.x * scale,
                e_pos.y * scale,
                e_pos.z * scale,
                e_rot.x,
                e_rot.y,
                e_rot.z,
            );
            // Damping and the null-space pull fade out near the target, so the last steps are
            // plain Gauss-Newton and converge quickly instead of stalling at the damped fixpoint.
            let fade = ((last.0 + 0.1 * last.1) / 0.01).min(1.0);
            let damping = (opts.damping * fade).max(1e-4);
            let jac = self.jacobian(q.as_slice());
            let jjt = &jac * jac.transpose() + DMatrix::identity(6, 6) * (damping * damping);
            let Some(inv) = jjt.try_inverse() else { break };
            let pinv = jac.transpose() * inv;
            let mut dq = &pinv * DVector::from_column_slice(e.as_slice());
            // Null-space pull toward mid-range keeps the arm away from its limits.
            let null = DMatrix::identity(n, n) - &pinv * &jac;
            dq += null * ((&mid - &q) * (opts.nullspace_gain * fade));
            q += dq;
            for i in 0..n {
                q[i] = q[i].clamp(lo[i], hi[i]);
            }
        }
        Err(IkError::NotConverged {
            iterations: opts.max_iterations,
            position_error_m: last.0,
            orientation_error_rad: last.1,
        })
    }
}

#[derive(Debug, Clone)]
pub struct IkOptions {
    pub max_iterations: usize,
    pub position_tolerance_m: f64,
    pub orientation_tolerance_rad: f64,
    pub damping: f64,
    pub max_step_m: f64,
    pub nullspace_gain: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 300,
            position_tolerance_m: 1e-5,
            orientation_tolerance_rad: 1e-4,
            damping: 0.02,
            max_step_m: 0.05,
            nullspace_gain: 0.05,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub iterations: usize,
    pub position_error_m: f64,
    pub orientation_error_rad: f64,
}

/// The Panda's "ready" configuration (libfranka's default start pose).
pub const PANDA_READY: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];
