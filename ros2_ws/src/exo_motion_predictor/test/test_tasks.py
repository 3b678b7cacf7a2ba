"""tasks: a task's validation names the invalid field as data (TaskError.field), before any solving."""
import pickle

import pytest

from exo_motion_predictor.body.body_model import subject_error, subject_model
from exo_motion_predictor.lift.tasks import Assist, LiftTask, TaskError, task_with


@pytest.mark.parametrize("kwargs, field", [
    ({"load_mass": float("nan")}, "load_mass"),
    ({"load_mass": 80.0}, "load_mass"),
    ({"duration": 20.0}, "duration"),
    ({"load_start": (0.3, 0.0)}, "load_start"),
    ({"grip_width": 0.05}, "grip_width"),
    ({"box_size": (0.01, 0.26, 0.2)}, "box_size[0]"),
    ({"box_size": (0.25, 0.26, 1.2)}, "box_size[2]"),
    ({"box_size": (0.25, 0.40, 0.2)}, "box_size[1]"),  # wider than the grips
    ({"joint_limit_weight": -1.0}, "joint_limit_weight"),
    ({"symmetry": "sometimes"}, "symmetry"),
    ({"assist": Assist(waist=500.0)}, "assist.waist"),
    ({"assist": Assist(knee_neutral=float("inf"))}, "assist.knee_neutral"),
    ({"assist": Assist(mode="profile", profile_times=(0.0, 1.0), waist_profile=(0.0,), knee_profile=(0.0, 0.0))},
     "assist.waist_profile"),
    ({"stature": 3.0}, "stature"),
    ({"mass": 10.0}, "mass"),
    ({"objective": "speed"}, "objective"),
    ({"joint_weights": {"lumbar_flexion": -1.0}}, "joint_weights[lumbar_flexion]"),
])
def test_validation_names_the_field(kwargs, field):
    with pytest.raises(TaskError) as e:
        LiftTask(**kwargs).validate()
    assert e.value.field == field
    assert str(e.value) == e.value.reason and e.value.reason.startswith(field.split("[")[0]), e.value.reason


def test_path_and_reach_errors_name_the_field():
    model = LiftTask().model()
    with pytest.raises(TaskError) as e:
        LiftTask(load_start=(0.19, 0.0, 0.08)).check_path(model)  # the box's bottom below the floor
    assert e.value.field == "load_start"
    with pytest.raises(TaskError) as e:
        LiftTask(load_end=(0.2, 0.0, 4.0)).check_reach(model)
    assert e.value.field == "load_end"
    with pytest.raises(TaskError) as e:
        LiftTask(load_start=(0.35, 0.05, 0.5), symmetry="on").check_path(model)
    assert e.value.field == "symmetry"


def test_from_dict_names_an_unknown_field():
    with pytest.raises(TaskError) as e:
        LiftTask.from_dict({"load_mass": 5.0, "speed": 2.0})
    assert e.value.field == "speed"


def test_task_error_survives_pickling():  # Dask sends a worker's exceptions back pickled
    error = pickle.loads(pickle.dumps(TaskError("box_size[2]", "box_size must be within [0.05, 0.8] m")))
    assert isinstance(error, ValueError) and (error.field, error.reason) == ("box_size[2]",
                                                                             "box_size must be within [0.05, 0.8] m")


def test_a_subject_model_is_built_once_and_shared():  # the solver's problem cache is keyed by the model
    assert LiftTask().model() is LiftTask().model()
    assert LiftTask(stature=1.8, mass=80.0).model() is subject_model(1.8, 80.0)


def test_the_discomfort_is_weighed_in_the_subjects_torque_scale():
    """c scales with the square of the strength scale (body mass × stature) for the effort objective, whose
    torques scale so; not for the normalized one; the reference male's c is joint_limit_weight itself."""
    reference, large = LiftTask(), LiftTask(stature=1.90, mass=100.0)
    assert reference.discomfort_weight(reference.model()) == reference.joint_limit_weight
    scale = (100.0 * 1.90) / (78.0 * 1.755)
    assert large.model().strength_scale() == pytest.approx(scale)
    assert large.discomfort_weight(large.model()) == pytest.approx(large.joint_limit_weight * scale ** 2)
    normalized = task_with(large, objective="normalized")
    assert normalized.discomfort_weight(normalized.model()) == normalized.joint_limit_weight


def test_subject_limits_are_the_models():
    assert subject_error("stature", 1.755) is None and subject_error("mass", 78.0) is None
    assert subject_error("stature", 2.3) == "stature must be within [1.2, 2.2] m (adult), got 2.3"
    assert subject_error("mass", -1.0) == "mass must be a positive finite number, got -1.0"
    with pytest.raises(ValueError, match=r"stature must be within \[1\.2, 2\.2\] m"):
        LiftTask(stature=2.3).model()
