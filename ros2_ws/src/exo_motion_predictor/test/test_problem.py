"""The NLP's change of variables P = E z (problem.LiftProblem._reduction) in both modes, the mirror map of the
body model it rests on, the per-point rows the symmetry mode leaves out, the full problem at the symmetry mode's
control points (its objective and rows: the symmetric NLP's), and the two forms of the dynamics
(Newton–Euler, Eq. (10)): the same per-point functions and the same optimum; the per-point functions shared by
the problems of every grid."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from exo_motion_predictor.body.body_model import random_state, subject_model
from exo_motion_predictor.body.kinematics import forward_kinematics
from exo_motion_predictor.lift.problem import N_PRM, PRM, LiftProblem, ProblemOptions
from exo_motion_predictor.lift.solve import SolverOptions, predict_lift, task_parameters
from exo_motion_predictor.lift.tasks import Assist, LiftTask

OPTIONS = ProblemOptions(n_control=6, n_times=3, threads=1)


@pytest.fixture(scope="module", params=[False, True], ids=["full", "symmetric"])
def problem(request) -> LiftProblem:
    return LiftProblem(subject_model(), OPTIONS, symmetric=request.param)


def test_every_z_keeps_static_ends_and_flat_toes(problem):
    idx = problem.idx
    z = np.random.default_rng(5).normal(size=problem.nz)
    P = problem.control_points(z)
    moving = 24 if problem.symmetric else 53  # all 55 DOF but the toes; mirrored: 9 central + 15 pairs
    assert P.shape == (55, 6) and problem.nz == moving * 4
    for side in ("right_", "left_"):
        np.testing.assert_array_equal(P[idx[side + "toe_flexion"]], 0.0)
    np.testing.assert_array_equal(P[:, 0], P[:, 1])  # q̇(0) = 0
    np.testing.assert_array_equal(P[:, -2], P[:, -1])  # q̇(T) = 0
    np.testing.assert_allclose(problem.free_variables(P), z, atol=1e-12)
    # every DOF but the toes moves in the full problem: legs and pelvis included
    if not problem.symmetric:
        assert np.count_nonzero(np.ptp(P, axis=1) > 0) == 53


def test_symmetric_mode_gives_mirror_symmetric_postures():
    problem = LiftProblem(subject_model(), OPTIONS, symmetric=True)
    model = problem.model
    q = problem.S @ np.random.default_rng(2).uniform(-0.3, 0.3, problem.S.shape[1])
    pose = forward_kinematics(model, q)
    mirror = np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(pose.left_grip, pose.right_grip * mirror, atol=1e-12)
    np.testing.assert_allclose(pose.left_foot[:3, 3], pose.right_foot[:3, 3] * mirror, atol=1e-12)
    assert abs(pose.com[1]) < 1e-12
    for name in ("global_ty", "global_yaw", "global_roll", "lumbar_lateral_bending", "thoracic_rotation",
                 "lower_neck_rotation"):
        assert q[problem.idx[name]] == 0.0
    # the least-squares projection of any control points is their symmetrised form
    P = np.random.default_rng(4).normal(size=(55, 6))
    Ps = problem.control_points(problem.free_variables(P))
    i, j = problem.idx["right_knee_flexion"], problem.idx["left_knee_flexion"]
    np.testing.assert_allclose(Ps[i, 2], (P[i, 2] + P[j, 2]) / 2, atol=1e-12)


def test_mirror_map_reflects_every_landmark():
    """HumanModel.mirror: the mirrored posture of a random posture puts every segment's centre of mass at the
    mirror image (y → −y) of its partner's."""
    model = subject_model()
    partner, sign = model.mirror()
    q = random_state(model, np.random.default_rng(1), 0.1)
    qm = np.zeros_like(q)
    qm[partner] = sign * q
    a, b = forward_kinematics(model, q), forward_kinematics(model, qm)
    names = [s.name for s in model.segments]
    for k, name in enumerate(names):
        other = name.replace("right_", "@").replace("left_", "right_").replace("@", "left_")
        np.testing.assert_allclose(b.segment_coms[names.index(other)], a.segment_coms[k] * [1, -1, 1], atol=1e-12)


