"""The conventions ROS 2 users' tools assume, checked with rclpy (Jazzy, rmw_fastrtps_cpp) against
the node binaries: `--ros-args` (node name and namespace, remaps, `-p`, `--params-file`), one type
per topic across the graph, logs on /rosout, /parameter_events with rclcpp's QoS, one time base
with `use_sim_time`, `nerfpush play` reaching a subscriber that was waiting, a clean SIGINT, and
TF as the URDF's tree with a /robot_description whose meshes load."""
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from conftest import ROOT, Ros, nerfpush_bin, stderr_of, wait_for
from rclpy_env import ros_env
from mcap_ros2.reader import read_ros2_messages
from test_bags import flushed_counts
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

ANSI = re.compile(r'\x1b\[[0-9;]*m')
# The NeRF the Rust graph tests train once per run (tests/run runs them first), if it is there.
SMALL_NERF = ROOT / 'target' / 'test-fixtures' / 'cube-nerf' / 'model'


def plain(text):
    return ANSI.sub('', text)


def nodes(ros):
    return set(ros.node.get_node_names_and_namespaces())


def wait_nodes(ros, want, timeout=60):
    return ros.spin_until(lambda: want <= nodes(ros), timeout)


def get_parameters(ros, node, names):
    from rcl_interfaces.srv import GetParameters
    return ros.call(GetParameters, f'{node}/get_parameters', GetParameters.Request(names=names)).values


def test_a_node_started_with_node_and_ns_remaps_is_seen_under_that_name(procs, ros):
    procs.start_node('panda_sim', '--object', 'cube', '--ros-args', '-r', '__node:=sim2', '-r', '__ns:=/w1')
    assert wait_nodes(ros, {('sim2', '/w1')}), nodes(ros)
    assert ('panda_sim', '/') not in nodes(ros)
    from rcl_interfaces.srv import ListParameters
    names = ros.call(ListParameters, '/w1/sim2/list_parameters', ListParameters.Request()).result.names
    assert {'object_reset_pose', 'use_sim_time'} <= set(names), names


def test_a_remapped_topic_carries_the_data(procs, ros):
    from geometry_msgs.msg import Pose2D
    remapped = ros.collect(Pose2D, '/w1/pose2d')
    table = ros.collect(Pose2D, '/object/pose2d')
    procs.start_node('panda_sim', '--object', 'cube', '--start', '0.45,0.05,0', '--ros-args', '-r', '/object/pose2d:=/w1/pose2d')
    assert ros.spin_until(lambda: len(remapped) >= 3, 60), 'nothing on /w1/pose2d'
    assert abs(remapped[-1].x - 0.45) < 0.01 and abs(remapped[-1].y - 0.05) < 0.01
    assert not table, 'the table name still carries the data'
    assert '/object/pose2d' not in dict(ros.node.get_topic_names_and_types()) or not ros.node.get_publishers_info_by_topic('/object/pose2d')


def test_p_and_params_file_values_are_what_get_parameters_returns(procs, ros, tmp_path):
    from geometry_msgs.msg import Pose2D
    params = tmp_path / 'params.yaml'
    params.write_text('/**:\n  ros__parameters:\n    use_sim_time: false\n/w1/sim2:\n  ros__parameters:\n    object_reset_pose: [0.6, -0.05, 0.3]\n')
    poses = ros.collect(Pose2D, '/w1/pose2d')
    s2 = procs.start_node('panda_sim', '--object', 'cube', '--ros-args', '-r', '__node:=sim2', '-r', '__ns:=/w1',
                          '-r', '/object/pose2d:=/w1/pose2d', '--params-file', str(params))
    s3 = procs.start_node('panda_sim', '--object', 'cube', '--ros-args', '-r', '__node:=sim3', '-r', '__ns:=/w2',
                          '-r', '/object/pose2d:=/w2/pose2d', '-p', 'object_reset_pose:=[0.55, 0.1, -0.2]', '-p', 'use_sim_time:=true')
    assert wait_nodes(ros, {('sim2', '/w1'), ('sim3', '/w2')}), (nodes(ros), s2.poll(), s3.poll(), stderr_of(s2)[-2000:], stderr_of(s3)[-2000:])
    v = get_parameters(ros, '/w1/sim2', ['object_reset_pose', 'use_sim_time'])
    assert list(v[0].double_array_value) == [0.6, -0.05, 0.3] and v[1].bool_value is False
    v = get_parameters(ros, '/w2/sim3', ['object_reset_pose', 'use_sim_time'])
    assert list(v[0].double_array_value) == [0.55, 0.1, -0.2] and v[1].bool_value is True
    # The node does what the parameter says: the object is put where the file puts it.
    assert ros.spin_until(lambda: poses and abs(poses[-1].x - 0.6) < 0.01 and abs(poses[-1].y + 0.05) < 0.01, 60), poses[-1:]


