//! `nerfpush bench latency|record`: the foundation's figures (a DDS round trip between two
//! processes, the recorder's throughput under load). Each measurement starts its peer as a
//! second process, as the graph's nodes are; the caller says how (`peer`), so the peer can be
//! the same binary's hidden `bench echo` / `bench load` commands, which run [`echo`] and [`load`].
use crate::{Error, Result};
use graph::process::ChildGuard;
use graph::record::{RecordOptions, Recorder};
use graph::{GraphNode, NodeConfig};
use nerfpush_msgs::{Header, JointState, Pose, Pose2D, PoseStamped, Quaternion};
use ros2_client::qos::History;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const PING: &str = "/nerfpush/bench/ping";
const PONG: &str = "/nerfpush/bench/pong";
/// Round trips before the measured ones; the echo peer must answer `count + WARMUP` pings.
pub const WARMUP: usize = 200;

fn qos() -> ros2_client::QosProfile {
    graph::qos::default_qos().history(History::KeepLast { depth: 100 })
}

fn spawn(mut peer: Command) -> Result<ChildGuard> {
    let child = peer
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .map_err(|cause| Error::System {
            what: "starting the peer process".to_string(),
            cause,
        })?;
    Ok(ChildGuard::new(child))
}

/// The error of a publish that failed: its Debug value.
fn dds(e: impl std::fmt::Debug) -> Error {
    Error::Dds(format!("{e:?}"))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

/// Round trips of a Pose2D (ms).
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    pub samples: usize,
    pub rtt_p50_ms: f64,
    pub rtt_p99_ms: f64,
    pub rtt_mean_ms: f64,
    pub rtt_max_ms: f64,
}

/// `count` round trips (after [`WARMUP`]) to `peer`, a process that runs [`echo`].
pub fn latency(count: usize, peer: Command) -> Result<LatencyReport> {
    let _peer = spawn(peer)?;
    let mut node = GraphNode::new("bench_latency", &NodeConfig::default())?;
    let ping = node.publisher_on::<Pose2D>(PING, qos())?;
    let mut pong = node.subscription_on::<Pose2D>(PONG, qos())?;
    if !graph::node::wait_for_subscribers(&node, &ping, 1, Duration::from_secs(20)) {
        return Err(Error::Timeout(
            "the echo process did not subscribe within 20 s".to_string(),
        ));
    }
    // Until the peer's publisher is matched too, pings may go unanswered: retry the first one.
    let mut answered = false;
    for _ in 0..100 {
        ping.publish(Pose2D::new(-1.0, 0.0, 0.0)).map_err(dds)?;
        if pong.recv_timeout(Duration::from_millis(200)).is_some() {
            answered = true;
            break;
        }
    }
    if !answered {
        return Err(Error::Timeout(
            "the echo process never answered".to_string(),
        ));
    }
    while pong.try_take().is_some() {}
    let mut rtts = Vec::with_capacity(count);
    for i in 0..(count + WARMUP) {
        let t0 = Instant::now();
        ping.publish(Pose2D::new(i as f64, 0.0, 0.0)).map_err(dds)?;
        loop {
            let (m, _) = pong
                .recv_timeout(Duration::from_secs(2))
                .ok_or_else(|| Error::Timeout(format!("pong {i} lost")))?;
            if m.x == i as f64 {
                break;
            }
        }
        if i >= WARMUP {
            rtts.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    if rtts.is_empty() {
        return Err(Error::Invalid(
            "no round trips measured (--count 0)".to_string(),
        ));
    }
    rtts.sort_by(f64::total_cmp);
    Ok(LatencyReport {
        samples: rtts.len(),
        rtt_p50_ms: percentile(&rtts, 0.5),
        rtt_p99_ms: percentile(&rtts, 0.99),
        rtt_mean_ms: rtts.iter().sum::<f64>() / rtts.len() as f64,
        rtt_max_ms: rtts[rtts.len() - 1],
    })
}

/// The latency peer: answers each ping with a pong until `count` real pings (x >= 0) or 300 s.
pub fn echo(count: usize) -> Result<()> {
    let mut node = GraphNode::new("bench_echo", &NodeConfig::default())?;
    let mut ping = node.subscription_on::<Pose2D>(PING, qos())?;
    let pong = node.publisher_on::<Pose2D>(PONG, qos())?;
    let mut n = 0;
    let deadline = Instant::now() + Duration::from_secs(300);
    while n < count && Instant::now() < deadline {
        if let Some((m, _)) = ping.recv_timeout(Duration::from_millis(100)) {
            // x < 0 marks the start-up probes, which do not count.
            let real = m.x >= 0.0;
            pong.publish(m).map_err(dds)?;
            if real {
                n += 1;
            }
        }
    }
    Ok(())
}

const JOINTS: [&str; 9] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
    "panda_finger_joint1",
    "panda_finger_joint2",
];

/// What the load process published; it prints this as one JSON line for [`record`] to read.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoadSent {
    pub joint_states: u64,
    pub pose: u64,
    pub burst: u64,
    pub seconds: f64,
}

