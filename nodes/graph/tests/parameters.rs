//! graph::Parameters on a real node: what a node's loop gets as changes, and what it refuses.
use graph::ros_args::RosArgs;
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig, Parameters};
use ros2_client::ParameterValue;

fn parameters() -> Parameters {
    Parameters::new()
        .settable(
            "gain",
            ParameterValue::Double(1.0),
            |v: &ParameterValue| match v {
                ParameterValue::Double(g) if *g > 0.0 => Ok(*g * 10.0),
                _ => Err("gain takes a positive number".to_string()),
            },
        )
        .read_only(
            "seed",
            ParameterValue::Integer(1),
            |v: &ParameterValue| match v {
                ParameterValue::Integer(s) if *s >= 0 => Ok(*s),
                _ => Err("seed takes a count".to_string()),
            },
        )
}

fn node(args: &[&str]) -> anyhow::Result<(graph::DomainLease, GraphNode, graph::Changes)> {
    let lease = graph::DomainLease::for_test();
    let s = DdsSettings {
        domain_id: lease.id(),
        range: DiscoveryRange::Localhost,
    };
    let (node, changes) = GraphNode::with_parameters_on(
        s.context()?,
        "params_test",
        &NodeConfig::default(),
        parameters(),
        &RosArgs::parse(args).unwrap(),
    )?;
    Ok((lease, node, changes))
}

#[test]
fn declared_values_are_no_change_and_later_sets_are_checked_and_delivered() {
    let (_lease, node, changes) = node(&[]).unwrap();
    // Declaring ran ros2-client's set action: that is not a change.
    assert_eq!(changes.take::<f64>("gain"), None);
    assert_eq!(changes.take::<i64>("seed"), None);
    assert_eq!(node.parameter::<f64>("gain").unwrap(), 1.0);
    // A set while running is checked, converted, and waits for the loop (the latest one).
    node.node
        .set_parameter("gain", ParameterValue::Double(2.0))
        .unwrap();
    node.node
        .set_parameter("gain", ParameterValue::Double(3.0))
        .unwrap();
    assert_eq!(changes.take::<f64>("gain"), Some(30.0));
    assert_eq!(changes.take::<f64>("gain"), None);
    let refused = node
        .node
        .set_parameter("gain", ParameterValue::Double(-1.0))
        .unwrap_err();
    assert!(refused.contains("positive"), "{refused}");
    assert_eq!(node.parameter::<f64>("gain").unwrap(), 3.0);
    let read_only = node
        .node
        .set_parameter("seed", ParameterValue::Integer(5))
        .unwrap_err();
    assert!(read_only.contains("read-only"), "{read_only}");
    assert_eq!(changes.take::<i64>("seed"), None);
}

#[test]
fn command_line_values_are_changes_and_are_checked() {
    let (_lease, node, changes) =
        node(&["--ros-args", "-p", "gain:=0.5", "-p", "seed:=7"]).unwrap();
    assert_eq!(changes.take::<f64>("gain"), Some(5.0));
    assert_eq!(changes.take::<i64>("seed"), Some(7));
    assert_eq!(node.parameter::<i64>("seed").unwrap(), 7);
    let bad = node_err(&["--ros-args", "-p", "seed:=-3"]);
    assert!(bad.contains("seed takes a count"), "{bad}");
}

fn node_err(args: &[&str]) -> String {
    match node(args) {
        Ok(_) => panic!("{args:?} was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn an_accepted_change_wakes_a_wait_set_and_a_refused_one_does_not() {
    let (_lease, node, changes) = node(&[]).unwrap();
    let mut set = graph::WaitSet::new().unwrap();
    set.add_changes(&changes);
    assert!(
        !set.wait(std::time::Duration::from_millis(50)),
        "woke with nothing to do"
    );
    let _ = node
        .node
        .set_parameter("gain", ParameterValue::Double(-1.0));
    assert!(
        !set.wait(std::time::Duration::from_millis(50)),
        "a refused set woke it"
    );
    node.node
        .set_parameter("gain", ParameterValue::Double(2.0))
        .unwrap();
    assert!(
        set.wait(std::time::Duration::from_millis(50)),
        "the change did not wake it"
    );
    assert_eq!(changes.take::<f64>("gain"), Some(20.0));
}
