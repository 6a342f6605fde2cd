#!/usr/bin/env python3
"""Push the object to a goal pose through the mppi node's /push_to_goal action, with rclpy.

    python examples/rclpy/push_to_goal.py X Y THETA [--max-pushes N] [--json]

Prints the goal's acceptance, each feedback (the object's pose, the errors, the pushes used) and
the result. Ctrl-C at any moment after the goal went out cancels it, and the result says CANCELED. Exits 0 when the episode succeeded, 1 when it ended otherwise (failed, refused,
canceled), 2 when no action server answered.
"""
import argparse
import json
import signal
import sys
import threading
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from nerfpush_msgs.action import PushToGoal
from nerfpush_msgs.msg import ControllerStatus

STATE_NAMES = {getattr(ControllerStatus, n): n for n in ('IDLE', 'RUNNING', 'SUCCEEDED', 'FAILED', 'REFUSED', 'CANCELED')}


def pose_dict(p):
    return {'x': p.x, 'y': p.y, 'theta': p.theta}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('x', type=float, help='goal x in the world frame (m)')
    ap.add_argument('y', type=float, help='goal y in the world frame (m)')
    ap.add_argument('theta', type=float, help='goal yaw (rad)')
    ap.add_argument('--max-pushes', type=int, default=0, help="push budget (0: the node's default, 30)")
    ap.add_argument('--position-tolerance', type=float, default=0.0, help="m (0: the node's default, 0.02)")
    ap.add_argument('--angle-tolerance', type=float, default=0.0, help="rad (0: the node's default, 0.1)")
    ap.add_argument('--action', default='/push_to_goal', help='the action name')
    ap.add_argument('--server-timeout', type=float, default=30.0, help='seconds to wait for the server')
    ap.add_argument('--json', action='store_true', help='print the feedback and the result as JSON lines')
    args = ap.parse_args(argv)

    # Ctrl-C cancels the goal at any moment after it went out. The signal only sets a flag: a
    # KeyboardInterrupt raised wherever the main thread happens to be (inside rclpy's executor and
    # its tasks, in an object's finaliser, where Python ignores it) can be lost or leave the
    # executor half-way through a callback. The executor spins in a thread of its own and the main
    # thread waits on the futures and the flag in short sleeps. (rclpy's own handler would shut
    # the context down first, and the goal could no longer be canceled.)
    signals = []
    signal.signal(signal.SIGINT, lambda signum, frame: signals.append(signum))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('push_to_goal_client')
    client = ActionClient(node, PushToGoal, args.action)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=spin, args=(executor,), daemon=True)
    spinner.start()

    # Feedback comes from the executor's thread, the result from this one: one lock and one write
    # per line, or two lines printed at once ran together (print writes the text and the newline
    # apart) and a reader of --json got two objects on one line.
    out_lock = threading.Lock()

    def emit(kind, value, text):
        line = (json.dumps({kind: value}) if args.json else text) + '\n'
        with out_lock:
            sys.stdout.write(line)
            sys.stdout.flush()

    def on_feedback(msg):
        f = msg.feedback
        emit('feedback', {'pose': pose_dict(f.pose), 'position_error_m': f.position_error_m, 'angle_error_rad': f.angle_error_rad,
                          'pushes_used': f.pushes_used},
             f'push {f.pushes_used:2d}: pose ({f.pose.x:.3f}, {f.pose.y:.3f}, {f.pose.theta:.3f}), '
             f'{f.position_error_m * 1e3:.1f} mm and {abs(f.angle_error_rad):.3f} rad to go')

    try:
        if not wait(lambda: client.server_is_ready() or signals, args.server_timeout) or signals:
            if not signals:
                print(f'no action server on {args.action} after {args.server_timeout:.0f} s', file=sys.stderr)
            return 1 if signals else 2
        goal = PushToGoal.Goal()
        goal.goal.x, goal.goal.y, goal.goal.theta = args.x, args.y, args.theta
        goal.max_pushes = args.max_pushes
        goal.position_tolerance_m = args.position_tolerance
        goal.angle_tolerance_rad = args.angle_tolerance
        sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        # Interrupted or not, the answer is waited for, so that an accepted goal can be canceled.
        wait(sent.done, args.server_timeout)
        handle = sent.result()
        if handle is None:
            print(f'{args.action} did not answer the goal', file=sys.stderr)
            return 2
        if not handle.accepted:
            print('the goal was rejected', file=sys.stderr)
            return 1
        emit('accepted', {'goal_id': bytes(handle.goal_id.uuid).hex()}, 'goal accepted')
        done = handle.get_result_async()
        wait(lambda: done.done() or signals)
        if signals and not done.done():
            print('canceling the goal (Ctrl-C again leaves without waiting)', file=sys.stderr)
            cancel = handle.cancel_goal_async()
            wait(lambda: cancel.done() or len(signals) > 1, 10.0)
            wait(lambda: done.done() or len(signals) > 1, 30.0)
            if len(signals) > 1:
                return 1
        if not done.done() or done.result() is None:
            print('no result came', file=sys.stderr)
            return 1
        r = done.result().result
        state = STATE_NAMES.get(r.state, str(r.state))
        emit('result', {'state': state, 'reason': r.reason, 'final_pose': pose_dict(r.final_pose), 'position_error_m': r.position_error_m,
                        'angle_error_rad': r.angle_error_rad, 'pushes_used': r.pushes_used, 'goal_status': done.result().status},
             f'{state} after {r.pushes_used} pushes: pose ({r.final_pose.x:.3f}, {r.final_pose.y:.3f}, {r.final_pose.theta:.3f}), '
             f'{r.position_error_m * 1e3:.1f} mm and {abs(r.angle_error_rad):.3f} rad from the goal{": " + r.reason if r.reason else ""}')
        return 0 if r.state == ControllerStatus.SUCCEEDED else 1
    finally:
        # The spinning thread leaves rcl_wait and ends before the node goes: destroying entities
        # under a running wait aborts the process.
        executor.shutdown()
        spinner.join()
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown()


def spin(executor):
    try:
        executor.spin()
    except (ExternalShutdownException, ShutdownException):
        pass


def wait(pred, timeout=None):
    """Sleeps in steps of 20 ms until `pred()` or `timeout` s; whether `pred()` came true."""
    end = None if timeout is None else time.monotonic() + timeout
    while not pred():
        if end is not None and time.monotonic() >= end:
            return False
        time.sleep(0.02)
    return True

if __name__ == '__main__':
    sys.exit(main())
