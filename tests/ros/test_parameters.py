"""The nodes' parameter schemas (ros/parameters.py, data/*_parameters.yaml): defaults read from the core,
validation naming the parameter (in a node, without a ROS graph), the config files, and the tables of
docs/parameters.md."""
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from exo_motion_predictor.assist.phase import PhaseLimits
from exo_motion_predictor.lift.problem import ProblemOptions
from exo_motion_predictor.ros import exo_controller_node, lift_planner_node, simulated_wearer_node, zenoh_bridge_node
from exo_motion_predictor.ros.parameters import ParameterSchema, SchemaError
from exo_motion_predictor.lift.solve import START_POSTURES, SolverOptions

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'ros2_ws' / 'src' / 'exo_motion_predictor' / 'config'
SCHEMAS = {m.SCHEMA.node: m.SCHEMA for m in (lift_planner_node, exo_controller_node, zenoh_bridge_node,
                                               simulated_wearer_node)}
PLANNER = lift_planner_node.SCHEMA
# Values a config file sets on purpose where they differ from the schema's default.
DEPLOYED = {'lift_planner': {'prebuild': True}, 'simulated_wearer': {'lead_in': 0.5, 'speed': 0.5, 'noise': 0.005}}


def test_planner_defaults_are_the_cores():
    po, so = ProblemOptions(), SolverOptions()
    for name in ('n_control', 'n_times', 'threads', 'hessian'):
        assert PLANNER[f'problem.{name}'].default == getattr(po, name), name
    assert [PLANNER[f'solver.{n}'].default for n in ('name', 'tol', 'constraint_tol', 'max_iter')] == [
        so.solver, so.tol, so.constraint_tol, so.max_iter]
    assert PLANNER['max_solve_time'].default == so.max_time
    assert tuple(PLANNER['solver.start_postures'].default) == so.starts
    assert PLANNER['solver.start_postures'].choices == START_POSTURES
    assert PLANNER['problem.hessian'].choices == ('quasi-static', 'exact')
    assert exo_controller_node.SCHEMA['tube_tolerance'].default == PhaseLimits().tube_tolerance


@pytest.mark.parametrize('name', ['n_control', 'n_times'])
def test_planner_ranges_are_those_the_core_accepts(name):
    lo, hi = PLANNER[f'problem.{name}'].bounds
    for value, ok in ((lo, True), (hi, True), (lo - 1, False), (hi + 1, False)):
        options = ProblemOptions(**{name: value})
        if ok:
            options.validate()
        else:
            with pytest.raises(ValueError):
                options.validate()


def test_errors_name_the_parameter():
    n_times = PLANNER['problem.n_times']
    assert n_times.error(11) is None
    assert n_times.error(11.0) == 'problem.n_times must be an integer, got 11.0'
    assert n_times.error(True) == 'problem.n_times must be an integer, got True'
    assert n_times.error(2) == 'problem.n_times must be within [3, 201], got 2'
    assert PLANNER['problem.hessian'].error('bfgs') == \
        "problem.hessian must be one of quasi-static, exact, got 'bfgs'"
    assert PLANNER['max_solve_time'].error(60) == 'max_solve_time must be a floating-point number, got 60'
    starts = PLANNER['solver.start_postures']
    assert starts.error(['standing']) is None and starts.error(['bent_knees', 'standing']) is None
    for bad in ([], ['standing', 'standing'], ['crouch']):
        assert starts.error(bad) == ('solver.start_postures must list one or more of standing, bent_knees without '
                                     f'repeats, got {bad!r}')
        with pytest.raises(ValueError, match='starts'):  # the core refuses what the schema refuses
            SolverOptions(starts=tuple(bad)).validate()
    names = exo_controller_node.SCHEMA['joint_names']
    assert names.error(['a', 'b']) is None and names.error([1.0]) == 'joint_names must be a list of strings, got [1.0]'


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def test_a_node_declares_and_validates_from_the_schema(context):
    node = Node('schema_test', context=context, parameter_overrides=[Parameter('problem.n_times', value=5)])
    try:
        PLANNER.declare(node)
        assert node.get_parameter('problem.n_times').value == 5   # the override
        assert node.get_parameter('problem.n_control').value == ProblemOptions().n_control
        desc = node.describe_parameter('problem.n_times')
        assert (desc.integer_range[0].from_value, desc.integer_range[0].to_value) == (3, 201)
        assert 'time-grid points' in desc.description
        for name, value, reason in (
                ('problem.n_times', 7.5, 'problem.n_times must be an integer, got 7.5'),
                ('problem.hessian', 'bfgs', "problem.hessian must be one of quasi-static, exact, got 'bfgs'"),
                ('problem.n_times', 1, 'Parameter problem.n_times out of range')):   # rclpy's own range check
            (result,) = node.set_parameters([Parameter(name, value=value)])
            assert not result.successful and result.reason.startswith(reason), result.reason
        assert node.get_parameter('problem.n_times').value == 5
        assert node.set_parameters([Parameter('problem.n_times', value=21)])[0].successful
    finally:
        node.destroy_node()


