"""The whole graph as a ROS 2 user meets it: `nerfpush launch` starts the five nodes and the
recorder as separate processes, and the rclpy examples in examples/rclpy/ (real rclpy on Fast
DDS, the colcon-built nerfpush_msgs) drive it: the /push_to_goal action with feedback, result and
cancel, /goal_pose with /mppi/status, /dynamics/predict, /surface/get_surface, and a push through
/push/request. Runs on CI-sized models (tests/interop/fixtures.py)."""
import json
import math
import signal
import subprocess
import sys
import threading
import time

import pytest
import yaml

from conftest import ROOT, Procs, Ros, json_lines, nerfpush_bin, stderr_of, wait_for
from fixtures import small_cube_dynamics, small_cube_nerf
from rclpy_env import ros_env

EXAMPLES = ROOT / 'examples' / 'rclpy'
DOMAIN = None  # the graph fixture's leased domain


def example(name, *args, timeout=300):
    return subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], env=ros_env(DOMAIN), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def graph(tmp_path_factory, module_domain):
    global DOMAIN
    DOMAIN = module_domain
    nerf = small_cube_nerf()
    dyn = small_cube_dynamics()
    tmp = tmp_path_factory.mktemp('graph')
    # The shipped description, with a 4-push budget and K = 300 so that episodes are short on CI.
    desc = yaml.safe_load((ROOT / 'launch_scripts' / 'graph.yaml').read_text())
    cfg = tmp / 'mppi.yaml'
    cfg.write_text(yaml.safe_dump({'mppi': {'samples': 300}, 'episode': {'max_pushes': 4}}))
    for n in desc['nodes']:
        if n['name'] == 'mppi':
            n['arguments'] += ['--config', str(cfg)]
    (tmp / 'graph.yaml').write_text(yaml.safe_dump(desc))
    procs = Procs(DOMAIN)
    p = procs.start('launch', '--object', 'cube', '--config', tmp / 'graph.yaml', '--nerf-model', nerf, '--dynamics-model', dyn,
                    '--bag-dir', tmp / 'bags', '--start', '0.5,0,0')
    up = wait_for(lambda: 'the graph is up' in stderr_of(p) or p.poll() is not None, 300, step=0.5)
    assert up and p.poll() is None, stderr_of(p)[-4000:]
    yield {'launch': p, 'bags': tmp / 'bags', 'dir': tmp}
    procs.stop()


START = (0.5, 0.0, 0.0)  # the launch's --start


def object_at_start(timeout=120):
    """Puts the object back at the launch's start and waits until panda_sim publishes it there (a
    push under way ends first), so that an episode starts alike whatever the tests before it left:
    with the order shuffled, the Ctrl-C tests found the object already at their goal."""
    from geometry_msgs.msg import Pose2D
    ros = Ros(DOMAIN)
    try:
        poses = ros.collect(Pose2D, '/object/pose2d')
        r = example('set_reset_pose.py', *START, '--json')
        assert r.returncode == 0, r.stdout + r.stderr
        n = len(poses)
        there = lambda: any(math.dist((p.x, p.y), START[:2]) < 2e-3 and abs(p.theta - START[2]) < 0.02 for p in poses[n:])  # noqa: E731
        assert ros.spin_until(there, timeout), [(p.x, p.y, p.theta) for p in poses[-3:]]
    finally:
        ros.close()


def test_push_to_goal_action_gives_feedback_and_a_result(graph):
    object_at_start()
    r = example('push_to_goal.py', 0.56, 0.04, 0.3, '--max-pushes', 3, '--json')
    assert r.returncode in (0, 1), r.stderr
    lines = json_lines(r.stdout)
    feedback = [line['feedback'] for line in lines if 'feedback' in line]
    result = [line['result'] for line in lines if 'result' in line]
    assert len(result) == 1, r.stdout
    res = result[0]
    assert res['state'] in ('SUCCEEDED', 'FAILED'), res
    assert 1 <= res['pushes_used'] <= 3, res
    # One feedback per push, counting up; the result's pose is the last one's.
    assert [f['pushes_used'] for f in feedback] == list(range(1, res['pushes_used'] + 1)), feedback
    last = feedback[-1]
    assert math.dist((last['pose']['x'], last['pose']['y']), (res['final_pose']['x'], res['final_pose']['y'])) < 1e-9
    assert abs(math.hypot(res['final_pose']['x'] - 0.56, res['final_pose']['y'] - 0.04) - res['position_error_m']) < 1e-6
    # rclpy's GoalStatus: 4 succeeded, 6 aborted.
    assert res['goal_status'] == (4 if res['state'] == 'SUCCEEDED' else 6), res


