"""Publish sample LiftTask messages on a topic until stopped (a test node).

Usage: lift_task_talker.py TOPIC [--period S] [--duration S]
"""
import argparse
import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from exo_msgs.msg import LiftTask  # noqa: E402
from exo_test_messages import make_lift_task  # noqa: E402


class LiftTaskTalker(Node):
    def __init__(self, topic, period):
        super().__init__('lift_task_talker')
        self._pub = self.create_publisher(LiftTask, topic, 10)
        self._seq = 0
        self.create_timer(period, self._tick)

    def _tick(self):
        try:
            self._pub.publish(make_lift_task(self._seq))
        except Exception:  # rclpy's RCLError: a SIGTERM shut the context down while this callback published
            if self.context.ok():
                raise
            return
        self._seq += 1


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('topic')
    ap.add_argument('--period', type=float, default=0.05)
    ap.add_argument('--duration', type=float, default=30.0)
    args = ap.parse_args(argv)
    rclpy.init()
    node = LiftTaskTalker(args.topic, args.period)
    print(f'talker: domain {rclpy.get_default_context().get_domain_id()} '
          f'publishing on {args.topic}', flush=True)
    try:
        end = node.get_clock().now().nanoseconds + int(args.duration * 1e9)
        while rclpy.ok() and node.get_clock().now().nanoseconds < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # rclpy's RCLError: a SIGTERM shut the context down inside spin_once
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
