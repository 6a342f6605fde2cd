//! `nerfpush record`, `play`, `bag info` and `bag reindex`.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use graph::bag::{self, BagReader};
use graph::play::PlayOptions;
use graph::record::{RecordOptions, Recorder};
use graph::{GraphNode, NodeConfig};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RecordArgs {
    /// Bag directory to create; it must not exist.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Record every topic seen in the graph.
    #[arg(short = 'a', long = "all")]
    pub all: bool,
    /// Stop after this many seconds.
    #[arg(long = "max-duration")]
    pub max_duration: Option<f64>,
    /// Stamp messages (log_time) with /clock's time, not the system clock's; nothing is recorded
    /// before the first /clock (as `ros2 bag record --use-sim-time`).
    #[arg(long)]
    pub use_sim_time: bool,
    /// ROS topic names to record.
    pub topics: Vec<String>,
}

#[derive(Args, Debug)]
pub struct PlayArgs {
    /// A bag directory or a single .mcap file.
    pub bag: PathBuf,
    #[arg(short, long, default_value_t = 1.0)]
    pub rate: f64,
    /// Play only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Start again at the end.
    #[arg(short, long = "loop")]
    pub looped: bool,
    /// Publish /clock from bag time, at this rate in Hz (40 if no value is given).
    #[arg(long, num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
    /// Seconds to wait before the first message, after the subscribers already in the graph
    /// have been discovered and matched (which play waits for, up to --match-timeout).
    #[arg(short, long, default_value_t = 0.0)]
    pub delay: f64,
    /// Seconds to wait at most for discovery to settle and its subscribers to be matched.
    #[arg(long, default_value_t = 5.0)]
    pub match_timeout: f64,
}

#[derive(Subcommand, Debug)]
pub enum BagCommand {
    /// Duration, start and end, and per topic its type, count and serialization.
    Info {
        bag: PathBuf,
        /// One JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Rebuild the summary and metadata.yaml of a bag whose recorder was killed, in place.
    Reindex { dir: PathBuf },
}

/// SIGINT/SIGTERM set the flag; the recorder then closes its bag cleanly.
pub use graph::process::stop_flag;

pub fn record(args: RecordArgs, node_name: &str) -> Result<()> {
    let stop = stop_flag()?;
    let node = GraphNode::new(
        node_name,
        &NodeConfig {
            use_sim_time: args.use_sim_time,
        },
    )?;
    let recorder = Recorder::new(
        node,
        &args.output,
        RecordOptions {
            topics: args.topics,
            all: args.all,
        },
    )?;
    tracing::info!("recording to {}", args.output.display());
    let meta = recorder.run(&stop, args.max_duration.map(Duration::from_secs_f64))?;
    eprintln!(
        "recorded {} messages on {} topics to {}",
        meta.message_count,
        meta.topics.len(),
        args.output.display()
    );
    Ok(())
}

pub fn play(args: PlayArgs) -> Result<()> {
    let stop = stop_flag()?;
    let reader =
        BagReader::open(&args.bag).with_context(|| format!("opening {}", args.bag.display()))?;
    let mut node = GraphNode::new("player", &NodeConfig::default())?;
    let options = PlayOptions {
        rate: args.rate,
        topics: args.topics,
        looped: args.looped,
        clock_hz: args.clock,
        delay: Duration::from_secs_f64(args.delay.max(0.0)),
        match_timeout: Duration::from_secs_f64(args.match_timeout.max(0.0)),
    };
    let stats = graph::play::play(&mut node, &reader, &options, &stop)?;
    eprintln!(
        "published {} messages ({} skipped)",
        stats.published, stats.skipped
    );
    Ok(())
}

fn fmt_time(ns: i64) -> String {
    format!(
        "{}.{:09} s",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

pub fn bag(command: BagCommand) -> Result<()> {
    match command {
        BagCommand::Info { bag, json } => info(&bag, json),
        BagCommand::Reindex { dir } => {
            let (meta, truncated) =
                bag::reindex(&dir).with_context(|| format!("reindexing {}", dir.display()))?;
            eprintln!(
                "reindexed {}: {} messages on {} topics{}",
                dir.display(),
                meta.message_count,
                meta.topics.len(),
                if truncated {
                    " (the file had been cut short; everything readable was kept)"
                } else {
                    ""
                }
            );
            Ok(())
        }
    }
}

fn info(path: &std::path::Path, json: bool) -> Result<()> {
    let reader = BagReader::open(path).with_context(|| format!("opening {}", path.display()))?;
    let (start, end) = (reader.start_ns(), reader.end_ns());
    let size = std::fs::metadata(reader.mcap_path())
        .map(|m| m.len())
        .unwrap_or(0);
    if json {
        let topics: Vec<_> = reader
            .channels()
            .map(|c| serde_json::json!({"name": c.topic, "type": c.type_name, "count": c.message_count, "serialization_format": c.message_encoding, "type_hash": c.type_hash}))
            .collect();
        let out = serde_json::json!({
            "path": reader.mcap_path(),
            "size_bytes": size,
            "storage_identifier": "mcap",
            "duration_s": (end - start) as f64 / 1e9,
            "start_ns": start,
            "end_ns": end,
            "message_count": reader.message_count(),
            "truncated": reader.truncated(),
            "topics": topics,
        });
        println!("{out}");
        return Ok(());
    }
    println!("Files:             {}", reader.mcap_path().display());
    println!("Bag size:          {:.1} KiB", size as f64 / 1024.0);
    println!("Storage id:        mcap");
    println!("Duration:          {:.9}s", (end - start) as f64 / 1e9);
    println!("Start:             {}", fmt_time(start));
    println!("End:               {}", fmt_time(end));
    println!("Messages:          {}", reader.message_count());
    let mut first = true;
    for c in reader.channels() {
        println!(
            "{}Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
            if first {
                "Topic information: "
            } else {
                "                   "
            },
            c.topic,
            c.type_name,
            c.message_count,
            c.message_encoding
        );
        first = false;
    }
    if let Some(why) = reader.truncated() {
        println!("Warning:           {why}; run `nerfpush bag reindex` on the bag directory");
    }
    Ok(())
}
