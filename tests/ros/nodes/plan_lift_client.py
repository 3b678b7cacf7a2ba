"""Plan one lift through /lift_planner/plan_lift and print the outcome as one JSON line (a test client).

Usage: plan_lift_client.py --load KG [--waist NM] [--knee NM] [--timeout S] [--planner NAME] [--at EPOCH_S]
(--at: send the goal at this wall-clock time, so that several clients send at once)
Prints {"accepted", "error_code", "error_string", "feedback": [[phase, iteration], ...],
"load_mass", "time", "q", "tau", "assist"}; exit 0 when a result (any code) or a rejection came back.
"""
import argparse
import json
import sys
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node

from exo_msgs.action import PlanLift
from exo_msgs.msg import LiftTask
from exo_motion_predictor.ros.conversions import prediction_arrays


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('--load', type=float, required=True)
    ap.add_argument('--waist', type=float, default=0.0)
    ap.add_argument('--knee', type=float, default=0.0)
    ap.add_argument('--timeout', type=float, default=100.0)
    ap.add_argument('--planner', default='/lift_planner')
    ap.add_argument('--at', type=float, default=0.0)
    args = ap.parse_args(argv)
    rclpy.init()
    node = Node('plan_lift_client')
    client = ActionClient(node, PlanLift, f'{args.planner}/plan_lift')
    feedback = []
    out = {'accepted': False}
    try:
        if not client.wait_for_server(timeout_sec=30.0):
            print('client: no action server', file=sys.stderr)
            return 2
        while time.time() < args.at:
            rclpy.spin_once(node, timeout_sec=min(0.01, max(args.at - time.time(), 0.0)))
        goal = PlanLift.Goal(task=LiftTask(load_mass=args.load, waist_assist=args.waist, knee_assist=args.knee))
        fut = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(
            [m.feedback.phase, m.feedback.iteration]))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=30.0)
        handle = fut.result()
        out['accepted'] = bool(handle and handle.accepted)
        if out['accepted']:
            res_fut = handle.get_result_async()
            end = time.monotonic() + args.timeout
            while not res_fut.done() and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            if not res_fut.done():
                print('client: no result in time', file=sys.stderr)
                return 3
            r = res_fut.result().result
            a = prediction_arrays(r.prediction)
            out.update(error_code=r.error_code, error_string=r.error_string, feedback=feedback,
                       load_mass=r.prediction.task.load_mass, time=a['time'].tolist(), q=a['q'].tolist(),
                       tau=a['tau'].tolist(), assist=a['assist'].tolist())
        print(json.dumps(out), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
