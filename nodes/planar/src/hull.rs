//! The convex hull of points in the plane (Andrew's monotone chain), for `f32` and `f64`.
use nalgebra::{Point2, RealField};

/// A scalar the hull works in: `f32` (mesh vertices) or `f64`.
pub trait HullScalar: RealField + Copy {
    fn total_cmp(&self, other: &Self) -> std::cmp::Ordering;
}

impl HullScalar for f32 {
    fn total_cmp(&self, other: &Self) -> std::cmp::Ordering {
        f32::total_cmp(self, other)
    }
}

impl HullScalar for f64 {
    fn total_cmp(&self, other: &Self) -> std::cmp::Ordering {
        f64::total_cmp(self, other)
    }
}

/// The convex hull of `points`, counter-clockwise, without collinear points; points closer than
/// `merge` on both axes count as one. Fewer than three distinct points are returned as they are.
pub fn convex_hull<T: HullScalar>(points: &[Point2<T>], merge: T) -> Vec<Point2<T>> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (a.x - b.x).abs() < merge && (a.y - b.y).abs() < merge);
    if p.len() < 3 {
        return p;
    }
    let cross = |o: Point2<T>, a: Point2<T>, b: Point2<T>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let zero = T::zero();
    let mut lower: Vec<Point2<T>> = Vec::new();
    for &q in &p {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], q) <= zero {
            lower.pop();
        }
        lower.push(q);
    }
    let mut upper: Vec<Point2<T>> = Vec::new();
    for &q in p.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], q) <= zero {
            upper.pop();
        }
        upper.push(q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inner_duplicate_and_collinear_points_are_dropped() {
        let pts: Vec<Point2<f32>> = [
            (0.0, 0.0),
            (1.0, 0.0),
            (0.5, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (1.0, 1.0 + 1e-9),
        ]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect();
        let h = convex_hull(&pts, 1e-7);
        assert_eq!(
            h,
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(1.0, 0.0),
                Point2::new(1.0, 1.0),
                Point2::new(0.0, 1.0)
            ]
        );
        let two = convex_hull(&[Point2::new(0.0f64, 0.0), Point2::new(1.0, 1.0)], 1e-12);
        assert_eq!(two.len(), 2);
    }
}