@pytest.mark.parametrize('goal, says', [
    ((float('nan'), 0.0, 0.0), 'not finite'),
    ((2.0, 0.0, 0.0), 'off the table'),
    ((0.1, 0.0, 0.0), 'out of reach'),
])
def test_a_bad_goal_is_refused_with_its_reason_in_the_result(graph, goal, says):
    r = example('push_to_goal.py', *goal, '--json')
    assert r.returncode == 1, r.stderr
    res = [line['result'] for line in json_lines(r.stdout) if 'result' in line][0]
    assert res['state'] == 'REFUSED' and says in res['reason'] and res['pushes_used'] == 0, res
    assert res['goal_status'] == 6, res


@pytest.mark.parametrize('moment', ['accepted', 'first feedback', 'mid-push'])
def test_ctrl_c_cancels_the_goal(graph, moment):
    """A SIGINT at any moment after the goal is accepted cancels it: right after the acceptance,
    right after the first feedback, and 50 ms after it (the next push under way)."""
    object_at_start()
    # Tolerances no episode meets in a few pushes (0.1 mm, 1 mrad): with the default ones the cube
    # reached this goal in 2 pushes once, the result came before the signal, and nothing was left
    # to cancel.
    p = subprocess.Popen([sys.executable, str(EXAMPLES / 'push_to_goal.py'), '0.4', '-0.1', '-0.8', '--max-pushes', '30',
                          '--position-tolerance', '1e-4', '--angle-tolerance', '1e-3', '--json'],
                         env=ros_env(DOMAIN), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The lines as they come, read by a thread, so the count at the signal is what had come.
    lines = []

    def read():
        for line in iter(p.stdout.readline, ''):
            lines.append(line)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    want = 'accepted' if moment == 'accepted' else 'feedback'
    assert wait_for(lambda: any(want in line for line in lines) or p.poll() is not None, 120), ''.join(lines)
    assert p.poll() is None, ''.join(lines) + p.stderr.read()
    if moment == 'mid-push':
        time.sleep(0.05)
    pushes_at_signal = max([json.loads(line)['feedback']['pushes_used'] for line in list(lines) if 'feedback' in line] or [0])
    p.send_signal(signal.SIGINT)
    # Not communicate(): it would read stdout too, racing the reader thread for the result line.
    p.wait(timeout=120)
    reader.join(10)
    err = p.stderr.read()
    res = [line['result'] for line in json_lines(''.join(lines)) if 'result' in line]
    assert res and res[0]['state'] == 'CANCELED' and res[0]['goal_status'] == 5, ''.join(lines) + err
    # Canceled where it was: at most the push under way when the signal came, and one whose
    # feedback was on its way, were finished.
    assert res[0]['pushes_used'] <= pushes_at_signal + 2, (pushes_at_signal, res[0])
    assert p.returncode == 1, err


def test_goal_pose_publisher_runs_an_episode_reported_on_mppi_status(graph):
    r = example('goal_pose.py', 0.55, -0.03, -0.2, '--timeout', 240)
    assert r.returncode in (0, 1), r.stdout + r.stderr
    assert 'running' in r.stdout and ('SUCCEEDED' in r.stdout or 'FAILED after 4 pushes' in r.stdout), r.stdout
    bad = example('goal_pose.py', 0.5, 0.0, 0.0, '--frame', 'panda_link0', '--timeout', 30)
    assert bad.returncode == 1 and 'refused' in bad.stdout and 'world' in bad.stdout, bad.stdout + bad.stderr


def test_mppi_tuning_is_listed_set_refused_and_applied_from_rclpy(graph):
    # What `ros2 param list/get/set /mppi` do, through rcl_interfaces' services: the controller's
    # tuning is there with the values the node started with (the fixture's config file: K = 300,
    # 4 pushes), an out-of-range value is refused with the reason, and an accepted one is the
    # next episode's.
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters
    ros = Ros(DOMAIN)

    def set_int(name, v):
        return ros.set_parameter('/mppi', name, ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v))
    try:
        listed = set(ros.call(ListParameters, '/mppi/list_parameters', ListParameters.Request()).result.names)
        tuning = {'samples', 'horizon_steps', 'temperature', 'noise_sigma', 'terminal_weight', 'iterations', 'reach_penalty',
                  'idle_penalty', 'tip_penalty', 'max_pushes', 'max_refusals', 'position_tolerance_m', 'angle_tolerance_rad', 'seed', 'r_g'}
        assert tuning <= listed, tuning - listed
        got = ros.call(GetParameters, '/mppi/get_parameters', GetParameters.Request(names=['samples', 'max_pushes', 'noise_sigma'])).values
        assert (got[0].integer_value, got[1].integer_value, list(got[2].double_array_value)) == (300, 4, [1.0, 0.6, 0.3])
        bad = set_int('samples', 0)
        assert not bad.successful and 'samples 0 is not in [1, 100000]' in bad.reason, bad
        ro = set_int('seed', 9)
        assert not ro.successful and 'read-only' in ro.reason, ro
        ok = set_int('max_pushes', 1)
        assert ok.successful, ok.reason
        object_at_start()
        r = example('goal_pose.py', 0.62, -0.1, -0.6, '--timeout', 240)
        assert r.returncode in (0, 1), r.stdout + r.stderr
        assert 'push  1/1' in r.stdout and 'after 1 pushes' in r.stdout, r.stdout
    finally:
        assert set_int('max_pushes', 4).successful
        ros.close()


