"""The bridge node ``zenoh_bridge``: the planner over Zenoh, for remote clients without ROS.

It runs a Zenoh session embedded (router mode by default: clients connect to the bridge itself,
no separate Zenoh router is needed) and forwards to the planning node ``lift_planner``:

* queryable ``exo/NS/plan_lift``: a lift task as JSON (schema in exo_motion_predictor.remote.protocol:
  the fields of exo_msgs/msg/LiftTask) -> a PlanLift action goal of the planner -> the prediction as
  JSON. A query whose encoding is ``application/cdr`` carries a CDR ``exo_msgs/srv/PredictLift``
  request (byte-identical to a LiftTask or PlanLift goal) and gets a CDR PredictLift response.
  The same, CDR by default, on ``exo/NS/<planner>/predict_lift`` (zenoh-bridge-ros2dds keying).
  Replies with a prediction (SUCCESS, SOLVER_FAILED, TIMED_OUT) are ok replies; anything else is an
  error reply with the JSON ``{"code", "field", "message", "request_id"}``, except that a CDR request
  refused with one of the PredictLift service's own codes (INVALID_TASK, BUSY, CANCELED, INTERNAL) gets, as from
  the ROS service, an ok reply with a CDR PredictLift response carrying that code and its message.
* ``exo/NS/plan_lift/feedback``: the goal's feedback as JSON, tagged with the query's request_id.
* ``exo/NS/prediction`` (JSON) and ``exo/NS/<planner>/prediction`` (CDR): every prediction the planner
  publishes on ``<planner>/prediction``, through zenoh.ext advanced publishers with a history
  cache of one sample, so late subscribers get the last one.
* ``exo/NS/info``: what this bridge serves (JSON); liveliness token ``exo/NS/planner/<zid>`` while
  the planner's action server is up (``exo-remote list`` finds it). The planner counts as up SERVER_SETTLE s
  after its action server is discovered; plan queries that come meanwhile wait for that.

Cache: predictions with code SUCCESS or SOLVER_FAILED (both deterministic for a task and the
planner's parameters) are kept under the planner instance, its configuration and the canonical JSON
of the complete task (protocol.canonical_key) for ``cache_ttl`` s, at most ``cache_size`` of them
(least recently used go first); a repeated task is answered from there (``"cached": true``) unless
the query says ``cache=false``. The instance is the planner's action server as the ROS graph knows
it (the GIDs of its status publishers, looked up before every cache use): a restarted planner is
another instance. Its configuration changes with every parameter event of the planner
(``/parameter_events``). Either change empties the cache.

CDR payloads (replies and the CDR prediction topic) are the message's exact CDR encoding (ros.cdr),
padding zeroed, nothing past the message.

Timeouts: the bridge waits ``plan_timeout`` s (default 570) for a goal, then cancels it and replies
PLAN_TIMEOUT; clients should wait longer than that (exo-remote: 600 s). ``query_timeout`` (600 s) is
the Zenoh routing timeout of the session. Concurrency: up to ``max_pending`` plans are forwarded at
once; the planner queues ``max_queued_goals`` of them and rejects the rest, which get BUSY.

Safety: the default endpoint is tcp/127.0.0.1:7447 (loopback). For remote access set ``listen``
(e.g. tcp/0.0.0.0:7447 or a tls/ endpoint with ``zenoh_config_file``) together with ``users_file``
(Zenoh user/password dictionary) and ``acl_file`` (Zenoh access_control rules): see
config/zenoh_bridge.yaml and config/zenoh_auth/.

Health: ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz): the Zenoh clients, peers and routers the
session is connected to (its transports), plan queries received, planner ready, plans pending, cache entries
and hits; WARN while no planner is up.

All ROS calls run on one executor thread; Zenoh callbacks only validate and queue (a guard
condition wakes the executor), because rclpy's action client is not safe to call from other threads.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
import zenoh.ext as zext
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterEvent
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from rclpy.serialization import deserialize_message

from exo_msgs.action import PlanLift
from exo_msgs.msg import LiftTask as LiftTaskMsg
from exo_msgs.msg import Prediction as PredictionMsg
from exo_msgs.srv import PredictLift

from ..body.body_model import subject_model
from ..lift.result_codes import ResultCode
from ..lift.tasks import TaskError
from ..remote import protocol as P
from ..remote import zenoh_config
from . import conversions as conv
from .cdr import serialize as serialize_message
from .config import config_dir
from .json_messages import prediction_json, task_json_from_msg, task_msg_from_json
from .node_common import LATCHED, publish_diagnostics, spin_node
from .parameters import ParameterSchema

JSON = zenoh.Encoding.APPLICATION_JSON
CDR_RESPONSE = zenoh.Encoding.APPLICATION_CDR.with_schema("exo_msgs/srv/PredictLift_Response")
CDR_PREDICTION = zenoh.Encoding.APPLICATION_CDR.with_schema("exo_msgs/msg/Prediction")
CACHED_CODES = (ResultCode.SUCCESS, ResultCode.SOLVER_FAILED)
# s: a planner counts as up this long after its action server is discovered. Discovery is not symmetric: a goal
# sent at once can reach a server that has not matched the bridge's reply reader yet, and its response is dropped
# (Fast DDS: "failed to send response (timeout)"), leaving the plan waiting until plan_timeout
SERVER_SETTLE = 1.0

SCHEMA = ParameterSchema.load("zenoh_bridge", refs={"protocol": P, "zenoh_config": zenoh_config})


def config_path(value: str) -> str | None:
    """A configuration file path: as given when absolute or present relative to the working
    directory, else relative to the package's config/ directory."""
    if not value:
        return None
    p = Path(value).expanduser()
    if p.is_absolute() or p.exists():
        return str(p)
    return str(config_dir() / p)


