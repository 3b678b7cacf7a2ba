"""The Zenoh protocol of the planner bridge: key expressions, JSON schemas, validation, payloads.

Pure Python (json, math; the task's fields are the core's ``task_fields``): no zenoh (the session
configurations are ``zenoh_config``'s), no rclpy, no ROS message packages. The bridge node
(``exo_motion_predictor.ros.zenoh_bridge_node``) and the client (``exo_motion_predictor.remote.client``)
both use it, so both sides agree on one schema.

Key expressions (``NS`` = the bridge's ``namespace`` parameter, one key chunk):

========================================  ======================================================
``exo/NS/plan_lift``                      queryable: a lift task (JSON, or CDR when the query's
                                          encoding is ``application/cdr``) -> the prediction
``exo/NS/plan_lift/feedback``             publications (JSON) while a plan is solving
``exo/NS/prediction``                     every new prediction of the planner (JSON); history
                                          cache of 1 for late subscribers (zenoh.ext)
``exo/NS/info``                           queryable: what the bridge serves (JSON)
``exo/NS/planner/<zid>``                  liveliness token, present while the planner is up
``exo/NS/<planner>/predict_lift``         queryable, zenoh-bridge-ros2dds style: CDR
                                          ``exo_msgs/srv/PredictLift`` request -> response
``exo/NS/<planner>/prediction``           zenoh-bridge-ros2dds style: CDR ``exo_msgs/msg/Prediction``
                                          publications (history cache of 1)
========================================  ======================================================

``<planner>`` is the planner's ROS node name without its leading ``/`` (``lift_planner``), so
the last two keys are the ROS names keyed as zenoh-bridge-ros2dds keys them, under ``exo/NS``.

Query selector parameters of ``plan_lift``: ``request_id`` (1-64 characters of
``[A-Za-z0-9_.-]``; echoed in the reply and in every feedback sample of that request; the bridge
makes one when absent) and ``cache`` (``false`` skips the bridge's cache of repeated tasks).

The task (schema ``exo.lift_task/1``) is a JSON object with the fields of ``exo_msgs/msg/LiftTask``
(same names, units and defaults; see ``TASK_FIELDS``, from ``task_fields``). ``load_mass`` is
required; every other field may be left out and then takes the message's default. Points are
``{"x", "y", "z"}`` objects (a list of three numbers is accepted too); a given ``load_start``/``load_end`` implies
``use_default_load_start``/``use_default_load_end`` false. Enumerations take the message's
integer or its constant's name (``"SPRING"``, ``"NORMALIZED"``, ``"SYMMETRY_OFF"``, ``"TECHNIQUE_SQUAT"``; the
symmetry and technique names also without their prefix: ``"off"``, ``"squat"``), case-insensitive. Numbers must be finite;
unknown fields are an error.

Successful replies (``exo.plan_reply/1``) carry ``code`` SUCCESS, SOLVER_FAILED or TIMED_OUT (the
planner's codes that come with a prediction) and the prediction (``exo.prediction/1``). Every
other outcome is an *error reply* (Zenoh ``reply_err``) with the JSON object
``{"code", "field", "message", "request_id"}``; the codes are ``result_codes.ResultCode``'s.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping

from ..lift.result_codes import ResultCode
from ..lift.task_fields import (ASSIST_MODE_NAMES, FIELDS, OBJECTIVE_NAMES, REQUIRED, SYMMETRY_NAMES, TECHNIQUE_NAMES,
                           TaskField, task_wire, wire_fields)

TASK_SCHEMA = "exo.lift_task/1"
REPLY_SCHEMA = "exo.plan_reply/1"
PREDICTION_SCHEMA = "exo.prediction/1"
FEEDBACK_SCHEMA = "exo.plan_feedback/1"
INFO_SCHEMA = "exo.planner_info/1"

DEFAULT_NAMESPACE = "default"
DEFAULT_MAX_PAYLOAD = 1 << 20          # bytes; larger requests get PAYLOAD_TOO_LARGE
DEFAULT_CLIENT_TIMEOUT = 600.0         # s; the client's Zenoh query timeout of a plan
DEFAULT_PLAN_TIMEOUT = 570.0           # s; the bridge cancels a goal not finished by then
MAX_ARRAY = 10_000                     # elements of one array field

JSON_ENCODING = "application/json"
CDR_ENCODING = "application/cdr"


PHASE_NAMES = ("QUEUED", "BUILDING", "SOLVING")


def _json_defaults(field: TaskField) -> tuple:
    """The JSON task's defaults of a task field's wire fields: the message's (the core default's values); none
    for a load point and its use_default flag, which follow from whether the point is given."""
    if field.required:
        return (REQUIRED,) * len(field.wire)
    if any(w.kind == "point" for w in field.wire):
        return (None,) * len(field.wire)
    return tuple(field.encode(field.default))


# name: (kind, default, description), of task_fields.FIELDS. Kinds: number, bool, point, enum, numbers, strings.
TASK_FIELDS: dict[str, tuple[str, Any, str]] = {
    w.name: (w.kind, d, w.help) for f in FIELDS for w, d in zip(f.wire, _json_defaults(f))}
_ENUMS = {w.name: w.names for w in wire_fields() if w.kind == "enum"}
# Enumerations whose names are accepted without a common prefix too ("OFF" for "SYMMETRY_OFF").
_ENUM_PREFIXES = {w.name: w.prefix for w in wire_fields() if w.prefix}
_REQUEST_ID = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
_NAMESPACE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")


class RequestError(ValueError):
    """A request the bridge rejects: an error reply ``{"code", "field", "message"}``."""

    def __init__(self, code: ResultCode, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.code, self.message, self.field = code, message, field


# ---------------------------------------------------------------------------- keys
@dataclass(frozen=True)
class Keys:
    """The key expressions of one bridge namespace (see the module docstring)."""

    namespace: str
    planner: str = "lift_planner"

    @property
    def root(self) -> str:
        return f"exo/{self.namespace}"

    @property
    def plan(self) -> str:
        return f"{self.root}/plan_lift"

    @property
    def feedback(self) -> str:
        return f"{self.root}/plan_lift/feedback"

    @property
    def prediction(self) -> str:
        return f"{self.root}/prediction"

    @property
    def info(self) -> str:
        return f"{self.root}/info"

    def token(self, zid: str) -> str:
        return f"{self.root}/planner/{zid}"

    @property
    def ros_predict(self) -> str:
        return f"{self.root}/{self.planner}/predict_lift"

    @property
    def ros_prediction(self) -> str:
        return f"{self.root}/{self.planner}/prediction"


TOKENS_ALL = "exo/*/planner/*"
INFO_ALL = "exo/*/info"


def check_namespace(namespace: str) -> str:
    if not isinstance(namespace, str) or not _NAMESPACE.match(namespace):
        raise ValueError(f"namespace must be 1-64 characters of [A-Za-z0-9_-] (one key chunk), got {namespace!r}")
    return namespace


def ros_key(ros_name: str) -> str:
    """A ROS name keyed as zenoh-bridge-ros2dds keys it: without the leading '/'."""
    key = ros_name.strip("/")
    if not key or any(not chunk for chunk in key.split("/")):
        raise ValueError(f"not a ROS name: {ros_name!r}")
    return key


def check_request_id(value: str | None) -> str | None:
    if value is None or value == "":
        return None
    if not _REQUEST_ID.match(value):
        raise RequestError(ResultCode.BAD_REQUEST, "request_id must be 1-64 characters of [A-Za-z0-9_.-]", "request_id")
    return value


def parse_flag(name: str, value: str | None, default: bool) -> bool:
    if value is None or value == "":
        return default
    v = value.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    raise RequestError(ResultCode.BAD_REQUEST, f"selector parameter {name} must be true or false, got {value!r}", name)


# ---------------------------------------------------------------------------- tasks
def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RequestError(ResultCode.INVALID_TASK, f"{name} must be a number, got {_type_name(value)}", name)
    value = float(value)
    if not math.isfinite(value):
        raise RequestError(ResultCode.INVALID_TASK, f"{name} must be a finite number, got {value!r}", name)
    return value


def _type_name(value: Any) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), type(value).__name__)


def _point(name: str, value: Any) -> dict[str, float]:
    if isinstance(value, list):
        if len(value) != 3:
            raise RequestError(ResultCode.INVALID_TASK, f"{name} must have 3 values (x, y, z), got {len(value)}", name)
        return {axis: _number(f"{name}.{axis}", v) for axis, v in zip("xyz", value)}
    if not isinstance(value, dict):
        raise RequestError(ResultCode.INVALID_TASK, f"{name} must be an object {{x, y, z}}, got {_type_name(value)}",
                           name)
    for key in value:
        if key not in ("x", "y", "z"):
            raise RequestError(ResultCode.INVALID_TASK, f"unknown field {key!r} in {name} (a point has x, y, z)",
                               f"{name}.{key}")
    out = {}
    for axis in "xyz":
        if axis not in value:
            raise RequestError(ResultCode.INVALID_TASK, f"missing field {name}.{axis}", f"{name}.{axis}")
        out[axis] = _number(f"{name}.{axis}", value[axis])
    return out


def _enum(name: str, value: Any, names: tuple[str, ...], prefix: str = "") -> int:
    if isinstance(value, str):
        upper = value.strip().upper()
        if upper in names:
            return names.index(upper)
        if prefix and prefix + upper in names:
            return names.index(prefix + upper)
    elif isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(names):
        return value
    choices = ", ".join(f"{n} ({i})" for i, n in enumerate(names))
    raise RequestError(ResultCode.INVALID_TASK, f"{name} must be one of {choices}, got {value!r}", name)


def _array(name: str, value: Any) -> list:
    if not isinstance(value, list):
        raise RequestError(ResultCode.INVALID_TASK, f"{name} must be an array, got {_type_name(value)}", name)
    if len(value) > MAX_ARRAY:
        raise RequestError(ResultCode.INVALID_TASK, f"{name} has {len(value)} elements, more than {MAX_ARRAY}", name)
    return value


def normalize_task(obj: Any) -> dict[str, Any]:
    """The complete task (every field of the LiftTask message, defaults filled in, enumerations as
    integers, points as ``{x, y, z}``) of a decoded JSON task; RequestError otherwise."""
    if not isinstance(obj, dict):
        raise RequestError(ResultCode.BAD_REQUEST, f"the task must be a JSON object, got {_type_name(obj)}")
    for key in obj:
        if key not in TASK_FIELDS:
            raise RequestError(ResultCode.INVALID_TASK,
                               f"unknown field {key!r}; known fields: {', '.join(TASK_FIELDS)}",
                               str(key))
    out: dict[str, Any] = {}
    for name, (kind, default, _) in TASK_FIELDS.items():
        if name not in obj:
            if default is REQUIRED:
                raise RequestError(ResultCode.INVALID_TASK, f"missing required field {name}", name)
            continue
        value = obj[name]
        if kind == "number":
            out[name] = _number(name, value)
        elif kind == "bool":
            if not isinstance(value, bool):
                raise RequestError(ResultCode.INVALID_TASK, f"{name} must be true or false, got {_type_name(value)}",
                                   name)
            out[name] = value
        elif kind == "point":
            out[name] = _point(name, value)
        elif kind == "enum":
            out[name] = _enum(name, value, _ENUMS[name], _ENUM_PREFIXES.get(name, ""))
        elif kind == "numbers":
            out[name] = [_number(f"{name}[{i}]", v) for i, v in enumerate(_array(name, value))]
        elif kind == "strings":
            items = _array(name, value)
            for i, v in enumerate(items):
                if not isinstance(v, str):
                    raise RequestError(ResultCode.INVALID_TASK, f"{name}[{i}] must be a string, got {_type_name(v)}",
                                       f"{name}[{i}]")
            out[name] = list(items)
    for end in ("start", "end"):
        flag, point = f"use_default_load_{end}", f"load_{end}"
        if flag not in out:
            out[flag] = point not in out
        if not out[flag] and point not in out:
            raise RequestError(ResultCode.INVALID_TASK, f"missing field {point} ({flag} is false)", point)
        if out[flag]:
            out[point] = {"x": 0.0, "y": 0.0, "z": 0.0}   # ignored by the planner: canonical zeros
    for name, (kind, default, _) in TASK_FIELDS.items():
        if name not in out:
            out[name] = list(default) if isinstance(default, tuple) else default
    return {name: out[name] for name in TASK_FIELDS}


def _json_constant(name: str) -> float:
    # NaN, Infinity, -Infinity: decoded, then rejected by the field checks (which name the field).
    return float(name.replace("Infinity", "inf"))


def decode_json(payload: bytes, max_payload: int = DEFAULT_MAX_PAYLOAD) -> Any:
    """The decoded JSON of a request payload; RequestError for too large, not UTF-8, not JSON."""
    check_size(payload, max_payload)
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RequestError(ResultCode.BAD_REQUEST, f"the payload is not UTF-8 text: {exc}") from None
    try:
        return json.loads(text, parse_constant=_json_constant)
    except RecursionError:
        raise RequestError(ResultCode.BAD_REQUEST, "the payload is not valid JSON: nested too deeply") from None
    except ValueError as exc:
        raise RequestError(ResultCode.BAD_REQUEST, f"the payload is not valid JSON: {exc}") from None


def check_size(payload: bytes, max_payload: int = DEFAULT_MAX_PAYLOAD) -> None:
    if len(payload) > max_payload:
        raise RequestError(ResultCode.PAYLOAD_TOO_LARGE,
                           f"the payload has {len(payload)} bytes, more than the limit of {max_payload} bytes")
    if not payload:
        raise RequestError(ResultCode.BAD_REQUEST, "the payload is empty: send a lift task")


def parse_task(payload: bytes, max_payload: int = DEFAULT_MAX_PAYLOAD) -> dict[str, Any]:
    """Decode and validate a JSON task payload: the complete task (normalize_task)."""
    return normalize_task(decode_json(payload, max_payload))


def canonical_key(task: Mapping[str, Any]) -> str:
    """The cache key of a complete task: its canonical JSON (sorted keys, no spaces; a load point the task says
    to ignore, ``use_default_load_*`` true, as zeros)."""
    out = dict(task)
    for end in ("start", "end"):
        if out[f"use_default_load_{end}"]:
            out[f"load_{end}"] = {"x": 0.0, "y": 0.0, "z": 0.0}
    return json.dumps(out, sort_keys=True, separators=(",", ":"))


def json_value(kind: str, value: Any) -> Any:
    """The JSON value of a wire value (task_fields) of the given kind."""
    if kind == "point":
        return {"x": float(value[0]), "y": float(value[1]), "z": float(value[2])}
    return list(value) if kind in ("numbers", "strings") else value


def task_to_json(task: Any) -> dict[str, Any]:
    """The complete JSON task of a core ``tasks.LiftTask`` (as conversions.task_to_msg makes the message)."""
    return normalize_task({w.name: json_value(w.kind, v) for w, v in task_wire(task)})


def task_json_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of the task object, for documentation and other-language clients."""
    number = {"type": "number"}
    point = {"oneOf": [{"type": "object", "properties": {a: number for a in "xyz"}, "required": list("xyz"),
                        "additionalProperties": False},
                       {"type": "array", "items": number, "minItems": 3, "maxItems": 3}]}
    props = {}
    for name, (kind, default, desc) in TASK_FIELDS.items():
        if kind == "number":
            p = dict(number)
        elif kind == "bool":
            p = {"type": "boolean"}
        elif kind == "point":
            p = dict(point)
        elif kind == "enum":
            names = _ENUMS[name]
            prefix = _ENUM_PREFIXES.get(name, "")
            spelled = list(names) + [n[len(prefix):] for n in names if prefix and n.startswith(prefix)]
            p = {"oneOf": [{"type": "integer", "minimum": 0, "maximum": len(names) - 1},
                           {"type": "string", "enum": spelled}]}
        elif kind == "numbers":
            p = {"type": "array", "items": number, "maxItems": MAX_ARRAY}
        else:
            p = {"type": "array", "items": {"type": "string"}, "maxItems": MAX_ARRAY}
        p["description"] = desc
        if default is not REQUIRED and default is not None:
            p["default"] = list(default) if isinstance(default, tuple) else default
        props[name] = p
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": TASK_SCHEMA,
            "title": "Lift task (exo_msgs/msg/LiftTask as JSON)", "type": "object", "properties": props,
            "required": [n for n, (_, d, _) in TASK_FIELDS.items() if d is REQUIRED],
            "additionalProperties": False}


