"""What the suite's nodes share: the latched QoS of their result topics, parameter descriptors with ranges,
and the one ``main()`` body (init, spin until Ctrl-C or shutdown, clean up)."""

from __future__ import annotations

import signal
import sys
from typing import Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

# results a late subscriber still gets: RELIABLE, TRANSIENT_LOCAL, the last one
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SPIN_PERIOD = 0.1  # s: longest wait of the executor between spins, the latency of SIGINT / SIGTERM


def descriptor(name: str, default, description: str, limits: tuple | Sequence[str] | None = None,
               read_only: bool = False) -> ParameterDescriptor:
    """A parameter's descriptor: ``limits`` (lo, hi) becomes an integer or floating-point range (by the type of
    ``default``), a sequence of names the allowed choices."""
    d = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if limits is None:
        return d
    if isinstance(default, str):
        d.additional_constraints = "one of: " + ", ".join(limits)
    elif isinstance(default, int) and not isinstance(default, bool):
        d.integer_range = [IntegerRange(from_value=int(limits[0]), to_value=int(limits[1]), step=1)]
    else:
        d.floating_point_range = [FloatingPointRange(from_value=float(limits[0]), to_value=float(limits[1]),
                                                     step=0.0)]
    return d


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None,
              make_executor: Callable[[], Executor] = SingleThreadedExecutor,
              startup_errors: tuple[type[BaseException], ...] = ()) -> None:
    """Run one node in its own process until SIGINT or SIGTERM, then ``destroy_node`` and shut down. The node
    cleans up while its context is still valid (rclpy's own signal handler would shut the context down first,
    so a controller could not send its last zero command): the signals raise KeyboardInterrupt in the spin
    loop, whose waits last at most SPIN_PERIOD. An exception of ``startup_errors`` raised while the node is
    made is logged as fatal and exits with status 1 (e.g. a bridge that cannot open its port)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    failed = False
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        while executor.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except startup_errors as exc:
        get_logger("spin_node").fatal(f"{type(exc).__name__}: {exc}")
        failed = True
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        sys.exit(1)


def _interrupt(signum, frame) -> None:  # noqa: ARG001 - signal handler
    raise KeyboardInterrupt
