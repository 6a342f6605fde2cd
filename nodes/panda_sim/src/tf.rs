//! The URDF's kinematic tree as tf2 frames, by robot_state_publisher's convention: one frame per
//! link, one transform parent -> child per joint; a fixed joint's never changes, a moving joint's
//! follows its position.
use crate::kinematics::pose;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;
use std::collections::{HashMap, HashSet};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TreeError {
    #[error(
        "joint {0} has type {1}; a tf tree takes fixed, revolute, continuous and prismatic joints"
    )]
    JointType(String, String),
    #[error("joint {joint} names link {link}, which the URDF does not have")]
    NoLink { joint: String, link: String },
    #[error("link {0} is the child of more than one joint")]
    TwoParents(String),
    #[error("the URDF's links are not one tree: roots {0:?}")]
    Roots(Vec<String>),
    #[error("joint {0} mimics joint {1}, which the URDF does not have")]
    NoMimicked(String, String),
}

/// How a joint moves its child.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    Fixed,
    /// Revolute and continuous: a turn about the axis (rad).
    Turn(Unit<Vector3<f64>>),
    /// Prismatic: a slide along the axis (m).
    Slide(Unit<Vector3<f64>>),
}

/// A joint's `<mimic>`: position = multiplier * the mimicked joint's + offset.
#[derive(Debug, Clone, PartialEq)]
pub struct Mimic {
    pub joint: String,
    pub multiplier: f64,
    pub offset: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TreeJoint {
    pub name: String,
    pub parent: String,
    pub child: String,
    /// The child's frame in the parent's at joint position 0 (the joint's `<origin>`).
    pub origin: Isometry3<f64>,
    pub motion: Motion,
    pub mimic: Option<Mimic>,
}

impl TreeJoint {
    pub fn is_fixed(&self) -> bool {
        self.motion == Motion::Fixed
    }

    /// The child's frame in the parent's with the joint at `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.motion {
            Motion::Fixed => self.origin,
            Motion::Turn(axis) => self.origin * UnitQuaternion::from_axis_angle(&axis, q),
            Motion::Slide(axis) => self.origin * Translation3::from(axis.into_inner() * q),
        }
    }
}

/// Every joint of a URDF, ordered so that a joint's parent link is the root or the child of an
/// earlier joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    pub root: String,
    pub joints: Vec<TreeJoint>,
}

