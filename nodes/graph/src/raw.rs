//! Untyped CDR endpoints: the recorder and the player move payloads whose type they may not know.
//! A [`RawCdr`] is the whole serialized payload, encapsulation header included, exactly as a bag
//! stores it.
use crate::{Error, Result};
use bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

pub use crate::error::RawError;

/// Reads and writes [`RawCdr`]. `BIG_ENDIAN` picks the encapsulation a writer declares; a reader
/// accepts both.
pub struct RawAdapter<const BIG_ENDIAN: bool = false>;

#[derive(Clone, Copy)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = RawError;

    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, RawError> {
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input);
        Ok(RawCdr(v))
    }
}

impl<const BE: bool> DeserializerAdapter<RawCdr> for RawAdapter<BE> {
    type Error = RawError;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl<const BE: bool> DefaultDecoder<RawCdr> for RawAdapter<BE> {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<const BE: bool> SerializerAdapter<RawCdr> for RawAdapter<BE> {
    type Error = RawError;

    fn output_encoding() -> RepresentationIdentifier {
        if BE {
            RepresentationIdentifier::CDR_BE
        } else {
            RepresentationIdentifier::CDR_LE
        }
    }

    fn to_bytes(value: &RawCdr) -> Result<Bytes, RawError> {
        if value.0.len() < 4 {
            return Err(RawError::NoHeader(value.0.len()));
        }
        Ok(Bytes::copy_from_slice(&value.0[4..]))
    }
}

/// The DDS topic of ROS topic `topic` carrying ROS type `type_name` (`/x` -> `rt/x`,
/// `pkg/msg/T` -> `pkg::msg::dds_::T_`), for raw readers and writers.
pub fn ros_topic(
    dp: &rustdds::DomainParticipant,
    topic: &str,
    type_name: &str,
    policies: &rustdds::QosPolicies,
) -> Result<rustdds::Topic> {
    dp.create_topic(
        crate::topics::dds_topic_name(topic),
        crate::topics::dds_type_name(type_name),
        policies,
        rustdds::TopicKind::NoKey,
    )
    .map_err(|e| Error::Dds(format!("topic {topic}: {e:?}")))
}

/// Nanoseconds since the epoch of a DDS timestamp.
pub fn timestamp_nanos(t: rustdds::Timestamp) -> i64 {
    let ticks = t.to_ticks();
    let secs = (ticks >> 32) as i64;
    let frac = ((ticks & 0xffff_ffff) * 1_000_000_000) >> 32;
    secs * 1_000_000_000 + frac as i64
}

/// A reader of raw CDR samples on one ROS topic (for a type known only by name).
pub struct RawReader {
    _subscriber: rustdds::Subscriber,
    reader: rustdds::no_key::SimpleDataReader<RawCdr, RawAdapter>,
}

impl RawReader {
    pub fn new(
        node: &crate::GraphNode,
        topic: &str,
        type_name: &str,
        qos: &ros2_client::QosProfile,
    ) -> Result<RawReader> {
        let dp = node.context.domain_participant();
        let policies = rustdds::QosPolicies::from(qos);
        let subscriber = dp
            .create_subscriber(&policies)
            .map_err(|e| Error::Dds(format!("a subscriber for {topic}: {e:?}")))?;
        let t = ros_topic(&dp, topic, type_name, &policies)?;
        let reader = subscriber
            .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&t, Some(policies))
            .map_err(|e| Error::Dds(format!("a reader of {topic}: {e:?}")))?;
        Ok(RawReader {
            _subscriber: subscriber,
            reader,
        })
    }

    /// The next sample already received.
    pub fn take(&self) -> Option<RawCdr> {
        self.reader.drain_read_notifications();
        self.reader
            .try_take_one()
            .ok()
            .flatten()
            .map(|cc| cc.sample)
    }
}
