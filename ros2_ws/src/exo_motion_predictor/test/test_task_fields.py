"""task_fields: one list of the task's fields, against tasks.LiftTask and exo_msgs/msg/LiftTask.msg; the views
derived from it (the message mapping, the JSON task, both CLIs) agree, and a new field in the list appears in all."""
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from exo_motion_predictor import cli
from exo_motion_predictor.lift import task_fields as tf
from exo_motion_predictor.remote import cli as remote_cli
from exo_motion_predictor.remote import protocol as P
from exo_motion_predictor.lift.tasks import Assist, LiftTask

LIFT_TASK_MSG = Path(__file__).resolve().parents[2] / "exo_msgs" / "msg" / "LiftTask.msg"
MSG_TYPES = {"number": "float64", "bool": "bool", "point": "geometry_msgs/Point", "enum": "uint8",
             "numbers": "float64[]", "strings": "string[]"}
ZERO = {"float64": 0.0, "bool": False, "uint8": 0, "geometry_msgs/Point": (0.0, 0.0, 0.0), "float64[]": (),
        "string[]": ()}


def _msg_file() -> tuple[list[tuple[str, str, object]], dict[str, int]]:
    """(type, name, default) of each field of LiftTask.msg, in its order, and its constants."""
    fields, constants = [], {}
    for line in LIFT_TASK_MSG.read_text(encoding="utf-8").splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if "=" in words[1]:
            name, value = words[1].split("=")
            constants[name] = int(value)
            continue
        kind, name = words[0], words[1]
        default = ZERO[kind] if len(words) == 2 else {"float64": float, "uint8": int,
                                                      "bool": lambda v: v == "true"}[kind](words[2])
        fields.append((kind, name, default))
    return fields, constants


def test_the_list_names_every_task_field_once():
    """Every field of LiftTask and of its Assist, but the continuation (a re-plan's, from ReplanLift)."""
    core = [f.name for f in dataclasses.fields(LiftTask) if f.name not in ("assist", "continuation")]
    core += [f"assist.{f.name}" for f in dataclasses.fields(Assist)]
    paths = [f.path for f in tf.FIELDS]
    assert sorted(paths) == sorted(core) and len(set(paths)) == len(paths)
    names = [w.name for w in tf.wire_fields()]
    assert len(set(names)) == len(names)


@pytest.mark.skipif(not LIFT_TASK_MSG.is_file(), reason="the package outside its repository")
def test_the_message_file_has_the_fields_of_the_list():
    """LiftTask.msg (built into the message types, so not derived at run time): the list's wire fields in its
    order, of their kinds, with the core task's defaults, and the enumerations' constants by value."""
    fields, constants = _msg_file()
    assert [name for _, name, _ in fields] == [w.name for w in tf.wire_fields()]
    kinds = {name: kind for kind, name, _ in fields}
    assert {w.name: kinds[w.name] for w in tf.wire_fields()} == {w.name: MSG_TYPES[w.kind] for w in tf.wire_fields()}
    defaults = {name: default for _, name, default in fields}
    assert {w.name: defaults[w.name] for w in tf.wire_fields()} == {w.name: v for w, v in tf.task_wire(LiftTask())}
    for w in tf.wire_fields():
        if w.kind == "enum":
            assert [constants[n] for n in w.names] == list(range(len(w.names))), w.name


def test_a_task_round_trips_through_its_wire_values():
    task = LiftTask(load_mass=12.5, load_start=(0.3, 0.0, 0.4), load_end=(0.35, 0.02, 0.7), grip_width=0.35,
                    duration=1.5, assist=Assist(mode="profile", profile_times=(0.0, 0.75, 1.5),
                                                waist_profile=(0.0, 20.0, 5.0), knee_profile=(0.0, 10.0, 0.0)),
                    stature=1.8, mass=82.0, joint_weights={"lumbar_flexion": 2.0}, objective="normalized",
                    box_size=(0.4, 0.31, 0.15), joint_limit_weight=0.0, symmetry="off", technique="squat",
                    human_model=False)
    values = {w.name: v for w, v in tf.task_wire(task)}
    assert tf.task_from_wire(values) == task
    assert tf.task_from_wire({w.name: v for w, v in tf.task_wire(LiftTask())}) == LiftTask()
    assert tf.wire_field("human_model") == "chapter_model" and tf.wire_field("load_start") == "load_start"


