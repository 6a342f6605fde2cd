//! The object as a stack of slices (its NeRF's contours at heights, object frame), with uniform
//! density assumed: its centre of mass, its height map, its support footprint (the slice just
//! above the table), and the quasi-static check that a push slides rather than tips.
//!
//! A push at height h above the table with friction mu under the object slides once the push
//! force reaches mu m g; it tips about the support's edge ahead once the force's moment F h
//! exceeds the weight's m g d, d the horizontal distance from the centre of mass to that edge.
//! So it slides rather than tips while mu h < d ([`TipCheck`]).
use crate::Contour;

/// Every loop of the object (object frame) at world height `z_m`, the largest first; at some
/// heights an object is several pieces (link6's top, the clamp's handles), and a loop inside
/// another is a hole.
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    pub z_m: f64,
    pub loops: Vec<Contour>,
}

/// Side of the grid the slices are filled on (m).
pub const CELL_M: f64 = 0.002;

/// Loops enclosing less than this are the NeRF's floaters, not the object (m^2; 3 x 3 mm).
pub const MIN_LOOP_AREA_M2: f64 = 9e-6;

/// Which cells of a `w` x `h` grid (cell `cell`, lower left corner `origin`, row-major from the
/// bottom row) lie inside `loops` by the even-odd rule: a cell inside a loop that lies in another
/// is in a hole.
pub fn fill(loops: &[&Contour], origin: [f64; 2], cell: f64, w: usize, h: usize) -> Vec<bool> {
    let mut mask = vec![false; w * h];
    let mut xs = Vec::new();
    for j in 0..h {
        let y = origin[1] + (j as f64 + 0.5) * cell;
        xs.clear();
        for c in loops {
            let p = c.points();
            for i in 0..p.len() {
                let (a, b) = (p[i], p[(i + 1) % p.len()]);
                // Half-open in y, so a vertex on the row counts once.
                if (a[1] <= y) != (b[1] <= y) {
                    xs.push(a[0] + (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]));
                }
            }
        }
        xs.sort_by(f64::total_cmp);
        for span in xs.chunks_exact(2) {
            let first = ((span[0] - origin[0]) / cell - 0.5).ceil().max(0.0) as usize;
            let last = ((span[1] - origin[0]) / cell - 0.5).floor();
            if last < 0.0 {
                continue;
            }
            for i in first..=(last as usize).min(w.saturating_sub(1)) {
                mask[j * w + i] = true;
            }
        }
    }
    mask
}

/// The highest slice with something in it above each cell of a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightMap {
    pub origin: [f64; 2],
    pub cell: f64,
    pub w: usize,
    pub h: usize,
    /// World height of the highest filled slice per cell; NaN where no slice is filled.
    pub top: Vec<f64>,
}

impl HeightMap {
    /// The object's top above `p` (object frame); `None` off the object.
    pub fn top_at(&self, p: [f64; 2]) -> Option<f64> {
        let i = ((p[0] - self.origin[0]) / self.cell).floor();
        let j = ((p[1] - self.origin[1]) / self.cell).floor();
        if i < 0.0 || j < 0.0 || i as usize >= self.w || j as usize >= self.h {
            return None;
        }
        let t = self.top[j as usize * self.w + i as usize];
        t.is_finite().then_some(t)
    }
}

/// Why slices make no body.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyError {
    NoSlices,
    EmptyFootprint { z_m: f64 },
    ComOutsideSupport { com: [f64; 2], z_m: f64 },
}

impl std::fmt::Display for BodyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BodyError::NoSlices => write!(f, "no slice of the object has anything in it"),
            BodyError::EmptyFootprint { z_m } => write!(
                f,
                "the footprint (the slice at z = {z_m:.3} m, just above the table) is empty"
            ),
            BodyError::ComOutsideSupport { com, z_m } => write!(
                f,
                "the centre of mass ({:.4}, {:.4}) lies outside the support (the slice at z = {z_m:.3} m): no object rests like that",
                com[0], com[1]
            ),
        }
    }
}

impl std::error::Error for BodyError {}

/// The object from its slices.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Centre of mass: x, y in the object frame, z the world height (m).
    pub com: [f64; 3],
    pub volume_m3: f64,
    /// The convex hull of the lowest slice: what the object stands on.
    pub footprint: Contour,
    pub footprint_z_m: f64,
    pub heights: HeightMap,
}

