#!/usr/bin/env python3
"""Latency of the exo controller's phase mode: from a joint state to the command that uses it.

An exo_controller process (config/exo_controller.yaml, mode phase, no rate limit) gets a 1.5 s assist
profile with joint angles and joint states from this process over Fast DDS. Each trial the joint states
(100 Hz, at rest) hold a posture off the start region, the controller is started (zero command: waiting for
the start region), and then one joint state at the start posture is published: the phase observer engages
on that joint state and only on it, and the first non-zero command (profile(0)) is the command that uses it.
The latency is from publishing that joint state to receiving that command here: two DDS hops, the
controller's callback, and the wait for its next command tick (``rate``: 200 Hz, i.e. up to 5 ms). The
engaging joint state is sent at a random point of the tick. Usage (in the ROS environment)::

    scripts/run.sh python benchmarks/bench_phase_latency.py [--trials 100] [--domain 42]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros2_ws" / "src" / "exo_motion_predictor" / "config" / "exo_controller.yaml"
NAMES = ["right_hip_flexion", "left_hip_flexion", "right_knee_flexion", "left_knee_flexion"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100, help="engaging joint states to time (default 100)")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "42")))
    args = ap.parse_args()
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                      RMW_IMPLEMENTATION="rmw_fastrtps_cpp")

    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Header
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import JointTrajectory

    from exo_motion_predictor.ros.conversions import assist_profile_msg
    from exo_motion_predictor.ros.node_common import LATCHED
    from exo_motion_predictor.assist.simulated_wearer import minimum_jerk_lift

    tag = uuid.uuid4().hex[:8]
    ns, plan_topic, js_topic = f"/bench_phase_{tag}", f"/bench/profile_{tag}", f"/bench/joint_states_{tag}"
    ctrl = subprocess.Popen([sys.executable, "-m", "exo_motion_predictor.ros.exo_controller_node", "--ros-args",
                             "-r", "__node:=exo_controller", "-r", f"__ns:={ns}", "--params-file", str(CONFIG),
                             "-r", f"lift_planner/assist_torque_profile:={plan_topic}", "-p", "mode:=phase",
                             "-p", f"joint_states_topic:={js_topic}", "-p", "torque_rate_limit:=1000000.0",
                             "-p", "max_plan_age:=3600.0"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node(f"bench_phase_{tag}")
    lock, commands = threading.Lock(), []

    def on_command(m: Float64MultiArray) -> None:
        with lock:
            commands.append((time.monotonic(), np.array(m.data)))

    node.create_subscription(Float64MultiArray, f"{ns}/exo_controller/assist_command", on_command, 1000)
    pub_js = node.create_publisher(JointState, js_topic, qos_profile_sensor_data)
    pub_plan = node.create_publisher(JointTrajectory, plan_topic, LATCHED)
    start = node.create_client(Trigger, f"{ns}/exo_controller/start")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        if not start.wait_for_service(timeout_sec=30.0):
            print("bench: the controller did not come up", file=sys.stderr)
            return 2
        times, torques, angles = minimum_jerk_lift()
        now = time.time()
        pub_plan.publish(assist_profile_msg(times, torques, angles, Header(stamp=Time(sec=int(now),
                                                                                   nanosec=int((now % 1) * 1e9)))))
        time.sleep(1.0)

        off_start = angles[0] + np.array([0.3, 0.3, 0.0, 0.0])   # 0.3 rad of hip flexion more: not engaged

        def send(q: np.ndarray) -> float:
            js = JointState(name=NAMES, position=q.tolist(), velocity=[0.0] * len(NAMES))
            t = time.monotonic()
            pub_js.publish(js)
            return t

        rng = np.random.default_rng(0)
        stop = node.create_client(Trigger, f"{ns}/exo_controller/stop")
        latencies, missed = [], 0
        for _ in range(args.trials):
            for _ in range(10):                      # stand off the start region
                send(off_start)
                time.sleep(0.01)
            fut = start.call_async(Trigger.Request())
            while not fut.done():
                send(off_start)
                time.sleep(0.01)
            if not fut.result().success:
                print(f"bench: start refused: {fut.result().message}", file=sys.stderr)
                return 1
            for _ in range(5):
                send(off_start)
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, 0.005))      # a random point of the 200 Hz tick
            with lock:
                commands.clear()
            t_pub = send(angles[0])
            got = None
            while got is None and time.monotonic() < t_pub + 0.05:   # within max_joint_state_age
                with lock:
                    got = next((t for t, c in commands if c.any()), None)
                time.sleep(0.0005)
            if got is None:
                missed += 1
            else:
                latencies.append(got - t_pub)
            fut = stop.call_async(Trigger.Request())
            while not fut.done():
                time.sleep(0.005)
        lat = np.array(latencies) * 1e3
        print(f"joint state -> command latency over {len(lat)} joint states ({missed} without the command within "
              f"50 ms): median {np.median(lat):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms, "
              f"max {lat.max():.1f} ms (controller rate 200 Hz)")
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        ctrl.terminate()
        ctrl.wait(10)


if __name__ == "__main__":
    sys.exit(main())
