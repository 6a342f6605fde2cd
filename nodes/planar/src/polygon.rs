//! Closed polygons given as their vertices in order (the last joins the first): area, perimeter,
//! arc-length resampling, centroid, extents; and [`Contour`], a counter-clockwise polygon with its
//! normals, inside test and r_g, as the object's NeRF slice gives it.
use crate::pose::Pose2;

/// Signed area (counter-clockwise positive) of a closed polygon.
pub fn signed_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1])
        .sum::<f64>()
        / 2.0
}

pub fn perimeter(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n).map(|i| dist(p[i], p[(i + 1) % n])).sum()
}

pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// `n` points spaced equally by arc length along a closed polygon, starting at its first vertex.
pub fn resample(p: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    let total = perimeter(p);
    let m = p.len();
    let mut out = Vec::with_capacity(n);
    let (mut seg, mut acc) = (0usize, 0.0f64);
    for k in 0..n {
        let s = total * k as f64 / n as f64;
        loop {
            let len = dist(p[seg % m], p[(seg + 1) % m]);
            if acc + len >= s || seg >= m {
                let t = if len > 0.0 {
                    ((s - acc) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (a, b) = (p[seg % m], p[(seg + 1) % m]);
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
                break;
            }
            acc += len;
            seg += 1;
        }
    }
    out
}

/// The centroid of the area a closed polygon encloses (its signed area must not be 0).
pub fn centroid(p: &[[f64; 2]]) -> [f64; 2] {
    let area = signed_area(p);
    let (mut cx, mut cy) = (0.0, 0.0);
    let n = p.len();
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        let cr = a[0] * b[1] - b[0] * a[1];
        cx += (a[0] + b[0]) * cr;
        cy += (a[1] + b[1]) * cr;
    }
    [cx / (6.0 * area), cy / (6.0 * area)]
}

/// Axis-aligned extents of the points: w along x and l along y.
pub fn extents(p: &[[f64; 2]]) -> [f64; 2] {
    let xs = p.iter().map(|p| p[0]);
    let ys = p.iter().map(|p| p[1]);
    let w = xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min);
    let l = ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min);
    [w, l]
}

/// The report's radius of gyration of a w x l rectangle: sqrt((w^2 + l^2) / 12).
pub fn radius_of_gyration(extents: [f64; 2]) -> f64 {
    let [w, l] = extents;
    ((w * w + l * l) / 12.0).sqrt()
}

/// Whether `q` lies inside the closed polygon (even-odd rule, a ray along +x).
pub fn contains(p: &[[f64; 2]], q: [f64; 2]) -> bool {
    let n = p.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        if (a[1] > q[1]) != (b[1] > q[1]) {
            let t = (q[1] - a[1]) / (b[1] - a[1]);
            if a[0] + t * (b[0] - a[0]) > q[0] {
                inside = !inside;
            }
        }
    }
    inside
}

/// The convex hull of `points`, counter-clockwise.
fn hull_points(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let pts: Vec<nalgebra::Point2<f64>> = points
        .iter()
        .map(|p| nalgebra::Point2::new(p[0], p[1]))
        .collect();
    crate::hull::convex_hull(&pts, 1e-12)
        .into_iter()
        .map(|p| [p.x, p.y])
        .collect()
}

/// A closed contour, counter-clockwise, in the frame it was taken in (for the object's surface,
/// the object frame: origin at the centre of mass).
#[derive(Debug, Clone, PartialEq)]
pub struct Contour {
    points: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ContourError {
    TooFewPoints(usize),
    NotFinite,
    NoArea,
}

impl std::fmt::Display for ContourError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ContourError::TooFewPoints(n) => {
                write!(f, "a contour needs 3 or more points, this one has {n}")
            }
            ContourError::NotFinite => write!(f, "a contour point is not a finite number"),
            ContourError::NoArea => write!(f, "the contour encloses no area"),
        }
    }
}

impl std::error::Error for ContourError {}