impl Body {
    /// The body of `slices` (any order): the lowest is the support footprint; each slice stands
    /// for the layer half way to its neighbours (the lowest from the table, the highest as far
    /// above it as the step below).
    pub fn from_slices(slices: &[Slice]) -> Result<Body, BodyError> {
        let mut s: Vec<(f64, Vec<&Contour>)> = slices
            .iter()
            .map(|s| {
                (
                    s.z_m,
                    s.loops
                        .iter()
                        .filter(|c| c.area() >= MIN_LOOP_AREA_M2)
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        let footprint_z_m = s.first().map(|f| f.0).ok_or(BodyError::NoSlices)?;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in s.iter().flat_map(|x| x.1.iter()).flat_map(|c| c.points()) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !lo[0].is_finite() {
            return Err(BodyError::NoSlices);
        }
        let origin = [lo[0] - CELL_M, lo[1] - CELL_M];
        let w = ((hi[0] - origin[0]) / CELL_M).ceil() as usize + 1;
        let h = ((hi[1] - origin[1]) / CELL_M).ceil() as usize + 1;
        let mut top = vec![f64::NAN; w * h];
        let (mut volume, mut moment) = (0.0, [0.0; 3]);
        for (k, (z, loops)) in s.iter().enumerate() {
            let below = if k == 0 { 0.0 } else { 0.5 * (z + s[k - 1].0) };
            let above = match s.get(k + 1) {
                Some(next) => 0.5 * (z + next.0),
                None if k > 0 => z + 0.5 * (z - s[k - 1].0),
                None => 2.0 * z,
            };
            let thick = (above - below).max(0.0);
            let mask = fill(loops, origin, CELL_M, w, h);
            for (c, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
                let (i, j) = (c % w, c / w);
                let v = thick * CELL_M * CELL_M;
                volume += v;
                moment[0] += v * (origin[0] + (i as f64 + 0.5) * CELL_M);
                moment[1] += v * (origin[1] + (j as f64 + 0.5) * CELL_M);
                moment[2] += v * 0.5 * (below + above);
                top[c] = if top[c].is_finite() {
                    top[c].max(*z)
                } else {
                    *z
                };
            }
        }
        if volume <= 0.0 {
            return Err(BodyError::NoSlices);
        }
        let com = moment.map(|m| m / volume);
        let support: Vec<[f64; 2]> = s[0].1.iter().flat_map(|c| c.points().to_vec()).collect();
        let footprint = Contour::hull_of(&support)
            .map_err(|_| BodyError::EmptyFootprint { z_m: footprint_z_m })?;
        if !footprint.contains([com[0], com[1]]) {
            return Err(BodyError::ComOutsideSupport {
                com: [com[0], com[1]],
                z_m: footprint_z_m,
            });
        }
        Ok(Body {
            com,
            volume_m3: volume,
            footprint,
            footprint_z_m,
            heights: HeightMap {
                origin,
                cell: CELL_M,
                w,
                h,
                top,
            },
        })
    }

    /// How far the support's edge ahead of the centre of mass lies along `direction` (object
    /// frame): the lever arm of the weight about the edge a push along it would tip over.
    pub fn support_distance(&self, direction: f64) -> f64 {
        reach_along(
            self.footprint.points(),
            [self.com[0], self.com[1]],
            direction,
        )
    }
}

/// How far the farthest of `points` lies from `from` along `direction`: for a support polygon
/// and a centre of mass, the lever arm about the edge a push along `direction` tips it over.
pub fn reach_along(points: &[[f64; 2]], from: [f64; 2], direction: f64) -> f64 {
    let (s, c) = direction.sin_cos();
    points
        .iter()
        .map(|p| (p[0] - from[0]) * c + (p[1] - from[1]) * s)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The quasi-static tip check: a push touching at height `h` slides while `mu h margin < d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipCheck {
    /// Object-table friction.
    pub mu: f64,
    /// Safety factor on the tipping moment (1: the bare condition).
    pub margin: f64,
}

impl Default for TipCheck {
    fn default() -> Self {
        TipCheck {
            mu: 0.4,
            margin: 1.25,
        }
    }
}

impl TipCheck {
    /// Ok if a push along `direction` (object frame) touching at world height `h_m` slides;
    /// otherwise why it would tip.
    pub fn check(&self, body: &Body, h_m: f64, direction: f64) -> Result<(), String> {
        let d = body.support_distance(direction);
        let moment = self.mu * h_m * self.margin;
        if moment < d {
            Ok(())
        } else {
            Err(format!(
                "the push would tip the object: touching at {:.1} mm, mu h x {:.2} = {:.1} mm is not under the {:.1} mm from its centre of mass to the support's edge ahead",
                h_m * 1e3,
                self.margin,
                moment * 1e3,
                d * 1e3
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Contour {
        Contour::new(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).unwrap()
    }

    fn stack(loops: impl Fn(f64) -> Vec<Contour>, top: f64, step: f64) -> Vec<Slice> {
        let n = (top / step).round() as usize;
        (0..n)
            .map(|k| {
                let z = (k as f64 + 0.5) * step;
                Slice {
                    z_m: z,
                    loops: loops(z),
                }
            })
            .collect()
    }

    #[test]
    fn a_box_has_its_centre_volume_and_footprint() {
        let b = Body::from_slices(&stack(|_| vec![rect(-0.05, -0.03, 0.05, 0.03)], 0.1, 0.005))
            .unwrap();
        assert!(
            b.com[0].abs() < 1e-9 && b.com[1].abs() < 1e-9,
            "{:?}",
            b.com
        );
        assert!((b.com[2] - 0.05).abs() < 1e-9, "{:?}", b.com);
        assert!(
            (b.volume_m3 - 0.1 * 0.06 * 0.1).abs() < 0.03 * 6e-4,
            "{}",
            b.volume_m3
        );
        assert!((b.footprint.area() - 0.006).abs() < 1e-12);
        assert!((b.support_distance(0.0) - 0.05).abs() < 1e-12);
        assert!((b.support_distance(std::f64::consts::FRAC_PI_2) - 0.03).abs() < 1e-12);
        assert_eq!(b.heights.top_at([0.0, 0.0]), Some(0.0975));
        assert_eq!(b.heights.top_at([0.2, 0.0]), None);
    }

    #[test]
    fn an_l_shape_leans_its_centre_towards_the_tower_and_holes_are_empty() {
        // A 10 x 10 cm plate 1 cm thick with a 2 x 2 cm tower 9 cm tall at one corner, and a
        // 4 x 4 cm hole through the plate.
        let slices = stack(
            |z| {
                let mut l = vec![rect(0.03, 0.03, 0.05, 0.05)];
                if z < 0.01 {
                    l = vec![
                        rect(-0.05, -0.05, 0.05, 0.05),
                        rect(-0.03, -0.03, 0.01, 0.01),
                    ];
                }
                l
            },
            0.1,
            0.005,
        );
        let b = Body::from_slices(&slices).unwrap();
        // The plate with its hole: area 0.0084 centred at +0.0019 (the hole at -0.01 removed).
        let (plate, tower) = (0.01 * 0.0084, 0.09 * 0.0004);
        let plate_x = 0.0016 * 0.01 / 0.0084;
        let want = (plate * plate_x + tower * 0.04) / (plate + tower);
        assert!((b.com[0] - want).abs() < 1e-3, "{:?} vs {want}", b.com);
        assert!((b.com[0] - b.com[1]).abs() < 1e-9);
        assert!(b.heights.top_at([-0.01, -0.01]).is_none(), "the hole");
        assert_eq!(b.heights.top_at([0.04, 0.04]), Some(0.0975));
    }

    #[test]
    fn floaters_do_not_count_and_bad_slices_say_why() {
        let mut slices = stack(|_| vec![rect(-0.05, -0.05, 0.05, 0.05)], 0.05, 0.005);
        slices[0].loops.push(rect(0.2, 0.2, 0.202, 0.202));
        let b = Body::from_slices(&slices).unwrap();
        assert!(
            b.support_distance(0.0) < 0.051,
            "a floater far out is not support"
        );
        assert_eq!(Body::from_slices(&[]), Err(BodyError::NoSlices));
        // A support beside the centre of mass: the body is said to be impossible.
        let mut lopsided = stack(|_| vec![rect(0.0, -0.05, 0.1, 0.05)], 0.05, 0.005);
        lopsided[0].loops = vec![rect(0.08, -0.05, 0.1, 0.05)];
        let e = Body::from_slices(&lopsided).unwrap_err();
        assert!(e.to_string().contains("outside the support"), "{e}");
    }

    #[test]
    fn a_push_high_on_a_narrow_base_tips_and_a_low_one_slides() {
        let b = Body::from_slices(&stack(|_| vec![rect(-0.01, -0.05, 0.01, 0.05)], 0.1, 0.005))
            .unwrap();
        let t = TipCheck::default();
        // Along x the edge is 1 cm out: 0.4 h 1.25 < 0.01 needs h < 2 cm.
        assert!(t.check(&b, 0.015, 0.0).is_ok());
        let e = t.check(&b, 0.05, 0.0).unwrap_err();
        assert!(e.contains("tip"), "{e}");
        // Along y the edge is 5 cm out.
        assert!(t.check(&b, 0.05, std::f64::consts::FRAC_PI_2).is_ok());
    }
}
