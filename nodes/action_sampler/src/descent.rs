//! Beyond the report: where the finger comes down. A push's finger descends vertically at a point
//! behind the contact; on an object that overhangs (or next to a wide one) the hand can land on
//! it and press it into the table, the report's "squeezing". The object above push height is
//! known only through the NeRF: its contours at heights from just below the finger's bottom up
//! to the object's top ([`Overhang`]). A descent is clear when no box of the pusher, at the
//! height its bottom reaches, overlaps a slice at or above that height; otherwise the finger
//! comes down farther back along the push (an approach), up to a limit, or the push is refused.
use planar::pusher::polygons_overlap;
pub use planar::Slice;
use planar::{Pusher, PANDA_HAND};

/// The object slice by slice, from just above the table (or, without a body, from below push
/// height) to its top, and its body from those slices when they make one.
#[derive(Debug, Clone, PartialEq)]
pub struct Overhang {
    pub push_z_m: f64,
    pub slices: Vec<Slice>,
    /// The centre of mass and support footprint ([`planar::Body::from_slices`]); `None` where
    /// the slices make none (the sampler then pushes at `push_z_m`).
    pub body: Option<planar::Body>,
}

impl Overhang {
    /// The object's top as far as the slices tell (the highest slice with something in it).
    pub fn top_m(&self) -> f64 {
        self.slices
            .iter()
            .filter(|s| !s.loops.is_empty())
            .map(|s| s.z_m)
            .fold(self.push_z_m, f64::max)
    }

    /// How far the pusher's front reaches ahead of the tip on this object.
    pub fn reach(&self, pusher: &Pusher) -> f64 {
        self.reach_at(pusher, self.push_z_m)
    }

    /// How far the pusher's front reaches ahead of the tip at `push_z_m` on this object.
    pub fn reach_at(&self, pusher: &Pusher, push_z_m: f64) -> f64 {
        pusher.reach_at(push_z_m, self.top_m())
    }
}

/// The heights to slice at for a push at `push_z_m` with `pusher`: from the lowest box bottom to
/// `top_m`, every `step_m`.
pub fn slice_heights(push_z_m: f64, pusher: &Pusher, step_m: f64, top_m: f64) -> Vec<f64> {
    let lowest = pusher
        .boxes
        .iter()
        .map(|b| b.bottom_m)
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    let start = (push_z_m + lowest).max(0.001);
    let n = ((top_m - start) / step_m).floor().max(0.0) as usize;
    (0..=n).map(|k| start + k as f64 * step_m).collect()
}

#[derive(Debug, Clone, PartialEq)]
pub struct DescentCheck {
    pub pusher: Pusher,
    /// Clearance kept around each box (m).
    pub margin_m: f64,
    /// The approach grows in these steps (m) up to `max_approach_m`.
    pub step_m: f64,
    pub max_approach_m: f64,
}

impl Default for DescentCheck {
    fn default() -> Self {
        DescentCheck {
            pusher: PANDA_HAND,
            margin_m: 0.005,
            step_m: 0.005,
            max_approach_m: 0.1,
        }
    }
}

impl DescentCheck {
    /// The default check with the approach grown up to `max_approach_m`, when `on`; no check
    /// otherwise (the `squeeze_check` setting).
    pub fn when(on: bool, max_approach_m: f64) -> Option<DescentCheck> {
        on.then(|| DescentCheck {
            max_approach_m,
            ..DescentCheck::default()
        })
    }

    /// The height of the first slice a pusher with its tip at `tip` (object frame), pushing
    /// along `direction`, would land on, if any.
    pub fn lands_on(&self, overhang: &Overhang, tip: [f64; 2], direction: f64) -> Option<f64> {
        self.lands_on_at(overhang, overhang.push_z_m, tip, direction)
    }

    /// [`Self::lands_on`] with the tip coming down to `push_z_m`.
    pub fn lands_on_at(
        &self,
        overhang: &Overhang,
        push_z_m: f64,
        tip: [f64; 2],
        direction: f64,
    ) -> Option<f64> {
        for b in self.pusher.boxes {
            let bottom = push_z_m + b.bottom_m;
            let footprint = self.pusher.footprint(b, tip, direction, self.margin_m);
            for s in overhang.slices.iter().filter(|s| s.z_m >= bottom - 1e-9) {
                if s.loops
                    .iter()
                    .any(|c| polygons_overlap(&footprint, c.points()))
                {
                    return Some(s.z_m);
                }
            }
        }
        None
    }

    /// The smallest approach (m) at which the finger comes down clear of the object, for a push
    /// at `contact` along `direction` (object frame); or why there is none.
    pub fn clear_approach(
        &self,
        overhang: &Overhang,
        contact: [f64; 2],
        direction: f64,
    ) -> Result<f64, String> {
        self.clear_approach_at(overhang, overhang.push_z_m, contact, direction)
    }

