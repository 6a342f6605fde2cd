//! `nerfpush`: the user's command line for the graph (recording, playback, bag inspection, topic
//! tools and benchmarks). Pipeline stages join it as their issues land.
use anyhow::Result;
use nerfpush::{bench, cli_bag, topic};
use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "nerfpush", version, about = "NeRF-aided planar pushing on a ROS 2 graph")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Record topics to a rosbag2 MCAP bag directory (like `ros2 bag record -s mcap`).
    Record(cli_bag::RecordArgs),
    /// Republish a bag onto DDS with its timing and QoS (like `ros2 bag play`).
    Play(cli_bag::PlayArgs),
    /// Inspect or repair bags.
    Bag {
        #[command(subcommand)]
        command: cli_bag::BagCommand,
    },
    /// Publish, echo and list topics.
    Topic {
        #[command(subcommand)]
        command: topic::TopicCommand,
    },
    /// Benchmarks that print their figures.
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
    },
}

fn main() -> ExitCode {
    graph::logging::init();
    let cli = Cli::parse();
    let result: Result<()> = match cli.command {
        Command::Record(a) => cli_bag::record(a, "recorder"),
        Command::Play(a) => cli_bag::play(a),
        Command::Bag { command } => cli_bag::bag(command),
        Command::Topic { command } => topic::run(command),
        Command::Bench { command } => bench::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
