//! rosbag2-compatible bags: a directory with `metadata.yaml` and `<dir>_0.mcap` in the `ros2`
//! MCAP profile (`ros2msg` schemas, `cdr` messages, `offered_qos_profiles` channel metadata, a
//! `rosbag2` metadata record). A single `.mcap` file of anyone's in that profile reads too.
mod metadata;
mod reader;
mod writer;

pub use metadata::{BagMetadata, TopicInfo};
pub use reader::{BagMessage, BagReader, ChannelInfo};
pub use writer::{BagWriter, FLUSH_INTERVAL};

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{0} already exists (a bag is never written over; choose another -o)")]
    Exists(std::path::PathBuf),
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not an MCAP file (bad magic bytes)")]
    NotMcap { path: std::path::PathBuf },
    #[error("{path}: {message}")]
    Corrupt {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{path}: no .mcap file in this bag directory")]
    NoMcap { path: std::path::PathBuf },
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// Every bag at or under `path`: `path` itself if it is a file (an `.mcap`) or a bag directory
/// (one with `metadata.yaml`), else the bags under its subdirectories, in name order.
pub fn bags_under(path: &std::path::Path) -> Vec<std::path::PathBuf> {
    if path.is_file() || path.join("metadata.yaml").exists() {
        return vec![path.to_path_buf()];
    }
    let mut dirs: Vec<std::path::PathBuf> = std::fs::read_dir(path)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    dirs.retain(|p| p.is_dir());
    dirs.sort();
    dirs.iter().flat_map(|d| bags_under(d)).collect()
}

/// Rebuilds a bag whose recorder died (no summary, or a torn last chunk): every readable message
/// is written into a fresh MCAP with summary, the `rosbag2` record and `metadata.yaml`. Returns
/// the metadata of the rebuilt bag and whether the file had been cut short.
pub fn reindex(dir: &std::path::Path) -> Result<(BagMetadata, bool), BagError> {
    let reader = BagReader::open(dir)?;
    let truncated = reader.truncated().is_some();
    let mcap_path = reader.mcap_path().to_path_buf();
    let tmp = mcap_path.with_extension("mcap.reindex");
    let file_name = mcap_path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut writer = BagWriter::create_file(&tmp, dir, &file_name)?;
    let mut ids = std::collections::HashMap::new();
    for ch in reader.channels() {
        ids.insert(
            ch.id,
            writer.add_channel_with_hash(
                &ch.topic,
                &ch.type_name,
                ch.schema.as_deref(),
                &ch.offered_qos,
                Some(&ch.type_hash),
            )?,
        );
    }
    for m in reader.messages() {
        let id = ids[&m.channel_id];
        writer.write(id, m.log_time, m.publish_time, m.data)?;
    }
    let meta = writer.finish()?;
    std::fs::rename(&tmp, &mcap_path).map_err(|source| BagError::Io {
        path: mcap_path.clone(),
        source,
    })?;
    Ok((meta, truncated))
}
