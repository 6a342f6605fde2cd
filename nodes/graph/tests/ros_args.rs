//! `--ros-args` applied by GraphNode, in process: two contexts on a domain of their own.
use graph::node::wait_for_subscribers;
use graph::ros_args::{NameKind, RosArgs};
use graph::topics::{CLOCK, OBJECT_POSE2D};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerfpush_msgs::{Clock, Pose2D, Time};
use ros2_client::{NodeOptions, ParameterValue};
use std::time::{Duration, Instant};

/// A domain of the test's own (leased until the lease is dropped), localhost only.
fn settings() -> (graph::DomainLease, DdsSettings) {
    let lease = graph::DomainLease::for_test();
    let s = DdsSettings {
        domain_id: lease.id(),
        range: DiscoveryRange::Localhost,
    };
    (lease, s)
}

fn node(
    s: &DdsSettings,
    name: &str,
    options: NodeOptions,
    args: &[&str],
) -> graph::Result<GraphNode> {
    GraphNode::with_ros_args(
        s.context().unwrap(),
        name,
        &NodeConfig::default(),
        options,
        &RosArgs::parse(args).unwrap(),
    )
}

fn options() -> NodeOptions {
    NodeOptions::new()
        .declare_parameter("push_z_m", ParameterValue::Double(0.05))
        .declare_parameter("seed", ParameterValue::Integer(1))
        .declare_parameter(
            "object_reset_pose",
            ParameterValue::DoubleArray(vec![0.5, 0.0, 0.0]),
        )
}

#[test]
fn name_namespace_and_remapped_topics() {
    let (_domain, s) = settings();
    let mut a = node(
        &s,
        "panda_sim",
        NodeOptions::new(),
        &[
            "-r",
            "__node:=sim2",
            "-r",
            "__ns:=/w1",
            "-r",
            "/object/pose2d:=/w1/pose2d",
        ],
    )
    .unwrap();
    assert_eq!((a.namespace(), a.name()), ("/w1", "sim2"));
    assert_eq!(a.fully_qualified_name(), "/w1/sim2");
    assert_eq!(
        a.resolve("~/status", NameKind::Topic).unwrap(),
        "/w1/sim2/status"
    );
    let mut b = node(&s, "listener", NodeOptions::new(), &[]).unwrap();
    let publisher = a.publisher::<Pose2D>(OBJECT_POSE2D).unwrap();
    let mut remapped = b
        .subscription_on::<Pose2D>("/w1/pose2d", OBJECT_POSE2D.qos())
        .unwrap();
    let mut table = b.subscription::<Pose2D>(OBJECT_POSE2D).unwrap();
    assert_eq!(remapped.topic(), "/w1/pose2d");
    assert!(
        wait_for_subscribers(&a, &publisher, 1, Duration::from_secs(20)),
        "no match within 20 s"
    );
    std::thread::sleep(Duration::from_millis(200));
    publisher.publish(Pose2D::new(0.5, 0.1, 0.2)).unwrap();
    assert_eq!(
        remapped
            .recv_timeout(Duration::from_secs(5))
            .expect("nothing on the remapped topic")
            .0,
        Pose2D::new(0.5, 0.1, 0.2)
    );
    assert!(
        table.recv_timeout(Duration::from_millis(300)).is_none(),
        "the table's name still carries the data"
    );
}

