//! The topic tools behind `nerfpush topic pub|echo|list`, like `ros2 topic`'s: publishing a
//! message given as JSON (missing fields take the .msg defaults), echoing one topic's messages,
//! and the graph's topics as discovery sees them.
use crate::qos::default_qos;
use crate::topics::{ros_topic_name, ros_type_name};
use crate::{Error, Result};
use crate::{GraphNode, NodeConfig};
use nerfpush_msgs::RosMessage;
use ros2_client::QosProfile;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How [`publish`] publishes.
#[derive(Debug, Clone)]
pub struct PublishOptions {
    /// Messages per second.
    pub rate: f64,
    /// Publish this many times (0: until `stop`).
    pub times: u64,
    /// Wait up to this many seconds for `subscribers` matched subscribers first (0: don't).
    pub wait_s: f64,
    pub subscribers: usize,
    /// Set the header stamp (if the type has a header) to the current time in each message.
    pub stamp: bool,
}

/// Writes `given` over `base`, object by object: what `given` leaves out keeps `base`'s value.
pub fn merge(base: &mut serde_json::Value, given: serde_json::Value) {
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

/// Publishes `given` (an `M` as JSON; missing fields, at any depth, take the .msg defaults, as
/// `ros2 topic pub` does) on `topic` from a node named `node_name`, with the graph table's QoS
/// for a graph topic of that type; returns how many were sent.
pub fn publish<M: RosMessage>(
    node_name: &str,
    topic: &str,
    given: serde_json::Value,
    opts: &PublishOptions,
    stop: &AtomicBool,
) -> Result<u64> {
    let mut json = serde_json::to_value(M::default()).map_err(Error::Json)?;
    merge(&mut json, given);
    let mut node = GraphNode::new(node_name, &NodeConfig::default())?;
    let qos = crate::topics::lookup(topic)
        .filter(|t| t.type_name == M::TYPE_NAME)
        .map_or_else(default_qos, |t| t.qos());
    let publisher = node.publisher_on::<M>(topic, qos)?;
    let subscribers = opts.subscribers.max(1);
    if opts.wait_s > 0.0
        && !crate::node::wait_for_subscribers(
            &node,
            &publisher,
            subscribers,
            Duration::from_secs_f64(opts.wait_s),
        )
    {
        tracing::warn!(
            "fewer than {subscribers} subscriber(s) on {topic} after {} s; publishing anyway",
            opts.wait_s
        );
    }
    let period = Duration::from_secs_f64(1.0 / opts.rate.max(1e-3));
    let mut sent = 0u64;
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) && (opts.times == 0 || sent < opts.times) {
        let mut value = json.clone();
        if opts.stamp {
            if let Some(h) = value.get_mut("header") {
                h["stamp"] = serde_json::to_value(node.now()).map_err(Error::Json)?;
            }
        }
        let msg: M = serde_json::from_value(value).map_err(|cause| Error::Decode {
            type_name: M::TYPE_NAME,
            cause,
        })?;
        publisher
            .publish(msg)
            .map_err(|e| Error::Dds(format!("publish on {topic}: {e:?}")))?;
        sent += 1;
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    // Let reliable delivery finish before the participant goes away.
    std::thread::sleep(Duration::from_millis(300));
    Ok(sent)
}

/// What [`echo`] heard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Echoed {
    pub received: u64,
    /// Samples that did not decode as the type.
    pub dropped: u64,
}

/// Hands each `M` heard on `topic` to `each`, until `count` messages, `timeout_s` or `stop`. The
/// first error of `each` ends it; `E` is `each`'s error type, which graph's [`Error`] converts into.
pub fn echo<M: RosMessage, E: From<Error>>(
    node_name: &str,
    topic: &str,
    qos: QosProfile,
    (count, timeout_s): (Option<u64>, Option<f64>),
    stop: &AtomicBool,
    each: &mut dyn FnMut(&M) -> Result<(), E>,
) -> Result<Echoed, E> {
    let mut node = GraphNode::new(node_name, &NodeConfig::default())?;
    let mut sub = node.subscription_on::<M>(topic, qos)?;
    let deadline = timeout_s.map(|t| Instant::now() + Duration::from_secs_f64(t));
    let mut received = 0u64;
    while !stop.load(Ordering::Relaxed)
        && count.is_none_or(|c| received < c)
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        if let Some((msg, _)) = sub.recv_timeout(Duration::from_millis(100)) {
            each(&msg)?;
            received += 1;
        }
    }
    Ok(Echoed {
        received,
        dropped: sub.dropped(),
    })
}

/// The graph's ROS topics and their ROS types, sorted, as discovery knows them after `wait`.
pub fn list(wait: Duration) -> Result<Vec<(String, String)>> {
    let node = GraphNode::new("topic_list", &NodeConfig::default())?;
    std::thread::sleep(wait);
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
    Ok(seen)
}
