"""The planning node ``lift_planner``: predicts lifts with the core's ``predict_lift`` (each request's task checked
once, ``checked_task.check_task``, then solved by ``solve.predict_checked``).

Interfaces (names relative to the node, default node name ``lift_planner``):

* action ``~/plan_lift`` (exo_msgs/action/PlanLift): goal = a LiftTask; feedback while it waits
  (phase QUEUED), builds (BUILDING) and at every solver iteration (SOLVING); result = the
  Prediction with an error code. Goal policy: goals are solved one at a time in arrival order;
  a goal is accepted while fewer than ``max_queued_goals`` goals wait behind a solving one (always
  when idle), and rejected otherwise. The start-up prebuild takes no goal's place: goals sent
  during it are admitted as when idle, the first one waiting for the build. A goal's task is
  checked when it is accepted (``handle_accepted_callback``); a valid one waits in the solve slot's
  queue without a thread and is executed when the solver is free for it (SolveSlot's ``on_turn``);
  only the solving goal's execute callback holds an executor thread, woken by the job's progress,
  its end, a cancel or the shutdown. Cancel: the result CANCELED is returned at once; the solver
  stops at its next iteration (on the default grid one iteration takes ~10 ms; no iteration
  callbacks run while a subject's problem is first built, ~0.4 s, nor during the initial guess,
  ~0.25 s), and the next goal starts only after that.
* service ``~/predict_lift`` (exo_msgs/srv/PredictLift): the same, blocking. Not queued: while a
  solve runs or goals wait it answers BUSY at once. Invalid tasks are answered INVALID_TASK
  even then.
* service ``~/replan_lift`` (exo_msgs/srv/ReplanLift): the rest of a lift in progress from the wearer's measured
  state (continuation.py), for the exo controller when the wearer departs from the plan. The plan is found by
  the stamp of its assist profile among the PLANS_KEPT plans this node made or was asked to continue last; the
  rest is solved warm from the plan, within ``replan_max_solve_time``. Not queued (BUSY as ``~/predict_lift``);
  the answer is not published on the topics (a controller would take it for a new lift): it is the response's
  prediction.
* latched topics (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1), so late subscribers get the last one:
  ``~/prediction`` (exo_msgs/msg/Prediction) every finished prediction, converged or not;
  ``~/predicted_trajectory`` (trajectory_msgs/JointTrajectory, all DOF) and
  ``~/assist_torque_profile`` (trajectory_msgs/JointTrajectory, the exo actuators' moments in
  effort) only converged ones, unless ``publish_unconverged`` is true.

Parameters: SCHEMA, data/lift_planner_parameters.yaml (types, defaults, ranges, descriptions; the
problem.* and solver.* defaults are the core's ProblemOptions and SolverOptions). Read at each goal, so
changes apply to the next solve.

Views and recording (ros/prediction_player.py): ``robot_description`` (latched URDF), ``~/predicted_joint_states``,
``~/markers``, service ``~/replay``; the parameter ``record_dir``.
Health: ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz): busy, solving, prebuilding, goals
waiting, the C heap (in use, free, arenas: ros/heap.py), and the last solve's code, status, iterations, solve
time and age.
"""

from __future__ import annotations

from .heap import heap_stats, limit_arenas

limit_arenas()  # before rclpy is imported, which starts threads that would each take an arena (ros/heap.py)

import os
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from exo_msgs.action import PlanLift
from exo_msgs.msg import Prediction as PredictionMsg
from exo_msgs.srv import PredictLift, ReplanLift

from ..body.body_model import subject_model
from ..lift.checked_task import CheckedTask, check_task
from ..lift.compiled import COMPILED, stop_compilers
from ..lift.continuation import rest_of
from ..lift.problem import HESSIANS, ProblemOptions
from ..lift.result_codes import ResultCode
from ..lift.solve import SOLVERS, START_POSTURES, SolverOptions, predict_checked, prepare
from ..lift.tasks import Continuation, LiftTask, TaskError
from . import conversions as conv
from .node_common import LATCHED, publish_diagnostics, spin_node
from .parameters import ParameterSchema
from .prediction_player import PredictionPlayer
from .solve_worker import SolveJob, SolveSlot

