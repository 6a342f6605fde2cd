//! The `panda_sim` node: steps the world, publishes its state, carries out `/push/command`s and
//! answers each with a `/push/result` ([`panda_sim::server`]).
use clap::Parser;
use panda_sim::server::{run, Args};

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}
