"""The grid of an assist-design study (studies/grid.py): the chapter's 52 cases, the warm-start tree, the
neighbours, and the validation of grid values."""
import pytest

from exo_motion_predictor.studies.grid import Case, StudyError, StudyGrid


def test_chapter_grid_has_52_cases_in_warm_start_order():
    grid = StudyGrid()
    cases = grid.cases()
    assert len(cases) == 52 and len({c.id for c in cases}) == 52
    assert {c.load for c in cases} == {15.0, 30.0}
    assert Case(15, 0, 0) in cases and Case(30, 50, 50) in cases and Case(15, 0, 10) not in cases
    seen = set()
    for c in cases:  # every case's warm-start parent comes before it, within the same load
        p = grid.parent(c)
        assert p is None or (p.id in seen and p.load == c.load)
        seen.add(c.id)
    assert grid.parent(Case(15, 10, 10)) == Case(15, 0, 0)
    assert grid.parent(Case(15, 20, 10)) == Case(15, 10, 10)
    assert grid.parent(Case(15, 20, 30)) == Case(15, 20, 20)
    assert sum(grid.parent(c) is None for c in cases) == 2
    # neighbours: along waist and knee both ways, the baseline next to the first pair, across the loads
    assert set(grid.neighbours(Case(15, 20, 30))) == {Case(15, 10, 30), Case(15, 30, 30), Case(15, 20, 20),
                                                      Case(15, 20, 40), Case(30, 20, 30)}
    assert set(grid.neighbours(Case(15, 10, 10))) == {Case(15, 20, 10), Case(15, 10, 20), Case(15, 0, 0),
                                                      Case(30, 10, 10)}
    assert set(grid.neighbours(Case(30, 0, 0))) == {Case(30, 10, 10), Case(15, 0, 0)}
    assert all(c in grid.neighbours(n) for c in cases for n in grid.neighbours(c))  # symmetric


@pytest.mark.parametrize('kwargs, message', [
    (dict(loads=()), 'grid loads is empty'),
    (dict(waists=(10, 20, 10)), 'grid waists has duplicate values: 10'),
    (dict(knees=(10, float('nan'))), 'grid knees: nan is not a finite number'),
    (dict(knees='10,20'), 'grid knees must be a list of numbers'),
    (dict(loads=(15, 'a')), "grid loads: 'a' is not a finite number"),
    (dict(loads=(-1,)), 'grid loads: -1 kg is outside'),
    (dict(waists=(500,)), 'grid waists: 500 N·m is outside'),
])
def test_bad_grids_are_rejected_with_one_message(kwargs, message):
    with pytest.raises(StudyError, match=message.replace('(', r'\(')):
        StudyGrid(**kwargs)


def test_grid_from_text():
    assert StudyGrid.parse('30, 15', '10', '20,10').cases()[0] == Case(15, 0, 0)
    for text, message in (('15,,30', "'' is not a number"), ('', 'grid loads is empty'), ('15;30', 'not a number')):
        with pytest.raises(StudyError, match=message):
            StudyGrid.parse(text, '10', '10')
