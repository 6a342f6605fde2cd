//! Tracing set-up: `RUST_LOG` decides, and the DDS crates' chatter defaults to `warn`;
//! `--ros-args --log-level` sets the level (or one logger's) as it does for a ROS 2 node.
use tracing_subscriber::EnvFilter;

// RustDDS warns once per unreachable locator while participants shut down; that one module stays at error.
const DEFAULT_FILTER: &str = "info,rustdds=warn,rustdds::rtps::writer=error,rustdds::network::udp_sender=error,ros2_client=warn,mio=warn";

/// Logs go to stderr, so `--json` output on stdout stays clean.
pub fn init() {
    let ros = crate::ros_args::global();
    let base = std::env::var("RUST_LOG").ok().filter(|s| !s.trim().is_empty() && EnvFilter::try_new(s).is_ok()).unwrap_or_else(|| DEFAULT_FILTER.to_string());
    let filter = EnvFilter::try_new(ros.log_filter(&base)).unwrap_or_else(|_| EnvFilter::new(&base));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
