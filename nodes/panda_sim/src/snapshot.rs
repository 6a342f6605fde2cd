//! The scene drawn from above, so a person can see what a push did: the table and the push
//! workspace, the object's collision parts (where it started as an outline, where it is now
//! filled), the arm's links and hand as their collision shapes' silhouettes (translucent, higher
//! ones on top), and the finger tip's path.
use crate::push::PushParams;
use crate::world::World;
use image::{Rgb, RgbImage};
use planar::Pose2;
use rapier3d::prelude::*;

/// Pixels per metre and the world rectangle drawn (x from `X0`, y centred on 0).
const SCALE: f64 = 700.0;
const X0: f64 = -0.15;
const WIDTH_M: f64 = 1.15;
const HEIGHT_M: f64 = 1.0;

pub const TABLE: Rgb<u8> = Rgb([236, 228, 214]);
const WORKSPACE: Rgb<u8> = Rgb([170, 160, 140]);
pub const OBJECT: Rgb<u8> = Rgb([222, 110, 40]);
const OBJECT_BEFORE: Rgb<u8> = Rgb([150, 70, 20]);
const ARM: Rgb<u8> = Rgb([70, 80, 95]);
const HAND: Rgb<u8> = Rgb([30, 60, 160]);
const TRAIL: Rgb<u8> = Rgb([200, 20, 30]);

/// What to draw besides the current state.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// The object's outline at an earlier pose (x, y, theta), e.g. before a push.
    pub object_before: Option<Pose2>,
    /// Finger-tip positions (x, y) in order.
    pub tip_path: Vec<[f64; 2]>,
}

/// Where the world point (x, y) lands in the picture (pixels, x right, y down).
pub fn to_px(x: f64, y: f64) -> (f32, f32) {
    // x to the right, y up (the image's rows go down).
    (
        ((x - X0) * SCALE) as f32,
        ((HEIGHT_M / 2.0 - y) * SCALE) as f32,
    )
}

/// The outline of a convex collider seen from above: its support points in 64 horizontal
/// directions, in order (a convex polygon).
fn silhouette(col: &Collider, pose: &Pose) -> Option<Vec<(f32, f32)>> {
    let support = col.shape().as_support_map()?;
    let n = 64;
    Some(
        (0..n)
            .map(|k| {
                let a = k as f32 / n as f32 * std::f32::consts::TAU;
                let world_dir = Vector::new(a.cos(), a.sin(), 0.0);
                let p = pose.transform_point(
                    support.local_support_point(pose.rotation.inverse() * world_dir),
                );
                to_px(p.x as f64, p.y as f64)
            })
            .collect(),
    )
}

/// Blends `color` over the convex polygon `poly` (pixels), with opacity `alpha`.
fn fill_convex(img: &mut RgbImage, poly: &[(f32, f32)], color: Rgb<u8>, alpha: f32) {
    if poly.len() < 3 {
        return;
    }
    let (w, h) = (img.width() as i64, img.height() as i64);
    let x0 = poly
        .iter()
        .map(|p| p.0)
        .fold(f32::INFINITY, f32::min)
        .floor()
        .max(0.0) as i64;
    let x1 = (poly
        .iter()
        .map(|p| p.0)
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil() as i64)
        .min(w - 1);
    let y0 = poly
        .iter()
        .map(|p| p.1)
        .fold(f32::INFINITY, f32::min)
        .floor()
        .max(0.0) as i64;
    let y1 = (poly
        .iter()
        .map(|p| p.1)
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil() as i64)
        .min(h - 1);
    // The polygon's winding, from its signed area, decides which side of each edge is inside.
    let area: f32 = (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum();
    let sign = area.signum();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let inside = (0..poly.len()).all(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                sign * ((b.0 - a.0) * (py - a.1) - (b.1 - a.1) * (px - a.0)) >= 0.0
            });
            if inside {
                let p = img.get_pixel_mut(x as u32, y as u32);
                for c in 0..3 {
                    p.0[c] =
                        (p.0[c] as f32 * (1.0 - alpha) + color.0[c] as f32 * alpha).round() as u8;
                }
            }
        }
    }
}

fn outline(img: &mut RgbImage, poly: &[(f32, f32)], color: Rgb<u8>) {
    for i in 0..poly.len() {
        imageproc::drawing::draw_line_segment_mut(img, poly[i], poly[(i + 1) % poly.len()], color);
    }
}

/// The object's collision parts placed at `pose2d` (x, y, theta), keeping its current height
/// and tilt relative to the current pose's frame.
fn object_poses_at(world: &World, pose2d: Pose2) -> Vec<(ColliderHandle, Pose)> {
    let body = world.physics.bodies.get(world.object).unwrap();
    let now = world.object_pose2d();
    let shift = Pose::from_parts(
        Vector::new((pose2d.x - now.x) as f32, (pose2d.y - now.y) as f32, 0.0),
        Rotation::IDENTITY,
    );
    // Rotate about the object's own vertical axis through its centre.
    let c = body.translation();
    let turn = Pose::from_parts(
        c,
        Rotation::from_rotation_z((pose2d.theta - now.theta) as f32),
    ) * Pose::from_parts(-c, Rotation::IDENTITY);
    world
        .object_colliders
        .iter()
        .map(|h| {
            (
                *h,
                shift * turn * world.collider_pose(world.physics.colliders.get(*h).unwrap()),
            )
        })
        .collect()
}

