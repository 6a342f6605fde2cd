//! The `surface_server` node: loads a NeRF, answers `/surface/get_surface` at any height, and
//! publishes the contour at its own height on `/surface/contour` (transient local).
use anyhow::{anyhow, Context, Result};
use candle_core::Device;
use clap::Parser;
use graph::service::GET_SURFACE;
use graph::topics::SURFACE_CONTOUR;
use graph::{GraphNode, NodeConfig};
use nerf::Nerf;
use nerfpush_msgs::{GetSurfaceRequest, GetSurfaceResponse, PolygonStamped, Validate};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "surface_server",
    about = "The object's surface at push height, from its NeRF"
)]
struct Args {
    /// Model directory written by `nerfpush nerf train`.
    #[arg(long)]
    model: PathBuf,
    /// World height of the contour published at start (default: the object's slice_z_m).
    #[arg(long, allow_hyphen_values = true)]
    z: Option<f64>,
    #[arg(long, default_value_t = 1.0)]
    tau: f64,
    #[arg(long, default_value_t = 256)]
    resolution: u32,
    #[arg(long, default_value_t = 64)]
    points: u32,
}

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}

fn run(args: Args) -> Result<()> {
    let (nerf, sidecar) = Nerf::load(&args.model, &Device::Cpu)?;
    let z = match args.z {
        Some(z) => z,
        None => {
            let name = nerf
                .frame
                .object
                .clone()
                .context("the model names no object: give --z")?;
            assets::ObjectInfo::load(&assets::data_dir(), &name)?.slice_z_m
        }
    };
    let stop = graph::process::stop_flag()?;
    let mut node = GraphNode::new("surface_server", &NodeConfig::default())?;
    let contour = node.publisher::<PolygonStamped>(SURFACE_CONTOUR)?;
    let server = node.server::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE)?;

    let initial = GetSurfaceRequest {
        z,
        tau: args.tau,
        resolution: args.resolution,
        points: args.points,
    };
    let first = surface_server::node::answer(&nerf, &initial, node.now());
    if first.success {
        contour
            .publish(first.contour.clone())
            .map_err(|e| anyhow!("{e:?}"))?;
    } else {
        tracing::warn!("no contour at start: {}", first.message);
    }
    tracing::info!(
        "surface_server ready: model {} ({} steps), z = {z:.4} m: {} in {:.1} ms",
        args.model.display(),
        sidecar.steps,
        first.message,
        first.elapsed_ms
    );
    while !stop.load(Ordering::Relaxed) {
        match server.receive_request() {
            Ok(Some((id, req))) => {
                let resp = if let Err(e) = req.validate() {
                    GetSurfaceResponse {
                        success: false,
                        message: format!("invalid request: {e}"),
                        ..Default::default()
                    }
                } else {
                    surface_server::node::answer(&nerf, &req, node.now())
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
                // /surface/contour is the contour at this node's height: a query there (at another
                // resolution or point count) updates it; a query at another height does not, so
                // every reader of the topic sees the object at the same height.
                if resp.success && req.z == z {
                    let _ = contour.publish(resp.contour.clone());
                }
                if let Err(e) = server.send_response(id, resp) {
                    tracing::warn!("sending the response: {e:?}");
                }
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(2)),
            // A request that does not decode is logged and dropped; the node keeps serving.
            Err(e) => tracing::warn!("bad request on /surface/get_surface: {e:?}"),
        }
    }
    Ok(())
}
