//! The pusher as seen from above: boxes in the push frame at the finger tip (x along the push,
//! y to its left, heights above the tip), how far its front reaches ahead of the tip, and the gap
//! it comes down at before a contact. The planner (which checks where the finger lands) and the
//! simulator (which measures its hand) share it; a panda_sim test checks that the Panda's hand
//! lies inside [`PANDA_HAND`].
use crate::polygon::contains;

/// One box of the pusher: its footprint in the push frame and the height of its bottom above the
/// finger tip (it reaches up from there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PusherBox {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub bottom_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Pusher {
    /// How far the pusher's front lies ahead of the tip along the push (m).
    pub reach_m: f64,
    /// The gap between the pusher's front and the contact point where it comes down (m).
    pub standoff_m: f64,
    pub boxes: &'static [PusherBox],
}

/// The Panda's hand with the fingers closed, yawed along the push (either side forward: the
/// boxes are symmetric under a half turn): the palm, 20 cm across and from 3.7 cm above the tip,
/// and the closed fingers, reaching 1 cm below it. Measured from the collision shapes of
/// `example-robot-data`'s panda (panda_sim's `hand_lies_inside_the_shared_pusher_model` test).
pub const PANDA_HAND: Pusher = Pusher {
    reach_m: 0.0317,
    standoff_m: 0.02,
    boxes: &[
        PusherBox {
            x: [-0.0317, 0.0317],
            y: [-0.105, 0.105],
            bottom_m: 0.037,
        },
        PusherBox {
            x: [-0.0115, 0.0115],
            y: [-0.0265, 0.0265],
            bottom_m: -0.010,
        },
    ],
};

impl Pusher {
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
        // The palm reaches only what is taller than 3.7 cm above the tip.
        assert_eq!(h.reach_at(0.05, 0.1), h.reach_m);
        assert_eq!(h.reach_at(0.068, 0.1), 0.0115);
        assert!(p[0].abs() < 1e-12 && (p[1] + 0.0617).abs() < 1e-12, "{p:?}");
        let f = h.footprint(&h.boxes[0], [0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.0);
        // Turned a quarter: the palm's width now lies along x.
        let xs: Vec<f64> = f.iter().map(|c| c[0]).collect();
        assert!(
            (xs.iter().cloned().fold(f64::MIN, f64::max) - 0.105).abs() < 1e-12,
            "{f:?}"
        );
    }

    #[test]
    fn overlap_is_found_by_corners_and_by_crossing_edges() {
        let sq = |cx: f64, cy: f64, h: f64| {
            vec![
                [cx - h, cy - h],
                [cx + h, cy - h],
                [cx + h, cy + h],
                [cx - h, cy + h],
            ]
        };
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
