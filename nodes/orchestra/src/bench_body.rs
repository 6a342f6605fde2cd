//! `nerfpush bench body`: the object's body from its NeRF's slices, as action_sampler builds it
//! (centre of mass, support footprint), against the mesh; and what the push height search and
//! the tip check make of random actions on it.
use crate::oracle::Surface;
use crate::{Error, Result};
use nerf::mesh::ColoredMesh;
use planar::body::{fill, reach_along};
use planar::segments::inside_robust;
use planar::{Contour, Pose2, PushAction};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::path::Path;

/// The NeRF's body against the mesh.
#[derive(Debug, Clone, Serialize)]
pub struct BodyCheck {
    pub object: String,
    /// Centre of mass from the NeRF's slices and the mesh's (x, y object frame, z world), m.
    pub com_nerf_m: [f64; 3],
    pub com_mesh_m: [f64; 3],
    pub com_error_m: f64,
    pub footprint_z_m: f64,
    /// The NeRF's slice at the footprint height against the mesh's cross-section there.
    pub footprint_iou: f64,
    /// The support's edge distance from the centre of mass ([`planar::Body::support_distance`])
    /// over 72 directions: the NeRF's footprint hull against the hull of the mesh's vertices
    /// within 1 mm of the table (what it rests on); signed mean (NeRF minus mesh) and largest
    /// difference, m.
    pub support_distance_bias_m: f64,
    pub support_distance_max_error_m: f64,
    /// The smallest support distance over the directions, NeRF and mesh (m).
    pub support_distance_min_nerf_m: f64,
    pub support_distance_min_mesh_m: f64,
}

