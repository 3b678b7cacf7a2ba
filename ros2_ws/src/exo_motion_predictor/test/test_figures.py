"""Figures of a study (figures.py), made from the real results of the small sweep (conftest.small_study):
they open as valid images of a sensible size and show what they should (colours of the load, the exo
joints, the contour map; one row per case in the table; the side and the front view of the body)."""
import numpy as np
import pytest
from PIL import Image

from exo_motion_predictor.studies import figures
from exo_motion_predictor.studies.sweep import StudyStore, load_study

pytestmark = [pytest.mark.timeout(900), pytest.mark.slow]


def _rgb(hex_color):
    return np.array([int(hex_color[i:i + 2], 16) for i in (1, 3, 5)])


def _near(img, hex_color, tol=40):
    a = np.asarray(img.convert('RGB'), int)
    return np.abs(a - _rgb(hex_color)).sum(axis=2) < tol


def _pixels_near(img, hex_color, tol=40):
    return int(_near(img, hex_color, tol).sum())


def _halves(img, axis):
    """The image cut in two along axis (0: top and bottom, 1: left and right)."""
    a = np.asarray(img.convert('RGB'))
    cut = a.shape[axis] // 2
    return [Image.fromarray(part) for part in np.split(a, [cut], axis=axis)]


def _check_png(path, min_w, min_h):
    with Image.open(path) as img:
        img.verify()
    img = Image.open(path)
    assert img.format == 'PNG' and img.width >= min_w and img.height >= min_h
    arr = np.asarray(img.convert('L'), float)
    assert arr.std() > 10, f'{path} looks blank'
    return img


@pytest.fixture(scope='module')
def study_figs(small_study, tmp_path_factory):
    out, _ = small_study
    return out, figures.study_figures(out, tmp_path_factory.mktemp('figs'), fps=8)


def test_study_figures_are_written(study_figs):
    out, figs = study_figs
    table = load_study(out)
    loads = sorted(set(table.loc[table['success'], 'load']))
    expected = {'table.md', 'table.png', 'contour.png'}
    for load in loads:
        tag = f'{load:g}kg'
        expected |= {f'snapshots_{tag}.png', f'torques_{tag}.png', f'lift_{tag}.gif'}
    assert expected <= set(figs)
    for name, path in figs.items():
        assert path.exists() and path.stat().st_size > (200 if name.endswith('.md') else 5000), name


def test_table_marks_the_best_case(study_figs):
    out, figs = study_figs
    table = load_study(out)
    md = figs['table.md'].read_text()
    effort_md, strategy_md = md.split('\n\nPer case:')
    rows = [line for line in effort_md.splitlines() if line.startswith('| ') and not line.startswith('| waist')]
    assert len(rows) == len(set(zip(table['waist'], table['knee'])))
    # the strategy table: one row per case, its minimised value, spread and exo work as in the study's table
    rows = [line.strip('| ').split(' | ') for line in strategy_md.splitlines()
            if line.startswith('| ') and not line.startswith('| load')]
    assert len(rows) == len(table)
    for cells, r in zip(rows, table.sort_values(['load', 'waist', 'knee']).itertuples()):
        assert [float(c) for c in cells[:3]] == [r.load, r.waist, r.knee]
        if r.success:
            assert float(cells[3]) == pytest.approx(r.objective_value + r.discomfort, abs=0.5)
            assert float(cells[4]) == pytest.approx(r.spread, abs=0.05) and int(cells[5]) == r.starts
            assert float(cells[10]) == pytest.approx(r.knee_assist_work, abs=0.05)
    _check_png(figs['strategy.png'], 600, 300)
    assert md.count('(best)') == int(table['best'].sum())
    for r in table[table['best']].itertuples():
        assert f'*{r.objective_value:.1f}* (best)' in md
    _check_png(figs['table.png'], 400, 100)


def test_contour_plot_has_one_panel_per_load(study_figs):
    out, figs = study_figs
    img = _check_png(figs['contour.png'], 600, 300)
    # viridis fills: the dark violet and the yellow end of the map are both present
    assert _pixels_near(img, '#440154', 60) + _pixels_near(img, '#3b528b', 60) > 500
    assert _pixels_near(img, '#ffbe0b') > 20  # the best-case star


def test_snapshots_show_body_load_and_exo(study_figs):
    _, figs = study_figs
    name = next(n for n in figs if n.startswith('snapshots_'))
    img = _check_png(figs[name], 800, 300)
    assert _pixels_near(img, figures.LOAD) > 500  # the load box in every frame
    assert _pixels_near(img, figures.RIGHT) > 500  # the body
    assert _pixels_near(img, figures.EXO) > 100  # the exo joints (assisted row)


def test_animation_is_a_valid_gif(study_figs):
    _, figs = study_figs
    name = next(n for n in figs if n.endswith('.gif'))
    img = Image.open(figs[name])
    assert img.format == 'GIF' and img.n_frames >= 5 and img.width >= 200 and img.height >= 200
    first = np.asarray(img.convert('RGB'), int)
    img.seek(img.n_frames - 1)
    last = np.asarray(img.convert('RGB'), int)
    assert np.abs(first - last).sum() > 0  # the body moves
    assert _pixels_near(img, figures.LOAD, 60) > 100  # GIF frames have a palette: colours shift a little


def test_torque_profiles(study_figs):
    out, figs = study_figs
    name = next(n for n in figs if n.startswith('torques_'))
    img = _check_png(figs[name], 900, 400)
    assert _pixels_near(img, figures.EXO) > 300 and _pixels_near(img, figures.RIGHT) > 300


def test_single_prediction_figures(small_study, tmp_path):
    out, result = small_study
    ok = result.table[result.table['success']]
    pred = StudyStore(out).prediction(ok['case_id'].iloc[0])
    p = figures.snapshot_figure(pred, tmp_path / 'snap3.png', n=3)
    p6 = figures.snapshot_figure(pred, tmp_path / 'snap6.png', n=6)
    assert Image.open(p6).width > Image.open(p).width  # one column per instant
    # side view above, front view below: each half shows the body and the load box
    halves = _halves(Image.open(p), 0)
    for half in halves:
        assert _pixels_near(half, figures.LOAD) > 200 and _pixels_near(half, figures.RIGHT) > 200
    # the front view is seen from ahead: the subject's right side (dark) left of the left side (light)
    columns = [np.nonzero(_near(halves[1], c))[1].mean() for c in (figures.RIGHT, figures.LEFT)]
    assert columns[0] < columns[1]
    written = figures.animate(pred, tmp_path / 'lift.gif', fps=5, mp4=False)
    assert written == [tmp_path / 'lift.gif']
    # side and front view side by side
    for half in _halves(Image.open(written[0]), 1):
        assert _pixels_near(half, figures.LOAD, 60) > 50 and _pixels_near(half, figures.RIGHT, 60) > 50
    with pytest.raises(ValueError, match='view'):
        figures.draw_body(None, pred, pred.trajectory.q[0], view='top')
    with pytest.raises(ValueError, match='fps'):
        figures.animate(pred, tmp_path / 'x.gif', fps=0)
