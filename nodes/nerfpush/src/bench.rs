//! `nerfpush bench latency|record`: figures for the foundation (DDS round trip, recorder
//! throughput). Each starts its peer as a second process, as the graph's nodes are.
use anyhow::{anyhow, Context, Result};
use clap::Subcommand;
use graph::process::ChildGuard;
use graph::record::{RecordOptions, Recorder};
use graph::{GraphNode, NodeConfig};
use nerfpush_msgs::{Header, JointState, Pose, Pose2D, PoseStamped, Quaternion};
use ros2_client::qos::History;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use orchestra::procs::sibling_binary;

const PING: &str = "/nerfpush/bench/ping";
const PONG: &str = "/nerfpush/bench/pong";

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Round-trip latency of a Pose2D between two processes.
    Latency {
        #[arg(long, default_value_t = 5000)]
        count: usize,
        #[arg(long)]
        json: bool,
    },
    /// Recorder throughput under 1 kHz JointState + 100 Hz PoseStamped + bursts at 20k msg/s.
    Record {
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Bag directory to write (must not exist); a temporary one by default.
        #[arg(short = 'o', long)]
        output: Option<std::path::PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Steps per second of the Panda + cube scene and the wall time of a standard 5 cm push.
    Sim {
        #[arg(long)]
        json: bool,
    },
    /// Density queries per second and the time of a 256x256 get_surface, for a trained model.
    Nerf {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 1 << 20)]
        points: usize,
        #[arg(long)]
        json: bool,
    },
    /// Prediction with a dynamics model: 10,000 states in process, and the /dynamics/predict
    /// round trip for 1,000 states through a dynamics node started for it.
    Dynamics {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 200)]
        runs: usize,
        #[arg(long)]
        json: bool,
    },
    /// One MPPI update (K samples of H pushes) in process and through /dynamics/predict.
    Mppi {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        #[arg(long, default_value_t = 10)]
        horizon: usize,
        #[arg(long, default_value_t = 100)]
        runs: usize,
        #[arg(long)]
        json: bool,
    },
    /// A panda_sim process over DDS: random cube pushes, idle gaps and resets; every command
    /// answered once and every answer checked against the world.
    Soak {
        #[arg(long, default_value_t = 200)]
        pushes: usize,
        /// Longest idle gap between pushes (s).
        #[arg(long, default_value_t = 12.0)]
        max_gap: f64,
        #[arg(long, default_value_t = 0.2)]
        reset_probability: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// (internal) the latency peer: answers each ping with a pong.
    #[command(hide = true)]
    Echo {
        #[arg(long)]
        count: usize,
    },
    /// (internal) the load publisher for `bench record`.
    #[command(hide = true)]
    Load {
        #[arg(long)]
        seconds: f64,
    },
}

pub fn run(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Latency { count, json } => latency(count, json),
        BenchCommand::Echo { count } => echo(count),
        BenchCommand::Sim { json } => crate::sim::bench(json),
        BenchCommand::Nerf {
            model,
            points,
            json,
        } => crate::nerf::bench(&model, points, json),
        BenchCommand::Record {
            seconds,
            output,
            json,
        } => record(seconds, output, json),
        BenchCommand::Load { seconds } => load(seconds),
        BenchCommand::Soak {
            pushes,
            max_gap,
            reset_probability,
            seed,
            json,
        } => soak(pushes, max_gap, reset_probability, seed, json),
        BenchCommand::Dynamics { model, runs, json } => {
            orchestra::bench_models::dynamics(&model, runs, json)
        }
        BenchCommand::Mppi {
            model,
            samples,
            horizon,
            runs,
            json,
        } => orchestra::bench_models::mppi(&model, samples, horizon, runs, json),
    }
}

fn qos() -> ros2_client::QosProfile {
    graph::qos::default_qos().history(History::KeepLast { depth: 100 })
}