# ---------------------------------------------------------------------------- payloads
def _finite_or_none(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def dumps(obj: Any) -> bytes:
    """Strict JSON bytes (non-finite floats become null)."""
    try:
        return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode("utf-8")
    except ValueError:
        return json.dumps(_finite_or_none(obj), allow_nan=False, separators=(",", ":")).encode("utf-8")


def error_payload(code: ResultCode, message: str, field: str | None = None, request_id: str | None = None) -> bytes:
    return dumps({"code": code, "field": field, "message": message, "request_id": request_id})


def plan_reply(prediction: dict[str, Any], *, code: ResultCode, error_code: int, error_string: str, cached: bool,
               request_id: str | None, bridge_time: float) -> dict[str, Any]:
    return {"schema": REPLY_SCHEMA, "request_id": request_id, "code": code, "error_code": int(error_code),
            "error_string": error_string, "cached": bool(cached), "bridge_time": float(bridge_time),
            "prediction": prediction}


def format_prediction(p: Mapping[str, Any]) -> str:
    """A short text summary of a prediction object (exo.prediction/1)."""
    lines = [
        f"status: {p.get('status')} ({'success' if p.get('success') else 'NOT CONVERGED'}), "
        f"{p.get('iterations')} iterations, solve {p.get('solve_time', 0.0):.2f} s "
        f"(build {p.get('build_time', 0.0):.2f} s)",
        f"effort = {p.get('effort_objective', float('nan')):.1f} N^2.m^2.s, normalised = "
        f"{p.get('normalized_objective', float('nan')):.4f} s",
    ]
    task = p.get("task") or {}
    lines.append(f"task: load {task.get('load_mass')} kg, waist {task.get('waist_assist')}, knee "
                 f"{task.get('knee_assist')} ({ASSIST_MODE_NAMES[task.get('assist_mode', 0)]}), "
                 f"duration {task.get('lift_duration')} s")
    assist, joints = p.get("assist") or [], p.get("assist_joints") or []
    if assist and joints:
        peaks = [max(abs(row[i]) for row in assist) for i in range(len(joints))]
        lines.append("peak assist: " + ", ".join(f"{j} {v:.1f} N.m" for j, v in zip(joints, peaks)))
    gates = p.get("gates") or []
    if gates:
        failed = [g["name"] for g in gates if not g.get("passed")]
        lines.append(f"human gates: {len(gates) - len(failed)} of {len(gates)} passed"
                     + ("" if not failed else "; failed: " + ", ".join(failed)))
    if p.get("most_violated_constraints"):
        lines.append("most violated: " + "; ".join(
            f"{n} ({v:.2e})" for n, v in zip(p["most_violated_constraints"], p.get("most_violated_amounts", []))))
    return "\n".join(lines)