def test_symmetry_mode_leaves_out_the_rows_it_satisfies_identically():
    full, sym = (LiftProblem(subject_model(), OPTIONS, symmetric=s) for s in (False, True))
    dropped = set(full.point_names) - set(sym.point_names)
    assert {"left_foot_x", "grip_separation_x", "grip_separation_z", "grips_across_path_2"} <= dropped
    assert all(n.startswith(("left_foot_", "clearance:left_", "hamstring_range:left", "gastrocnemius_range:left",
                             "grip_separation_", "grips_across_path_2"))
               for n in dropped)
    # at a symmetric posture the full problem's left-out rows equal their right twins or vanish
    task = LiftTask()
    q = sym.S @ np.random.default_rng(7).uniform(-0.2, 0.2, sym.S.shape[1])
    prm, _ = task_parameters(full, task, full.model)
    out = np.asarray(full.F_static(q, prm[:, 0])).ravel()
    row = {n: out[i] for i, n in enumerate(full.point_names)}
    for c in ("x", "y", "z", "roll", "pitch", "yaw"):  # mirror images: equal up to the sign of their frame axes
        assert abs(abs(row[f"left_foot_{c}"]) - abs(row[f"right_foot_{c}"])) < 1e-12
    assert abs(row["grip_separation_x"]) < 1e-12 and abs(row["grip_separation_z"]) < 1e-12
    assert abs(row["grips_across_path_2"]) < 1e-12
    assert abs(row["clearance:left_thigh"] - row["clearance:right_thigh"]) < 1e-12


def test_the_full_problem_of_symmetric_control_points_is_the_symmetric_nlp():
    """``objective_and_rows`` of the full problem (bench_lift's naive control-point form) at the control points of
    symmetric variables z: the symmetric NLP's objective, and its rows where the two modes share them."""
    full, sym = (LiftProblem(subject_model(), OPTIONS, symmetric=s) for s in (False, True))
    task = LiftTask(load_mass=20.0, assist=Assist(waist=30.0, knee=10.0))
    _, par = task_parameters(sym, task, sym.model)
    P, p = ca.MX.sym("P", full.n * full.nc), ca.MX.sym("p", full.npar)
    form = ca.Function("control_point_form", [P, p], list(full.objective_and_rows(P, p)))
    rng = np.random.default_rng(11)
    for _ in range(3):
        z = rng.uniform(sym.lbx, sym.ubx) * 0.3
        f, g = (np.asarray(v).ravel() for v in form(sym.E @ z, par))
        np.testing.assert_allclose(f, float(sym.f_eval(z, par)), rtol=1e-12)
        rows = [full.g_names.index(name) for name in sym.g_names]
        np.testing.assert_allclose(g[rows], np.asarray(sym.g_eval(z, par)).ravel(), rtol=1e-10, atol=1e-10)


def test_both_forms_of_the_dynamics_give_the_same_per_point_functions():
    """Newton–Euler (default; FJ's dynamic rows by the analytic RNEA derivatives) and Eq. (10) (CasADi's
    derivatives): the same per-point outputs and derivatives (FJ, F_lite, FH), with a spring assist."""
    task = LiftTask(load_mass=18.0, assist=Assist(waist=40.0, knee=30.0, mode="spring", waist_neutral=0.3,
                                                  knee_neutral=0.2))
    model = subject_model()
    small = dict(n_control=4, n_times=3, threads=1)
    fast, ref = (LiftProblem(model, ProblemOptions(**small, dynamics=m), task.objective, True)
                 for m in ("newton-euler", "lagrangian"))
    assert fast.options.dynamics == ProblemOptions().dynamics == "newton-euler"
    assert fast.point_key() != ref.point_key()
    assert fast.FJ.n_instructions() < ref.FJ.n_instructions()
    prm, _ = task_parameters(ref, task, model)
    rng = np.random.default_rng(8)
    ns = fast.ns
    for _ in range(5):
        y = np.concatenate([fast.S.T @ (0.5 * random_state(model, rng)) / fast.S.sum(axis=0), rng.normal(size=ns),
                            rng.normal(scale=3.0, size=ns)])
        w = rng.uniform(0.5, 2.0, fast.nb)
        sigma = rng.normal(size=fast.n_out)
        for name, args in (("FJ", (y, prm[:, 1])), ("F_lite", (y, prm[:, 1], w, 2 * w)),
                           ("FH", (y[:ns], prm[:, 1], sigma))):
            a, b = (getattr(p, name)(*args) for p in (fast, ref))
            for va, vb in zip(a if isinstance(a, tuple) else [a], b if isinstance(b, tuple) else [b]):
                va, vb = np.asarray(ca.densify(va)), np.asarray(ca.densify(vb))
                scale = np.max(np.abs(vb))
                assert scale > 1.0
                np.testing.assert_allclose(va, vb, rtol=1e-8, atol=1e-8 * scale, err_msg=name)


