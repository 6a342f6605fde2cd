//! The panda_sim binary on DDS: driven with PushCommand, answered with PushResult.
use graph::process::ChildGuard;
use graph::topics::{OBJECT_POSE2D, PUSH_COMMAND, PUSH_RESULT};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerfpush_msgs::{Point, Pose2D, PushCommand, PushResult};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

fn data() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("data"))
}

fn command(id: u64, x: f64) -> PushCommand {
    PushCommand {
        push_id: id,
        source: "test".into(),
        contact_point: Point { x, y: 0.0, z: 0.0 },
        direction: 0.0,
        length_m: 0.05,
        ..Default::default()
    }
}

/// A panda_sim process on its own domain, and a driver node with the push topics.
struct Sim {
    _process: ChildGuard,
    _node: GraphNode,
    cmds: ros2_client::Publisher<PushCommand>,
    results: graph::TypedSubscription<PushResult>,
    /// The first /object/pose2d it published.
    pose: Pose2D,
    /// Last, so the domain is given back after the process ended.
    _domain: graph::DomainLease,
}

fn start(object: &str) -> Sim {
    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let process = ChildGuard::new(
        Command::new(env!("CARGO_BIN_EXE_panda_sim"))
            .args(["--object", object, "--real-time-factor", "0"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("NERFPUSH_DATA", data())
            .spawn()
            .unwrap(),
    );
    let ctx = DdsSettings {
        domain_id: domain,
        range: DiscoveryRange::Localhost,
    }
    .context()
    .unwrap();
    let mut node = GraphNode::with_context(ctx, "test_driver", &NodeConfig::default()).unwrap();
    let cmds = node.publisher::<PushCommand>(PUSH_COMMAND).unwrap();
    let results = node.subscription::<PushResult>(PUSH_RESULT).unwrap();
    let mut poses = node.subscription::<Pose2D>(OBJECT_POSE2D).unwrap();
    let (pose, _) = poses
        .recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("no /object/pose2d from panda_sim --object {object}"));
    assert!(graph::node::wait_for_subscribers(
        &node,
        &cmds,
        1,
        Duration::from_secs(30)
    ));
    std::thread::sleep(Duration::from_millis(300));
    Sim {
        _process: process,
        _node: node,
        cmds,
        results,
        pose,
        _domain: lease,
    }
}

#[test]
fn node_carries_out_push_commands_and_refuses_bad_ones() {
    let sim = start("cube");
    let (cmds, mut results) = (sim.cmds, sim.results);
    assert!((sim.pose.x - 0.5).abs() < 0.01, "{:?}", sim.pose);
    cmds.publish(command(1, 0.45)).unwrap();
    let (r, _) = results
        .recv_timeout(Duration::from_secs(60))
        .expect("no PushResult");
    assert_eq!(
        (r.push_id, r.outcome),
        (1, PushResult::OUTCOME_OK),
        "{}",
        r.reason
    );
    let moved = r.pose_after.x - r.pose_before.x;
    // Under the palm the fingers push the cube the whole 5 cm from its face (and it slides on a little).
    assert!((0.04..=0.056).contains(&moved), "moved {moved}");
    assert_eq!(r.command.source, "test");

    let mut bad = command(2, f64::NAN);
    bad.contact_point.y = 0.0;
    // NaN never reaches the node's push logic: its subscription drops the sample. An
    // out-of-workspace push is refused with a reason instead.
    cmds.publish(bad).unwrap();
    cmds.publish(command(3, 1.5)).unwrap();
    let (r, _) = results
        .recv_timeout(Duration::from_secs(30))
        .expect("no refusal");
    assert_eq!((r.push_id, r.outcome), (3, PushResult::OUTCOME_REFUSED));
    assert!(r.reason.contains("outside the workspace"), "{}", r.reason);
    // And it still works afterwards.
    cmds.publish(command(4, r.pose_after.x - 0.05)).unwrap();
    let (r, _) = results
        .recv_timeout(Duration::from_secs(60))
        .expect("no result after the refusal");
    assert_eq!(
        (r.push_id, r.outcome),
        (4, PushResult::OUTCOME_OK),
        "{}",
        r.reason
    );
}

/// The node with each of the other objects: one push each, the same as the world test's.
#[test]
fn node_pushes_every_object() {
    use std::f64::consts::FRAC_PI_2;
    for (k, (object, contact, direction, z)) in [
        ("clamp", [0.45, 0.0], 0.0, 0.0),
        ("link6", [0.5, 0.06], -FRAC_PI_2, 0.0),
        ("link7", [0.45, 0.0], 0.0, 0.0),
    ]
    .into_iter()
    .enumerate()
    {
        let mut sim = start(object);
        let cmd = PushCommand {
            push_id: 10 + k as u64,
            source: "test".into(),
            contact_point: Point {
                x: contact[0],
                y: contact[1],
                z,
            },
            direction,
            length_m: 0.05,
            ..Default::default()
        };
        sim.cmds.publish(cmd).unwrap();
        let (r, _) = sim
            .results
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|| panic!("no PushResult for {object}"));
        assert_eq!(r.push_id, 10 + k as u64);
        // The clamp and link6 rock by about 0.1 rad under the fingers and settle: tipped pushes.
        assert!(
            matches!(
                r.outcome,
                PushResult::OUTCOME_OK | PushResult::OUTCOME_TILTED
            ),
            "{object}: {}",
            r.reason
        );
        let along = (r.pose_after.x - r.pose_before.x) * direction.cos()
            + (r.pose_after.y - r.pose_before.y) * direction.sin();
        assert!(
            (0.01..=0.06).contains(&along),
            "{object} moved {along} m along the push"
        );
    }
}
