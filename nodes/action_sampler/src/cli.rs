//! The node's command line and how it turns into the sampler's settings and surface, shared by
//! the node and `nerfpush replay-check`.
use crate::descent::{DescentCheck, Overhang, Slice};
use crate::plan::HeightSearch;
use crate::{Error, PlanParams, Result, SamplerConfig};
use clap::Parser;
use nerfpush_msgs::{GetSurfaceRequest, GetSurfaceResponse};
use planar::Contour;
use planar::{Body, TipCheck};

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
    /// Height between the slices (m).
    #[arg(long, default_value_t = 0.005)]
    pub slice_step: f64,
    /// World height of the slice that stands for the object's support footprint, just above
    /// the table (m).
    #[arg(long, default_value_t = 0.003)]
    pub footprint_z: f64,
    /// Choose each push's height from the NeRF (the lowest at which the hand comes down clear,
    /// its pads touch first and the push slides), or push every push at --push-z (false, the
    /// default: measured on 400-push collections it did not lower the tip rates, see the README).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub height_search: bool,
    /// With --height-search, refuse a push predicted to tip the object at every height:
    /// mu h margin >= d (true), or choose by the hand's geometry alone (false).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub tip_check: bool,
    /// The tip check's object-table friction mu.
    #[arg(long, default_value_t = 0.4)]
    pub tip_friction: f64,
    /// The tip check's safety factor on the tipping moment.
    #[arg(long, default_value_t = 1.25)]
    pub tip_margin: f64,
    /// A dynamics model directory with a tip head (`nerfpush dynamics train` writes one beside
    /// each model): a push it gives a tip probability of --tip-limit or more is refused with the
    /// reason. Learned from earlier pushes, not from the mesh.
    #[arg(long)]
    pub tip_model: Option<std::path::PathBuf>,
    /// With --tip-model, the tip probability from which a push is refused (1: none is).
    #[arg(long, default_value_t = 0.2)]
    pub tip_limit: f64,
    /// The node whose `object_reset_pose` puts the object back between trajectories.
    #[arg(long, default_value = "/panda_sim")]
    pub sim_node: String,
}

impl Args {
    /// The tip veto of `--tip-model` and `--tip-limit`, if a model is given; a model directory
    /// without a tip head, or a limit outside [0, 1], is an error.
    pub fn tip_veto(&self) -> Result<Option<crate::TipVeto>> {
        let Some(dir) = &self.tip_model else {
            return Ok(None);
        };
        if !(0.0..=1.0).contains(&self.tip_limit) {
            return Err(Error::Invalid(format!(
                "--tip-limit {} is not a probability in [0, 1]",
                self.tip_limit
            )));
        }
        if !dynamics::TipHead::exists(dir) {
            return Err(Error::Invalid(format!(
                "{} holds no tip head (tip.json); `nerfpush dynamics tip` makes one",
                dir.display()
            )));
        }
        let (head, _) = dynamics::TipHead::load(dir)
            .map_err(|e| Error::Invalid(format!("--tip-model: {e}")))?;
        Ok(Some(crate::TipVeto {
            head,
            limit: self.tip_limit,
        }))
    }

    /// The sampler's settings for these arguments.
    pub fn sampler_config(&self) -> SamplerConfig {
        let check = DescentCheck::when(self.squeeze_check, self.max_approach);
        SamplerConfig {
            plan: PlanParams {
                push_z_m: self.push_z,
                check,
                height: self.height_search.then(|| HeightSearch {
                    tip: self.tip_check.then_some(TipCheck {
                        mu: self.tip_friction,
                        margin: self.tip_margin,
                    }),
                    ..HeightSearch::default()
                }),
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

/// The contour at push height, the slices from just above the table (`--footprint-z`) to the
/// object's top, and the object's body from them, from surface_server. Where the slices make no
/// body (an empty footprint, a centre of mass outside it) it says so and the sampler pushes at
/// the object's push height.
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
    // From just above the table up to the top of the NeRF's box: a height where nothing is
    // (a gap under an overhang) does not end the search, only the box does.
    let heights = (0..)
        .map(|k| args.footprint_z + k as f64 * args.slice_step)
        .take_while(|z| *z <= args.push_z + 0.5);
    for z in heights {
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
    // The body only serves the height search: without it nothing is built or warned about.
    let body = args
        .height_search
        .then(|| match slices.first() {
            Some(s) if (s.z_m - args.footprint_z).abs() < 1e-9 => Body::from_slices(&slices),
            _ => Err(planar::BodyError::EmptyFootprint {
                z_m: args.footprint_z,
            }),
        })
        .and_then(|made| {
            made.map_err(|e| {
                tracing::warn!(
                    "the NeRF makes no body for the push height search ({e}): every push at {} m",
                    args.push_z
                )
            })
            .ok()
        });
    Ok((
        contour,
        Overhang {
            push_z_m: args.push_z,
            slices,
            body,
        },
    ))
}

pub fn contour_of(r: &GetSurfaceResponse) -> Result<Contour> {
    // The largest loop: what actions are grounded on.
    Contour::try_from(&r.contour.polygon).map_err(|cause| Error::Contour { cause })
}
