"""``RemotePlanner``: plan lifts, watch predictions and discover planners over Zenoh, without ROS.

    from exo_motion_predictor.remote.client import RemotePlanner

    with RemotePlanner("tcp/planner-host:7447", namespace="default") as planner:
        result = planner.plan(load_mass=15.0, waist_assist=20.0, knee_assist=30.0,
                              on_feedback=lambda fb: print(fb["iteration"], fb["objective"]))
        print(result.code, result.prediction["effort_objective"])

The session is a Zenoh *client* session connected to the bridge's endpoint(s) (the bridge runs
Zenoh embedded, in router mode; nothing else needs installing). ``plan`` waits up to ``timeout``
seconds (default 600 s, longer than the bridge's plan_timeout of 570 s, so a slow solve ends with
the bridge's PLAN_TIMEOUT error reply rather than a silent client-side timeout). Error replies
raise ``RemoteError`` (``code``, ``field``, ``message``; see result_codes.ResultCode); no reply at all
(no planner in that namespace, the access rules deny the query, or the timeout) raises
``NoReply``.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import zenoh
import zenoh.ext as zext

from ..lift.result_codes import ResultCode
from . import protocol as P
from . import zenoh_config


class RemoteError(RuntimeError):
    """An error reply of the bridge."""

    def __init__(self, code: ResultCode, message: str, field: str | None = None,
                 request_id: str | None = None) -> None:
        super().__init__(f"{code}: {message}" + (f" (field {field})" if field else ""))
        self.code, self.message, self.field, self.request_id = code, message, field, request_id

    @classmethod
    def from_payload(cls, payload: bytes, request_id: str | None = None) -> "RemoteError":
        try:
            d = json.loads(payload.decode("utf-8"))
            return cls(ResultCode(d.get("code", "INTERNAL")), str(d.get("message", "")), d.get("field"),
                       d.get("request_id", request_id))
        except Exception:  # noqa: BLE001 - not our error format
            return cls(ResultCode.INTERNAL, payload.decode("utf-8", "replace")[:500], None, request_id)


class NoReply(TimeoutError):
    """No reply: no planner answers that key, the access rules refuse the query, or it timed out."""


@dataclass
class PlanResult:
    """A successful plan reply (protocol.REPLY_SCHEMA): the planner's code and the prediction."""

    code: ResultCode               # SUCCESS, SOLVER_FAILED or TIMED_OUT
    error_code: int                # the planner's numeric code (code.ros: 0, 2, 6)
    error_string: str
    cached: bool                   # answered from the bridge's cache of repeated tasks
    request_id: str
    prediction: dict[str, Any]     # protocol.PREDICTION_SCHEMA
    round_trip: float              # s, query sent -> reply received (this client's clock)
    bridge_time: float             # s, query received -> reply sent (the bridge's clock)
    feedback: list[dict[str, Any]] = field(default_factory=list)
    raw: bytes = b""               # the reply's JSON payload as received

    @property
    def success(self) -> bool:
        return self.code == ResultCode.SUCCESS

    def array(self, name: str):
        """A prediction array (``q``, ``tau``, ``assist``, ``grf_right``, ...) as a NumPy array."""
        import numpy as np
        return np.asarray(self.prediction[name], dtype=float)

    def to_dict(self) -> dict[str, Any]:
        return P.plan_reply(self.prediction, code=self.code, error_code=self.error_code,
                            error_string=self.error_string, cached=self.cached, request_id=self.request_id,
                            bridge_time=self.bridge_time)


