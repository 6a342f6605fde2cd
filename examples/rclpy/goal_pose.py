#!/usr/bin/env python3
"""Send a goal as RViz's "2D Goal Pose" tool does: one geometry_msgs/PoseStamped on /goal_pose
(frame `world`, yaw in the quaternion), then follow /mppi/status until the episode ends.

    python examples/rclpy/goal_pose.py X Y THETA [--timeout S]

Exits 0 when the episode succeeded, 1 when it ended otherwise or was refused, 2 on a timeout.
"""
import argparse
import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy

from nerfpush_msgs.msg import ControllerStatus

NAMES = {getattr(ControllerStatus, n): n for n in ('IDLE', 'RUNNING', 'SUCCEEDED', 'FAILED', 'REFUSED', 'CANCELED')}
ENDED = (ControllerStatus.SUCCEEDED, ControllerStatus.FAILED, ControllerStatus.REFUSED, ControllerStatus.CANCELED)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('x', type=float)
    ap.add_argument('y', type=float)
    ap.add_argument('theta', type=float)
    ap.add_argument('--frame', default='world', help='header.frame_id (the mppi node accepts "world")')
    ap.add_argument('--timeout', type=float, default=600.0, help='seconds to wait for the episode to end')
    args = ap.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node('goal_pose_publisher')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PoseStamped, '/goal_pose', qos)
    seen = []
    node.create_subscription(ControllerStatus, '/mppi/status', seen.append, qos)
    try:
        # Wait for the mppi node to subscribe, so the one goal is not published into nothing.
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if pub.get_subscription_count() == 0:
            print('nothing subscribes to /goal_pose (is the mppi node running?)', file=sys.stderr)
            return 2
        # A refusal is one status message: hear the status (mppi sends it every second) before
        # the goal goes out, so that the subscription is matched when it comes.
        while not seen and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        seen.clear()
        msg = PoseStamped()
        msg.header.frame_id = args.frame
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = args.x, args.y
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(args.theta / 2), math.cos(args.theta / 2)
        sent_at = time.monotonic()
        pub.publish(msg)
        episode = None
        deadline = sent_at + args.timeout
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            while seen:
                s = seen.pop(0)
                goal_matches = abs(s.goal.x - args.x) < 1e-9 and abs(s.goal.y - args.y) < 1e-9
                if s.state == ControllerStatus.REFUSED and time.monotonic() - sent_at < 5.0 and s.episode_id == 0:
                    print(f'refused: {s.reason}')
                    return 1
                if episode is None and s.state == ControllerStatus.RUNNING and goal_matches:
                    episode = s.episode_id
                    print(f'episode {episode} running')
                if episode is not None and s.episode_id == episode:
                    if s.state == ControllerStatus.RUNNING:
                        print(f'push {s.pushes_used:2d}/{s.max_pushes}: pose ({s.pose.x:.3f}, {s.pose.y:.3f}, {s.pose.theta:.3f}), '
                              f'{s.position_error_m * 1e3:.1f} mm and {abs(s.angle_error_rad):.3f} rad to go', flush=True)
                    elif s.state in ENDED:
                        print(f'{NAMES[s.state]} after {s.pushes_used} pushes, {s.position_error_m * 1e3:.1f} mm and '
                              f'{abs(s.angle_error_rad):.3f} rad from the goal{": " + s.reason if s.reason else ""}')
                        return 0 if s.state == ControllerStatus.SUCCEEDED else 1
        print(f'the episode did not end within {args.timeout:.0f} s', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 1
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
