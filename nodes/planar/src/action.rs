//! The push action space of the report (Sec. III-B) and where pushes may go: an action
//! (phi, theta, l) picks a point of the object's contour, a push direction and a length; the
//! workspace and the table bound where the object and the contact may be.
use crate::polygon::Contour;
use crate::pose::{wrap_angle, Pose2};
use std::f64::consts::{FRAC_PI_2, PI};

/// l = 1 pushes this far (DESIGN.md).
pub const MAX_PUSH_LENGTH_M: f64 = 0.1;

/// An axis-aligned box of the plane (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

impl Workspace {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x[0]..=self.x[1]).contains(&x) && (self.y[0]..=self.y[1]).contains(&y)
    }

    /// `[x min, x max, y min, y max]`.
    pub fn bounds(&self) -> [f64; 4] {
        [self.x[0], self.x[1], self.y[0], self.y[1]]
    }

    /// The box shrunk by `margin` on every side.
    pub fn shrunk(&self, margin: f64) -> Workspace {
        Workspace {
            x: [self.x[0] + margin, self.x[1] - margin],
            y: [self.y[0] + margin, self.y[1] - margin],
        }
    }
}

impl std::fmt::Display for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "x [{}, {}] m, y [{}, {}] m",
            self.x[0], self.x[1], self.y[0], self.y[1]
        )
    }
}

/// Where objects may be placed and pushed to (DESIGN.md), in the world frame.
pub const OBJECT_WORKSPACE: Workspace = Workspace {
    x: [0.3, 0.8],
    y: [-0.35, 0.35],
};
/// Where contact points may be: the object workspace widened by an object's half size.
pub const CONTACT_WORKSPACE: Workspace = Workspace {
    x: [0.2, 0.9],
    y: [-0.45, 0.45],
};
/// How far from the arm's base (the world origin) the finger tip reaches pointing down, at the
/// heights pushes travel at (m): an annulus. Measured on the simulated Panda's pushes: of 7,923
/// recorded cube and clamp pushes that went ahead, none came down farther than 0.805 m or nearer
/// than 0.288 m; 585 refused as unreachable came down beyond 0.50 m, most beyond 0.80 m.
/// Planners use it to keep to pushes the arm can make (panda_sim's IK has the last word).
pub const ARM_REACH_M: [f64; 2] = [0.3, 0.79];
/// The table top (z = 0).
pub const TABLE: Workspace = Workspace {
    x: [-0.5, 1.5],
    y: [-1.0, 1.0],
};

/// Why a pose cannot be where an object rests: its Display is "(x, y) is ...", so a caller names
/// the pose ("the goal", "object pose") in front of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlacementError {
    NotFinite(Pose2),
    OffTable(Pose2),
    /// On the table but outside [`OBJECT_WORKSPACE`]: the arm cannot push it there.
    OutOfReach(Pose2),
}

impl std::fmt::Display for PlacementError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlacementError::NotFinite(p) => write!(
                f,
                "({}, {}, {}) has a number that is not finite",
                p.x, p.y, p.theta
            ),
            PlacementError::OffTable(p) => {
                write!(f, "({:.3}, {:.3}) is off the table {TABLE}", p.x, p.y)
            }
            PlacementError::OutOfReach(p) => write!(
                f,
                "({:.3}, {:.3}) is out of reach: outside the object workspace {OBJECT_WORKSPACE}",
                p.x, p.y
            ),
        }
    }
}

impl std::error::Error for PlacementError {}

/// The one rule for an object's pose (a start, a reset, a goal): finite, on the table, and
/// inside the object workspace.
pub fn check_placement(p: &Pose2) -> Result<(), PlacementError> {
    if !p.is_finite() {
        Err(PlacementError::NotFinite(*p))
    } else if !TABLE.contains(p.x, p.y) {
        Err(PlacementError::OffTable(*p))
    } else if !OBJECT_WORKSPACE.contains(p.x, p.y) {
        Err(PlacementError::OutOfReach(*p))
    } else {
        Ok(())
    }
}

/// phi in [-pi, pi]: the direction, in the object frame, from the centre of mass to the contact.
pub const PHI_RANGE: [f64; 2] = [-PI, PI];
/// theta in [-pi/2, pi/2]: the push direction from the line contact -> centre of mass.
pub const THETA_RANGE: [f64; 2] = [-FRAC_PI_2, FRAC_PI_2];
/// l in [0, 1]: the push length as a fraction of `max_push_length_m`.
pub const LENGTH_RANGE: [f64; 2] = [0.0, 1.0];

