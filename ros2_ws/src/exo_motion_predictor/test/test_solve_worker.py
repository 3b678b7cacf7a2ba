"""ros/solve_worker: the planner's queue policy and cancellable solve jobs, with a fake solve
function (no ROS, no optimiser)."""
import threading
import time
from dataclasses import dataclass

import pytest

from exo_motion_predictor.ros.solve_worker import SolveJob, SolveSlot


@dataclass
class P:
    iteration: int
    elapsed: float


def fake_predict(iterations=10_000, period=0.01, error=None):
    """Calls progress every `period` s; returns ('canceled', n) when it returns True, else ('done', n)."""
    def predict(task, problem_options, solver_options, warm_start=None, progress=None):
        if error:
            raise error
        t0 = time.monotonic()
        for i in range(1, iterations + 1):
            time.sleep(period)
            if progress(P(i, time.monotonic() - t0)):
                return ("canceled", i, task)
        return ("done", iterations, task)
    return predict


class Turns:
    """A slot's on_turn: records the (ticket, item) handed the solver, in order."""

    def __init__(self) -> None:
        self.given: list[tuple[int, object]] = []

    def __call__(self, ticket: int, item: object) -> None:
        self.given.append((ticket, item))

    @property
    def items(self) -> list[object]:
        return [item for _, item in self.given]


def test_slot_is_fifo_and_exclusive():
    turns = Turns()
    slot = SolveSlot(turns, max_waiting=2)
    assert slot.reserve() and slot.reserve() and slot.reserve()  # idle + 2 waiting
    assert not slot.reserve()
    a, b, c = slot.enqueue("a"), slot.enqueue("b"), slot.enqueue("c")
    assert turns.given == [(a, "a")]    # the idle solver is handed to the first at once, the others wait
    slot.release(a)
    assert turns.items == ["a", "b"]
    assert not slot.withdraw(b)         # b holds the solver: it is no longer queued
    slot.release(b)
    assert turns.items == ["a", "b", "c"]
    slot.release(c)
    assert not slot.busy and turns.items == ["a", "b", "c"]


def test_a_withdrawn_solve_is_never_handed_the_solver():
    turns = Turns()
    slot = SolveSlot(turns, max_waiting=2)
    assert slot.reserve() and slot.reserve() and slot.reserve()
    a, b, c = slot.enqueue("a"), slot.enqueue("b"), slot.enqueue("c")
    assert slot.withdraw(b) and not slot.withdraw(b)  # canceled while waiting
    slot.release(a)
    assert turns.given == [(a, "a"), (c, "c")]


def test_service_gets_the_slot_only_when_idle():
    slot = SolveSlot(Turns(), max_waiting=2)
    t = slot.try_acquire()
    assert t is not None and slot.try_acquire() is None
    slot.release(t)
    assert slot.reserve()
    assert slot.try_acquire() is None   # a goal is about to queue
    slot.unreserve()
    assert slot.try_acquire() is not None


def test_a_background_solve_takes_no_goals_place():
    turns = Turns()
    slot = SolveSlot(turns, max_waiting=2)
    prebuild = slot.try_acquire(background=True)
    assert prebuild is not None and slot.busy
    assert slot.try_acquire() is None                            # a service call is BUSY meanwhile
    assert slot.reserve() and slot.reserve() and slot.reserve()  # as when idle: the next solve + 2 waiting
    assert not slot.reserve()
    a = slot.enqueue("a")
    slot.enqueue("b"), slot.enqueue("c")
    assert turns.given == []                                     # the background solve holds the solver
    slot.release(prebuild)
    assert turns.given == [(a, "a")]
    assert not slot.reserve()                                    # a goal solves, 2 wait
    slot.release(a)
    assert slot.reserve()


