# Source this to run the rclpy examples with the ROS 2 Jazzy wheels of the test venv and the
# colcon builds of msgs/ and of tests/ros_pkgs/tf2_msgs (all made by tests/setup_venv):
#
#   bash tests/setup_venv && . examples/rclpy/ros2_env.sh
#   python examples/rclpy/push_to_goal.py 0.6 0.1 0.5
#
# With a ROS 2 Jazzy installed from apt instead: `. /opt/ros/jazzy/setup.bash`, then
# `colcon build --base-paths msgs && . install/setup.bash`; the examples need nothing else.
_np_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/../.." && pwd)
_np_venv=$_np_root/.venv
_np_msgs=$_np_venv/nerfpush_msgs/install/nerfpush_msgs
_np_tf2=$_np_venv/nerfpush_msgs/install/tf2_msgs
if [ ! -d "$_np_msgs" ]; then
  echo "ros2_env.sh: no colcon build of msgs/ at $_np_msgs; run bash tests/setup_venv" >&2
else
  _np_py=$("$_np_venv/bin/python" -c 'import sys; print(f"python{sys.version_info.major}.{sys.version_info.minor}")')
  export AMENT_PREFIX_PATH="$_np_msgs:$_np_tf2:$_np_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export LD_LIBRARY_PATH="$_np_msgs/lib:$_np_tf2/lib:$_np_venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export PYTHONPATH="$_np_msgs/lib/$_np_py/site-packages:$_np_tf2/lib/$_np_py/site-packages${PYTHONPATH:+:$PYTHONPATH}"
  export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  export PATH="$_np_venv/bin:$PATH"
  unset _np_py
fi
unset _np_root _np_venv _np_msgs _np_tf2
