"""`nerfpush eval` as a measuring instrument: run as a user runs it, on CI-sized models of two
objects, the same seed gives byte-identical trials (starts, goals, every push, final poses and
states; wall times aside), and so do two graphs side by side (`--jobs 2`). Bad arguments are
refused with the reason."""
import json
import os
import subprocess
from pathlib import Path

import pytest

from bag_readers import check_bag
from conftest import DomainLease, loud_lines, nerfpush_bin
from fixtures import small_cube_dynamics, small_dynamics, small_nerf

OBJECTS = ['cube', 'link7']


@pytest.fixture(scope='module')
def models():
    nerf = {o: small_nerf(o) for o in OBJECTS}
    dyn = {'cube': small_cube_dynamics(), 'link7': small_dynamics('link7')}
    spec = lambda m: ','.join(f'{o}={p}' for o, p in m.items())  # noqa: E731
    return spec(nerf), spec(dyn)


def env():
    e = dict(os.environ)
    e.setdefault('RUST_LOG', 'warn')
    return e


def trials(report):
    """Every object's trials without their wall times."""
    return {o: [{k: v for k, v in t.items() if k != 'wall_s'} for t in r['runs']] for o, r in report['objects'].items()}


# Once open: a trial now and then differed between runs, first right after a refused push (mppi
# planned from the newest pose heard, timing); it now plans from the refusal's pose.
def test_the_same_seed_gives_the_same_trials_with_one_graph_or_two(models, tmp_path):
    lease = DomainLease(2)
    try:
        first, text = evaluate_with(models, tmp_path, 'first', lease.id)
        again, _ = evaluate_with(models, tmp_path, 'again', lease.id)
        two, _ = evaluate_with(models, tmp_path, 'two_jobs', lease.id, '--jobs', '2')
    finally:
        lease.release()
    for o in OBJECTS:
        r = first['objects'][o]
        assert r['finished'] == r['trials'] == 3 and r['error'] is None, r
        assert len(r['success_interval_95']) == 2 and 0 <= r['success_interval_95'][0] <= r['success_rate'] <= r['success_interval_95'][1] <= 1
        assert sum(r['failures'].values()) == 3 - r['successes'], r['failures']
        assert o in text and 'succeeded' in text
    # The trials did something: pushes were made and logged.
    assert sum(len(t['push_log']) for ts in trials(first).values() for t in ts) >= 4, trials(first)
    assert json.dumps(trials(again), sort_keys=True) == json.dumps(trials(first), sort_keys=True)
    assert json.dumps(trials(two), sort_keys=True) == json.dumps(trials(first), sort_keys=True)
    assert len(two['objects']['cube']['bags']) == 2
    # An evaluation's bags open in rosbags and mcap-ros2-support, every type with rosidl's hash.
    hashes = json.loads(subprocess.run([nerfpush_bin(), 'msgs', 'hashes', '--json'], capture_output=True, text=True, timeout=60).stdout)
    counts, first_msgs = check_bag(Path(first['objects']['cube']['bags'][0]), hashes)
    for topic in ('/push/request', '/push_to_goal/_action/feedback', '/push_to_goal/_action/status'):
        assert counts.get(topic, 0) >= 1, (topic, counts)
    assert first_msgs['/push_to_goal/_action/feedback'].feedback.pushes_used >= 1
    assert len(first_msgs['/push_to_goal/_action/feedback'].goal_id.uuid) == 16
    if '/rosout' in first_msgs:
        assert first_msgs['/rosout'].name and first_msgs['/rosout'].level in (10, 20, 30, 40, 50)


def evaluate_with(m, tmp, name, domain, *extra):
    nerf, dyn = m
    out = tmp / f'{name}.json'
    r = subprocess.run([nerfpush_bin(), 'eval', '--objects', ','.join(OBJECTS), '--trials', '3', '--seed', '11', '--max-pushes', '3',
                        '--nerf-model', nerf, '--dynamics-model', dyn, '--bag-dir', str(tmp / name), '--json', str(out),
                        '--domain-base', str(domain), *extra], capture_output=True, text=True, timeout=1200, env=env())
    assert r.returncode == 0, r.stderr[-4000:]
    # Nothing was wrong, so nothing is logged as wrong (RUST_LOG=warn: only those would show).
    assert loud_lines(r.stderr) == [], '\n'.join(loud_lines(r.stderr)[:20])
    return json.loads(out.read_text()), r.stdout


def test_the_oracle_repeats_itself_in_any_job_and_draws_beside_another(models, tmp_path):
    """--planner oracle runs in process (no graph): the same trials with one job or two, and --png
    draws it beside another evaluation's JSON."""
    nerf, dyn = models
    def oracle(name, *extra):
        out = tmp_path / f'{name}.json'
        r = subprocess.run([nerfpush_bin(), 'eval', '--planner', 'oracle', '--candidates', '8', '--objects', ','.join(OBJECTS), '--trials', '2',
                            '--seed', '11', '--max-pushes', '3', '--nerf-model', nerf, '--dynamics-model', dyn, '--json', str(out), *extra],
                           capture_output=True, text=True, timeout=1200, env=env())
        assert r.returncode == 0, r.stderr[-4000:]
        return json.loads(out.read_text()), r.stdout
    first, _ = oracle('first')
    png = tmp_path / 'eval.png'
    two, text = oracle('two_jobs', '--jobs', '2', '--png', str(png), '--beside', str(tmp_path / 'first.json'))
    assert first['planner'] == 'oracle' and all(r['finished'] == 2 and r['error'] is None for r in first['objects'].values()), first
    assert sum(len(t['push_log']) for ts in trials(first).values() for t in ts) >= 2, trials(first)
    assert json.dumps(trials(two), sort_keys=True) == json.dumps(trials(first), sort_keys=True)
    assert f'figure: {png}' in text
    head = png.read_bytes()[:24]
    assert head[:8] == b'\x89PNG\r\n\x1a\n' and int.from_bytes(head[16:20], 'big') == 1400, head


@pytest.mark.parametrize('args, says', [
    (['--planner', 'oracle', '--candidates', '0'], '--candidates 0'),
    (['--beside', '/nonexistent/eval.json'], '--beside /nonexistent/eval.json'),
    (['--trials', '0'], '--trials 0'),
    (['--jobs', '0'], '--jobs 0'),
    (['--jobs', '300'], '--jobs 300'),
    (['--seed', '-1'], "unexpected argument '-1'"),
    (['--seed', 'abc'], "invalid value 'abc'"),
    (['--objects', 'cube,'], 'without empty names'),
])
def test_bad_arguments_are_refused_with_the_reason(args, says):
    r = subprocess.run([nerfpush_bin(), 'eval', *args], capture_output=True, text=True, timeout=60, env=env())
    assert r.returncode != 0 and says in r.stderr, r.stderr
