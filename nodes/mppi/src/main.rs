//! The `mppi` node: goals from `/goal_pose` (PoseStamped, frame `world`, yaw = theta) and from the
//! `/push_to_goal` action; each planned push goes out on `/push/request` for action_sampler to
//! ground, the node waits for its `/push/result`, replans, and reports on `/mppi/status`
//! ([`mppi::server`]).
use clap::Parser;
use mppi::cli::Args;
use mppi::server::run;

fn main() -> std::process::ExitCode {
    graph::logging::init();
    // Through anyhow, so that the error is printed with its causes, as before.
    graph::process::exit_code(
        run(Args::parse_from(graph::ros_args::args())).map_err(anyhow::Error::from),
    )
}
