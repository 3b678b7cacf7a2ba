"""A simulated wearer: the predicted hip/knee motion as the device's encoders would measure it, played
slower or faster than predicted, with a pause, noise, or a drift away from the prediction.

Plain Python (NumPy only): used by the unit tests and by the simulated_wearer node (tests over DDS,
``make demo``). Times s, angles rad; the *phase* is the time into the prediction that the wearer is at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BEND_RAMP = 0.2  # s of phase over which a knee bend (WearerScript.knee_bend) is reached


@dataclass(frozen=True)
class WearerScript:
    """How the wearer moves: ``speed`` (phase seconds per second, 0.5 = twice as slow as predicted), from
    phase ``speed_change_at`` s (negative: never) at ``speed_after`` instead, a pause of ``pause_duration`` s
    when the phase reaches ``pause_at`` s (negative: none), angle noise of standard deviation ``noise`` rad,
    from phase ``deviate_at`` s (negative: never) a drift of ``deviation_rate`` rad/s: the first half of the
    joints (the hips) flex further, the second half (the knees) extend, a stoop instead of the predicted
    squat; and from phase ``knee_bend_at`` s (negative: never) the knees (the second half of the joints)
    flexed ``knee_bend`` rad more than predicted, reached over BEND_RAMP s of phase (a raised cosine) and
    fading linearly to none at the path's end (the wearer still stands up)."""

    speed: float = 1.0
    pause_at: float = -1.0
    pause_duration: float = 0.0
    noise: float = 0.0
    deviate_at: float = -1.0
    deviation_rate: float = 0.0
    speed_change_at: float = -1.0
    speed_after: float = 1.0
    knee_bend_at: float = -1.0
    knee_bend: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed", "speed_after"):
            if not 0 < getattr(self, name) < math.inf:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not (self.pause_duration >= 0 and self.noise >= 0):
            raise ValueError("pause_duration and noise must be >= 0")

    def _unpaused(self, t: float) -> float:
        """Phase at time t without the pause."""
        t = max(t, 0.0)
        if self.speed_change_at < 0 or t * self.speed <= self.speed_change_at:
            return t * self.speed
        return self.speed_change_at + (t - self.speed_change_at / self.speed) * self.speed_after

    def _time_of(self, s: float) -> float:
        """The time at which the unpaused phase reaches s."""
        if self.speed_change_at < 0 or s <= self.speed_change_at:
            return s / self.speed
        return self.speed_change_at / self.speed + (s - self.speed_change_at) / self.speed_after

    def phase(self, t: float) -> float:
        """Phase (s of the prediction) at time t (s since the wearer started; before: 0), not clipped."""
        if 0 <= self.pause_at < self._unpaused(t):
            t_p = self._time_of(self.pause_at)
            t = max(t_p, t - self.pause_duration)
        return self._unpaused(t)

    def _bend(self, s: float, end: float) -> float:
        """The knees' extra flexion at phase s of a path ending at `end` [rad]."""
        if self.knee_bend_at < 0 or s <= self.knee_bend_at or end <= self.knee_bend_at:
            return 0.0
        ramp = 0.5 - 0.5 * math.cos(math.pi * min((s - self.knee_bend_at) / BEND_RAMP, 1.0))
        return self.knee_bend * ramp * max(0.0, (end - s) / (end - self.knee_bend_at))

    def posture(self, times, angles, s: float) -> np.ndarray:
        """The wearer's angles [rad] at phase s of the path ``angles[k, j]`` at ``times[k]``, without noise and
        drift (the knee bend included)."""
        times, angles = np.asarray(times, dtype=float), np.asarray(angles, dtype=float)
        q = np.array([np.interp(s, times, angles[:, j]) for j in range(angles.shape[1])])
        q[np.arange(q.size) >= q.size // 2] += self._bend(s, float(times[-1]))
        return q

    def sample(self, times, angles, t: float, rng: np.random.Generator | None = None
               ) -> tuple[float, np.ndarray, np.ndarray]:
        """(phase, measured angles [rad], velocities [rad/s]) at time t of a predicted path ``angles[k, j]``
        at ``times[k]``; the phase is clipped to the prediction (the wearer holds the last posture). The
        velocities are the path's slope times the phase rate (noise-free)."""
        times = np.asarray(times, dtype=float)
        angles = np.asarray(angles, dtype=float)
        end = float(times[-1])
        s = min(self.phase(t), end)
        q = self.posture(times, angles, s)
        rate = (self.phase(t + 1e-3) - self.phase(t)) / 1e-3 if t >= 0 else 0.0
        moving = t >= 0 and rate > 0 and s < end
        k = min(int(np.searchsorted(times, s, side="right")) - 1, len(times) - 2)
        v = (angles[k + 1] - angles[k]) / (times[k + 1] - times[k]) * rate if moving else np.zeros(q.size)
        if self.deviate_at >= 0 and t * self.speed > self.deviate_at:
            sign = np.where(np.arange(q.size) < q.size // 2, 1.0, -1.0)
            q += sign * self.deviation_rate * (t - self.deviate_at / self.speed)
            v = v + sign * self.deviation_rate
        if moving and self.knee_bend_at >= 0:
            bend_rate = (self._bend(min(s + 1e-4, end), end) - self._bend(s, end)) / 1e-4 * rate
            v[np.arange(q.size) >= q.size // 2] += bend_rate
        if self.noise > 0:
            q += (rng or np.random.default_rng()).normal(0.0, self.noise, q.size)
        return s, q, v


def minimum_jerk_lift(duration: float = 1.5, knots: int = 31) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A synthetic assist plan for the phase mode's tests and benchmark: a minimum-jerk lift from a stoop (hip
    1.6, knee 0.9 rad flexion) to standing, whose hip assist rises and falls and whose knee assist ramps up to
    25 N·m at the end (the lift's slow end, where the posture hardly tells the phase, carries the largest knee
    moment). Returns times [s], assist moments [N·m] and flexion angles [rad], both (knots × 4) in
    ASSIST_JOINTS order."""
    t = np.linspace(0.0, duration, knots)
    x = t / duration
    mj = 10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5
    hip, knee = 1.6 - 1.3 * mj, 0.9 - 0.8 * mj
    tau_hip, tau_knee = 10.0 + 30.0 * np.sin(np.pi * x), 25.0 * x
    return t, np.column_stack([tau_hip, tau_hip, tau_knee, tau_knee]), np.column_stack([hip, hip, knee, knee])


__all__ = ("WearerScript", "minimum_jerk_lift")
