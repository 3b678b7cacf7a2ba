"""The store of an assist-design study, its output folder: ``study.json`` (the settings),
``cases/<case_id>.json`` (the record and the full prediction of each case, written as soon as the case
finishes), ``table.csv`` and ``table.parquet`` (one row per case of the grid).

A study is resumable: a sweep skips the cases already stored and reads their predictions as warm starts. A
missing or damaged case file counts as not done. The settings that change results (the base task, the problem
and solver options) must be those of the study already in the folder unless it is overwritten; a different grid
reuses the stored cases it contains.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..lift.problem import ProblemOptions
from ..lift.results import Prediction
from ..lift.solve import START_POSTURES, SolverOptions
from ..lift.tasks import LiftTask
from .grid import Case, StudyError, StudyGrid

STORE_VERSION = 1
TABLE_COLUMNS = ("case_id", "load", "waist", "knee", "effort", "normalized", "objective", "objective_value",
                 "percent_change", "best", "discomfort", "minimised", "spread", "stoop_squat_index",
                 "trunk_inclination", "knee_range", "hip_assist_work", "knee_assist_work", "success", "status",
                 "start", "starts", "iterations", "solve_time", "wall_time", "max_violation", "worker", "error",
                 "attempts")
"""The table's columns. Units: effort N²·m²·s, normalized s; discomfort (the joint-limit term) and minimised
(objective_value + discomfort, what the solver minimised) in the objective's units; spread % (range of the
converged starts' minimised values against the best); stoop_squat_index 0–100 and trunk_inclination rad at
lift-off, knee_range rad, hip/knee_assist_work J (both sides, strategy.py); times s."""
NUMERIC_COLUMNS = ("effort", "normalized", "objective_value", "percent_change", "discomfort", "minimised", "spread",
                   "stoop_squat_index", "trunk_inclination", "knee_range", "hip_assist_work", "knee_assist_work",
                   "solve_time", "wall_time", "max_violation")
# study settings that change results: a resumed study must use the same
_RESULT_SETTINGS = ("base_task", "problem_options", "solver_options")


@dataclass
class CaseOutcome:
    """The result of one case: its table row (``record``) and the prediction kept (None if none was made)."""

    case: Case
    record: dict[str, Any]
    prediction: Prediction | None = None


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class StudyStore:
    """The output folder of a study (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.cases_dir = self.path / "cases"

    @property
    def settings_file(self) -> Path:
        return self.path / "study.json"

    def settings(self) -> dict[str, Any] | None:
        try:
            return json.loads(self.settings_file.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def check(self, settings: dict[str, Any], overwrite: bool = False) -> None:
        """Create the folder (checking it is writable) and check the settings against an existing study;
        StudyError if either fails. Writes nothing else."""
        try:
            self.cases_dir.mkdir(parents=True, exist_ok=True)
            probe = self.path / f".write-test-{os.getpid()}"
            probe.write_text("ok", encoding="utf-8")
            probe.unlink()
        except OSError as exc:
            raise StudyError(f"output folder {self.path} is not writable: {exc.strerror or exc}") from None
        old = self.settings()
        if old is not None and not overwrite:
            differ = [k for k in _RESULT_SETTINGS if _jsonable(old.get(k)) != _jsonable(settings.get(k))]
            if differ:
                detail = []
                for k in differ:
                    a, b = old.get(k) or {}, settings.get(k) or {}
                    keys = sorted(set(a) | set(b), key=str) if isinstance(a, dict) and isinstance(b, dict) else []
                    diff = [f"{x}: {a.get(x)!r} -> {b.get(x)!r}" for x in keys
                            if _jsonable(a.get(x)) != _jsonable(b.get(x))]
                    detail.append(f"{k} ({'; '.join(diff[:3])})" if diff else k)
                raise StudyError(f"output folder {self.path} holds a study with other settings: "
                                 f"{', '.join(detail)}; use another folder or overwrite it (--overwrite)")

    def prepare(self, settings: dict[str, Any], overwrite: bool = False) -> None:
        """``check``, then (overwrite: remove the stored cases and tables) write the settings."""
        self.check(settings, overwrite)
        if overwrite:
            for f in self.cases_dir.glob("*.json"):
                f.unlink()
            for name in ("table.csv", "table.parquet"):
                (self.path / name).unlink(missing_ok=True)
        _write_atomic(self.settings_file, json.dumps(_jsonable(settings), indent=2))

    def case_file(self, case_id: str) -> Path:
        return self.cases_dir / f"{case_id}.json"

    def _read(self, case_id: str) -> dict[str, Any] | None:
        try:
            return json.loads(self.case_file(case_id).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None  # missing or damaged: the case counts as not done

    def records(self, case_ids: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
        ids = ([f.stem for f in sorted(self.cases_dir.glob("*.json"))] if case_ids is None else list(case_ids))
        out = {}
        for cid in ids:
            d = self._read(cid)
            if d is not None and "record" in d:
                out[cid] = d["record"]
        return out

    def outcome(self, case: Case) -> CaseOutcome | None:
        """The stored record and prediction of `case` (None if it has no record)."""
        d = self._read(case.id)
        if d is None or "record" not in d:
            return None
        pred = d.get("prediction")
        return CaseOutcome(case, d["record"], Prediction.from_dict(pred) if pred is not None else None)

    def prediction(self, case_id: str) -> Prediction | None:
        d = self._read(case_id)
        if d is None or d.get("prediction") is None:
            return None
        return Prediction.from_dict(d["prediction"])

    def save(self, outcome: CaseOutcome) -> None:
        data = {"version": STORE_VERSION, "case": asdict(outcome.case), "record": _jsonable(outcome.record),
                "prediction": outcome.prediction.to_dict() if outcome.prediction is not None else None}
        _write_atomic(self.case_file(outcome.case.id), json.dumps(data))

    def table(self, cases: Sequence[Case] | None = None):
        """The table of `cases` (default: every stored case) with percent change and best case per load."""
        import pandas as pd

        recs = self.records(None if cases is None else [c.id for c in cases])
        rows = []
        for c in (cases if cases is not None else [Case(r["load"], r["waist"], r["knee"]) for r in recs.values()]):
            r = recs.get(c.id)
            rows.append(dict(r) if r is not None else {"case_id": c.id, "load": c.load, "waist": c.waist,
                                                       "knee": c.knee, "success": False, "status": "not_run"})
        df = pd.DataFrame(rows)
        for col in TABLE_COLUMNS:
            if col not in df:
                df[col] = math.nan if col not in ("success", "best") else False
        df = df[list(TABLE_COLUMNS)].copy()
        for col in NUMERIC_COLUMNS:
            df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
        for col in ("iterations", "starts"):
            df[col] = pd.to_numeric(df[col], errors="coerce").fillna(0).astype(int)
        df["success"] = df["success"].fillna(False).astype(bool)
        for col in ("objective", "status", "start", "worker", "error", "attempts"):
            df[col] = df[col].astype(object).fillna("").astype(str)  # an all-missing column is float
        df["best"] = False
        df["percent_change"] = math.nan
        for load, idx in df.groupby("load").groups.items():
            part = df.loc[idx]
            ok = part[part["success"]]
            base = ok[(ok["waist"] == 0) & (ok["knee"] == 0)]
            if len(base):
                ref = float(base["objective_value"].iloc[0])
                df.loc[idx, "percent_change"] = 100.0 * (part["objective_value"] - ref) / ref
            if len(ok):
                df.loc[ok["objective_value"].idxmin(), "best"] = True
        return df.sort_values(["load", "waist", "knee"], kind="stable").reset_index(drop=True)

    def write_table(self, cases: Sequence[Case] | None = None):
        df = self.table(cases)
        df.to_csv(self.path / "table.csv", index=False)
        df.to_parquet(self.path / "table.parquet", index=False)
        return df


def sweep_settings(grid: StudyGrid, base: LiftTask, po: ProblemOptions, so: SolverOptions, warm: str,
                   n_starts: int) -> dict[str, Any]:
    """The settings of a sweep as ``study.json`` holds them."""
    p = asdict(po)
    p.pop("threads", None)  # how many threads evaluate the NLP does not change its results
    s = asdict(so)
    s.pop("verbose", None)
    if so.coarse_problem(po) is None:  # no coarse start on this grid: the results depend on neither
        s.pop("coarse_grid")
        s.pop("coarse_tol")
    return {"version": STORE_VERSION, "grid": grid.to_dict(), "base_task": base.to_dict(), "problem_options": p,
            "solver_options": s, "warm_start": warm, "n_starts": n_starts}


def load_study(out_dir: str | Path):
    """The table (pandas.DataFrame) of the study in `out_dir`, for the cases of its grid."""
    store = StudyStore(out_dir)
    settings = store.settings()
    if settings is None:
        raise StudyError(f"{out_dir} holds no study (no study.json)")
    g = settings.get("grid") or {}
    try:
        grid = StudyGrid(g["loads"], g["waists"], g["knees"], g.get("baseline", True))
        cases = grid.cases()
    except (KeyError, TypeError, StudyError):
        cases = None
    return store.table(cases)


def study_settings(out_dir: str | Path) -> tuple[LiftTask, ProblemOptions, SolverOptions]:
    """The base task and options a stored study was solved with."""
    s = StudyStore(out_dir).settings()
    if s is None:
        raise StudyError(f"{out_dir} holds no study (no study.json)")
    base = LiftTask.from_dict(s["base_task"])
    fields = ProblemOptions.__dataclass_fields__
    po = ProblemOptions(**{k: v for k, v in s["problem_options"].items() if k in fields})
    so = {k: v for k, v in s["solver_options"].items() if k in SolverOptions.__dataclass_fields__}
    # not stored: no coarse start on the study's grid (sweep_settings), or a study stored before there was one
    so["coarse_grid"] = tuple(so["coarse_grid"]) if so.get("coarse_grid") is not None else None
    if so["coarse_grid"] is not None and "coarse_tol" not in so:  # stored before coarse_tol: coarse solves at tol
        so["coarse_tol"] = so.get("tol", SolverOptions().tol)
    so.setdefault("barrier", "adaptive")  # stored before SolverOptions.barrier: cold solves had the adaptive one
    so["starts"] = tuple(so.get("starts", START_POSTURES[:1]))  # stored before SolverOptions.starts: standing only
    return base, po, SolverOptions(**so)


__all__ = ("CaseOutcome", "StudyStore", "TABLE_COLUMNS", "load_study", "study_settings", "sweep_settings")
