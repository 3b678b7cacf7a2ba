"""The ROS views of a prediction and their rosbag2 MCAP recording, without rclpy.

The messages (the URDF on ``/robot_description``, ``sensor_msgs/JointState`` and
``visualization_msgs/MarkerArray`` at every knot, the assist torque profile, the ``exo_msgs/Prediction``)
are built with the ``rosbags`` typestore of ROS 2 Jazzy, with the exo_msgs types registered from the
workspace's installed ``.msg`` files, and serialised to CDR. The same bytes go into a bag
(``write_bag``, a rosbag2 directory with an MCAP file and the message definitions embedded) and onto
the live topics of the prediction player (rclpy publishes serialised messages as they are).

Frames per REP 103/105: everything in ``frame_id`` (default ``world``, the inertial frame, feet on
z = 0), the URDF's root link. A bag also holds ``/tf`` at every knot (each URDF joint's transform, as
robot_state_publisher computes it from the joint states), so that Foxglove shows the moving model from the
file alone.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
from rosbags.interfaces import Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from . import message_fields as mf
from .body.body_model import ASSIST_DOF, ASSIST_JOINTS, HumanModel, subject_model
from .body.kinematics import recursion
from .lift.results import Prediction

# Topics of the player: robot_description in the node's namespace (as robot_state_publisher serves it), the
# others relative to the node (``~/...``); a bag names them under the node's full name.
ROBOT_DESCRIPTION = "robot_description"
JOINT_STATES, MARKERS, PREDICTION, ASSIST_PROFILE = ("predicted_joint_states", "markers", "prediction",
                                                     "assist_torque_profile")
TF = "/tf"  # in a bag only: live, robot_state_publisher publishes it
EXO_MSGS = ("LiftTask", "Prediction")  # the exo_msgs messages a recording needs (Prediction embeds LiftTask)
# Marker sizes: ground reaction arrows per newton, exo moment arrows per newton metre [m/N, m/(N·m)].
GRF_SCALE, MOMENT_SCALE = 0.001, 0.005


def exo_msgs_dir() -> Path:
    """The installed ``share/exo_msgs/msg`` of the sourced workspace (first on AMENT_PREFIX_PATH)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        d = Path(prefix) / "share" / "exo_msgs" / "msg"
        if prefix and (d / "Prediction.msg").is_file():
            return d
    raise RuntimeError("exo_msgs is not on AMENT_PREFIX_PATH: source the workspace (scripts/run.sh) to record")


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy typestore with exo_msgs' LiftTask and Prediction."""
    store = get_typestore(Stores.ROS2_JAZZY)
    d = exo_msgs_dir()
    types = {}
    for name in EXO_MSGS:
        types.update(get_types_from_msg((d / f"{name}.msg").read_text(encoding="utf-8"), f"exo_msgs/msg/{name}"))
    store.register(types)
    return store


def message(typename: str, **fields):
    """A typestore message of ``typename`` (e.g. ``sensor_msgs/msg/JointState``): the given fields, every other
    one zero (0, False, "", empty sequence, nested zeros). Unlike rclpy's constructors this does not apply the
    default values of a .msg file: give every field that has one (as message_fields.task_message does)."""
    store = typestore()
    values = {name: fields.pop(name) if name in fields else _default(desc)
              for name, desc in store.fielddefs[typename][1]}
    if fields:
        raise TypeError(f"{typename} has no fields {sorted(fields)}")
    return store.types[typename](**values)