/// The recorder's load for `seconds`: 1 kHz JointState, 100 Hz PoseStamped, and bursts of
/// 20k Pose2D/s for the first half of every second, once a recorder has matched all three.
pub fn load(seconds: f64) -> Result<LoadSent> {
    let mut node = GraphNode::new("bench_load", &NodeConfig::default())?;
    let deep = graph::qos::default_qos().history(History::KeepLast { depth: 1000 });
    let js = node.publisher_on::<JointState>("/joint_states", deep.clone())?;
    let pose = node.publisher_on::<PoseStamped>("/object/pose", deep.clone())?;
    let burst = node.publisher_on::<Pose2D>("/bench/burst", deep)?;
    // Wait for the recorder to match all three.
    let t0 = Instant::now();
    while [
        js.get_subscription_count(&node.node),
        pose.get_subscription_count(&node.node),
        burst.get_subscription_count(&node.node),
    ]
    .contains(&0)
    {
        if t0.elapsed() > Duration::from_secs(20) {
            return Err(Error::Timeout(
                "recorder did not subscribe within 20 s".to_string(),
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let start = Instant::now();
    let (mut n_js, mut n_pose, mut n_burst) = (0u64, 0u64, 0u64);
    let total = Duration::from_secs_f64(seconds);
    let mut tick = 0u64;
    while start.elapsed() < total {
        // 1 ms ticks: a JointState each tick, a PoseStamped every 10th, and during the first
        // half of every second 20 Pose2D a tick (20k msg/s).
        let stamp = node.now();
        let t = tick as f64 * 1e-3;
        js.publish(JointState {
            header: Header::new(stamp.clone(), ""),
            name: JOINTS.iter().map(|s| s.to_string()).collect(),
            position: (0..9).map(|j| (t + j as f64).sin()).collect(),
            velocity: vec![0.0; 9],
            effort: vec![0.0; 9],
        })
        .map_err(dds)?;
        n_js += 1;
        if tick.is_multiple_of(10) {
            pose.publish(PoseStamped {
                header: Header::new(stamp, "world"),
                pose: Pose {
                    orientation: Quaternion::from_yaw(t),
                    ..Default::default()
                },
            })
            .map_err(dds)?;
            n_pose += 1;
        }
        if tick % 1000 < 500 {
            for k in 0..20 {
                burst
                    .publish(Pose2D::new(n_burst as f64, k as f64, t))
                    .map_err(dds)?;
                n_burst += 1;
            }
        }
        tick += 1;
        let next = start + Duration::from_micros(tick * 1000);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    std::thread::sleep(Duration::from_millis(500));
    Ok(LoadSent {
        joint_states: n_js,
        pose: n_pose,
        burst: n_burst,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Messages one topic's publisher sent and the bag holds.
#[derive(Debug, Clone, Serialize)]
pub struct TopicCount {
    pub sent: u64,
    pub recorded: u64,
}

/// The recorder under [`load`]'s traffic.
#[derive(Debug, Clone, Serialize)]
pub struct RecordReport {
    pub topics: BTreeMap<String, TopicCount>,
    /// Sent but not in the bag, over the three topics.
    pub dropped: i64,
    pub bag_bytes: u64,
    /// From the first message written to the end of the drain.
    pub seconds: f64,
    pub mb_per_s: f64,
    pub msgs_per_s: f64,
    /// Messages the recorder wrote.
    #[serde(skip)]
    pub written: u64,
    /// The bag directory (removed afterwards unless `output` named it).
    pub bag: PathBuf,
}

/// Records `peer`'s load (a process that runs [`load`] and prints its [`LoadSent`] as JSON) for
/// `seconds` into `output` (must not exist), or a temporary bag removed afterwards.
pub fn record(seconds: f64, output: Option<PathBuf>, peer: Command) -> Result<RecordReport> {
    let tmp = std::env::temp_dir().join(format!("nerfpush-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let keep = output.is_some();
    let dir = output.unwrap_or_else(|| tmp.join("bench_record"));
    let node = GraphNode::new("recorder", &NodeConfig::default())?;
    let topics = vec![
        "/joint_states".to_string(),
        "/object/pose".to_string(),
        "/bench/burst".to_string(),
    ];
    let mut recorder = Recorder::new(node, &dir, RecordOptions { topics, all: false })?;
    let mut peer = spawn(peer)?;
    let t0 = Instant::now();
    let mut first: Option<Instant> = None;
    let mut written = 0u64;
    loop {
        let n = recorder.spin_once()?;
        if n > 0 && first.is_none() {
            first = Some(Instant::now());
        }
        written += n as u64;
        if let Some(status) = peer.try_wait()? {
            if !status.success() {
                return Err(Error::Process(format!("the load process failed: {status}")));
            }
            break;
        }
        if t0.elapsed() > Duration::from_secs_f64(seconds + 60.0) {
            return Err(Error::Timeout(
                "the load process did not finish".to_string(),
            ));
        }
        if n == 0 {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    // Drain what is still in flight.
    let drain = Instant::now();
    while drain.elapsed() < Duration::from_millis(500) {
        written += recorder.spin_once()? as u64;
    }
    let elapsed = first.map_or(0.0, |f| f.elapsed().as_secs_f64());
    let mut out = String::new();
    let stdout = peer
        .stdout
        .as_mut()
        .ok_or_else(|| Error::Process("the load process's stdout".to_string()))?;
    std::io::Read::read_to_string(stdout, &mut out)?;
    let sent: LoadSent = serde_json::from_str(out.trim()).map_err(|cause| Error::Parse {
        what: "reading the load process's counts".to_string(),
        cause,
    })?;
    let meta = recorder.finish()?;
    let count = |topic: &str| {
        meta.topics
            .iter()
            .find(|t| t.name == topic)
            .map_or(0, |t| t.message_count)
    };
    let bag_bytes = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        .map(|e| e.metadata().map(|m| m.len()).unwrap_or(0))
        .sum::<u64>();
    let mut dropped = 0i64;
    let mut topics = BTreeMap::new();
    for (topic, sent) in [
        ("/joint_states", sent.joint_states),
        ("/object/pose", sent.pose),
        ("/bench/burst", sent.burst),
    ] {
        let recorded = count(topic);
        dropped += sent as i64 - recorded as i64;
        topics.insert(topic.to_string(), TopicCount { sent, recorded });
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    Ok(RecordReport {
        topics,
        dropped,
        bag_bytes,
        seconds: elapsed,
        mb_per_s: bag_bytes as f64 / 1e6 / elapsed.max(1e-9),
        msgs_per_s: written as f64 / elapsed.max(1e-9),
        written,
        bag: dir,
    })
}
