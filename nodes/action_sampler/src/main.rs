//! The `action_sampler` node: grounds `/push/request`s on the NeRF contour and sends them on
//! `/push/command`, refusing what it cannot ground on `/push/result`; with `explore` on it draws
//! random pushes itself, one per `/push/result`, trajectory after trajectory
//! ([`action_sampler::server`]).
use action_sampler::cli::Args;
use action_sampler::server::run;
use clap::Parser;

fn main() -> std::process::ExitCode {
    graph::logging::init();
    // Through anyhow, so that the error is printed with its causes, as before.
    graph::process::exit_code(
        run(Args::parse_from(graph::ros_args::args())).map_err(anyhow::Error::from),
    )
}