    /// [`Self::clear_approach`] with the tip coming down to `push_z_m`.
    pub fn clear_approach_at(
        &self,
        overhang: &Overhang,
        push_z_m: f64,
        contact: [f64; 2],
        direction: f64,
    ) -> Result<f64, String> {
        let reach = overhang.reach_at(&self.pusher, push_z_m);
        let steps = (self.max_approach_m / self.step_m).floor() as usize;
        let mut blocked = None;
        for k in 0..=steps {
            let approach = k as f64 * self.step_m;
            let tip = self
                .pusher
                .descent_point(contact, direction, reach, approach);
            match self.lands_on_at(overhang, push_z_m, tip, direction) {
                None => return Ok(approach),
                Some(z) if blocked.is_none() => blocked = Some(z),
                Some(_) => {}
            }
        }
        Err(format!("the finger would land on the object (the NeRF's slice at z = {:.3} m) wherever it came down up to {:.3} m behind the contact", blocked.unwrap_or(f64::NAN), self.max_approach_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use planar::Contour;

    fn square(cx: f64, cy: f64, h: f64) -> Contour {
        Contour::new(vec![
            [cx - h, cy - h],
            [cx + h, cy - h],
            [cx + h, cy + h],
            [cx - h, cy + h],
        ])
        .unwrap()
    }

    /// A 10 cm cube pushed at half height: its slices up to its top.
    fn cube() -> Overhang {
        Overhang {
            push_z_m: 0.05,
            slices: slice_heights(0.05, &PANDA_HAND, 0.005, 0.1)
                .into_iter()
                .map(|z| Slice {
                    z_m: z,
                    loops: vec![square(0.0, 0.0, 0.05)],
                })
                .collect(),
            body: None,
        }
    }

    #[test]
    fn slices_reach_from_the_pads_bottom_to_the_top() {
        let z = slice_heights(0.05, &PANDA_HAND, 0.005, 0.1);
        assert!(
            (z[0] - 0.0405).abs() < 1e-12 && (0.1 - z.last().unwrap()) < 0.005,
            "{z:?}"
        );
    }

    #[test]
    fn a_straight_push_on_a_face_comes_down_clear() {
        let c = DescentCheck::default();
        assert_eq!(c.clear_approach(&cube(), [-0.05, 0.0], 0.0), Ok(0.0));
    }

    #[test]
    fn a_push_along_a_face_moves_back_until_the_palm_clears_the_cube() {
        // Along the cube's -y face from its middle: the palm, 21 cm across, lies over the cube
        // until the tip is past the face's end by half the palm's depth and the margin.
        let c = DescentCheck::default();
        let a = c.clear_approach(&cube(), [0.0, -0.05], 0.0).unwrap();
        let tip_x = -(PANDA_HAND.reach_m + PANDA_HAND.standoff_m + a);
        assert!(
            tip_x + 0.0317 + 0.005 <= -0.05 + 1e-9,
            "approach {a}: tip at {tip_x}"
        );
        assert!(a > 0.0 && a < 0.05, "{a}");
    }

    #[test]
    fn an_overhang_over_the_descent_point_is_refused_or_avoided() {
        // A slab 15 cm wide over the push height, reaching 20 cm out behind the contact: no
        // approach within 10 cm clears it.
        let mut o = cube();
        o.slices.push(Slice {
            z_m: 0.095,
            loops: vec![Contour::new(vec![
                [-0.3, -0.15],
                [0.05, -0.15],
                [0.05, 0.15],
                [-0.3, 0.15],
            ])
            .unwrap()],
        });
        let c = DescentCheck::default();
        let e = c.clear_approach(&o, [-0.05, 0.0], 0.0).unwrap_err();
        assert!(e.contains("would land on the object"), "{e}");
        // With a longer reach back the finger clears it.
        let far = DescentCheck {
            max_approach_m: 0.3,
            ..DescentCheck::default()
        };
        assert!(far.clear_approach(&o, [-0.05, 0.0], 0.0).unwrap() > 0.15);
    }

    #[test]
    fn a_second_piece_of_the_object_counts_as_much_as_the_largest() {
        // At one height the object is two pieces: a small one behind the contact, where the
        // finger comes down.
        let mut o = cube();
        let piece = Contour::new(vec![
            [-0.12, -0.02],
            [-0.09, -0.02],
            [-0.09, 0.02],
            [-0.12, 0.02],
        ])
        .unwrap();
        o.slices.push(Slice {
            z_m: 0.06,
            loops: vec![square(0.0, 0.0, 0.05), piece],
        });
        let c = DescentCheck::default();
        assert!(c
            .lands_on(
                &o,
                PANDA_HAND.descent_point([-0.05, 0.0], 0.0, o.reach(&PANDA_HAND), 0.0),
                0.0
            )
            .is_some());
        assert!(c.clear_approach(&o, [-0.05, 0.0], 0.0).unwrap() > 0.03);
    }
}
