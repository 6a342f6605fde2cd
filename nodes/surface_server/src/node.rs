//! The `surface_server` node's logic, without DDS: a GetSurface request in, its response out.
use nerf::surface;
use nerf::Nerf;
use nerfpush_msgs::{
    GetSurfaceRequest, GetSurfaceResponse, Header, Point32, Polygon, PolygonStamped, Time,
};
use std::time::Instant;

/// The frame the contour is given in: the object's (its URDF's) frame, as panda_sim's /tf names it.
pub const OBJECT_FRAME: &str = "object";

/// The most loops besides the contour a response carries.
pub const MAX_OTHER_LOOPS: usize = 64;

/// Answer one query. Bad numbers and a z that cuts no object give `success = false` with the reason.
pub fn answer(nerf: &Nerf, req: &GetSurfaceRequest, stamp: Time) -> GetSurfaceResponse {
    let started = Instant::now();
    let mut resp = GetSurfaceResponse {
        contour: PolygonStamped {
            header: Header {
                stamp,
                frame_id: OBJECT_FRAME.into(),
            },
            ..Default::default()
        },
        ..Default::default()
    };
    match surface::query(nerf, req.z, req.tau, req.resolution, req.points) {
        Ok((_, s)) => {
            resp.success = true;
            resp.message = format!("{} points, {} component(s)", s.points.len(), s.components);
            resp.contour.polygon = Polygon {
                points: s
                    .points
                    .iter()
                    .map(|p| Point32 {
                        x: p[0] as f32,
                        y: p[1] as f32,
                        z: nerf.frame.world_z_to_object(req.z) as f32,
                    })
                    .collect(),
            };
            resp.width_m = s.extents_m[0];
            resp.length_m = s.extents_m[1];
            resp.r_g = s.r_g;
            resp.components = s.components as u32;
            let z = nerf.frame.world_z_to_object(req.z) as f32;
            // The other loops (largest first after the contour), each resampled like it, and at
            // most MAX_OTHER_LOOPS of them.
            resp.other_loops = s
                .loops
                .iter()
                .skip(1)
                .take(MAX_OTHER_LOOPS)
                .map(|lp| Polygon {
                    points: planar::polygon::resample(
                        lp,
                        (req.points as usize).min(lp.len().max(3)),
                    )
                    .iter()
                    .map(|p| Point32 {
                        x: p[0] as f32,
                        y: p[1] as f32,
                        z,
                    })
                    .collect(),
                })
                .collect();
        }
        Err(e) => {
            resp.success = false;
            resp.message = e.to_string();
        }
    }
    resp.elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    resp
}
