//! The `recorder` node, for launch files: `recorder -o DIR [-a] [TOPIC...]`, the same as
//! `nerfpush record`, under ROS node name `recorder`.
use clap::Parser;
use nerfpush::cli_bag;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "recorder", about = "Record graph topics to a rosbag2 MCAP bag")]
struct Args {
    #[command(flatten)]
    record: cli_bag::RecordArgs,
}

fn main() -> ExitCode {
    graph::logging::init();
    match cli_bag::record(Args::parse_from(graph::ros_args::args()).record, "recorder") {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
