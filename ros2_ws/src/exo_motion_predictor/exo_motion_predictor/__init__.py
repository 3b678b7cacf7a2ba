"""exo_motion_predictor: predict how a person lifts a load wearing a waist/knee exoskeleton (the chapter in
``shared/seed``), and hand the prediction to the exoskeleton's controller.

Module map, lowest layer first; a module imports only modules above it in this list (test_import_graph.py):

    splines, compiled, simulated_wearer   B-spline basis (Eq. 11); C code cache; a wearer script for tests, demo
    assist_phase, assist_replan           the controller's logic: phase estimation; when and how to re-plan
    assist_playback                       playback, limits, watchdog, the switch to a re-plan
    body_model                            the 55-DOF model: segments, DH frames, limits, strength, URDF
    kinematics, dynamics                  forward kinematics (Eq. 3-4); Newton–Euler and Lagrangian dynamics (Eq. 5-10)
    passive                               passive joint moments (Riener & Edrich 1999), the hamstrings' hip range
    derivatives                           the Newton–Euler dynamics' analytic first derivatives
    tasks, strategy, lift_measures        LiftTask and the assist law; lift strategy (SSI); measures, human gates
    checked_task, task_fields             a task checked once (fields, path, reach); its fields in messages, JSON, CLIs
    results, result_codes, battery        Prediction, evaluation; what became of a plan request; the task battery
    problem, oracle, solve                the NLP (Eq. 11-16); its derivatives; predict_lift
    continuation                          the rest of a lift in progress from a measured state (re-plans)
    study_grid, study_store               a study's grid (warm-start tree, neighbours); its folder of results
    study_policy, study_cluster           the starts each case takes; where cases run (Dask, or this process)
    studies, assist_optimization          the sweep over load x assist (run_sweep); the optimal assist
    message_fields                        the exo_msgs messages of a task and a prediction, for rclpy and rosbags
    recording, figures, cli               rosbag2/MCAP files; figures; the exo-predict command
    remote.protocol, remote.zenoh_config, remote.client, remote.cli    Zenoh access without ROS (exo-remote)
    ros.config, ros.cdr, ros.heap, ros.node_common, ros.parameters, ros.solve_worker,
    ros.conversions, ros.json_messages, ros.prediction_player, ros.lift_planner_node, ros.exo_controller_node,
    ros.simulated_wearer_node, ros.zenoh_bridge_node, ros.demo,
    ros.suite                             the ROS 2 shell
"""
