//! In-process DDS tests: two contexts on a domain of their own, localhost only.
use graph::node::wait_for_subscribers;
use graph::topics::{CLOCK, OBJECT_POSE2D};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerfpush_msgs::{Clock, Pose2D, Time};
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

#[test]
fn typed_pose2d_goes_between_two_contexts() {
    let (_domain, s) = settings();
    let mut a =
        GraphNode::with_context(s.context().unwrap(), "test_talker", &NodeConfig::default())
            .unwrap();
    let mut b = GraphNode::with_context(
        s.context().unwrap(),
        "test_listener",
        &NodeConfig::default(),
    )
    .unwrap();
    let publisher = a.publisher::<Pose2D>(OBJECT_POSE2D).unwrap();
    let mut sub = b.subscription::<Pose2D>(OBJECT_POSE2D).unwrap();
    assert!(
        wait_for_subscribers(&a, &publisher, 1, Duration::from_secs(20)),
        "no match within 20 s"
    );
    std::thread::sleep(Duration::from_millis(200));
    publisher.publish(Pose2D::new(0.5, 0.1, f64::NAN)).unwrap();
    publisher.publish(Pose2D::new(0.5, 0.1, 0.2)).unwrap();
    let (m, _) = sub.recv_timeout(Duration::from_secs(5)).expect("no sample");
    assert_eq!(m, Pose2D::new(0.5, 0.1, 0.2));
    assert_eq!(sub.dropped(), 1, "the NaN sample should have been dropped");
}

#[test]
fn a_wait_set_wakes_on_a_sample_and_sleeps_without_one() {
    let (_domain, s) = settings();
    let mut a = GraphNode::with_context(s.context().unwrap(), "test_waker", &NodeConfig::default())
        .unwrap();
    let mut b =
        GraphNode::with_context(s.context().unwrap(), "test_waiter", &NodeConfig::default())
            .unwrap();
    let publisher = a.publisher::<Pose2D>(OBJECT_POSE2D).unwrap();
    let mut sub = b.subscription::<Pose2D>(OBJECT_POSE2D).unwrap();
    let mut set = graph::WaitSet::new().unwrap();
    set.add(&mut sub).unwrap();
    assert!(
        wait_for_subscribers(&a, &publisher, 1, Duration::from_secs(20)),
        "no match within 20 s"
    );
    while sub.try_take().is_some() {}
    assert!(
        !set.wait(Duration::from_millis(50)),
        "woke with nothing to take"
    );
    for k in 0..3 {
        publisher.publish(Pose2D::new(0.5, 0.1, k as f64)).unwrap();
        // Each sample wakes the set (within the 5 s given, not on the 100 ms stop check).
        let t0 = Instant::now();
        let mut got = None;
        while got.is_none() && t0.elapsed() < Duration::from_secs(5) {
            set.wait(Duration::from_secs(5));
            got = sub.try_take();
        }
        assert_eq!(got.map(|(m, _)| m.theta), Some(k as f64), "sample {k}");
    }
    // A subscription in a set still serves a blocking receive.
    publisher.publish(Pose2D::new(0.5, 0.1, 9.0)).unwrap();
    let (m, _) = sub.recv_timeout(Duration::from_secs(5)).expect("no sample");
    assert_eq!(m.theta, 9.0);
}

#[test]
fn wrong_type_for_a_table_topic_is_refused() {
    let (_domain, s) = settings();
    let mut a = GraphNode::with_context(s.context().unwrap(), "test_wrong", &NodeConfig::default())
        .unwrap();
    let e = a
        .publisher::<Clock>(OBJECT_POSE2D)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("carries geometry_msgs/msg/Pose2D"), "{e}");
}

#[test]
fn use_sim_time_follows_clock() {
    let (_domain, s) = settings();
    let mut sim =
        GraphNode::with_context(s.context().unwrap(), "test_sim", &NodeConfig::default()).unwrap();
    let node = GraphNode::with_context(
        s.context().unwrap(),
        "test_sim_user",
        &NodeConfig { use_sim_time: true },
    )
    .unwrap();
    let clock = sim.publisher::<Clock>(CLOCK).unwrap();
    let target = Time {
        sec: 1234,
        nanosec: 5678,
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline && node.now() != target {
        clock
            .publish(Clock {
                clock: target.clone(),
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(node.now(), target);
    // A node without use_sim_time keeps the system clock.
    assert!(sim.now().sec > 1_600_000_000);
}

/// Issue 15: a subscriber already in the graph missed the first messages of a bag that play sent
/// before discovery had matched it (all of them, for a short bag).
#[test]
fn play_reaches_a_waiting_subscriber_from_the_first_message() {
    use graph::bag::{BagReader, BagWriter};
    use graph::play::{play, PlayOptions};
    use graph::qos::default_qos;
    use nerfpush_msgs::{cdr, RosMessage};
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("poses");
    let n = 50;
    let mut w = BagWriter::create(&dir).unwrap();
    let ch = w
        .add_channel(
            OBJECT_POSE2D.name,
            Pose2D::TYPE_NAME,
            None,
            &[default_qos()],
        )
        .unwrap();
    for i in 0..n {
        let t = 1_000_000_000 + i as i64 * 5_000_000;
        w.write(
            ch,
            t,
            t,
            &cdr::to_cdr(&Pose2D::new(i as f64, 0.0, 0.0)).unwrap(),
        )
        .unwrap();
    }
    w.finish().unwrap();
    let (_domain, s) = settings();
    let mut waiting =
        GraphNode::with_context(s.context().unwrap(), "test_waiting", &NodeConfig::default())
            .unwrap();
    // Deep enough to hold the whole bag: what is missing never came.
    let mut sub = waiting
        .subscription_on::<Pose2D>(
            OBJECT_POSE2D.name,
            graph::qos::adapted_qos(&[default_qos()], 1000),
        )
        .unwrap();
    let mut player =
        GraphNode::with_context(s.context().unwrap(), "test_player", &NodeConfig::default())
            .unwrap();
    let stats = play(
        &mut player,
        &BagReader::open(&dir).unwrap(),
        &PlayOptions::default(),
        &std::sync::atomic::AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(stats.published, n as u64);
    let mut got = Vec::new();
    while let Some((m, _)) = sub.recv_timeout(Duration::from_secs(2)) {
        got.push(m.x);
    }
    assert_eq!(got, (0..n).map(|i| i as f64).collect::<Vec<_>>());
}
