"""The graph as a ROS 2 user drives it with their own tools: `ros2 launch` of
launch_scripts/nerfpush.launch.py starts it, and the `ros2` CLI (ros2cli, ros2topic, ros2node,
ros2service, ros2param, ros2action, ros2interface on rclpy and Fast DDS; vendored in tests/ros_tools
and installed by tests/setup_venv) looks at it and sends it goals, with the ROS 2 daemon as a user
has it. Runs on CI-sized models (tests/interop/fixtures.py)."""
import json
import math
import os
import re
import signal
import subprocess
import threading
import time

import pytest
import yaml

from conftest import ROOT, DomainLease, loud_lines, nerfpush_bin, node_bin, wait_for
from fixtures import small_cube_dynamics, small_cube_nerf
from rclpy_env import ros_env

LAUNCH_FILE = ROOT / 'launch_scripts' / 'nerfpush.launch.py'
NODES = ['/action_sampler', '/dynamics', '/mppi', '/panda_sim', '/recorder', '/surface_server']
# The fixture's tuning, given to `ros2 launch` as a parameters file: short episodes on CI.
TUNING = {'/mppi': {'ros__parameters': {'samples': 300, 'max_pushes': 4}}}


def ros2(domain, *args, timeout=60, check=True):
    """`ros2 ARGS` as a user runs it, on `domain`; its stdout (stderr on failure)."""
    r = subprocess.run(['ros2', *map(str, args)], env=ros_env(domain), capture_output=True, text=True, timeout=timeout)
    if check:
        assert r.returncode == 0, f'ros2 {" ".join(map(str, args))} exited {r.returncode}:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}'
    return r


def ros2_until(domain, args, pred, timeout=60):
    """Runs `ros2 ARGS` until `pred(stdout)` holds: the daemon hears of new graph entities a
    moment after they appear. Returns the last stdout, which the caller asserts on."""
    out = ''
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        out = ros2(domain, *args, check=False).stdout
        if pred(out):
            break
        time.sleep(0.5)
    return out


