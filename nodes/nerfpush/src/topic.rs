//! `nerfpush topic pub|echo|list`: typed publishing and echo (JSON values) for every message
//! type nerfpush_msgs knows, and the graph's topics as discovery sees them.
use anyhow::{anyhow, Context, Result};
use clap::Subcommand;
use graph::qos::default_qos;
use graph::topics::{ros_topic_name, ros_type_name};
use graph::{GraphNode, NodeConfig};
use nerfpush_msgs::RosMessage;
use ros2_client::QosProfile;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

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
            with_type!(&type_name, M => publish::<M>(&node_name, &topic, json, rate, times, (wait_matching, subscribers), stamp, &stop))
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
            with_type!(&type_name, M => echo::<M>(&node_name, &topic, qos, count, timeout, &stop))
        }
        TopicCommand::List { wait } => {
            let node = GraphNode::new("topic_list", &NodeConfig::default())?;
            std::thread::sleep(Duration::from_secs_f64(wait.max(0.0)));
            let mut seen: Vec<(String, String)> = node
                .context
                .discovered_topics()
                .into_iter()
                .filter_map(|t| {
                    Some((
                        ros_topic_name(&t.name)?,
                        ros_type_name(&t.type_name).unwrap_or(t.type_name),
                    ))
                })
                .collect();
            seen.sort();
            seen.dedup();
            for (name, ty) in seen {
                println!("{name} [{ty}]");
            }
            Ok(())
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn publish<M: RosMessage>(
    node_name: &str,
    topic: &str,
    given: serde_json::Value,
    rate: f64,
    times: u64,
    (wait, subscribers): (f64, usize),
    stamp: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    // Missing fields, at any depth, take the .msg defaults, as `ros2 topic pub` does.
    let mut json = serde_json::to_value(M::default())?;
    merge(&mut json, given);
    let mut node = GraphNode::new(node_name, &NodeConfig::default())?;
    let qos = graph::topics::lookup(topic)
        .filter(|t| t.type_name == M::TYPE_NAME)
        .map_or_else(default_qos, |t| t.qos());
    let publisher = node.publisher_on::<M>(topic, qos)?;
    if wait > 0.0
        && !graph::node::wait_for_subscribers(
            &node,
            &publisher,
            subscribers.max(1),
            Duration::from_secs_f64(wait),
        )
    {
        tracing::warn!(
            "fewer than {subscribers} subscriber(s) on {topic} after {wait} s; publishing anyway"
        );
    }
    let period = Duration::from_secs_f64(1.0 / rate.max(1e-3));
    let mut sent = 0u64;
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) && (times == 0 || sent < times) {
        let mut value = json.clone();
        if stamp {
            if let Some(h) = value.get_mut("header") {
                h["stamp"] = serde_json::to_value(node.now())?;
            }
        }
        let msg: M = serde_json::from_value(value)
            .with_context(|| format!("the JSON is not a {}", M::TYPE_NAME))?;
        publisher
            .publish(msg)
            .map_err(|e| anyhow!("publish on {topic}: {e:?}"))?;
        sent += 1;
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    // Let reliable delivery finish before the participant goes away.
    std::thread::sleep(Duration::from_millis(300));
    eprintln!("published {sent} messages on {topic}");
    Ok(())
}

fn merge(base: &mut serde_json::Value, given: serde_json::Value) {
    match (base, given) {
        (serde_json::Value::Object(b), serde_json::Value::Object(g)) => {
            for (k, v) in g {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

fn echo<M: RosMessage>(
    node_name: &str,
    topic: &str,
    qos: QosProfile,
    count: Option<u64>,
    timeout: Option<f64>,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let mut node = GraphNode::new(node_name, &NodeConfig::default())?;
    let mut sub = node.subscription_on::<M>(topic, qos)?;
    let deadline = timeout.map(|t| Instant::now() + Duration::from_secs_f64(t));
    let mut received = 0u64;
    while !stop.load(Ordering::Relaxed)
        && count.is_none_or(|c| received < c)
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        if let Some((msg, _)) = sub.recv_timeout(Duration::from_millis(100)) {
            println!("{}", serde_json::to_string(&msg)?);
            received += 1;
        }
    }
    eprintln!(
        "received {received} valid messages on {topic}, dropped {} invalid",
        sub.dropped()
    );
    Ok(())
}
