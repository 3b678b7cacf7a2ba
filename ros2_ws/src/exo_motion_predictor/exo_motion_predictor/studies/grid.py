"""The grid of an assist-design study: loads × waist assist × knee assist, its cases, and the two orders over
them that the case policy (studies/policy.py) uses: the warm-start tree (``StudyGrid.parent``) and the
neighbours (``StudyGrid.neighbours``).

The default grid is the chapter's experiment (sections 5.2 and 6): loads 15 and 30 kg; (waist, knee) assist
(0, 0) and every pair from {10, 20, 30, 40, 50} N·m, 26 cases per load, 52 in all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from ..lift.tasks import DEFAULTS, LiftTask, task_with

CHAPTER_LOADS = (15.0, 30.0)
CHAPTER_ASSISTS = (10.0, 20.0, 30.0, 40.0, 50.0)


class StudyError(ValueError):
    """Bad study input (grid, scheduler, output folder, settings); raised before any work starts."""


def _number_text(value: float) -> str:
    return format(float(value), ".10g")


def _id_part(value: float) -> str:
    return _number_text(value).replace("-", "m").replace(".", "p").replace("+", "")


@dataclass(frozen=True)
class Case:
    """One lift of a study: load mass (kg) and the waist (hip) and knee assist (N·m, or N·m/rad in spring mode)."""

    load: float
    waist: float
    knee: float

    @property
    def id(self) -> str:
        return f"load{_id_part(self.load)}_waist{_id_part(self.waist)}_knee{_id_part(self.knee)}"

    def task(self, base: LiftTask) -> LiftTask:
        return task_with(base, load_mass=self.load, assist_waist=self.waist, assist_knee=self.knee)


def _values(name: str, values: Any, lo: float, hi: float, unit: str) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise StudyError(f"grid {name} must be a list of numbers, got {values!r}")
    vals = list(values)
    if not vals:
        raise StudyError(f"grid {name} is empty: give at least one value")
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            raise StudyError(f"grid {name}: {v!r} is not a finite number")
        if not lo <= v <= hi:
            raise StudyError(f"grid {name}: {_number_text(v)} {unit} is outside [{lo:g}, {hi:g}] {unit}")
        out.append(float(v))
    dups = sorted({v for v in out if out.count(v) > 1})
    if dups:
        raise StudyError(f"grid {name} has duplicate values: {', '.join(_number_text(v) for v in dups)}")
    return tuple(sorted(out))


@dataclass(frozen=True)
class StudyGrid:
    """Loads (kg) × waist assist × knee assist (N·m); ``baseline`` adds the no-assist case (0, 0) per load.
    Values are validated (finite, within the task and device limits, no duplicates) and sorted."""

    loads: tuple[float, ...] = CHAPTER_LOADS
    waists: tuple[float, ...] = CHAPTER_ASSISTS
    knees: tuple[float, ...] = CHAPTER_ASSISTS
    baseline: bool = True

    def __post_init__(self) -> None:
        limit = DEFAULTS["max_constant_assist"]
        object.__setattr__(self, "loads", _values("loads", self.loads, 0.0, DEFAULTS["max_load_mass"], "kg"))
        object.__setattr__(self, "waists", _values("waists", self.waists, -limit, limit, "N·m"))
        object.__setattr__(self, "knees", _values("knees", self.knees, -limit, limit, "N·m"))
        if not isinstance(self.baseline, bool):
            raise StudyError(f"grid baseline must be true or false, got {self.baseline!r}")

    @classmethod
    def parse(cls, loads: str, waists: str, knees: str, baseline: bool = True) -> "StudyGrid":
        """From comma-separated text (command line), e.g. ``parse("15,30", "10,20", "0,25")``."""
        def numbers(name: str, text: str) -> list[float]:
            parts = [p.strip() for p in str(text).split(",")]
            if parts == [""]:
                raise StudyError(f"grid {name} is empty: give comma-separated numbers, e.g. 10,20,30")
            out = []
            for p in parts:
                try:
                    out.append(float(p))
                except ValueError:
                    raise StudyError(f"grid {name}: {p!r} is not a number (give comma-separated numbers, "
                                     "e.g. 10,20,30)") from None
            return out
        return cls(numbers("loads", loads), numbers("waists", waists), numbers("knees", knees), baseline)

    def _pairs(self) -> list[tuple[float, float]]:
        pairs = [(w, k) for w in self.waists for k in self.knees]
        if self.baseline and (0.0, 0.0) not in pairs:
            pairs.insert(0, (0.0, 0.0))
        return pairs

    def cases(self) -> list[Case]:
        """Every case, per load: the baseline first, then waist-major and knee-minor (a topological order of
        the warm-start tree)."""
        return [Case(load, w, k) for load in self.loads for w, k in self._pairs()]

    def parent(self, case: Case) -> Case | None:
        """The neighbour a case warm-starts from: the previous knee value in its waist row; for the first knee
        value, the previous waist value; for the first pair, the baseline (when it is a separate case)."""
        if case.waist not in self.waists or case.knee not in self.knees:
            return None  # the separate baseline: a root
        i, j = self.waists.index(case.waist), self.knees.index(case.knee)
        if j > 0:
            return Case(case.load, case.waist, self.knees[j - 1])
        if i > 0:
            return Case(case.load, self.waists[i - 1], case.knee)
        if self.baseline and (0.0, 0.0) not in [(w, k) for w in self.waists for k in self.knees]:
            return Case(case.load, 0.0, 0.0)
        return None

    def neighbours(self, case: Case) -> list[Case]:
        """The cases next to `case`: the previous and next waist and knee value at its load (the separate
        baseline next to the first pair), and its assist at the previous and next load."""
        out = []
        if case.waist in self.waists and case.knee in self.knees:
            i, j = self.waists.index(case.waist), self.knees.index(case.knee)
            for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                if 0 <= a < len(self.waists) and 0 <= b < len(self.knees):
                    out.append(Case(case.load, self.waists[a], self.knees[b]))
            if (i, j) == (0, 0) and self.parent(case) is not None:
                out.append(self.parent(case))
        elif self.baseline:
            out.append(Case(case.load, self.waists[0], self.knees[0]))
        li = self.loads.index(case.load)
        out += [Case(self.loads[m], case.waist, case.knee) for m in (li - 1, li + 1) if 0 <= m < len(self.loads)]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"loads": list(self.loads), "waists": list(self.waists), "knees": list(self.knees),
                "baseline": self.baseline}

    def __len__(self) -> int:
        return len(self.cases())


__all__ = ("CHAPTER_ASSISTS", "CHAPTER_LOADS", "Case", "StudyError", "StudyGrid")