def test_the_surface_slice_is_set_from_rclpy_and_the_contour_republished(graph):
    # `ros2 param set /surface_server points 32` through /surface_server/set_parameters: the
    # latched /surface/contour comes again with 32 points; a resolution out of range is refused.
    from geometry_msgs.msg import PolygonStamped
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import ListParameters
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    ros = Ros(DOMAIN)

    def set_int(name, v):
        return ros.set_parameter('/surface_server', name, ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v))
    try:
        listed = set(ros.call(ListParameters, '/surface_server/list_parameters', ListParameters.Request()).result.names)
        assert {'z_m', 'tau', 'resolution', 'points'} <= listed, listed
        bad = set_int('resolution', 0)
        assert not bad.successful and 'resolution 0 is not in [16, 2048]' in bad.reason, bad
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        contours = ros.collect(PolygonStamped, '/surface/contour', latched)
        assert ros.spin_until(lambda: contours and len(contours[-1].polygon.points) == 64, 30), [len(c.polygon.points) for c in contours]
        assert set_int('points', 32).successful
        assert ros.spin_until(lambda: len(contours[-1].polygon.points) == 32, 30), [len(c.polygon.points) for c in contours]
    finally:
        assert set_int('points', 64).successful
        ros.close()


def test_action_sampler_checks_are_set_and_refused_from_rclpy(graph):
    # action_sampler's checks as parameters: the squeeze check and the stale request's tolerances
    # are settable (out of range refused with the reason), its seed read-only.
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters
    ros = Ros(DOMAIN)

    def set_(name, value):
        return ros.set_parameter('/action_sampler', name, value)
    double = lambda x: ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)  # noqa: E731
    boolean = lambda b: ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=b)  # noqa: E731
    try:
        got = ros.call(GetParameters, '/action_sampler/get_parameters', GetParameters.Request(names=['squeeze_check', 'stale_position_m', 'stale_angle_rad'])).values
        assert (got[0].bool_value, got[1].double_value, got[2].double_value) == (True, 0.02, 0.1)
        bad = set_('stale_position_m', double(0.0))
        assert not bad.successful and 'stale_position_m 0 is not in (0, 1]' in bad.reason, bad
        assert set_('stale_angle_rad', double(0.2)).successful
        assert set_('squeeze_check', boolean(False)).successful
        got = ros.call(GetParameters, '/action_sampler/get_parameters', GetParameters.Request(names=['squeeze_check', 'stale_angle_rad'])).values
        assert (got[0].bool_value, got[1].double_value) == (False, 0.2)
        ro = set_('seed', ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=3))
        assert not ro.successful and 'read-only' in ro.reason, ro
    finally:
        assert set_('squeeze_check', boolean(True)).successful
        assert set_('stale_angle_rad', double(0.1)).successful
        ros.close()


