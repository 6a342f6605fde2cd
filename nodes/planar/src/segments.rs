//! Oriented segments with the inside on their left (a mesh's cross-section, cut triangle by
//! triangle): winding numbers, integer and generalised, and the inside tests built on them.

/// Whether (x, y) is inside the region bounded by oriented `segments`: a non-zero winding number
/// (a ray along +x), so shells that overlap, as in meshes built of several closed parts, count as
/// their union, and a hole (an inward-facing shell) as a hole.
pub fn inside(segments: &[[[f64; 2]; 2]], x: f64, y: f64) -> bool {
    let mut winding = 0i32;
    for [a, b] in segments {
        if (a[1] > y) != (b[1] > y) {
            let t = (y - a[1]) / (b[1] - a[1]);
            if a[0] + t * (b[0] - a[0]) > x {
                winding += if b[1] > a[1] { 1 } else { -1 };
            }
        }
    }
    winding != 0
}

/// The generalised winding number of the oriented `segments` at (x, y) (Jacobson et al., SIGGRAPH
/// 2013, in 2D): the signed angle they subtend over 2 pi. It is the integer winding number where the
/// region is closed (1 inside a part, 2 where two parts overlap, 0 outside and in holes) and varies
/// smoothly across a gap, so a cut through a mesh that is not watertight (visual meshes often are
/// not) still has a clear inside: |w| > 1/2.
pub fn winding_number(segments: &[[[f64; 2]; 2]], x: f64, y: f64) -> f64 {
    let mut angle = 0.0;
    for [a, b] in segments {
        let (ax, ay, bx, by) = (a[0] - x, a[1] - y, b[0] - x, b[1] - y);
        angle += (ax * by - ay * bx).atan2(ax * bx + ay * by);
    }
    angle / std::f64::consts::TAU
}

/// Inside by the generalised winding number: robust to small gaps, overlapping parts are their
/// union and inward-facing shells are holes.
pub fn inside_robust(segments: &[[[f64; 2]; 2]], x: f64, y: f64) -> bool {
    winding_number(segments, x, y).abs() > 0.5
}

/// Whether segment `[a, b]` lies on the boundary of the inside ([`inside_robust`]): inside on
/// one side and outside on the other, `offset` away from its midpoint.
pub fn on_boundary(segments: &[[[f64; 2]; 2]], [a, b]: &[[f64; 2]; 2], offset: f64) -> bool {
    let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = (dx * dx + dy * dy).sqrt();
    if l == 0.0 {
        return false;
    }
    let n = [-dy / l * offset, dx / l * offset];
    inside_robust(segments, m[0] + n[0], m[1] + n[1])
        != inside_robust(segments, m[0] - n[0], m[1] - n[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A counter-clockwise box of half size `h` around (cx, cy).
    fn square(cx: f64, cy: f64, h: f64) -> Vec<[[f64; 2]; 2]> {
        let c = [
            [cx - h, cy - h],
            [cx + h, cy - h],
            [cx + h, cy + h],
            [cx - h, cy + h],
        ];
        (0..4).map(|i| [c[i], c[(i + 1) % 4]]).collect()
    }

    #[test]
    fn overlapping_parts_are_their_union_and_gaps_are_bridged() {
        let mut two = square(0.0, 0.0, 1.0);
        two.extend(square(0.5, 0.0, 1.0));
        assert!((winding_number(&two, 0.2, 0.0) - 2.0).abs() < 1e-9);
        assert!((winding_number(&two, -0.8, 0.0) - 1.0).abs() < 1e-9);
        assert!(inside(&two, 1.2, 0.0) && !inside(&two, 2.0, 0.0));
        // One side missing: the integer test loses the box, the generalised one keeps it.
        let gap: Vec<_> = square(0.0, 0.0, 1.0).into_iter().take(3).collect();
        assert!(inside_robust(&gap, 0.0, 0.0) && !inside_robust(&gap, 3.0, 0.0));
        let edges = square(0.0, 0.0, 1.0);
        assert!(edges.iter().all(|s| on_boundary(&edges, s, 0.01)));
        // Inside both parts, the second box's left side is no boundary.
        assert!(!on_boundary(&two, &two[7], 0.01));
    }
}
