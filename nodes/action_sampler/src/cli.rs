//! The node's command line and how it turns into the sampler's settings and surface, shared by
//! the node and `nerfpush replay-check`.
use crate::descent::{slice_heights, DescentCheck, Overhang, Slice};
use crate::{Error, PlanParams, Result, SamplerConfig};
use clap::Parser;
use nerfpush_msgs::{GetSurfaceRequest, GetSurfaceResponse};
use planar::Contour;

#[derive(Parser, Debug)]
#[command(
    name = "action_sampler",
    about = "The report's push actions on the object's NeRF contour"
)]
pub struct Args {
    /// World height of the finger tip while pushing (the object's push_z_m).
    #[arg(long)]
    pub push_z: f64,
    /// Draw random pushes, one per result (data collection).
    #[arg(long)]
    pub explore: bool,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Pushes per random trajectory.
    #[arg(long, default_value_t = 10)]
    pub trajectory_length: u32,
    /// The first push id of explore mode (several samplers can share a bag).
    #[arg(long, default_value_t = 1)]
    pub first_push_id: u64,
    /// Check the finger's descent against the NeRF's slices above push height (true) or push
    /// where the report's rule says (false).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub squeeze_check: bool,
    /// How far farther back than usual the finger may come down to clear the object (m).
    #[arg(long, default_value_t = 0.1)]
    pub max_approach: f64,
    /// Points along the contour the actions are grounded on.
    #[arg(long, default_value_t = 128)]
    pub contour_points: u32,
    /// Grid cells per side of each NeRF slice.
    #[arg(long, default_value_t = 128)]
    pub resolution: u32,
    /// Height between the slices above push height (m).
    #[arg(long, default_value_t = 0.005)]
    pub slice_step: f64,
    /// The node whose `object_reset_pose` puts the object back between trajectories.
    #[arg(long, default_value = "/panda_sim")]
    pub sim_node: String,
}

impl Args {
    /// The sampler's settings for these arguments.
    pub fn sampler_config(&self) -> SamplerConfig {
        let check = DescentCheck::when(self.squeeze_check, self.max_approach);
        SamplerConfig {
            plan: PlanParams {
                push_z_m: self.push_z,
                check,
                ..PlanParams::default()
            },
            explore: self.explore,
            seed: self.seed,
            trajectory_length: self.trajectory_length,
            first_push_id: self.first_push_id,
            ..SamplerConfig::default()
        }
    }
}

/// The contour at push height and the slices above it, from surface_server.
///
/// `ask` answers a GetSurface request: the node calls surface_server, `nerfpush replay-check`
/// answers from the NeRF in process, so both ground actions on the same slices.
pub fn fetch_surface(
    mut ask: impl FnMut(GetSurfaceRequest) -> Result<GetSurfaceResponse>,
    args: &Args,
) -> Result<(Contour, Overhang)> {
    let mut call = |z: f64| {
        ask(GetSurfaceRequest {
            z,
            tau: 1.0,
            resolution: args.resolution,
            points: args.contour_points,
        })
    };
    let at_push = call(args.push_z)?;
    if !at_push.success {
        return Err(Error::NoContour {
            z_m: args.push_z,
            message: at_push.message,
        });
    }
    let contour = contour_of(&at_push)?;
    let mut slices = Vec::new();
    // From the finger's bottom up to the top of the NeRF's box: a height where nothing is
    // (a gap under an overhang) does not end the search, only the box does.
    for z in slice_heights(
        args.push_z,
        &planar::PANDA_HAND,
        args.slice_step,
        args.push_z + 0.5,
    ) {
        let r = call(z)?;
        if !r.success {
            if r.message.contains("outside") {
                break;
            }
            continue;
        }
        let mut loops = vec![contour_of(&r)?];
        // The other pieces (and holes) at this height; a loop too small to be a polygon is skipped.
        loops.extend(
            r.other_loops
                .iter()
                .filter_map(|p| Contour::try_from(p).ok()),
        );
        slices.push(Slice { z_m: z, loops });
    }
    Ok((
        contour,
        Overhang {
            push_z_m: args.push_z,
            slices,
        },
    ))
}

pub fn contour_of(r: &GetSurfaceResponse) -> Result<Contour> {
    // The largest loop: what actions are grounded on.
    Contour::try_from(&r.contour.polygon).map_err(|cause| Error::Contour { cause })
}
