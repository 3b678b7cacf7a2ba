"""Wait for one LiftTask on a topic and print it as JSON (a test node).

Prints one JSON line {"rmw": ..., "domain_id": ..., "task": {...}} and exits 0
on the first message; exits 3 when none arrives within --timeout seconds.
Usage: lift_task_listener.py TOPIC [--timeout S]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import get_rmw_implementation_identifier

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from exo_msgs.msg import LiftTask  # noqa: E402
from exo_test_messages import lift_task_to_dict  # noqa: E402


class LiftTaskListener(Node):
    def __init__(self, topic):
        super().__init__('lift_task_listener')
        self.received = None
        self.create_subscription(LiftTask, topic, self._on_task, 10)

    def _on_task(self, msg):
        if self.received is None:
            self.received = msg


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('topic')
    ap.add_argument('--timeout', type=float, default=20.0)
    args = ap.parse_args(argv)
    rclpy.init()
    node = LiftTaskListener(args.topic)
    print('listener: ready', file=sys.stderr, flush=True)
    rc = 3
    try:
        deadline = time.monotonic() + args.timeout
        while rclpy.ok() and node.received is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if node.received is not None:
            print(json.dumps({
                'rmw': get_rmw_implementation_identifier(),
                'domain_id': rclpy.get_default_context().get_domain_id(),
                'task': lift_task_to_dict(node.received),
            }), flush=True)
            rc = 0
        else:
            print(f'listener: no message on {args.topic} within {args.timeout} s',
                  file=sys.stderr, flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
