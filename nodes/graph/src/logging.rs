//! Tracing set-up: `RUST_LOG` decides, and the DDS crates' chatter defaults to `warn`;
//! `--ros-args --log-level` sets the level (or one logger's) as it does for a ROS 2 node. Events go
//! to stderr and, as `rcl_interfaces/msg/Log`, to `/rosout` of the process's nodes.
use ros2_client::builtin_interfaces::Time;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::Log;
use std::cell::Cell;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::EnvFilter;

// RustDDS warns once per unreachable locator while participants shut down; that one module stays at error.
const DEFAULT_FILTER: &str = "info,rustdds=warn,rustdds::rtps::writer=error,rustdds::network::udp_sender=error,ros2_client=warn,mio=warn";

/// Logs go to stderr, so `--json` output on stdout stays clean.
pub fn init() {
    let ros = crate::ros_args::global();
    let base = std::env::var("RUST_LOG")
        .ok()
        .filter(|s| !s.trim().is_empty() && EnvFilter::try_new(s).is_ok())
        .unwrap_or_else(|| DEFAULT_FILTER.to_string());
    let filter =
        EnvFilter::try_new(ros.log_filter(&base)).unwrap_or_else(|_| EnvFilter::new(&base));
    // Colours only on a terminal, as rcutils does by default.
    let stderr = ros.stdout_logs().then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::stderr().is_terminal())
    });
    let subscriber = tracing_subscriber::registry()
        .with(filter)
        .with(stderr)
        .with(RosoutLayer);
    if tracing::subscriber::set_global_default(subscriber).is_ok() {
        // The DDS crates log through `log`; their records become tracing events here.
        let _ = log::set_boxed_logger(Box::new(QuietLog(tracing_log::LogTracer::new())));
        log::set_max_level(tracing_log::AsLog::as_log(
            &tracing::level_filters::LevelFilter::current(),
        ));
    }
}

/// Whether a DDS crate's ERROR record is not one: each case and why it is harmless.
fn harmless(record: &log::Record<'_>) -> bool {
    if record.level() != log::Level::Error {
        return false;
    }
    let text = || record.args().to_string();
    match record.target() {
        // RustDDS leaves, as it drops each multicast socket, the group on INADDR_ANY, whether or
        // not joining it had worked (on an interface without multicast, as loopback in a network
        // namespace, it had not): the kernel answers ENODEV. Closing the socket, next, ends any
        // membership it had.
        "rustdds::network::udp_listener" => text().starts_with("leave_multicast_group: "),
        // A dropped reader or writer tells the participant's event loop through a 4-slot channel
        // it waits 20 ms on; when many go at once (a node's endpoints as it ends) and the loop is
        // slow to run, the rest are not told. Each stays known to the loop, idle, until the
        // participant goes, which announces them all gone.
        "rustdds::dds::pubsub" => {
            let t = text();
            t.starts_with("Cannot remove ") && t.ends_with("TrySendError::Full(..)")
        }
        _ => false,
    }
}

/// The `log` crate's records into tracing, as tracing-subscriber's `init` would route them, with
/// the [`harmless`] ERROR records at DEBUG.
struct QuietLog(tracing_log::LogTracer);

impl log::Log for QuietLog {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        self.0.enabled(metadata)
    }

    fn log(&self, record: &log::Record<'_>) {
        if harmless(record) {
            let debug = log::Record::builder()
                .args(*record.args())
                .level(log::Level::Debug)
                .target(record.target())
                .module_path(record.module_path())
                .file(record.file())
                .line(record.line())
                .build();
            self.0.log(&debug);
        } else {
            self.0.log(record);
        }
    }

    fn flush(&self) {
        self.0.flush();
    }
}

/// An event's message and fields as one line: `message k=v ...`.
#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(
                self.0,
                "{}{value:?}",
                if self.0.is_empty() { "" } else { " " }
            );
        } else if !field.name().starts_with("log.") {
            let _ = write!(
                self.0,
                "{}{}={value:?}",
                if self.0.is_empty() { "" } else { " " },
                field.name()
            );
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.record_debug(field, &format_args!("{value}"));
        } else if !field.name().starts_with("log.") {
            let _ = write!(
                self.0,
                "{}{}={value}",
                if self.0.is_empty() { "" } else { " " },
                field.name()
            );
        }
    }
}

struct Sink {
    id: u64,
    handle: NodeLoggingHandle,
    logger: String,
}

static SINKS: Mutex<Vec<Sink>> = Mutex::new(Vec::new());
static NEXT_SINK: AtomicU64 = AtomicU64::new(0);

