"""When the wearer departs from the plan: the re-plan's trigger, request and switch (plain Python, NumPy only).

The phase observer (assist/phase.py) follows a wearer who lifts slower, faster or in another posture than
planned, but the profile it looks up stays the one predicted for the planned motion: a wearer at 0.6× of the
plan's pace, or with the knees bent 0.2 rad more, gets the moments of another lift. In phase mode the
controller then asks the planner for the rest of the lift from the measured state (continuation.py, through
the planner's ``~/replan_lift``) and switches to it.

* Departure (``DepartureMonitor``): for ``window`` s without a break, either the phase rate estimate is more
  than ``rate_departure`` from 1 and its standard deviation less than half that (the observer is sure of the
  pace: not the start, where the rate is still unknown), or the posture is more than ``posture_departure``
  from the path (inside the tolerance tube, whose exit is a fault instead). Never while the wearer waits at
  the start or pauses (phase rate below ``min_rate``: the observer holds the phase, and a plan for so slow a
  pace would outlast any task), while a re-plan is pending, after ``max_replans`` in this lift, or when the
  rest of the lift at the wearer's pace is shorter than ``min_remaining``.
* Request (``ReplanRequest``): the plan time (phase) and phase rate, the measured angles and rates, the
  monotonic time of the measurement.
* Switch (``AssistPlayback.continue_with``): a re-plan is used only if it arrives within ``timeout`` of its
  request and the lift it continues is still played; the observer's state is mapped onto the new plan,
  whose time 0 is the request's instant at the request's pace: s' = (s − s_r)/r, ṡ' = ṡ/r (``mapped_state``);
  and the command blends from the old profile to the new one over ``blend_time`` (linearly, both looked up at their own
  phase), through the same saturation and rate limit, so the command never steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .phase import START_RATE_STD, ObserverState, PhaseTracker, require_positive


@dataclass(frozen=True)
class ReplanLimits:
    """When and how the controller re-plans (module docstring): ``rate_departure`` [1], ``posture_departure``
    [rad, Euclidean over the tracked joints], ``window`` [s], ``timeout`` [s], ``blend_time`` [s],
    ``max_replans`` per lift, ``min_remaining`` [s], ``min_rate`` [1]. ``enabled`` False: never."""

    enabled: bool = True
    rate_departure: float = 0.25
    posture_departure: float = 0.1
    window: float = 0.15
    timeout: float = 1.0
    blend_time: float = 0.15
    max_replans: int = 2
    min_remaining: float = 0.5
    min_rate: float = 0.3

    def validate(self) -> None:
        require_positive(self, prefix="replan ")
        if self.max_replans < 0:
            raise ValueError(f"replan max_replans must be >= 0, got {self.max_replans}")


@dataclass(frozen=True)
class ReplanRequest:
    """What the planner needs for the rest of the lift: ``plan_time`` [s] and ``phase_rate`` [1] of the
    observer, the tracked joints' measured ``angles`` [rad] and ``rates`` [rad/s], measured at monotonic
    ``time`` [s]; ``reason`` says which departure."""

    plan_time: float
    phase_rate: float
    angles: np.ndarray
    rates: np.ndarray
    time: float
    reason: str


class DepartureMonitor:
    """Says when the wearer has departed from the plan long enough to re-plan (module docstring)."""

    def __init__(self, limits: ReplanLimits) -> None:
        limits.validate()
        self.limits = limits
        self._since: float | None = None

    def reset(self) -> None:
        self._since = None

    def departure(self, tracker: PhaseTracker, now: float) -> str:
        """The departure that has lasted ``window`` at `now` ("" when none)."""
        st, lim = tracker.state, self.limits
        reason = ""
        if st is not None and not tracker.fault and not tracker.finished and st.rate >= lim.min_rate:
            rate_std = math.sqrt(max(st.covariance[1, 1], 0.0))
            if abs(st.rate - 1.0) > lim.rate_departure and rate_std < lim.rate_departure / 2:
                reason = f"pace {st.rate:.2f}x of the plan's"
            elif tracker.distance > lim.posture_departure:
                reason = f"posture {tracker.distance:.3f} rad from the path"
        if not reason:
            self._since = None
            return ""
        if self._since is None:
            self._since = now
        return reason if now - self._since >= lim.window else ""


def mapped_state(state: ObserverState, request: ReplanRequest) -> ObserverState:
    """The observer's state on the re-plan of `request`: its time 0 is the request's plan time, run at the
    request's rate r, so s' = (s − s_r)/r and ṡ' = ṡ/r (variances divided by r²), the rate's at least as uncertain
    as that of an observer that has just engaged (assist.phase.START_RATE_STD): the old observer's rate may lag a
    wearer whose posture departed from the path (the departure that asked for the re-plan), and the wearer's
    motion on the new path is to set it."""
    r = request.phase_rate
    cov = np.diag([state.covariance[0, 0] / r ** 2, max(state.covariance[1, 1] / r ** 2, START_RATE_STD ** 2)])
    return ObserverState((state.phase - request.plan_time) / r, state.rate / r, cov, state.time)
