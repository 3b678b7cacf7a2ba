"""Shared fixtures of the predictor package's tests.

Study fixtures (test_studies.py, test_assist_optimization.py, test_figures.py): one local Dask cluster of 2
worker processes, one small sweep (2 loads x 2 waist x 2 knee assist values) on it, solved on a tiny
discretisation, and the same 8 cases solved by plain sequential ``predict_lift`` calls in this process. Built
once per session, on first use.
Body-model fixtures (test_body_model.py, test_kinematics.py, test_dynamics.py): the default model, its Pinocchio
reference (pinocchio_reference.PinRef) and a CasADi function of the grips' accelerations.
"""
import logging
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pinocchio_reference.py

STUDY_PROBLEM = dict(n_control=4, n_times=3, threads=1)
# an iteration cap, not a time cap, so results are repeatable; a loose KKT tolerance for quick solves; one start
# (the standing posture): these tests are of the study machinery
STUDY_SOLVER = dict(max_iter=300, max_time=1000.0, tol=1e-3, constraint_tol=1e-5, starts=("standing",))
STUDY_GRID = dict(loads=(10.0, 15.0), waists=(0.0, 20.0), knees=(0.0, 20.0), baseline=True)


@pytest.fixture(scope='session')
def study_options():
    from exo_motion_predictor.lift.problem import ProblemOptions
    from exo_motion_predictor.lift.solve import SolverOptions

    return ProblemOptions(**STUDY_PROBLEM), SolverOptions(**STUDY_SOLVER)


@pytest.fixture(scope='session')
def study_cluster():
    """The scheduler address of a LocalCluster of 2 single-thread worker processes (dashboard off)."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    yield cluster.scheduler_address
    cluster.close()


@pytest.fixture(scope='session')
def small_study_and_reference(tmp_path_factory, study_cluster, study_options):
    """The 2 x 2 x 2 sweep, cold starts, on the 2-worker cluster, and the same cases solved by sequential
    predict_lift calls in this process (run while the cluster works: the workers are other processes)."""
    import threading

    from exo_motion_predictor.lift.solve import predict_lift
    from exo_motion_predictor.studies.sweep import StudyGrid, run_sweep
    from exo_motion_predictor.lift.tasks import LiftTask

    po, so = study_options
    grid = StudyGrid(**STUDY_GRID)
    out = tmp_path_factory.mktemp('study') / 'small'
    box = {}

    def sweep():
        try:
            box['result'] = run_sweep(grid, out, problem_options=po, solver_options=so, scheduler=study_cluster,
                                      warm_start='off', progress=False)
        except BaseException as exc:  # re-raised below
            box['error'] = exc

    thread = threading.Thread(target=sweep)
    thread.start()
    reference = {c.id: predict_lift(c.task(LiftTask()), po, so) for c in grid.cases()}
    thread.join()
    if 'error' in box:
        raise box['error']
    return out, box['result'], reference


@pytest.fixture(scope='session')
def small_study(small_study_and_reference):
    """(folder, SweepResult) of the small sweep."""
    return small_study_and_reference[:2]


@pytest.fixture(scope="module")
def model():
    from exo_motion_predictor.body.body_model import HumanModel

    return HumanModel()


@pytest.fixture(scope="module")
def ref(model, tmp_path_factory):
    from pinocchio_reference import PinRef

    path = tmp_path_factory.mktemp("urdf") / "human55.urdf"
    path.write_text(model.to_urdf(), encoding="utf-8")
    return PinRef(model, path.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def grip_accel_function(model):
    import casadi as ca

    from exo_motion_predictor.body import kinematics

    q, qd, qdd = (ca.SX.sym(n, model.ndof) for n in ("q", "qd", "qdd"))
    fr = kinematics.recursion(model, q, qd, qdd)
    return ca.Function("grip_acc", [q, qd, qdd], list(kinematics.hand_points(model, fr, "C")))
