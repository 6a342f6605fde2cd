//! The surface_server node on DDS: its command line, its slice as ROS parameters, the contour at
//! its own slice latched on `/surface/contour`, and `/surface/get_surface` answered at any height.
use crate::node::answer;
use crate::{Error, Result};
use clap::Parser;
use graph::service::GET_SURFACE;
use graph::topics::SURFACE_CONTOUR;
use graph::{Changes, GraphNode, Next, Parameters, Range, WaitSet};
use nerf::Nerf;
use nerfpush_msgs::{GetSurfaceRequest, GetSurfaceResponse, PolygonStamped, Validate};
use ros2_client::service::Server;
use ros2_client::{ParameterValue, Publisher};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "surface_server",
    about = "The object's surface at push height, from its NeRF"
)]
pub struct Args {
    /// Model directory written by `nerfpush nerf train`.
    #[arg(long)]
    pub model: PathBuf,
    /// World height of the contour published at start (default: the object's slice_z_m).
    #[arg(long, allow_hyphen_values = true)]
    pub z: Option<f64>,
    #[arg(long, default_value_t = 1.0)]
    pub tau: f64,
    #[arg(long, default_value_t = 256)]
    pub resolution: u32,
    #[arg(long, default_value_t = 64)]
    pub points: u32,
}

impl Args {
    /// The node's own height: `--z`, or the slice height of the object the model names.
    pub fn height(&self, nerf: &Nerf) -> Result<f64> {
        slice_height(nerf, &assets::data_dir(), self.z, None)
    }
}

/// A slice height: `z`, or the slice height (`slice_z_m` in `data`) of `object`, by default the
/// object the model was trained on.
pub fn slice_height(nerf: &Nerf, data: &Path, z: Option<f64>, object: Option<&str>) -> Result<f64> {
    if let Some(z) = z {
        return Ok(z);
    }
    let name = object
        .map(str::to_string)
        .or_else(|| nerf.frame.object.clone())
        .ok_or_else(|| Error::Invalid("the model names no object: give --z".to_string()))?;
    Ok(assets::ObjectInfo::load(data, &name)?.slice_z_m)
}

/// The node's slice as its ROS parameters (`ros2 param set /surface_server points 128`): the
/// height `z_m`, the density threshold `tau`, the grid `resolution` and the contour's `points`,
/// each checked when set (out of range refused with the reason); an accepted value republishes
/// `/surface/contour` at once.
pub fn parameters(own: &GetSurfaceRequest) -> Parameters {
    const Z: Range = Range::above(-0.5, 2.0);
    const TAU: Range = Range::above(0.0, 1e6);
    const RESOLUTION: Range = Range::int(16, 2048);
    const POINTS: Range = Range::int(3, 10_000);
    Parameters::new()
        .settable(
            "z_m",
            ParameterValue::Double(own.z),
            |v: &ParameterValue| Z.double_of("z_m", v),
        )
        .describe(
            "z_m",
            "height of the slice above the table, world frame, m",
            Some(Z),
        )
        .settable(
            "tau",
            ParameterValue::Double(own.tau),
            |v: &ParameterValue| TAU.double_of("tau", v),
        )
        .describe(
            "tau",
            "density threshold: the object is where sigma > tau",
            Some(TAU),
        )
        .settable(
            "resolution",
            ParameterValue::Integer(own.resolution as i64),
            |v: &ParameterValue| RESOLUTION.int_of("resolution", v).map(|i| i as u32),
        )
        .describe(
            "resolution",
            "grid cells per side of the slice",
            Some(RESOLUTION),
        )
        .settable(
            "points",
            ParameterValue::Integer(own.points as i64),
            |v: &ParameterValue| POINTS.int_of("points", v).map(|i| i as u32),
        )
        .describe(
            "points",
            "points resampled along the contour by arc length",
            Some(POINTS),
        )
}

pub struct SurfaceServer {
    nerf: Nerf,
    /// The query at the node's height, as the command line gave it.
    own: GetSurfaceRequest,
    contour: Publisher<PolygonStamped>,
    server: Server<GetSurfaceRequest, GetSurfaceResponse>,
}

impl SurfaceServer {
    pub fn new(node: &mut GraphNode, nerf: Nerf, own: GetSurfaceRequest) -> Result<SurfaceServer> {
        Ok(SurfaceServer {
            nerf,
            own,
            contour: node.publisher::<PolygonStamped>(SURFACE_CONTOUR)?,
            server: node.server::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE)?,
        })
    }

    /// Publishes the contour at the node's height (latched); the answer, or why there is none.
    pub fn publish_own(&self, node: &GraphNode) -> Result<GetSurfaceResponse> {
        let first = answer(&self.nerf, &self.own, node.now());
        if first.success {
            self.contour
                .publish(first.contour.clone())
                .map_err(|e| Error::Dds(format!("{e:?}")))?;
        } else {
            tracing::warn!("no contour at the node's slice: {}", first.message);
        }
        Ok(first)
    }

    /// Takes the slice's parameters as the command line's `--ros-args -p` left them.
    pub fn take_parameters(&mut self, changes: &Changes) -> bool {
        let mut changed = false;
        if let Some(z) = changes.take::<f64>("z_m") {
            self.own.z = z;
            changed = true;
        }
        if let Some(tau) = changes.take::<f64>("tau") {
            self.own.tau = tau;
            changed = true;
        }
        if let Some(r) = changes.take::<u32>("resolution") {
            self.own.resolution = r;
            changed = true;
        }
        if let Some(n) = changes.take::<u32>("points") {
            self.own.points = n;
            changed = true;
        }
        changed
    }

    /// Answers requests until `stop`; a slice parameter set meanwhile republishes the contour.
    pub fn serve(&mut self, node: &GraphNode, changes: &Changes, stop: &AtomicBool) -> Result<()> {
        let mut set = WaitSet::new()?;
        set.add(&mut self.server)?.add_changes(changes);
        graph::spin(&mut set, stop, || {
            if self.take_parameters(changes) {
                let r = self.publish_own(node)?;
                tracing::info!(
                    "slice set to z = {} m, tau {}, {} x {}, {} points: {}",
                    self.own.z,
                    self.own.tau,
                    self.own.resolution,
                    self.own.resolution,
                    self.own.points,
                    r.message
                );
            }
            match self.server.receive_request() {
                Ok(Some((id, req))) => {
                    let resp = if let Err(e) = req.validate() {
                        GetSurfaceResponse {
                            success: false,
                            message: format!("invalid request: {e}"),
                            ..Default::default()
                        }
                    } else {
                        answer(&self.nerf, &req, node.now())
                    };
                    tracing::info!(
                        "get_surface z={} tau={} res={} points={}: {} ({}) in {:.1} ms",
                        req.z,
                        req.tau,
                        req.resolution,
                        req.points,
                        if resp.success { "ok" } else { "refused" },
                        resp.message,
                        resp.elapsed_ms
                    );
                    // /surface/contour is the contour at this node's height: a query there (at
                    // another resolution or point count) updates it; a query at another height
                    // does not, so every reader of the topic sees the object at the same height.
                    if resp.success && req.z == self.own.z {
                        let _ = self.contour.publish(resp.contour.clone());
                    }
                    if let Err(e) = self.server.send_response(id, resp) {
                        tracing::warn!("sending the response: {e:?}");
                    }
                }
                Ok(None) => return Ok(Next::OnInput),
                // A request that does not decode is logged and dropped; the node keeps serving.
                Err(e) => tracing::warn!("bad request on /surface/get_surface: {e:?}"),
            }
            // Another request may be there already.
            Ok(Next::Within(Duration::ZERO))
        })
    }
}