def test_an_invalid_override_is_refused_at_start_up_naming_the_parameter(context):
    node = Node('schema_test', context=context, parameter_overrides=[Parameter('solver.name', value='simplex')])
    try:
        with pytest.raises(InvalidParameterValueException, match=r"solver.name must be one of ipopt, sqp"):
            PLANNER.declare(node)
    finally:
        node.destroy_node()


def test_read_only_parameters_cannot_change(context):
    node = Node('schema_test', context=context)
    try:
        zenoh_bridge_node.SCHEMA.declare(node)
        (result,) = node.set_parameters([Parameter('max_pending', value=4)])
        assert not result.successful and 'read-only' in result.reason
    finally:
        node.destroy_node()


def _flatten(tree, prefix=''):
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _flatten(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}', value


@pytest.mark.parametrize('node', list(SCHEMAS))
def test_config_files_set_valid_values_and_state_only_the_defaults_or_a_deployed_choice(node):
    schema = SCHEMAS[node]
    values = dict(_flatten(yaml.safe_load((CONFIG / f'{node}.yaml').read_text())[f'/**/{node}']['ros__parameters']))
    assert values
    for name, value in values.items():
        spec = schema[name]
        assert spec.error(value) is None, spec.error(value)
        assert value == DEPLOYED.get(node, {}).get(name, spec.default), name   # a changed default shows here
    if node == 'lift_planner':  # the core's defaults are not restated
        assert not any(n.startswith(('problem.', 'solver.')) or n == 'max_solve_time' for n in values)


@pytest.mark.parametrize('entry, message', [
    ({'x': {'type': 'float', 'default_value': 1.0}}, 'x: type must be one of'),
    ({'x': {'type': 'int', 'default_value': 1, 'range': [0, 2]}}, "x: unknown keys ['range']"),
    ({'x': {'type': 'int', 'default_value': 5, 'validation': {'bounds<>': [0, 2]}}},
     'the default does not validate: x must be within [0, 2], got 5'),
    ({'x': {'type': 'double', 'default_value': 1.0, 'validation': {'bounds<>': [0, 2]}}},
     'x: bounds<> must be [low, high] of its type double'),
    ({'x': {'type': 'int', 'default_value': {'from': 'Nowhere.n'}}}, "x: {from: Nowhere.n}: 'Nowhere' is not among"),
    ({'a': {'b': 3}}, 'a.b: expected a mapping of parameters'),
    ({'x': {'type': 'string', 'default_value': '', 'description': 'keys exo/<ns>/...'}},
     'x: the description is a Markdown table cell'),
])
def test_malformed_schemas_are_refused_naming_the_parameter(entry, message):
    with pytest.raises(SchemaError) as e:
        ParameterSchema.parse('node', {'node': entry}, {})
    assert str(e.value).startswith(message), str(e.value)


def test_parameter_doc_tables_are_the_schemas(tmp_path):
    script = [sys.executable, str(REPO / 'scripts' / 'parameter_tables.py'), '--check']
    r = subprocess.run(script, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    # the check sees drift: a document whose n_times default differs
    doc = (REPO / 'docs' / 'parameters.md').read_text()
    row = '| `problem.n_times` | int | `11` |'
    assert row in doc
    drifted = tmp_path / 'parameters.md'
    drifted.write_text(doc.replace(row, '| `problem.n_times` | int | `13` |'))
    r = subprocess.run(script + ['--doc', str(drifted)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and '-| `problem.n_times` | int | `13` |' in r.stdout, r.stdout + r.stderr