def _is_cdr(query: zenoh.Query, default_cdr: bool) -> bool:
    enc = str(query.encoding) if query.encoding is not None else ""
    if enc.startswith(P.CDR_ENCODING):
        return True
    if enc.startswith(P.JSON_ENCODING) or enc.startswith("text/json"):
        return False
    return default_cdr


@dataclass
class _Pending:
    query: zenoh.Query
    request_id: str
    key: str
    cdr: bool
    use_cache: bool
    task_msg: LiftTaskMsg
    t0: float = field(default_factory=time.monotonic)
    planner_key: str = ""  # planner instance and configuration the goal was sent to (cache_put)
    goal_handle: object = None
    done: bool = False


class ZenohBridgeNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("zenoh_bridge", **kwargs)
        SCHEMA.declare(self)
        p = self._p
        name = p("planner")  # relative names are in the bridge's namespace, as the suite starts them
        self._planner = "/" + P.ros_key(name if name.startswith("/") else f"{self.get_namespace().rstrip('/')}/{name}")
        self.keys = P.Keys(P.check_namespace(p("namespace")), P.ros_key(self._planner))
        self._max_payload, self._max_pending = int(p("max_payload")), int(p("max_pending"))
        self._plan_timeout, self._query_timeout = float(p("plan_timeout")), float(p("query_timeout"))
        self._cache_size, self._cache_ttl = int(p("cache_size")), float(p("cache_ttl"))
        self._dof_names = list(subject_model().dof_names)
        self._lock = threading.Lock()
        self._pending: dict[str, _Pending] = {}
        self._queue: collections.deque[_Pending] = collections.deque()
        self._cache: collections.OrderedDict[str, tuple[float, object, dict]] = collections.OrderedDict()
        self._cache_hits = 0
        self._plan_queries = 0  # plan queries received (both keys), answered or not
        self._instance: str | None = None  # the planner instance (graph GIDs of its action status publishers)
        self._config_version = 0           # counts the planner's parameter events
        self._status_topic = f"{self._planner}/plan_lift/_action/status"
        self._closing = False
        self._token = None
        self._ready_since: float | None = None  # when the planner's action server was discovered [s, monotonic]

        self._action = ActionClient(self, PlanLift, f"{self._planner}/plan_lift")
        self._guard = self.create_guard_condition(self._drain_queue)
        self.create_subscription(PredictionMsg, f"{self._planner}/prediction", self._on_prediction, LATCHED)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)

        users, acl = config_path(p("users_file")), config_path(p("acl_file"))
        self._auth, self._acl = bool(users), bool(acl)
        listen = p("listen")
        cfg = zenoh_config.bridge_config(mode=p("mode"), listen=listen, connect=p("connect"), users_file=users,
                                         user=p("user") or None, password=p("password") or None, acl_file=acl,
                                         config_file=config_path(p("zenoh_config_file")),
                                         query_timeout=p("query_timeout"))
        self.session = zenoh.open(cfg)
        self.zid = str(self.session.zid())
        s = self.session
        self._queryables = [
            s.declare_queryable(self.keys.plan, lambda q: self._on_plan_query(q, default_cdr=False)),
            s.declare_queryable(self.keys.ros_predict, lambda q: self._on_plan_query(q, default_cdr=True)),
            s.declare_queryable(self.keys.info, self._on_info_query),
        ]
        self._pub_feedback = s.declare_publisher(self.keys.feedback, encoding=JSON)
        self._pub_prediction = zext.declare_advanced_publisher(
            s, self.keys.prediction, encoding=JSON, cache=zext.CacheConfig(max_samples=1), publisher_detection=True)
        self._pub_prediction_cdr = zext.declare_advanced_publisher(
            s, self.keys.ros_prediction, encoding=CDR_PREDICTION, cache=zext.CacheConfig(max_samples=1),
            publisher_detection=True)
        self.create_timer(0.25, self._tick)
        publish_diagnostics(self, self._diagnostics)
        remote = [e for e in zenoh_config.endpoints(listen) if "127.0.0.1" not in e and "localhost" not in e
                  and "[::1]" not in e]
        if remote and not self._auth:
            self.get_logger().warn(f"listening on {', '.join(remote)} WITHOUT authentication: set users_file "
                                   f"and acl_file for remote access")
        self.get_logger().info(
            f"ready: zid {self.zid}, {p('mode')} on {listen or '(no listen endpoint)'}, keys {self.keys.root}/..., "
            f"planner {self._planner}, authentication {'on' if self._auth else 'off'}, "
            f"access control {'on' if self._acl else 'off'}")

    def _p(self, name: str):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ Zenoh side (Zenoh threads)
    def _on_plan_query(self, query: zenoh.Query, default_cdr: bool) -> None:
        t0 = time.monotonic()
        rid, cdr = None, False
        with self._lock:
            self._plan_queries += 1
        try:
            rid = P.check_request_id(query.parameters.get("request_id")) or _new_id()
            use_cache = P.parse_flag("cache", query.parameters.get("cache"), True)
            cdr = _is_cdr(query, default_cdr)
            payload = query.payload.to_bytes() if query.payload is not None else b""
            if cdr:
                P.check_size(payload, self._max_payload)
                try:
                    msg = deserialize_message(payload, PredictLift.Request).task
                except Exception as exc:  # noqa: BLE001 - any decoding failure is the client's
                    raise P.RequestError(ResultCode.BAD_REQUEST, f"the payload is not a CDR exo_msgs/srv/PredictLift "
                                                      f"request: {exc}") from None
                task = task_json_from_msg(msg)
            else:
                task = P.parse_task(payload, self._max_payload)  # JSON types and shape, naming the JSON field
                msg = task_msg_from_json(task)
            self._check_task_msg(msg)  # the task itself, with the ROS service's error strings
            pending = _Pending(query, rid, P.canonical_key(task), cdr, use_cache, msg, t0=t0)
            with self._lock:
                if self._closing:
                    raise P.RequestError(ResultCode.UNAVAILABLE, "the bridge is shutting down")
                if rid in self._pending:
                    raise P.RequestError(ResultCode.BAD_REQUEST, f"request_id {rid!r} is already in use by a plan in "
                                                      "progress", "request_id")
                if len(self._pending) >= self._max_pending:
                    raise P.RequestError(ResultCode.BUSY, f"the bridge already forwards {len(self._pending)} plans "
                                               f"(max_pending {self._max_pending}); retry later")
                self._pending[rid] = pending
                self._queue.append(pending)
            self._guard.trigger()
        except P.RequestError as exc:
            self._reply_error_query(query, exc.code, exc.message, exc.field, rid, cdr)
        except Exception as exc:  # noqa: BLE001 - the client gets INTERNAL, the bridge keeps serving
            self.get_logger().error(f"query failed: {exc!r}")
            self._reply_error_query(query, ResultCode.INTERNAL, f"{type(exc).__name__}: {exc}", None, rid, cdr)

    def _check_task_msg(self, msg: LiftTaskMsg) -> None:
        """Validate a task as the planner's conversion does: RequestError INVALID_TASK with the planner's error
        string (``LiftTask.<field>: <reason>``) and the field of the TaskError."""
        try:
            conv.task_from_msg(msg, dof_names=self._dof_names)
        except TaskError as exc:
            raise P.RequestError(ResultCode.INVALID_TASK, conv.task_error_string(exc), exc.field) from None

    def _on_info_query(self, query: zenoh.Query) -> None:
        try:
            query.reply(query.key_expr, P.dumps(self.info()), encoding=JSON)
        finally:
            query.drop()

    def info(self) -> dict:
        k = self.keys
        with self._lock:
            pending, entries = len(self._pending), len(self._cache)
        return {
            "schema": P.INFO_SCHEMA, "namespace": k.namespace, "zid": self.zid, "node": self.get_fully_qualified_name(),
            "planner": self._planner, "action": f"{self._planner}/plan_lift", "ready": self._token is not None,
            "keys": {"plan": k.plan, "feedback": k.feedback, "prediction": k.prediction, "info": k.info,
                     "token": k.token(self.zid), "ros_predict": k.ros_predict, "ros_prediction": k.ros_prediction},
            "encodings": [P.JSON_ENCODING, P.CDR_ENCODING], "task_schema": P.TASK_SCHEMA,
            "max_payload": self._max_payload, "plan_timeout": self._plan_timeout,
            "client_timeout": self._query_timeout, "max_pending": self._max_pending,
            "pending": pending, "cache": {"size": self._cache_size, "entries": entries,
                                          "hits": self._cache_hits, "ttl": self._cache_ttl},
            "authentication": self._auth, "access_control": self._acl,
        }

    # ------------------------------------------------------------------ replies (any thread)
    def _claim(self, p: _Pending) -> bool:
        with self._lock:
            if p.done:
                return False
            p.done = True
            self._pending.pop(p.request_id, None)
            return True

    def _reply_error_query(self, query: zenoh.Query, code: ResultCode, message: str, fld: str | None,
                           rid: str | None, cdr: bool = False) -> None:
        try:
            if cdr and code.ros is not None:  # one of the service's own codes: as the ROS service answers
                payload = serialize_message(PredictLift.Response(error_code=code.ros, error_string=message,
                                                                 error_field=fld or ""))
                query.reply(query.key_expr, payload, encoding=CDR_RESPONSE)
            else:
                query.reply_err(P.error_payload(code, message, fld, rid), encoding=JSON)
        except Exception as exc:  # noqa: BLE001 - the querier is gone
            self.get_logger().warn(f"error reply not sent: {exc!r}")
        finally:
            query.drop()

    def _reply_error(self, p: _Pending, code: ResultCode, message: str, fld: str | None = None) -> None:
        if self._claim(p):
            self.get_logger().info(f"request {p.request_id}: {code}: {message}")
            self._reply_error_query(p.query, code, message, fld, p.request_id, p.cdr)

    def _reply_prediction(self, p: _Pending, result, pred: dict, cached: bool) -> None:
        if not self._claim(p):
            return
        try:
            if p.cdr:
                payload = serialize_message(PredictLift.Response(
                    prediction=result.prediction, error_code=result.error_code, error_string=result.error_string))
                p.query.reply(p.query.key_expr, payload, encoding=CDR_RESPONSE)
            else:
                reply = P.plan_reply(pred, code=ResultCode.of_ros(result.error_code), error_code=result.error_code,
                                     error_string=result.error_string, cached=cached, request_id=p.request_id,
                                     bridge_time=time.monotonic() - p.t0)
                p.query.reply(p.query.key_expr, P.dumps(reply), encoding=JSON)
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warn(f"request {p.request_id}: reply not sent: {exc!r}")
        finally:
            p.query.drop()

    # ------------------------------------------------------------------ cache
    def _planner_key(self) -> str:
        """The planner instance and configuration now (executor thread); a change empties the cache."""
        infos = self.get_publishers_info_by_topic(self._status_topic)
        instance = ",".join(sorted(bytes(i.endpoint_gid).hex() for i in infos))
        if instance != self._instance:
            with self._lock:
                n = len(self._cache)
                self._cache.clear()
            if n:
                self.get_logger().info(f"planner {self._planner} instance changed: {n} cached predictions dropped")
            self._instance = instance
        return f"{instance}#{self._config_version}"

    def _cache_get(self, key: str):
        ttl = self._cache_ttl
        with self._lock:
            entry = self._cache.get(key)
            if entry is None:
                return None
            if time.monotonic() - entry[0] > ttl:
                del self._cache[key]
                return None
            self._cache.move_to_end(key)
            self._cache_hits += 1
            return entry[1], entry[2]

    def _cache_put(self, key: str, result, pred: dict) -> None:
        size = self._cache_size
        if size <= 0:
            return
        with self._lock:
            self._cache[key] = (time.monotonic(), result, pred)
            self._cache.move_to_end(key)
            while len(self._cache) > size:
                self._cache.popitem(last=False)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node == self._planner and (event.changed_parameters or event.new_parameters
                                            or event.deleted_parameters):
            self._config_version += 1
            with self._lock:
                n = len(self._cache)
                self._cache.clear()
            if n:
                self.get_logger().info(f"planner parameters changed: {n} cached predictions dropped")

    # ------------------------------------------------------------------ ROS side (executor thread)
    def _drain_queue(self) -> None:
        while True:
            with self._lock:
                if not self._queue:
                    return
                p = self._queue.popleft()
            if p.done:
                continue
            state = self._planner_state()
            if state == "settling":  # _tick drains the queue once the planner is up
                with self._lock:
                    self._queue.appendleft(p)
                return
            if state == "down":
                self._reply_error(p, ResultCode.UNAVAILABLE,
                                  f"the planner's action server {self._planner}/plan_lift is not up")
                continue
            p.planner_key = self._planner_key()
            if p.use_cache:
                hit = self._cache_get(f"{p.planner_key}|{p.key}")
                if hit is not None:
                    self._reply_prediction(p, *hit, cached=True)
                    continue
            try:
                fut = self._action.send_goal_async(PlanLift.Goal(task=p.task_msg),
                                                   feedback_callback=lambda m, p=p: self._on_feedback(p, m))
                fut.add_done_callback(lambda f, p=p: self._on_goal_response(p, f))
            except Exception as exc:  # noqa: BLE001 - this query gets INTERNAL, the bridge keeps serving
                self._reply_error(p, ResultCode.INTERNAL, f"goal not sent: {exc!r}")

    def _on_goal_response(self, p: _Pending, fut) -> None:
        try:
            handle = fut.result()
        except Exception as exc:  # noqa: BLE001
            self._reply_error(p, ResultCode.INTERNAL, f"goal not sent: {exc!r}")
            return
        if not handle.accepted:
            self._reply_error(p, ResultCode.BUSY,
                              f"the planner's goal queue is full ({self._planner} max_queued_goals); retry later")
            return
        p.goal_handle = handle
        if p.done:  # timed out or shut down while the goal was being sent
            handle.cancel_goal_async()
            return
        handle.get_result_async().add_done_callback(lambda f, p=p: self._on_result(p, f))

    def _on_feedback(self, p: _Pending, msg) -> None:
        fb = msg.feedback
        sample = {"schema": P.FEEDBACK_SCHEMA, "request_id": p.request_id,
                  "goal_id": bytes(msg.goal_id.uuid).hex(),
                  "phase": P.PHASE_NAMES[fb.phase] if fb.phase < len(P.PHASE_NAMES) else str(fb.phase),
                  "iteration": int(fb.iteration), "objective": float(fb.objective),
                  "constraint_violation": float(fb.constraint_violation), "elapsed": float(fb.elapsed)}
        try:
            self._pub_feedback.put(P.dumps(sample))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warn(f"feedback not published: {exc!r}")

    def _on_result(self, p: _Pending, fut) -> None:
        try:
            result = fut.result().result
        except Exception as exc:  # noqa: BLE001
            self._reply_error(p, ResultCode.INTERNAL, f"no result: {exc!r}")
            return
        code = ResultCode.of_ros(result.error_code)
        if code.has_prediction:
            pred = prediction_json(result.prediction)
            if code in CACHED_CODES:
                self._cache_put(f"{p.planner_key}|{p.key}", result, pred)
            self._reply_prediction(p, result, pred, cached=False)
            return
        # the planner's own checks (path, reach: they depend on its default subject) name their field in error_field
        self._reply_error(p, code, result.error_string or code, result.error_field or None)

    def _on_prediction(self, msg: PredictionMsg) -> None:
        try:
            self._pub_prediction.put(P.dumps(prediction_json(msg)))
            self._pub_prediction_cdr.put(serialize_message(msg))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warn(f"prediction not republished: {exc!r}")

    def _planner_state(self) -> str:
        """"down", "settling" (its action server discovered less than SERVER_SETTLE s ago) or "up"."""
        if not self._action.server_is_ready():
            self._ready_since = None
            return "down"
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        return "up" if now - self._ready_since >= SERVER_SETTLE else "settling"

    def _tick(self) -> None:
        self._planner_key()  # a restarted planner's predecessor's entries go now
        state = self._planner_state()
        if state != "settling" and self._queue:
            self._drain_queue()
        if state == "up" and self._token is None:
            self._token = self.session.liveliness().declare_token(self.keys.token(self.zid))
            self.get_logger().info(f"planner {self._planner} is up: liveliness token {self.keys.token(self.zid)}")
        elif state == "down" and self._token is not None:
            self._token.undeclare()
            self._token = None
            self.get_logger().warn(f"planner {self._planner} is gone: liveliness token withdrawn")
            with self._lock:
                lost = list(self._pending.values())
            for p in lost:  # their results will not come
                self._reply_error(p, ResultCode.UNAVAILABLE, f"the planner {self._planner} went away during the plan")
        now = time.monotonic()
        with self._lock:
            late = [p for p in self._pending.values() if now - p.t0 > self._plan_timeout]
        for p in late:
            if p.goal_handle is not None:
                p.goal_handle.cancel_goal_async()
            self._reply_error(p, ResultCode.PLAN_TIMEOUT, f"no result within plan_timeout {self._plan_timeout:g} s; "
                                                 f"the goal was canceled")

    def _diagnostics(self) -> tuple[bytes, str, dict]:
        kinds = collections.Counter(str(t.whatami) for t in self.session.info.transports())  # sessions now
        with self._lock:
            pending, entries, queries = len(self._pending), len(self._cache), self._plan_queries
        values = {"zid": self.zid, "mode": self._p("mode"), "connected_clients": kinds["client"],
                  "connected_peers": kinds["peer"], "connected_routers": kinds["router"],
                  "plan_queries": queries, "planner": self._planner, "planner_ready": self._token is not None,
                  "pending": pending, "max_pending": self._max_pending, "cache_entries": entries,
                  "cache_size": self._cache_size, "cache_hits": self._cache_hits}
        if self._closing:
            return DiagnosticStatus.WARN, "shutting down", values
        if self._token is None:
            return DiagnosticStatus.WARN, f"no planner: {self._planner}/plan_lift is not up", values
        return DiagnosticStatus.OK, f"serving {self._planner}, {pending} plans pending", values

    # ------------------------------------------------------------------ shutdown
    def destroy_node(self) -> None:
        with self._lock:
            self._closing = True
            pending = list(self._pending.values())
        for p in pending:
            if p.goal_handle is not None:
                try:
                    p.goal_handle.cancel_goal_async()
                except Exception:  # noqa: BLE001
                    pass
            self._reply_error(p, ResultCode.UNAVAILABLE, "the bridge is shutting down")
        try:
            if self._token is not None:
                self._token.undeclare()
            self.session.close()
        except Exception:  # noqa: BLE001
            pass
        self._action.destroy()
        super().destroy_node()


def _new_id() -> str:
    import uuid
    return uuid.uuid4().hex[:16]


def main(args=None) -> None:
    spin_node(ZenohBridgeNode, args, startup_errors=(zenoh.ZError, ValueError, OSError))


if __name__ == "__main__":
    main()
