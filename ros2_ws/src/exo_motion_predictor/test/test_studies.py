"""Assist-design studies (studies/sweep.py): the parallel sweep on Dask against sequential predict_lift calls, failed
cases and multi-start, resuming, and bad input.

The solves use a tiny discretisation (conftest.STUDY_PROBLEM) and an iteration cap, so they are quick and
repeatable; the 8-case sweep and its sequential reference are shared fixtures (conftest.py)."""
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from exo_motion_predictor.studies.sweep import Case, StudyError, StudyGrid, StudyStore, load_study, run_sweep
from exo_motion_predictor.lift.tasks import LiftTask

pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope='module')
def sequential(small_study_and_reference):
    """The cases of the small sweep, each solved by a plain predict_lift call in this process."""
    return small_study_and_reference[2]


def test_bad_input_fails_before_any_work(tmp_path):
    grid = StudyGrid((15,), (10,), (10,), baseline=False)
    with pytest.raises(StudyError, match='cannot reach the Dask scheduler at tcp://127.0.0.1:9'):
        run_sweep(grid, tmp_path / 'a', scheduler='tcp://127.0.0.1:9', connect_timeout=2, progress=False)
    assert not (tmp_path / 'a' / 'study.json').exists()
    with pytest.raises(StudyError, match='scheduler must be an address like tcp://HOST:PORT'):
        run_sweep(grid, tmp_path / 'b', scheduler='localhost:8786', progress=False)
    blocker = tmp_path / 'file'
    blocker.write_text('not a folder')
    with pytest.raises(StudyError, match='is not writable'):
        run_sweep(grid, blocker / 'study', scheduler='synchronous', progress=False)
    with pytest.raises(StudyError, match='grid must be a StudyGrid'):
        run_sweep([(15, 10, 10)], tmp_path / 'c', progress=False)
    with pytest.raises(StudyError, match='n_starts must be an integer'):
        run_sweep(grid, tmp_path / 'c', n_starts=0, progress=False)
    with pytest.raises(StudyError, match='invalid study task: load_start'):
        run_sweep(grid, tmp_path / 'c', base_task=LiftTask(load_start=(3.0, 0, 0.5)), progress=False)