def test_dynamics_predict_from_rclpy(graph):
    r = example('predict.py', 0.5, 0.0, 0.3, math.pi, 0.0, 1.0, '--batch', 1000, '--json')
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out['success'] and len(out['next_states']) == 1000
    assert all(s == out['next_states'][0] for s in out['next_states'])
    # Pushed at phi = pi (the -x face) straight at the centre: the cube moves along +x.
    assert out['next_states'][0]['x'] > 0.5
    # The model's tip head answers too, one probability per pair: the cube never tipped in its
    # collection, so it is near zero.
    tips = out['tip_probabilities']
    assert len(tips) == 1000 and all(0.0 <= p < 0.05 for p in tips), tips[:3]
    bad = example('predict.py', 0.5, 0.0, 0.3, math.pi, 0.0, 1.0, '--model', 'residual', '--json')
    assert bad.returncode == 1 and 'no residual model' in json.loads(bad.stdout)['message'], bad.stdout
    nan = example('predict.py', float('nan'), 0.0, 0.3, 0.0, 0.0, 1.0, '--json')
    assert nan.returncode == 1 and 'invalid' in json.loads(nan.stdout)['message'], nan.stdout


def test_get_surface_from_rclpy(graph):
    r = example('get_surface.py', '--z', 0.05, '--json')
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads(r.stdout)
    assert s['success'] and s['frame_id'] == 'object' and len(s['points']) == 64
    assert abs(s['width_m'] - 0.1) < 0.012 and abs(s['length_m'] - 0.1) < 0.012, s
    assert abs(s['r_g'] - math.sqrt((s['width_m'] ** 2 + s['length_m'] ** 2) / 12)) < 1e-9
    bad = example('get_surface.py', '--z', float('nan'), '--json')
    assert bad.returncode == 1 and not json.loads(bad.stdout)['success'], bad.stdout


def test_a_push_through_the_sampler_from_rclpy(graph):
    object_at_start()
    r = example('send_push.py', math.pi, 0.0, 0.4, '--json')
    assert r.returncode in (0, 1) and r.stdout, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out['outcome'] == 'OK', out
    assert out['pose_after'][0] - out['pose_before'][0] > 0.01, out
    bad = example('send_push.py', 0.0, 3.0, 0.4, '--json')
    out = json.loads(bad.stdout)
    assert bad.returncode == 1 and out['outcome'] == 'REFUSED' and 'theta' in out['reason'], out


def test_set_reset_pose_from_rclpy(graph):
    bad = example('set_reset_pose.py', 5.0, 0.0, 0.0, '--json')
    out = json.loads(bad.stdout)
    assert bad.returncode == 1 and not out['successful'] and 'table' in out['reason'], bad.stdout + bad.stderr
    r = example('set_reset_pose.py', 0.5, 0.0, 0.0, '--json')
    assert r.returncode == 0 and json.loads(r.stdout)['successful'], r.stdout + r.stderr


def test_the_run_is_recorded(graph):
    # Every node is still up, and the bag holds an episode's status and pushes: one of its own,
    # since with the order shuffled this test may come first.
    assert graph['launch'].poll() is None, stderr_of(graph['launch'])[-3000:]
    object_at_start()
    r = example('push_to_goal.py', 0.56, 0.04, 0.3, '--max-pushes', 1, '--json')
    assert r.returncode in (0, 1), r.stderr
    bags = list(graph['bags'].iterdir())
    assert len(bags) == 1, bags
    want = ('/mppi/status', '/push/request', '/push/command', '/push/result', '/object/pose2d')
    seen = {}

    def recorded():
        r = subprocess.run([nerfpush_bin(), 'bag', 'info', str(bags[0]), '--json'], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        seen.update({t['name']: t['count'] for t in json.loads(r.stdout)['topics']})
        return all(seen.get(t, 0) > 0 for t in want)
    # The recorder writes chunk by chunk: what it has is on disk within its flush interval.
    assert wait_for(recorded, 120, step=2), seen
