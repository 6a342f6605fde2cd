//! SE(2) poses: a frame's origin (x, y) and yaw theta in its parent frame (the object's state in
//! the world, a contour point in the object frame).
use nalgebra::{Isometry2, Vector2};
use std::f64::consts::{PI, TAU};

/// `a` wrapped into [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// A pose in the plane: `(x, y)` in metres and `theta` in radians, of a child frame in its parent.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    pub const fn new(x: f64, y: f64, theta: f64) -> Pose2 {
        Pose2 { x, y, theta }
    }

    pub fn from_array(p: [f64; 3]) -> Pose2 {
        Pose2 {
            x: p[0],
            y: p[1],
            theta: p[2],
        }
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.theta]
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// The same pose with theta wrapped into [-pi, pi).
    pub fn wrapped(self) -> Pose2 {
        Pose2 {
            theta: wrap_angle(self.theta),
            ..self
        }
    }

    /// A point given in this frame, in the parent frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }

    /// A point given in the parent frame, in this frame.
    pub fn inverse_transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// A direction (angle) given in this frame, in the parent frame.
    pub fn transform_angle(&self, a: f64) -> f64 {
        wrap_angle(self.theta + a)
    }

    /// `self ∘ other`: the pose `other`, given in this frame, in the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let [x, y] = self.transform_point([other.x, other.y]);
        Pose2 {
            x,
            y,
            theta: wrap_angle(self.theta + other.theta),
        }
    }

    /// The pose of the parent frame in this one.
    pub fn inverse(&self) -> Pose2 {
        let [x, y] = self.inverse_transform_point([0.0, 0.0]);
        Pose2 {
            x,
            y,
            theta: wrap_angle(-self.theta),
        }
    }

    /// `other` seen from this pose: `self⁻¹ ∘ other`, so that `self.compose(&self.relative(o)) == o`.
    pub fn relative(&self, other: &Pose2) -> Pose2 {
        let [x, y] = self.inverse_transform_point([other.x, other.y]);
        Pose2 {
            x,
            y,
            theta: wrap_angle(other.theta - self.theta),
        }
    }

    /// Distance between the two positions (m).
    pub fn distance(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// |theta - other.theta|, wrapped (rad).
    pub fn angle_distance(&self, other: &Pose2) -> f64 {
        wrap_angle(self.theta - other.theta).abs()
    }

    pub fn to_isometry(self) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(self.x, self.y), self.theta)
    }

    pub fn from_isometry(iso: &Isometry2<f64>) -> Pose2 {
        Pose2 {
            x: iso.translation.x,
            y: iso.translation.y,
            theta: iso.rotation.angle(),
        }
    }
}

impl std::ops::Mul for Pose2 {
    type Output = Pose2;

    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(&rhs)
    }
}

#[cfg(feature = "msgs")]
mod msgs {
    use super::Pose2;
    use nerfpush_msgs::Pose2D;

    impl From<Pose2D> for Pose2 {
        fn from(p: Pose2D) -> Pose2 {
            Pose2 {
                x: p.x,
                y: p.y,
                theta: p.theta,
            }
        }
    }

    impl From<&Pose2D> for Pose2 {
        fn from(p: &Pose2D) -> Pose2 {
            Pose2 {
                x: p.x,
                y: p.y,
                theta: p.theta,
            }
        }
    }

    impl From<Pose2> for Pose2D {
        fn from(p: Pose2) -> Pose2D {
            Pose2D {
                x: p.x,
                y: p.y,
                theta: p.theta,
            }
        }
    }
}

/// `N` comma-separated numbers ("0.5,0,0"), the command lines' way of writing a pose or a point.
pub fn parse_numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|v: Vec<f64>| format!("expected {N} comma-separated numbers, got {}", v.len()))
}

impl std::str::FromStr for Pose2 {
    type Err = String;

    /// "x,y,theta" (m, m, rad).
    fn from_str(s: &str) -> Result<Pose2, String> {
        parse_numbers::<3>(s)
            .map(Pose2::from_array)
            .map_err(|e| format!("{s:?} is not x,y,theta: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_parse_from_three_numbers_and_say_why_not() {
        assert_eq!(
            "0.5, -0.1,1".parse::<Pose2>(),
            Ok(Pose2::new(0.5, -0.1, 1.0))
        );
        let two = "0.5,0".parse::<Pose2>().unwrap_err();
        assert!(two.contains("expected 3") && two.contains("got 2"), "{two}");
        let word = "0.5,x,0".parse::<Pose2>().unwrap_err();
        assert!(word.contains("\"x\""), "{word}");
        assert_eq!(parse_numbers::<2>("1,2"), Ok([1.0, 2.0]));
    }

    fn close(a: Pose2, b: Pose2) -> bool {
        (a.x - b.x).abs() < 1e-12
            && (a.y - b.y).abs() < 1e-12
            && wrap_angle(a.theta - b.theta).abs() < 1e-12
    }

    #[test]
    fn angles_wrap_into_minus_pi_to_pi() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(PI) + PI).abs() < 1e-12, "pi maps to -pi");
        assert!((wrap_angle(7.0 * TAU + 0.25) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn compose_inverse_and_relative_agree() {
        let a = Pose2::new(0.5, -0.1, 2.9);
        let b = Pose2::new(0.03, 0.02, -1.0);
        assert!(close(a * a.inverse(), Pose2::IDENTITY));
        assert!(close(a.inverse() * a, Pose2::IDENTITY));
        assert!(close(a.compose(&a.relative(&b)), b));
        assert!(close(a.relative(&b), a.inverse() * b));
        // (a b) c = a (b c)
        let c = Pose2::new(-0.2, 0.4, 0.7);
        assert!(close((a * b) * c, a * (b * c)));
    }

    #[test]
    fn points_move_with_the_frame() {
        let p = Pose2::new(1.0, 2.0, PI / 2.0);
        let q = p.transform_point([1.0, 0.0]);
        assert!(
            (q[0] - 1.0).abs() < 1e-12 && (q[1] - 3.0).abs() < 1e-12,
            "{q:?}"
        );
        let back = p.inverse_transform_point(q);
        assert!((back[0] - 1.0).abs() < 1e-12 && back[1].abs() < 1e-12);
        let iso = p.to_isometry();
        let r = iso * nalgebra::Point2::new(1.0, 0.0);
        assert!((r.x - q[0]).abs() < 1e-12 && (r.y - q[1]).abs() < 1e-12);
        assert!(close(Pose2::from_isometry(&iso), p));
    }
}
