//! Writes a bag. Chunks are closed and flushed to disk every [`FLUSH_INTERVAL`], so a recorder
//! killed outright loses at most that much; `reindex` restores the summary of such a bag.
use super::{BagError, BagMetadata, TopicInfo};
use crate::qos::qos_list_string;
use mcap::records::{MessageHeader, Metadata};
use ros2_client::QosProfile;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub const FLUSH_INTERVAL: Duration = Duration::from_millis(500);

struct Channel {
    mcap_id: u16,
    info: TopicInfo,
    sequence: u32,
}

pub struct BagWriter {
    dir: PathBuf,
    path: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<Channel>,
    start_ns: i64,
    end_ns: i64,
    count: u64,
    last_flush: Instant,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl BagWriter {
    /// Creates bag directory `dir` (which must not exist) with `<name>_0.mcap` inside.
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        if dir.exists() {
            return Err(BagError::Exists(dir.to_path_buf()));
        }
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "bag".into());
        let file_name = format!("{name}_0.mcap");
        let writer = Self::create_file(&dir.join(&file_name), dir, &file_name)?;
        writer.write_metadata_yaml()?;
        Ok(writer)
    }

    /// Writes the MCAP at `path`; `file_name` is the name the bag's metadata gives it (reindex
    /// writes a temporary file that is renamed into place).
    pub(crate) fn create_file(
        path: &Path,
        dir: &Path,
        file_name: &str,
    ) -> Result<BagWriter, BagError> {
        let file = File::create(path).map_err(io(path))?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("nerfpush-", env!("CARGO_PKG_VERSION")))
            .compression(None);
        let mcap = options.create(BufWriter::with_capacity(1 << 20, file))?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            path: path.to_path_buf(),
            file_name: file_name.to_string(),
            mcap,
            channels: Vec::new(),
            start_ns: i64::MAX,
            end_ns: i64::MIN,
            count: 0,
            last_flush: Instant::now(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds a topic; `schema` defaults to the full `ros2msg` text of a type nerfpush_msgs knows,
    /// and is empty for others (as rosbag2 does for a type it has no definition of). The type
    /// hash is nerfpush_msgs' `RIHS01_…` for a type it knows, else empty.
    pub fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        schema: Option<&str>,
        offered_qos: &[QosProfile],
    ) -> Result<usize, BagError> {
        self.add_channel_with_hash(topic, type_name, schema, offered_qos, None)
    }

    /// [`add_channel`](Self::add_channel) with the topic's type hash given (reindex keeps the one
    /// a bag has); `None` or an empty one falls back to nerfpush_msgs' hash for the type.
    pub fn add_channel_with_hash(
        &mut self,
        topic: &str,
        type_name: &str,
        schema: Option<&str>,
        offered_qos: &[QosProfile],
        type_hash: Option<&str>,
    ) -> Result<usize, BagError> {
        let text = match schema {
            Some(s) => s.to_string(),
            None => nerfpush_msgs::lookup(type_name)
                .map(|t| nerfpush_msgs::schema::schema_text(&t))
                .unwrap_or_default(),
        };
        let hash = match type_hash.filter(|h| !h.is_empty()) {
            Some(h) => h.to_string(),
            None => nerfpush_msgs::type_hash::type_hash(type_name)
                .unwrap_or_default()
                .to_string(),
        };
        let schema_id = self
            .mcap
            .add_schema(type_name, "ros2msg", text.as_bytes())?;
        // The channel metadata rosbag2's MCAP storage writes (Jazzy): QoS and type hash.
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            qos_list_string(offered_qos),
        );
        meta.insert("topic_type_hash".to_string(), hash.clone());
        let mcap_id = self.mcap.add_channel(schema_id, topic, "cdr", &meta)?;
        self.channels.push(Channel {
            mcap_id,
            info: TopicInfo {
                name: topic.into(),
                type_name: type_name.into(),
                offered_qos: offered_qos.to_vec(),
                type_description_hash: hash,
                message_count: 0,
            },
            sequence: 0,
        });
        Ok(self.channels.len() - 1)
    }

    /// Writes one CDR payload (encapsulation header included). Times in ns since the epoch.
    pub fn write(
        &mut self,
        channel: usize,
        log_time: i64,
        publish_time: i64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let ch = &mut self.channels[channel];
        ch.sequence = ch.sequence.wrapping_add(1);
        ch.info.message_count += 1;
        let header = MessageHeader {
            channel_id: ch.mcap_id,
            sequence: ch.sequence,
            log_time: log_time.max(0) as u64,
            publish_time: publish_time.max(0) as u64,
        };
        self.mcap.write_to_known_channel(&header, data)?;
        self.count += 1;
        self.start_ns = self.start_ns.min(log_time);
        self.end_ns = self.end_ns.max(log_time);
        self.tick()
    }

    /// Flushes if the last flush is [`FLUSH_INTERVAL`] old; call it while idle too.
    pub fn tick(&mut self) -> Result<(), BagError> {
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the open chunk and pushes it to the file.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.mcap.flush()?;
        self.last_flush = Instant::now();
        Ok(())
    }

    pub fn message_count(&self) -> u64 {
        self.count
    }

    pub fn metadata(&self) -> BagMetadata {
        BagMetadata {
            file_name: self.file_name.clone(),
            start_ns: if self.count == 0 { 0 } else { self.start_ns },
            end_ns: if self.count == 0 { 0 } else { self.end_ns },
            message_count: self.count,
            topics: self.channels.iter().map(|c| c.info.clone()).collect(),
        }
    }

    fn write_metadata_yaml(&self) -> Result<(), BagError> {
        let path = self.dir.join("metadata.yaml");
        std::fs::write(&path, self.metadata().yaml_file()).map_err(io(&path))
    }

    /// Writes the `rosbag2` record and the summary, then `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagMetadata, BagError> {
        let meta = self.metadata();
        let mut record = BTreeMap::new();
        record.insert("serialized_metadata".to_string(), meta.serialized());
        self.mcap.write_metadata(&Metadata {
            name: "rosbag2".into(),
            metadata: record,
        })?;
        self.mcap.finish()?;
        self.write_metadata_yaml()?;
        Ok(meta)
    }
}