def test_both_forms_of_the_dynamics_reach_the_same_optimum():
    """A small-grid solve of the chapter's model with the fast path and with the reference path: the same optimum
    (effort to the solver's relative objective tolerance, motions alike; the human model's per-point functions are
    compared above). With IPOPT's adaptive barrier, whose iterates on this
    grid the two forms share to rounding; the default monotone one ends both at the same effort (to 1.3e-5) but
    1° apart along the elbow pronation, a direction that costs almost no effort, which it drifts along for most
    of its 117 and 172 iterations before the acceptable-level stop, so the rounding decides where it stops."""
    task = LiftTask(human_model=False)
    preds = [predict_lift(task, ProblemOptions(n_control=5, n_times=5, threads=1, dynamics=m),
                          SolverOptions(barrier="adaptive")) for m in ("newton-euler", "lagrangian")]
    assert all(p.success for p in preds), [p.status for p in preds]
    fast, ref = preds
    assert fast.effort_objective == pytest.approx(ref.effort_objective, rel=1e-4)
    np.testing.assert_allclose(fast.control_points, ref.control_points, atol=1e-3)


def test_problems_of_other_grids_share_the_per_point_functions():
    """The per-point functions depend on the subject and the mode, not the grid: a second grid's problem takes
    them, and the inverse kinematics' NLPs made of them, as they are (built once); another symmetry mode, form
    of the dynamics or Hessian has its own."""
    model = subject_model()
    base = LiftProblem(model, OPTIONS, symmetric=True)
    other_grid = LiftProblem(model, ProblemOptions(n_control=5, n_times=4, threads=1), symmetric=True)
    for name in ("F", "F_static", "F_kinematic", "FKJ", "FKH", "FJ", "F_lite", "FH", "F_limit", "ik_problems"):
        assert getattr(base, name) is getattr(other_grid, name), name
    assert other_grid.F.size_out(0) == (other_grid.n_out, 1)
    for other in (LiftProblem(model, OPTIONS, symmetric=False),
                  LiftProblem(model, ProblemOptions(n_control=6, n_times=3, threads=1, dynamics="lagrangian"),
                              symmetric=True),
                  LiftProblem(model, ProblemOptions(n_control=6, n_times=3, threads=1, hessian="exact"),
                              symmetric=True)):
        assert other.FH is not base.FH and other.FJ is not base.FJ


def test_dynamics_option_is_validated():
    with pytest.raises(ValueError, match="dynamics must be one of"):
        ProblemOptions(dynamics="featherstone").validate()