/// While held, the process's log events also go to a node's `/rosout` writer.
pub(crate) struct RosoutSink(u64);

impl Drop for RosoutSink {
    fn drop(&mut self) {
        if let Ok(mut sinks) = SINKS.lock() {
            sinks.retain(|s| s.id != self.0);
        }
    }
}

/// Publishes the process's log events on `/rosout` through `handle`, as logger `logger` (ROS's
/// form: the node's namespace and name with dots, `w1.sim2`).
pub(crate) fn rosout_sink(handle: NodeLoggingHandle, logger: String) -> RosoutSink {
    let id = NEXT_SINK.fetch_add(1, Ordering::Relaxed);
    SINKS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Sink { id, handle, logger });
    RosoutSink(id)
}

/// The middleware's own logs stay off `/rosout`, as rmw's do in ROS 2 (and publishing them could
/// log again from inside the writer).
fn middleware(target: &str) -> bool {
    ["rustdds", "ros2_client", "mio", "cdr_encoding"]
        .iter()
        .any(|m| target == *m || target.starts_with(&format!("{m}::")))
}

thread_local! {
    static PUBLISHING: Cell<bool> = const { Cell::new(false) };
}

struct RosoutLayer;

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        // A `log` record's event names its own target, file and line in fields.
        let normalized = tracing_log::NormalizeEvent::normalized_metadata(event);
        let meta = normalized.as_ref().unwrap_or_else(|| event.metadata());
        if middleware(meta.target()) || PUBLISHING.with(Cell::get) {
            return;
        }
        let Ok(sinks) = SINKS.try_lock() else { return };
        if sinks.is_empty() {
            return;
        }
        PUBLISHING.with(|p| p.set(true));
        let mut text = Message::default();
        event.record(&mut text);
        let level = match *meta.level() {
            Level::ERROR => Log::ERROR,
            Level::WARN => Log::WARN,
            Level::INFO => Log::INFO,
            _ => Log::DEBUG,
        };
        for s in sinks.iter() {
            if let Some(writer) = &*s.handle.rosout_writer() {
                let _ = writer.publish(Log {
                    // rcl stamps logs with the system clock, sim time or not.
                    stamp: Time::now(),
                    level,
                    name: s.logger.clone(),
                    msg: text.0.clone(),
                    file: meta.file().unwrap_or_default().to_string(),
                    function: meta.module_path().unwrap_or(meta.target()).to_string(),
                    line: meta.line().unwrap_or(0),
                });
            }
        }
        PUBLISHING.with(|p| p.set(false));
    }
}

/// ROS's logger name for node `name` in namespace `ns`: `/w1` and `sim2` give `w1.sim2`.
pub fn logger_name(ns: &str, name: &str) -> String {
    ns.split('/')
        .filter(|t| !t.is_empty())
        .chain([name])
        .collect::<Vec<_>>()
        .join(".")
}

#[cfg(test)]
mod tests {
    #[test]
    fn logger_names_are_dotted() {
        assert_eq!(super::logger_name("/", "panda_sim"), "panda_sim");
        assert_eq!(super::logger_name("/w1/a", "sim2"), "w1.a.sim2");
    }

    #[test]
    fn only_the_known_harmless_dds_errors_are_quieted() {
        use log::Level::{Error, Warn};
        let harmless = |target: &str, level, msg: &str| {
            super::harmless(
                &log::Record::builder()
                    .args(format_args!("{msg}"))
                    .level(level)
                    .target(target)
                    .build(),
            )
        };
        assert!(harmless("rustdds::network::udp_listener", Error, "leave_multicast_group: Os { code: 19, kind: Uncategorized, message: \"No such device\" }"));
        assert!(harmless(
            "rustdds::dds::pubsub",
            Error,
            "Cannot remove Writer GUID {0112a5a2 EntityId {[0, 0, 19]}} : TrySendError::Full(..)"
        ));
        // Fixed where they came from, so still errors: a reader dropped after its participant,
        // and a topic with two types.
        assert!(!harmless(
            "rustdds::dds::pubsub",
            Error,
            "Cannot remove Reader GUID {0112d236} : TrySendError::Disconnected(..)"
        ));
        assert!(!harmless(
            "rustdds::discovery::discovery_db",
            Error,
            "Inconsistent topic update from GUID {..}: type was: \"a\" new type: \"b\""
        ));
        assert!(!harmless(
            "rustdds::network::udp_listener",
            Error,
            "something else"
        ));
        assert!(!harmless(
            "rustdds::network::udp_listener",
            Warn,
            "leave_multicast_group: x"
        ));
    }
}