fn spawn_self(args: &[&str]) -> Result<ChildGuard> {
    let exe = std::env::current_exe()?;
    let child = Command::new(exe)
        .args(args)
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .context("starting the peer process")?;
    Ok(ChildGuard::new(child))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn latency(count: usize, json: bool) -> Result<()> {
    let warmup = 200;
    let _peer = spawn_self(&["bench", "echo", "--count", &(count + warmup).to_string()])?;
    let mut node = GraphNode::new("bench_latency", &NodeConfig::default())?;
    let ping = node.publisher_on::<Pose2D>(PING, qos())?;
    let mut pong = node.subscription_on::<Pose2D>(PONG, qos())?;
    if !graph::node::wait_for_subscribers(&node, &ping, 1, Duration::from_secs(20)) {
        return Err(anyhow!("the echo process did not subscribe within 20 s"));
    }
    // Until the peer's publisher is matched too, pings may go unanswered: retry the first one.
    let mut answered = false;
    for _ in 0..100 {
        ping.publish(Pose2D::new(-1.0, 0.0, 0.0))
            .map_err(|e| anyhow!("{e:?}"))?;
        if pong.recv_timeout(Duration::from_millis(200)).is_some() {
            answered = true;
            break;
        }
    }
    if !answered {
        return Err(anyhow!("the echo process never answered"));
    }
    while pong.try_take().is_some() {}
    let mut rtts = Vec::with_capacity(count);
    for i in 0..(count + warmup) {
        let t0 = Instant::now();
        ping.publish(Pose2D::new(i as f64, 0.0, 0.0))
            .map_err(|e| anyhow!("{e:?}"))?;
        loop {
            let (m, _) = pong
                .recv_timeout(Duration::from_secs(2))
                .ok_or_else(|| anyhow!("pong {i} lost"))?;
            if m.x == i as f64 {
                break;
            }
        }
        if i >= warmup {
            rtts.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    rtts.sort_by(f64::total_cmp);
    let (p50, p99, max) = (
        percentile(&rtts, 0.5),
        percentile(&rtts, 0.99),
        *rtts.last().unwrap(),
    );
    let mean = rtts.iter().sum::<f64>() / rtts.len() as f64;
    if json {
        println!(
            "{}",
            serde_json::json!({"samples": rtts.len(), "rtt_p50_ms": p50, "rtt_p99_ms": p99, "rtt_mean_ms": mean, "rtt_max_ms": max})
        );
    } else {
        println!("round trip of a Pose2D between two processes, {} samples: p50 {p50:.3} ms, p99 {p99:.3} ms, mean {mean:.3} ms, max {max:.3} ms", rtts.len());
    }
    Ok(())
}

fn echo(count: usize) -> Result<()> {
    let mut node = GraphNode::new("bench_echo", &NodeConfig::default())?;
    let mut ping = node.subscription_on::<Pose2D>(PING, qos())?;
    let pong = node.publisher_on::<Pose2D>(PONG, qos())?;
    let mut n = 0;
    let deadline = Instant::now() + Duration::from_secs(300);
    while n < count && Instant::now() < deadline {
        if let Some((m, _)) = ping.recv_timeout(Duration::from_millis(100)) {
            // x < 0 marks the start-up probes, which do not count.
            let real = m.x >= 0.0;
            pong.publish(m).map_err(|e| anyhow!("{e:?}"))?;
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

/// Publishes the load and prints `{"joint_states": n, "pose": n, "burst": n}` when done.
fn load(seconds: f64) -> Result<()> {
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
            return Err(anyhow!("recorder did not subscribe within 20 s"));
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
        .map_err(|e| anyhow!("{e:?}"))?;
        n_js += 1;
        if tick.is_multiple_of(10) {
            pose.publish(PoseStamped {
                header: Header::new(stamp, "world"),
                pose: Pose {
                    orientation: Quaternion::from_yaw(t),
                    ..Default::default()
                },
            })
            .map_err(|e| anyhow!("{e:?}"))?;
            n_pose += 1;
        }
        if tick % 1000 < 500 {
            for k in 0..20 {
                burst
                    .publish(Pose2D::new(n_burst as f64, k as f64, t))
                    .map_err(|e| anyhow!("{e:?}"))?;
                n_burst += 1;
            }
        }
        tick += 1;
        let next = start + Duration::from_micros(tick * 1000);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    std::thread::sleep(Duration::from_millis(500));
    println!(
        "{}",
        serde_json::json!({"joint_states": n_js, "pose": n_pose, "burst": n_burst, "seconds": start.elapsed().as_secs_f64()})
    );
    Ok(())
}

fn record(seconds: f64, output: Option<std::path::PathBuf>, json: bool) -> Result<()> {
    let tmp = tempfile_dir()?;
    let keep = output.is_some();
    let dir = output.unwrap_or_else(|| tmp.join("bench_record"));
    let node = GraphNode::new("recorder", &NodeConfig::default())?;
    let topics = vec![
        "/joint_states".to_string(),
        "/object/pose".to_string(),
        "/bench/burst".to_string(),
    ];
    let mut recorder = Recorder::new(node, &dir, RecordOptions { topics, all: false })?;
    let mut peer = spawn_self(&["bench", "load", "--seconds", &seconds.to_string()])?;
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
                return Err(anyhow!("the load process failed: {status}"));
            }
            break;
        }
        if t0.elapsed() > Duration::from_secs_f64(seconds + 60.0) {
            return Err(anyhow!("the load process did not finish"));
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
    std::io::Read::read_to_string(peer.stdout.as_mut().unwrap(), &mut out)?;
    let sent: serde_json::Value =
        serde_json::from_str(out.trim()).context("reading the load process's counts")?;
    let meta = recorder.finish()?;
    let count = |topic: &str| {
        meta.topics
            .iter()
            .find(|t| t.name == topic)
            .map_or(0, |t| t.message_count)
    };
    let size = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        .map(|e| e.metadata().map(|m| m.len()).unwrap_or(0))
        .sum::<u64>();
    let rows = [
        ("/joint_states", "joint_states"),
        ("/object/pose", "pose"),
        ("/bench/burst", "burst"),
    ];
    let mut dropped = 0i64;
    let mut per_topic = serde_json::Map::new();
    for (topic, key) in rows {
        let s = sent[key].as_u64().unwrap_or(0);
        let r = count(topic);
        dropped += s as i64 - r as i64;
        per_topic.insert(topic.into(), serde_json::json!({"sent": s, "recorded": r}));
    }
    let mb_s = size as f64 / 1e6 / elapsed.max(1e-9);
    let msg_s = written as f64 / elapsed.max(1e-9);
    if json {
        println!(
            "{}",
            serde_json::json!({"topics": per_topic, "dropped": dropped, "bag_bytes": size, "seconds": elapsed, "mb_per_s": mb_s, "msgs_per_s": msg_s, "bag": dir})
        );
    } else {
        println!("recorded {written} messages in {elapsed:.2} s: {msg_s:.0} msg/s, {mb_s:.2} MB/s, dropped {dropped}");
        for (t, v) in per_topic {
            println!("  {t}: sent {} recorded {}", v["sent"], v["recorded"]);
        }
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    Ok(())
}

fn tempfile_dir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("nerfpush-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

fn soak(
    pushes: usize,
    max_gap_s: f64,
    reset_probability: f64,
    seed: u64,
    json: bool,
) -> Result<()> {
    let opts = orchestra::soak::SoakOptions {
        pushes,
        max_gap_s,
        reset_probability,
        seed,
        panda_sim: sibling_binary("panda_sim")?,
        data: assets::data_dir(),
        domain: None,
    };
    let r = orchestra::soak::run(&opts)?;
    let gaps = &r.gaps_s;
    let (gap_total, gap_max) = (
        gaps.iter().sum::<f64>(),
        gaps.iter().copied().fold(0.0, f64::max),
    );
    if json {
        let mut v = serde_json::to_value(&r)?;
        v["gap_total_s"] = gap_total.into();
        v["gap_max_s"] = gap_max.into();
        println!("{v}");
    } else {
        println!(
            "{} pushes, {} answered ({} extra answers), outcomes {:?}; idle gaps {:.0} s in all, longest {gap_max:.1} s; {} resets ({} off the table refused); {} without contact where headless made contact, {} outcome mismatches; pose errors before {:.2e} m, after {:.2e} m; {:.0} s",
            r.pushes, r.answered, r.duplicate_answers, r.outcomes, gap_total, r.resets, r.resets_refused, r.no_contact_where_headless_contacts, r.outcome_mismatches,
            r.max_pose_before_error_m, r.max_pose_after_error_m, r.wall_s
        );
        for p in &r.problems {
            println!("  problem: {p}");
        }
    }
    if !r.problems.is_empty() {
        return Err(anyhow!("the soak found {} problem(s)", r.problems.len()));
    }
    Ok(())
}
