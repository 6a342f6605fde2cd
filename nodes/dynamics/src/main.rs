//! The `dynamics` node: loads one or two models (absolute, residual; the first is the default)
//! and serves `/dynamics/predict` ([`dynamics::server`]).
use anyhow::Result;
use clap::Parser;
use dynamics::node::{Args, Models};
use dynamics::server::{parameters, PredictServer};
use graph::{GraphNode, NodeConfig};

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}

fn run(args: Args) -> Result<()> {
    let models = Models::load(&args.models)?;
    let stop = graph::process::stop_flag()?;
    let (mut node, changes) =
        GraphNode::with_parameters("dynamics", &NodeConfig::default(), parameters(&args.models))?;
    let mut server = PredictServer::new(&mut node, args.service_events)?;
    tracing::info!("dynamics ready: {} model(s)", models.models.len());
    Ok(server.serve(&node, models, &changes, &stop)?)
}
