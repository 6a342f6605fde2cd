"""The RIHS01 type hashes nerfpush_msgs computes in Rust (`nerfpush msgs hashes`, `nerfpush msgs
describe`) equal rosidl's live outputs in the venv: the colcon build of msgs/ and the Jazzy wheels'
share/<pkg>/msg/*.json; the committed golden table is what those outputs say now; and a real rclpy
publisher on Fast DDS announces the same hash."""
import json
import os
import subprocess
import sys
import textwrap

from conftest import ROOT, nerfpush_bin

sys.path.insert(0, str(ROOT / 'msgs' / 'tests' / 'data'))
import make_type_hashes as rosidl  # noqa: E402

PREFIX = rosidl.venv_prefix()
INSTALL = rosidl.colcon_install(PREFIX)


def nerfpush_json(*args):
    r = subprocess.run([nerfpush_bin(), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_rust_hashes_equal_rosidls_live_outputs():
    golden, sources = rosidl.golden(PREFIX, INSTALL)
    ours = nerfpush_json('msgs', 'hashes', '--json')
    assert sorted(ours) == sorted(golden), 'the Rust table and rosidl name different types'
    wrong = {n: f'{ours[n]} != {golden[n]} ({sources[n]})' for n in golden if ours[n] != golden[n]}
    assert not wrong, wrong
    assert len(golden) == 53


def test_rust_descriptions_equal_rosidls_json_files():
    # Whole files: the description with field types, capacities, nested names and default
    # values, the referenced types in their order, and every hash.
    files = rosidl.type_description_files(PREFIX, INSTALL)
    assert len(files) == 8 + 27
    for source, expected in files:
        top = expected['type_description_msg']['type_description']['type_name']
        assert nerfpush_json('msgs', 'describe', top) == expected, source


def test_committed_golden_table_is_current():
    golden, sources = rosidl.golden(PREFIX, INSTALL)
    committed = json.loads(rosidl.OUT.read_text())
    assert committed['hashes'] == golden, 'rerun msgs/tests/data/make_type_hashes.py'
    assert committed['sources'] == sources


def test_an_rclpy_publisher_announces_the_same_hash(domain):
    # rmw_fastrtps puts `typehash=RIHS01_...;` in the endpoint's USER_DATA; rclpy reads it back.
    lib = str(INSTALL / 'lib')
    env = dict(os.environ)
    env.update({
        'AMENT_PREFIX_PATH': f'{INSTALL}:{PREFIX}',
        'LD_LIBRARY_PATH': f'{lib}:{PREFIX / "lib"}:{env.get("LD_LIBRARY_PATH", "")}',
        'PYTHONPATH': str(INSTALL / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' / 'site-packages'),
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        'ROS_DOMAIN_ID': str(domain),
    })
    script = textwrap.dedent('''
        import json, rclpy
        from nerfpush_msgs.msg import PushCommand
        from geometry_msgs.msg import Pose2D
        rclpy.init()
        node = rclpy.create_node('type_hash_probe')
        out = {}
        for t, topic in ((PushCommand, '/push/command'), (Pose2D, '/object/pose2d')):
            node.create_publisher(t, topic, 10)
            info = node.get_publishers_info_by_topic(topic)[0]
            out[info.topic_type] = str(info.topic_type_hash)
        print(json.dumps(out))
        node.destroy_node()
        rclpy.shutdown()
    ''')
    r = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout.strip().splitlines()[-1])
    ours = nerfpush_json('msgs', 'hashes', '--json', *seen)
    assert seen == ours
