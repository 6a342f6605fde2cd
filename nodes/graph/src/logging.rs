//! Tracing set-up: `RUST_LOG` decides, and the DDS crates' chatter defaults to `warn`.
use tracing_subscriber::EnvFilter;

// RustDDS warns once per unreachable locator while participants shut down; that one module stays at error.
const DEFAULT_FILTER: &str = "info,rustdds=warn,rustdds::rtps::writer=error,rustdds::network::udp_sender=error,ros2_client=warn,mio=warn";

/// Logs go to stderr, so `--json` output on stdout stays clean.
pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
