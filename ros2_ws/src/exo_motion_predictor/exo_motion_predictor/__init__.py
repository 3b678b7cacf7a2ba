"""exo_motion_predictor: predict how a person lifts a load wearing a waist/knee exoskeleton (the chapter in
``shared/seed``), and hand the prediction to the exoskeleton's controller.

Subpackages: ``body`` (the human body), ``lift`` (the lift problem and its solve), ``assist`` (assist control),
``studies`` (sweeps and figures); ``ros`` and ``remote`` are the ROS 2 and Zenoh shells.

Module map, lowest layer first; a module imports only modules above it in this list (test_import_graph.py):

    assist.simulated_wearer               a wearer script for tests and the demo
    assist.phase, assist.replan           the controller's logic: phase estimation; when and how to re-plan
    assist.playback                       playback, limits, watchdog, the switch to a re-plan
    body.splines                          B-spline basis (Eq. 11)
    body.body_model                       the 55-DOF model: segments, DH frames, limits, strength, URDF
    body.kinematics, body.dynamics        forward kinematics (Eq. 3-4); Newton–Euler and Lagrangian dynamics (Eq. 5-10)
    body.passive                          passive joint moments (Riener & Edrich 1999), two-joint muscles' ranges
    body.derivatives                      the Newton–Euler dynamics' analytic first derivatives
    lift.compiled                         C code cache of the problem's functions
    lift.tasks, lift.strategy, lift.measures    LiftTask and the assist law; lift strategy (SSI); measures, human gates
    lift.checked_task, lift.task_fields   a task checked once (fields, path, reach); its fields in messages, JSON, CLIs
    lift.results, lift.result_codes, lift.battery    Prediction, evaluation; what became of a plan request; the battery
    lift.problem, lift.similarity         the NLP (Eq. 11-16); every subject's point functions from the reference's
    lift.oracle, lift.solve               its derivatives; predict_lift
    lift.continuation                     the rest of a lift in progress from a measured state (re-plans)
    studies.grid, studies.store           a study's grid (warm-start tree, neighbours); its folder of results
    studies.policy, studies.cluster       the starts each case takes; where cases run (Dask, or this process)
    studies.sweep, studies.assist_optimization    the sweep over load x assist (run_sweep); the optimal assist
    studies.figures                       figures: contours, snapshots, animations
    message_fields                        the exo_msgs messages of a task and a prediction, for rclpy and rosbags
    recording, cli                        rosbag2/MCAP files; the exo-predict command
    remote.protocol, remote.zenoh_config, remote.client, remote.cli    Zenoh access without ROS (exo-remote)
    ros.config, ros.cdr, ros.heap, ros.node_common, ros.parameters, ros.solve_worker, ros.assist_profile,
    ros.conversions, ros.json_messages, ros.prediction_player, ros.lift_planner_node, ros.exo_controller_node,
    ros.simulated_wearer_node, ros.zenoh_bridge_node, ros.demo,
    ros.suite                             the ROS 2 shell
"""

import importlib
import importlib.abc
import importlib.util
import sys

_MOVED = {
    "body_model": "body.body_model", "kinematics": "body.kinematics", "dynamics": "body.dynamics",
    "derivatives": "body.derivatives", "passive": "body.passive", "splines": "body.splines",
    "tasks": "lift.tasks", "checked_task": "lift.checked_task", "task_fields": "lift.task_fields",
    "strategy": "lift.strategy", "lift_measures": "lift.measures", "results": "lift.results",
    "result_codes": "lift.result_codes", "battery": "lift.battery", "problem": "lift.problem",
    "oracle": "lift.oracle", "compiled": "lift.compiled", "solve": "lift.solve", "continuation": "lift.continuation",
    "study_grid": "studies.grid", "study_store": "studies.store", "study_policy": "studies.policy",
    "study_cluster": "studies.cluster", "assist_optimization": "studies.assist_optimization",
    "figures": "studies.figures", "assist_phase": "assist.phase", "assist_replan": "assist.replan",
    "assist_playback": "assist.playback", "simulated_wearer": "assist.simulated_wearer",
}
"""The modules' names before the subpackages (``exo_motion_predictor.solve``, now ``exo_motion_predictor.lift.solve``)
and where they are: scripts written against the old names import the same module objects (_OldNames). Not the old
``studies`` module (now ``studies.sweep``): the name is the subpackage's."""


class _OldNames(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``exo_motion_predictor.<old name>`` of _MOVED as the module it became (one module, two names)."""

    def find_spec(self, fullname, path=None, target=None):
        parent, _, name = fullname.rpartition(".")
        if parent == __name__ and name in _MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module(f"{__name__}.{_MOVED[spec.name.rpartition('.')[2]]}")

    def exec_module(self, module) -> None:
        pass  # the module it became is already executed


sys.meta_path.append(_OldNames())