def test_cli_reports_bad_input_in_one_line(tmp_path, capsys):
    from exo_motion_predictor.cli import main

    assert main(['sweep', '--loads', '15,15', '--out', str(tmp_path / 's')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['exo-predict: error: grid loads has duplicate values: 15']
    assert main(['optimize-assist', '--waist-range', '0,500']) == 2
    assert 'device limit' in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- the sweep
@pytest.mark.slow
def test_parallel_sweep_equals_sequential_predictions(small_study, sequential):
    out, result = small_study
    assert result.n_workers == 2 and len(result.computed) == 8 and not result.skipped
    assert len({r.worker for r in result.table.itertuples()}) == 2  # both workers took cases
    store = StudyStore(out)
    assert set(sequential) == set(result.table['case_id'])
    for case_id, ref in sequential.items():
        pred = store.prediction(case_id)
        assert pred.status == ref.status
        # predict_lift runs on one BLAS thread whatever the process's thread settings (Dask workers start with
        # OPENBLAS_NUM_THREADS=1), so a worker repeats the sequential solve digit for digit
        assert pred.iterations == ref.iterations
        assert pred.effort_objective == pytest.approx(ref.effort_objective, rel=1e-9)
        np.testing.assert_allclose(pred.control_points, ref.control_points, rtol=0, atol=1e-9)
        np.testing.assert_allclose(pred.trajectory.tau, ref.trajectory.tau, rtol=0, atol=1e-6)
    # the table: CSV and Parquet agree; percent change against no assist; one best case per load
    csv = pd.read_csv(out / 'table.csv')
    parquet = pd.read_parquet(out / 'table.parquet')
    assert list(csv['case_id']) == list(parquet['case_id']) == list(result.table['case_id'])
    for load, part in result.table.groupby('load'):
        ok = part[part['success']]
        assert part['best'].sum() == (1 if len(ok) else 0)
        base = part[(part['waist'] == 0) & (part['knee'] == 0)].iloc[0]
        if base['success']:
            assert base['percent_change'] == pytest.approx(0.0)
            for r in ok.itertuples():
                assert r.percent_change == pytest.approx(100 * (r.effort - base['effort']) / base['effort'])
        if len(ok):
            assert part.loc[part['best'], 'effort'].iloc[0] == ok['effort'].min()
    data = json.loads((out / 'cases' / 'load15_waist20_knee20.json').read_text())
    assert data['record']['load'] == 15.0 and data['prediction']['trajectory']['q']


@pytest.mark.slow
def test_failed_case_is_recorded_and_the_others_finish(tmp_path, study_cluster, study_options):
    po, so = study_options
    so = type(so)(max_iter=20, max_time=1000.0)  # the feasible case only has to finish, not converge
    # the load 0.7 m forward: 2 kg can be held, 50 kg cannot be balanced (no feasible start posture)
    far = LiftTask(load_start=(0.7, 0.0, 0.5), load_end=(0.7, 0.0, 0.65))
    grid = StudyGrid((2.0, 50.0), (0.0,), (0.0,))
    result = run_sweep(grid, tmp_path / 'far', base_task=far, problem_options=po, solver_options=so,
                       scheduler=study_cluster, n_starts=2, progress=False)
    t = result.table.set_index('case_id')
    assert sorted(result.computed) == ['load2_waist0_knee0', 'load50_waist0_knee0']
    bad = t.loc['load50_waist0_knee0']
    assert not bad['success'] and bad['status'] == 'invalid_task' and 'no standing posture' in bad['error']
    assert 'load50_waist0_knee0' in result.failed
    good = StudyStore(tmp_path / 'far').prediction('load2_waist0_knee0')
    assert good is not None and good.status == t.loc['load2_waist0_knee0', 'status']
    # multi-start: a cold start and one perturbed start, the better one kept
    assert t.loc['load2_waist0_knee0', 'starts'] == 2
    assert 'cold: ' in t.loc['load2_waist0_knee0', 'attempts'] and 'perturbed:1: ' in t.loc['load2_waist0_knee0', 'attempts']
    # resuming skips both (a failed case is a result); retry_failed solves the failed ones again
    again = run_sweep(grid, tmp_path / 'far', base_task=far, problem_options=po, solver_options=so,
                      scheduler='synchronous', progress=False)
    assert again.computed == [] and len(again.skipped) == 2
    retry = run_sweep(StudyGrid((50.0,), (0.0,), (0.0,)), tmp_path / 'far', base_task=far, problem_options=po,
                      solver_options=so, scheduler='synchronous', retry_failed=True, progress=False)
    assert retry.computed == ['load50_waist0_knee0'] and retry.failed == ['load50_waist0_knee0']


@pytest.mark.slow
def test_resume_computes_only_the_missing_cases(tmp_path, small_study, study_cluster, study_options, sequential):
    po, so = study_options
    src, first = small_study
    out = tmp_path / 'half'
    shutil.copytree(src, out)
    missing = ['load10_waist0_knee20', 'load10_waist20_knee20', 'load15_waist0_knee0', 'load15_waist20_knee0']
    for cid in missing:
        (out / 'cases' / f'{cid}.json').unlink()
    grid = StudyGrid((10.0, 15.0), (0.0, 20.0), (0.0, 20.0))
    result = run_sweep(grid, out, problem_options=po, solver_options=so, scheduler=study_cluster,
                       warm_start='off', progress=False)
    assert sorted(result.computed) == sorted(missing)
    assert sorted(result.skipped) == sorted(set(first.table['case_id']) - set(missing))
    pd.testing.assert_series_equal(result.table['effort'], first.table['effort'])
    for cid in missing:
        assert StudyStore(out).prediction(cid).effort_objective == pytest.approx(sequential[cid].effort_objective,
                                                                                 rel=1e-9)
    # other settings in the same folder: refused before any work
    with pytest.raises(StudyError, match='holds a study with other settings: problem_options'):
        run_sweep(grid, out, problem_options=type(po)(n_control=5, n_times=3, threads=1), solver_options=so,
                  scheduler='synchronous', progress=False)
    # warm starts: resuming the missing cases again from their stored neighbours gives results at least as
    # good as cold ones (auto mode falls back to cold when the warm solve is doubtful)
    cid = 'load10_waist20_knee20'
    (out / 'cases' / f'{cid}.json').unlink()
    warm = run_sweep(grid, out, problem_options=po, solver_options=so, scheduler=study_cluster, progress=False)
    assert warm.computed == [cid]
    table = warm.table.set_index('case_id')
    row = table.loc[cid]
    source = grid.parent(Case(10.0, 20.0, 20.0))  # the nearest converged neighbour up the warm-start tree
    while source is not None and not table.loc[source.id, 'success']:
        source = grid.parent(source)
    assert row['attempts'].startswith(f'warm:{source.id}: ' if source is not None else 'cold: ')
    if row['success'] and sequential[cid].success:
        assert row['effort'] <= sequential[cid].effort_objective * 1.02
    # a smaller grid in the same folder: its stored cases are reused, the table shows that grid, the rest stays
    sub = run_sweep(StudyGrid((15.0,), (0.0, 20.0), (20.0,), baseline=False), out, problem_options=po,
                    solver_options=so, scheduler='synchronous', progress=False)
    assert not sub.computed and sorted(sub.table['case_id']) == ['load15_waist0_knee20', 'load15_waist20_knee20']
    assert len(list((out / 'cases').glob('*.json'))) == 8
    assert sorted(load_study(out)['case_id']) == ['load15_waist0_knee20', 'load15_waist20_knee20']
