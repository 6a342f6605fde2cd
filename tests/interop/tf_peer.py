"""An rclpy peer of tf2's kind (run in ros_env): what a late-joining tf2 listener and RViz's
RobotModel receive from /tf_static, /tf and /robot_description, printed as one JSON object.

    python tests/interop/tf_peer.py SECONDS
"""
import json
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

# tf2_ros's static listener and RViz's description reader: reliable, transient local, keep-last 1.
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def edges(msg):
    return [[t.header.frame_id, t.child_frame_id, [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]] for t in msg.transforms]


def main():
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('tf_peer')
    got = {'tf_static': [], 'tf': [], 'robot_description': []}
    node.create_subscription(TFMessage, '/tf_static', lambda m: got['tf_static'].append(edges(m)), LATCHED)
    node.create_subscription(TFMessage, '/tf', lambda m: got['tf'].append(edges(m)), 100)
    node.create_subscription(String, '/robot_description', lambda m: got['robot_description'].append(m.data), LATCHED)
    end = time.monotonic() + seconds
    while time.monotonic() < end and not (got['tf_static'] and len(got['tf']) >= 5 and got['robot_description']):
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'tf_static': got['tf_static'], 'tf': got['tf'][-5:], 'tf_count': len(got['tf']), 'robot_description': got['robot_description']}))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
