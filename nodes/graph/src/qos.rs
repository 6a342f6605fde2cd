//! QoS in the forms the graph needs: ros2-client profiles for endpoints, and the rosbag2 YAML
//! (`offered_qos_profiles`) that bags carry in `metadata.yaml` and in MCAP channel metadata.
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};
use ros2_client::QosProfile;
use serde_yaml::{Mapping, Value};
use std::time::Duration;

/// rosbag2's encoding of an infinite duration (RMW_DURATION_INFINITE).
const INFINITE_SEC: i64 = 9_223_372_036;
const INFINITE_NSEC: i64 = 854_775_807;

/// rclpy's default: reliable, volatile, keep-last 10.
pub fn default_qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 10 })
}

/// Latched data (a contour, the robot description): reliable, transient local, keep-last 1.
pub fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

fn duration_value(d: Option<Duration>) -> Value {
    let (sec, nsec) = match d {
        None => (INFINITE_SEC, INFINITE_NSEC),
        Some(d) => (d.as_secs() as i64, d.subsec_nanos() as i64),
    };
    let mut m = Mapping::new();
    m.insert("sec".into(), sec.into());
    m.insert("nsec".into(), nsec.into());
    Value::Mapping(m)
}

/// One profile as rosbag2 (Jazzy, metadata version 9) writes it.
pub fn qos_to_yaml(q: &QosProfile) -> Value {
    let mut m = Mapping::new();
    let (history, depth) = match q.history {
        History::KeepLast { depth } => ("keep_last", depth as u64),
        History::KeepAll => ("keep_all", 0),
    };
    m.insert("history".into(), history.into());
    m.insert("depth".into(), depth.into());
    let reliability = match q.reliability {
        Reliability::BestEffort => "best_effort",
        Reliability::Reliable { .. } => "reliable",
    };
    m.insert("reliability".into(), reliability.into());
    let durability = match q.durability {
        Durability::Volatile => "volatile",
        Durability::TransientLocal => "transient_local",
    };
    m.insert("durability".into(), durability.into());
    m.insert("deadline".into(), duration_value(q.deadline));
    m.insert("lifespan".into(), duration_value(q.lifespan));
    let liveliness = match q.liveliness {
        Liveliness::Automatic => "automatic",
        Liveliness::ManualByTopic => "manual_by_topic",
    };
    m.insert("liveliness".into(), liveliness.into());
    m.insert(
        "liveliness_lease_duration".into(),
        duration_value(q.liveliness_lease),
    );
    m.insert("avoid_ros_namespace_conventions".into(), false.into());
    Value::Mapping(m)
}

/// The YAML list string that goes into MCAP channel metadata.
pub fn qos_list_string(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        return "[]".into();
    }
    let list = Value::Sequence(profiles.iter().map(qos_to_yaml).collect());
    serde_yaml::to_string(&list).expect("QoS YAML serializes")
}

fn parse_duration(v: Option<&Value>) -> Option<Duration> {
    let v = v?;
    let sec = v.get("sec").and_then(Value::as_i64).unwrap_or(0);
    let nsec = v.get("nsec").and_then(Value::as_i64).unwrap_or(0);
    // 0/0 is "system default" in older bags; both it and the infinite marker mean no limit.
    if (sec == 0 && nsec == 0) || !(0..INFINITE_SEC).contains(&sec) {
        None
    } else {
        Some(Duration::new(sec as u64, nsec.clamp(0, 999_999_999) as u32))
    }
}

/// Reads one profile written as strings (Jazzy) or as rmw enum integers (Humble, Iron).
pub fn qos_from_yaml(v: &Value) -> QosProfile {
    let word = |k: &str| -> String {
        match v.get(k) {
            Some(Value::String(s)) => s.to_ascii_lowercase(),
            Some(Value::Number(n)) => n.to_string(),
            _ => String::new(),
        }
    };
    let depth = v.get("depth").and_then(Value::as_u64).unwrap_or(10) as usize;
    let history = match word("history").as_str() {
        "keep_all" | "2" => History::KeepAll,
        _ => History::KeepLast {
            depth: depth.max(1),
        },
    };
    let reliability = match word("reliability").as_str() {
        "best_effort" | "2" => Reliability::BestEffort,
        _ => Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        },
    };
    let durability = match word("durability").as_str() {
        "transient_local" | "1" => Durability::TransientLocal,
        _ => Durability::Volatile,
    };
    let liveliness = match word("liveliness").as_str() {
        "manual_by_topic" | "3" => Liveliness::ManualByTopic,
        _ => Liveliness::Automatic,
    };
    QosProfile {
        reliability,
        durability,
        history,
        deadline: parse_duration(v.get("deadline")),
        lifespan: parse_duration(v.get("lifespan")),
        liveliness,
        liveliness_lease: parse_duration(v.get("liveliness_lease_duration")),
    }
}

/// Parses the `offered_qos_profiles` of a channel or topic: a YAML list, or a string holding one.
pub fn qos_list_from_yaml(v: &Value) -> Vec<QosProfile> {
    match v {
        Value::String(s) => serde_yaml::from_str::<Value>(s)
            .map(|inner| qos_list_from_yaml(&inner))
            .unwrap_or_default(),
        Value::Sequence(items) => items.iter().map(qos_from_yaml).collect(),
        _ => Vec::new(),
    }
}

/// The QoS a recorder or player should use for a topic offered with `offered`: reliable and
/// transient-local only when every publisher offers it (what rosbag2 does), keep-last deep enough
/// for bursts.
pub fn adapted_qos(offered: &[QosProfile], depth: usize) -> QosProfile {
    let reliable = !offered.is_empty()
        && offered
            .iter()
            .all(|q| matches!(q.reliability, Reliability::Reliable { .. }));
    let latched = !offered.is_empty()
        && offered
            .iter()
            .all(|q| q.durability == Durability::TransientLocal);
    QosProfile {
        reliability: if reliable {
            Reliability::Reliable {
                when_full: WhenFull::DEFAULT,
            }
        } else {
            Reliability::BestEffort
        },
        durability: if latched {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth },
        ..QosProfile::publisher_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_round_trip_keeps_the_policies() {
        for q in [
            default_qos(),
            latched_qos(),
            QosProfile::subscription_default(),
        ] {
            let text = qos_list_string(std::slice::from_ref(&q));
            let back = qos_list_from_yaml(&Value::String(text.clone()));
            assert_eq!(back.len(), 1, "{text}");
            assert_eq!(back[0].reliability, q.reliability);
            assert_eq!(back[0].durability, q.durability);
            assert_eq!(back[0].history, q.history);
            assert_eq!(back[0].deadline, None);
        }
    }

    #[test]
    fn humble_integer_profiles_parse() {
        let humble = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false\n";
        let q = &qos_list_from_yaml(&Value::String(humble.into()))[0];
        assert!(matches!(q.reliability, Reliability::Reliable { .. }));
        assert_eq!(q.durability, Durability::TransientLocal);
    }

    #[test]
    fn adapted_qos_is_best_effort_if_any_publisher_is() {
        let be = QosProfile::subscription_default();
        assert_eq!(
            adapted_qos(&[default_qos(), be], 100).reliability,
            Reliability::BestEffort
        );
        assert!(matches!(
            adapted_qos(&[default_qos()], 100).reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(
            adapted_qos(&[latched_qos()], 100).durability,
            Durability::TransientLocal
        );
    }
}
