"""Bags written by `nerfpush record` decode completely with independent readers, survive SIGKILL
through `bag reindex`, and bags written by Python play back through `nerfpush play`."""
import json
import signal
import time
from pathlib import Path

from conftest import stderr_of, wait_for
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from ros_types import Pose2D, Thing
from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration
from test_cyclone_peer import XCDR1

N = 25
PUBS = [
    ('/object/pose2d', 'geometry_msgs/msg/Pose2D', '{"x": 0.5, "y": 0.25, "theta": 0.125}'),
    ('/object/pose', 'geometry_msgs/msg/PoseStamped', '{"header": {"frame_id": "world"}, "pose": {"position": {"x": 0.5}}}'),
    ('/push/command', 'nerfpush_msgs/msg/PushCommand', '{"push_id": 7, "source": "interop", "action": {"phi": 1.0, "theta": -0.5, "length_fraction": 0.25}, "length_m": 0.025}'),
]


def record_some(procs, bag: Path, *, kill: bool):
    rec = procs.start('record', '-o', str(bag), *[t for t, _, _ in PUBS])
    pubs = [procs.start('topic', 'pub', t, ty, v, '--times', str(N), '--rate', '50', '--wait-matching', '20') for t, ty, v in PUBS]
    for p in pubs:
        p.wait(timeout=60)
        assert p.returncode == 0, stderr_of(p)
    # Every message received and on disk (the recorder flushes a chunk a second) before it stops.
    want = {t: N for t, _, _ in PUBS}
    assert wait_for(lambda: flushed_counts(bag) == want, 30), (flushed_counts(bag), stderr_of(rec)[-2000:])
    rec.send_signal(signal.SIGKILL if kill else signal.SIGINT)
    rec.wait(timeout=20)
    return rec


def flushed_counts(bag: Path):
    """Messages per topic in what a recorder has written so far (an MCAP without its end yet)."""
    counts, topics = {}, {}
    files = list(bag.glob('*.mcap')) if bag.exists() else []
    if not files:
        return counts
    with open(files[0], 'rb') as f:
        try:
            for r in StreamReader(f).records:
                if isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Message):
                    counts[topics[r.channel_id]] = counts.get(topics[r.channel_id], 0) + 1
        except (McapError, EOFError):
            pass  # the file ends mid-record: what came before it counts
    return counts


def counts_mcap_ros2(bag: Path):
    counts = {}
    first = {}
    for m in read_ros2_messages(str(next(bag.glob('*.mcap')))):
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
        first.setdefault(m.channel.topic, m.ros_msg)
    return counts, first


def rust_type_hashes(procs):
    r = procs.run('msgs', 'hashes', '--json')
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def hashes_mcap(bag: Path):
    """`{topic: topic_type_hash}` of the MCAP channels, as rosbag2's MCAP storage reads them."""
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    return {c.topic: c.metadata.get('topic_type_hash') for c in summary.channels.values()}


def hashes_metadata(bag: Path):
    """`{topic: type_description_hash}` of metadata.yaml, through rosbags' reader."""
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return {c.topic: c.digest for c in reader.connections}


def expected_hashes(procs, pubs=PUBS):
    table = rust_type_hashes(procs)
    return {t: table[ty] for t, ty, _ in pubs}


def counts_rosbags(bag: Path):
    counts = {}
    first = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            first.setdefault(conn.topic, reader.deserialize(raw, conn.msgtype))
    return counts, first


def test_recorded_bag_decodes_with_mcap_ros2_and_rosbags(procs, tmp_path):
    bag = tmp_path / 'run1'
    rec = record_some(procs, bag, kill=False)
    assert rec.returncode == 0, stderr_of(rec)
    assert (bag / 'metadata.yaml').exists() and (bag / 'run1_0.mcap').exists()
    expected = {t: N for t, _, _ in PUBS}
    for counts, first in (counts_mcap_ros2(bag), counts_rosbags(bag)):
        assert counts == expected
        assert first['/object/pose2d'].theta == 0.125
        assert first['/object/pose'].header.frame_id == 'world'
        assert first['/object/pose'].pose.orientation.w == 1.0
        cmd = first['/push/command']
        assert (cmd.push_id, cmd.source, cmd.action.theta, cmd.length_m) == (7, 'interop', -0.5, 0.025)
    info = procs.run('bag', 'info', str(bag), '--json')
    assert info.returncode == 0, info.stderr
    assert '"message_count":75' in info.stdout.replace(' ', '')
    # The type hashes rosbag2 Jazzy writes, in the MCAP channels and in metadata.yaml: the Rust
    # table's, which tests/interop/test_type_hashes.py checks against rosidl's.
    expected = expected_hashes(procs)
    assert all(h.startswith('RIHS01_') and len(h) == 71 for h in expected.values())
    assert hashes_mcap(bag) == expected
    assert hashes_metadata(bag) == expected
    assert {t['name']: t['type_hash'] for t in json.loads(info.stdout)['topics']} == expected


def test_record_refuses_an_existing_directory(procs, tmp_path):
    r = procs.run('record', '-o', str(tmp_path), '/goal_pose')
    assert r.returncode != 0 and 'already exists' in r.stderr


