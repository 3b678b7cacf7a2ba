"""Compiled per-point functions (compiled.py) against CasADi's virtual machine, the tested Eq. (10) reference:
the same values bit for bit at 200 random states with load, ground reaction and exo moments, a cache hit, the
modes of ProblemOptions.compiled, the fallback without a compiler, the pruning of unused libraries and no compiler
left running at exit; then the oracles' own functions of the
default subject and its inverse-kinematics derivatives (the set-up compiles them into the user's cache) bit for
bit, a problem and solver that build no derivative graph when the cache has their machine code, and a solve that
takes the same iterates with them as in the virtual machine."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from exo_motion_predictor.body.body_model import subject_model
from exo_motion_predictor.lift.compiled import PRUNE_AGE, compile_functions
from exo_motion_predictor.lift.oracle import PATH_FUNCTIONS, POINT_FUNCTIONS, Oracle, compile_problem
from exo_motion_predictor.lift.problem import N_PRM, IKProblem, LiftProblem, ProblemOptions
from exo_motion_predictor.lift.solve import Solver, SolverOptions, predict_lift, task_parameters
from exo_motion_predictor.lift.tasks import Assist, LiftTask

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")


@pytest.fixture(scope="module")
def problem() -> LiftProblem:
    return LiftProblem(subject_model(), ProblemOptions(n_control=4, n_times=3, threads=1), "effort", True)


def _states(problem: LiftProblem, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Random (q, q̇·T, q̈·T²) within the joint limits and per-point parameters: load 5-25 kg, assist moments and
    stiffnesses, the default task's path and box."""
    rng = np.random.default_rng(14)
    lo, hi = problem.model.limits()
    q = lo[:, None] + (hi - lo)[:, None] * rng.uniform(0.1, 0.9, (problem.n, count))
    x = np.vstack([q, rng.normal(scale=1.0, size=(problem.n, count)), rng.normal(scale=3.0, size=(problem.n, count))])
    prm0, _ = task_parameters(problem, LiftTask(load_mass=15.0, assist=Assist(waist=20.0, knee=10.0)), problem.model)
    prm = np.repeat(prm0[:, :1], count, axis=1)
    prm[0] = rng.uniform(5.0, 25.0, count)
    prm[1:5] = rng.uniform(0.0, 40.0, (4, count))
    return x, prm


def test_compiled_functions_equal_the_virtual_machine(problem, tmp_path, monkeypatch):
    monkeypatch.setenv("EXO_CODEGEN_CACHE", str(tmp_path))
    x, prm = _states(problem, 200)
    xs, ps = ca.SX.sym("x", 3 * problem.n), ca.SX.sym("prm", N_PRM)
    out = problem.F(xs, ps)
    qdd = xs[2 * problem.n:]
    # the point outputs (torques, ground reaction, ZMP, friction, hands, feet, clearance) and their Jacobian
    # w.r.t. q̈ (mass-matrix rows coupled through the ground reaction)
    fns = {"F": problem.F, "point_qdd_jac": ca.Function("point_qdd_jac", [xs, ps], [ca.jacobian(out, qdd)])}
    compiled = compile_functions(list(fns), problem.point_key(), fns.__getitem__)
    assert list(compiled) == list(fns)
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".so", ".so"]
    for name, fn in fns.items():
        ref = np.asarray(fn.map(200)(x, prm))
        val = np.asarray(compiled[name].map(200)(x, prm))
        assert np.abs(ref).max() > 10.0
        np.testing.assert_array_equal(val, ref)
    tau = np.asarray(problem.F.map(200)(x, prm))[:problem.nb]
    assert np.ptp(tau, axis=1).max() > 50.0  # the states differ

    def unused(name: str) -> ca.Function:
        raise AssertionError(f"{name}: a cache hit needs no graph")

    again = compile_functions(list(fns), problem.point_key(), unused, build=False)  # from the cache
    assert list(again) == list(fns)
    np.testing.assert_array_equal(np.asarray(again["F"](x[:, 0], prm[:, 0])), np.asarray(problem.F(x[:, 0], prm[:, 0])))


