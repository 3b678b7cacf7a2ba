"""The prediction player of a node (the lift planner's): shows each finished prediction where ROS users look, and
records it. Attached to a node with ``PredictionPlayer(node)``; the node hands it every finished prediction.

Interfaces (relative to the node):

* ``robot_description`` (std_msgs/String, latched: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1, as
  robot_state_publisher serves it; in the node's namespace): the URDF of the subject of the last prediction
  (before the first one: of the default subject), ``HumanModel.to_urdf()``; its joints are the prediction's
  DOF names.
* ``~/predicted_joint_states`` (sensor_msgs/JointState) and ``~/markers`` (visualization_msgs/MarkerArray):
  one message each per knot, played in real time when a prediction arrives, and again on ``~/replay``
  (exo_msgs/srv/ReplayPrediction: rate, loop). A new prediction or replay stops the one that plays. Header
  stamps: the node's clock when the knot is published; frame_id: the node's ``frame_id`` parameter.
* the node's parameter ``record_dir`` (a string the node declares; empty: off): every prediction is recorded as a
  rosbag2 (MCAP, recording.write_bag) in ``record_dir/prediction_<stamp>``. If that fails, the node logs it once per
  ``record_dir`` value, keeps planning, and the prediction's status says "not recorded: <reason>".

The messages are the core's (recording.PredictionViews), published as their CDR bytes.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from exo_msgs.srv import ReplayPrediction

from .. import recording
from ..body.body_model import subject_model
from ..lift.results import Prediction
from .node_common import LATCHED

MAX_RATE = 100.0  # fastest replay [1]
STREAM = QoSProfile(depth=10)  # RELIABLE, VOLATILE: the played joint states and markers


class PredictionPlayer:
    def __init__(self, node: Node, default_stature: float | None = None, default_mass: float | None = None) -> None:
        self._node = node
        self._pub_description = node.create_publisher(String, "robot_description", LATCHED)
        self._pub_joints = node.create_publisher(JointState, "~/predicted_joint_states", STREAM)
        self._pub_markers = node.create_publisher(MarkerArray, "~/markers", STREAM)
        self._service = node.create_service(ReplayPrediction, "~/replay", self._on_replay)
        self._lock = threading.Lock()
        self._views: recording.PredictionViews | None = None
        self._urdf = subject_model(default_stature, default_mass).to_urdf()
        self._pub_description.publish(String(data=self._urdf))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._record_failed_for: str | None = None

    # ------------------------------------------------------------------ predictions
    def show(self, prediction: Prediction, msg) -> None:
        """A finished prediction and its message (already stamped): record it (its status then says whether
        that failed), publish its subject's URDF if that changed, and play it."""
        views = recording.PredictionViews(replace(prediction, status=msg.status), msg.header.frame_id)
        record_dir = str(self._node.get_parameter("record_dir").value)
        if record_dir:
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            path = Path(record_dir) / f"prediction_{time.strftime('%Y%m%d-%H%M%S', time.gmtime(stamp_ns // 10**9))}" \
                                      f"_{stamp_ns % 10**9:09d}"
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                recording.write_bag(path, views.prediction, node=self._node.get_fully_qualified_name(),
                                    frame_id=views.frame_id, start_ns=stamp_ns)
            except (OSError, RuntimeError) as exc:
                msg.status = f"{msg.status}; not recorded: {exc}"
                if self._record_failed_for != record_dir:
                    self._record_failed_for = record_dir
                    self._node.get_logger().error(f"record_dir {record_dir!r}: cannot record predictions ({exc}); "
                                                  "planning goes on without recording")
        urdf = views.urdf()
        if urdf != self._urdf:
            self._urdf = urdf
            self._pub_description.publish(String(data=urdf))
        with self._lock:
            self._views = views
        self._play(views, 1.0, False)

    # ------------------------------------------------------------------ playing
    def _on_replay(self, request, response):
        rate = float(request.rate)
        with self._lock:
            views = self._views
        if views is None:
            response.accepted, response.message = False, "no prediction to replay yet: plan a lift first"
        elif not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE):
            response.accepted = False
            response.message = f"rate must be within (0, {MAX_RATE:g}] (1 = real time), got {rate}"
        else:
            t = views.prediction.trajectory.time
            self._play(views, rate, bool(request.loop))
            response.accepted = True
            response.message = (f"playing {len(t)} knots over {(t[-1] - t[0]) / rate:.3f} s (rate {rate:g}"
                                f"{', looping' if request.loop else ''})")
        return response

    def _play(self, views: recording.PredictionViews, rate: float, loop: bool) -> None:
        """Stop what plays and play ``views`` in a thread of its own."""
        with self._lock:
            self._stop.set()
            if self._thread is not None:
                self._thread.join()
            self._stop = threading.Event()
            self._thread = threading.Thread(target=self._run, args=(views, rate, loop, self._stop), daemon=True,
                                            name="prediction_player")
            self._thread.start()

    def _run(self, views: recording.PredictionViews, rate: float, loop: bool, stop: threading.Event) -> None:
        clock = self._node.get_clock()
        offsets = views.times_ns / rate * 1e-9  # s after the start of a pass
        try:
            while True:
                start = time.monotonic()
                for k, offset in enumerate(offsets):
                    if stop.wait(max(0.0, start + offset - time.monotonic())):
                        return
                    stamp = clock.now().nanoseconds
                    self._pub_joints.publish(recording.serialize(views.joint_state(k, stamp)))
                    self._pub_markers.publish(recording.serialize(views.markers(k, stamp)))
                if not loop:
                    return
        except Exception as exc:  # noqa: BLE001 - the node is shutting down (its publishers are gone)
            if not stop.is_set() and self._node.context.ok():
                self._node.get_logger().error(f"prediction player stopped: {exc!r}")

    def destroy(self) -> None:
        """Stop playing (before the node is destroyed)."""
        with self._lock:
            self._stop.set()
            thread = self._thread
        if thread is not None:
            thread.join()
