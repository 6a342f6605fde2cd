"""A Cyclone DDS participant talks to nerfpush processes with ROS 2 wire names and types."""
import math
import time

from conftest import json_lines, stderr_of, wait_for
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from ros_types import ParticipantEntitiesInfo, Pose2D, Pose2DShort, PoseStamped

# ROS 2 types travel as plain (XCDR1) CDR, as rmw_cyclonedds sends them.
XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True, use_xcdrv2_representation=False)
RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10), XCDR1)


def take_all(reader):
    return list(reader.take(N=100))


def test_cyclone_receives_pose2d(procs):
    dp = DomainParticipant(procs.domain)
    reader = DataReader(dp, Topic(dp, 'rt/object/pose2d', Pose2D), qos=RELIABLE)
    procs.start('topic', 'pub', '/object/pose2d', 'geometry_msgs/msg/Pose2D', '{"x": 0.5, "y": -0.125, "theta": 1.25}', '--rate', '20')
    got = wait_for(lambda: take_all(reader), 30)
    assert got, 'no Pose2D reached the Cyclone peer'
    assert (got[0].x, got[0].y, got[0].theta) == (0.5, -0.125, 1.25)


def test_cyclone_receives_pose_stamped(procs):
    dp = DomainParticipant(procs.domain)
    reader = DataReader(dp, Topic(dp, 'rt/object/pose', PoseStamped), qos=RELIABLE)
    value = '{"header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "world"}, "pose": {"position": {"x": 0.5, "y": 0.1, "z": 0.05}, "orientation": {"x": 0, "y": 0, "z": 0.3826834323650898, "w": 0.9238795325112867}}}'
    procs.start('topic', 'pub', '/object/pose', 'geometry_msgs/msg/PoseStamped', value, '--rate', '20')
    got = wait_for(lambda: take_all(reader), 30)
    assert got, 'no PoseStamped reached the Cyclone peer'
    m = got[0]
    assert m.header.frame_id == 'world'
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (12, 345)
    assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (0.5, 0.1, 0.05)
    assert m.pose.orientation.w == 0.9238795325112867


def test_nerfpush_receives_pose2d_from_cyclone(procs):
    dp = DomainParticipant(procs.domain)
    writer = DataWriter(dp, Topic(dp, 'rt/object/pose2d', Pose2D), qos=RELIABLE)
    echo = procs.start('topic', 'echo', '/object/pose2d', '--count', '3', '--timeout', '40')
    deadline = time.monotonic() + 40
    while echo.poll() is None and time.monotonic() < deadline:
        writer.write(Pose2D(x=0.6, y=0.2, theta=-0.5))
        time.sleep(0.1)
    out, _ = echo.communicate(timeout=10)
    err = stderr_of(echo)
    assert echo.returncode == 0, err
    msgs = json_lines(out)
    assert len(msgs) == 3, (out, err)
    assert msgs[0] == {'x': 0.6, 'y': 0.2, 'theta': -0.5}


def test_malformed_and_nan_samples_are_dropped_and_the_node_keeps_running(procs):
    good = DomainParticipant(procs.domain)
    bad = DomainParticipant(procs.domain)
    writer = DataWriter(good, Topic(good, 'rt/object/pose2d', Pose2D), qos=RELIABLE)
    short = DataWriter(bad, Topic(bad, 'rt/object/pose2d', Pose2DShort), qos=RELIABLE)
    echo = procs.start('topic', 'echo', '/object/pose2d', '--count', '2', '--timeout', '40')
    # Wait until the echo process is matched with both writers.
    assert wait_for(lambda: writer.get_matched_subscriptions() and short.get_matched_subscriptions(), 30), 'echo never subscribed'
    time.sleep(0.5)
    for _ in range(3):
        short.write(Pose2DShort(junk=7))
        writer.write(Pose2D(x=math.nan, y=0.0, theta=0.0))
        writer.write(Pose2D(x=0.0, y=math.inf, theta=0.0))
    time.sleep(0.5)
    assert echo.poll() is None, 'echo died on malformed input'
    writer.write(Pose2D(x=0.4, y=0.0, theta=0.0))
    writer.write(Pose2D(x=0.5, y=0.0, theta=0.0))
    out, _ = echo.communicate(timeout=20)
    err = stderr_of(echo)
    assert echo.returncode == 0, err
    assert json_lines(out) == [{'x': 0.4, 'y': 0.0, 'theta': 0.0}, {'x': 0.5, 'y': 0.0, 'theta': 0.0}]
    assert 'dropped 9 invalid' in err, err
    assert 'dropped a malformed' in err, err
    assert 'expected a finite number' in err, err


