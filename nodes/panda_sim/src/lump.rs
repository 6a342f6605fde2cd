//! Lumping rigidly attached links into their parent before the URDF becomes a multibody, as
//! PyBullet's `URDF_MERGE_FIXED_LINKS` and MuJoCo's `fusestatic` do. Every link of a rapier
//! multibody costs a Jacobian and two quadratic forms in the mass matrix each step, whether its
//! joint moves or not; the Panda's hand and closed fingers ride on link 7 and need none of that.
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs::{self, Inertia, Inertial, JointType, Mass, Pose, Robot, Vec3};

fn iso(p: &Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn pose(t: &Isometry3<f64>) -> Pose {
    let (r, p, y) = t.rotation.euler_angles();
    let v = t.translation.vector;
    Pose {
        xyz: Vec3([v.x, v.y, v.z]),
        rpy: Vec3([r, p, y]),
    }
}

fn inertia_matrix(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// The combined inertial of `a` (in its link's frame) and `b` placed at `b_in_a`.
pub fn combine_inertials(a: &Inertial, b: &Inertial, b_in_a: &Isometry3<f64>) -> Inertial {
    let (ma, mb) = (a.mass.value, b.mass.value);
    let m = ma + mb;
    if mb <= 0.0 {
        return a.clone();
    }
    let (ta, tb) = (iso(&a.origin), b_in_a * iso(&b.origin));
    let (ca, cb) = (ta.translation.vector, tb.translation.vector);
    let com = if m > 0.0 { (ca * ma + cb * mb) / m } else { ca };
    // Each body's inertia about its own centre, rotated into the link frame, then moved to
    // the common centre (parallel axes).
    let shift = |mass: f64, d: Vector3<f64>| {
        (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
    };
    let ra = ta.rotation.to_rotation_matrix().into_inner();
    let rb = tb.rotation.to_rotation_matrix().into_inner();
    let i = ra * inertia_matrix(&a.inertia) * ra.transpose()
        + rb * inertia_matrix(&b.inertia) * rb.transpose()
        + shift(ma, ca - com)
        + shift(mb, cb - com);
    Inertial {
        origin: Pose {
            xyz: Vec3([com.x, com.y, com.z]),
            rpy: Vec3([0.0, 0.0, 0.0]),
        },
        mass: Mass { value: m },
        inertia: Inertia {
            ixx: i[(0, 0)],
            ixy: i[(0, 1)],
            ixz: i[(0, 2)],
            iyy: i[(1, 1)],
            iyz: i[(1, 2)],
            izz: i[(2, 2)],
        },
    }
}

/// Which links a lumped link's collision elements came from, in order.
#[derive(Debug, Clone)]
pub struct Lumped {
    pub robot: Robot,
    /// For every link of `robot`: the source link of each of its collision elements.
    pub collision_sources: Vec<Vec<String>>,
}

/// Merges every child joined to its parent by a fixed joint, and by the joints named in
/// `freeze` (held at their zero position), into the parent: mass properties combined,
/// collision and visual elements moved with their poses composed, grandchildren re-attached.
pub fn lump_fixed_links(robot: &Robot, freeze: &[&str]) -> Lumped {
    let mut robot = robot.clone();
    let mut sources: Vec<Vec<String>> = robot
        .links
        .iter()
        .map(|l| vec![l.name.clone(); l.collision.len()])
        .collect();
    while let Some(ji) = robot
        .joints
        .iter()
        .position(|j| j.joint_type == JointType::Fixed || freeze.contains(&j.name.as_str()))
    {
        let joint = robot.joints.remove(ji);
        let at = iso(&joint.origin);
        let (Some(pi), Some(ci)) = (
            robot.links.iter().position(|l| l.name == joint.parent.link),
            robot.links.iter().position(|l| l.name == joint.child.link),
        ) else {
            continue;
        };
        let child = robot.links.remove(ci);
        let child_sources = sources.remove(ci);
        let pi = if ci < pi { pi - 1 } else { pi };
        let parent = &mut robot.links[pi];
        parent.inertial = combine_inertials(&parent.inertial, &child.inertial, &at);
        for mut c in child.collision {
            c.origin = pose(&(at * iso(&c.origin)));
            parent.collision.push(c);
        }
        sources[pi].extend(child_sources);
        for mut v in child.visual {
            v.origin = pose(&(at * iso(&v.origin)));
            parent.visual.push(v);
        }
        for j in robot
            .joints
            .iter_mut()
            .filter(|j| j.parent.link == child.name)
        {
            j.parent = urdf_rs::LinkName {
                link: joint.parent.link.clone(),
            };
            j.origin = pose(&(at * iso(&j.origin)));
        }
    }
    Lumped {
        robot,
        collision_sources: sources,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(m: f64, xyz: [f64; 3]) -> Inertial {
        Inertial {
            origin: Pose {
                xyz: Vec3(xyz),
                rpy: Vec3([0.0; 3]),
            },
            mass: Mass { value: m },
            inertia: Inertia {
                ixx: 0.0,
                ixy: 0.0,
                ixz: 0.0,
                iyy: 0.0,
                iyz: 0.0,
                izz: 0.0,
            },
        }
    }

    #[test]
    fn two_point_masses_make_a_dumbbell() {
        // 1 kg at the origin and 1 kg at x = 1 (placed by a joint rotated about z,
        // which must not matter for a point).
        let at = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 1.2),
        );
        let c = combine_inertials(&point(1.0, [0.0; 3]), &point(1.0, [0.0; 3]), &at);
        assert!((c.mass.value - 2.0).abs() < 1e-12);
        assert!((c.origin.xyz.0[0] - 0.5).abs() < 1e-12);
        let i = &c.inertia;
        assert!(
            i.ixx.abs() < 1e-12 && (i.iyy - 0.5).abs() < 1e-12 && (i.izz - 0.5).abs() < 1e-12,
            "{i:?}"
        );
    }

    #[test]
    fn a_rotated_inertia_is_rotated() {
        // A body with ixx = 1 turned 90 degrees about z has iyy = 1 in the parent frame.
        let mut b = point(1.0, [0.0; 3]);
        b.inertia.ixx = 1.0;
        let at = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let c = combine_inertials(&point(0.0, [0.0; 3]), &b, &at);
        assert!(
            c.inertia.ixx.abs() < 1e-12 && (c.inertia.iyy - 1.0).abs() < 1e-12,
            "{:?}",
            c.inertia
        );
    }

    #[test]
    fn fixed_children_move_into_the_parent_and_grandchildren_follow() {
        let urdf = r#"<robot name="r">
          <link name="a"><collision><geometry><box size="1 1 1"/></geometry></collision></link>
          <link name="b"><inertial><mass value="2"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
            <collision><origin xyz="0 0 1"/><geometry><box size="1 1 1"/></geometry></collision></link>
          <link name="c"/>
          <joint name="ab" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/></joint>
          <joint name="bc" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0 2 0"/><axis xyz="0 0 1"/>
            <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#;
        let robot = urdf_rs::read_from_string(urdf).unwrap();
        let l = lump_fixed_links(&robot, &[]);
        let names: Vec<&str> = l.robot.links.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["a", "c"]);
        assert_eq!(l.collision_sources[0], ["a", "b"]);
        assert_eq!(l.robot.links[0].collision[1].origin.xyz.0, [1.0, 0.0, 1.0]);
        assert_eq!(l.robot.links[0].inertial.mass.value, 2.0);
        let bc = &l.robot.joints[0];
        assert_eq!(
            (bc.parent.link.as_str(), bc.origin.xyz.0),
            ("a", [1.0, 2.0, 0.0])
        );
    }
}
