# Parameters of the planning node lift_planner (ros/lift_planner_node.py), in the shape of
# generate_parameter_library's *_parameters.yaml (see ros/parameters.py). Values {from: ...} are the core's:
# ProblemOptions (problem.py), SolverOptions (solve.py). Read at each goal: a change applies to the next solve.
# docs/parameters.md's table is generated from this file (scripts/parameter_tables.py).
lift_planner:
  subject:
    stature:
      type: double
      default_value: 0.0
      description: stature of the default subject, used for tasks with subject_stature 0; 0 = the model's
        50th-percentile male [m]
      validation:
        bounds<>: [0.0, 2.5]
    mass:
      type: double
      default_value: 0.0
      description: body mass of the default subject, used for tasks with subject_mass 0; 0 = the model's
        default [kg]
      validation:
        bounds<>: [0.0, 250.0]
  problem:
    n_control:
      type: int
      default_value: {from: ProblemOptions.n_control}
      description: B-spline control points per DOF
      validation:
        bounds<>: [4, 20]
    n_times:
      type: int
      default_value: {from: ProblemOptions.n_times}
      description: time-grid points of the optimisation (and of the published trajectory)
      validation:
        bounds<>: [3, 201]
    threads:
      type: int
      default_value: {from: ProblemOptions.threads}
      description: threads evaluating the time-grid points
      validation:
        bounds<>: [1, 16]
    hessian:
      type: string
      default_value: {from: ProblemOptions.hessian}
      description: Hessian of the Lagrangian
      validation:
        one_of<>: [{from: HESSIANS}]
    compiled:
      type: string
      default_value: {from: ProblemOptions.compiled}
      description: "per-point functions as machine code: the cached libraries, build the missing ones first (under two
        minutes per subject and mode), or off (CasADi's virtual machine); the same results"
      validation:
        one_of<>: [{from: COMPILED}]
  solver:
    name:
      type: string
      default_value: {from: SolverOptions.solver}
      description: NLP solver
      validation:
        one_of<>: [{from: SOLVERS}]
    tol:
      type: double
      default_value: {from: SolverOptions.tol}
      description: tolerance on the scaled KKT conditions [1]
      validation:
        bounds<>: [1.0e-12, 1.0]
    constraint_tol:
      type: double
      default_value: {from: SolverOptions.constraint_tol}
      description: constraint violation tolerance [unit of the constraint]
      validation:
        bounds<>: [1.0e-12, 1.0]
    acceptable_tol:
      type: double
      default_value: {from: SolverOptions.acceptable_tol}
      description: IPOPT also stops (Solved_To_Acceptable_Level) once, for 5 iterations in a row, the scaled KKT
        error is below this, the constraints hold to constraint_tol and the objective changes by less than 1e-4
        (relative) [1]
      validation:
        bounds<>: [1.0e-12, 1.0]
    max_iter:
      type: int
      default_value: {from: SolverOptions.max_iter}
      description: maximum solver iterations
      validation:
        bounds<>: [1, 100000]
    start_postures:
      type: string_array
      default_value: {from: SolverOptions.starts}
      description: start postures of a cold solve, each solved and the best optimum kept (standing; bent_knees,
        the knees bent as handlers' at lift-off); one start solves faster, two reach the better of the lift's
        local optima more often
      validation:
        one_of<>: [{from: START_POSTURES}]
  max_solve_time:
    type: double
    default_value: {from: SolverOptions.max_time}
    description: maximum wall-clock time of the solver iterations of one solve [s]
    validation:
      bounds<>: [0.1, 86400.0]
  replan_max_solve_time:
    type: double
    default_value: 1.0
    description: "maximum wall-clock time of a re-plan's solver iterations (~/replan_lift): a re-plan later than
      the controller's replan_timeout is not used [s]"
    validation:
      bounds<>: [0.1, 86400.0]
  max_queued_goals:
    type: int
    default_value: 2
    description: action goals that may wait while one is solved; more are rejected
    validation:
      bounds<>: [0, {from: MAX_QUEUED_GOALS}]
  warm_start:
    type: bool
    default_value: false
    description: start a solve from the previous converged prediction of the same subject, grid and objective
      (else from the inverse-kinematics initial guess, or on a grid of more than 11 points from the task's
      solution on a coarse grid, SolverOptions.coarse_grid)
  publish_unconverged:
    type: bool
    default_value: false
    description: also publish unconverged predictions on ~/predicted_trajectory and ~/assist_torque_profile
      (the exo controller then plays them)
  frame_id:
    type: string
    default_value: world
    description: frame_id of the published headers, the inertial frame (REP 103)
  prebuild:
    type: bool
    default_value: false
    description: build the default subject's problem at start-up, so that the first goal does not wait for it
  record_dir:
    type: string
    default_value: ""
    description: folder that every prediction is recorded into as a rosbag2 (MCAP), one folder per prediction;
      empty = no recording
