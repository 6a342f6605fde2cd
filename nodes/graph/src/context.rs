//! The DDS context every nerfpush process uses: domain from `ROS_DOMAIN_ID`, localhost-only
//! discovery unless `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` (or `ROS_LOCALHOST_ONLY=0`) widens it.
use ros2_client::Context;
use rustdds::DomainParticipantBuilder;
use std::net::{IpAddr, Ipv4Addr};

/// How far discovery reaches, as ROS 2 Jazzy's `ROS_AUTOMATIC_DISCOVERY_RANGE`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Loopback only (our default, and ROS's `LOCALHOST`).
    Localhost,
    /// Every interface the host has.
    Subnet,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsSettings {
    pub domain_id: u16,
    pub range: DiscoveryRange,
}

#[derive(Debug, thiserror::Error)]
pub enum ContextError {
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id (an integer 0..=232)")]
    BadDomainId(String),
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE={0:?} is not one of LOCALHOST, SUBNET, OFF, SYSTEM_DEFAULT"
    )]
    BadRange(String),
    #[error("creating the DDS participant failed: {0}")]
    Dds(String),
}

impl DdsSettings {
    /// Reads the settings from the process environment.
    pub fn from_env() -> Result<DdsSettings, ContextError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Reads the settings through `get` (testable without touching the environment).
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> Result<DdsSettings, ContextError> {
        let domain_id = match get("ROS_DOMAIN_ID").filter(|s| !s.trim().is_empty()) {
            None => 0,
            Some(s) => match s.trim().parse::<u16>() {
                Ok(d) if d <= 232 => d,
                _ => return Err(ContextError::BadDomainId(s)),
            },
        };
        let range =
            match get("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|s| s.trim().to_ascii_uppercase()) {
                Some(s) if s == "SUBNET" || s == "SYSTEM_DEFAULT" => DiscoveryRange::Subnet,
                // OFF would mean no peers at all; loopback is the closest we can do and is never wider.
                Some(s) if s == "LOCALHOST" || s == "OFF" => DiscoveryRange::Localhost,
                Some(s) if !s.is_empty() => return Err(ContextError::BadRange(s)),
                _ => match get("ROS_LOCALHOST_ONLY").map(|s| s.trim().to_string()) {
                    Some(s) if s == "0" => DiscoveryRange::Subnet,
                    _ => DiscoveryRange::Localhost,
                },
            };
        Ok(DdsSettings { domain_id, range })
    }

    /// Builds a ros2-client context with these settings.
    pub fn context(&self) -> Result<Context, ContextError> {
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        if self.range == DiscoveryRange::Localhost {
            builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let participant = builder
            .build()
            .map_err(|e| ContextError::Dds(format!("{e:?}")))?;
        Context::from_domain_participant(participant)
            .map_err(|e| ContextError::Dds(format!("{e:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn settings(vars: &[(&str, &str)]) -> Result<DdsSettings, ContextError> {
        let m: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        DdsSettings::from_lookup(|k| m.get(k).cloned())
    }

    #[test]
    fn defaults_to_domain_zero_localhost() {
        assert_eq!(
            settings(&[]).unwrap(),
            DdsSettings {
                domain_id: 0,
                range: DiscoveryRange::Localhost
            }
        );
    }

    #[test]
    fn domain_id_is_honoured_and_checked() {
        assert_eq!(settings(&[("ROS_DOMAIN_ID", "42")]).unwrap().domain_id, 42);
        assert!(matches!(
            settings(&[("ROS_DOMAIN_ID", "233")]),
            Err(ContextError::BadDomainId(_))
        ));
        assert!(matches!(
            settings(&[("ROS_DOMAIN_ID", "abc")]),
            Err(ContextError::BadDomainId(_))
        ));
    }

    #[test]
    fn only_an_explicit_setting_widens_discovery() {
        use DiscoveryRange::*;
        assert_eq!(
            settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")])
                .unwrap()
                .range,
            Subnet
        );
        assert_eq!(
            settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost")])
                .unwrap()
                .range,
            Localhost
        );
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "0")]).unwrap().range,
            Subnet
        );
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap().range,
            Localhost
        );
        // The range variable wins over the deprecated one.
        assert_eq!(
            settings(&[
                ("ROS_LOCALHOST_ONLY", "0"),
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            ])
            .unwrap()
            .range,
            Localhost
        );
        assert!(matches!(
            settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "EVERYWHERE")]),
            Err(ContextError::BadRange(_))
        ));
    }
}
