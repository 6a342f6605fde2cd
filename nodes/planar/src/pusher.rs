//! The pusher as seen from above: boxes in the push frame at the finger tip (x along the push,
//! y to its left, heights above the tip), how far its front reaches ahead of the tip, and the gap
//! it comes down at before a contact. The planner (which checks where the finger lands) and the
//! simulator (which measures its hand) share it; a panda_sim test checks that the Panda's hand
//! lies inside [`PANDA_HAND`].
use crate::body::Slice;
use crate::polygon::contains;

/// One box of the pusher: its footprint in the push frame and the heights of its bottom and top
/// above the finger tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PusherBox {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub bottom_m: f64,
    /// Where the part ends above the tip; what lies above it belongs to another box (infinite for
    /// the palm, which reaches up to the arm).
    pub top_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Pusher {
    /// How far the pusher's front lies ahead of the tip along the push (m).
    pub reach_m: f64,
    /// The gap between the pusher's front and the contact point where it comes down (m).
    pub standoff_m: f64,
    pub boxes: &'static [PusherBox],
    /// The names of the boxes, for reasons and reports.
    pub names: &'static [&'static str],
    /// The boxes meant to touch the object: a push whose first touch is by another part (the
    /// finger's mount block, the palm) is not the push planned.
    pub touching: std::ops::Range<usize>,
}

/// The Panda's hand with the fingers closed, yawed along the push (either side forward: the
/// boxes are symmetric under a half turn), from `example-robot-data`'s collision boxes of the
/// fingers (URDF `panda_leftfinger`) and the hand's mesh (panda_sim's
/// `hand_lies_inside_the_shared_pusher_model` test measures them in the simulator):
/// - the rubber pads, 8.75 mm ahead of the tip, from 9.5 mm below it to 9 mm above;
///   (each box is rounded out by 0.1 mm or less so that the simulator's boxes lie inside)
/// - the diagonal part of the fingers above them, as far ahead, up to 28.6 mm;
/// - the screw-mount blocks, 11 mm ahead, from 24 mm up: on a wall taller than the tip plus
///   24 mm the block touches before the pad;
/// - the palm, 21 cm across from 3.7 cm above the tip, a hull that narrows towards its bottom:
///   17.3 mm ahead at 4 cm, 0.25 mm more per mm up, 31.7 mm from 9 cm; modelled as seven bands,
///   each as far ahead as the palm reaches at its top (the first box and the last six).
pub const PANDA_HAND: Pusher = Pusher {
    reach_m: 0.0317,
    standoff_m: 0.02,
    boxes: &[
        palm_band(0.037, 0.040, 0.0173),
        PusherBox {
            x: [-0.0088, 0.0088],
            y: [-0.0152, 0.0152],
            bottom_m: -0.0095,
            top_m: 0.0091,
        },
        PusherBox {
            x: [-0.0088, 0.0088],
            y: [-0.0249, 0.0249],
            bottom_m: 0.0047,
            top_m: 0.0287,
        },
        PusherBox {
            x: [-0.0111, 0.0111],
            y: [-0.0261, 0.0261],
            bottom_m: 0.0240,
            top_m: f64::INFINITY,
        },
        palm_band(0.040, 0.050, 0.0198),
        palm_band(0.050, 0.060, 0.0223),
        palm_band(0.060, 0.070, 0.0248),
        palm_band(0.070, 0.080, 0.0273),
        palm_band(0.080, 0.090, 0.0298),
        palm_band(0.090, f64::INFINITY, 0.0317),
    ],
    names: &[
        "palm",
        "pad",
        "finger",
        "mount block",
        "palm",
        "palm",
        "palm",
        "palm",
        "palm",
        "palm",
    ],
    touching: 1..3,
};

/// A band of the palm between `bottom` and `top` above the tip, reaching `front` ahead of it
/// (and behind it), 21 cm across.
const fn palm_band(bottom: f64, top: f64, front: f64) -> PusherBox {
    PusherBox {
        x: [-front, front],
        y: [-0.105, 0.105],
        bottom_m: bottom,
        top_m: top,
    }
}

/// What the hand meets first as it moves along a push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// The box that touches first (an index into [`Pusher::boxes`]).
    pub part: usize,
    /// How far the tip travels from where it came down before the touch (m).
    pub travel_m: f64,
    /// World height of the touch: the mean height of the slices touched within
    /// [`TOUCH_TOLERANCE_M`] of the first (a wall touched along the hand's height gives its
    /// middle).
    pub height_m: f64,
}

