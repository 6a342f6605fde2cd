//! `metadata.yaml` / the `rosbag2` record: rosbag2 Jazzy's BagMetadata, version 9.
use crate::qos::qos_to_yaml;
use ros2_client::QosProfile;
use serde_yaml::{Mapping, Value};

#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub offered_qos: Vec<QosProfile>,
    /// `RIHS01_…` (REP 2011) of the topic's type, as rosbag2 records it; empty when unknown.
    pub type_description_hash: String,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BagMetadata {
    pub file_name: String,
    pub start_ns: i64,
    pub end_ns: i64,
    pub message_count: u64,
    pub topics: Vec<TopicInfo>,
}

fn map(entries: Vec<(&str, Value)>) -> Value {
    let mut m = Mapping::new();
    for (k, v) in entries {
        m.insert(Value::String(k.to_string()), v);
    }
    Value::Mapping(m)
}

impl BagMetadata {
    pub fn duration_ns(&self) -> i64 {
        (self.end_ns - self.start_ns).max(0)
    }

    /// The `rosbag2_bagfile_information` mapping.
    pub fn to_value(&self) -> Value {
        let ns = |v: i64| map(vec![("nanoseconds", v.into())]);
        let since = |v: i64| map(vec![("nanoseconds_since_epoch", v.into())]);
        let start = if self.message_count == 0 {
            0
        } else {
            self.start_ns
        };
        let topics = self
            .topics
            .iter()
            .map(|t| {
                map(vec![
                    (
                        "topic_metadata",
                        map(vec![
                            ("name", t.name.clone().into()),
                            ("type", t.type_name.clone().into()),
                            ("serialization_format", "cdr".into()),
                            (
                                "offered_qos_profiles",
                                Value::Sequence(t.offered_qos.iter().map(qos_to_yaml).collect()),
                            ),
                            (
                                "type_description_hash",
                                t.type_description_hash.clone().into(),
                            ),
                        ]),
                    ),
                    ("message_count", t.message_count.into()),
                ])
            })
            .collect();
        map(vec![
            ("version", 9.into()),
            ("storage_identifier", "mcap".into()),
            ("duration", ns(self.duration_ns())),
            ("starting_time", since(start)),
            ("message_count", self.message_count.into()),
            ("topics_with_message_count", Value::Sequence(topics)),
            ("compression_format", "".into()),
            ("compression_mode", "".into()),
            (
                "relative_file_paths",
                Value::Sequence(vec![self.file_name.clone().into()]),
            ),
            (
                "files",
                Value::Sequence(vec![map(vec![
                    ("path", self.file_name.clone().into()),
                    ("starting_time", since(start)),
                    ("duration", ns(self.duration_ns())),
                    ("message_count", self.message_count.into()),
                ])]),
            ),
            ("custom_data", Value::Null),
            ("ros_distro", "jazzy".into()),
        ])
    }

    /// `serialized_metadata` of the MCAP `rosbag2` record.
    pub fn serialized(&self) -> String {
        serde_yaml::to_string(&self.to_value()).expect("metadata serializes")
    }

    /// The text of `metadata.yaml`.
    pub fn yaml_file(&self) -> String {
        serde_yaml::to_string(&map(vec![("rosbag2_bagfile_information", self.to_value())]))
            .expect("metadata serializes")
    }
}
