#!/usr/bin/env python3
"""One push of the report's action space, grounded by action_sampler: a PushRequest (the action and
the object's current pose) on /push/request, then its /push/result.

    python examples/rclpy/send_push.py PHI THETA LENGTH_FRACTION [--json]

PHI picks the contour point (rad around the centre of mass), THETA the push direction relative to
the line to the centre (rad, 0 pushes straight at it), LENGTH_FRACTION the length as a fraction of
max_push_length_m. Exits 0 when the push went as commanded, 1 on any other outcome, 2 on a timeout.
"""
import argparse
import json
import random
import sys
import time
from collections import deque

import rclpy
from geometry_msgs.msg import Pose2D
from rclpy.qos import QoSProfile, ReliabilityPolicy

from nerfpush_msgs.msg import PushRequest, PushResult

OUTCOMES = {getattr(PushResult, n): n[len('OUTCOME_'):] for n in dir(PushResult) if n.startswith('OUTCOME_')}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('phi', type=float)
    ap.add_argument('theta', type=float)
    ap.add_argument('length_fraction', type=float)
    ap.add_argument('--timeout', type=float, default=60.0)
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node('send_push')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    poses, results = deque(maxlen=1), []
    node.create_subscription(Pose2D, '/object/pose2d', lambda m: poses.append(m), qos)
    node.create_subscription(PushResult, '/push/result', lambda m: results.append(m), qos)
    pub = node.create_publisher(PushRequest, '/push/request', qos)
    try:
        deadline = time.monotonic() + args.timeout
        while (not poses or pub.get_subscription_count() == 0) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not poses or pub.get_subscription_count() == 0:
            print('no /object/pose2d, or nothing subscribes to /push/request (are panda_sim and action_sampler running?)', file=sys.stderr)
            return 2
        cmd = PushRequest(push_id=random.getrandbits(63), source='rclpy')
        cmd.action.phi, cmd.action.theta, cmd.action.length_fraction = args.phi, args.theta, args.length_fraction
        cmd.object_pose = poses[-1]
        pub.publish(cmd)
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            for r in results:
                if r.push_id == cmd.push_id:
                    outcome = OUTCOMES.get(r.outcome, str(r.outcome))
                    if args.json:
                        print(json.dumps({'push_id': r.push_id, 'outcome': outcome, 'reason': r.reason,
                                          'pose_before': [r.pose_before.x, r.pose_before.y, r.pose_before.theta],
                                          'pose_after': [r.pose_after.x, r.pose_after.y, r.pose_after.theta],
                                          'pushed_length_m': r.pushed_length_m, 'contact_point': [r.command.contact_point.x, r.command.contact_point.y],
                                          'direction': r.command.direction, 'length_m': r.command.length_m}))
                    else:
                        print(f'{outcome}{": " + r.reason if r.reason else ""}: ({r.pose_before.x:.3f}, {r.pose_before.y:.3f}, '
                              f'{r.pose_before.theta:.3f}) -> ({r.pose_after.x:.3f}, {r.pose_after.y:.3f}, {r.pose_after.theta:.3f})')
                    return 0 if r.outcome == PushResult.OUTCOME_OK else 1
            results.clear()
        print(f'no /push/result for push {cmd.push_id} in {args.timeout:.0f} s', file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