/// Slices the hand reaches within this much farther travel than the first count as touched at
/// once (m).
pub const TOUCH_TOLERANCE_M: f64 = 0.001;

impl Pusher {
    /// What the hand, its tip at `tip` (object frame) and height `tip_z` (world), meets first
    /// moving along `direction` through the object's `slices`; `None` if nothing is in its way.
    /// Each box meets the slices between its bottom and its top; a slice below the table (z <=
    /// 0) is never met.
    pub fn first_touch(
        &self,
        slices: &[Slice],
        tip: [f64; 2],
        direction: f64,
        tip_z: f64,
    ) -> Option<Touch> {
        let mut met: Vec<(usize, f64, f64)> = Vec::new();
        for (k, b) in self.boxes.iter().enumerate() {
            let (lo, hi) = (tip_z + b.bottom_m, tip_z + b.top_m);
            for s in slices
                .iter()
                .filter(|s| s.z_m > 0.0 && s.z_m >= lo && s.z_m <= hi)
            {
                let t = s
                    .loops
                    .iter()
                    .filter_map(|c| self.travel_to(b, tip, direction, c.points()))
                    .fold(f64::INFINITY, f64::min);
                if t.is_finite() {
                    met.push((k, t, s.z_m));
                }
            }
        }
        let first = met.iter().map(|m| m.1).fold(f64::INFINITY, f64::min);
        if !first.is_finite() {
            return None;
        }
        let mut near: Vec<f64> = met
            .iter()
            .filter(|m| m.1 <= first + TOUCH_TOLERANCE_M)
            .map(|m| m.2)
            .collect();
        near.sort_by(f64::total_cmp);
        near.dedup();
        // The part that touches first; where parts tie, the one listed first (the palm).
        let part = met
            .iter()
            .filter(|m| m.1 == first)
            .map(|m| m.0)
            .min()
            .unwrap_or(0);
        Some(Touch {
            part,
            travel_m: first,
            height_m: near.iter().sum::<f64>() / near.len() as f64,
        })
    }

    /// How far the front of the parts that reach below `top_z` lies ahead of the tip, with the
    /// tip at `push_z` (world heights): on an object lower than the palm's bottom only the
    /// fingers push. With no part below the top, the lowest part's.
    pub fn reach_at(&self, push_z: f64, top_z: f64) -> f64 {
        let touching = self
            .boxes
            .iter()
            .filter(|b| push_z + b.bottom_m < top_z)
            .map(|b| b.x[1])
            .fold(f64::NEG_INFINITY, f64::max);
        if touching.is_finite() {
            touching
        } else {
            self.boxes
                .iter()
                .min_by(|a, b| a.bottom_m.total_cmp(&b.bottom_m))
                .map_or(self.reach_m, |b| b.x[1])
        }
    }

    /// Where the tip comes down for a push along `direction` at `contact` (any frame) with a
    /// front `reach` ahead of it, `approach_m` more than the standoff behind the contact.
    pub fn descent_point(
        &self,
        contact: [f64; 2],
        direction: f64,
        reach: f64,
        approach_m: f64,
    ) -> [f64; 2] {
        let back = reach + self.standoff_m + approach_m;
        [
            contact[0] - direction.cos() * back,
            contact[1] - direction.sin() * back,
        ]
    }