def test_cached_mode_uses_what_the_cache_has_and_builds_nothing(problem, tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("EXO_CODEGEN_CACHE", str(tmp_path))
    key, make = problem.point_key(), partial(getattr, problem)
    with caplog.at_level(logging.WARNING):
        assert compile_functions(("F", "F_kinematic"), key, make, build=False) == {}
        assert list(tmp_path.iterdir()) == []
        # said once, naming the functions and how to build them
        assert caplog.text.count("no machine code") == 1
        assert "F, F_kinematic" in caplog.text
        assert "exo-predict compile" in caplog.text and str(tmp_path) in caplog.text
        compile_functions(("F", "F_kinematic"), key, make, build=False)
        assert caplog.text.count("no machine code") == 1
    compile_functions(("F_kinematic",), key, make)
    assert list(compile_functions(("F", "F_kinematic"), key, make, build=False)) == ["F_kinematic"]
    # the oracle reports what runs compiled (`problem` is in the default mode, "cached")
    assert problem.options.compiled == "cached"
    assert Oracle(problem).machine_code == ()  # F_kinematic is PathOracle's, not Oracle's
    compile_functions(("F",), key, make)
    assert Oracle(problem).machine_code == ("F",)
    off = LiftProblem(problem.model, ProblemOptions(n_control=4, n_times=3, threads=1, compiled="off"), "effort",
                      True)
    assert Oracle(off).machine_code == ()


def test_a_build_removes_what_was_not_used_for_the_prune_age(tmp_path, monkeypatch):
    monkeypatch.setenv("EXO_CODEGEN_CACHE", str(tmp_path))
    x = ca.SX.sym("x")

    def make(name: str) -> ca.Function:
        return ca.Function(name, [x], [2 * x])

    old = time.time() - PRUNE_AGE - 60.0
    (kept,) = compile_functions(("twice",), "prune-test", make).values()
    lib = next(tmp_path.glob("twice-*.so"))
    os.utime(lib, (old, old))
    assert list(compile_functions(("twice",), "prune-test", make, build=False)) == ["twice"]
    assert lib.stat().st_mtime > time.time() - 60.0  # loading it marked it used
    stale, leftover, stamp = tmp_path / "F-0123456789abcdef0123.so", tmp_path / "tmp_interrupted", tmp_path / ".stamp"
    stale.write_bytes(b"")
    leftover.mkdir()
    (leftover / "F.c").write_text("")
    stamp.write_text("")
    for path in (stale, leftover, stamp):
        os.utime(path, (old, old))
    recent = tmp_path / "FJ-0123456789abcdef0123.so"
    recent.write_bytes(b"")
    compile_functions(("thrice",), "prune-test", make)  # a build: it prunes first
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [".stamp", lib.name, recent.name, next(tmp_path.glob("thrice-*.so")).name])
    assert float(kept(3.0)) == 6.0


def test_compilers_running_when_the_process_exits_are_killed(tmp_path):
    """A process that exits while a build runs in a daemon thread (the planner's prebuild, stopped) leaves no
    compiler behind: the compiler and its children are killed at exit."""
    child = tmp_path / "child.pid"
    cc = tmp_path / "slow_cc"
    cc.write_text('#!/bin/sh\n[ "$1" = --version ] && { echo slow_cc 1; exit 0; }\n'
                  f'sleep 60 & echo $! > "{child}.part" && mv "{child}.part" "{child}"\nwait\n')
    cc.chmod(0o755)
    script = ("import os, threading, time\nimport casadi as ca\nfrom exo_motion_predictor.lift import compiled\n"
              "x = ca.SX.sym('x')\n"
              "threading.Thread(target=compiled.compile_functions, daemon=True,\n"
              "                 args=(['slow'], 'key', lambda name: ca.Function(name, [x], [x * x]))).start()\n"
              f"while not os.path.exists({str(child)!r}):\n    time.sleep(0.05)\n")
    env = dict(os.environ, CC=str(cc), EXO_CODEGEN_CACHE=str(tmp_path / "cache"))
    subprocess.run([sys.executable, "-c", script], env=env, timeout=60, check=True)
    stat = Path(f"/proc/{int(child.read_text())}/stat")
    deadline = time.monotonic() + 5.0
    while True:
        try:
            if stat.read_text().rsplit(")", 1)[1].split()[0] == "Z":  # killed, not yet reaped
                break
        except OSError:  # gone
            break
        assert time.monotonic() < deadline, "the compiler's child outlived the process"
        time.sleep(0.05)


