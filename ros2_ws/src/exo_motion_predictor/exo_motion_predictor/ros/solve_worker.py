"""Running core solves for the planner node: one at a time, in arrival order, cancellable.

No rclpy here (unit-testable with a fake solve function):

* ``SolveSlot`` admits solves to the single solver. The core's cached problem and solver are shared
  and not re-entrant, so exactly one solve runs at a time. Action goals take a place in a FIFO
  queue (``reserve`` when the goal arrives, refused when ``max_waiting`` goals already wait; then
  ``enqueue``). The slot hands itself to the queue's head whenever the solver is free and calls
  ``on_turn`` for it: no thread waits for its turn. A blocking service call only takes the slot
  when nothing runs or waits (``try_acquire``), else it is answered BUSY. The start-up prebuild
  takes it the same way as a background solve, which holds the solver but no goal's place.
* ``SolveJob`` runs ``predict_lift`` in its own thread. ``cancel()`` sets a threading.Event that
  the progress callback returns to the solver, so the solver stops at its next iteration; the
  caller does not wait for that. The job keeps the slot until its thread has really finished, so
  the next solve never overlaps a canceled one. ``wait_change`` blocks until the job's next
  progress report, its cancel or its end.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from typing import Any, Callable


RESERVATION_TIMEOUT = 10.0
"""s: a reservation not queued (``enqueue``) nor given back (``unreserve``) by then is dropped. rclpy calls
handle_accepted in the same coroutine right after it answers the goal request (milliseconds), but not at all when
that answer fails; a reservation kept then would hold a goal's place and keep the planner's shutdown waiting."""


class SolveSlot:
    """FIFO admission to one solver. Tickets are ints.

    ``on_turn(ticket, item)`` is called (outside the slot's lock, in the thread that freed the solver or
    queued the solve) when the solve ``enqueue``'d with ``item`` heads the queue and the solver is free: the ticket
    holds the slot then, until ``release``."""

    def __init__(self, on_turn: Callable[[int, Any], None], max_waiting: int = 2,
                 reservation_timeout: float = RESERVATION_TIMEOUT) -> None:
        self.max_waiting = max_waiting
        self.reservation_timeout = reservation_timeout
        self._on_turn = on_turn
        self._lock = threading.Lock()
        self._queue: deque[int] = deque()
        self._items: dict[int, Any] = {}  # by queued ticket
        self._reserved: deque[float] = deque()  # monotonic times of the reservations not queued yet, oldest first
        self._running: int | None = None
        self._background = False  # the running solve is a background one (takes no goal's place)
        self._tickets = itertools.count(1)

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._running is not None or bool(self._queue) or bool(self._live_reservations())

    @property
    def waiting(self) -> int:
        with self._lock:
            return len(self._queue) + len(self._live_reservations())

    @property
    def reserved(self) -> int:
        """Admitted solves not queued yet (goals accepted whose execution has not begun)."""
        with self._lock:
            return len(self._live_reservations())

    def reserve(self) -> bool:
        """Admit one more solve (an action goal) if it can run now or be one of at most ``max_waiting``
        solves that wait for the running one. A background solve is not counted: while it runs,
        ``max_waiting`` + 1 goals are admitted, as when idle."""
        with self._lock:
            admitted = (len(self._live_reservations()) + len(self._queue)
                        + (self._running is not None and not self._background))
            if admitted < self.max_waiting + 1:
                self._reserved.append(time.monotonic())
                return True
            return False

    def unreserve(self) -> None:
        """Give a reservation back without queueing (the goal was invalid)."""
        with self._lock:
            if self._reserved:
                self._reserved.popleft()

    def enqueue(self, item: Any = None) -> int:
        """Turn a reservation into a place at the end of the queue (``item``: what ``on_turn`` gets)."""
        with self._lock:
            if self._reserved:
                self._reserved.popleft()
            ticket = next(self._tickets)
            self._queue.append(ticket)
            self._items[ticket] = item
            turn = self._hand_over()
        self._notify_turn(turn)
        return ticket

    def withdraw(self, ticket: int) -> bool:
        """Leave the queue without solving (canceled while waiting); False if ``ticket`` was not queued (any more)."""
        with self._lock:
            try:
                self._queue.remove(ticket)
            except ValueError:
                return False
            self._items.pop(ticket, None)
            return True

    def try_acquire(self, background: bool = False) -> int | None:
        """Take the slot now if nothing runs or waits (a service call), else None. A ``background`` solve
        (the start-up prebuild) takes no goal's place (see ``reserve``)."""
        with self._lock:
            if self._running is None and not self._queue and not self._live_reservations():
                self._running = next(self._tickets)
                self._background = background
                return self._running
            return None

    def release(self, ticket: int) -> None:
        with self._lock:
            if self._running == ticket:
                self._running = None
                self._background = False
            turn = self._hand_over()
        self._notify_turn(turn)

    def _live_reservations(self) -> deque[float]:
        """Under the lock: the reservations, less those older than ``reservation_timeout`` (a goal rclpy accepted but
        could not tell its client about, which then never reaches handle_accepted: the client went away)."""
        now = time.monotonic()
        while self._reserved and now - self._reserved[0] > self.reservation_timeout:
            self._reserved.popleft()
        return self._reserved

    def _hand_over(self) -> tuple[int, Any] | None:
        """Under the lock: give the free solver to the queue's head; returns (ticket, item)."""
        if self._running is not None or not self._queue:
            return None
        ticket = self._queue.popleft()
        self._running = ticket
        return ticket, self._items.pop(ticket)

    def _notify_turn(self, turn: tuple[int, Any] | None) -> None:
        """Call ``on_turn`` for a hand-over (outside the lock)."""
        if turn is not None:
            self._on_turn(*turn)