/// What the planner makes of random actions on the object at rest.
#[derive(Debug, Clone, Serialize)]
pub struct PlanStats {
    pub actions: usize,
    pub planned: usize,
    pub refused_tip: usize,
    pub refused_other: usize,
    /// Push heights chosen (world, m): 10th, 50th and 90th percentile.
    pub push_z_p10_p50_p90_m: [f64; 3],
    /// Touch heights of the planned pushes: 10th, 50th and 90th percentile (m).
    pub touch_z_p10_p50_p90_m: [f64; 3],
    /// Refusal reasons, the first of each kind.
    pub examples: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BodyReport {
    pub check: BodyCheck,
    pub plans: PlanStats,
}

/// The 10th, 50th and 90th percentiles of `v` (NaN where it is empty).
fn percentiles(v: Vec<f64>) -> [f64; 3] {
    if v.is_empty() {
        return [f64::NAN; 3];
    }
    let (p50, p10, p90) = crate::bench_models::percentiles(v);
    [p10, p50, p90]
}

/// The body of `object`'s NeRF at `model` against its mesh in `data`, and `actions` random
/// actions (seeded) planned on it at rest.
pub fn body(
    data: &Path,
    object: &str,
    model: &Path,
    actions: usize,
    seed: u64,
) -> Result<BodyReport> {
    let info = assets::ObjectInfo::load(data, object)
        .map_err(|e| Error::Invalid(format!("{object}: {e}")))?;
    let push_z = info.push_z_m.to_string();
    let argv: Vec<String> = [
        "action_sampler",
        "--push-z",
        &push_z,
        "--height-search",
        "true",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let surface = Surface::from_nerf(model, &argv)?;
    let Some(body) = surface.overhang.body.clone() else {
        return Err(Error::Invalid(format!(
            "{object}'s NeRF makes no body (action_sampler said why on its log)"
        )));
    };
    let urdf = assets::object_dir(data, object).join(&info.urdf);
    let mesh = ColoredMesh::from_urdf_visuals(&urdf).map_err(|cause| Error::NerfModel {
        path: urdf.clone(),
        cause: Box::new(cause),
    })?;
    let com_mesh = [0.0, 0.0, info.com_height_m];
    let com_error_m = (0..3)
        .map(|k| (body.com[k] - com_mesh[k]).powi(2))
        .sum::<f64>()
        .sqrt();

    // The footprint slice on the body's grid, against the mesh's cross-section.
    let hm = &body.heights;
    let low = surface
        .overhang
        .slices
        .first()
        .ok_or_else(|| Error::Invalid("no slices".into()))?;
    let loops: Vec<&Contour> = low
        .loops
        .iter()
        .filter(|c| c.area() >= planar::body::MIN_LOOP_AREA_M2)
        .collect();
    let nerf_mask = fill(&loops, hm.origin, hm.cell, hm.w, hm.h);
    let segments = mesh.cross_section(body.footprint_z_m - info.com_height_m);
    let (mut both, mut either) = (0usize, 0usize);
    for (k, n) in nerf_mask.iter().enumerate() {
        let c = [
            hm.origin[0] + ((k % hm.w) as f64 + 0.5) * hm.cell,
            hm.origin[1] + ((k / hm.w) as f64 + 0.5) * hm.cell,
        ];
        let m = inside_robust(&segments, c[0], c[1]);
        both += (*n && m) as usize;
        either += (*n || m) as usize;
    }

    // What the mesh rests on: its vertices within 1 mm of the table.
    let (lo, _) = mesh.bounds();
    let resting: Vec<[f64; 2]> = mesh
        .vertices
        .iter()
        .filter(|p| p.z < lo.z + 0.001)
        .map(|p| [p.x, p.y])
        .collect();
    let support = Contour::hull_of(&resting)
        .map_err(|e| Error::Invalid(format!("{object}'s mesh rests on nothing: {e}")))?;
    let mesh_d = |dir: f64| reach_along(support.points(), [0.0, 0.0], dir);
    let dirs: Vec<f64> = (0..72)
        .map(|k| k as f64 * std::f64::consts::TAU / 72.0)
        .collect();
    let diffs: Vec<f64> = dirs
        .iter()
        .map(|d| body.support_distance(*d) - mesh_d(*d))
        .collect();
    let check = BodyCheck {
        object: object.to_string(),
        com_nerf_m: body.com,
        com_mesh_m: com_mesh,
        com_error_m,
        footprint_z_m: body.footprint_z_m,
        footprint_iou: both as f64 / either.max(1) as f64,
        support_distance_bias_m: diffs.iter().sum::<f64>() / diffs.len() as f64,
        support_distance_max_error_m: diffs.iter().fold(0.0, |m, d| m.max(d.abs())),
        support_distance_min_nerf_m: dirs
            .iter()
            .map(|d| body.support_distance(*d))
            .fold(f64::INFINITY, f64::min),
        support_distance_min_mesh_m: dirs
            .iter()
            .map(|d| mesh_d(*d))
            .fold(f64::INFINITY, f64::min),
    };

    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let pose = Pose2::new(0.5, 0.0, 0.0);
    let (mut z, mut touch, mut examples) = (Vec::new(), Vec::new(), Vec::<String>::new());
    let (mut refused_tip, mut refused_other) = (0, 0);
    for _ in 0..actions {
        let a = PushAction::from_unit([rng.random(), rng.random(), rng.random()]);
        match action_sampler::plan(
            &a,
            &pose,
            &surface.contour,
            Some(&surface.overhang),
            &surface.plan,
        ) {
            Ok(p) => {
                z.push(p.push_z_m);
                if let Some(t) = p.touch {
                    touch.push(t.height_m);
                }
            }
            Err(e) => {
                let tip = e.contains("would tip");
                if tip {
                    refused_tip += 1;
                } else {
                    refused_other += 1;
                }
                let kind = |s: &str| s.contains("would tip");
                if !examples.iter().any(|x| kind(x) == tip) {
                    examples.push(e);
                }
            }
        }
    }
    let plans = PlanStats {
        actions,
        planned: z.len(),
        refused_tip,
        refused_other,
        push_z_p10_p50_p90_m: percentiles(z),
        touch_z_p10_p50_p90_m: percentiles(touch),
        examples,
    };
    Ok(BodyReport { check, plans })
}