def test_both_command_lines_give_the_task_of_the_same_options():
    """exo-predict's task and exo-remote's JSON task of the same options are the same task."""
    options = ["--load", "12", "--box-size", "0.3", "0.28", "0.2", "--duration", "1.5", "--assist-mode", "spring",
               "--waist-assist", "20", "--knee-assist", "10", "--stature", "1.8", "--mass", "80", "--objective",
               "normalized", "--joint-limit-weight", "100", "--symmetry", "OFF", "--technique", "squat",
               "--chapter-model"]
    task = tf.options_task(cli.build_parser().parse_args(["lift", *options]))
    assert task == LiftTask(load_mass=12.0, box_size=(0.3, 0.28, 0.2), duration=1.5,
                            assist=Assist(waist=20.0, knee=10.0, mode="spring"), stature=1.8, mass=80.0,
                            objective="normalized", joint_limit_weight=100.0, symmetry="off", technique="squat",
                            human_model=False)
    sent = remote_cli._task_from_args(remote_cli.build_parser().parse_args(["plan", *options]))
    assert P.normalize_task(sent) == P.task_to_json(task)
    assert remote_cli._task_from_args(remote_cli.build_parser().parse_args(["plan", "--load", "5"])) == {
        "load_mass": 5.0}   # only the options given: the task file's fields or the message's defaults for the rest
    study = cli.build_parser().parse_args(["sweep"])   # the studies vary the load and the assist themselves
    assert not hasattr(study, "load_mass") and tf.options_task(study) == LiftTask()


NEW_FIELD = r'''
import dataclasses
from exo_motion_predictor.lift import task_fields as tf, tasks

@dataclasses.dataclass(frozen=True)
class Task(tasks.LiftTask):  # LiftTask with a new field
    hand_speed: float = 0.4  # m/s

tf.LiftTask = Task
tf.FIELDS = tf.FIELDS + (tf.TaskField(
    "hand_speed", (tf.WireField("hand_speed", "number", "mean speed of the hands [m/s]"),),
    lambda v: (float(v),), lambda w, ctx: float(w[0]), tf.Option("--hand-speed", "mean hand speed in m/s")),)

from exo_motion_predictor import cli, message_fields
from exo_motion_predictor.remote import cli as remote_cli, protocol

# the JSON schema and task
schema = protocol.task_json_schema()["properties"]["hand_speed"]
assert schema == {"type": "number", "description": "mean speed of the hands [m/s]", "default": 0.4}, schema
assert protocol.normalize_task({"load_mass": 5})["hand_speed"] == 0.4
assert protocol.task_to_json(Task(hand_speed=0.7))["hand_speed"] == 0.7
# both command lines
args = cli.build_parser().parse_args(["lift", "--hand-speed", "0.7"])
assert cli._task_options(args)[0] == Task(hand_speed=0.7)
assert cli.build_parser().parse_args(["sweep"]).hand_speed == 0.4
args = remote_cli.build_parser().parse_args(["plan", "--load", "5", "--hand-speed", "0.7"])
assert remote_cli._task_from_args(args) == {"load_mass": 5.0, "hand_speed": 0.7}
# the message mapping, both ways, and the message field of its errors
assert message_fields.task_message(Task(hand_speed=0.7)).fields["hand_speed"] == 0.7
assert tf.task_from_wire({w.name: v for w, v in tf.task_wire(Task(hand_speed=0.7))}) == Task(hand_speed=0.7)
assert tf.wire_field("hand_speed") == "hand_speed"
print("ok")
'''


def test_a_new_field_in_the_list_appears_in_the_message_mapping_the_json_schema_and_the_clis():
    """One entry in FIELDS (and the field in LiftTask) is all a new task field needs, but the .msg line that
    test_the_message_file_has_the_fields_of_the_list asks for. In a fresh interpreter: the derived views are
    built when their modules are imported."""
    r = subprocess.run([sys.executable, "-c", NEW_FIELD], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-4000:]
