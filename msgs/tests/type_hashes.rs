//! RIHS01 type hashes against rosidl's (data/type_hashes.json, written by data/make_type_hashes.py
//! from the colcon build of msgs/ and the Jazzy wheels): every type the crate knows, and only those.
use nerfpush_msgs::type_hash::{all_type_hashes, type_description, type_hash};
use nerfpush_msgs::{all_types, ControllerStatus, Pose2D, PushResult, RosMessage, TypeInfo};
use serde_json::Value;
use std::collections::BTreeMap;

fn golden() -> BTreeMap<String, String> {
    let v: Value = serde_json::from_str(include_str!("data/type_hashes.json")).unwrap();
    v["hashes"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, h)| (k.clone(), h.as_str().unwrap().to_string()))
        .collect()
}

#[test]
fn every_type_hash_equals_rosidls() {
    let golden = golden();
    let ours = all_type_hashes();
    let mut wrong = Vec::new();
    for (name, expected) in &golden {
        match ours.get(name) {
            Some(h) if h == expected => {}
            Some(h) => wrong.push(format!("{name}: {h}, rosidl has {expected}")),
            None => wrong.push(format!("{name}: no hash here, rosidl has {expected}")),
        }
    }
    for name in ours.keys().filter(|n| !golden.contains_key(*n)) {
        wrong.push(format!(
            "{name}: no golden value (rerun data/make_type_hashes.py)"
        ));
    }
    assert!(
        wrong.is_empty(),
        "{} of {} type hashes differ from rosidl's:\n{}",
        wrong.len(),
        golden.len(),
        wrong.join("\n")
    );
    // The message types (rcl_interfaces' Log and ParameterEvent and action_msgs' status among
    // them), the two services and the action with everything derived from them.
    assert_eq!(golden.len(), 53);
}

#[test]
fn the_graphs_types_are_all_covered() {
    for name in [
        "builtin_interfaces/msg/Time",
        "builtin_interfaces/msg/Duration",
        "std_msgs/msg/Header",
        "std_msgs/msg/String",
        "geometry_msgs/msg/Point",
        "geometry_msgs/msg/Point32",
        "geometry_msgs/msg/Vector3",
        "geometry_msgs/msg/Quaternion",
        "geometry_msgs/msg/Pose",
        "geometry_msgs/msg/Pose2D",
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/Polygon",
        "geometry_msgs/msg/PolygonStamped",
        "geometry_msgs/msg/Transform",
        "geometry_msgs/msg/TransformStamped",
        "sensor_msgs/msg/JointState",
        "tf2_msgs/msg/TFMessage",
        "rosgraph_msgs/msg/Clock",
        "nerfpush_msgs/msg/PushAction",
        "nerfpush_msgs/msg/PushRequest",
        "nerfpush_msgs/msg/PushCommand",
        "nerfpush_msgs/msg/PushResult",
        "nerfpush_msgs/msg/ControllerStatus",
        "nerfpush_msgs/srv/GetSurface",
        "nerfpush_msgs/srv/GetSurface_Request",
        "nerfpush_msgs/srv/GetSurface_Response",
        "nerfpush_msgs/srv/GetSurface_Event",
        "nerfpush_msgs/srv/PredictBatch",
        "nerfpush_msgs/srv/PredictBatch_Event",
        "nerfpush_msgs/action/PushToGoal",
        "nerfpush_msgs/action/PushToGoal_SendGoal",
        "nerfpush_msgs/action/PushToGoal_SendGoal_Request",
        "nerfpush_msgs/action/PushToGoal_GetResult_Response",
        "nerfpush_msgs/action/PushToGoal_FeedbackMessage",
    ] {
        assert!(golden().contains_key(name), "{name} has no golden hash");
        assert!(type_hash(name).is_some(), "{name} has no hash");
    }
    assert_eq!(
        type_hash("geometry_msgs/Pose2D"),
        type_hash("geometry_msgs/msg/Pose2D")
    );
    assert_eq!(type_hash("some_pkg/msg/Unknown"), None);
}

