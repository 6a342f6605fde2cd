"""`nerfpush replay-check`: a run recorded by `nerfpush run` (mppi on the graph path, the
dynamics node publishing its service events) is replayed node by node through the libraries;
every recorded output must come out again, and a replay with other settings must not."""
import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from bag_readers import check_bag, schemas
from conftest import ROOT, nerfpush_bin
from fixtures import small_cube_dynamics, small_cube_nerf



@pytest.fixture(scope='module')
def run_bag(tmp_path_factory, module_domain):
    nerf = small_cube_nerf()
    dyn = small_cube_dynamics()
    tmp = tmp_path_factory.mktemp('replay')
    desc = yaml.safe_load((ROOT / 'launch_scripts' / 'graph.yaml').read_text())
    cfg = tmp / 'mppi.yaml'
    cfg.write_text(yaml.safe_dump({'mppi': {'samples': 200, 'seed': 7}, 'episode': {'max_pushes': 3}}))
    for n in desc['nodes']:
        if n['name'] == 'mppi':
            # The graph path: rollouts through /dynamics/predict, whose calls are recorded.
            # The samples as a ROS parameter on the command line, over the config file's: replay
            # takes it from the recorded /parameter_events, as the node took it.
            n['arguments'] = ['--remote', 'absolute', '--r-g', '0.04', '--config', str(cfg), '--ros-args', '-p', 'samples:=150']
        if n['name'] == 'dynamics':
            n['arguments'] += ['--service-events']
    (tmp / 'graph.yaml').write_text(yaml.safe_dump(desc))
    r = subprocess.run([nerfpush_bin(), 'run', '--object', 'cube', '--goal', '0.58,0.05,0.3', '--max-pushes', '3', '--config', str(tmp / 'graph.yaml'),
                        '--nerf-model', str(nerf), '--dynamics-model', str(dyn), '--bag-dir', str(tmp / 'bags'), '--json'],
                       env={**os.environ, 'ROS_DOMAIN_ID': str(module_domain), 'RUST_LOG': 'warn'}, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-4000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['pushes_used'] >= 1, out
    return Path(out['bag'])


def replay(bag, node, *extra):
    r = subprocess.run([nerfpush_bin(), 'replay-check', str(bag), '--node', node, '--json', *extra], capture_output=True, text=True, timeout=300)
    lines = [line for line in r.stdout.splitlines() if line.startswith('{')]
    return r.returncode, (json.loads(lines[-1]) if lines else None), r.stderr


@pytest.mark.parametrize('node', ['mppi', 'action_sampler', 'dynamics'])
def test_every_recorded_output_replays_exactly(run_bag, node):
    extra = []
    if node == 'mppi':
        # It ran on the graph path; its replay rolls out in process through the model the
        # dynamics node served, with the rest of its arguments as launched.
        launched = json.loads((run_bag / 'launch.json').read_text())
        dyn_args = next(n['arguments'] for n in launched['nodes'] if n['name'] == 'dynamics')
        mppi_args = next(n['arguments'] for n in launched['nodes'] if n['name'] == 'mppi')
        extra = ['--', '--model', dyn_args[dyn_args.index('--model') + 1], *[a for a in mppi_args if a not in ('--remote', 'absolute')]]
    rc, report, err = replay(run_bag, node, *extra)
    assert rc == 0 and report, err[-3000:]
    assert report['checked'] >= 1 and report['mismatches'] == 0, report
    if node == 'dynamics':
        # MPPI asks K x H states per call, a call per iteration per push.
        assert report['checked'] >= 3, report


def type_hashes():
    r = subprocess.run([nerfpush_bin(), 'msgs', 'hashes', '--json'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_the_run_bag_has_every_schema_and_hash_and_decodes(run_bag):
    # Every channel with its schema and rosidl's hash (the action's feedback and status,
    # /rosout, /parameter_events and the service events among them); mcap-ros2-support decodes
    # every message of a rosidl-named type. rosbags opens the evaluation's bags (test_eval.py):
    # this one has service events, which it cannot read.
    counts, _ = check_bag(run_bag, type_hashes())
    for topic in ('/push_to_goal/_action/status', '/push/request', '/mppi/status'):
        assert counts.get(topic, 0) >= 1, (topic, counts)
    recorded = schemas(run_bag)
    for topic in ('/rosout', '/parameter_events', '/push_to_goal/_action/feedback', '/dynamics/predict/_service_event'):
        assert topic in recorded, (topic, sorted(recorded))


def test_a_replay_with_another_seed_or_push_height_differs(run_bag):
    launched = json.loads((run_bag / 'launch.json').read_text())
    dyn_args = next(n['arguments'] for n in launched['nodes'] if n['name'] == 'dynamics')
    model = dyn_args[dyn_args.index('--model') + 1]
    rc, report, _ = replay(run_bag, 'mppi', '--', '--model', model, '--r-g', '0.04', '--samples', '200', '--seed', '8')
    assert rc != 0 and report['mismatches'] >= 1, report
    rc, report, _ = replay(run_bag, 'action_sampler', '--', '--push-z', '0.03')
    assert rc != 0 and report['mismatches'] >= 1, report


def test_a_bag_without_launch_record_or_calls_is_a_clear_error(tmp_path):
    r = subprocess.run([nerfpush_bin(), 'replay-check', str(tmp_path), '--node', 'mppi'], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and 'launch.json' in r.stderr, r.stderr


def test_the_launch_ros_file_starts_what_nerfpush_launch_started(run_bag):
    # The description's node list, from its pure part, against the launch record of the same
    # run (test_ros2_cli.py runs the description itself with `ros2 launch`).
    import ast
    import importlib.util
    path = ROOT / 'launch_scripts' / 'nerfpush.launch.py'
    spec = importlib.util.spec_from_file_location('nerfpush_launch', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    launched = json.loads((run_bag / 'launch.json').read_text())
    description = run_bag.parent.parent / 'graph.yaml'
    got = [(name, exe, args) for name, exe, args, _ in mod.commands(launched['variables'], description)]
    want = [(n['name'], n['executable'], n['arguments']) for n in launched['nodes']]
    assert got == want
    # Defaults as `nerfpush launch` fills them: the object's push height to the last digit.
    assert mod.variables({'object': 'cube'})['push_z'] == launched['variables']['push_z']
    names = {n.id for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Name)}
    imports = {a.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert {'Node', 'LaunchDescription', 'OnProcessExit', 'Shutdown'} <= imports and 'Node' in names