def test_a_parameter_of_the_wrong_type_or_name_ends_the_node_with_the_reason(procs):
    for args, reason in [
        (['-p', 'object_reset_pose:=true'], 'parameter object_reset_pose is a list of doubles, and -p object_reset_pose:=true gives true'),
        (['-p', 'object_reset_pos:=[0.5, 0, 0]'], 'has no parameter "object_reset_pos"'),
        (['-p', 'object_reset_pose:=[5, 0, 0]'], 'object_reset_pose refused'),
    ]:
        p = procs.start_node('panda_sim', '--object', 'cube', '--ros-args', *args)
        assert p.wait(timeout=60) == 1, stderr_of(p)
        assert reason in stderr_of(p), stderr_of(p)
    p = procs.start_node('panda_sim', '--ros-args', '--frobnicate')
    assert p.wait(timeout=60) == 2 and 'unknown ROS argument "--frobnicate"' in stderr_of(p), stderr_of(p)


def start_graph(procs, bag):
    """The graph's nodes that need nothing trained (and surface_server if the Rust tests' NeRF is
    there); their names."""
    procs.start_node('panda_sim', '--object', 'cube')
    procs.start_node('action_sampler', '--push-z', '0.05')
    procs.start_node('mppi', '--remote', 'absolute')
    procs.start_node('recorder', '-a', '-o', str(bag))
    names = {'panda_sim', 'action_sampler', 'mppi', 'recorder'}
    if (SMALL_NERF / 'model.json').exists():
        procs.start_node('surface_server', '--model', str(SMALL_NERF))
        names.add('surface_server')
    return names


# rclpy started with the graph's six processes used to miss a node for good now and then (5 of 18 runs
# with the machine loaded): Fast DDS acknowledged the node's ros_discovery_info publication but never
# matched it. rustdds patch 4 announces a writer again when a reliable reader never answers it.
def test_every_topic_has_one_type_across_the_graph(procs, ros, tmp_path):
    from rosgraph_msgs.msg import Clock
    clock = ros.collect(Clock, '/clock')
    names = start_graph(procs, tmp_path / 'all')
    assert wait_nodes(ros, {(n, '/') for n in names}, 90), nodes(ros)
    assert ros.spin_until(lambda: len(clock) >= 5, 30), 'no rosgraph_msgs/msg/Clock on /clock'
    ros.spin_for(2)
    topics = dict(ros.node.get_topic_names_and_types())
    assert topics['/clock'] == ['rosgraph_msgs/msg/Clock']
    several = {t: ty for t, ty in topics.items() if len(ty) != 1}
    assert not several, several
    for t in ['/joint_states', '/object/pose2d', '/push/command', '/push/result', '/mppi/status', '/rosout', '/parameter_events']:
        assert t in topics, sorted(topics)


