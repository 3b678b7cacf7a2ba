"""What the suite's nodes share: the latched QoS of their result topics, their health on ``/diagnostics``, and
the one ``main()`` body (init, spin until Ctrl-C or shutdown, clean up)."""

from __future__ import annotations

import ctypes
import faulthandler
import gc
import signal
import sys
import time
from typing import Any, Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header

# results a late subscriber still gets: RELIABLE, TRANSIENT_LOCAL, the last one
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_PERIOD = 1.0  # s, period of each node's /diagnostics status
SPIN_PERIOD = 0.1  # s: longest wait of the executor between spins, the latency of SIGINT / SIGTERM
DRAIN_TIMEOUT = 1.0  # s: longest time a node's open requests are given to get their answers at shutdown
DRAIN_LINGER = 0.3   # s: spinning after the last answer, so that queued responses leave before the node goes
TEARDOWN_TIMEOUT = 10.0  # s: longest clean-up and exit after the spin ends; then the stacks are dumped and exit 1


class _Sigevent(ctypes.Structure):
    """The C library's struct sigevent (64 bytes on Linux) for a SIGEV_THREAD notification."""

    _fields_ = [("value", ctypes.c_void_p), ("signo", ctypes.c_int), ("notify", ctypes.c_int),
                ("function", ctypes.c_void_p), ("attributes", ctypes.c_void_p), ("pad", ctypes.c_int * 8)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("interval", ctypes.c_long * 2), ("value", ctypes.c_long * 2)]  # (s, ns) each


def exit_after(seconds: float, status: int) -> None:
    """End the process with `status` `seconds` from now, whatever its Python threads do: a POSIX timer
    (timer_create, CLOCK_MONOTONIC) whose SIGEV_THREAD notification calls the C library's ``_exit(status)`` in a
    thread of its own, so it needs no GIL (a thread of the process's can hold it in a call that never returns:
    rclpy's destruction of a node was seen to). Linux (glibc ≥ 2.34 has the timers in libc; else librt)."""
    libc = ctypes.CDLL(None, use_errno=True)
    lib = libc if hasattr(libc, "timer_create") else ctypes.CDLL("librt.so.1", use_errno=True)
    event = _Sigevent(value=status, notify=2, function=ctypes.cast(libc._exit, ctypes.c_void_p))  # SIGEV_THREAD
    timer = ctypes.c_void_p()
    if lib.timer_create(1, ctypes.byref(event), ctypes.byref(timer)) != 0:  # CLOCK_MONOTONIC
        raise OSError(ctypes.get_errno(), "timer_create failed")
    whole = int(seconds)
    spec = _Itimerspec(value=(ctypes.c_long * 2)(whole, int((seconds - whole) * 1e9)))
    if lib.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        raise OSError(ctypes.get_errno(), "timer_settime failed")


def publish_diagnostics(node: Node, status: Callable[[], tuple[bytes, str, Mapping[str, Any]]],
                        period: float = DIAGNOSTICS_PERIOD) -> None:
    """Publish the node's health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, one DiagnosticStatus
    named after the node's fully qualified name) every ``period`` s. ``status()`` returns (level: OK, WARN or
    ERROR of DiagnosticStatus, message, values); the values become key-value pairs (floats as ``%g``)."""
    pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
    name = node.get_fully_qualified_name()

    def tick() -> None:
        level, message, values = status()
        items = [KeyValue(key=k, value=f"{v:g}" if isinstance(v, float) else str(v)) for k, v in values.items()]
        pub.publish(DiagnosticArray(header=Header(stamp=node.get_clock().now().to_msg()), status=[
            DiagnosticStatus(level=level, name=name, message=message, hardware_id="", values=items)]))

    node.create_timer(period, tick)


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None,
              make_executor: Callable[[], Executor] = SingleThreadedExecutor,
              startup_errors: tuple[type[BaseException], ...] = (),
              teardown_timeout: float = TEARDOWN_TIMEOUT,
              destroy: Callable[[Node], None] | None = None) -> None:
    """Run one node in its own process until SIGINT or SIGTERM, then ``destroy(node)`` (by default its
    ``destroy_node``) and shut down. The node
    cleans up while its context is still valid (rclpy's own signal handler would shut the context down first,
    so a controller could not send its last zero command): the signals are recorded and end the spin loop,
    whose waits last at most SPIN_PERIOD. A node with ``begin_shutdown()`` and ``shutdown_pending()``
    is then drained: ``begin_shutdown`` (answer every open request), and the executor spins while
    ``shutdown_pending()`` (at most DRAIN_TIMEOUT), then DRAIN_LINGER more, so that the answers are sent by
    the node's still valid entities before ``destroy_node``. An invalid parameter value (rclpy's ParameterException,
    whose reason names the parameter) or an exception of ``startup_errors`` raised while the node is made is logged
    as fatal and exits with status 1 (e.g. a bridge that cannot open its port). The clean-up and the interpreter's
    exit (where the middleware deletes its participant) are bounded: a process still there ``teardown_timeout`` s
    after its spin ended writes every thread's stack to stderr and exits with status 1 (faulthandler; the
    controller bounds rclpy's destruction of its node on its own: exo_controller_node.destroy_within_bound).
    Once the node is made, the objects of start-up that are in use (the imported modules and the node: some
    43,000 in the controller, 80,000 in the planner) are frozen (``gc.freeze``): a full collection no longer
    walks them (one took 40 ms in the controller, eight of its control ticks, and 68 ms in the planner)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = executor = None
    failed = False
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        gc.collect()  # the start-up garbage freed, not frozen
        gc.freeze()
        while executor.context.ok() and not _signals:
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterException, *startup_errors) as exc:
        get_logger("spin_node").fatal(f"{type(exc).__name__}: {exc}")
        failed = True
    finally:
        faulthandler.dump_traceback_later(teardown_timeout, exit=True)
        if node is not None:
            if executor is not None:
                _drain(node, executor)
            if destroy is None:
                node.destroy_node()
            else:
                destroy(node)
        rclpy.try_shutdown()
    if failed:
        sys.exit(1)


def _drain(node: Node, executor: Executor) -> None:
    """Let the node answer its open requests while its executor still spins (see spin_node)."""
    begin, pending = getattr(node, "begin_shutdown", None), getattr(node, "shutdown_pending", None)
    if begin is None or pending is None:
        return
    try:
        begin()
        deadline = time.monotonic() + DRAIN_TIMEOUT
        while executor.context.ok() and pending() and time.monotonic() < deadline and len(_signals) < 2:
            executor.spin_once(timeout_sec=0.01)
        linger = time.monotonic() + DRAIN_LINGER
        while executor.context.ok() and time.monotonic() < linger and len(_signals) < 2:  # a second signal: go now
            executor.spin_once(timeout_sec=0.01)
    except ExternalShutdownException:
        pass


_signals: list[int] = []  # the SIGINT / SIGTERM received


def _interrupt(signum, frame) -> None:  # noqa: ARG001 - signal handler
    """Record the signal; the spin loop ends within SPIN_PERIOD. Not an exception raised here: it would land at
    whatever bytecode runs, e.g. inside rclpy's construction of an executor task (whose __del__ then fails)."""
    _signals.append(signum)
