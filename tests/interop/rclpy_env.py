"""The environment a ROS 2 Jazzy user's process has, from the test venv's wheels and the colcon
builds of msgs/ and tests/ros_pkgs/tf2_msgs (tests/setup_venv): what `. examples/rclpy/ros2_env.sh`
exports."""
import os
import sys
from pathlib import Path

PREFIX = Path(os.environ.get('NERFPUSH_ROS_PREFIX', sys.prefix))
INSTALL = Path(os.environ.get('NERFPUSH_MSGS_INSTALL', PREFIX / 'nerfpush_msgs' / 'install' / 'nerfpush_msgs'))
# The test venv's tf2_msgs (TFMessage only), built beside nerfpush_msgs.
TF2_INSTALL = INSTALL.parent / 'tf2_msgs'


def ros_env(domain: int, rmw: str = 'rmw_fastrtps_cpp') -> dict:
    env = dict(os.environ)
    py = f'python{sys.version_info.major}.{sys.version_info.minor}'
    env.update({
        'AMENT_PREFIX_PATH': f'{INSTALL}:{TF2_INSTALL}:{PREFIX}',
        'LD_LIBRARY_PATH': f'{INSTALL / "lib"}:{TF2_INSTALL / "lib"}:{PREFIX / "lib"}:{env.get("LD_LIBRARY_PATH", "")}',
        'PYTHONPATH': f'{INSTALL / "lib" / py / "site-packages"}:{TF2_INSTALL / "lib" / py / "site-packages"}',
        'RMW_IMPLEMENTATION': rmw,
        'ROS_DOMAIN_ID': str(domain),
    })
    env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    return env