class RemotePlanner:
    """A Zenoh client of one planner namespace (see the module docstring)."""

    def __init__(self, connect: str | list[str] | None = None, namespace: str = P.DEFAULT_NAMESPACE, *,
                 user: str | None = None, password: str | None = None, config_file: str | None = None,
                 session: zenoh.Session | None = None) -> None:
        self.namespace = P.check_namespace(namespace)
        self.keys = P.Keys(namespace)
        self._own = session is None
        if session is None:
            try:
                session = zenoh.open(zenoh_config.client_config(connect, user=user, password=password,
                                                                config_file=config_file))
            except zenoh.ZError as exc:
                raise ConnectionError(
                    f"cannot connect to {connect or zenoh_config.DEFAULT_ENDPOINT}: {exc} (is the bridge running "
                    f"there, and are the user/password right when it requires authentication?)") from None
        self.session = session

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        if self._own and not self.session.is_closed():
            self.session.close()

    def __enter__(self) -> "RemotePlanner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ plan
    def plan(self, task: Mapping[str, Any] | Any | None = None, *, timeout: float = P.DEFAULT_CLIENT_TIMEOUT,
             on_feedback: Callable[[dict[str, Any]], None] | None = None, cache: bool = True,
             request_id: str | None = None, payload: bytes | None = None, **fields: Any) -> PlanResult:
        """Plan one lift. ``task``: a JSON task (dict, see protocol.TASK_FIELDS) or a core
        ``tasks.LiftTask``; ``fields`` add or override task fields. ``on_feedback`` gets each
        feedback object of this request (from another thread). ``cache=False`` bypasses the bridge's
        cache. ``payload``: send these bytes as they are (for testing the bridge's validation)."""
        if payload is None:
            body = dict(P.task_to_json(task) if task is not None and not isinstance(task, Mapping) else (task or {}))
            body.update(fields)
            payload = json.dumps(body).encode("utf-8")
        rid = P.check_request_id(request_id) or uuid.uuid4().hex[:16]
        feedback: list[dict[str, Any]] = []
        lock = threading.Lock()

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                fb = json.loads(sample.payload.to_bytes())
            except ValueError:
                return
            if fb.get("request_id") != rid:
                return
            with lock:
                feedback.append(fb)
            if on_feedback is not None:
                on_feedback(fb)

        sub = self.session.declare_subscriber(self.keys.feedback, on_sample)
        try:
            params = f"request_id={rid}" + ("" if cache else ";cache=false")
            t0 = time.monotonic()
            replies = self.session.get(f"{self.keys.plan}?{params}", payload=payload,
                                       encoding=zenoh.Encoding.APPLICATION_JSON, timeout=timeout,
                                       consolidation=zenoh.ConsolidationMode.NONE)
            for reply in replies:
                if reply.ok is not None:
                    raw = reply.ok.payload.to_bytes()
                    rt = time.monotonic() - t0
                    d = json.loads(raw)
                    with lock:
                        fbs = list(feedback)
                    return PlanResult(code=ResultCode(d["code"]), error_code=int(d["error_code"]),
                                      error_string=d.get("error_string", ""), cached=bool(d.get("cached")),
                                      request_id=d.get("request_id") or rid, prediction=d["prediction"],
                                      round_trip=rt, bridge_time=float(d.get("bridge_time", 0.0)),
                                      feedback=fbs, raw=raw)
                raise RemoteError.from_payload(reply.err.payload.to_bytes(), rid)
        finally:
            sub.undeclare()
        raise NoReply(f"no reply on {self.keys.plan} within {timeout:g} s: no planner in namespace "
                      f"{self.namespace!r}, the bridge's access rules refuse plan queries of this user, "
                      f"or the plan took longer")

    # ------------------------------------------------------------------ watch
    def watch(self, callback: Callable[[dict[str, Any]], None], *, history: bool = True):
        """Call ``callback(prediction)`` for every new prediction of the planner; with ``history``
        first for the last one (the bridge's history cache). Returns the subscriber; stop with
        ``.undeclare()``."""
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                callback(json.loads(sample.payload.to_bytes()))
            except ValueError:
                pass

        hist = zext.HistoryConfig(detect_late_publishers=True, max_samples=1) if history else None
        return zext.declare_advanced_subscriber(self.session, self.keys.prediction, on_sample, history=hist)

    def last_prediction(self, timeout: float = 5.0) -> dict[str, Any] | None:
        """The last prediction from the bridge's history cache (None if none within ``timeout``)."""
        got: list[dict[str, Any]] = []
        event = threading.Event()

        def cb(p):
            got.append(p)
            event.set()
        sub = self.watch(cb)
        try:
            event.wait(timeout)
        finally:
            sub.undeclare()
        return got[0] if got else None

    # ------------------------------------------------------------------ discovery
    def info(self, timeout: float = 5.0) -> dict[str, Any]:
        for reply in self.session.get(self.keys.info, timeout=timeout):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
            raise RemoteError.from_payload(reply.err.payload.to_bytes())
        raise NoReply(f"no reply on {self.keys.info} within {timeout:g} s")

    def planners(self, timeout: float = 3.0) -> list[dict[str, Any]]:
        return discover(self.session, timeout)


def discover(session: zenoh.Session, timeout: float = 3.0) -> list[dict[str, Any]]:
    """The running planners reachable from ``session``: one dict per liveliness token
    (``namespace``, ``zid``, ``key``), merged with that namespace's info reply when there is one."""
    found: dict[tuple[str, str], dict[str, Any]] = {}
    for reply in session.liveliness().get(P.TOKENS_ALL, timeout=timeout):
        if reply.ok is None:
            continue
        key = str(reply.ok.key_expr)
        parts = key.split("/")
        if len(parts) == 4:
            found[(parts[1], parts[3])] = {"namespace": parts[1], "zid": parts[3], "key": key}
    if found:
        for reply in session.get(P.INFO_ALL, timeout=timeout):
            if reply.ok is None:
                continue
            try:
                info = json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                continue
            entry = found.get((info.get("namespace"), info.get("zid")))
            if entry is not None:
                entry.update(info)
    return sorted(found.values(), key=lambda d: (d["namespace"], d["zid"]))