class Launch:
    """`ros2 launch launch_scripts/nerfpush.launch.py` on a domain, its output in a file."""

    def __init__(self, domain, tmp, env=None, **args):
        self.domain = domain
        self.log = open(tmp / f'ros2_launch_{domain}.log', 'w+')
        argv = ['ros2', 'launch', str(LAUNCH_FILE), *(f'{k}:={v}' for k, v in args.items())]
        # A session of its own, so that a launch that does not stop is killed with its nodes: a
        # killed launch leaves them running, and they loaded every later test.
        self.p = subprocess.Popen(argv, env={**ros_env(domain), **(env or {})}, stdout=self.log, stderr=subprocess.STDOUT, text=True,
                                  start_new_session=True)

    def output(self):
        self.log.flush()
        return open(self.log.name).read()

    def wait_up(self, timeout=300):
        # The launch starts each node when the one before it is ready; the recorder comes last.
        up = wait_for(lambda: set(NODES) <= set(ros2(self.domain, 'node', 'list', check=False).stdout.split()) or self.p.poll() is not None,
                      timeout, step=1.0)
        assert up and self.p.poll() is None, self.output()[-5000:]

    def stop(self):
        """Ctrl-C, as a user stops it; the launch's exit status."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(timeout=90)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait()
        return self.p.returncode


def launch_args(tmp, nerf, dyn, params):
    return dict(object='cube', nerf_model=nerf, dynamics_model=dyn, bin_dir=node_bin('mppi').rsplit('/', 1)[0],
                bag=tmp / 'bag', start='0.5,0,0', params_file=params)


@pytest.fixture(scope='module')
def graph(tmp_path_factory, module_domain):
    nerf, dyn = small_cube_nerf(), small_cube_dynamics()
    tmp = tmp_path_factory.mktemp('ros2_cli')
    params = tmp / 'tuning.yaml'
    params.write_text(yaml.safe_dump(TUNING))
    launch = Launch(module_domain, tmp, **launch_args(tmp, nerf, dyn, params))
    try:
        launch.wait_up()
        yield {'domain': module_domain, 'launch': launch, 'tmp': tmp, 'dynamics': dyn}
    finally:
        launch.stop()
        ros2(module_domain, 'daemon', 'stop', check=False)


def sections(out, head):
    """The YAML messages `ros2 action send_goal` prints after each line `head` (its first line
    indented by four spaces, the rest not), up to the blank line that ends each."""
    return [block.split('\n\n')[0].strip() for block in out.split(head + '\n')[1:]]


def put_object_back(d):
    """The object back at the launch's start (panda_sim's object_reset_pose), and published there."""
    out = ros2(d, 'param', 'set', '/panda_sim', 'object_reset_pose', '[0.5, 0.0, 0.0]').stdout
    assert out.strip() == 'Set parameter successful', out

    def there(out):
        try:
            p = yaml.safe_load(out.split('---')[0])
            return math.dist((p['x'], p['y']), (0.5, 0.0)) < 2e-3 and abs(p['theta']) < 0.02
        except Exception:
            return False
    assert there(ros2_until(d, ['topic', 'echo', '--once', '/object/pose2d'], there, timeout=120))


def test_ros2_node_list_shows_the_launched_graph(graph):
    out = ros2(graph['domain'], 'node', 'list').stdout.split()
    assert sorted(out) == NODES, out
    # And without the daemon, asking the graph directly.
    assert sorted(ros2(graph['domain'], 'node', 'list', '--no-daemon').stdout.split()) == NODES


def test_ros2_topic_list_and_info_name_the_designed_types_and_qos(graph):
    d = graph['domain']
    want = {
        '/object/pose2d': 'geometry_msgs/msg/Pose2D',
        '/surface/contour': 'geometry_msgs/msg/PolygonStamped',
        '/goal_pose': 'geometry_msgs/msg/PoseStamped',
        '/mppi/status': 'nerfpush_msgs/msg/ControllerStatus',
        '/push/request': 'nerfpush_msgs/msg/PushRequest',
        '/robot_description': 'std_msgs/msg/String',
        '/rosout': 'rcl_interfaces/msg/Log',
        '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',
    }
    out = ros2_until(d, ['topic', 'list', '-t'], lambda o: all(t in o for t in want))
    listed = dict(re.findall(r'^(\S+) \[(\S+)\]$', out, re.M))
    assert {t: listed.get(t) for t in want} == want, out
    info = ros2(d, 'topic', 'info', '-v', '/surface/contour').stdout
    assert 'Publisher count: 1' in info and 'Node name: surface_server' in info, info
    assert 'Durability: TRANSIENT_LOCAL' in info and 'Reliability: RELIABLE' in info, info
    pose = ros2(d, 'topic', 'info', '-v', '/object/pose2d').stdout
    assert 'Node name: panda_sim' in pose and 'Durability: VOLATILE' in pose, pose
    # action_sampler, mppi and the recorder hear the pose, each named (the recorder's reader too).
    subs = set(re.findall(r'Node name: (\S+)\nNode namespace: /\nTopic type: \S+\n(?:Topic type hash: \S+\n)?Endpoint type: SUBSCRIPTION', pose))
    assert subs == {'action_sampler', 'mppi', 'recorder'}, pose
    # Every endpoint announces rosidl's hash of its type (in its USER_DATA, as rmw does).
    want = json.loads(subprocess.run([nerfpush_bin(), 'msgs', 'hashes', '--json', 'geometry_msgs/msg/Pose2D'], capture_output=True, text=True, check=True).stdout)
    assert re.findall(r'Topic type hash: (\S+)', pose) == [want['geometry_msgs/msg/Pose2D']] * 4, pose


def test_ros2_topic_echo_once_gets_latched_and_streamed_messages(graph):
    d = graph['domain']
    # /surface/contour was published once, long before: transient local brings it (ros2 topic echo
    # takes the publisher's durability).
    contour = yaml.safe_load(ros2(d, 'topic', 'echo', '--once', '/surface/contour', timeout=60).stdout.split('---')[0])
    assert contour['header']['frame_id'] == 'object' and len(contour['polygon']['points']) == 64, contour
    xs = [p['x'] for p in contour['polygon']['points']]
    assert 0.09 < max(xs) - min(xs) < 0.11, xs  # the 10 cm cube
    urdf = ros2(d, 'topic', 'echo', '--once', '--full-length', '/robot_description', timeout=60).stdout
    assert '<robot' in urdf and 'panda_link0' in urdf, urdf[:500]
    pose = yaml.safe_load(ros2(d, 'topic', 'echo', '--once', '/object/pose2d', timeout=60).stdout.split('---')[0])
    assert set(pose) == {'x', 'y', 'theta'} and 0.2 < pose['x'] < 0.9, pose


def test_ros2_topic_hz_measures_the_pose_stream(graph):
    d = graph['domain']
    p = subprocess.Popen(['ros2', 'topic', 'hz', '/object/pose2d', '--window', '20'], env=ros_env(d), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    # Until it has printed three rates, not for a fixed time: on a loaded machine its start and
    # discovery took more than the 8 s this once waited, and it had printed none.
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, '')), daemon=True)
    reader.start()
    wait_for(lambda: sum('average rate' in line for line in list(lines)) >= 3 or p.poll() is not None, 120)
    p.send_signal(signal.SIGINT)
    try:
        p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
    reader.join(10)
    out = ''.join(lines)
    rates = [float(r) for r in re.findall(r'average rate: ([\d.]+)', out)]
    assert rates, out
    # panda_sim publishes the pose at 10 Hz or more at rest (DESIGN: /object/pose2d).
    assert rates[-1] > 5.0, out


def test_ros2_interface_show_and_service_call_predict(graph):
    d = graph['domain']
    show = ros2(d, 'interface', 'show', 'nerfpush_msgs/srv/PredictBatch').stdout
    assert 'geometry_msgs/Pose2D[] states' in show and 'PushAction[] actions' in show, show
    services = dict(re.findall(r'^(\S+) \[(\S+)\]$', ros2_until(d, ['service', 'list', '-t'], lambda o: '/dynamics/predict' in o), re.M))
    assert services.get('/dynamics/predict') == 'nerfpush_msgs/srv/PredictBatch', services
    assert services.get('/mppi/set_parameters') == 'rcl_interfaces/srv/SetParameters', services
    # Pushed at phi = pi (the -x face) straight at the centre: the cube moves along +x.
    out = ros2(d, 'service', 'call', '/dynamics/predict', 'nerfpush_msgs/srv/PredictBatch',
               '{states: [{x: 0.5, y: 0.0, theta: 0.3}], actions: [{phi: 3.141592653589793, theta: 0.0, length_fraction: 1.0}]}').stdout
    assert 'success=True' in out, out
    x = float(re.search(r'next_states=\[geometry_msgs\.msg\.Pose2D\(x=([-\d.e]+)', out).group(1))
    assert x > 0.5, out
    bad = ros2(d, 'service', 'call', '/dynamics/predict', 'nerfpush_msgs/srv/PredictBatch',
               "{model: residual, states: [{x: 0.5}], actions: [{phi: 0.0}]}").stdout
    assert 'success=False' in bad and 'no residual model' in bad, bad


def test_ros2_param_list_get_set_describe_and_refusal(graph):
    d = graph['domain']
    listed = ros2(d, 'param', 'list', '/mppi').stdout.split()
    tuning = {'samples', 'horizon_steps', 'temperature', 'noise_sigma', 'terminal_weight', 'iterations', 'max_pushes',
              'position_tolerance_m', 'angle_tolerance_rad', 'seed', 'use_sim_time'}
    assert tuning <= set(listed), tuning - set(listed)
    # The launch's parameters file set these.
    assert ros2(d, 'param', 'get', '/mppi', 'samples').stdout.strip() == 'Integer value is: 300'
    assert ros2(d, 'param', 'get', '/mppi', 'max_pushes').stdout.strip() == 'Integer value is: 4'
    assert ros2(d, 'param', 'get', '/mppi', 'noise_sigma').stdout.strip() == 'Double values are: [1.0, 0.6, 0.3]'
    try:
        assert ros2(d, 'param', 'set', '/mppi', 'samples', 200).stdout.strip() == 'Set parameter successful'
        assert ros2(d, 'param', 'get', '/mppi', 'samples').stdout.strip() == 'Integer value is: 200'
        # A refusal goes to stderr, with the node's reason.
        bad = ros2(d, 'param', 'set', '/mppi', 'samples', 0).stderr
        assert 'Setting parameter failed' in bad and 'samples 0 is not in [1, 100000]' in bad, bad
        ro = ros2(d, 'param', 'set', '/mppi', 'seed', 9).stderr
        assert 'Setting parameter failed' in ro and 'read-only' in ro, ro
        assert ros2(d, 'param', 'get', '/mppi', 'samples').stdout.strip() == 'Integer value is: 200'
    finally:
        ros2(d, 'param', 'set', '/mppi', 'samples', 300)
    # Described with the range the refusal above names, and what each is.
    desc = ros2(d, 'param', 'describe', '/mppi', 'samples', 'temperature', 'seed').stdout
    assert ('Parameter name: samples\n  Type: integer\n  Description: K: rollouts sampled per MPPI update\n  Constraints:\n'
            '    Min value: 1\n    Max value: 100000\n') in desc, desc
    assert ('Parameter name: temperature\n  Type: double\n  Description: lambda: the softmax temperature of the rollouts\' costs\n'
            '  Constraints:\n    Min value: 0.0\n    Max value: 1000000.0\n    Additional constraints: greater than 0\n') in desc, desc
    assert 'Parameter name: seed\n  Type: integer\n' in desc and '    Read only: true\n' in desc.split('Parameter name: seed')[1], desc
    surface = ros2(d, 'param', 'describe', '/surface_server', 'resolution').stdout
    assert 'Description: grid cells per side of the slice' in surface and 'Min value: 16\n    Max value: 2048' in surface, surface
    assert {'points', 'resolution', 'tau', 'z_m'} <= set(ros2(d, 'param', 'list', '/surface_server').stdout.split())
    assert {'squeeze_check', 'stale_position_m', 'stale_angle_rad'} <= set(ros2(d, 'param', 'list', '/action_sampler').stdout.split())


def test_ros2_param_dump_is_fed_back_with_params_file(graph, tmp_path):
    # `ros2 param dump /mppi` after a change, then that file given back: to `ros2 param load` on
    # the running node, and to a new mppi started as `ros2 run` would (`--ros-args --params-file`).
    d = graph['domain']
    before = ros2(d, 'param', 'get', '/mppi', 'temperature').stdout.strip().removeprefix('Double value is: ')
    try:
        assert ros2(d, 'param', 'set', '/mppi', 'temperature', 0.25).stdout.strip() == 'Set parameter successful'
        dump = ros2(d, 'param', 'dump', '/mppi').stdout
        doc = yaml.safe_load(dump)
        params = doc['/mppi']['ros__parameters']
        assert params['temperature'] == 0.25 and params['samples'] == 300 and params['max_pushes'] == 4, dump
        f = tmp_path / 'mppi.yaml'
        f.write_text(dump)
        ros2(d, 'param', 'set', '/mppi', 'temperature', 0.5)
        assert ros2(d, 'param', 'get', '/mppi', 'temperature').stdout.strip() == 'Double value is: 0.5'
        loaded = ros2(d, 'param', 'load', '/mppi', f).stdout
        assert 'Set parameter temperature successful' in loaded, loaded
        assert ros2(d, 'param', 'get', '/mppi', 'temperature').stdout.strip() == 'Double value is: 0.25'
    finally:
        ros2(d, 'param', 'set', '/mppi', 'temperature', before, check=False)
    # A fresh mppi on a domain of its own, from the dump alone.
    lease = DomainLease()
    p = None
    try:
        env = ros_env(lease.id)
        p = subprocess.Popen([node_bin('mppi'), '--model', graph['dynamics'], '--ros-args', '--params-file', f], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        got = ros2_until(lease.id, ['param', 'get', '/mppi', 'temperature', '--no-daemon'], lambda o: 'value is' in o, timeout=60)
        assert got.strip() == 'Double value is: 0.25', got + (p.stderr.read() if p.poll() is not None else '')
        assert ros2(lease.id, 'param', 'get', '/mppi', 'samples', '--no-daemon').stdout.strip() == 'Integer value is: 300'
        assert ros2(lease.id, 'param', 'dump', '/mppi', '--no-daemon').stdout == dump
    finally:
        if p is not None:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=30)
        lease.release()


def test_ros2_node_info_lists_what_mppi_offers(graph):
    info = ros2(graph['domain'], 'node', 'info', '/mppi').stdout
    sections = {}
    current = None
    for line in info.splitlines():
        if line.strip().endswith(':') and not line.startswith('    '):
            current = line.strip()[:-1]
            sections[current] = []
        elif current and line.strip():
            sections[current].append(line.strip())
    assert '/goal_pose: geometry_msgs/msg/PoseStamped' in sections['Subscribers'], info
    assert '/mppi/status: nerfpush_msgs/msg/ControllerStatus' in sections['Publishers'], info
    assert '/push_to_goal: nerfpush_msgs/action/PushToGoal' in sections['Action Servers'], info
    assert '/mppi/set_parameters: rcl_interfaces/srv/SetParameters' in sections['Service Servers'], info


def test_ros2_action_list_info_and_send_goal_with_feedback(graph):
    d = graph['domain']
    listed = ros2_until(d, ['action', 'list', '-t'], lambda o: '/push_to_goal' in o)
    assert '/push_to_goal [nerfpush_msgs/action/PushToGoal]' in listed, listed
    info = ros2(d, 'action', 'info', '/push_to_goal').stdout
    assert 'Action servers: 1' in info and '/mppi' in info, info
    put_object_back(d)
    out = ros2(d, 'action', 'send_goal', '--feedback', '/push_to_goal', 'nerfpush_msgs/action/PushToGoal',
               '{goal: {x: 0.56, y: 0.04, theta: 0.3}, max_pushes: 2}', timeout=300).stdout
    assert 'Goal accepted with ID:' in out, out
    feedback = [yaml.safe_load(f) for f in sections(out, 'Feedback:')]
    result = yaml.safe_load(sections(out, 'Result:')[0])
    # One feedback per push, counting up; the result's pose is the last feedback's.
    assert [f['pushes_used'] for f in feedback] == list(range(1, result['pushes_used'] + 1)), out
    assert 1 <= result['pushes_used'] <= 2 and result['state'] in (2, 3), result
    assert feedback[-1]['pose'] == result['final_pose'], out
    assert re.search(r'Goal finished with status: (SUCCEEDED|ABORTED)', out), out
    refused = ros2(d, 'action', 'send_goal', '/push_to_goal', 'nerfpush_msgs/action/PushToGoal', '{goal: {x: 2.0, y: 0.0}}',
                   timeout=120).stdout
    assert 'off the table' in refused and 'Goal finished with status: ABORTED' in refused, refused


def test_ros2_topic_pub_goal_pose_runs_an_episode_seen_on_mppi_status(graph):
    d = graph['domain']
    put_object_back(d)
    statuses = subprocess.Popen(['ros2', 'topic', 'echo', '/mppi/status', '--field', 'state'], env=ros_env(d),
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(3)  # the echo subscribed
        # yaw -0.2: quaternion (0, 0, sin(-0.1), cos(-0.1)), as RViz's 2D Goal Pose sends it.
        # One message from a brand-new publisher, once mppi and the recorder are matched (`-w 2`;
        # the default `-w 1` may be met by the recorder alone, and a volatile writer owes a
        # reader matched later nothing).
        ros2(d, 'topic', 'pub', '--once', '-w', 2, '/goal_pose', 'geometry_msgs/msg/PoseStamped',
             '{header: {frame_id: world}, pose: {position: {x: 0.55, y: -0.03}, orientation: {z: -0.09983341664682815, w: 0.9950041652780258}}}')
        goal = yaml.safe_load(ros2_until(d, ['topic', 'echo', '--once', '/mppi/status', '--field', 'goal'],
                                         lambda o: '0.55' in o, timeout=60).split('---')[0])
        assert math.isclose(goal['x'], 0.55) and math.isclose(goal['theta'], -0.2, abs_tol=1e-9), goal
        # Running (1), then done: succeeded (2) or failed (3) within the 4 pushes of the fixture.
        end = time.monotonic() + 300
        seen = []
        while time.monotonic() < end and not (1 in seen and seen[-1] in (2, 3)):
            line = statuses.stdout.readline()
            if line.strip().isdigit():
                seen.append(int(line))
        assert 1 in seen and seen[-1] in (2, 3), seen
    finally:
        statuses.send_signal(signal.SIGINT)
        statuses.wait(timeout=30)


def test_ros2_topic_pub_once_reaches_our_subscriber_every_time(procs):
    # `ros2 topic pub --once` (Fast DDS) waits for one matched subscriber, writes once and exits.
    # Its writer's HEARTBEAT and DATA can reach our reader before our discovery has processed the
    # writer's announcement, sent in the same burst; RustDDS dropped them and matched the writer a
    # millisecond later with nothing left to ask for, and the message was lost (9 % of 56 tries by
    # hand). The reader now keeps what an unmatched writer sent it by name and takes it on
    # matching (vendor/rustdds/NERFPUSH_PATCH.md, change 11).
    tries = 12
    echo = procs.start('topic', 'echo', '/goal_pose', 'geometry_msgs/msg/PoseStamped', '--count', str(tries), '--timeout', '300')
    time.sleep(2)
    for i in range(tries):
        ros2(procs.domain, 'topic', 'pub', '--once', '/goal_pose', 'geometry_msgs/msg/PoseStamped',
             '{header: {frame_id: world}, pose: {position: {x: 0.6, y: %d.0}}}' % i)
        time.sleep(0.2)
    try:
        out, _ = echo.communicate(timeout=30)  # it exits at its last message
    except subprocess.TimeoutExpired:
        echo.kill()
        out, _ = echo.communicate()
    ys = [json.loads(line)['pose']['position']['y'] for line in out.splitlines() if line.strip()]
    assert ys == [float(i) for i in range(tries)], ys


def test_ros2_launch_a_goal_by_send_goal_and_ctrl_c_print_no_warn_or_error(tmp_path):
    # A second launch with every node at INFO, a goal through `ros2 action send_goal`, then Ctrl-C:
    # the nodes print no WARN or ERROR line, the launch ends cleanly, and the bag is whole.
    nerf, dyn = small_cube_nerf(), small_cube_dynamics()
    params = tmp_path / 'tuning.yaml'
    params.write_text(yaml.safe_dump(TUNING))
    lease = DomainLease()
    launch = Launch(lease.id, tmp_path, env={'RUST_LOG': 'info'}, **launch_args(tmp_path, nerf, dyn, params))
    try:
        launch.wait_up()
        out = ros2(lease.id, 'action', 'send_goal', '/push_to_goal', 'nerfpush_msgs/action/PushToGoal',
                   '{goal: {x: 0.56, y: 0.04, theta: 0.3}, max_pushes: 1}', timeout=300).stdout
        assert 'Goal accepted' in out and re.search(r'Goal finished with status: (SUCCEEDED|ABORTED)', out), out
        # Idle a while as a user's graph does: every reader's notification socket fills within
        # seconds, and rustdds logged each further sample at INFO (vendor/rustdds/NERFPUSH_PATCH.md,
        # change 13) until the launch no longer stopped on Ctrl-C.
        time.sleep(15)
        assert launch.stop() == 0, launch.output()[-5000:]
    finally:
        launch.stop()
        ros2(lease.id, 'daemon', 'stop', check=False)
        lease.release()
    text = launch.output()
    # The nodes did talk at INFO (so the count is of real output).
    assert 'INFO' in text and 'push 1' in text, text[-3000:]
    # Nor do they repeat a line per sample at INFO.
    assert 'PollEventSender' not in text, [line for line in text.splitlines() if 'PollEventSender' in line][:5]
    # launch's own notice of the Ctrl-C ("[WARNING] [launch]: user interrupted") is the user's doing.
    loud = [line for line in loud_lines(text) + [line for line in text.splitlines() if '[ERROR]' in line or '[WARNING]' in line]
            if 'user interrupted with ctrl-c' not in line]
    assert loud == [], '\n'.join(loud[:20])
    bag = subprocess.run([node_bin('nerfpush'), 'bag', 'info', str(tmp_path / 'bag'), '--json'], capture_output=True, text=True, timeout=60)
    assert bag.returncode == 0 and '/push/result' in bag.stdout, bag.stdout + bag.stderr