/// The report's action (phi, theta, l).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PushAction {
    pub phi: f64,
    pub theta: f64,
    pub length_fraction: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ActionError {
    /// A number of the action is not finite or out of its range.
    OutOfBounds(String),
    /// The contour has no point off the centre of mass.
    EmptyContour,
}

impl std::fmt::Display for ActionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActionError::OutOfBounds(s) => write!(f, "{s}"),
            ActionError::EmptyContour => write!(f, "the contour has no point to push at"),
        }
    }
}

impl std::error::Error for ActionError {}

impl PushAction {
    pub const fn new(phi: f64, theta: f64, length_fraction: f64) -> PushAction {
        PushAction {
            phi,
            theta,
            length_fraction,
        }
    }

    /// Refuses numbers that are not finite or out of their ranges, naming them.
    pub fn check(&self) -> Result<(), ActionError> {
        for (name, v, [lo, hi]) in [
            ("phi", self.phi, PHI_RANGE),
            ("theta", self.theta, THETA_RANGE),
            ("length_fraction", self.length_fraction, LENGTH_RANGE),
        ] {
            if !v.is_finite() || v < lo || v > hi {
                return Err(ActionError::OutOfBounds(format!(
                    "{name} = {v} is outside [{lo:.4}, {hi:.4}]"
                )));
            }
        }
        Ok(())
    }

    /// The action with each number clamped into its range (phi wrapped).
    pub fn clamped(&self) -> PushAction {
        PushAction {
            phi: wrap_angle(self.phi),
            theta: self.theta.clamp(THETA_RANGE[0], THETA_RANGE[1]),
            length_fraction: self.length_fraction.clamp(LENGTH_RANGE[0], LENGTH_RANGE[1]),
        }
    }

    /// An action from three numbers in [0, 1) (a sampler's uniforms).
    pub fn from_unit(u: [f64; 3]) -> PushAction {
        let lerp = |[a, b]: [f64; 2], t: f64| a + (b - a) * t;
        PushAction {
            phi: lerp(PHI_RANGE, u[0]),
            theta: lerp(THETA_RANGE, u[1]),
            length_fraction: lerp(LENGTH_RANGE, u[2]),
        }
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.phi, self.theta, self.length_fraction]
    }
}

/// An action made concrete on the object's contour at its pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundedPush {
    /// Index of the contour point pushed at.
    pub contact_index: usize,
    /// The contact point in the object frame and in the world (m).
    pub contact_object: [f64; 2],
    pub contact_world: [f64; 2],
    /// The push direction in the object frame and in the world (rad).
    pub direction_object: f64,
    pub direction: f64,
    pub length_m: f64,
}

/// The index of the contour point whose direction from the centre of mass (the frame's origin)
/// best matches `phi`: the largest dot product of unit vectors (the report's rule).
pub fn contact_index(contour: &Contour, phi: f64) -> Option<usize> {
    let (s, c) = phi.sin_cos();
    let mut best: Option<(usize, f64)> = None;
    for (k, p) in contour.points().iter().enumerate() {
        let r = p[0].hypot(p[1]);
        if r == 0.0 {
            continue;
        }
        let dot = (c * p[0] + s * p[1]) / r;
        if best.is_none_or(|(_, d)| dot > d) {
            best = Some((k, dot));
        }
    }
    best.map(|(k, _)| k)
}

/// Grounds `action` on `contour` (object frame) with the object at `pose` (world): the contact
/// point by [`contact_index`], the direction theta from the line contact -> centre of mass (0
/// pushes straight at the centre), the length `length_fraction * max_push_length_m`.
pub fn ground(
    action: &PushAction,
    pose: &Pose2,
    contour: &Contour,
    max_push_length_m: f64,
) -> Result<GroundedPush, ActionError> {
    action.check()?;
    let k = contact_index(contour, action.phi).ok_or(ActionError::EmptyContour)?;
    let p = contour.points()[k];
    let direction_object = wrap_angle((-p[1]).atan2(-p[0]) + action.theta);
    Ok(GroundedPush {
        contact_index: k,
        contact_object: p,
        contact_world: pose.transform_point(p),
        direction_object,
        direction: pose.transform_angle(direction_object),
        length_m: action.length_fraction * max_push_length_m,
    })
}

#[cfg(feature = "msgs")]
mod msgs {
    use super::PushAction;

    impl From<&nerfpush_msgs::PushAction> for PushAction {
        fn from(a: &nerfpush_msgs::PushAction) -> PushAction {
            PushAction {
                phi: a.phi,
                theta: a.theta,
                length_fraction: a.length_fraction,
            }
        }
    }

