"""The store of a study (studies/store.py): case files round-trip, a damaged one counts as not done, other
settings are refused, overwrite empties the folder, and a folder without a study is named as such."""
import math

import pytest

from exo_motion_predictor.lift.problem import ProblemOptions
from exo_motion_predictor.lift.solve import SolverOptions
from exo_motion_predictor.studies.grid import StudyError, StudyGrid
from exo_motion_predictor.studies.store import CaseOutcome, StudyStore, load_study, study_settings, sweep_settings
from exo_motion_predictor.lift.tasks import LiftTask


def test_store_keeps_cases_and_refuses_other_settings(tmp_path):
    grid = StudyGrid((15.0,), (10.0, 20.0), (10.0,), baseline=False)
    settings = sweep_settings(grid, LiftTask(), ProblemOptions(threads=1), SolverOptions(), 'auto', 1)
    store = StudyStore(tmp_path / 's')
    store.prepare(settings)
    case, other = grid.cases()
    record = {'case_id': case.id, 'load': case.load, 'waist': case.waist, 'knee': case.knee, 'success': False,
              'status': 'error', 'effort': math.nan, 'log': []}
    store.save(CaseOutcome(case, record))
    assert store.records() == {case.id: {**record, 'effort': None}}  # NaN is stored as null
    assert store.outcome(case) == CaseOutcome(case, {**record, 'effort': None})
    assert store.outcome(other) is None and store.prediction(case.id) is None
    table = store.table(grid.cases())
    assert list(table['status']) == ['error', 'not_run'] and not table['success'].any()
    assert list(load_study(store.path)['case_id']) == [case.id, other.id]
    base, po, so = study_settings(store.path)
    # no coarse start on the default grid
    assert (base, so) == (LiftTask(), SolverOptions(coarse_grid=None)) and po.n_times == ProblemOptions().n_times
    store.case_file(case.id).write_text('{damaged', encoding='utf-8')
    assert store.records() == {}  # a damaged case file: the case is not done
    changed = sweep_settings(grid, LiftTask(), ProblemOptions(n_times=5), SolverOptions(), 'auto', 1)
    with pytest.raises(StudyError, match=r'holds a study with other settings: problem_options \(n_times: 11 -> 5\)'):
        store.check(changed)
    store.prepare(changed, overwrite=True)
    assert not list(store.cases_dir.glob('*.json')) and store.settings()['problem_options']['n_times'] == 5


def test_the_coarse_start_is_a_setting_where_the_grid_is_finer(tmp_path):
    """On the default grid a study's results do not depend on SolverOptions.coarse_grid and coarse_tol (not
    stored, so studies stored before there were these resume); on a finer one they are stored and read back as
    they were, and a study stored before coarse_tol reads back the tolerance its coarse solves had (tol)."""
    grid = StudyGrid((15.0,), (10.0,), (10.0,), baseline=False)
    stored = sweep_settings(grid, LiftTask(), ProblemOptions(), SolverOptions(), 'auto', 1)['solver_options']
    assert 'coarse_grid' not in stored and 'coarse_tol' not in stored
    for k, so in enumerate((SolverOptions(), SolverOptions(coarse_grid=None), SolverOptions(coarse_grid=(6, 9)),
                            SolverOptions(coarse_tol=1e-2))):
        store = StudyStore(tmp_path / str(k))
        store.prepare(sweep_settings(grid, LiftTask(), ProblemOptions(n_times=21), so, 'auto', 1))
        assert study_settings(store.path)[2] == so
    old = sweep_settings(grid, LiftTask(), ProblemOptions(n_times=21), SolverOptions(), 'auto', 1)
    del old['solver_options']['coarse_tol']
    store = StudyStore(tmp_path / 'old')
    store.prepare(old)
    assert study_settings(store.path)[2] == SolverOptions(coarse_tol=SolverOptions().tol)


def test_the_barrier_is_a_setting_and_studies_stored_before_it_read_back_the_adaptive_one(tmp_path):
    """A study's cold solves depend on SolverOptions.barrier: it is stored, a study with another one does not
    resume, and one stored before the option (its cold solves had IPOPT's adaptive barrier) reads that back."""
    grid = StudyGrid((15.0,), (10.0,), (10.0,), baseline=False)
    store = StudyStore(tmp_path / 'adaptive')
    store.prepare(sweep_settings(grid, LiftTask(), ProblemOptions(), SolverOptions(barrier='adaptive'), 'auto', 1))
    assert study_settings(store.path)[2] == SolverOptions(coarse_grid=None, barrier='adaptive')
    with pytest.raises(StudyError, match=r"solver_options \(barrier: 'adaptive' -> 'monotone'\)"):
        store.check(sweep_settings(grid, LiftTask(), ProblemOptions(), SolverOptions(), 'auto', 1))
    old = sweep_settings(grid, LiftTask(), ProblemOptions(), SolverOptions(), 'auto', 1)
    del old['solver_options']['barrier']
    store = StudyStore(tmp_path / 'old')
    store.prepare(old)
    assert study_settings(store.path)[2] == SolverOptions(coarse_grid=None, barrier='adaptive')


def test_load_study_and_bad_folder(tmp_path):
    with pytest.raises(StudyError, match='holds no study'):
        load_study(tmp_path)
