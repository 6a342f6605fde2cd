"""ROS 2 launch description of the whole graph, for launch_ros users: the same nodes, order,
arguments and readiness conditions as `nerfpush launch` (both read launch_scripts/graph.yaml).

    ros2 launch launch_scripts/nerfpush.launch.py object:=cube \\
        nerf_model:=data/nerf/cube/model dynamics_model:=data/dynamics/cube/absolute \\
        [params_file:=tuning.yaml]

The binaries are this workspace's, from target/release (cargo build --release --bins) unless
`bin_dir:=DIR` names another directory (the tests give target/debug). Each node is a launch_ros
`Node` with `name` set, so launch passes `--ros-args -r __node:=NAME` as it does to any ROS 2
node; the nodes read it. Each starts once the one before it is ready: its ready topic has a
publisher, its service or action server is up, or its subscription is seen (polled with rclpy,
which `ros2 launch` brings). The stages (NeRF, push data, dynamics model) are not made here:
`nerfpush run` or `nerfpush launch` makes what is missing.
"""
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / 'target' / 'release'
DESCRIPTION = ROOT / 'launch_scripts' / 'graph.yaml'

ARGUMENTS = {
    'object': ('cube', 'the object panda_sim simulates (cube, clamp, link6, link7)'),
    'start': ('0.5,0,0', "the object's start pose x,y,theta"),
    'nerf_model': ('', "surface_server's NeRF model directory (default data/nerf/<object>/model)"),
    'dynamics_model': ('', 'the dynamics model directory (default data/dynamics/<object>/absolute)'),
    'push_z': ('', "the finger's push height (default: the object's)"),
    'bag': ('', 'the bag directory the recorder creates (default bags/launch_<object>_<time>)'),
    'real_time_factor': ('0', "panda_sim's real-time factor (0: as fast as it can)"),
    'bin_dir': (str(BIN), 'the directory of the node binaries'),
    'params_file': ('', 'a ROS 2 parameters file every node is started with (--params-file; e.g. what `ros2 param dump /mppi` wrote)'),
}


def variables(given: dict) -> dict:
    """The description's {name} variables from the launch arguments, defaults filled in as
    `nerfpush launch` fills them."""
    import time
    v = {k: str(given.get(k) or d) for k, (d, _) in ARGUMENTS.items()}
    o = v['object']
    v['nerf_model'] = v['nerf_model'] or str(ROOT / 'data' / 'nerf' / o / 'model')
    v['dynamics_model'] = v['dynamics_model'] or str(ROOT / 'data' / 'dynamics' / o / 'absolute')
    if not v['push_z']:
        # The object's push height, from what `nerfpush assets` wrote.
        import json
        v['push_z'] = repr(json.loads((ROOT / 'data' / 'objects' / o / 'object.json').read_text())['push_z_m'])
    v['bag'] = v['bag'] or str(ROOT / 'bags' / f'launch_{o}_{int(time.time())}')
    return v


def commands(given: dict, description: Path = DESCRIPTION) -> list:
    """(name, executable, arguments, ready) of each node, in start order."""
    desc = yaml.safe_load(Path(description).read_text())
    v = variables(given)
    out = []
    for n in desc['nodes']:
        args = [a.format(**v) for a in n.get('arguments', [])]
        out.append((n['name'], n['executable'], args, n['ready']))
    return out


def _ready(node, ready: dict) -> bool:
    """Whether `ready` holds, seen from the rclpy node `node`."""
    if 'topic' in ready or 'subscribes' in ready:
        topic = ready.get('topic') or ready['subscribes']
        infos = node.get_publishers_info_by_topic(topic) if 'topic' in ready else node.get_subscriptions_info_by_topic(topic)
        return len(infos) > 0
    if 'service' in ready:
        return any(name == ready['service'] for name, _ in node.get_service_names_and_types())
    if 'action' in ready:
        return any(name == ready['action'] + '/_action/send_goal' for name, _ in node.get_service_names_and_types())
    return True


def generate_launch_description():
    import json
    import sys

    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, RegisterEventHandler, Shutdown
    from launch.event_handlers import OnProcessExit, OnProcessStart
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def nodes(context):
        given = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
        cmds = commands(given)
        bin_dir = Path(given['bin_dir'] or BIN)
        missing = [exe for _, exe, _, _ in cmds if not (bin_dir / exe).is_file()]
        if missing:
            raise RuntimeError(f"no {', '.join(missing)} in {bin_dir}: cargo build --release --bins, or bin_dir:=DIR")
        params = [given['params_file']] if given['params_file'] else []
        made = [Node(executable=str(bin_dir / exe), name=name, arguments=args, parameters=params, output='screen', sigterm_timeout='10')
                for name, exe, args, _ in cmds]
        actions = [made[0]]
        for i, (name, _, _, ready) in enumerate(cmds):
            # One node dying stops the graph, as `nerfpush launch` does.
            actions.append(RegisterEventHandler(OnProcessExit(target_action=made[i], on_exit=[Shutdown(reason=f'{name} exited')])))
            if i + 1 == len(cmds):
                break
            # The next node starts when this one is ready: a waiter process polls the graph.
            waiter = ExecuteProcess(cmd=[sys.executable, __file__, '--wait-ready', name, json.dumps(ready)], name=f'wait_{name}', output='screen')
            actions.append(RegisterEventHandler(OnProcessStart(target_action=made[i], on_start=[waiter])))

            def after(event, _context, nxt=made[i + 1], name=name):
                return [nxt] if event.returncode == 0 else [Shutdown(reason=f'{name} was not ready')]
            actions.append(RegisterEventHandler(OnProcessExit(target_action=waiter, on_exit=after)))
        return actions

    return LaunchDescription([DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGUMENTS.items()] + [OpaqueFunction(function=nodes)])


def wait_ready(name: str, ready: dict, timeout: float = 300.0) -> int:
    """Polls the graph with rclpy until `ready` holds (0) or `timeout` passes (1)."""
    import sys
    import time

    import rclpy
    rclpy.init()
    probe = rclpy.create_node('nerfpush_launch_probe')
    try:
        deadline = time.monotonic() + timeout
        while not _ready(probe, ready):
            if time.monotonic() > deadline:
                print(f'{name} was not ready within {timeout:.0f} s ({ready})', file=sys.stderr)
                return 1
            rclpy.spin_once(probe, timeout_sec=0.1)
        print(f'launch: {name} ready')
        return 0
    finally:
        probe.destroy_node()
        rclpy.shutdown()


if __name__ == '__main__':
    import json
    import sys
    if len(sys.argv) == 4 and sys.argv[1] == '--wait-ready':
        sys.exit(wait_ready(sys.argv[2], json.loads(sys.argv[3])))
    sys.exit('usage: ros2 launch launch_scripts/nerfpush.launch.py [object:=cube] ...')