impl Tree {
    pub fn from_robot(robot: &urdf_rs::Robot) -> Result<Tree, TreeError> {
        let links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let mut children = HashSet::new();
        for j in &robot.joints {
            for link in [&j.parent.link, &j.child.link] {
                if !links.contains(link.as_str()) {
                    return Err(TreeError::NoLink {
                        joint: j.name.clone(),
                        link: link.clone(),
                    });
                }
            }
            if !children.insert(j.child.link.as_str()) {
                return Err(TreeError::TwoParents(j.child.link.clone()));
            }
            if let Some(m) = &j.mimic {
                if !robot.joints.iter().any(|o| o.name == m.joint) {
                    return Err(TreeError::NoMimicked(j.name.clone(), m.joint.clone()));
                }
            }
        }
        let roots: Vec<String> = robot
            .links
            .iter()
            .filter(|l| !children.contains(l.name.as_str()))
            .map(|l| l.name.clone())
            .collect();
        let [root] = roots.as_slice() else {
            return Err(TreeError::Roots(roots));
        };
        // Breadth first from the root; with one parent per link and one root, a link left over
        // sits on a cycle.
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut frontier = vec![root.as_str()];
        while let Some(link) = frontier.pop() {
            for j in robot.joints.iter().filter(|j| j.parent.link == link) {
                let axis = || Unit::new_normalize(Vector3::from(j.axis.xyz.0));
                let motion = match j.joint_type {
                    urdf_rs::JointType::Fixed => Motion::Fixed,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        Motion::Turn(axis())
                    }
                    urdf_rs::JointType::Prismatic => Motion::Slide(axis()),
                    ref other => {
                        return Err(TreeError::JointType(j.name.clone(), format!("{other:?}")))
                    }
                };
                let mimic = j.mimic.as_ref().map(|m| Mimic {
                    joint: m.joint.clone(),
                    multiplier: m.multiplier.unwrap_or(1.0),
                    offset: m.offset.unwrap_or(0.0),
                });
                joints.push(TreeJoint {
                    name: j.name.clone(),
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    origin: pose(&j.origin),
                    motion,
                    mimic,
                });
                frontier.push(j.child.link.as_str());
            }
        }
        if joints.len() != robot.joints.len() {
            let reached: HashSet<&str> = joints.iter().map(|j| j.child.as_str()).collect();
            let cut: Vec<String> = robot
                .joints
                .iter()
                .filter(|j| !reached.contains(j.child.link.as_str()))
                .map(|j| j.child.link.clone())
                .collect();
            return Err(TreeError::Roots([vec![root.clone()], cut].concat()));
        }
        Ok(Tree {
            root: root.clone(),
            joints,
        })
    }

    pub fn fixed(&self) -> impl Iterator<Item = &TreeJoint> {
        self.joints.iter().filter(|j| j.is_fixed())
    }

    pub fn moving(&self) -> impl Iterator<Item = &TreeJoint> {
        self.joints.iter().filter(|j| !j.is_fixed())
    }

    /// Every moving joint's position: from `known` by name, else a mimic joint's from the joint
    /// it mimics, else 0 (the joint's zero position, where the URDF's origin puts the child).
    pub fn positions(&self, known: &HashMap<String, f64>) -> HashMap<String, f64> {
        let mut q: HashMap<String, f64> = HashMap::new();
        for j in self.moving() {
            let v = match (known.get(&j.name), &j.mimic) {
                (Some(v), _) => *v,
                (None, Some(m)) => {
                    m.multiplier * known.get(&m.joint).copied().unwrap_or(0.0) + m.offset
                }
                (None, None) => 0.0,
            };
            q.insert(j.name.clone(), v);
        }
        q
    }

    /// Every link's pose in the root's frame (the root first, then in joint order), the moving
    /// joints at `q` (missing ones at 0).
    pub fn link_poses(&self, q: &HashMap<String, f64>) -> Vec<(&str, Isometry3<f64>)> {
        let mut at: HashMap<&str, Isometry3<f64>> =
            HashMap::from([(self.root.as_str(), Isometry3::identity())]);
        let mut out = vec![(self.root.as_str(), Isometry3::identity())];
        for j in &self.joints {
            let t = at[j.parent.as_str()] * j.transform(q.get(&j.name).copied().unwrap_or(0.0));
            at.insert(j.child.as_str(), t);
            out.push((j.child.as_str(), t));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROBOT: &str = r#"<robot name="r">
      <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="ab" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/></joint>
      <joint name="bc" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0 1 0"/><axis xyz="0 0 1"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <joint name="bd" type="prismatic"><parent link="b"/><child link="d"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="1" effort="1" velocity="1"/><mimic joint="bc" multiplier="0.5" offset="0.1"/></joint>
    </robot>"#;

    #[test]
    fn joints_come_root_first_with_their_motion() {
        let tree = Tree::from_robot(&urdf_rs::read_from_string(ROBOT).unwrap()).unwrap();
        assert_eq!(tree.root, "a");
        assert_eq!(
            tree.fixed().map(|j| j.name.as_str()).collect::<Vec<_>>(),
            ["ab"]
        );
        assert_eq!(tree.moving().count(), 2);
        let q = tree.positions(&HashMap::from([(
            "bc".to_string(),
            std::f64::consts::FRAC_PI_2,
        )]));
        assert!((q["bd"] - (0.5 * std::f64::consts::FRAC_PI_2 + 0.1)).abs() < 1e-12);
        let poses: HashMap<&str, Isometry3<f64>> = tree.link_poses(&q).into_iter().collect();
        assert!((poses["c"].translation.vector - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((poses["c"].rotation * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert!((poses["d"].translation.vector - Vector3::new(1.0, 0.0, q["bd"])).norm() < 1e-12);
    }

    #[test]
    fn a_forest_or_a_link_with_two_parents_is_refused() {
        let two_roots = ROBOT.replace(r#"<link name="d"/>"#, r#"<link name="d"/><link name="e"/>"#);
        assert_eq!(
            Tree::from_robot(&urdf_rs::read_from_string(&two_roots).unwrap()),
            Err(TreeError::Roots(vec!["a".into(), "e".into()]))
        );
        let two_parents = ROBOT.replace(r#"<child link="d"/>"#, r#"<child link="c"/>"#);
        assert_eq!(
            Tree::from_robot(&urdf_rs::read_from_string(&two_parents).unwrap()),
            Err(TreeError::TwoParents("c".into()))
        );
    }
}