    /// The corners of `b`, grown by `margin`, with the tip at `tip` and the push along
    /// `direction` (counter-clockwise).
    pub fn footprint(
        &self,
        b: &PusherBox,
        tip: [f64; 2],
        direction: f64,
        margin: f64,
    ) -> [[f64; 2]; 4] {
        let (s, c) = direction.sin_cos();
        let (x0, x1, y0, y1) = (
            b.x[0] - margin,
            b.x[1] + margin,
            b.y[0] - margin,
            b.y[1] + margin,
        );
        [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
            .map(|[x, y]| [tip[0] + c * x - s * y, tip[1] + s * x + c * y])
    }

    /// How far box `b`, with the tip at `tip` and moving along `direction`, travels before it
    /// touches the closed polygon `poly` (0 if it overlaps it already); `None` if it never does
    /// (the polygon lies outside its path or behind it).
    pub fn travel_to(
        &self,
        b: &PusherBox,
        tip: [f64; 2],
        direction: f64,
        poly: &[[f64; 2]],
    ) -> Option<f64> {
        // The polygon in the push frame at the tip: x along the push, y to its left.
        let frame = crate::Pose2::new(tip[0], tip[1], direction);
        let local = |p: [f64; 2]| {
            let [x, y] = frame.inverse_transform_point(p);
            (x, y)
        };
        let (y0, y1) = (b.y[0], b.y[1]);
        let mut nearest = f64::INFINITY;
        let mut consider = |x: f64| {
            // What lies behind the box's back is left behind as it moves.
            if x >= b.x[0] {
                nearest = nearest.min(x);
            }
        };
        let n = poly.len();
        for i in 0..n {
            let (px, py) = local(poly[i]);
            let (qx, qy) = local(poly[(i + 1) % n]);
            if (y0..=y1).contains(&py) {
                consider(px);
            }
            // Where the edge crosses the sides of the box's path.
            for y in [y0, y1] {
                if (py - y) * (qy - y) < 0.0 {
                    consider(px + (qx - px) * (y - py) / (qy - py));
                }
            }
        }
        nearest.is_finite().then(|| (nearest - b.x[1]).max(0.0))
    }
}

/// Whether the closed polygons `a` and `b` overlap (a vertex of either inside the other, or
/// crossing edges).
pub fn polygons_overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    if a.iter().any(|p| contains(b, *p)) || b.iter().any(|p| contains(a, *p)) {
        return true;
    }
    let cross = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
        (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    };
    let (n, m) = (a.len(), b.len());
    for i in 0..n {
        let (p, q) = (a[i], a[(i + 1) % n]);
        for j in 0..m {
            let (r, s) = (b[j], b[(j + 1) % m]);
            let (d1, d2) = (cross(p, q, r), cross(p, q, s));
            let (d3, d4) = (cross(r, s, p), cross(r, s, q));
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                return true;
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_descent_point_is_behind_the_contact_and_the_footprint_turns_with_the_push() {
        let h = &PANDA_HAND;
        let p = h.descent_point([0.0, 0.0], std::f64::consts::FRAC_PI_2, h.reach_m, 0.01);
        // The palm reaches only what is taller than 3.7 cm above the tip, and its lowest 13 mm
        // (from 3.7 to 5 cm above the tip) are 19.8 mm ahead, not its full 31.7.
        assert_eq!(h.reach_at(0.05, 0.1), 0.0198);
        assert_eq!(h.reach_at(0.0, 0.1), h.reach_m);
        assert_eq!(h.reach_at(0.068, 0.1), 0.0111);
        // Under the mount block's bottom only the pads and fingers reach.
        assert_eq!(h.reach_at(0.02, 0.04), 0.0088);
        assert!(p[0].abs() < 1e-12 && (p[1] + 0.0617).abs() < 1e-12, "{p:?}");
        let f = h.footprint(&h.boxes[0], [0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.0);
        // Turned a quarter: the palm's width now lies along x.
        let xs: Vec<f64> = f.iter().map(|c| c[0]).collect();
        assert!(
            (xs.iter().cloned().fold(f64::MIN, f64::max) - 0.105).abs() < 1e-12,
            "{f:?}"
        );
    }

    /// A square of half side `r` centred at (`cx`, `cy`), counter-clockwise.
    fn sq(cx: f64, cy: f64, r: f64) -> Vec<[f64; 2]> {
        vec![
            [cx - r, cy - r],
            [cx + r, cy - r],
            [cx + r, cy + r],
            [cx - r, cy + r],
        ]
    }

    #[test]
    fn a_box_travels_to_the_nearest_part_of_a_polygon_in_its_path() {
        let h = &PANDA_HAND;
        let pad = &h.boxes[1];
        // A square 10 cm ahead (its face at 5 cm): the pad's front is 8.8 mm ahead of the tip.
        let t = h
            .travel_to(pad, [0.0, 0.0], 0.0, &sq(0.1, 0.0, 0.05))
            .unwrap();
        assert!((t - (0.05 - 0.0088)).abs() < 1e-12, "{t}");
        // Beside the path: never touched; behind the box: left behind.
        assert_eq!(h.travel_to(pad, [0.0, 0.0], 0.0, &sq(0.1, 0.1, 0.02)), None);
        assert_eq!(
            h.travel_to(pad, [0.0, 0.0], 0.0, &sq(-0.1, 0.0, 0.02)),
            None
        );
        // A corner pointing at the pad from the side, at 45 degrees, reached by the box's side:
        // the edge crossing the path's side is nearer than any vertex in it.
        let diamond = vec![[0.1, -0.05], [0.15, 0.0], [0.1, 0.05], [0.05, 0.0]];
        let t = h
            .travel_to(pad, [0.0, 0.02], 0.0, &diamond)
            .expect("in the path");
        // The path's lower side is y = 0.02 - 0.0152 = 0.0048: the edge from (0.05, 0) to
        // (0.1, 0.05) crosses it at x = 0.0548.
        assert!((t - (0.0548 - 0.0088)).abs() < 1e-9, "{t}");
        // Turned: the push along +y meets the square's lower face.
        let t = h
            .travel_to(
                pad,
                [0.0, -0.2],
                std::f64::consts::FRAC_PI_2,
                &sq(0.0, 0.0, 0.05),
            )
            .unwrap();
        assert!((t - (0.15 - 0.0088)).abs() < 1e-9, "{t}");
    }

    #[test]
    fn the_pad_touches_a_low_wall_and_the_mount_block_a_tall_one() {
        let h = &PANDA_HAND;
        let wall = |top: f64| -> Vec<Slice> {
            (1..=(top / 0.005).round() as usize)
                .map(|k| Slice {
                    z_m: k as f64 * 0.005,
                    loops: vec![crate::Contour::new(sq(0.1, 0.0, 0.05)).unwrap()],
                })
                .collect()
        };
        // A 3 cm wall pushed with the tip at 1.5 cm: the pads and the fingers' diagonal meet it
        // together, from the pads' bottom (5.5 mm) up to its top: the slices 1 to 3 cm.
        let t = h.first_touch(&wall(0.03), [0.0, 0.0], 0.0, 0.015).unwrap();
        assert!(h.touching.contains(&t.part), "{}", h.names[t.part]);
        assert!((t.travel_m - (0.05 - 0.0088)).abs() < 1e-12, "{t:?}");
        assert!((t.height_m - 0.02).abs() < 1e-9, "{t:?}");
        // A 10 cm wall with the tip at 6.8 cm: the mount block, 11 mm ahead from 9.2 cm up,
        // touches 2.3 mm before the pad.
        let t = h.first_touch(&wall(0.1), [0.0, 0.0], 0.0, 0.068).unwrap();
        assert_eq!(h.names[t.part], "mount block");
        assert!((t.travel_m - (0.05 - 0.0111)).abs() < 1e-12, "{t:?}");
        // Low enough that the palm's bottom is under the top: the palm, whose band at 5-6 cm
        // above the tip (the wall's top is 5.8 cm above it) is 22.3 mm ahead.
        let t = h.first_touch(&wall(0.1), [0.0, 0.0], 0.0, 0.042).unwrap();
        assert_eq!(h.names[t.part], "palm");
        assert!((t.travel_m - (0.05 - 0.0223)).abs() < 1e-12, "{t:?}");
        // Nothing in the way.
        assert_eq!(h.first_touch(&wall(0.03), [0.0, 0.2], 0.0, 0.015), None);
    }

    #[test]
    fn overlap_is_found_by_corners_and_by_crossing_edges() {
        assert!(polygons_overlap(&sq(0.0, 0.0, 1.0), &sq(1.5, 0.0, 1.0)));
        assert!(!polygons_overlap(&sq(0.0, 0.0, 1.0), &sq(2.5, 0.0, 1.0)));
        // A cross: no corner of either inside the other, edges cross.
        let wide = vec![[-3.0, -0.5], [3.0, -0.5], [3.0, 0.5], [-3.0, 0.5]];
        let tall = vec![[-0.5, -3.0], [0.5, -3.0], [0.5, 3.0], [-0.5, 3.0]];
        assert!(polygons_overlap(&wide, &tall));
        assert!(
            polygons_overlap(&sq(0.0, 0.0, 5.0), &sq(0.0, 0.0, 1.0)),
            "one inside the other"
        );
    }
}
