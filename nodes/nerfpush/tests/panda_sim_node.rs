//! The panda_sim node as a user drives it, over DDS, with idle time between pushes; and against
//! `nerfpush sim push`, which runs the same push headless.
use graph::process::ChildGuard;
use graph::service::{ParamValue, ParameterClient};
use graph::topics::{OBJECT_POSE2D, PUSH_COMMAND, PUSH_RESULT};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig, TypedSubscription};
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

/// `panda_sim`, built beside `nerfpush` by `cargo build --bins` (tests/run does).
fn panda_sim_bin() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_BIN_EXE_nerfpush")).with_file_name("panda_sim");
    assert!(
        p.exists(),
        "{} not built: cargo build --workspace --bins",
        p.display()
    );
    p
}

struct Sim {
    _process: ChildGuard,
    node: GraphNode,
    cmds: ros2_client::Publisher<PushCommand>,
    results: TypedSubscription<PushResult>,
    params: ParameterClient,
    /// Last, so the domain is given back after the process ended.
    _domain: graph::DomainLease,
}

fn start(start: &str) -> Sim {
    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let process = ChildGuard::new(
        Command::new(panda_sim_bin())
            .args([
                "--object",
                "cube",
                "--real-time-factor",
                "0",
                "--start",
                start,
            ])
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
    poses
        .recv_timeout(Duration::from_secs(60))
        .expect("no /object/pose2d from panda_sim");
    assert!(graph::node::wait_for_subscribers(
        &node,
        &cmds,
        1,
        Duration::from_secs(30)
    ));
    let params = ParameterClient::new(&mut node, "/panda_sim").unwrap();
    Sim {
        _process: process,
        node,
        cmds,
        results,
        params,
        _domain: lease,
    }
}

fn command(id: u64, x: f64, y: f64, direction: f64) -> PushCommand {
    PushCommand {
        push_id: id,
        source: "test".into(),
        contact_point: Point { x, y, z: 0.0 },
        direction,
        length_m: 0.05,
        ..Default::default()
    }
}

fn push(sim: &mut Sim, cmd: PushCommand) -> PushResult {
    let id = cmd.push_id;
    sim.cmds.publish(cmd).unwrap();
    let (r, _) = sim
        .results
        .recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("push {id} never answered"));
    assert_eq!(r.push_id, id);
    r
}

/// Issue 11: a push sent after two idle seconds found the arm asleep; its joint targets moved, the
/// sleeping multibody did not, and the push ended "the finger never touched the object".
#[test]
fn pushes_after_idle_gaps_of_0_3_and_10_s_move_the_cube_alike() {
    let mut sim = start("0.5,0,0");
    let mut moved = Vec::new();
    for (k, gap) in [0.0, 3.0, 10.0].into_iter().enumerate() {
        if k > 0 {
            // Back to the start, then idle: the reset itself must not depend on the idle time either.
            let r = sim
                .params
                .set(
                    &sim.node,
                    "object_reset_pose",
                    &ParamValue::DoubleArray(vec![0.5, 0.0, 0.0]),
                    Duration::from_secs(20),
                )
                .unwrap();
            assert_eq!(r, Ok(()));
        }
        std::thread::sleep(Duration::from_secs_f64(gap));
        let r = push(&mut sim, command(k as u64 + 1, 0.45, 0.0, 0.0));
        assert_eq!(
            r.outcome,
            PushResult::OUTCOME_OK,
            "after {gap} s idle: {}",
            r.reason
        );
        assert!(
            (r.pose_before.x - 0.5).abs() < 1e-3,
            "after {gap} s idle the push started from {:?}",
            r.pose_before
        );
        moved.push(r.pose_after.x - r.pose_before.x);
    }
    eprintln!("moved after 0, 3, 10 s idle: {moved:?}");
    // A 5 cm push from 0.45 m: the finger's pad meets the face at 0.475 m and drives it about 4 cm
    // (measured 0.0388 m with the push under the palm and 5 mm predictive contacts).
    assert!((0.03..=0.056).contains(&moved[0]), "{moved:?}");
    for m in &moved[1..] {
        assert!(
            (m - moved[0]).abs() < 1e-3,
            "the pushes moved the cube {moved:?} m"
        );
    }
}