    impl From<PushAction> for nerfpush_msgs::PushAction {
        fn from(a: PushAction) -> nerfpush_msgs::PushAction {
            nerfpush_msgs::PushAction {
                phi: a.phi,
                theta: a.theta,
                length_fraction: a.length_fraction,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placements_are_finite_on_the_table_and_in_reach() {
        assert_eq!(check_placement(&Pose2::new(0.5, 0.0, 3.0)), Ok(()));
        let nan = Pose2::new(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            check_placement(&nan),
            Err(PlacementError::NotFinite(_))
        ));
        let theta = Pose2::new(0.5, 0.0, f64::INFINITY);
        assert_eq!(
            check_placement(&theta),
            Err(PlacementError::NotFinite(theta))
        );
        let off = check_placement(&Pose2::new(5.0, 0.0, 0.0)).unwrap_err();
        assert!(off.to_string().contains("off the table"), "{off}");
        let far = check_placement(&Pose2::new(0.1, 0.0, 0.0)).unwrap_err();
        assert!(matches!(far, PlacementError::OutOfReach(_)));
        assert!(far.to_string().contains("out of reach"), "{far}");
    }

    fn square() -> Contour {
        // A 10 cm square, 8 points a side.
        let mut pts = Vec::new();
        for side in 0..4 {
            for k in 0..8 {
                let t = -0.05 + 0.1 * k as f64 / 8.0;
                pts.push(match side {
                    0 => [t, -0.05],
                    1 => [0.05, t],
                    2 => [-t, 0.05],
                    _ => [-0.05, -t],
                });
            }
        }
        Contour::new(pts).unwrap()
    }

    #[test]
    fn phi_picks_the_point_in_its_direction_and_theta_zero_pushes_at_the_centre() {
        let c = square();
        let pose = Pose2::new(0.5, 0.1, FRAC_PI_2);
        let g = ground(
            &PushAction::new(0.0, 0.0, 0.5),
            &pose,
            &c,
            MAX_PUSH_LENGTH_M,
        )
        .unwrap();
        assert_eq!(g.contact_object, [0.05, 0.0]);
        // The object frame's +x is the world's +y here.
        assert!(
            (g.contact_world[0] - 0.5).abs() < 1e-12 && (g.contact_world[1] - 0.15).abs() < 1e-12,
            "{g:?}"
        );
        assert!(
            (g.direction_object.abs() - PI).abs() < 1e-12,
            "pushes along -x of the object"
        );
        assert!(
            (g.direction + FRAC_PI_2).abs() < 1e-12,
            "along -y of the world: {}",
            g.direction
        );
        assert!((g.length_m - 0.05).abs() < 1e-15);
        // theta turns the push away from the centre line.
        let t = ground(
            &PushAction::new(0.0, 0.5, 1.0),
            &Pose2::IDENTITY,
            &c,
            MAX_PUSH_LENGTH_M,
        )
        .unwrap();
        assert!((wrap_angle(t.direction - (PI + 0.5))).abs() < 1e-12);
        // A corner for phi = pi/4.
        let corner = ground(
            &PushAction::new(std::f64::consts::FRAC_PI_4, 0.0, 0.0),
            &Pose2::IDENTITY,
            &c,
            0.1,
        )
        .unwrap();
        assert_eq!(corner.contact_object, [0.05, 0.05]);
    }

    #[test]
    fn out_of_range_actions_are_refused_by_name() {
        let c = square();
        for (a, name) in [
            (PushAction::new(f64::NAN, 0.0, 0.5), "phi"),
            (PushAction::new(0.0, 2.0, 0.5), "theta"),
            (PushAction::new(0.0, 0.0, 1.5), "length_fraction"),
        ] {
            let e = ground(&a, &Pose2::IDENTITY, &c, 0.1).unwrap_err();
            assert!(e.to_string().starts_with(name), "{e}");
        }
        assert!(PushAction::new(7.0, 3.0, -1.0).clamped().check().is_ok());
        assert!(PushAction::from_unit([0.999, 0.0, 0.5]).check().is_ok());
    }

    #[test]
    fn the_workspaces_nest() {
        for (x, y) in [(0.3, -0.35), (0.8, 0.35), (0.55, 0.0)] {
            assert!(
                OBJECT_WORKSPACE.contains(x, y)
                    && CONTACT_WORKSPACE.contains(x, y)
                    && TABLE.contains(x, y)
            );
        }
        assert!(!OBJECT_WORKSPACE.contains(0.25, 0.0) && CONTACT_WORKSPACE.contains(0.25, 0.0));
        assert!(!TABLE.contains(5.0, 0.0));
        assert!(
            OBJECT_WORKSPACE.shrunk(0.1).contains(0.45, 0.2)
                && !OBJECT_WORKSPACE.shrunk(0.1).contains(0.35, 0.0)
        );
    }
}