_NUMPY = {"bool": bool, "byte": np.uint8, "char": np.uint8, "float32": np.float32, "float64": np.float64,
          "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
          "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64}


def _default(desc):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return "" if detail[0] in ("string", "wstring") else False if detail[0] == "bool" else 0
    if kind == Nodetype.NAME:
        return message(detail)
    (sub_kind, sub), n = detail
    if sub_kind == Nodetype.BASE and sub[0] in _NUMPY:
        return np.zeros(n if kind == Nodetype.ARRAY else 0, dtype=_NUMPY[sub[0]])
    return [_default((sub_kind, sub)) for _ in range(n if kind == Nodetype.ARRAY else 0)]


def serialize(msg) -> bytes:
    """CDR bytes of a typestore message (with the 4-byte encapsulation header, as rclpy's)."""
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def _built(msg: mf.Msg):
    """The typestore message of a message_fields description (its NumPy arrays as they are)."""
    return mf.build(msg, lambda typename, fields: message(typename, **fields), lambda a: a.copy())


def _time(ns: int):
    return _built(mf.time(ns))


def _point(p, name: str = "Point"):
    return _built(mf.point(p, name))


def _f64(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).ravel().copy()


@lru_cache(maxsize=16)
def _joint_centres(model: HumanModel) -> ca.Function:
    """q ↦ 3×4 world positions of the assist actuators' joint centres (ASSIST_JOINTS order)."""
    q = ca.SX.sym("q", model.ndof)
    fr = recursion(model, q)
    return ca.Function("exo_joints", [q], [ca.horzcat(*[fr.pre[model.dof_index(ASSIST_DOF[j])][:3, 3]
                                                        for j in ASSIST_JOINTS])])


@dataclass
class PredictionViews:
    """The messages that show one prediction: ``stamp_ns`` is the time of knot 0 (ns, ROS clock), knot k is
    at ``stamp_ns + time[k]``."""

    prediction: Prediction
    frame_id: str = "world"

    @cached_property
    def model(self) -> HumanModel:
        task = self.prediction.task
        return subject_model(task.get("stature"), task.get("mass"))

    @cached_property
    def times_ns(self) -> np.ndarray:
        """Offsets of the knots from knot 0 [ns]."""
        t = self.prediction.trajectory.time
        return np.round((t - t[0]) * 1e9).astype(np.int64)

    def urdf(self) -> str:
        return self.model.to_urdf()

    @cached_property
    def _urdf_joints(self) -> list[tuple[str, str, str, bool, np.ndarray]]:
        """Per URDF joint: name, parent link, child link, prismatic, origin (4×4 in the parent link)."""
        out = []
        for j in ET.fromstring(self.urdf()).iter("joint"):
            o = j.find("origin")
            t = np.eye(4)
            t[:3, :3] = Rotation.from_euler("xyz", [float(v) for v in o.get("rpy").split()]).as_matrix()
            t[:3, 3] = [float(v) for v in o.get("xyz").split()]
            out.append((j.get("name"), j.find("parent").get("link"), j.find("child").get("link"),
                        j.get("type") == "prismatic", t))
        return out

    def transforms(self, k: int, stamp_ns: int):
        """Knot k: tf2_msgs/TFMessage with every URDF joint's parent → child link transform (axis z)."""
        q = dict(zip(self.prediction.dof_names, self.prediction.trajectory.q[k]))
        out = []
        for name, parent, child, prismatic, origin in self._urdf_joints:
            move = np.eye(4)
            if prismatic:
                move[2, 3] = q[name]
            else:
                move[:3, :3] = Rotation.from_rotvec([0.0, 0.0, q[name]]).as_matrix()
            t = origin @ move
            x, y, z, w = (float(v) for v in Rotation.from_matrix(t[:3, :3]).as_quat())
            header = message("std_msgs/msg/Header", stamp=_time(stamp_ns), frame_id=parent)
            out.append(message("geometry_msgs/msg/TransformStamped", header=header, child_frame_id=child,
                               transform=message("geometry_msgs/msg/Transform", translation=_point(t[:3, 3], "Vector3"),
                                                 rotation=message("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w))))
        return message("tf2_msgs/msg/TFMessage", transforms=out)

    def _header(self, stamp_ns: int):
        return _built(self._fields_header(stamp_ns))

    def robot_description(self):
        return message("std_msgs/msg/String", data=self.urdf())

    def joint_state(self, k: int, stamp_ns: int):
        """Knot k: every DOF's position [rad, m], velocity [rad/s, m/s] and torque [N·m, N]."""
        t = self.prediction.trajectory
        return message("sensor_msgs/msg/JointState", header=self._header(stamp_ns),
                       name=list(self.prediction.dof_names), position=_f64(t.q[k]), velocity=_f64(t.qd[k]),
                       effort=_f64(t.tau[k]))

    def support_polygon(self, k: int) -> np.ndarray:
        """Corners (4×3, z = 0) of the support region at knot k: heels to the balls of the feet (x), between
        the two ankle lines (y), as the problem's ZMP bounds without their margin [m]."""
        t, lm = self.prediction.trajectory, self.model.landmarks
        x0, x1 = lm["HEEL"][0], lm["MTP"][0]
        yr, yl = t.right_foot[k][1, 3], t.left_foot[k][1, 3]
        return np.array([[x0, yr, 0.0], [x1, yr, 0.0], [x1, yl, 0.0], [x0, yl, 0.0]])

    def markers(self, k: int, stamp_ns: int):
        """Knot k: the box at the grips, the ZMP, the support region, ground reaction arrows per foot, the
        exo moments at hips and knees as arrows along their axis (world y) scaled by magnitude, the COM."""
        t, task = self.prediction.trajectory, self.prediction.task
        header = self._header(stamp_ns)
        out = []

        def add(ns: str, kind: str, rgba, position=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), points=()):
            out.append(message(
                "visualization_msgs/msg/Marker", header=header, ns=ns, id=len(out),
                type=getattr(typestore().types["visualization_msgs/msg/Marker"], kind),
                pose=message("geometry_msgs/msg/Pose", position=_point(position),
                             orientation=message("geometry_msgs/msg/Quaternion", w=1.0)),
                scale=_point(scale, "Vector3"), points=[_point(p) for p in points],
                color=message("std_msgs/msg/ColorRGBA", r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])))

        add("box", "CUBE", (0.8, 0.6, 0.3, 0.8), position=(t.right_grip[k] + t.left_grip[k]) / 2,
            scale=task["box_size"])
        add("zmp", "SPHERE", (1.0, 0.1, 0.1, 1.0), position=(t.zmp[k][0], t.zmp[k][1], 0.0), scale=(0.03,) * 3)
        poly = self.support_polygon(k)
        add("support_region", "LINE_STRIP", (0.1, 0.8, 0.1, 1.0), scale=(0.005, 0.0, 0.0),
            points=[*poly, poly[0]])
        poly_x = (poly[0, 0] + poly[1, 0]) / 2
        for side, foot, grf in (("right", t.right_foot[k], t.grf_right[k]), ("left", t.left_foot[k], t.grf_left[k])):
            start = np.array([poly_x, foot[1, 3], 0.0])
            add(f"grf_{side}", "ARROW", (0.1, 0.4, 1.0, 1.0), scale=(0.015, 0.03, 0.04),
                points=[start, start + GRF_SCALE * np.asarray(grf)])
        centres = np.asarray(_joint_centres(self.model)(t.q[k]))
        for j, (name, moment) in enumerate(zip(ASSIST_JOINTS, t.assist[k])):
            # the extension moment on the distal segment about world y: +y at the hips, -y at the knees (dynamics)
            direction = np.array([0.0, 1.0 if name.endswith("hip") else -1.0, 0.0])
            add(f"exo_{name}", "ARROW", (1.0, 0.5, 0.0, 1.0), scale=(0.015, 0.03, 0.04),
                points=[centres[:, j], centres[:, j] + MOMENT_SCALE * float(moment) * direction])
        add("com", "SPHERE", (0.2, 0.2, 0.2, 1.0), position=t.com[k], scale=(0.05,) * 3)
        return message("visualization_msgs/msg/MarkerArray", markers=out)

    def assist_profile(self, stamp_ns: int):
        """The exo actuators' extension moments [N·m] at each knot, positions their flexion angles [rad]."""
        return _built(mf.prediction_assist_profile(self.prediction, self._fields_header(stamp_ns)))

    def prediction_message(self, stamp_ns: int):
        """The exo_msgs/Prediction of the prediction (message_fields, as ros.conversions.prediction_to_msg)."""
        return _built(mf.prediction_message(self.prediction, self._fields_header(stamp_ns)))

    def _fields_header(self, stamp_ns: int) -> mf.Msg:
        return mf.header(mf.time(stamp_ns), self.frame_id)


def _qos(latched: bool) -> Qos:
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def write_bag(path: str | Path, prediction: Prediction, *, node: str = "/lift_planner", frame_id: str = "world",
              start_ns: int) -> Path:
    """Record ``prediction`` as a rosbag2 (MCAP storage) in the new directory ``path``: ``robot_description`` in
    the namespace of ``node`` (the node's full name), ``<node>/prediction`` and ``<node>/assist_torque_profile`` (latched) at ``start_ns``, then one
    ``<node>/predicted_joint_states``, ``<node>/markers`` and ``/tf`` per knot at ``start_ns`` + its time [ns].
    FileExistsError if ``path`` exists, OSError if it cannot be written."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists: a recording goes into a new directory")
    views = PredictionViews(prediction, frame_id)
    store = typestore()
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        def add(topic: str, msgtype: str, latched: bool):
            return writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=[_qos(latched)])

        node = node.rstrip("/")
        namespace = node.rsplit("/", 1)[0]
        latched = [(add(f"{namespace}/{ROBOT_DESCRIPTION}", "std_msgs/msg/String", True), views.robot_description()),
                   (add(f"{node}/{PREDICTION}", "exo_msgs/msg/Prediction", True), views.prediction_message(start_ns)),
                   (add(f"{node}/{ASSIST_PROFILE}", "trajectory_msgs/msg/JointTrajectory", True),
                    views.assist_profile(start_ns))]
        for conn, msg in latched:
            writer.write(conn, start_ns, serialize(msg))
        js = add(f"{node}/{JOINT_STATES}", "sensor_msgs/msg/JointState", False)
        mk = add(f"{node}/{MARKERS}", "visualization_msgs/msg/MarkerArray", False)
        tf = add(TF, "tf2_msgs/msg/TFMessage", False)
        for k, dt in enumerate(views.times_ns):
            stamp = start_ns + int(dt)
            writer.write(js, stamp, serialize(views.joint_state(k, stamp)))
            writer.write(mk, stamp, serialize(views.markers(k, stamp)))
            writer.write(tf, stamp, serialize(views.transforms(k, stamp)))
    finally:
        writer.close()
    return path
