//! The player: republishes a bag's messages as raw CDR under their recorded type names and QoS,
//! with the recorded timing (scaled by a rate), optionally publishing `/clock` from bag time. It
//! starts once discovery has settled and each writer has matched the readers already in the graph,
//! so a subscriber that was waiting gets the bag from its first message.
use crate::bag::{BagReader, ChannelInfo};
use crate::node::GraphNode;
use crate::qos::default_qos;
use crate::raw::{ros_topic, RawAdapter, RawCdr};
use crate::topics::CLOCK;
use crate::{Error, Result};
use nerfpush_msgs::{Clock, Time};
use rustdds::dds::statusevents::DataWriterStatus;
use rustdds::no_key::DataWriter;
use rustdds::{QosPolicies, RTPSEntity, StatusEvented, GUID};
use std::collections::{BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct PlayOptions {
    pub rate: f64,
    /// Only these topics; all when empty.
    pub topics: Vec<String>,
    pub looped: bool,
    /// Publish `/clock` at this rate (Hz) from bag time.
    pub clock_hz: Option<f64>,
    /// Wait this long more, after discovery has settled, before the first message.
    pub delay: Duration,
    /// Wait at most this long for discovery to settle and the readers it finds to be matched.
    pub match_timeout: Duration,
}

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions {
            rate: 1.0,
            topics: Vec::new(),
            looped: false,
            clock_hz: None,
            delay: Duration::ZERO,
            match_timeout: Duration::from_secs(5),
        }
    }
}

/// Discovery has settled once nothing new has come for this long.
const DISCOVERY_QUIET: Duration = Duration::from_millis(1500);

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PlayStats {
    pub published: u64,
    pub skipped: u64,
}

enum Writer {
    Little(DataWriter<RawCdr, RawAdapter<false>>),
    Big(DataWriter<RawCdr, RawAdapter<true>>),
}

impl Writer {
    fn write(&self, data: &[u8]) -> Result<()> {
        let r = match self {
            Writer::Little(w) => w
                .write(RawCdr(data.to_vec()), None)
                .map_err(|e| format!("{e:?}")),
            Writer::Big(w) => w
                .write(RawCdr(data.to_vec()), None)
                .map_err(|e| format!("{e:?}")),
        };
        r.map_err(Error::Dds)
    }

    fn guid(&self) -> GUID {
        match self {
            Writer::Little(w) => w.guid(),
            Writer::Big(w) => w.guid(),
        }
    }

    /// The readers matched since the last call, into `matched` (and out of it, the ones lost).
    /// Whether anything changed.
    fn update_matches(&self, matched: &mut BTreeSet<GUID>) -> bool {
        let mut changed = false;
        loop {
            let status = match self {
                Writer::Little(w) => w.try_recv_status(),
                Writer::Big(w) => w.try_recv_status(),
            };
            match status {
                Some(DataWriterStatus::PublicationMatched {
                    current, reader, ..
                }) => {
                    changed = true;
                    if current.count_change() > 0 {
                        matched.insert(reader);
                    } else {
                        matched.remove(&reader);
                    }
                }
                Some(_) => {}
                None => return changed,
            }
        }
    }

    /// Block until reliable readers have acknowledged everything written, or `max_wait` passes:
    /// a player that exits right after its last write would otherwise lose it in flight.
    fn flush(&self, max_wait: Duration) -> bool {
        match self {
            Writer::Little(w) => w.wait_for_acknowledgments(max_wait).unwrap_or(false),
            Writer::Big(w) => w.wait_for_acknowledgments(max_wait).unwrap_or(false),
        }
    }
}

/// A writer of one channel, and the readers it has matched.
struct Played {
    writer: Writer,
    topic: String,
    dds_topic: String,
    dds_type: String,
    policies: QosPolicies,
    matched: BTreeSet<GUID>,
}

fn make_writer(
    node: &mut GraphNode,
    publisher: &rustdds::Publisher,
    ch: &ChannelInfo,
    big_endian: bool,
) -> Result<Played> {
    let qos = ch.offered_qos.first().cloned().unwrap_or_else(default_qos);
    let policies = QosPolicies::from(&qos);
    let topic = ros_topic(
        &node.context.domain_participant(),
        &ch.topic,
        &ch.type_name,
        &policies,
    )?;
    let writer = if big_endian {
        Writer::Big(
            publisher
                .create_datawriter_no_key(&topic, Some(policies.clone()))
                .map_err(|e| Error::Dds(format!("writer for {}: {e:?}", ch.topic)))?,
        )
    } else {
        Writer::Little(
            publisher
                .create_datawriter_no_key(&topic, Some(policies.clone()))
                .map_err(|e| Error::Dds(format!("writer for {}: {e:?}", ch.topic)))?,
        )
    };
    // The graph names the player as the topic's publisher, as it does `ros2 bag play`.
    node.node.register_writer(writer.guid().into());
    let (dds_topic, dds_type) = (
        crate::topics::dds_topic_name(&ch.topic),
        crate::topics::dds_type_name(&ch.type_name),
    );
    Ok(Played {
        writer,
        topic: ch.topic.clone(),
        dds_topic,
        dds_type,
        policies,
        matched: BTreeSet::new(),
    })
}