def test_logs_reach_rosout(procs, ros):
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    logs = ros.collect(Log, '/rosout', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    # What the log level lets through goes to /rosout: --log-level info over the tests' RUST_LOG=warn.
    procs.start_node('panda_sim', '--object', 'cube', '--ros-args', '-r', '__node:=sim2', '-r', '__ns:=/w1', '--log-level', 'info')
    # action_sampler warns (no surface_server to ask): a WARN on /rosout too.
    procs.start_node('action_sampler', '--push-z', '0.05')
    ready = lambda: [m for m in logs if m.name == 'w1.sim2' and m.msg.startswith('panda_sim ready')]
    warned = lambda: [m for m in logs if m.name == 'action_sampler' and m.level == Log.WARN and 'no surface yet' in m.msg]
    assert ros.spin_until(lambda: ready() and warned(), 60), [(m.name, m.level, m.msg) for m in logs]
    m = ready()[0]
    # The record names where the line was logged: panda_sim's node module, a line in it.
    assert m.level == Log.INFO and m.file == 'nodes/panda_sim/src/server.rs' and m.line > 0, m
    assert m.function == 'panda_sim::server', m
    assert abs(m.stamp.sec - time.time()) < 60, 'logs are stamped with the system clock'


def test_parameter_events_have_rclcpps_qos_and_rclpy_warns_of_nothing(procs, capfd, tmp_path):
    # A recorder that adapts to the offered QoS, started before any rclpy node, used to ask for the
    # transient-local /parameter_events our nodes offered; rclpy's volatile writer then warned.
    procs.start_node('panda_sim', '--object', 'cube')
    rec = procs.start_node('recorder', '-a', '-o', str(tmp_path / 'all'), env={'RUST_LOG': 'info'})
    assert wait_for(lambda: 'recording /parameter_events' in stderr_of(rec), 60), stderr_of(rec)
    capfd.readouterr()
    ros = Ros(procs.domain)
    try:
        assert ros.spin_until(lambda: any(i.node_name == 'panda_sim' for i in ros.node.get_publishers_info_by_topic('/parameter_events')), 30)
        ros.spin_for(4)
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
        ours = [i.qos_profile for i in ros.node.get_publishers_info_by_topic('/parameter_events') if i.node_name == 'panda_sim']
        assert ours and all(q.durability == DurabilityPolicy.VOLATILE and q.reliability == ReliabilityPolicy.RELIABLE for q in ours), ours
    finally:
        ros.close()
    err = capfd.readouterr().err
    assert 'incompatible QoS' not in err, err


def test_no_error_lines_and_status_0_on_sigint(procs, ros, tmp_path):
    names = start_graph(procs, tmp_path / 'all')
    # Up: each node's endpoints are in the graph (what every node publishes, and the recorder's
    # subscription to what it found).
    topics = {'/object/pose2d', '/push/command', '/mppi/status'} | ({'/surface/contour'} if 'surface_server' in names else set())
    up = lambda: topics <= set(dict(ros.node.get_topic_names_and_types())) and ros.node.count_subscribers('/mppi/status') >= 1  # noqa: E731
    assert ros.spin_until(up, 90), (sorted(dict(ros.node.get_topic_names_and_types())), [stderr_of(p)[-1000:] for p in procs.procs])
    for p in procs.procs:
        assert p.poll() is None, (p.args, stderr_of(p))
        p.send_signal(signal.SIGINT)
    for p in procs.procs:
        assert p.wait(timeout=30) == 0, (p.args, stderr_of(p))
        errors = [line for line in plain(stderr_of(p)).splitlines() if ' ERROR ' in line]
        assert not errors, (p.args, errors)


def test_with_use_sim_time_nodes_stamp_and_the_recorder_logs_by_clock(procs, ros, tmp_path):
    from rosgraph_msgs.msg import Clock
    clock_seen = ros.collect(Clock, '/clock')
    bag = tmp_path / 'sim'
    procs.start_node('panda_sim', '--object', 'cube')
    procs.start_node('mppi', '--remote', 'absolute', '--ros-args', '-p', 'use_sim_time:=true')
    rec = procs.start_node('recorder', '--use-sim-time', '-o', str(bag), '/mppi/status', '/clock')
    # Recording both (its readers are plain DDS ones, without a node's name): both are in its bag.
    recording = lambda: {'/mppi/status', '/clock'} <= set(flushed_counts(bag)) and clock_seen  # noqa: E731
    assert ros.spin_until(recording, 60), (flushed_counts(bag), stderr_of(rec)[-2000:])
    # mppi's status comes once a (sim) second: record until the clock has gone 4 s on.
    t0 = clock_seen[-1].clock.sec
    assert ros.spin_until(lambda: clock_seen[-1].clock.sec >= t0 + 4, 60), 'the clock stopped'
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout=30) == 0, stderr_of(rec)
    clock, status = [], []
    for m in read_ros2_messages(str(bag / 'sim_0.mcap')):
        t = m.ros_msg.clock if m.channel.topic == '/clock' else m.ros_msg.header.stamp
        (clock if m.channel.topic == '/clock' else status).append((m.log_time_ns, t.sec * 10**9 + t.nanosec))
    assert len(clock) > 100 and len(status) >= 3, (len(clock), len(status))
    # panda_sim's clock starts at 0: sim time is seconds, the system clock's is 1.7e9 s.
    for log_time, stamp in clock + status:
        assert stamp < 600 * 10**9 and log_time < 600 * 10**9, (log_time, stamp)
        assert abs(log_time - stamp) < 2 * 10**9, (log_time, stamp)


