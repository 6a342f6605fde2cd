//! The `surface_server` node: loads a NeRF, answers `/surface/get_surface` at any height, and
//! publishes the contour at its own height on `/surface/contour` (transient local).
use anyhow::Result;
use candle_core::Device;
use clap::Parser;
use graph::{GraphNode, NodeConfig};
use nerf::Nerf;
use nerfpush_msgs::GetSurfaceRequest;
use surface_server::server::{parameters, Args, SurfaceServer};

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}

fn run(args: Args) -> Result<()> {
    let (nerf, sidecar) = Nerf::load(&args.model, &Device::Cpu)?;
    let z = args.height(&nerf)?;
    let stop = graph::process::stop_flag()?;
    let own = GetSurfaceRequest {
        z,
        tau: args.tau,
        resolution: args.resolution,
        points: args.points,
    };
    let (mut node, changes) =
        GraphNode::with_parameters("surface_server", &NodeConfig::default(), parameters(&own))?;
    let mut server = SurfaceServer::new(&mut node, nerf, own)?;
    server.take_parameters(&changes);
    let first = server.publish_own(&node)?;
    tracing::info!(
        "surface_server ready: model {} ({} steps), z = {z:.4} m: {} in {:.1} ms",
        args.model.display(),
        sidecar.steps,
        first.message,
        first.elapsed_ms
    );
    Ok(server.serve(&node, &changes, &stop)?)
}