/// Waits until discovery has settled (no reader appeared or went, and no match changed, for
/// [`DISCOVERY_QUIET`]) and each writer has matched every reader of its topic and type that its
/// QoS can serve; or `timeout`. What waiting has not brought is logged.
///
/// A new participant learns of the others' readers in one batch each, 0.1 to 1.3 s after it
/// starts (RustDDS with Fast DDS and with itself, on loopback); a writer that publishes before
/// then is heard by no one, and a reader it matches late misses what came before.
fn wait_for_readers(node: &GraphNode, played: &mut [&mut Played], timeout: Duration) {
    let dp = node.context.domain_participant();
    let start = Instant::now();
    let mut last_change = start;
    let mut known = BTreeSet::new();
    loop {
        let readers = dp.discovered_readers();
        let now_known: BTreeSet<GUID> = readers
            .iter()
            .map(|r| r.reader_proxy.remote_reader_guid)
            .collect();
        let mut changed = now_known != known;
        known = now_known;
        let mut unmatched = Vec::new();
        for p in played.iter_mut() {
            changed |= p.writer.update_matches(&mut p.matched);
            let wanted = readers.iter().filter(|r| {
                let t = &r.subscription_topic_data;
                *t.topic_name() == p.dds_topic
                    && *t.type_name() == p.dds_type
                    && p.policies.compliance_failure_wrt(&t.qos()).is_none()
            });
            let missing = wanted
                .filter(|r| !p.matched.contains(&r.reader_proxy.remote_reader_guid))
                .count();
            if missing > 0 {
                unmatched.push(format!("{} ({missing} reader(s) not matched)", p.topic));
            }
        }
        if changed {
            last_change = Instant::now();
        }
        if unmatched.is_empty() && last_change.elapsed() >= DISCOVERY_QUIET {
            tracing::debug!(
                "discovery settled in {:.2} s ({} readers)",
                start.elapsed().as_secs_f64(),
                known.len()
            );
            return;
        }
        if start.elapsed() >= timeout {
            if !unmatched.is_empty() {
                tracing::warn!(
                    "playing after {:.1} s of discovery: {}",
                    timeout.as_secs_f64(),
                    unmatched.join(", ")
                );
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Plays `bag` until it ends (or forever with `looped`) or `stop` is set.
pub fn play(
    node: &mut GraphNode,
    bag: &BagReader,
    options: &PlayOptions,
    stop: &AtomicBool,
) -> Result<PlayStats> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(Error::Invalid(format!(
            "rate must be a positive number, not {}",
            options.rate
        )));
    }
    if let Some(why) = bag.truncated() {
        tracing::warn!(
            "{}: {why}; playing what is readable",
            bag.mcap_path().display()
        );
    }
    let publisher = node
        .context
        .domain_participant()
        .create_publisher(&QosPolicies::from(&default_qos()))
        .map_err(|e| Error::Dds(format!("creating a publisher: {e:?}")))?;
    let mut writers: HashMap<u16, Played> = HashMap::new();
    let mut stats = PlayStats::default();
    for ch in bag.channels() {
        if !options.topics.is_empty() && !options.topics.contains(&ch.topic) {
            continue;
        }
        if ch.message_encoding != "cdr" || ch.type_name.is_empty() {
            tracing::warn!(
                "{}: encoding {:?}, type {:?}: not CDR with a type; skipped",
                ch.topic,
                ch.message_encoding,
                ch.type_name
            );
            continue;
        }
        let big_endian = bag
            .messages()
            .find(|m| m.channel_id == ch.id)
            .is_some_and(|m| m.data.len() >= 2 && m.data[1] == 0x00);
        writers.insert(ch.id, make_writer(node, &publisher, ch, big_endian)?);
    }
    let clock = match options.clock_hz {
        Some(hz) if hz > 0.0 && hz.is_finite() => Some((
            node.publisher::<Clock>(CLOCK)?,
            Duration::from_secs_f64(1.0 / hz),
        )),
        Some(hz) => {
            return Err(Error::Invalid(format!(
                "clock rate must be a positive number, not {hz}"
            )))
        }
        None => None,
    };
    wait_for_readers(
        node,
        &mut writers.values_mut().collect::<Vec<_>>(),
        options.match_timeout,
    );
    std::thread::sleep(options.delay);
    let start_ns = bag.start_ns();
    loop {
        let wall0 = Instant::now();
        let mut next_clock = wall0;
        let bag_time_at = |wall: Instant| {
            start_ns + (wall.duration_since(wall0).as_secs_f64() * options.rate * 1e9) as i64
        };
        for m in bag.messages() {
            let Some(Played { writer, .. }) = writers.get(&m.channel_id) else {
                stats.skipped += 1;
                continue;
            };
            let due = wall0
                + Duration::from_secs_f64(
                    ((m.log_time - start_ns).max(0) as f64 / 1e9) / options.rate,
                );
            loop {
                if stop.load(Ordering::Relaxed) {
                    return Ok(stats);
                }
                let now = Instant::now();
                if let Some((pubr, period)) = &clock {
                    if now >= next_clock {
                        let _ = pubr.publish(Clock {
                            clock: Time::from_nanos(bag_time_at(now).min(m.log_time)),
                        });
                        next_clock += *period;
                    }
                }
                if now >= due {
                    break;
                }
                let wake = clock.as_ref().map_or(due, |_| due.min(next_clock));
                std::thread::sleep(
                    wake.saturating_duration_since(now)
                        .min(Duration::from_millis(50)),
                );
            }
            match writer.write(m.data) {
                Ok(()) => stats.published += 1,
                Err(e) => {
                    stats.skipped += 1;
                    tracing::warn!(
                        "{}: publish failed: {e}",
                        bag.channel(m.channel_id).map_or("?", |c| c.topic.as_str())
                    );
                }
            }
        }
        if !options.looped || stop.load(Ordering::Relaxed) {
            for (id, w) in &writers {
                if !w.writer.flush(Duration::from_secs(2)) {
                    tracing::warn!(
                        "{}: not every reader acknowledged the last messages",
                        bag.channel(*id).map_or("?", |c| c.topic.as_str())
                    );
                }
            }
            return Ok(stats);
        }
    }
}
