//! The recorder: subscribes to topics as raw CDR (types and offered QoS from discovery, so types
//! it has never heard of record too) and writes them to a bag as they arrive. A message's log_time
//! is when it arrived: by the system clock, or, with `use_sim_time`, by `/clock` (as
//! `ros2 bag record --use-sim-time`: nothing is recorded before the first `/clock`).
use crate::bag::{BagMetadata, BagWriter};
use crate::node::GraphNode;
use crate::qos::adapted_qos;
use crate::raw::{ros_topic, timestamp_nanos, RawAdapter, RawCdr};
use crate::topics::{ros_topic_name, ros_type_name};
use crate::{Error, Result};
use ros2_client::QosProfile;
use rustdds::no_key::SimpleDataReader;
use rustdds::QosPolicies;
use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Depth of each raw reader's history: generous, so a burst waits in memory rather than drops.
const READER_DEPTH: usize = 100_000;
const SCAN_INTERVAL: Duration = Duration::from_millis(100);

#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    /// ROS topic names; ignored when `all` is set.
    pub topics: Vec<String>,
    pub all: bool,
}

struct Reader {
    topic: String,
    channel: usize,
    reader: SimpleDataReader<RawCdr, RawAdapter>,
}

pub struct Recorder {
    // Fields drop in this order: the readers before the node, whose context is the participant
    // they must tell (after it they log `Cannot remove Reader ... Disconnected`).
    readers: Vec<Reader>,
    subscriber: rustdds::Subscriber,
    node: GraphNode,
    bag: BagWriter,
    recorded: HashSet<String>,
    options: RecordOptions,
    last_scan: Option<Instant>,
    /// Messages that came, with `use_sim_time`, before the first `/clock`.
    before_clock: u64,
}

/// What discovery knows of the writers of one topic.
struct Offered {
    type_name: String,
    qos: Vec<QosProfile>,
}

impl Recorder {
    pub fn new(node: GraphNode, dir: &Path, options: RecordOptions) -> Result<Recorder> {
        if !options.all && options.topics.is_empty() {
            return Err(Error::Invalid(
                "nothing to record: name topics or use -a".to_string(),
            ));
        }
        for t in &options.topics {
            if !t.starts_with('/') {
                return Err(Error::Invalid(format!(
                    "topic {t:?} must be an absolute name (start with /)"
                )));
            }
        }
        let bag = BagWriter::create(dir)?;
        let subscriber = node
            .context
            .domain_participant()
            .create_subscriber(&QosPolicies::from(&QosProfile::subscription_default()))
            .map_err(|e| Error::Dds(format!("creating a subscriber: {e:?}")))?;
        Ok(Recorder {
            node,
            bag,
            subscriber,
            readers: Vec::new(),
            recorded: HashSet::new(),
            options,
            last_scan: None,
            before_clock: 0,
        })
    }

    pub fn node(&self) -> &GraphNode {
        &self.node
    }

    /// Topics recorded so far.
    pub fn topics(&self) -> Vec<String> {
        self.readers.iter().map(|r| r.topic.clone()).collect()
    }

    fn wanted(&self, topic: &str) -> bool {
        !self.recorded.contains(topic)
            && (self.options.all || self.options.topics.iter().any(|t| t == topic))
    }

    fn scan(&mut self) -> Result<()> {
        let mut offered: BTreeMap<String, Offered> = BTreeMap::new();
        for w in self.node.context.domain_participant().discovered_writers() {
            let data = &w.publication_topic_data;
            let Some(topic) = ros_topic_name(&data.topic_name) else {
                continue;
            };
            if !self.wanted(&topic) {
                continue;
            }
            let Some(type_name) = ros_type_name(&data.type_name) else {
                tracing::debug!(
                    "{topic}: DDS type {} is not a ROS type; not recorded",
                    data.type_name
                );
                continue;
            };
            let entry = offered.entry(topic).or_insert(Offered {
                type_name,
                qos: Vec::new(),
            });
            entry.qos.push(QosProfile::from(&data.qos()));
        }
        for (topic, o) in offered {
            self.subscribe(&topic, &o)?;
        }
        Ok(())
    }

    fn subscribe(&mut self, topic: &str, offered: &Offered) -> Result<()> {
        let qos = adapted_qos(&offered.qos, READER_DEPTH);
        let policies = QosPolicies::from(&qos);
        let dds_topic = ros_topic(
            &self.node.context.domain_participant(),
            topic,
            &offered.type_name,
            &policies,
        )?;
        let reader = self
            .subscriber
            .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&dds_topic, Some(policies))
            .map_err(|e| Error::Dds(format!("reader for {topic}: {e:?}")))?;
        // The graph names the recorder as the topic's subscriber, as it does `ros2 bag record`.
        self.node.node.register_reader(reader.guid().into());
        let channel = self
            .bag
            .add_channel(topic, &offered.type_name, None, &offered.qos)?;
        tracing::info!("recording {topic} ({})", offered.type_name);
        self.recorded.insert(topic.to_string());
        self.readers.push(Reader {
            topic: topic.to_string(),
            channel,
            reader,
        });
        Ok(())
    }

    /// Looks for new topics (at most every 100 ms), writes what has arrived. Returns the number
    /// of messages written.
    pub fn spin_once(&mut self) -> Result<usize> {
        if self.last_scan.is_none_or(|t| t.elapsed() >= SCAN_INTERVAL) {
            self.scan()?;
            self.last_scan = Some(Instant::now());
        }
        let mut n = 0;
        // Read once a spin: `ros2 param set /recorder use_sim_time true` may change it.
        let sim_time = self.node.use_sim_time();
        for r in &self.readers {
            r.reader.drain_read_notifications();
            loop {
                match r.reader.try_take_one() {
                    Ok(Some(cc)) => {
                        let received = timestamp_nanos(cc.receive_instant);
                        let log_time = if sim_time {
                            self.node.now().to_nanos()
                        } else {
                            received
                        };
                        if log_time == 0 {
                            self.before_clock += 1;
                            continue;
                        }
                        let publish_time = cc
                            .source_timestamp()
                            .map(timestamp_nanos)
                            .unwrap_or(received);
                        self.bag
                            .write(r.channel, log_time, publish_time, &cc.sample.0)?;
                        n += 1;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(topic = %r.topic, "a sample could not be read: {e:?}");
                        break;
                    }
                }
            }
        }
        self.bag.tick()?;
        Ok(n)
    }

    /// Records until `stop` is set or `max_duration` passes, then closes the bag cleanly.
    pub fn run(mut self, stop: &AtomicBool, max_duration: Option<Duration>) -> Result<BagMetadata> {
        let start = Instant::now();
        while !stop.load(Ordering::Relaxed) && max_duration.is_none_or(|d| start.elapsed() < d) {
            if self.spin_once()? == 0 {
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        self.spin_once()?;
        self.finish()
    }

    pub fn finish(self) -> Result<BagMetadata> {
        if self.before_clock > 0 {
            tracing::info!(
                "{} messages came before the first /clock and were not recorded",
                self.before_clock
            );
        }
        let path = self.bag.path().to_path_buf();
        self.bag
            .finish()
            .map_err(|cause| Error::Closing { path, cause })
    }
}