@pytest.mark.parametrize("hessian", ["quasi-static", "exact"])
def test_point_derivatives_are_those_of_the_free_coordinates(problem, hessian):
    """FJ, F_lite and FH differentiate w.r.t. the point's free coordinates y, x = (I₃ ⊗ S) y: their Jacobian and
    Hessian equal those of F (in x = (q, q̇, q̈)) chained through S."""
    p = problem if hessian == "quasi-static" else LiftProblem(subject_model(), ProblemOptions(
        n_control=4, n_times=3, threads=1, hessian="exact"), symmetric=problem.symmetric)
    n, ns, nb = p.n, p.ns, p.nb
    task = LiftTask(load_mass=12.0)
    prm = task_parameters(p, task, p.model)[0][:, 1]
    xs, prm_s, sig_s = ca.SX.sym("x", 3 * n), ca.SX.sym("prm", prm.size), ca.SX.sym("sigma", p.n_out)
    out = p.F(xs, prm_s)
    static = p.F_static(xs[:n], prm_s)
    exact = hessian == "exact"
    h = ca.hessian(ca.dot(sig_s, out), xs)[0] if exact else ca.hessian(ca.dot(sig_s, static), xs[:n])[0]
    ref = ca.Function("ref", [xs, prm_s, sig_s], [ca.jacobian(out, xs), h])
    big = np.kron(np.eye(3), p.S)
    rng = np.random.default_rng(4)
    y = np.concatenate([p.S.T @ (0.5 * random_state(p.model, rng)) / p.S.sum(axis=0), rng.normal(size=2 * ns)])
    sigma = rng.normal(size=p.n_out)
    jx, h = (np.asarray(ca.densify(v)) for v in ref(big @ y, prm, sigma))
    out_y, jy = (np.asarray(ca.densify(v)) for v in p.FJ(y, prm))
    np.testing.assert_allclose(out_y.ravel(), np.asarray(p.F(big @ y, prm)).ravel(), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(jy, jx @ big, rtol=1e-9, atol=1e-9 * np.abs(jx).max())
    w = np.ones(nb)
    _, jl, grad = (np.asarray(ca.densify(v)) for v in p.F_lite(y, prm, w, w))
    np.testing.assert_allclose(jl, jy[nb:], rtol=1e-9, atol=1e-9 * np.abs(jx).max())
    np.testing.assert_allclose(grad.ravel(), 2 * out_y[:nb].ravel() @ jy[:nb], rtol=1e-9, atol=1e-9 * np.abs(grad).max())
    chain = big if exact else p.S
    hy = np.asarray(ca.densify(p.FH(y if exact else y[:ns], prm, sigma)))
    np.testing.assert_allclose(hy, chain.T @ h @ chain, rtol=1e-9, atol=1e-9 * np.abs(h).max())


def test_parameter_rows_name_every_entry_of_the_parameter_vector(problem):
    rows = problem.parameter_rows
    covered = np.concatenate([np.arange(problem.npar)[r] for r in rows.values()])
    assert sorted(covered) == list(range(problem.npar))  # a partition: every entry named once
    prm = np.random.default_rng(3).normal(size=(N_PRM, problem.nt))
    weights = np.arange(problem.n, dtype=float)
    par = problem.parameters(1.3, prm, weights, 0.25)
    assert par[rows["duration"]].tolist() == [1.3] and par[rows["joint_limit_weight"]].tolist() == [0.25]
    assert np.array_equal(par[rows["joint_weights"]], weights)
    # grid point k's parameters are its PRM rows, point after point
    points = par[rows["points"]].reshape(problem.nt, N_PRM)
    assert np.array_equal(points[-1, PRM["box_half"]], prm[PRM["box_half"], -1])


def test_the_soft_minimum_bounds_the_least_clearance_from_below():
    """problem.soft_minimum: never above the least value, within ln(n)/k of it, and its gradient the softmax
    weights (summing to 1, all on the least value when the others are far)."""
    from exo_motion_predictor.lift.problem import soft_minimum

    k = 2000.0
    v = ca.SX.sym("v", 4)
    f = ca.Function("f", [v], [soft_minimum([v[i] for i in range(4)], k)])
    g = ca.Function("g", [v], [ca.gradient(f(v), v)])
    rng = np.random.default_rng(3)
    for values in ([0.01, 0.01, 0.01, 0.01], [0.0, 0.5, 0.6, 0.7], *rng.uniform(-0.01, 0.01, (20, 4))):
        soft, least = float(f(values)), min(values)
        assert least - math.log(4) / k - 1e-12 <= soft <= least + 1e-12
        w = np.asarray(g(values)).ravel()
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0, abs=1e-12)
    assert float(f([0.0, 0.5, 0.6, 0.7])) == pytest.approx(0.0, abs=1e-12)
    assert np.asarray(g([0.0, 0.5, 0.6, 0.7])).ravel() == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("stature", [1.2, 1.6, 1.755, 1.9, 2.2])