def test_without_a_compiler_the_virtual_machine_functions_are_used(problem, tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("EXO_CODEGEN_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-exo")
    with caplog.at_level(logging.WARNING):
        assert compile_functions(("F",), problem.point_key(), partial(getattr, problem)) == {}
    assert "no C compiler" in caplog.text


@pytest.fixture(scope="module")
def default_problem() -> LiftProblem:
    """The default task's problem on a small grid: its per-point functions are those of the default grid (the set-up
    compiles them into the user's cache; built here, under two minutes, if missing)."""
    task = LiftTask()
    model = task.model()
    p = LiftProblem(model, ProblemOptions(n_control=4, n_times=5), task.objective, task.solve_symmetric(model))
    names, missing = compile_problem(p)
    assert missing == [] and len(names) == len(POINT_FUNCTIONS) + len(PATH_FUNCTIONS) + 3 * len(p.ik_problems)
    return p


def test_the_oracles_compiled_functions_equal_the_virtual_machine(default_problem):
    p = default_problem
    names = (*POINT_FUNCTIONS, *PATH_FUNCTIONS)
    compiled = compile_functions(names, p.point_key(), partial(getattr, p), build=False)
    x, prm = _states(p, 20)
    rng = np.random.default_rng(3)
    ys = np.linalg.lstsq(np.kron(np.eye(3), p.S), x, rcond=None)[0]  # the states' free coordinates
    w = rng.uniform(0.5, 2.0, (p.nb, 20))
    inputs = {"F": (x, prm), "FJ": (ys, prm), "F_lite": (ys, prm, w, w),
              "FH": (ys[:p.ns], prm, rng.normal(size=(p.n_out, 20))), "F_kinematic": (x[:p.n], prm),
              "FKJ": (x[:p.n], prm), "FKH": (x[:p.n], prm, rng.normal(size=(p.kinematic_rows.size, 20)))}
    assert list(compiled) == list(names)
    for name in names:
        ref, val = getattr(p, name).map(20)(*inputs[name]), compiled[name].map(20)(*inputs[name])
        ref, val = ([r] if isinstance(r, ca.DM) else r for r in (ref, val))
        assert max(float(np.abs(np.asarray(r)).max()) for r in ref) > 1.0, name
        for r, v in zip(ref, val):
            np.testing.assert_array_equal(np.asarray(v), np.asarray(r), err_msg=name)


def test_the_inverse_kinematics_derivatives_compiled_equal_the_virtual_machine(default_problem):
    p = default_problem
    rng = np.random.default_rng(5)
    _, prm = _states(p, 1)
    for ik in p.ik_problems:
        nx, ng = ik.nlp["x"].numel(), ik.nlp["g"].numel()
        par = np.concatenate([prm[:, 0], prm[:, 0], rng.uniform(0.5, 2.0, p.nb), [1e3]])
        compiled = compile_functions(ik.derivative_names, p.point_key(), ik.derivative, build=False)
        assert list(compiled) == list(ik.derivative_names)
        for name, c in compiled.items():
            fn = ik.derivative(name)
            for _ in range(5):
                args = [rng.uniform(-0.5, 0.5, nx), par, 1.0, rng.normal(size=ng)][:fn.n_in()]
                for r, v in zip(fn(*args) if fn.n_out() > 1 else [fn(*args)],
                                c(*args) if c.n_out() > 1 else [c(*args)]):
                    np.testing.assert_array_equal(np.asarray(ca.densify(v)), np.asarray(ca.densify(r)),
                                                  err_msg=fn.name())


def test_with_the_cache_the_derivatives_graphs_are_not_built(default_problem, monkeypatch):
    """The oracles and the inverse kinematics load the machine code by name: a new problem and its solver build
    no graph of FJ, F_lite, FH, FKJ, FKH or the inverse kinematics' derivatives (only F and the static outputs,
    which the NLP, its values and the inverse kinematics' NLPs are made of)."""
    def unused(ik: IKProblem, name: str) -> ca.Function:
        raise AssertionError(f"{name}: built, though the cache has its machine code")

    monkeypatch.setattr(IKProblem, "derivative", unused)
    p = default_problem
    fresh = LiftProblem(p.model, p.options, p.objective, p.symmetric)
    solver = Solver(fresh, SolverOptions())
    assert solver.oracle.machine_code == POINT_FUNCTIONS and solver._path_oracle.machine_code == PATH_FUNCTIONS
    assert not {"FJ", "F_lite", "FH", "FKJ", "FKH"} & set(vars(fresh))


def test_a_solve_takes_the_same_iterates_compiled_and_in_the_virtual_machine(default_problem):
    task = LiftTask(assist=Assist(waist=20.0, knee=10.0))
    runs = {mode: predict_lift(task, ProblemOptions(n_control=4, n_times=5, compiled=mode)) for mode in ("cached", "off")}
    assert all(r.success for r in runs.values())
    assert runs["cached"].iterations == runs["off"].iterations
    np.testing.assert_array_equal(runs["cached"].control_points, runs["off"].control_points)


def test_the_sources_digest_covers_the_graphs_data_not_the_battery_or_the_gates(tmp_path, monkeypatch):
    """Editing the task battery or the human gates (read by no graph module) keeps the machine code; editing
    a graph module's data (the DOF table) makes it stale."""
    from exo_motion_predictor.lift import compiled

    copy = tmp_path / "pkg"
    shutil.copytree(compiled._PACKAGE / "data", copy / "data")
    for module in compiled._GRAPH_MODULES:
        (copy / module).parent.mkdir(exist_ok=True)
        shutil.copy(compiled._PACKAGE / f"{module}.py", copy / f"{module}.py")
    monkeypatch.setattr(compiled, "_PACKAGE", copy)
    before = compiled._sources_digest()
    for name in compiled._OTHER_DATA:
        (copy / "data" / name).write_text((copy / "data" / name).read_text() + "# edited\n")
    assert compiled._sources_digest() == before
    (copy / "data" / "dofs.csv").write_text((copy / "data" / "dofs.csv").read_text() + "# edited\n")
    assert compiled._sources_digest() != before
