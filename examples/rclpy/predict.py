#!/usr/bin/env python3
"""Predict where pushes take the object: the dynamics node's /dynamics/predict service.

    python examples/rclpy/predict.py X Y THETA PHI PUSH_THETA LENGTH_FRACTION [--batch N] [--model absolute|residual] [--no-tips] [--json]

Sends N copies of one (state, action) pair, prints the predicted next state, the probability that
the push tips the object (where the model has a tip head) and the round trip.
Exits 1 when the node refuses the request (its message says why), 2 when no server answers.
"""
import argparse
import json
import sys
import time

import rclpy
from geometry_msgs.msg import Pose2D

from nerfpush_msgs.msg import PushAction
from nerfpush_msgs.srv import PredictBatch


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    for name in ('x', 'y', 'theta', 'phi', 'push_theta', 'length_fraction'):
        ap.add_argument(name, type=float)
    ap.add_argument('--batch', type=int, default=1, help='copies of the pair in one request')
    ap.add_argument('--model', default='', help="absolute or residual (empty: the node's default)")
    ap.add_argument('--no-tips', action='store_true', help="don't ask for the tip head's probabilities")
    ap.add_argument('--service', default='/dynamics/predict')
    ap.add_argument('--timeout', type=float, default=30.0)
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node('predict_client')
    client = node.create_client(PredictBatch, args.service)
    try:
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f'no service {args.service}', file=sys.stderr)
            return 2
        req = PredictBatch.Request(model=args.model, with_tip_probabilities=not args.no_tips)
        req.states = [Pose2D(x=args.x, y=args.y, theta=args.theta)] * args.batch
        req.actions = [PushAction(phi=args.phi, theta=args.push_theta, length_fraction=args.length_fraction)] * args.batch
        t0 = time.perf_counter()
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        elapsed_ms = (time.perf_counter() - t0) * 1e3
        r = future.result()
        if r is None:
            print(f'{args.service} did not answer in {args.timeout:.0f} s', file=sys.stderr)
            return 2
        nxt = [{'x': s.x, 'y': s.y, 'theta': s.theta} for s in r.next_states]
        if args.json:
            print(json.dumps({'success': r.success, 'message': r.message, 'next_states': nxt,
                              'tip_probabilities': list(r.tip_probabilities), 'round_trip_ms': elapsed_ms}))
        elif r.success:
            s = nxt[0]
            tip = f", tip probability {r.tip_probabilities[0]:.3f}" if len(r.tip_probabilities) else ''
            print(f"next state ({s['x']:.4f}, {s['y']:.4f}, {s['theta']:.4f}){tip} for {len(nxt)} states in {elapsed_ms:.1f} ms")
        else:
            print(f'refused: {r.message}', file=sys.stderr)
        return 0 if r.success else 1
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