class SolveJob:
    """One ``predict(task, problem_options, solver_options, warm_start=..., progress=...)`` call in a thread.

    ``max_solve_time`` (s, of solver iterations, as Progress.elapsed) stops the solve like a cancel but
    sets ``timed_out``. ``on_finish`` is called in the job's thread after the solve returned or raised
    (the planner releases the slot there)."""

    def __init__(self, predict: Callable[..., Any], task: Any, problem_options: Any, solver_options: Any,
                 warm_start: Any = None, max_solve_time: float = math.inf,
                 on_finish: Callable[["SolveJob"], None] | None = None) -> None:
        self._predict = predict
        self._args = (task, problem_options, solver_options)
        self._warm_start = warm_start
        self.max_solve_time = max_solve_time
        self._on_finish = on_finish
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)  # notified on progress, cancel and the end
        self._progress: Any = None
        self.progress_count = 0
        self.result: Any = None
        self.error: BaseException | None = None
        self.timed_out = False
        self.started = False
        self._thread = threading.Thread(target=self._run, name="solve-job", daemon=True)

    def start(self) -> "SolveJob":
        self._thread.start()
        self.started = True
        return self

    def cancel(self) -> None:
        self._cancel.set()
        with self._changed:
            self._changed.notify_all()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    def wait_change(self, seen: int | None = None, timeout: float | None = None) -> tuple[int, Any]:
        """Wait until the job is canceled or has finished or, with ``seen``, has more than ``seen`` progress
        reports (at most ``timeout`` s); returns ``latest_progress()``."""
        with self._changed:
            self._changed.wait_for(lambda: self._cancel.is_set() or self._done.is_set()
                                   or (seen is not None and self.progress_count > seen), timeout)
            return self.progress_count, self._progress

    def latest_progress(self) -> tuple[int, Any]:
        """(number of progress reports so far, the latest report or None)."""
        with self._lock:
            return self.progress_count, self._progress

    def _on_progress(self, progress: Any) -> bool:
        with self._changed:
            self._progress = progress
            self.progress_count += 1
            self._changed.notify_all()
        if getattr(progress, "elapsed", 0.0) > self.max_solve_time:
            self.timed_out = True
            return True
        return self._cancel.is_set()

    def _run(self) -> None:
        try:
            task, problem_options, solver_options = self._args
            self.result = self._predict(task, problem_options, solver_options, warm_start=self._warm_start,
                                        progress=self._on_progress)
        except BaseException as exc:  # noqa: BLE001 - reported to the caller
            self.error = exc
        finally:
            try:
                if self._on_finish is not None:
                    self._on_finish(self)
            finally:
                self._done.set()
                with self._changed:
                    self._changed.notify_all()