/// `object_reset_pose` takes only poses on the table and in the workspace, and says why not.
#[test]
fn resets_off_the_table_or_outside_the_workspace_are_refused() {
    let sim = start("0.5,0,0");
    let set = |v: Vec<f64>| {
        sim.params
            .set(
                &sim.node,
                "object_reset_pose",
                &ParamValue::DoubleArray(v),
                Duration::from_secs(20),
            )
            .unwrap()
    };
    let off = set(vec![5.0, 0.0, 0.0]).unwrap_err();
    assert!(off.contains("off the table"), "{off}");
    let outside = set(vec![0.2, 0.0, 0.0]).unwrap_err();
    assert!(
        outside.contains("outside the object workspace"),
        "{outside}"
    );
    let nan = set(vec![f64::NAN, 0.0, 0.0]).unwrap_err();
    assert!(nan.contains("not finite"), "{nan}");
    let short = sim
        .params
        .set(
            &sim.node,
            "object_reset_pose",
            &ParamValue::DoubleArray(vec![0.5]),
            Duration::from_secs(20),
        )
        .unwrap()
        .unwrap_err();
    assert!(short.contains("three numbers"), "{short}");
    assert_eq!(set(vec![0.6, 0.1, 0.3]), Ok(()));
}

fn sim_push_json(start: &str, contact: [f64; 2], direction: f64) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_nerfpush"))
        .args([
            "sim", "push", "--object", "cube", "--start", start, "--length", "0.05", "--json",
        ])
        .arg(format!("--contact={},{}", contact[0], contact[1]))
        .arg(format!("--direction={direction}"))
        .env("NERFPUSH_DATA", data())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn assert_same_pose(node: &Pose2D, cli: &serde_json::Value, what: &str) {
    let d = [
        node.x - cli["x"].as_f64().unwrap(),
        node.y - cli["y"].as_f64().unwrap(),
        node.theta - cli["theta"].as_f64().unwrap(),
    ];
    assert!(
        d.iter().all(|v| v.abs() <= 1e-6),
        "{what}: node {node:?}, sim push {cli}"
    );
}

/// From the same start and command the node and `nerfpush sim push` give the same poses, whether
/// the push comes at once or after the node sat idle.
#[test]
fn the_node_and_sim_push_agree_with_and_without_an_idle_gap() {
    let (start_s, th) = ("0.55,-0.05,0.4", 0.4f64);
    // The cube's -x face, pushed along its +x axis.
    let contact = [0.55 - 0.05 * th.cos(), -0.05 - 0.05 * th.sin()];
    let cli = sim_push_json(start_s, contact, th);
    assert_eq!(cli["outcome"], "ok", "{cli}");
    for gap in [0.0, 3.0] {
        let mut sim = start(start_s);
        std::thread::sleep(Duration::from_secs_f64(gap));
        let r = push(&mut sim, command(1, contact[0], contact[1], th));
        assert_eq!(r.outcome, PushResult::OUTCOME_OK, "{}", r.reason);
        assert_same_pose(
            &r.pose_before,
            &cli["before"],
            &format!("before, {gap} s idle"),
        );
        assert_same_pose(
            &r.pose_after,
            &cli["after"],
            &format!("after, {gap} s idle"),
        );
    }
}

/// The short soak (`nerfpush bench soak` runs the long one).
#[test]
fn soak_every_push_is_answered_once_and_agrees_with_the_world() {
    let lease = graph::DomainLease::for_test();
    let opts = orchestra::soak::SoakOptions {
        pushes: 10,
        max_gap_s: 3.0,
        reset_probability: 0.3,
        seed: 7,
        panda_sim: panda_sim_bin(),
        data: data(),
        domain: Some(lease.id()),
    };
    let r = orchestra::soak::run(&opts).unwrap();
    eprintln!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.problems.is_empty(), "{:#?}", r.problems);
    assert_eq!((r.answered, r.duplicate_answers), (10, 0));
    // Some random pushes come down beside a corner of the turned cube and touch it (squeezed),
    // the headless run says so too; none may miss it.
    assert!(
        r.outcomes.get("ok").copied().unwrap_or(0) >= 7 && !r.outcomes.contains_key("no_contact"),
        "{:?}",
        r.outcomes
    );
    assert_eq!(
        r.max_headless_difference, 0.0,
        "the node and the headless world differ"
    );
    assert!(r.resets >= 1 && r.gaps_s.iter().any(|g| *g > 2.0), "{r:?}");
}