def pose_bag(path, n):
    ts = get_typestore(Stores.ROS2_JAZZY)
    P = ts.types['geometry_msgs/msg/PoseStamped']
    H, T = ts.types['std_msgs/msg/Header'], ts.types['builtin_interfaces/msg/Time']
    Pose, Point, Q = ts.types['geometry_msgs/msg/Pose'], ts.types['geometry_msgs/msg/Point'], ts.types['geometry_msgs/msg/Quaternion']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/object/pose', P.__msgtype__, typestore=ts)
        for i in range(n):
            m = P(header=H(stamp=T(sec=1, nanosec=i), frame_id='world'), pose=Pose(position=Point(x=float(i), y=0.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)))
            w.write(c, 1_000_000_000 + i * 10_000_000, ts.serialize_cdr(m, P.__msgtype__))


def test_play_reaches_a_subscriber_that_was_waiting_from_the_first_message(procs, ros, tmp_path):
    from geometry_msgs.msg import PoseStamped
    n = 289
    bag = tmp_path / 'poses'
    pose_bag(bag, n)
    # Deep enough that a slow Python executor drops nothing; what is missing never came.
    got = ros.collect(PoseStamped, '/object/pose', 1000)
    ros.spin_for(4)
    play = procs.start('play', str(bag))
    # The graph names the player as the topic's publisher, with the type's hash, as it does
    # `ros2 bag play` (what `ros2 topic info -v /object/pose` shows).
    publishers = set()

    def done():
        publishers.update((i.node_name, str(i.topic_type_hash)) for i in ros.node.get_publishers_info_by_topic('/object/pose'))
        return play.poll() is not None and len(got) >= n
    assert ros.spin_until(done, 60), (len(got), stderr_of(play))
    assert play.returncode == 0, stderr_of(play)
    assert [m.pose.position.x for m in got] == [float(i) for i in range(n)]
    want = subprocess.run([nerfpush_bin(), 'msgs', 'hashes', '--json', 'geometry_msgs/msg/PoseStamped'], capture_output=True, text=True, check=True)
    want = json.loads(want.stdout)['geometry_msgs/msg/PoseStamped']
    # (For a moment after the writer appears, before the player's node info has come, the graph
    # has no name for it, as for any ROS 2 node's new endpoint.)
    assert ('player', want) in publishers and {h for _, h in publishers} == {want}, publishers