def test_a_box_that_keeps_a_clearance_row_enters_its_capsule_by_less_than_2_mm(stature):
    """Each point of a box whose clearance row holds keeps the row of a box shrunk to that point (it is at least as
    far from every sphere centre as the box, and the soft minimum grows with its arguments), so a box enters a
    capsule no deeper than such a point can. That depth, found with the row itself (problem.capsule_clearance of
    a box of zero size) by bisection at every 0.25 mm of the capsule's axis, is below 2 mm for every subject
    within the stature limits (1.0 mm at 1.2 m, 1.4 mm at the reference, 1.5 mm at 1.90 m, 1.75 mm at 2.2 m),
    although the dip between two neighbouring spheres (``Capsule.max_gap``) is 2.2 mm at 1.90 m and 2.5 mm at
    2.2 m: the soft minimum keeps a point ln(2)/k from two equally near spheres."""
    from exo_motion_predictor.lift.problem import capsule_clearance

    model = subject_model(stature, 78.0)
    depths = {}
    for capsule in model.capsules():
        length = float(np.linalg.norm(capsule.end - capsule.start))
        xr = ca.SX.sym("xr", 2)  # the point: along the axis from its start, and off it (m)
        w = ca.vertcat(-xr[0], -xr[1], 0.0, length, 0.0, 0.0)
        row = ca.Function("row", [xr], [capsule_clearance(capsule, w, ca.DM.zeros(3), model.length_scale())])
        x = np.arange(0.0, length, 2.5e-4)
        radius = capsule.r_start + (capsule.r_end - capsule.r_start) * x / length
        row_map = row.map(x.size)
        lo, hi = np.zeros_like(x), radius + 0.01
        assert np.all(np.asarray(row_map(np.vstack([x, lo]))) < 0)
        assert np.all(np.asarray(row_map(np.vstack([x, hi]))) > 0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            inside = np.asarray(row_map(np.vstack([x, mid]))).ravel() < 0
            lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
        depths[capsule.name] = float((radius - hi).max())
    assert max(depths.values()) < 2e-3, depths
    assert max(depths.values()) > 0.5 * model.capsules()[0].max_gap  # the spheres' dips, not a margin everywhere


def test_the_clearance_rows_derivatives_through_their_capsules_equal_direct_differentiation(problem):
    """FH, FKH, FJ and FKJ differentiate the clearance rows through each capsule's six coordinates (``_curvature``,
    ``_jacobian``); CasADi's derivatives of the same rows taken directly w.r.t. the point's coordinates agree, at
    random postures with the box near the body (most spheres within reach of it) and random weights."""
    p = problem
    n, ns = p.n, p.ns
    yq, prm, sigma = ca.SX.sym("y_q", ns), ca.SX.sym("prm", N_PRM), ca.SX.sym("sigma", p.n_out)
    q = ca.mtimes(ca.DM(p.S), yq)
    static = p._point_outputs(q, ca.SX.zeros(n), ca.SX.zeros(n), prm)
    direct_h = ca.Function("h", [yq, prm, sigma], [ca.hessian(ca.dot(sigma, static), yq)[0]])
    kin = p.kinematic_rows.tolist()
    direct_j = ca.Function("j", [yq, prm], [ca.jacobian(static[kin], yq)])
    qs = ca.SX.sym("q", n)
    kin_q = p._point_outputs(qs, ca.SX.zeros(n), ca.SX.zeros(n), prm)[kin]
    sk = ca.SX.sym("sk", len(kin))
    direct_kh = ca.Function("kh", [qs, prm, sk], [ca.hessian(ca.dot(sk, kin_q), qs)[0]])
    direct_kj = ca.Function("kj", [qs, prm], [ca.jacobian(kin_q, qs)])
    rng = np.random.default_rng(8)
    prm0, _ = task_parameters(p, LiftTask(load_mass=15.0), p.model)
    lo, hi = p.model.limits()
    clearance = [p.point_names.index(nm) for nm in p.point_names if nm.startswith("clearance:")]
    for _ in range(4):
        y = np.linalg.lstsq(p.S, lo + (hi - lo) * rng.uniform(0.3, 0.7, n), rcond=None)[0]
        pr = prm0[:, 0].copy()
        pr[PRM["box_half"]] = rng.uniform(0.15, 0.3, 3)  # a box big enough to reach the legs, trunk and forearms
        s = rng.normal(size=p.n_out)
        ref = np.asarray(direct_h(y, pr, s))
        np.testing.assert_allclose(np.asarray(p.FH(y, pr, s)), ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        x = np.concatenate([y, np.zeros(2 * ns)])
        jac = np.asarray(p.FJ(x, pr)[1])[-len(kin):, :ns]
        ref = np.asarray(direct_j(y, pr))
        np.testing.assert_allclose(jac, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        assert np.abs(ref[[kin.index(r) for r in clearance]]).max() > 0.1  # the clearance rows move with y
        qv = p.S @ y
        sk_v = s[kin]
        ref = np.asarray(direct_kh(qv, pr, sk_v))
        np.testing.assert_allclose(np.asarray(p.FKH(qv, pr, sk_v)), ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        ref = np.asarray(direct_kj(qv, pr))
        np.testing.assert_allclose(np.asarray(p.FKJ(qv, pr)[1]), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