MAX_QUEUED_GOALS = 4   # upper end of the max_queued_goals range
# executor threads: the solving goal's or service call's wait, quick answers (goal, cancel and result requests,
# parameters, timers); a queued goal holds none
EXECUTOR_THREADS = 4
FEEDBACK_PERIOD = 0.02  # s, shortest interval between a goal's SOLVING feedback (an iteration can take ~1 ms)
QUEUED_PERIOD = 0.5     # s, interval of the QUEUED feedback to each waiting goal
CANCEL_STATE_WAIT = 1.0  # s, longest wait for the action server to mark a goal CANCELING after its cancel callback
SOLVE_STOP_WAIT = 0.3  # s: at shutdown, how long a canceled solve is given to stop before the node goes
# s: how long the action server keeps a finished goal's result for clients to fetch (rclpy's default 900 s would
# hold every Prediction of the last 15 minutes in memory); clients ask for the result as soon as the goal is accepted
RESULT_TIMEOUT = 30.0
PLANS_KEPT = 8  # predictions kept by their assist profile's stamp for ~/replan_lift, the least recently used dropped

SCHEMA = ParameterSchema.load("lift_planner", refs={
    "ProblemOptions": ProblemOptions(), "SolverOptions": SolverOptions(), "HESSIANS": HESSIANS, "SOLVERS": SOLVERS,
    "COMPILED": COMPILED, "MAX_QUEUED_GOALS": MAX_QUEUED_GOALS, "START_POSTURES": START_POSTURES})


@dataclass(eq=False)
class _Goal:
    """An accepted goal, from its handle_accepted (or an earlier cancel) callback until it is answered."""
    handle: ServerGoalHandle
    t0: float = field(default_factory=time.monotonic)  # the feedback's elapsed time counts from here
    checked: CheckedTask | None = None  # its task, checked
    error: Exception | None = None  # why its task was not checked: TaskError (INVALID_TASK) or another (INTERNAL)
    ticket: int | None = None  # its solve slot ticket, once queued
    queued: bool = False  # waiting in the solve slot's queue
    turn: bool = False  # holds the solve slot (SolveSlot's on_turn)
    canceled: bool = False  # its client asked to cancel it (set just before the action server marks it CANCELING)

    @property
    def gid(self) -> bytes:
        return bytes(self.handle.goal_id.uuid)


class LiftPlannerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("lift_planner", **kwargs)
        SCHEMA.declare(self, self._on_parameters)
        self._group = ReentrantCallbackGroup()
        self._pub_prediction = self.create_publisher(PredictionMsg, "~/prediction", LATCHED)
        self._pub_trajectory = self.create_publisher(JointTrajectory, "~/predicted_trajectory", LATCHED)
        self._pub_assist = self.create_publisher(JointTrajectory, "~/assist_torque_profile", LATCHED)
        self._slot = SolveSlot(self._on_turn, self._p("max_queued_goals"))
        self._jobs: dict[bytes, SolveJob] = {}  # by goal id, or b"service:<ticket>"
        self._goals: dict[bytes, _Goal] = {}  # accepted goals not answered yet, by goal id
        # started jobs whose thread has not ended: an answered goal or call leaves _jobs while its canceled solve
        # may still build its problem or make its initial guess (no iteration callback stops those)
        self._live: set[SolveJob] = set()
        self._preparing = False  # the prebuild builds the re-plans' problem (no job: nothing to cancel)
        # re-entrant: the slot's on_turn takes it, also when the slot is freed or a goal queued under it
        self._jobs_lock = threading.RLock()
        self._closing = threading.Event()  # shutting down: every open goal and call is answered CANCELED
        self._open = 0  # execute and service callbacks that have not returned yet (under _jobs_lock)
        self._last_solve: dict | None = None  # what /diagnostics reports of the last finished solve
        self._warm: dict[tuple, object] = {}
        self._plans: OrderedDict[tuple[int, int], object] = OrderedDict()  # by assist profile stamp, PLANS_KEPT
        self._dof_names = list(subject_model().dof_names)
        self._player = PredictionPlayer(self, self._p("subject.stature") or None, self._p("subject.mass") or None)
        self._queued_timer = self.create_timer(QUEUED_PERIOD, self._queued_feedback, callback_group=self._group,
                                               autostart=False)
        self._action = ActionServer(
            self, PlanLift, "~/plan_lift", execute_callback=self._execute, goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel,
            callback_group=self._group, result_timeout=RESULT_TIMEOUT)
        self._service = self.create_service(PredictLift, "~/predict_lift", self._on_predict,
                                            callback_group=self._group)
        self._replan_service = self.create_service(ReplanLift, "~/replan_lift", self._on_replan,
                                                   callback_group=self._group)
        publish_diagnostics(self, self._diagnostics)
        if self._p("prebuild"):
            threading.Thread(target=self._prebuild, name="prebuild", daemon=True).start()
        self.get_logger().info(
            f"ready: action {self._action_name()}, grid n_times={self._p('problem.n_times')}, "
            f"n_control={self._p('problem.n_control')}, solver {self._p('solver.name')}, "
            f"max_solve_time {self._p('max_solve_time')} s")

    # ------------------------------------------------------------------ parameters
    def _p(self, name: str):
        return self.get_parameter(name).value

    def _action_name(self) -> str:
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{self.get_name()}/plan_lift"

    def _on_parameters(self, params) -> SetParametersResult:
        """Valid changes (SCHEMA checked them): the goal queue's length applies at once."""
        for p in params:
            if p.name == "max_queued_goals":
                self._slot.max_waiting = int(p.value)
        return SetParametersResult(successful=True)

    def _options(self) -> tuple[ProblemOptions, SolverOptions, float]:
        problem = ProblemOptions(n_control=self._p("problem.n_control"), n_times=self._p("problem.n_times"),
                                 threads=self._p("problem.threads"), hessian=self._p("problem.hessian"),
                                 compiled=self._p("problem.compiled"))
        max_time = float(self._p("max_solve_time"))
        solver = SolverOptions(solver=self._p("solver.name"), tol=self._p("solver.tol"),
                               constraint_tol=self._p("solver.constraint_tol"),
                               acceptable_tol=self._p("solver.acceptable_tol"), max_iter=self._p("solver.max_iter"),
                               max_time=max_time, starts=tuple(self._p("solver.start_postures")))
        return problem, solver, max_time

    def _task(self, msg) -> CheckedTask:
        """The task checked once (fields, path, reach) before it waits for the solver, which does not check it
        again (predict_checked); else TaskError naming the message's field."""
        return conv.checked_task_from_msg(msg, dof_names=self._dof_names,
                                          default_stature=self._p("subject.stature") or None,
                                          default_mass=self._p("subject.mass") or None)

    # ------------------------------------------------------------------ solving
    def _job(self, checked: CheckedTask, ticket: int, rest_of_plan=None) -> SolveJob:
        """The solve of a checked task: warm from the last converged prediction of its problem (``warm_start``),
        or for a re-plan (``rest_of_plan``) from the plan's rest, whose result is no start for whole lifts."""
        problem, solver, max_time = self._options()
        if rest_of_plan is not None:
            max_time = min(max_time, float(self._p("replan_max_solve_time")))
            solver = replace(solver, max_time=max_time)
        task = checked.task
        key = (problem, task.stature, task.mass, task.objective)
        warm = rest_of_plan if rest_of_plan is not None else self._warm.get(key) if self._p("warm_start") else None

        def finished(job: SolveJob) -> None:
            self._slot.release(ticket)
            with self._jobs_lock:
                self._live.discard(job)
            if job.result is not None and job.result.success and rest_of_plan is None:
                self._warm[key] = job.result

        # The solver's own wall-time limit (IPOPT max_wall_time) normally ends the solve; the job's limit,
        # a little later, is the backstop for solvers without one (sqpmethod).
        return SolveJob(predict_checked, checked, problem, solver, warm_start=warm,
                        max_solve_time=1.05 * max_time + 1.0, on_finish=finished)

    def _start(self, job: SolveJob, ticket: int) -> bool:
        """Start a job's thread, unless the node shuts down (then its ticket is released and False returned)."""
        with self._jobs_lock:
            if self._closing.is_set():
                self._slot.release(ticket)
                return False
            self._live.add(job)
        job.start()
        return True

    def _prebuild(self) -> None:
        # a background solve: goals that arrive meanwhile are admitted as when idle, the first one waits for the
        # build instead of doing it. None: a goal or call came first (this thread ran late) and builds it itself
        try:
            checked = check_task(LiftTask(stature=self._p("subject.stature") or None,
                                          mass=self._p("subject.mass") or None))
        except TaskError as exc:
            self.get_logger().error(f"prebuild failed: the default task: {exc}")
            return
        ticket = self._slot.try_acquire(background=True)
        if ticket is None:
            return
        job = self._job(checked, ticket)
        job.cancel()  # stops at the first iteration: only the build and the initial guess run
        with self._jobs_lock:
            self._jobs[b"prebuild"] = job
        t0 = time.monotonic()
        try:
            if not self._start(job, ticket):
                return
            job.wait()
        finally:
            with self._jobs_lock:
                self._jobs.pop(b"prebuild", None)
        if job.error is not None:
            self.get_logger().error(f"prebuild failed: {job.error!r}")
            return
        # the problem of a re-plan (a lift that starts in motion), so that the first re-plan does not build it; in
        # the solve slot (CasADi's functions are not re-entrant), unless a goal or call came first
        ticket = None if self._closing.is_set() else self._slot.try_acquire(background=True)
        if ticket is not None:
            with self._jobs_lock:
                self._preparing = True
            try:
                model = checked.model
                state = Continuation((0.0,) * model.ndof, (0.0,) * model.ndof, (model.dof_names[model.body_dofs[0]],))
                problem, solver, _ = self._options()
                prepare(check_task(replace(checked.task, continuation=state)), problem, solver)
            finally:
                with self._jobs_lock:
                    self._preparing = False
                self._slot.release(ticket)
        self.get_logger().info(f"prebuild: problem built in {time.monotonic() - t0:.1f} s (with the one of re-plans)")

    def _finish(self, job: SolveJob, task_msg, result, publish: bool = True) -> tuple[ResultCode, bool]:
        """Fill ``result`` (PlanLift.Result, PredictLift.Response or ReplanLift.Response) from a finished job and
        publish it (not a re-plan: ``publish`` False); returns (result code, whether the prediction was canceled)."""
        if job.error is not None:
            if isinstance(job.error, ValueError):  # the solve's own task checks (e.g. no feasible start)
                error = job.error if isinstance(job.error, TaskError) else TaskError(None, str(job.error))
                code = _invalid(result, conv.msg_task_error(error))
            else:
                code = _answer(result, ResultCode.INTERNAL, f"{type(job.error).__name__}: {job.error}")
                self.get_logger().error(f"solve failed: {result.error_string}")
            self._last_solve = {"code": code, "status": "error", "iterations": 0, "solve_time": 0.0,
                                "finished": time.monotonic()}
            return code, False
        pred = job.result
        if pred.status == "canceled" and not job.timed_out:
            return _answer(result, ResultCode.CANCELED, f"canceled after {pred.iterations} iterations"), True
        msg = conv.prediction_to_msg(pred, task_msg=task_msg, stamp=self.get_clock().now().to_msg(),
                                     frame_id=self._p("frame_id"))
        if job.timed_out:
            msg.status = "max_solve_time_exceeded"
        result.prediction = msg
        code = _answer(result, *conv.result_code(pred, job.timed_out))
        self._last_solve = {"code": code, "status": pred.status,
                            "iterations": int(pred.iterations), "solve_time": float(pred.solve_time),
                            "finished": time.monotonic()}
        stamp = msg.assist_profile.header.stamp
        with self._jobs_lock:
            self._plans[(stamp.sec, stamp.nanosec)] = pred
            while len(self._plans) > PLANS_KEPT:
                self._plans.popitem(last=False)
        if publish:
            self._player.show(pred, msg)
            self._pub_prediction.publish(msg)
            if pred.success or self._p("publish_unconverged"):
                self._pub_trajectory.publish(msg.trajectory)
                self._pub_assist.publish(msg.assist_profile)
        self.get_logger().info(
            f"{code}: {pred.status}, {pred.iterations} iterations, "
            f"solve {pred.solve_time:.2f} s, effort {pred.effort_objective:.1f} N²·m²·s")
        return code, False

    # ------------------------------------------------------------------ action
    def _on_goal(self, goal_request) -> GoalResponse:
        """Admit a goal while the queue has room (it reserves a place), else reject it."""
        if self._closing.is_set():
            self.get_logger().warn("goal rejected: the planner is shutting down")
            return GoalResponse.REJECT
        if self._slot.reserve():
            return GoalResponse.ACCEPT
        self.get_logger().warn(f"goal rejected: {self._slot.waiting} goals already wait "
                               f"(max_queued_goals {self._slot.max_waiting} behind a solving goal)")
        return GoalResponse.REJECT

    def _goal(self, goal_handle: ServerGoalHandle) -> _Goal:
        """The record of an accepted goal, made by the first of its handle_accepted and cancel callbacks (under
        _jobs_lock)."""
        gid = bytes(goal_handle.goal_id.uuid)
        if gid not in self._goals:
            self._goals[gid] = _Goal(goal_handle)
        return self._goals[gid]

    def _on_accepted(self, goal_handle: ServerGoalHandle) -> None:
        """Validate an accepted goal, then queue it for the solver, or execute it at once to answer it unsolved
        (invalid, canceled, shutting down)."""
        with self._jobs_lock:
            goal = self._goal(goal_handle)
            check = not (goal.canceled or self._closing.is_set())
        if check:
            try:
                goal.checked = self._task(goal_handle.request.task)
            except Exception as exc:  # noqa: BLE001 - answered INVALID_TASK (a TaskError) or INTERNAL
                goal.error = exc
        with self._jobs_lock:
            queue = goal.checked is not None and not (goal.canceled or self._closing.is_set())
            if queue:
                self._queue(goal)
            else:
                self._slot.unreserve()
        if not queue:
            goal_handle.execute()

    def _queue(self, goal: _Goal) -> None:
        """Wait for its turn: put a checked goal in the solve slot's queue, with QUEUED feedback until its turn."""
        goal.queued = True
        goal.ticket = self._slot.enqueue(goal)  # on_turn may give it the solver at once
        if goal.queued:
            self._feedback(goal.handle, PlanLift.Feedback.QUEUED, goal.t0)
            if self._queued_timer.is_canceled():
                self._queued_timer.reset()

    def _queued_feedback(self) -> None:
        """QUEUED feedback to every goal waiting for the solver, every QUEUED_PERIOD while any waits."""
        with self._jobs_lock:
            waiting = [goal for goal in self._goals.values() if goal.queued]
            for goal in waiting:
                self._feedback(goal.handle, PlanLift.Feedback.QUEUED, goal.t0)
            if not waiting:
                self._queued_timer.cancel()

    def _on_turn(self, ticket: int, goal: _Goal) -> None:
        """SolveSlot's on_turn: the solver is free for the goal heading the queue, which holds it now: execute it."""
        with self._jobs_lock:
            goal.ticket, goal.queued, goal.turn = ticket, False, True
        goal.handle.execute()

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        """Accept every cancel: a queued goal leaves the queue and is answered at once, a solving goal's job is
        canceled (which wakes the goal's execute callback)."""
        withdrawn = False
        with self._jobs_lock:
            if bytes(goal_handle.goal_id.uuid) not in self._goals and not goal_handle.is_active:
                return CancelResponse.ACCEPT  # answered meanwhile
            goal = self._goal(goal_handle)
            goal.canceled = True
            job = self._jobs.get(goal.gid)
            if goal.queued and self._slot.withdraw(goal.ticket):
                goal.queued, withdrawn = False, True
        if job is not None:
            job.cancel()
        elif withdrawn:
            goal_handle.execute()
        return CancelResponse.ACCEPT

    def _feedback(self, goal_handle: ServerGoalHandle, phase: int, t0: float, progress=None) -> None:
        fb = PlanLift.Feedback(phase=phase, elapsed=time.monotonic() - t0)
        if progress is not None:
            fb.iteration = int(progress.iteration)
            fb.objective = float(progress.objective)
            fb.constraint_violation = float(progress.constraint_violation)
        goal_handle.publish_feedback(fb)

    def _execute(self, goal_handle: ServerGoalHandle):
        return self._counted(self._execute_goal, goal_handle)

    def _counted(self, callback, *args):
        """Run a goal's or call's callback counted as open until it returns (``shutdown_pending``)."""
        with self._jobs_lock:
            self._open += 1
        try:
            return callback(*args)
        finally:
            with self._jobs_lock:
                self._open -= 1

    def _shutdown_result(self, goal_handle: ServerGoalHandle, result, what: str):
        """End a goal that is not canceled by its client because the node shuts down: CANCELED (its
        status is ABORTED: an action server can only cancel a goal its client asked to cancel)."""
        _answer(result, ResultCode.CANCELED, f"canceled{' ' + what if what else ''}: the planner is shutting down")
        goal_handle.abort()
        return result

    def _mark_canceled(self, goal_handle: ServerGoalHandle) -> None:
        """Give a goal its client canceled the status CANCELED, once the action server has marked it CANCELING
        (it does so right after the cancel callback that woke this goal returns)."""
        deadline = time.monotonic() + CANCEL_STATE_WAIT
        while goal_handle.is_active and not goal_handle.is_cancel_requested and time.monotonic() < deadline:
            time.sleep(0.001)
        goal_handle.canceled()

    def _execute_goal(self, goal_handle: ServerGoalHandle):
        """The execute callback: solve a goal whose turn came, or answer one that ends unsolved."""
        gid = bytes(goal_handle.goal_id.uuid)
        with self._jobs_lock:
            goal = self._goals[gid]
        try:
            return self._solve_goal(goal) if goal.turn else self._answer_unsolved(goal, PlanLift.Result())
        finally:
            with self._jobs_lock:
                self._goals.pop(gid, None)
                self._jobs.pop(gid, None)

    def _answer_unsolved(self, goal: _Goal, result):
        """Answer a goal that ends without a solve: invalid, failed, canceled by its client or by the shutdown."""
        if isinstance(goal.error, TaskError):
            _invalid(result, goal.error)
            self.get_logger().warn(f"goal rejected as invalid: {result.error_string}")
            goal.handle.abort()
        elif goal.error is not None:
            _answer(result, ResultCode.INTERNAL, f"{type(goal.error).__name__}: {goal.error}")
            self.get_logger().error(f"goal failed: {goal.error!r}")
            goal.handle.abort()
        elif goal.canceled:
            _answer(result, ResultCode.CANCELED, "canceled while queued")
            self._mark_canceled(goal.handle)
        else:
            return self._shutdown_result(goal.handle, result,
                                         "before it started" if goal.ticket is None else "while queued")
        return result

    def _solve_goal(self, goal: _Goal):
        """Solve a goal that holds the solver and answer it; INTERNAL if that fails (the slot is not left held)."""
        result = PlanLift.Result()
        job = None
        try:
            job = self._job(goal.checked, goal.ticket)
            with self._jobs_lock:
                canceled = goal.canceled  # else a cancel from now on finds the job
                if not canceled:
                    self._jobs[goal.gid] = job
            if canceled:  # before its solve started
                self._slot.release(goal.ticket)
                return self._answer_unsolved(goal, result)
            if not self._start(job, goal.ticket):
                return self._shutdown_result(goal.handle, result, "before it started")
            self._feedback(goal.handle, PlanLift.Feedback.BUILDING, goal.t0)
            stopped_at = self._await_solve(goal, job)
            if stopped_at is not None:
                return self._answer_stopped(goal, result, stopped_at)
            return self._answer_solved(goal, job, result)
        except Exception as exc:  # noqa: BLE001 - the client gets INTERNAL, the node keeps serving
            self.get_logger().error(f"goal failed: {exc!r}")
            if job is None or not job.started:  # never leave the slot held by a solve that did not start
                self._slot.release(goal.ticket)
            _answer(result, ResultCode.INTERNAL, f"{type(exc).__name__}: {exc}")
            if goal.handle.is_active:
                goal.handle.abort()
            return result

    def _await_solve(self, goal: _Goal, job: SolveJob) -> int | None:
        """Forward the job's progress as SOLVING feedback (at most one per FEEDBACK_PERIOD) until it finishes
        (None) or is canceled by the goal's client or the shutdown (the iterations so far)."""
        seen, due = 0, 0.0
        while True:
            hold = due - time.monotonic()  # progress wakes this thread only once the next feedback is due
            n, progress = job.wait_change(None, hold) if hold > 0 else job.wait_change(seen)
            if job.done:
                return None
            if job.cancel_requested:  # the solver stops at its next iteration and then frees the slot
                return n
            if n > seen and hold <= 0:
                seen, due = n, time.monotonic() + FEEDBACK_PERIOD
                self._feedback(goal.handle, PlanLift.Feedback.SOLVING, goal.t0, progress)

    def _answer_stopped(self, goal: _Goal, result, iterations: int):
        """Answer a goal whose solve is being stopped: canceled by its client, or by the shutdown."""
        if not goal.canceled:
            return self._shutdown_result(goal.handle, result, f"after {iterations} iterations")
        _answer(result, ResultCode.CANCELED, f"canceled after {iterations} iterations")
        self._mark_canceled(goal.handle)
        self.get_logger().info(f"goal canceled after {iterations} iterations")
        return result

    def _answer_solved(self, goal: _Goal, job: SolveJob, result):
        """Answer a goal from its finished solve (published by _finish)."""
        code, canceled = self._finish(job, goal.handle.request.task, result)
        if canceled and not goal.canceled:  # the solve stopped for the shutdown
            return self._shutdown_result(goal.handle, result, "")
        if canceled:
            self._mark_canceled(goal.handle)
        elif code == ResultCode.SUCCESS:
            goal.handle.succeed()
        else:
            goal.handle.abort()
        return result

    # ------------------------------------------------------------------ service
    def _on_predict(self, request, response):
        return self._counted(self._predict, request, response)

    def _predict(self, request, response):
        if self._closing.is_set():
            _answer(response, ResultCode.CANCELED, "the planner is shutting down")
            return response
        try:
            checked = self._task(request.task)
        except TaskError as exc:
            _invalid(response, exc)
            return response
        return self._call(checked, request.task, response)

    def _on_replan(self, request, response):
        return self._counted(self._replan, request, response)

    def _replan(self, request, response):
        if self._closing.is_set():
            _answer(response, ResultCode.CANCELED, "the planner is shutting down")
            return response
        stamp = (request.plan_stamp.sec, request.plan_stamp.nanosec)
        with self._jobs_lock:
            plan = self._plans.get(stamp)
            if plan is not None:  # kept as recently used: a lift's plan outlives the re-plans of its lifts
                self._plans.move_to_end(stamp)
        try:
            if plan is None:
                raise TaskError("plan_stamp", f"plan_stamp: no plan of this planner has the stamp "
                                f"{stamp[0]}.{stamp[1]:09d} (it keeps the {PLANS_KEPT} last made or used)")
            checked = conv.continuation_from_request(plan, request)
        except TaskError as exc:
            _answer(response, ResultCode.INVALID_TASK, conv.replan_request_error(exc))
            response.error_field = exc.field or ""
            self.get_logger().warn(f"re-plan rejected: {response.error_string}")
            return response
        return self._call(checked, None, response, rest_of(plan, request.plan_time, checked.task))

    def _call(self, checked: CheckedTask, task_msg, response, rest_of_plan=None):
        """Solve a service call's checked task, unless a solve runs or goals wait (BUSY); a re-plan
        (``rest_of_plan``) from the plan's rest, and not published."""
        ticket = self._slot.try_acquire()
        if ticket is None:
            _answer(response, ResultCode.BUSY, f"the planner is solving ({self._slot.waiting} goals waiting) and "
                                               f"does not queue service calls; use the action {self._action_name()} "
                                               f"to queue")
            return response
        try:
            job = self._job(checked, ticket, rest_of_plan)
        except Exception as exc:  # noqa: BLE001
            self._slot.release(ticket)
            _answer(response, ResultCode.INTERNAL, f"{type(exc).__name__}: {exc}")
            return response
        key = b"service:%d" % ticket  # next to the goal ids, so that shutdown cancels it too
        with self._jobs_lock:
            self._jobs[key] = job
        try:
            if not self._start(job, ticket):
                _answer(response, ResultCode.CANCELED, "the planner is shutting down")
                return response
            n, _ = job.wait_change()  # its end, or the shutdown's cancel
            if not job.done:
                _answer(response, ResultCode.CANCELED, f"canceled after {n} iterations: the planner is shutting down")
                return response
        finally:
            with self._jobs_lock:
                self._jobs.pop(key, None)
        self._finish(job, task_msg, response, publish=rest_of_plan is None)
        return response

    def _diagnostics(self) -> tuple[bytes, str, dict]:
        with self._jobs_lock:
            solving = [k for k, job in self._jobs.items() if job.started and not job.done]
        values = {"busy": self._slot.busy, "solving": bool(solving), "prebuilding": b"prebuild" in solving,
                  "goals_waiting": self._slot.waiting, "max_queued_goals": self._slot.max_waiting, **heap_stats()}
        last = self._last_solve
        if last is not None:
            values.update({"last_solve_code": last["code"], "last_solve_status": last["status"],
                           "last_solve_iterations": last["iterations"], "last_solve_time": last["solve_time"],
                           "last_solve_age": time.monotonic() - last["finished"]})
        if self._closing.is_set():
            return DiagnosticStatus.WARN, "shutting down", values
        if last is not None and last["code"] == ResultCode.INTERNAL:
            return DiagnosticStatus.WARN, "the last solve failed (INTERNAL)", values
        state = "solving" if solving else "idle"
        return DiagnosticStatus.OK, f"{state}, {values['goals_waiting']} goals waiting", values

    # ------------------------------------------------------------------ shutdown
    def begin_shutdown(self) -> None:
        """SIGINT/SIGTERM (node_common.spin_node): refuse new goals and calls, stop the running solve (and the
        prebuild) and answer every goal in flight or queued and every open service call CANCELED; the
        executor spins while shutdown_pending()."""
        if self._closing.is_set():
            return
        self._closing.set()
        withdrawn = []
        with self._jobs_lock:
            jobs = set(self._jobs.values()) | self._live
            for goal in self._goals.values():
                if goal.queued and self._slot.withdraw(goal.ticket):
                    goal.queued = False
                    withdrawn.append(goal)
        for job in jobs:
            job.cancel()
        for goal in withdrawn:  # answered by their execute callbacks
            goal.handle.execute()
        if jobs:
            self.get_logger().info(f"shutting down: canceled {len(jobs)} running solve(s)")

    def shutdown_pending(self) -> bool:
        """Goals or calls still to be answered (accepted goals whose execution has not begun included)."""
        with self._jobs_lock:
            return self._open > 0 or self._slot.reserved > 0 or bool(self._goals)

    def solving(self) -> bool:
        """A solve (or the prebuild) still runs in its thread, its goal or call answered or not."""
        with self._jobs_lock:
            return bool(self._live) or self._preparing

    def destroy_node(self) -> None:
        self.begin_shutdown()
        with self._jobs_lock:
            jobs = list(self._live)
        deadline = time.monotonic() + SOLVE_STOP_WAIT
        for job in jobs:  # a solve stops at its next iteration; a problem being built does not
            job.wait(max(deadline - time.monotonic(), 0.0))
        self._player.destroy()
        self._action.destroy()
        super().destroy_node()


def _answer(result, code: ResultCode, error_string: str) -> ResultCode:
    """Set the error code and string of a PlanLift.Result or PredictLift.Response."""
    result.error_code, result.error_string = code.ros, error_string
    return code


def _invalid(result, exc: TaskError) -> ResultCode:
    """INVALID_TASK with the error string of a TaskError about the LiftTask message and its field."""
    code = _answer(result, ResultCode.INVALID_TASK, conv.task_error_string(exc))
    result.error_field = exc.field or ""
    return code


def main(args=None) -> None:
    nodes: list[LiftPlannerNode] = []

    def make(**kwargs) -> LiftPlannerNode:
        nodes.append(LiftPlannerNode(**kwargs))
        return nodes[-1]

    spin_node(make, args, make_executor=lambda: MultiThreadedExecutor(num_threads=EXECUTOR_THREADS))
    if nodes and nodes[0].solving():
        # A problem still being built (CasADi, no iteration callback) cannot be stopped, and the interpreter's
        # exit would wait for, or abort on, its native threads: its result is not wanted, exit now, with no
        # compiler of its machine code left running.
        stop_compilers()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


if __name__ == "__main__":
    main()
