//! The graph's topic table (DESIGN.md): names, types and QoS, in one place (services are in
//! [`crate::service`]).
use crate::qos::{default_qos, latched_qos};
use ros2_client::QosProfile;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    pub name: &'static str,
    pub type_name: &'static str,
    pub latched: bool,
}

impl TopicSpec {
    pub fn qos(&self) -> QosProfile {
        if self.latched {
            latched_qos()
        } else {
            default_qos()
        }
    }
}

const fn topic(name: &'static str, type_name: &'static str) -> TopicSpec {
    TopicSpec {
        name,
        type_name,
        latched: false,
    }
}

const fn latched(name: &'static str, type_name: &'static str) -> TopicSpec {
    TopicSpec {
        name,
        type_name,
        latched: true,
    }
}

pub const CLOCK: TopicSpec = topic("/clock", "rosgraph_msgs/msg/Clock");
pub const JOINT_STATES: TopicSpec = topic("/joint_states", "sensor_msgs/msg/JointState");
pub const TF: TopicSpec = topic("/tf", "tf2_msgs/msg/TFMessage");
/// The transforms that never change, sent once: reliable, transient local, keep-last 1, as tf2's
/// StaticTransformBroadcaster offers them (so every static transform goes in the one message).
pub const TF_STATIC: TopicSpec = latched("/tf_static", "tf2_msgs/msg/TFMessage");
pub const OBJECT_POSE: TopicSpec = topic("/object/pose", "geometry_msgs/msg/PoseStamped");
pub const OBJECT_POSE2D: TopicSpec = topic("/object/pose2d", "geometry_msgs/msg/Pose2D");
pub const SURFACE_CONTOUR: TopicSpec =
    latched("/surface/contour", "geometry_msgs/msg/PolygonStamped");
pub const PUSH_REQUEST: TopicSpec = topic("/push/request", "nerfpush_msgs/msg/PushRequest");
pub const PUSH_COMMAND: TopicSpec = topic("/push/command", "nerfpush_msgs/msg/PushCommand");
pub const PUSH_RESULT: TopicSpec = topic("/push/result", "nerfpush_msgs/msg/PushResult");
/// What RViz's 2D Goal Pose tool publishes: frame `world`, the planar yaw is the goal's theta.
pub const GOAL_POSE: TopicSpec = topic("/goal_pose", "geometry_msgs/msg/PoseStamped");
pub const MPPI_STATUS: TopicSpec = topic("/mppi/status", "nerfpush_msgs/msg/ControllerStatus");
pub const ROBOT_DESCRIPTION: TopicSpec = latched("/robot_description", "std_msgs/msg/String");

/// Every topic of the graph.
pub const TOPICS: &[TopicSpec] = &[
    CLOCK,
    JOINT_STATES,
    TF,
    TF_STATIC,
    OBJECT_POSE,
    OBJECT_POSE2D,
    SURFACE_CONTOUR,
    PUSH_REQUEST,
    PUSH_COMMAND,
    PUSH_RESULT,
    GOAL_POSE,
    MPPI_STATUS,
    ROBOT_DESCRIPTION,
];

/// ROS node names.
pub const NODES: &[&str] = &[
    "surface_server",
    "action_sampler",
    "panda_sim",
    "dynamics",
    "mppi",
    "recorder",
];

pub fn lookup(name: &str) -> Option<TopicSpec> {
    TOPICS.iter().copied().find(|t| t.name == name)
}

/// `/x` -> DDS topic `rt/x`.
pub fn dds_topic_name(ros_name: &str) -> String {
    format!(
        "rt{}",
        if ros_name.starts_with('/') {
            ros_name.to_string()
        } else {
            format!("/{ros_name}")
        }
    )
}

/// DDS topic `rt/x` -> `/x`; other DDS topics (services, builtins) are not ROS topics.
pub fn ros_topic_name(dds_name: &str) -> Option<String> {
    dds_name.strip_prefix("rt/").map(|rest| format!("/{rest}"))
}

/// `pkg/msg/T` -> `pkg::msg::dds_::T_`.
pub fn dds_type_name(ros_type: &str) -> String {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        [pkg, name] => format!("{pkg}::msg::dds_::{name}_"),
        _ => ros_type.to_string(),
    }
}

/// `pkg::msg::dds_::T_` -> `pkg/msg/T`.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => Some(format!(
            "{pkg}/{kind}/{}",
            name.strip_suffix('_').unwrap_or(name)
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_names_follow_ros2_conventions() {
        assert_eq!(dds_topic_name("/goal_pose"), "rt/goal_pose");
        assert_eq!(
            ros_topic_name("rt/object/pose2d").as_deref(),
            Some("/object/pose2d")
        );
        assert_eq!(ros_topic_name("rq/dynamics/predictRequest"), None);
        assert_eq!(
            dds_type_name("geometry_msgs/msg/Pose2D"),
            "geometry_msgs::msg::dds_::Pose2D_"
        );
        assert_eq!(
            ros_type_name("nerfpush_msgs::msg::dds_::PushCommand_").as_deref(),
            Some("nerfpush_msgs/msg/PushCommand")
        );
    }

    #[test]
    fn every_table_type_is_a_known_message() {
        for t in TOPICS {
            assert!(
                nerfpush_msgs::lookup(t.type_name).is_some(),
                "{} has unknown type {}",
                t.name,
                t.type_name
            );
        }
        assert!(lookup("/surface/contour").unwrap().latched);
        assert!(lookup("/tf_static").unwrap().latched && !lookup("/tf").unwrap().latched);
    }
}
