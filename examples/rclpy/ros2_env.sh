# Source this to run the rclpy examples, the `ros2` CLI and `ros2 launch` with the ROS 2 Jazzy
# wheels of the test venv, the vendored ros2cli and launch (tests/ros_tools), and the colcon builds
# of msgs/ and of tests/ros_pkgs (tf2_msgs, composition_interfaces), all made by tests/setup_venv:
#
#   bash tests/setup_venv && . examples/rclpy/ros2_env.sh
#   python examples/rclpy/push_to_goal.py 0.6 0.1 0.5
#   ros2 topic list -t
#
# With a ROS 2 Jazzy installed from apt instead: `. /opt/ros/jazzy/setup.bash`, then
# `colcon build --base-paths msgs && . install/setup.bash`; the examples need nothing else.
_np_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/../.." && pwd)
_np_venv=$_np_root/.venv
_np_msgs=$_np_venv/nerfpush_msgs/install/nerfpush_msgs
if [ ! -d "$_np_msgs" ]; then
  echo "ros2_env.sh: no colcon build of msgs/ at $_np_msgs; run bash tests/setup_venv" >&2
else
  _np_py=$("$_np_venv/bin/python" -c 'import sys; print(f"python{sys.version_info.major}.{sys.version_info.minor}")')
  # nerfpush_msgs first, then every other package colcon installed beside it.
  _np_pkgs=$_np_msgs
  for _np_p in "$(dirname "$_np_msgs")"/*/; do
    _np_p=${_np_p%/}
    [ "$_np_p" = "$_np_msgs" ] || _np_pkgs="$_np_pkgs $_np_p"
  done
  for _np_p in $_np_pkgs; do
    _np_ament="${_np_ament:+$_np_ament:}$_np_p"
    _np_ld="${_np_ld:+$_np_ld:}$_np_p/lib"
    _np_pp="${_np_pp:+$_np_pp:}$_np_p/lib/$_np_py/site-packages"
  done
  export AMENT_PREFIX_PATH="$_np_ament:$_np_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export LD_LIBRARY_PATH="$_np_ld:$_np_venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export PYTHONPATH="$_np_pp${PYTHONPATH:+:$PYTHONPATH}"
  export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  export PATH="$_np_venv/bin:$PATH"
  unset _np_py _np_pkgs _np_p _np_ament _np_ld _np_pp
fi
unset _np_root _np_venv _np_msgs
