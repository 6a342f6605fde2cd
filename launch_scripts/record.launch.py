"""ROS 2 launch description: start the nerfpush recorder node on every topic of the graph.

    ros2 launch launch_scripts/record.launch.py bag:=bags/my_run

The recorder is the `recorder` binary of this workspace (cargo build --release --bins).
"""
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration

ROOT = Path(__file__).resolve().parents[1]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('bag', description='bag directory to create (must not exist)'),
        ExecuteProcess(
            cmd=[str(ROOT / 'target' / 'release' / 'recorder'), '-o', LaunchConfiguration('bag'), '-a'],
            name='recorder',
            output='screen',
            sigterm_timeout='10',
        ),
    ])