#[test]
fn a_types_own_description_agrees_with_the_table() {
    // TypeInfo::type_hash describes a type from its own text and its dependencies'; the table
    // from every type of the crate. Both must give the same.
    for info in all_types() {
        assert_eq!(
            info.type_hash().unwrap(),
            type_hash(info.name).unwrap(),
            "{}",
            info.name
        );
    }
    assert_eq!(Pose2D::type_hash(), golden()["geometry_msgs/msg/Pose2D"]);
}

#[test]
fn descriptions_list_referenced_types_sorted_by_name() {
    let d = type_description("nerfpush_msgs/msg/PushResult").unwrap();
    let names: Vec<&str> = d
        .referenced_type_descriptions
        .iter()
        .map(|t| t.type_name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "builtin_interfaces/msg/Time",
            "geometry_msgs/msg/Point",
            "geometry_msgs/msg/Pose2D",
            "nerfpush_msgs/msg/PushAction",
            "nerfpush_msgs/msg/PushCommand",
            "std_msgs/msg/Header",
        ]
    );
    let event = type_description("nerfpush_msgs/srv/GetSurface_Event").unwrap();
    let request = &event.type_description.fields[1];
    assert_eq!(
        (
            request.name.as_str(),
            request.field_type.type_id,
            request.field_type.capacity
        ),
        ("request", 97, 1)
    );
}

fn with_definition(info: TypeInfo, definition: &'static str) -> TypeInfo {
    TypeInfo { definition, ..info }
}

#[test]
fn a_changed_field_changes_the_hash() {
    // The check above can fail: one field type, name, order or array bound changed gives a
    // different hash, and each differs from rosidl's value for the real type.
    let real = golden()["geometry_msgs/msg/Pose2D"].clone();
    let info = Pose2D::type_info();
    assert_eq!(
        with_definition(info, "float64 x\nfloat64 y\nfloat64 theta\n")
            .type_hash()
            .unwrap(),
        real
    );
    for changed in [
        "float64 x\nfloat64 y\nfloat32 theta\n",
        "float64 x\nfloat64 y\nfloat64 yaw\n",
        "float64 y\nfloat64 x\nfloat64 theta\n",
        "float64 x\nfloat64 y\nfloat64[1] theta\n",
        "float64 x\nfloat64 y\n",
    ] {
        assert_ne!(
            with_definition(info, changed).type_hash().unwrap(),
            real,
            "{changed:?}"
        );
    }
    // A change deep down reaches the top: PushResult embeds PushCommand, which embeds PushAction.
    let real_cmd = nerfpush_msgs::PushCommand::type_hash();
    let mut text = String::from(nerfpush_msgs::PushCommand::type_info().definition);
    text = text.replace("float64 length_m", "float32 length_m");
    let changed = with_definition(
        nerfpush_msgs::PushCommand::type_info(),
        Box::leak(text.into_boxed_str()),
    );
    assert_ne!(changed.type_hash().unwrap(), real_cmd);
}

#[test]
fn comments_constants_and_defaults_are_not_hashed() {
    // As in rosidl: the description has only the fields, and default values are dropped before hashing.
    let status = ControllerStatus::type_info();
    let fields_only: String = status
        .definition
        .lines()
        .filter(|l| !l.starts_with('#') && !l.contains('='))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(fields_only, status.definition);
    assert_eq!(
        with_definition(status, Box::leak(fields_only.into_boxed_str()))
            .type_hash()
            .unwrap(),
        ControllerStatus::type_hash()
    );
    let q = nerfpush_msgs::Quaternion::type_info();
    assert_eq!(
        with_definition(q, "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n")
            .type_hash()
            .unwrap(),
        golden()["geometry_msgs/msg/Quaternion"]
    );
    let d = q.type_description().unwrap();
    assert_eq!(d.type_description.fields[3].default_value, "1.0");
    assert!(!PushResult::type_hash().is_empty());
}

#[test]
fn an_empty_message_gets_rosidls_placeholder_member() {
    let empty = with_definition(Pose2D::type_info(), "# nothing\n");
    let d = empty.type_description().unwrap();
    assert_eq!(d.type_description.fields.len(), 1);
    assert_eq!(
        d.type_description.fields[0].name,
        "structure_needs_at_least_one_member"
    );
}