#[test]
fn parameters_take_the_values_given_typed_as_declared() {
    let (_domain, s) = settings();
    let n = node(
        &s,
        "action_sampler",
        options(),
        &[
            "-p",
            "push_z_m:=0.03",
            "-p",
            "seed:=7",
            "-p",
            "object_reset_pose:=[0.6, 0.1, 0]",
            "-p",
            "use_sim_time:=true",
        ],
    )
    .unwrap();
    assert_eq!(n.parameter::<f64>("push_z_m").unwrap(), 0.03);
    assert_eq!(n.parameter::<i64>("seed").unwrap(), 7);
    assert_eq!(
        n.parameter::<Vec<f64>>("object_reset_pose").unwrap(),
        vec![0.6, 0.1, 0.0]
    );
    assert!(n.overridden("seed") && !n.overridden("explore"));
    // use_sim_time from the command line: ROS time is /clock's (none yet: zero).
    assert!(n.use_sim_time());
    assert_eq!(n.now(), Time::default());
    // An integer is taken for a double.
    assert_eq!(
        node(&s, "a2", options(), &["-p", "push_z_m:=1"])
            .unwrap()
            .parameter::<f64>("push_z_m")
            .unwrap(),
        1.0
    );
    // Rules for another node leave this one alone.
    assert_eq!(
        node(&s, "a3", options(), &["-p", "mppi:seed:=9"])
            .unwrap()
            .parameter::<i64>("seed")
            .unwrap(),
        1
    );
}

#[test]
fn a_wrong_type_or_an_unknown_name_is_an_error_that_says_which() {
    let (_domain, s) = settings();
    let e = node(&s, "action_sampler", options(), &["-p", "seed:=0.5"])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("parameter seed is an integer") && e.contains("-p seed:=0.5"),
        "{e}"
    );
    let e = node(
        &s,
        "action_sampler",
        options(),
        &["-p", "object_reset_pose:=true"],
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("a list of doubles"), "{e}");
    let e = node(&s, "action_sampler", options(), &["-p", "sed:=3"])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("no parameter \"sed\"") && e.contains("push_z_m, seed, use_sim_time"),
        "{e}"
    );
}

#[test]
fn a_params_file_sets_a_node_by_its_full_name_and_wildcards() {
    let (_domain, s) = settings();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("params.yaml");
    std::fs::write(&f, "/**:\n  ros__parameters:\n    use_sim_time: true\n    not_ours: 1\n/w1/sim2:\n  ros__parameters:\n    object_reset_pose: [0.7, -0.1, 0.25]\n").unwrap();
    let file = f.to_str().unwrap();
    let n = node(
        &s,
        "panda_sim",
        options(),
        &[
            "-r",
            "__node:=sim2",
            "-r",
            "__ns:=/w1",
            "--params-file",
            file,
        ],
    )
    .unwrap();
    assert_eq!(
        n.parameter::<Vec<f64>>("object_reset_pose").unwrap(),
        vec![0.7, -0.1, 0.25]
    );
    assert!(n.parameter::<bool>("use_sim_time").unwrap());
    // Not this node's section: only the wildcard's values, whose unknown names are for others.
    let other = node(&s, "panda_sim", options(), &["--params-file", file]).unwrap();
    assert_eq!(
        other.parameter::<Vec<f64>>("object_reset_pose").unwrap(),
        vec![0.5, 0.0, 0.0]
    );
}

#[test]
fn services_and_actions_are_remapped_too() {
    let (_domain, s) = settings();
    let n = node(
        &s,
        "mppi",
        NodeOptions::new(),
        &[
            "-r",
            "/dynamics/predict:=/d2/predict",
            "-r",
            "rostopic:///push_to_goal:=/w1/push_to_goal",
        ],
    )
    .unwrap();
    assert_eq!(
        n.resolve("/dynamics/predict", NameKind::Service).unwrap(),
        "/d2/predict"
    );
    assert_eq!(
        n.resolve("/push_to_goal", NameKind::Topic).unwrap(),
        "/w1/push_to_goal"
    );
    assert_eq!(
        n.resolve("/push_to_goal", NameKind::Service).unwrap(),
        "/push_to_goal"
    );
}

#[test]
fn sim_time_from_the_command_line_follows_clock() {
    let (_domain, s) = settings();
    let mut sim = node(&s, "test_sim", NodeOptions::new(), &[]).unwrap();
    let user = node(
        &s,
        "test_user",
        NodeOptions::new(),
        &["-p", "use_sim_time:=true"],
    )
    .unwrap();
    let clock = sim.publisher::<Clock>(CLOCK).unwrap();
    let target = Time {
        sec: 42,
        nanosec: 7,
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline && user.now() != target {
        clock
            .publish(Clock {
                clock: target.clone(),
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(user.now(), target);
}
