"""What a user reads: a launch, a goal sent from rclpy and Ctrl-C print no WARN or ERROR line when
nothing is wrong (at the default log level, every node's output through `nerfpush launch`), and
neither does a data collection (`nerfpush collect`, its workers' nodes included)."""
import signal
import subprocess
import sys

from conftest import ROOT, Procs, loud_lines, stderr_of, wait_for
from fixtures import collect, small_cube_dynamics, small_cube_nerf
from rclpy_env import ros_env


def test_a_launch_a_goal_and_ctrl_c_print_no_warn_or_error(module_domain, tmp_path):
    nerf, dyn = small_cube_nerf(), small_cube_dynamics()
    procs = Procs(module_domain)
    try:
        p = procs.start('launch', '--object', 'cube', '--nerf-model', nerf, '--dynamics-model', dyn,
                        '--bag-dir', tmp_path / 'bags', env={'RUST_LOG': 'info'})
        up = wait_for(lambda: 'the graph is up' in stderr_of(p) or p.poll() is not None, 300, step=0.5)
        assert up and p.poll() is None, stderr_of(p)[-4000:]
        # The goal as RViz sends it (/goal_pose), the episode followed on /mppi/status.
        r = subprocess.run([sys.executable, str(ROOT / 'examples' / 'rclpy' / 'goal_pose.py'), '0.56', '0.04', '0.3', '--timeout', '240'],
                           env=ros_env(module_domain), capture_output=True, text=True, timeout=300)
        assert r.returncode in (0, 1) and 'running' in r.stdout and 'push  1/' in r.stdout, r.stdout + r.stderr
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=120)
        assert p.returncode == 0, stderr_of(p)[-3000:]
    finally:
        procs.stop()
    text = stderr_of(p) + (out or '')
    # The nodes did talk at INFO (so the count is of real output), and none of it was loud.
    assert 'INFO' in text and 'push 1' in text, text[-3000:]
    assert loud_lines(text) == [], '\n'.join(loud_lines(text)[:20])


def test_a_collection_prints_no_warn_or_error(tmp_path):
    text = collect('cube', 40, small_cube_nerf(), tmp_path / 'pushes', rust_log='info')
    # It did talk at INFO and collect what was asked; none of it was loud.
    assert 'INFO' in text and (tmp_path / 'pushes').is_dir(), text[-3000:]
    assert loud_lines(text) == [], '\n'.join(loud_lines(text)[:20])
