//! The runtime every nerfpush node stands on: the DDS context (localhost by default), the
//! topic/QoS table, typed publish/subscribe, sim time, config loading, tracing, parameters,
//! services and actions, a wait set and spin loop that wake on input, the topic tools
//! (`tools`), and rosbag2 MCAP bags with the recorder and player built on them.
pub mod action;
pub mod bag;
pub mod config;
pub mod context;
pub mod domains;
mod error;
pub mod logging;
pub mod node;
pub mod parameters;
pub mod play;
pub mod process;
pub mod qos;
pub mod raw;
pub mod record;
pub mod ros_args;
pub mod service;
pub mod tools;
pub mod topics;
pub mod wait;

pub use context::{DdsSettings, DiscoveryRange};
pub use domains::DomainLease;
pub use error::{Error, Result};
pub use node::{GraphNode, NodeConfig, TypedSubscription};
pub use parameters::{Changes, Parameters, Range};
pub use wait::{spin, Next, WaitSet};
