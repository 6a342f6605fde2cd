//! The player: republishes a bag's messages as raw CDR under their recorded type names and QoS,
//! with the recorded timing (scaled by a rate), optionally publishing `/clock` from bag time.
use crate::bag::{BagReader, ChannelInfo};
use crate::node::GraphNode;
use crate::qos::default_qos;
use crate::raw::{ros_topic, RawAdapter, RawCdr};
use crate::topics::CLOCK;
use anyhow::{anyhow, Result};
use nerfpush_msgs::{Clock, Time};
use rustdds::no_key::DataWriter;
use rustdds::QosPolicies;
use std::collections::HashMap;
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
    /// Wait this long after creating the publishers (for discovery) before the first message.
    pub delay: Duration,
}

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions { rate: 1.0, topics: Vec::new(), looped: false, clock_hz: None, delay: Duration::ZERO }
    }
}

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
            Writer::Little(w) => w.write(RawCdr(data.to_vec()), None).map_err(|e| format!("{e:?}")),
            Writer::Big(w) => w.write(RawCdr(data.to_vec()), None).map_err(|e| format!("{e:?}")),
        };
        r.map_err(|e| anyhow!(e))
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

fn make_writer(node: &GraphNode, publisher: &rustdds::Publisher, ch: &ChannelInfo, big_endian: bool) -> Result<Writer> {
    let qos = ch.offered_qos.first().cloned().unwrap_or_else(default_qos);
    let policies = QosPolicies::from(&qos);
    let topic = ros_topic(&node.context.domain_participant(), &ch.topic, &ch.type_name, &policies)?;
    Ok(if big_endian {
        Writer::Big(publisher.create_datawriter_no_key(&topic, Some(policies)).map_err(|e| anyhow!("writer for {}: {e:?}", ch.topic))?)
    } else {
        Writer::Little(publisher.create_datawriter_no_key(&topic, Some(policies)).map_err(|e| anyhow!("writer for {}: {e:?}", ch.topic))?)
    })
}

/// Plays `bag` until it ends (or forever with `looped`) or `stop` is set.
pub fn play(node: &mut GraphNode, bag: &BagReader, options: &PlayOptions, stop: &AtomicBool) -> Result<PlayStats> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(anyhow!("rate must be a positive number, not {}", options.rate));
    }
    if let Some(why) = bag.truncated() {
        tracing::warn!("{}: {why}; playing what is readable", bag.mcap_path().display());
    }
    let publisher = node
        .context
        .domain_participant()
        .create_publisher(&QosPolicies::from(&default_qos()))
        .map_err(|e| anyhow!("creating a publisher: {e:?}"))?;
    let mut writers: HashMap<u16, Writer> = HashMap::new();
    let mut stats = PlayStats::default();
    for ch in bag.channels() {
        if !options.topics.is_empty() && !options.topics.contains(&ch.topic) {
            continue;
        }
        if ch.message_encoding != "cdr" || ch.type_name.is_empty() {
            tracing::warn!("{}: encoding {:?}, type {:?}: not CDR with a type; skipped", ch.topic, ch.message_encoding, ch.type_name);
            continue;
        }
        let big_endian = bag.messages().find(|m| m.channel_id == ch.id).is_some_and(|m| m.data.len() >= 2 && m.data[1] == 0x00);
        writers.insert(ch.id, make_writer(node, &publisher, ch, big_endian)?);
    }
    let clock = match options.clock_hz {
        Some(hz) if hz > 0.0 && hz.is_finite() => Some((node.publisher::<Clock>(CLOCK)?, Duration::from_secs_f64(1.0 / hz))),
        Some(hz) => return Err(anyhow!("clock rate must be a positive number, not {hz}")),
        None => None,
    };
    std::thread::sleep(options.delay);
    let start_ns = bag.start_ns();
    loop {
        let wall0 = Instant::now();
        let mut next_clock = wall0;
        let bag_time_at = |wall: Instant| start_ns + (wall.duration_since(wall0).as_secs_f64() * options.rate * 1e9) as i64;
        for m in bag.messages() {
            let Some(writer) = writers.get(&m.channel_id) else {
                stats.skipped += 1;
                continue;
            };
            let due = wall0 + Duration::from_secs_f64(((m.log_time - start_ns).max(0) as f64 / 1e9) / options.rate);
            loop {
                if stop.load(Ordering::Relaxed) {
                    return Ok(stats);
                }
                let now = Instant::now();
                if let Some((pubr, period)) = &clock {
                    if now >= next_clock {
                        let _ = pubr.publish(Clock { clock: Time::from_nanos(bag_time_at(now).min(m.log_time)) });
                        next_clock += *period;
                    }
                }
                if now >= due {
                    break;
                }
                let wake = clock.as_ref().map_or(due, |_| due.min(next_clock));
                std::thread::sleep(wake.saturating_duration_since(now).min(Duration::from_millis(50)));
            }
            match writer.write(m.data) {
                Ok(()) => stats.published += 1,
                Err(e) => {
                    stats.skipped += 1;
                    tracing::warn!("{}: publish failed: {e}", bag.channel(m.channel_id).map_or("?", |c| c.topic.as_str()));
                }
            }
        }
        if !options.looped || stop.load(Ordering::Relaxed) {
            for (id, w) in &writers {
                if !w.flush(Duration::from_secs(2)) {
                    tracing::warn!("{}: not every reader acknowledged the last messages", bag.channel(*id).map_or("?", |c| c.topic.as_str()));
                }
            }
            return Ok(stats);
        }
    }
}