impl Contour {
    /// A contour through `points`, turned counter-clockwise if they run clockwise.
    pub fn new(mut points: Vec<[f64; 2]>) -> Result<Contour, ContourError> {
        if points.len() < 3 {
            return Err(ContourError::TooFewPoints(points.len()));
        }
        if points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ContourError::NotFinite);
        }
        let a = signed_area(&points);
        if a == 0.0 || !a.is_finite() {
            return Err(ContourError::NoArea);
        }
        if a < 0.0 {
            points.reverse();
        }
        Ok(Contour { points })
    }

    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn area(&self) -> f64 {
        signed_area(&self.points)
    }

    pub fn perimeter(&self) -> f64 {
        perimeter(&self.points)
    }

    pub fn centroid(&self) -> [f64; 2] {
        centroid(&self.points)
    }

    /// Extents along the frame's axes: w along x, l along y.
    pub fn extents(&self) -> [f64; 2] {
        extents(&self.points)
    }

    /// The report's r_g from the extents.
    pub fn radius_of_gyration(&self) -> f64 {
        radius_of_gyration(self.extents())
    }

    pub fn contains(&self, q: [f64; 2]) -> bool {
        contains(&self.points, q)
    }

    /// `n` points equally spaced by arc length, from the first vertex.
    pub fn resampled(&self, n: usize) -> Contour {
        Contour {
            points: resample(&self.points, n),
        }
    }

    /// The unit outward normal at each vertex: the mean of its two edges' outward normals (for a
    /// counter-clockwise contour the outside is on the right of each edge).
    pub fn outward_normals(&self) -> Vec<[f64; 2]> {
        let n = self.points.len();
        let edge_normal = |i: usize| {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = dx.hypot(dy);
            if l > 0.0 {
                [dy / l, -dx / l]
            } else {
                [0.0, 0.0]
            }
        };
        (0..n)
            .map(|i| {
                let (e0, e1) = (edge_normal((i + n - 1) % n), edge_normal(i));
                let (x, y) = (e0[0] + e1[0], e0[1] + e1[1]);
                let l = x.hypot(y);
                if l > 0.0 {
                    [x / l, y / l]
                } else {
                    e1
                }
            })
            .collect()
    }

    /// The convex hull, counter-clockwise.
    pub fn convex_hull(&self) -> Contour {
        Contour {
            points: hull_points(&self.points),
        }
    }

    /// The convex hull of `points` (any order, several loops at once); an error where it has
    /// fewer than three points or no area.
    pub fn hull_of(points: &[[f64; 2]]) -> Result<Contour, ContourError> {
        Contour::new(hull_points(points))
    }

    /// The points moved from the contour's frame into the parent frame of `pose`.
    pub fn transformed(&self, pose: &Pose2) -> Vec<[f64; 2]> {
        self.points
            .iter()
            .map(|p| pose.transform_point(*p))
            .collect()
    }
}

#[cfg(feature = "msgs")]
mod msgs {
    use super::{Contour, ContourError};

    /// A `geometry_msgs/Polygon` (surface_server's contours, object frame) as a contour.
    impl TryFrom<&nerfpush_msgs::Polygon> for Contour {
        type Error = ContourError;

        fn try_from(p: &nerfpush_msgs::Polygon) -> Result<Contour, ContourError> {
            Contour::new(p.points.iter().map(|q| [q.x as f64, q.y as f64]).collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(s: f64) -> Vec<[f64; 2]> {
        vec![[-s, -s], [s, -s], [s, s], [-s, s]]
    }

    #[test]
    fn a_square_measures_as_a_square() {
        let c = Contour::new(square(0.05)).unwrap();
        assert!((c.area() - 0.01).abs() < 1e-15);
        assert!((c.perimeter() - 0.4).abs() < 1e-15);
        assert_eq!(c.extents(), [0.1, 0.1]);
        assert!((c.radius_of_gyration() - (0.02f64 / 12.0).sqrt()).abs() < 1e-15);
        assert_eq!(c.centroid(), [0.0, 0.0]);
        assert!(c.contains([0.0, 0.0]) && c.contains([0.049, -0.049]) && !c.contains([0.051, 0.0]));
    }

    #[test]
    fn clockwise_points_are_turned_round_and_bad_ones_refused() {
        let mut cw = square(1.0);
        cw.reverse();
        let c = Contour::new(cw).unwrap();
        assert!(c.area() > 0.0);
        assert_eq!(
            Contour::new(vec![[0.0, 0.0], [1.0, 0.0]]),
            Err(ContourError::TooFewPoints(2))
        );
        assert_eq!(
            Contour::new(vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
            Err(ContourError::NoArea)
        );
        assert_eq!(
            Contour::new(vec![[0.0, 0.0], [1.0, f64::NAN], [2.0, 1.0]]),
            Err(ContourError::NotFinite)
        );
    }

    #[test]
    fn normals_point_out_and_resampling_is_even() {
        let c = Contour::new(square(1.0)).unwrap();
        let n = c.outward_normals();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (n[0][0] + h).abs() < 1e-12 && (n[0][1] + h).abs() < 1e-12,
            "{:?}",
            n[0]
        );
        for (p, q) in c.points().iter().zip(&n) {
            // Outward: away from the centre.
            assert!(p[0] * q[0] + p[1] * q[1] > 0.0);
        }
        let r = c.resampled(16);
        assert_eq!(r.len(), 16);
        for i in 0..16 {
            assert!((dist(r.points()[i], r.points()[(i + 1) % 16]) - 0.5).abs() < 1e-12);
        }
    }

    #[test]
    fn the_hull_of_a_notched_polygon_fills_the_notch() {
        let notched = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.0, 2.0]];
        let c = Contour::new(notched).unwrap();
        assert!((c.area() - 3.0).abs() < 1e-12);
        let h = c.convex_hull();
        assert_eq!(h.len(), 4);
        assert!((h.area() - 4.0).abs() < 1e-12);
        let moved = c.transformed(&Pose2::new(1.0, 0.0, std::f64::consts::PI));
        assert!(
            (moved[1][0] + 1.0).abs() < 1e-12 && moved[1][1].abs() < 1e-12,
            "{moved:?}"
        );
    }
}