def test_sigkilled_recorder_leaves_a_bag_that_reindex_repairs(procs, tmp_path):
    bag = tmp_path / 'killed'
    record_some(procs, bag, kill=True)
    info = procs.run('bag', 'info', str(bag))
    assert info.returncode == 0, info.stderr
    assert 'reindex' in info.stdout  # it says what to do
    r = procs.run('bag', 'reindex', str(bag))
    assert r.returncode == 0, r.stderr
    expected = {t: N for t, _, _ in PUBS}
    assert counts_mcap_ros2(bag)[0] == expected
    assert counts_rosbags(bag)[0] == expected
    assert hashes_mcap(bag) == hashes_metadata(bag) == expected_hashes(procs)


def test_corrupt_bag_is_a_clear_error(procs, tmp_path):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(b'not an mcap file at all')
    r = procs.run('bag', 'info', str(bad))
    assert r.returncode != 0
    assert 'not an MCAP file' in r.stderr and 'panicked' not in r.stderr


def test_python_written_bag_plays_to_cyclone(procs, tmp_path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    P = ts.types['geometry_msgs/msg/Pose2D']
    bag = tmp_path / 'from_python'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/goal_pose', P.__msgtype__, typestore=ts)
        for i in range(20):
            w.write(c, 1_000_000_000 + i * 20_000_000, ts.serialize_cdr(P(x=float(i), y=0.5, theta=0.0), P.__msgtype__))
    dp = DomainParticipant(procs.domain)
    deep = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100), XCDR1)
    reader = DataReader(dp, Topic(dp, 'rt/goal_pose', Pose2D), qos=deep)
    play = procs.start('play', str(bag), '--delay', '3')
    play.wait(timeout=60)
    assert play.returncode == 0, stderr_of(play)
    got = []
    wait_for(lambda: got.extend(reader.take(N=50)) or len(got) >= 20, 10)
    assert [m.x for m in got] == [float(i) for i in range(20)]
    assert 'published 20 messages' in stderr_of(play)


def test_record_all_finds_topics_by_discovery(procs, tmp_path):
    bag = tmp_path / 'all'
    rec = procs.start('record', '-o', str(bag), '-a')
    pub = procs.start('topic', 'pub', '/some/unlisted_topic', 'geometry_msgs/msg/Pose2D', '{"x": 1.0}', '--times', '10', '--rate', '50', '--wait-matching', '20')
    pub.wait(timeout=60)
    assert pub.returncode == 0, stderr_of(pub)
    assert wait_for(lambda: flushed_counts(bag).get('/some/unlisted_topic') == 10, 30), flushed_counts(bag)
    rec.send_signal(signal.SIGINT)
    rec.wait(timeout=20)
    assert rec.returncode == 0, stderr_of(rec)
    counts, first = counts_rosbags(bag)
    assert counts.get('/some/unlisted_topic') == 10, counts
    assert first['/some/unlisted_topic'].x == 1.0
    pose2d = rust_type_hashes(procs)['geometry_msgs/msg/Pose2D']
    assert hashes_mcap(bag)['/some/unlisted_topic'] == hashes_metadata(bag)['/some/unlisted_topic'] == pose2d


def test_a_type_nerfpush_does_not_know_is_recorded_with_an_empty_hash(procs, tmp_path):
    # A Cyclone peer's type that is no type of the graph's: raw CDR, no schema, no type hash.
    bag = tmp_path / 'foreign'
    dp = DomainParticipant(procs.domain)
    writer = DataWriter(dp, Topic(dp, 'rt/interop/thing', Thing), qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), XCDR1))
    rec = procs.start('record', '-o', str(bag), '/interop/thing', '/goal_pose')
    pub = procs.start('topic', 'pub', '/goal_pose', 'geometry_msgs/msg/Pose2D', '{"x": 1.0}', '--times', '10', '--rate', '50', '--wait-matching', '20')
    pub.wait(timeout=60)
    assert pub.returncode == 0, stderr_of(pub)
    assert wait_for(lambda: writer.get_matched_subscriptions(), 20), 'the recorder never subscribed to /interop/thing'
    for i in range(10):
        writer.write(Thing(value=i))
        time.sleep(0.02)
    assert wait_for(lambda: flushed_counts(bag) == {'/interop/thing': 10, '/goal_pose': 10}, 30), flushed_counts(bag)
    rec.send_signal(signal.SIGINT)
    rec.wait(timeout=20)
    assert rec.returncode == 0, stderr_of(rec)
    info = procs.run('bag', 'info', str(bag), '--json')
    topics = {t['name']: t for t in json.loads(info.stdout)['topics']}
    assert topics['/interop/thing']['type'] == 'interop_msgs/msg/Thing' and topics['/interop/thing']['count'] > 0, topics
    pose2d = rust_type_hashes(procs)['geometry_msgs/msg/Pose2D']
    assert hashes_mcap(bag) == {'/interop/thing': '', '/goal_pose': pose2d}
    assert hashes_metadata(bag) == {'/interop/thing': '', '/goal_pose': pose2d}
    # mcap-ros2-support still reads the known topic of such a bag.
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        poses = [m.ros_msg.x for m in read_ros2_messages(f, topics=['/goal_pose'])]
    assert poses == [1.0] * 10
