"""A bag opened by the readers ROS users script with: rosbags' AnyReader (which registers every
channel's schema and checks each against its RIHS01 type hash) and mcap-ros2-support, each
decoding every message it can."""
import re
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

# rosidl's name rule, which mcap-ros2-support applies to every type it decodes: the types rosidl
# derives (`A_FeedbackMessage`, `S_Event`) break it, so it cannot decode those (of any bag).
ROSIDL_NAME = re.compile(r'^[A-Z][A-Za-z0-9]*$')


def rosidl_named(type_name: str) -> bool:
    return bool(ROSIDL_NAME.match(type_name.rsplit('/', 1)[-1]))


def schemas(bag: Path):
    """`{topic: (type, schema text, topic_type_hash)}` of the bag's MCAP channels."""
    with open(next(Path(bag).glob('*.mcap')), 'rb') as f:
        s = make_reader(f).get_summary()
    return {c.topic: (s.schemas[c.schema_id].name, s.schemas[c.schema_id].data.decode(), c.metadata.get('topic_type_hash', ''))
            for c in s.channels.values()}


def decode_rosbags(bag: Path):
    """`({topic: count}, {topic: first message})`, every message deserialised by rosbags."""
    counts, first = {}, {}
    # No default type store: every type must come from the bag's own schemas.
    with AnyReader([Path(bag)]) as reader:
        assert reader.typestore is not None
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            first.setdefault(conn.topic, msg)
    return counts, first


def decode_mcap_ros2(bag: Path):
    """`{topic: count}` of every message mcap-ros2-support decodes (the topics whose type it can)."""
    counts = {}
    topics = [t for t, (ty, _, _) in schemas(bag).items() if rosidl_named(ty)]
    with open(next(Path(bag).glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, _ in reader.iter_decoded_messages(topics=topics):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def has_service_events(bag: Path) -> bool:
    """rosbags (0.11) files a schema's `pkg/srv/T_Event` under `pkg/srv/msg/`, so it cannot open a
    bag that holds a service event topic (`ros2 bag record --all-services`' too)."""
    return any('/srv/' in ty for ty, _, _ in schemas(bag).values())


def check_bag(bag: Path, hashes: dict):
    """Every channel has a schema and the type hash `hashes` (the Rust table, which
    test_type_hashes.py checks against rosidl's) gives its type; rosbags decodes every message
    (a bag without service events: see `has_service_events`), mcap-ros2-support every message of
    a rosidl-named type, the same counts. Returns `(counts, first)`: rosbags' where it could
    open the bag, else mcap-ros2-support's counts and no messages."""
    for topic, (ty, text, digest) in schemas(bag).items():
        assert text.strip(), f'{topic}: {ty} has an empty schema'
        assert digest == hashes.get(ty), f'{topic}: {ty} written with hash {digest!r}, rosidl has {hashes.get(ty)!r}'
    theirs = decode_mcap_ros2(bag)
    assert sum(theirs.values()) > 0, bag
    if has_service_events(bag):
        return theirs, {}
    counts, first = decode_rosbags(bag)
    assert theirs == {t: n for t, n in counts.items() if t in theirs}, (theirs, counts)
    assert set(theirs) == {t for t, (ty, _, _) in schemas(bag).items() if rosidl_named(ty) and t in counts}
    return counts, first
