//! graph's error type: what fails in the runtime (DDS endpoints, names and types, calls that get
//! no answer, config files, bags, the process's ROS arguments and environment).
use crate::bag::BagError;
use crate::context::ContextError;
use crate::domains::LeaseError;
use crate::ros_args::RosArgsError;
use std::path::PathBuf;

/// Everything that can fail in graph.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A ros2-client/rustdds call failed; the text holds what was done and its Debug value.
    #[error("{0}")]
    Dds(String),
    /// A bad name, type, setting or argument, or an answer that breaks its protocol.
    #[error("{0}")]
    Invalid(String),
    /// A service, action or server that did not answer in time.
    #[error("{0}")]
    Timeout(String),
    /// An operating system call that is not about a file failed (a poll, a thread, a signal).
    #[error("{what}: {cause}")]
    System { what: String, cause: std::io::Error },
    /// Reading or writing a file failed.
    #[error("{what} {}: {cause}", path.display())]
    Io {
        what: String,
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A config file that does not parse as the config it should be.
    #[error("in config {}: {cause}", path.display())]
    Parse {
        path: PathBuf,
        cause: serde_yaml::Error,
    },
    /// Config text that does not parse as the config it should be.
    #[error(transparent)]
    Yaml(serde_yaml::Error),
    /// A value that does not encode as JSON.
    #[error(transparent)]
    Json(serde_json::Error),
    /// JSON that does not decode as the message type it should be.
    #[error("the JSON is not a {type_name}: {cause}")]
    Decode {
        type_name: &'static str,
        cause: serde_json::Error,
    },
    /// A bag that could not be closed cleanly.
    #[error("closing {}: {cause}", path.display())]
    Closing { path: PathBuf, cause: BagError },
    /// Reading or writing a bag failed.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The process's ROS arguments are bad.
    #[error(transparent)]
    RosArgs(#[from] RosArgsError),
    /// The DDS settings of the environment are bad, or the participant could not be made.
    #[error(transparent)]
    Context(#[from] ContextError),
    /// No domain id could be leased.
    #[error(transparent)]
    Lease(#[from] LeaseError),
    /// A raw CDR payload that cannot be written.
    #[error(transparent)]
    Raw(#[from] RawError),
}

/// `Result` with graph's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A raw CDR payload that rustdds cannot write (see [`crate::raw`]).
#[derive(Debug, thiserror::Error)]
pub enum RawError {
    /// The payload is shorter than the 4-byte encapsulation header.
    #[error("payload of {0} bytes has no CDR encapsulation header")]
    NoHeader(usize),
}

/// The `map_err` of an operating system call that failed while doing `what`.
pub(crate) fn system(what: &str) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::System {
        what: what.to_string(),
        cause,
    }
}
