//! Reads a bag directory or a single `.mcap`, tolerating a torn tail: everything before the
//! first unreadable record is available, and [`BagReader::truncated`] says what stopped it.
use super::BagError;
use crate::qos::qos_list_from_yaml;
use mcap::records::Record;
use ros2_client::QosProfile;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub type_name: String,
    /// `ros2msg` text; `None` when the channel has no schema or an empty one.
    pub schema: Option<String>,
    pub message_encoding: String,
    pub offered_qos: Vec<QosProfile>,
    /// The channel's `topic_type_hash` (`RIHS01_…`); empty when the bag has none.
    pub type_hash: String,
    pub message_count: u64,
}

#[derive(Debug, Clone, Copy)]
pub struct BagMessage<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: i64,
    pub publish_time: i64,
    pub data: &'a [u8],
}

struct Stored {
    channel_id: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

pub struct BagReader {
    mcap_path: PathBuf,
    profile: String,
    channels: BTreeMap<u16, ChannelInfo>,
    messages: Vec<Stored>,
    truncated: Option<String>,
    has_summary: bool,
}

/// The `.mcap` of a bag directory: the one metadata.yaml names, else the only/first one there.
fn find_mcap(path: &Path) -> Result<PathBuf, BagError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    if let Ok(text) = std::fs::read_to_string(path.join("metadata.yaml")) {
        if let Ok(v) = serde_yaml::from_str::<serde_yaml::Value>(&text) {
            let first = v["rosbag2_bagfile_information"]["relative_file_paths"][0]
                .as_str()
                .map(|s| path.join(s));
            if let Some(p) = first.filter(|p| p.exists()) {
                return Ok(p);
            }
        }
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    found.sort();
    found.into_iter().next().ok_or_else(|| BagError::NoMcap {
        path: path.to_path_buf(),
    })
}

impl BagReader {
    pub fn open(path: &Path) -> Result<BagReader, BagError> {
        let mcap_path = find_mcap(path)?;
        let data = std::fs::read(&mcap_path).map_err(|source| BagError::Io {
            path: mcap_path.clone(),
            source,
        })?;
        if data.len() < 8 || &data[..8] != mcap::MAGIC {
            return Err(BagError::NotMcap { path: mcap_path });
        }
        let has_summary = matches!(mcap::Summary::read(&data), Ok(Some(_)));
        let mut reader = BagReader {
            mcap_path,
            profile: String::new(),
            channels: BTreeMap::new(),
            messages: Vec::new(),
            truncated: None,
            has_summary,
        };
        let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
        let records = mcap::read::ChunkFlattener::new_with_options(
            &data,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| BagError::Corrupt {
            path: reader.mcap_path.clone(),
            message: e.to_string(),
        })?;
        for record in records {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    reader.truncated = Some(e.to_string());
                    break;
                }
            };
            match record {
                Record::Header(h) => reader.profile = h.profile,
                Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, data.into_owned()));
                }
                Record::Channel(c) => {
                    let schema = schemas.get(&c.schema_id);
                    let offered_qos = c
                        .metadata
                        .get("offered_qos_profiles")
                        .map(|s| qos_list_from_yaml(&serde_yaml::Value::String(s.clone())))
                        .unwrap_or_default();
                    reader.channels.entry(c.id).or_insert(ChannelInfo {
                        id: c.id,
                        topic: c.topic,
                        type_name: schema.map(|s| s.0.clone()).unwrap_or_default(),
                        schema: schema
                            .map(|s| String::from_utf8_lossy(&s.1).to_string())
                            .filter(|s| !s.trim().is_empty()),
                        message_encoding: c.message_encoding,
                        offered_qos,
                        type_hash: c
                            .metadata
                            .get("topic_type_hash")
                            .cloned()
                            .unwrap_or_default(),
                        message_count: 0,
                    });
                }
                Record::Message { header, data } => {
                    let Some(ch) = reader.channels.get_mut(&header.channel_id) else {
                        reader.truncated = Some(format!(
                            "message on channel {} that was never defined",
                            header.channel_id
                        ));
                        break;
                    };
                    ch.message_count += 1;
                    reader.messages.push(Stored {
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    });
                }
                Record::DataEnd(_) => break,
                _ => {}
            }
        }
        if reader.truncated.is_none() && !reader.has_summary {
            reader.truncated = Some("the file ends before its summary and footer".into());
        }
        // rosbag2 reads in log-time order; a stable sort keeps file order for equal times.
        reader.messages.sort_by_key(|m| m.log_time);
        Ok(reader)
    }

    pub fn mcap_path(&self) -> &Path {
        &self.mcap_path
    }

    pub fn profile(&self) -> &str {
        &self.profile
    }

    /// Why reading stopped early (a torn chunk, a missing summary), if it did.
    pub fn truncated(&self) -> Option<&str> {
        self.truncated.as_deref()
    }

    pub fn channels(&self) -> impl Iterator<Item = &ChannelInfo> {
        self.channels.values()
    }

    pub fn channel(&self, id: u16) -> Option<&ChannelInfo> {
        self.channels.get(&id)
    }

    pub fn message_count(&self) -> usize {
        self.messages.len()
    }

    /// Messages in log-time order.
    pub fn messages(&self) -> impl Iterator<Item = BagMessage<'_>> {
        self.messages.iter().map(|m| BagMessage {
            channel_id: m.channel_id,
            sequence: m.sequence,
            log_time: m.log_time as i64,
            publish_time: m.publish_time as i64,
            data: &m.data,
        })
    }

    pub fn start_ns(&self) -> i64 {
        self.messages
            .first()
            .map(|m| m.log_time as i64)
            .unwrap_or(0)
    }

    pub fn end_ns(&self) -> i64 {
        self.messages.last().map(|m| m.log_time as i64).unwrap_or(0)
    }
}
