"""The environment a ROS 2 Jazzy user's process has, from the test venv's wheels, the vendored
`ros2` CLI and launch (tests/ros_tools) and the colcon builds of msgs/ and tests/ros_pkgs
(tests/setup_venv): what `. examples/rclpy/ros2_env.sh` exports."""
import os
import sys
from pathlib import Path

PREFIX = Path(os.environ.get('NERFPUSH_ROS_PREFIX', sys.prefix))
INSTALL = Path(os.environ.get('NERFPUSH_MSGS_INSTALL', PREFIX / 'nerfpush_msgs' / 'install' / 'nerfpush_msgs'))


def packages() -> list:
    """Every package colcon installed beside nerfpush_msgs: nerfpush_msgs first, then the test venv's
    tf2_msgs (TFMessage only) and composition_interfaces."""
    others = sorted(p for p in INSTALL.parent.glob('*/') if p != INSTALL) if INSTALL.parent.is_dir() else []
    return [INSTALL, *others]


def ros_env(domain: int, rmw: str = 'rmw_fastrtps_cpp') -> dict:
    env = dict(os.environ)
    pkgs = packages()
    py = f'python{sys.version_info.major}.{sys.version_info.minor}'
    env.update({
        'AMENT_PREFIX_PATH': ':'.join([*map(str, pkgs), str(PREFIX)]),
        'LD_LIBRARY_PATH': ':'.join([*(str(p / 'lib') for p in pkgs), str(PREFIX / 'lib'), env.get('LD_LIBRARY_PATH', '')]),
        'PYTHONPATH': ':'.join(str(p / 'lib' / py / 'site-packages') for p in pkgs),
        'PATH': f'{PREFIX / "bin"}:{env.get("PATH", "")}',
        'RMW_IMPLEMENTATION': rmw,
        'ROS_DOMAIN_ID': str(domain),
    })
    env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    return env