def test_zero_queue_admits_only_when_idle():
    turns = Turns()
    slot = SolveSlot(turns, max_waiting=0)
    assert slot.reserve()
    t = slot.enqueue("t")
    assert turns.given == [(t, "t")]
    assert not slot.reserve()
    slot.release(t)
    assert slot.reserve()


def test_a_reservation_never_queued_expires():
    """A goal rclpy accepted but could not answer never reaches handle_accepted: its place is given back after
    ``reservation_timeout``, and the slot is idle again (the planner's shutdown does not wait for it)."""
    slot = SolveSlot(Turns(), max_waiting=0, reservation_timeout=0.05)
    assert slot.reserve() and not slot.reserve()
    assert slot.busy and slot.reserved == 1
    time.sleep(0.1)
    assert not slot.busy and slot.reserved == 0
    assert slot.reserve()


def test_job_runs_reports_progress_and_finishes():
    finished = []
    job = SolveJob(fake_predict(iterations=5), "task", None, None, on_finish=finished.append).start()
    assert job.wait(5.0)
    assert job.result == ("done", 5, "task") and job.error is None
    assert job.latest_progress()[0] == 5 and finished == [job]


def test_cancel_stops_at_the_next_iteration():
    job = SolveJob(fake_predict(period=0.05), "task", None, None).start()
    while job.latest_progress()[0] < 2:
        time.sleep(0.01)
    t0 = time.monotonic()
    job.cancel()
    assert job.wait(1.0)
    assert time.monotonic() - t0 < 0.2
    assert job.result[0] == "canceled" and not job.timed_out


def test_wait_change_wakes_on_progress_cancel_and_the_end():
    job = SolveJob(fake_predict(iterations=1000, period=0.01), "task", None, None).start()
    n, progress = job.wait_change(0, timeout=5.0)
    assert n >= 1 and progress.iteration == n                    # woken by the first report
    threading.Timer(0.05, job.cancel).start()
    job.wait_change(None, timeout=5.0)                           # no `seen`: woken by the cancel
    assert job.cancel_requested
    assert job.wait(5.0)
    assert job.wait_change(10**6, timeout=5.0)[0] < 10**6        # ended: returns at once


def test_max_solve_time_stops_and_flags_timeout():
    job = SolveJob(fake_predict(period=0.01), "task", None, None, max_solve_time=0.1).start()
    assert job.wait(2.0)
    assert job.result[0] == "canceled" and job.timed_out


def test_errors_are_kept_and_the_slot_is_released_after_the_thread_ends():
    slot = SolveSlot(Turns())
    t = slot.try_acquire()
    job = SolveJob(fake_predict(error=ValueError("load_mass must be >= 0")), "task", None, None,
                   on_finish=lambda j: slot.release(t)).start()
    assert job.wait(2.0)
    assert isinstance(job.error, ValueError) and job.result is None
    assert not slot.busy


def test_canceled_job_keeps_the_slot_until_it_really_stops():
    turns = Turns()
    slot = SolveSlot(turns)
    t = slot.try_acquire()
    gate = threading.Event()

    def slow(task, po, so, warm_start=None, progress=None):
        gate.wait(5.0)           # an iteration that takes a while
        progress(P(1, 0.0))
        return "stopped"
    job = SolveJob(slow, "task", None, None, on_finish=lambda j: slot.release(t)).start()
    job.cancel()
    assert slot.reserve()
    nxt = slot.enqueue("next")
    time.sleep(0.1)
    assert turns.given == []              # the canceled solve has not stopped yet
    gate.set()
    assert job.wait(2.0) and turns.given == [(nxt, "next")]  # handed over by the job's thread as it ends


@pytest.mark.parametrize("n", [3])
def test_concurrent_reservations_respect_the_limit(n):
    slot = SolveSlot(Turns(), max_waiting=n)
    t = slot.try_acquire()
    results = []
    threads = [threading.Thread(target=lambda: results.append(slot.reserve())) for _ in range(20)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert sum(results) == n
    slot.release(t)