/// Draws the scene from above.
pub fn draw(world: &World, overlay: &Overlay) -> RgbImage {
    let mut img = RgbImage::from_pixel(
        (WIDTH_M * SCALE) as u32,
        (HEIGHT_M * SCALE) as u32,
        Rgb([255, 255, 255]),
    );
    // The table top and the push workspace.
    let corners = |x0: f64, x1: f64, y0: f64, y1: f64| {
        vec![to_px(x0, y0), to_px(x1, y0), to_px(x1, y1), to_px(x0, y1)]
    };
    let table = planar::TABLE;
    fill_convex(
        &mut img,
        &corners(table.x[0], table.x[1], table.y[0], table.y[1]),
        TABLE,
        1.0,
    );
    let [wx0, wx1, wy0, wy1] = PushParams::default().workspace.bounds();
    outline(&mut img, &corners(wx0, wx1, wy0, wy1), WORKSPACE);
    // The arm's base.
    imageproc::drawing::draw_hollow_circle_mut(
        &mut img,
        (to_px(0.0, 0.0).0 as i32, to_px(0.0, 0.0).1 as i32),
        (0.1 * SCALE) as i32,
        ARM,
    );

    if let Some(before) = overlay.object_before {
        for (h, pose) in object_poses_at(world, before) {
            if let Some(poly) = silhouette(world.physics.colliders.get(h).unwrap(), &pose) {
                outline(&mut img, &poly, OBJECT_BEFORE);
            }
        }
    }
    for h in &world.object_colliders {
        let col = world.physics.colliders.get(*h).unwrap();
        if let Some(poly) = silhouette(col, &world.collider_pose(col)) {
            fill_convex(&mut img, &poly, OBJECT, 1.0);
        }
    }
    // Arm shapes, lowest first, so what is higher covers what is lower as seen from above.
    let mut arm: Vec<(f32, ColliderHandle, bool)> = Vec::new();
    for (_, body) in &world.arm_bodies {
        let b = world.physics.bodies.get(*body).unwrap();
        for c in b.colliders() {
            let col = world.physics.colliders.get(*c).unwrap();
            arm.push((
                col.compute_aabb().maxs.z,
                *c,
                world.hand_colliders.contains(c),
            ));
        }
    }
    arm.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, c, is_hand) in arm {
        let col = world.physics.colliders.get(c).unwrap();
        if let Some(poly) = silhouette(col, &world.collider_pose(col)) {
            fill_convex(&mut img, &poly, if is_hand { HAND } else { ARM }, 0.35);
            outline(&mut img, &poly, if is_hand { HAND } else { ARM });
        }
    }
    for w in overlay.tip_path.windows(2) {
        imageproc::drawing::draw_line_segment_mut(
            &mut img,
            to_px(w[0][0], w[0][1]),
            to_px(w[1][0], w[1][1]),
            TRAIL,
        );
    }
    let tip = world.tip_position();
    let (tx, ty) = to_px(tip[0], tip[1]);
    imageproc::drawing::draw_filled_circle_mut(&mut img, (tx as i32, ty as i32), 4, TRAIL);
    img
}

/// Draws the scene and writes it as a PNG.
pub fn write_png(world: &World, overlay: &Overlay, path: &std::path::Path) -> Result<(), String> {
    draw(world, overlay)
        .save(path)
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_convex_fill_covers_its_area() {
        let mut img = RgbImage::from_pixel(100, 100, Rgb([0, 0, 0]));
        // A 40 x 20 px rectangle, either winding.
        for poly in [
            vec![(10.0, 10.0), (50.0, 10.0), (50.0, 30.0), (10.0, 30.0)],
            vec![(10.0, 10.0), (10.0, 30.0), (50.0, 30.0), (50.0, 10.0)],
        ] {
            img.pixels_mut().for_each(|p| *p = Rgb([0, 0, 0]));
            fill_convex(&mut img, &poly, Rgb([255, 0, 0]), 1.0);
            let n = img.pixels().filter(|p| p.0[0] == 255).count();
            assert!((n as i64 - 800).abs() <= 80, "{n} px");
        }
        // Half opacity blends.
        let mut img = RgbImage::from_pixel(10, 10, Rgb([0, 0, 200]));
        fill_convex(
            &mut img,
            &[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)],
            Rgb([200, 0, 0]),
            0.5,
        );
        assert_eq!(img.get_pixel(5, 5).0, [100, 0, 100]);
    }

    #[test]
    fn world_points_map_to_pixels_with_y_up() {
        let (x, y) = to_px(0.5, 0.1);
        assert!((x - (0.65 * SCALE) as f32).abs() < 1e-3);
        assert!((y - (0.4 * SCALE) as f32).abs() < 1e-3);
    }
}
