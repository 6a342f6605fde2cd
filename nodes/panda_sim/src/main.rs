//! The `panda_sim` node: steps the world, publishes its state, carries out `/push/command`s and
//! answers each with a `/push/result` ([`panda_sim::server`]).
use clap::Parser;
use panda_sim::server::{run, Args};

fn main() -> std::process::ExitCode {
    graph::logging::init();
    // Through anyhow, so that the error is printed with its causes, as before.
    graph::process::exit_code(
        run(Args::parse_from(graph::ros_args::args())).map_err(anyhow::Error::from),
    )
}
