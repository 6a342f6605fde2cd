//! The graph's nodes started as a user starts them agree on every topic's type: what DDS discovery
//! sees of their writers and readers names one type per topic (`/clock` included, which
//! ros2-client's spinner once read as `builtin_interfaces/msg/Time`).
mod common;
use common::{small_cube_nerf, start};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

/// DDS topic -> the type names its discovered writers and readers carry.
fn types_by_topic(node: &GraphNode) -> BTreeMap<String, BTreeSet<String>> {
    let dp = node.context.domain_participant();
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for w in dp.discovered_writers() {
        let t = &w.publication_topic_data;
        out.entry(t.topic_name.clone())
            .or_default()
            .insert(t.type_name.clone());
    }
    for r in dp.discovered_readers() {
        let t = &r.subscription_topic_data;
        out.entry(t.topic_name().clone())
            .or_default()
            .insert(t.type_name().clone());
    }
    out
}

#[test]
fn every_topic_has_one_type_across_the_graph() {
    let model = small_cube_nerf();
    let lease = graph::DomainLease::for_test();
    let d = lease.id();
    let bag = tempfile::tempdir().unwrap();
    let bag_dir = bag.path().join("all");
    // dynamics needs a trained model; mppi's --remote client of /dynamics/predict stands in for it.
    let _nodes = [
        start("panda_sim", &["--object", "cube"], d),
        start("surface_server", &["--model", model.to_str().unwrap()], d),
        start("action_sampler", &["--push-z", "0.05"], d),
        start("mppi", &["--remote", "absolute"], d),
        start("recorder", &["-a", "-o", bag_dir.to_str().unwrap()], d),
    ];
    let observer = GraphNode::with_context(
        DdsSettings {
            domain_id: d,
            range: DiscoveryRange::Localhost,
        }
        .context()
        .unwrap(),
        "test_observer",
        &NodeConfig::default(),
    )
    .unwrap();
    // Up: panda_sim's /clock, surface_server's contour, action_sampler's commands, mppi's status,
    // and every node's /clock reader (five of them, with the recorder's).
    let up = |t: &BTreeMap<String, BTreeSet<String>>| {
        let dp = observer.context.domain_participant();
        let writers: BTreeSet<String> = dp
            .discovered_writers()
            .iter()
            .map(|w| w.publication_topic_data.topic_name.clone())
            .collect();
        let clock_readers = dp
            .discovered_readers()
            .iter()
            .filter(|r| r.subscription_topic_data.topic_name() == "rt/clock")
            .count();
        [
            "rt/clock",
            "rt/surface/contour",
            "rt/push/command",
            "rt/mppi/status",
        ]
        .iter()
        .all(|w| writers.contains(*w))
            && clock_readers >= 5
            && !t.is_empty()
    };
    let deadline = Instant::now() + Duration::from_secs(120);
    while !up(&types_by_topic(&observer)) {
        assert!(
            Instant::now() < deadline,
            "the graph did not come up: {:?}",
            types_by_topic(&observer)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    // The recorder subscribes to what it finds; give discovery a moment more.
    std::thread::sleep(Duration::from_secs(2));
    let types = types_by_topic(&observer);
    let several: Vec<_> = types.iter().filter(|(_, ty)| ty.len() != 1).collect();
    assert!(
        several.is_empty(),
        "topics with more than one type: {several:?}"
    );
    assert_eq!(
        types["rt/clock"],
        BTreeSet::from(["rosgraph_msgs::msg::dds_::Clock_".to_string()])
    );
    for t in [
        "rt/joint_states",
        "rt/tf",
        "rt/tf_static",
        "rt/robot_description",
        "rt/object/pose",
        "rt/push/result",
        "rt/rosout",
        "rt/parameter_events",
        "rt/push_to_goal/_action/status",
    ] {
        assert!(
            types.contains_key(t),
            "{t} not in the graph: {:?}",
            types.keys()
        );
    }
}