def mesh_uris(urdf):
    import xml.etree.ElementTree as ET
    return [m.get('filename') for m in ET.fromstring(urdf).iter('mesh')]


def test_tf_is_the_urdfs_tree_from_world_and_the_description_meshes_exist(procs, ros):
    from geometry_msgs.msg import Pose2D
    poses = ros.collect(Pose2D, '/object/pose2d')
    procs.start_node('panda_sim', '--object', 'cube')
    # Up and publishing: /tf_static and /robot_description went out before this, so the peer
    # joins late and gets them only if they are transient local.
    assert ros.spin_until(lambda: len(poses) >= 3, 60), 'panda_sim did not come up'
    r = subprocess.run([sys.executable, str(Path(__file__).with_name('tf_peer.py')), '30'], env=ros_env(procs.domain), capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert len(got['tf_static']) == 1, 'tf_static is one latched message'
    assert got['tf_count'] >= 5, got['tf_count']

    static = {(p, c) for p, c, _ in got['tf_static'][0]}
    moving = [{(p, c) for p, c, _ in m} for m in got['tf']]
    assert all(m == moving[0] for m in moving), 'every /tf message carries the same frames'
    parents = {}
    for p, c in sorted(static) + sorted(moving[0]):
        assert c not in parents, f'{c} has two parents: {parents[c]} and {p}'
        parents[c] = p
    assert parents['panda_link0'] == 'world' and ('world', 'panda_link0') in static
    assert ('panda_link7', 'panda_link8') in static and ('panda_link8', 'panda_hand') in static
    assert ('panda_hand', 'panda_leftfinger') in moving[0] and ('panda_hand', 'panda_rightfinger') in moving[0]
    assert ('world', 'object') in moving[0]
    for frame in ['panda_hand', 'panda_leftfinger', 'panda_rightfinger', 'object']:
        chain, f = [frame], frame
        while f != 'world':
            f = parents.get(f)
            assert f is not None and f not in chain, f'{frame} does not reach world: {chain}'
            chain.append(f)
    # The object rests where --start put it.
    obj = [xyz for p, c, xyz in got['tf'][-1] if c == 'object'][0]
    assert abs(obj[0] - 0.5) < 0.01 and abs(obj[1]) < 0.01, obj

    [description] = got['robot_description']
    uris = mesh_uris(description)
    assert len(uris) >= 10, uris
    for uri in uris:
        u = urlparse(uri)
        assert u.scheme == 'file' and u.netloc == '', uri
        assert Path(unquote(u.path)).is_file(), uri


def test_parameters_are_listed_and_set_from_rclpy(procs, ros):
    # What `ros2 param list /panda_sim` and `ros2 param set` do, through rcl_interfaces' services.
    from geometry_msgs.msg import Pose2D
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import ListParameters, SetParameters
    poses = ros.collect(Pose2D, '/object/pose2d')
    procs.start_node('panda_sim', '--object', 'cube')
    assert wait_nodes(ros, {('panda_sim', '/')}), nodes(ros)
    listed = ros.call(ListParameters, '/panda_sim/list_parameters', ListParameters.Request()).result.names
    assert {'object_reset_pose', 'use_sim_time'} <= set(listed), listed

    def set_pose(x, y, theta):
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[x, y, theta])
        req = SetParameters.Request(parameters=[Parameter(name='object_reset_pose', value=value)])
        return ros.call(SetParameters, '/panda_sim/set_parameters', req).results[0]

    off = set_pose(5.0, 0.0, 0.0)
    assert not off.successful and 'table' in off.reason, off
    ok = set_pose(0.6, 0.1, 0.5)
    assert ok.successful, ok.reason
    assert ros.spin_until(lambda: poses and abs(poses[-1].x - 0.6) < 0.005 and abs(poses[-1].y - 0.1) < 0.005, 30), poses[-1:]
    v = get_parameters(ros, '/panda_sim', ['object_reset_pose'])
    assert list(v[0].double_array_value) == [0.6, 0.1, 0.5]
