//! `nerfpush topic pub|echo|list`: typed publishing and echo (JSON values) for every message
//! type nerfpush_msgs knows, and the graph's topics as discovery sees them.
use anyhow::{anyhow, Context, Result};
use clap::Subcommand;
use graph::qos::default_qos;
use graph::tools;
use ros2_client::QosProfile;
use std::time::Duration;

#[derive(Subcommand, Debug)]
pub enum TopicCommand {
    /// Publish a message given as JSON (fields as in the .msg file).
    Pub {
        topic: String,
        /// ROS type name, e.g. geometry_msgs/msg/Pose2D.
        type_name: String,
        /// The message as JSON, e.g. '{"x": 0.5, "y": 0.1, "theta": 0.0}'.
        value: String,
        /// Messages per second.
        #[arg(short, long, default_value_t = 1.0)]
        rate: f64,
        /// Publish this many times, then exit (0: until interrupted).
        #[arg(short, long, default_value_t = 0)]
        times: u64,
        /// Wait up to this many seconds for subscribers before the first message.
        #[arg(short, long, default_value_t = 0.0)]
        wait_matching: f64,
        /// How many matched subscribers --wait-matching waits for.
        #[arg(long, default_value_t = 1)]
        subscribers: usize,
        /// Set the header stamp (if the type has a header) to the current time.
        #[arg(long)]
        stamp: bool,
        /// Node name to publish from.
        #[arg(long, default_value = "topic_pub")]
        node_name: String,
    },
    /// Print each message received, one JSON object a line.
    Echo {
        topic: String,
        /// ROS type name; taken from the table of graph topics when omitted.
        type_name: Option<String>,
        /// Exit after this many messages.
        #[arg(short, long)]
        count: Option<u64>,
        /// Exit after this many seconds.
        #[arg(long)]
        timeout: Option<f64>,
        /// Subscribe best-effort (to hear best-effort publishers).
        #[arg(long)]
        best_effort: bool,
        #[arg(long, default_value = "topic_echo")]
        node_name: String,
    },
    /// Topics seen in the graph, with their types.
    List {
        /// Seconds to listen for discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait: f64,
    },
}

/// Runs `$body` with `$M` bound to the struct of ROS type `$name`.
macro_rules! with_type {
    ($name:expr, $M:ident => $body:expr) => {{
        use nerfpush_msgs::*;
        with_type!(@each $name, $M, $body, [Time, Duration, Header, StringMsg, Point, Point32, Vector3, Quaternion, Pose, Pose2D,
            PoseStamped, Polygon, PolygonStamped, Transform, TransformStamped, JointState, TFMessage, Clock, PushAction,
            PushRequest, PushCommand, PushResult, ControllerStatus])
    }};
    (@each $name:expr, $M:ident, $body:expr, [$($T:ident),*]) => {{
        let name = nerfpush_msgs::schema::normalize_type_name($name, "");
        $( if name == <$T as RosMessage>::TYPE_NAME { type $M = $T; $body } else )*
        { Err(anyhow!("unknown message type {name}; known: the graph's types (see msgs/)")) }
    }};
}

pub fn run(command: TopicCommand) -> Result<()> {
    let stop = crate::cli_bag::stop_flag()?;
    match command {
        TopicCommand::Pub {
            topic,
            type_name,
            value,
            rate,
            times,
            wait_matching,
            subscribers,
            stamp,
            node_name,
        } => {
            let json: serde_json::Value =
                serde_json::from_str(&value).context("the message is not JSON")?;
            let opts = tools::PublishOptions {
                rate,
                times,
                wait_s: wait_matching,
                subscribers,
                stamp,
            };
            let sent = with_type!(&type_name, M => tools::publish::<M>(&node_name, &topic, json, &opts, &stop).map_err(anyhow::Error::from))?;
            eprintln!("published {sent} messages on {topic}");
            Ok(())
        }
        TopicCommand::Echo {
            topic,
            type_name,
            count,
            timeout,
            best_effort,
            node_name,
        } => {
            let type_name = match type_name {
                Some(t) => t,
                None => graph::topics::lookup(&topic)
                    .map(|t| t.type_name.to_string())
                    .ok_or_else(|| anyhow!("{topic} is not a graph topic; give its type"))?,
            };
            let qos = if best_effort {
                QosProfile::subscription_default()
                    .history(ros2_client::qos::History::KeepLast { depth: 100 })
            } else {
                default_qos()
            };
            let print = |m: &serde_json::Value| -> Result<()> {
                println!("{}", serde_json::to_string(m)?);
                Ok(())
            };
            let heard = with_type!(&type_name, M => tools::echo::<M, _>(&node_name, &topic, qos, (count, timeout), &stop, &mut |m: &M| print(&serde_json::to_value(m)?)))?;
            eprintln!(
                "received {} valid messages on {topic}, dropped {} invalid",
                heard.received, heard.dropped
            );
            Ok(())
        }
        TopicCommand::List { wait } => {
            for (name, ty) in tools::list(Duration::from_secs_f64(wait.max(0.0)))? {
                println!("{name} [{ty}]");
            }
            Ok(())
        }
    }
}
