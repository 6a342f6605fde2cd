#!/usr/bin/env python3
"""Put the object somewhere: set panda_sim's `object_reset_pose` parameter, as
`ros2 param set /panda_sim object_reset_pose "[X, Y, THETA]"` does.

    python examples/rclpy/set_reset_pose.py X Y THETA [--node /panda_sim] [--json]

Exits 0 when the node took the value, 1 when it refused it (the reason is printed: off the table,
outside the workspace, not finite), 2 when no node answers.
"""
import argparse
import json
import sys

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('x', type=float)
    ap.add_argument('y', type=float)
    ap.add_argument('theta', type=float)
    ap.add_argument('--node', default='/panda_sim')
    ap.add_argument('--timeout', type=float, default=30.0)
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node('set_reset_pose_client')
    service = f'{args.node}/set_parameters'
    client = node.create_client(SetParameters, service)
    try:
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f'no service {service}', file=sys.stderr)
            return 2
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[args.x, args.y, args.theta])
        future = client.call_async(SetParameters.Request(parameters=[Parameter(name='object_reset_pose', value=value)]))
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        r = future.result()
        if r is None:
            print(f'{service} did not answer in {args.timeout:.0f} s', file=sys.stderr)
            return 2
        res = r.results[0]
        if args.json:
            print(json.dumps({'successful': res.successful, 'reason': res.reason}))
        elif res.successful:
            print(f'object_reset_pose set to [{args.x}, {args.y}, {args.theta}]')
        else:
            print(f'refused: {res.reason}')
        return 0 if res.successful else 1
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