def test_ros_discovery_info_names_the_node(procs):
    dp = DomainParticipant(procs.domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    reader = DataReader(dp, Topic(dp, 'ros_discovery_info', ParticipantEntitiesInfo), qos=qos)
    procs.start('topic', 'pub', '/object/pose2d', 'geometry_msgs/msg/Pose2D', '{"x": 0, "y": 0, "theta": 0}', '--node-name', 'interop_talker')
    seen = set()

    def found():
        for info in reader.take(N=50):
            for n in info.node_entities_info_seq:
                seen.add((n.node_namespace, n.node_name, len(n.writer_gid_seq)))
        return any(name == 'interop_talker' and ns == '/' and writers > 0 for ns, name, writers in seen)

    assert wait_for(found, 30), f'interop_talker not in ros_discovery_info; saw {seen}'


def _predict_with_cyclone(procs, rmw, timeout=20):
    """Starts the dynamics node with RMW_IMPLEMENTATION=`rmw` and sends it one PredictBatch
    request the way rmw_cyclonedds does (rq/<service>Request, the cdds_request_header of client
    guid and sequence number before the request); returns the reply, or None."""
    from fixtures import small_cube_dynamics
    from ros_types import PredictBatchRequestCyclone, PredictBatchResponseCyclone, PushAction
    model = small_cube_dynamics()
    node = procs.start_node('dynamics', '--model', str(model), env={'RMW_IMPLEMENTATION': rmw})
    dp = DomainParticipant(procs.domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10), XCDR1)
    writer = DataWriter(dp, Topic(dp, 'rq/dynamics/predictRequest', PredictBatchRequestCyclone), qos=qos)
    reader = DataReader(dp, Topic(dp, 'rr/dynamics/predictReply', PredictBatchResponseCyclone), qos=qos)
    if not wait_for(lambda: writer.get_matched_subscriptions() and reader.get_matched_publications(), 30):
        assert node.poll() is None, stderr_of(node)
        return None
    time.sleep(0.3)
    req = PredictBatchRequestCyclone(client_guid=0x0123456789ABCDEF, sequence_number=42, model='',
                                     states=[Pose2D(x=0.5, y=0.0, theta=0.3)], actions=[PushAction(phi=math.pi, theta=0.0, length_fraction=1.0)])
    got = []

    def answered():
        writer.write(req) if not got else None
        got.extend(reader.take(N=10))
        return got
    wait_for(answered, timeout, step=0.5)
    return got[0] if got else None


def test_with_rmw_cyclonedds_the_nodes_serve_cyclones_service_mapping(procs):
    reply = _predict_with_cyclone(procs, 'rmw_cyclonedds_cpp')
    assert reply is not None, 'no reply to a Cyclone-mapped request'
    assert (reply.client_guid, reply.sequence_number) == (0x0123456789ABCDEF, 42)
    assert reply.success, reply.message
    assert len(reply.next_states) == 1
    # A full-length push from phi = pi (the object's -x side, the cube turned 0.3 rad) towards the
    # centre pushes along the world direction 0.3 rad: the cube moves that way, within 0.25 rad (the
    # model is learned, and its weights differ from machine to machine in the last bits).
    s = reply.next_states[0]
    dx, dy = s.x - 0.5, s.y
    assert math.hypot(dx, dy) > 0.02, s
    assert abs(math.atan2(dy, dx) - 0.3) < 0.25, s


def test_with_fast_dds_the_cyclone_mapping_gets_no_server(procs):
    # The default (Fast DDS) mapping uses the same topics but a different header; a Cyclone
    # client must not be answered as if it were one.
    reply = _predict_with_cyclone(procs, 'rmw_fastrtps_cpp', timeout=5)
    assert reply is None, reply
