"""Inverse dynamics (chapter section 3.2, Eq. 5-10) against Pinocchio's RNEA and CRBA on the model's URDF, with
external forces and moments, standing on the feet with load and assist, energy conservation, and bad input; the
recursive Newton–Euler fast path and its analytic derivatives (derivatives.py) against the Eq. (10) reference and
Pinocchio, values and every derivative block."""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from exo_motion_predictor.body import derivatives, dynamics, kinematics
from exo_motion_predictor.body.body_model import ASSIST_DOF, ASSIST_JOINTS, HumanModel, random_state
from exo_motion_predictor.body.dynamics import ExternalForce, ExternalMoment
from exo_motion_predictor.lift.tasks import assist_law
from pinocchio_reference import G, LOADED_SEGMENTS, N_STATES, PinRef, assert_torques_close, grips_local, random_motion


@pytest.mark.parametrize("method", dynamics.DYNAMICS)
def test_inverse_dynamics_matches_rnea_without_external_loads(model: HumanModel, ref: PinRef, method: str) -> None:
    rng = np.random.default_rng(1)
    fn = dynamics._free_function(model, (), (), method).map(N_STATES)
    states = [random_motion(model, rng) for _ in range(N_STATES)]
    q, qd, qdd = (np.column_stack([s[k] for s in states]) for k in range(3))
    empty = np.zeros((3, 0))
    batch = np.asarray(fn(q, qd, qdd, empty, empty, empty))
    for n, (qn, qdn, qddn) in enumerate(states):
        expected = ref.rnea(qn, qdn, qddn)
        assert_torques_close(batch[:, n], expected, f"state {n}")
    # the public numeric API gives the same numbers as the batched Function
    for n in range(3):
        assert np.array_equal(dynamics.inverse_dynamics(model, *states[n], method=method), batch[:, n])


def _random_loads(model, ref, rng, force_segments, moment_segments):
    forces, moments, pin_forces, pin_moments = [], [], [], []
    for seg in force_segments:
        local = model.segment(seg).com + rng.normal(scale=0.1, size=3)
        f = rng.normal(scale=150.0, size=3)
        forces.append(ExternalForce(str(seg), local, f))
        pin_forces.append((seg, ref.world_point(seg, local), f))
    for seg in moment_segments:
        m = rng.normal(scale=20.0, size=3)
        moments.append(ExternalMoment(str(seg), m))
        pin_moments.append((seg, m))
    return forces, moments, pin_forces, pin_moments


@pytest.mark.parametrize("method", dynamics.DYNAMICS)
def test_inverse_dynamics_matches_rnea_with_external_forces_and_moments(model: HumanModel, ref: PinRef,
                                                                         method: str) -> None:
    rng = np.random.default_rng(2)
    force_segments = LOADED_SEGMENTS + ("right_hand", "left_hindfoot")  # two forces on some segments
    moment_segments = ("right_hand", "left_hand", "right_hindfoot", "head", "pelvis", "pelvis")
    for n in range(N_STATES):
        q, qd, qdd = random_motion(model, rng)
        ref.fk(q)
        forces, moments, pin_forces, pin_moments = _random_loads(model, ref, rng, force_segments, moment_segments)
        ours = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces, moments=moments, method=method)
        expected = ref.rnea(q, qd, qdd, pin_forces, pin_moments)
        assert_torques_close(ours, expected, f"state {n}")
    for n in range(6):  # other combinations of loaded segments (each builds its own Function)
        q, qd, qdd = random_motion(model, rng)
        ref.fk(q)
        fsegs = rng.choice(LOADED_SEGMENTS, size=rng.integers(1, 4), replace=True)
        msegs = rng.choice(LOADED_SEGMENTS, size=rng.integers(0, 3), replace=True)
        forces, moments, pin_forces, pin_moments = _random_loads(model, ref, rng, fsegs, msegs)
        ours = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces, moments=moments, method=method)
        assert_torques_close(ours, ref.rnea(q, qd, qdd, pin_forces, pin_moments), f"combination {n}: {fsegs} {msegs}")


def test_external_force_sign_convention(model: HumanModel) -> None:
    """Eq. (10): a force the environment applies helps the joints, τ = τ_free − Jᵀf. An upward push on
    the pelvis COM of the hanging body with its own weight leaves the vertical global DOF unloaded."""
    z = np.zeros(model.ndof)
    free = dynamics.inverse_dynamics(model, z, z, z)
    assert math.isclose(free[2], model.total_mass * G, rel_tol=1e-12)
    pelvis = model.segment("pelvis")
    pushed = dynamics.inverse_dynamics(model, z, z, z, forces=[ExternalForce("pelvis", pelvis.com, [0, 0, model.total_mass * G])])
    assert abs(pushed[2]) < 1e-9
    yawed = dynamics.inverse_dynamics(model, z, z, z, moments=[ExternalMoment("head", [0, 0, 5.0])])
    assert math.isclose(yawed[model.dof_index("global_yaw")], free[model.dof_index("global_yaw")] - 5.0, abs_tol=1e-12)


def test_mass_matrix_spd_and_equal_to_crba(model: HumanModel, ref: PinRef) -> None:
    rng = np.random.default_rng(4)
    mm = dynamics.mass_matrix_function(model)
    free = dynamics._free_function(model, (), ())
    empty = np.zeros((3, 0))
    for n in range(N_STATES):
        q, qd, _ = random_motion(model, rng)
        m_ours, h = (np.asarray(v) for v in mm(q, qd))
        assert np.array_equal(m_ours, m_ours.T) or np.max(np.abs(m_ours - m_ours.T)) < 1e-12 * np.max(np.abs(m_ours))
        assert np.min(np.linalg.eigvalsh(m_ours)) > 0, f"state {n}: M not positive definite"
        np.linalg.cholesky(m_ours)
        m_pin = pin.crba(ref.pm, ref.pd, ref.to_pin(q))
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        m_pin = m_pin[np.ix_(ref.idx, ref.idx)]
        err = np.abs(m_ours - m_pin) / np.maximum(np.abs(m_pin), 1.0)
        assert np.max(err) < 1e-8, f"state {n}: M differs from crba by {np.max(err):.3g}"
        assert_torques_close(h.ravel(), ref.rnea(q, qd, np.zeros(model.ndof)), f"bias h, state {n}")
        qdd = rng.normal(size=model.ndof)
        tau = np.asarray(free(q, qd, qdd, empty, empty, empty)).ravel()
        assert np.allclose(tau, m_ours @ qdd + h.ravel(), rtol=1e-10, atol=1e-9)


DERIVATIVES = (*dynamics.DYNAMICS, "analytic")
"""CasADi's derivatives of either form's graph, and the analytic RNEA derivatives (derivatives.py, the fast path)."""


def _hanging_with_load(model: HumanModel, method: str) -> ca.Function:
    """(q, q̇, q̈, load mass) ↦ (τ, ∂τ/∂(q, q̇, q̈)) of the hanging body holding the load in its grips."""
    q, qd, qdd = (ca.SX.sym(n, model.ndof) for n in ("q", "qd", "qdd"))
    load = ca.SX.sym("load")
    fr = dynamics.frames_for(model, q, qd, qdd, "newton-euler" if method == "analytic" else method)
    if method == "lagrangian":
        tau = dynamics.lagrangian_torques(model, fr, dynamics.Loads(dynamics.load_forces(model, fr, load), [], []))
    else:
        motion = dynamics.spatial_motion(model, fr, qd, qdd)
        loads = dynamics.Loads(dynamics.load_forces(model, fr, load, motion), [], [])
        tau = dynamics.newton_euler_torques(model, fr, qd, qdd, loads)
    jac = (derivatives.hanging_jacobian(model, fr, qd, qdd, load, np.eye(model.ndof)) if method == "analytic"
           else ca.jacobian(tau, ca.vertcat(q, qd, qdd)))
    return ca.Function("dtau", [q, qd, qdd, load], [tau, jac])


@pytest.mark.parametrize("method", DERIVATIVES)
def test_torque_jacobian_matches_rnea_derivatives(model: HumanModel, ref: PinRef, method: str) -> None:
    """The exact derivatives by AD of either form and by the analytic RNEA derivatives equal Pinocchio's
    computeRNEADerivatives at N_STATES random states, without and with the load (in Pinocchio: point masses at
    the grips)."""
    grips = grips_local(model)
    loaded = pin.buildModelFromXML(model.to_urdf())
    loaded_data = loaded.createData()
    rng = np.random.default_rng(11)
    load = 24.0
    for seg, local in grips.items():
        i = model.segment_dof(seg)
        loaded.inertias[ref.jid[i]] += pin.Inertia(load / 2, ref.dh[i].act(local), np.zeros((3, 3)))
    states = [random_motion(model, rng) for _ in range(N_STATES)]
    q, qd, qdd = (np.column_stack([s[k] for s in states]) for k in range(3))
    fn = _hanging_with_load(model, method).map(N_STATES)
    for mass, pm, pd in ((0.0, ref.pm, ref.pd), (load, loaded, loaded_data)):
        tau_all, jac_all = (np.asarray(v) for v in fn(q, qd, qdd, mass))
        for n, x in enumerate(states):
            xp = [ref.to_pin(v) for v in x]
            assert_torques_close(tau_all[:, n], ref.from_pin(pin.rnea(pm, pd, *xp)), f"load {mass} kg, state {n}")
            dq, dv, da = (np.asarray(d) for d in pin.computeRNEADerivatives(pm, pd, *xp))
            da = np.triu(da) + np.triu(da, 1).T
            ours = jac_all[:, 3 * model.ndof * n:3 * model.ndof * (n + 1)]
            for b, (name, theirs) in enumerate(zip(("q", "q̇", "q̈"), (dq, dv, da))):
                theirs = theirs[np.ix_(ref.idx, ref.idx)]
                block = ours[:, b * model.ndof:(b + 1) * model.ndof]
                err = np.abs(block - theirs) / np.maximum(np.abs(theirs), 1.0)
                assert np.max(err) < 1e-8, f"load {mass} kg, state {n}: ∂τ/∂{name} differs by {np.max(err):.3g}"


STANDING = ("tau", "zmp", "grf_right", "grf_left", "weight_right", "free_moment", "ground_wrench")


def _spring_assist(model: HumanModel, q: ca.SX, law: ca.SX) -> ca.SX:
    """The four assist moments of ``tasks.assist_law`` at the posture q: constant parts, stiffnesses, neutrals."""
    return ca.vertcat(*assist_law([q[model.dof_index(ASSIST_DOF[j])] for j in ASSIST_JOINTS], *ca.vertsplit(law)))


@lru_cache(maxsize=None)
def _standing_jacobian(model: HumanModel, method: str) -> ca.Function:
    """(q, q̇, q̈, load, assist law) ↦ the outputs of STANDING (the ground wrench [moment about the origin; force]
    from the ZMP, the force and the free moment), each with its Jacobian w.r.t. (q, q̇, q̈); the assist by the
    spring law, so it moves with q."""
    q, qd, qdd = (ca.SX.sym(n, model.ndof) for n in ("q", "qd", "qdd"))
    load, law = ca.SX.sym("load"), ca.SX.sym("law", 6)
    fr = dynamics.frames_for(model, q, qd, qdd, method)
    tau, c = dynamics.standing_dynamics(model, fr, qd, qdd, load, _spring_assist(model, q, law), method)
    f, (x_zmp, y_zmp) = c.total_force, ca.vertsplit(c.zmp)
    wrench = ca.vertcat(y_zmp * f[2], -x_zmp * f[2], c.free_moment + x_zmp * f[1] - y_zmp * f[0], f)
    outs = [tau, c.zmp, c.force_right, c.force_left, c.weight_right, c.free_moment, wrench]
    x = ca.vertcat(q, qd, qdd)
    return ca.Function("standing_jac", [q, qd, qdd, load, law], outs + [ca.jacobian(o, x) for o in outs])


def _analytic_standing(model: HumanModel) -> ca.Function:
    """(q, q̇, q̈, load, assist law) ↦ (∂τ/∂(q, q̇, q̈), ground wrench, its Jacobian) of derivatives.py."""
    q, qd, qdd = (ca.SX.sym(n, model.ndof) for n in ("q", "qd", "qdd"))
    load, law = ca.SX.sym("load"), ca.SX.sym("law", 6)
    assist = _spring_assist(model, q, law)
    jac = derivatives.standing_jacobian(model, kinematics.recursion(model, q), qd, qdd, load, assist,
                                        ca.jacobian(assist, q), list(range(model.ndof)), np.eye(model.ndof))
    return ca.Function("analytic", [q, qd, qdd, load, law], [jac.d_tau, jac.ground_wrench, jac.d_ground_wrench])


def _standing_states(model: HumanModel, seed: int) -> tuple[np.ndarray, ...]:
    """N_STATES random (q, q̇, q̈, load, assist law) columns: loads 0-25 kg, constant assist ±30 N·m, stiffnesses
    ±50 N·m/rad, neutral angles ±0.5 rad."""
    rng = np.random.default_rng(seed)
    n = model.ndof
    q = np.column_stack([0.2 * random_state(model, rng) for _ in range(N_STATES)])
    qd, qdd = rng.uniform(-1.0, 1.0, (n, N_STATES)), rng.uniform(-3.0, 3.0, (n, N_STATES))
    law = np.vstack([rng.uniform(-30.0, 30.0, (2, N_STATES)), rng.uniform(-50.0, 50.0, (2, N_STATES)),
                     rng.uniform(-0.5, 0.5, (2, N_STATES))])
    return q, qd, qdd, rng.uniform(0.0, 25.0, N_STATES), law


def _assert_blocks_close(ours: np.ndarray, ref: np.ndarray, name: str) -> None:
    """Every block (∂/∂q, ∂/∂q̇, ∂/∂q̈) of N_STATES Jacobians side by side equal to 1e-8 relative, none vanishing."""
    n = ours.shape[1] // (3 * N_STATES)
    jo, jr = (j.reshape(j.shape[0], N_STATES, 3, n) for j in (ours, ref))
    for b, block in enumerate(("q", "q̇", "q̈")):
        assert np.max(np.abs(jr[:, :, b])) > 0.1, f"∂{name}/∂{block} should not vanish"
        err = np.abs(jo[:, :, b] - jr[:, :, b]) / np.maximum(np.abs(jr[:, :, b]), 1.0)
        assert np.max(err) < 1e-8, f"∂{name}/∂{block} differs by {np.max(err):.3g}"


def test_newton_euler_equals_the_lagrangian_reference_standing_with_load_and_exo(model: HumanModel) -> None:
    """Standing on the feet with the load and exo moment pairs (spring law), at N_STATES random states: every
    output of the fast path (torques, ZMP, both feet's ground reaction, the split, the free moment, the ground
    wrench) and every block of its Jacobian (∂/∂q, ∂/∂q̇, ∂/∂q̈) equal those of Eq. (10) to 1e-8 relative."""
    states = _standing_states(model, 21)
    fast, ref = ([np.asarray(v) for v in _standing_jacobian(model, m).map(N_STATES)(*states)]
                 for m in dynamics.DYNAMICS)
    k_out = len(STANDING)
    for k, name in enumerate(STANDING):
        err = np.abs(fast[k] - ref[k]) / np.maximum(np.abs(ref[k]), 1.0)
        assert np.max(err) < 1e-8, f"{name} differs by {np.max(err):.3g}"
        _assert_blocks_close(fast[k_out + k], ref[k_out + k], name)
    assert np.max(np.abs(fast[0][:6])) < 1e-8  # the ground reaction leaves no residual at the global DOF


def test_analytic_derivatives_equal_the_lagrangian_reference_standing_with_load_and_exo(model: HumanModel) -> None:
    """The analytic RNEA derivatives of the standing dynamics (derivatives.standing_jacobian, through the feet's
    split of the ground reaction and the spring assist's dependence on q) at N_STATES random states: ∂τ and the
    ground wrench with its Jacobian equal CasADi's derivatives of Eq. (10), every block to 1e-8 relative."""
    states = _standing_states(model, 23)
    d_tau, wrench, d_wrench = (np.asarray(v) for v in _analytic_standing(model).map(N_STATES)(*states))
    ref = [np.asarray(v) for v in _standing_jacobian(model, "lagrangian").map(N_STATES)(*states)]
    k_tau, k_wrench = len(STANDING), len(STANDING) - 1
    err = np.abs(wrench - ref[k_wrench]) / np.maximum(np.abs(ref[k_wrench]), 1.0)
    assert np.max(err) < 1e-8, f"the ground wrench differs by {np.max(err):.3g}"
    _assert_blocks_close(d_tau[6:], ref[k_tau][6:], "τ")  # the body DOF; the global DOF's residual is 0
    _assert_blocks_close(d_wrench, ref[k_tau + k_wrench], "ground wrench")
    assert np.max(np.abs(d_tau[:6])) < 1e-8 * np.max(np.abs(d_tau))


def test_newton_euler_standing_matches_pinocchio(model: HumanModel, ref: PinRef) -> None:
    """At N_STATES random standing states with load and exo: Pinocchio's RNEA, given the load as (m/2)(g − a) at
    the grips with Pinocchio's own grip accelerations, the exo pairs and the fast path's foot forces, equals the
    fast path's torques and needs nothing of the six global DOF (so the ground wrench is Pinocchio's too)."""
    rng = np.random.default_rng(22)
    n = model.ndof
    q = np.column_stack([0.2 * random_state(model, rng) for _ in range(N_STATES)])
    qd, qdd = rng.uniform(-1.0, 1.0, (n, N_STATES)), rng.uniform(-3.0, 3.0, (n, N_STATES))
    load, assist = rng.uniform(0.0, 25.0, N_STATES), rng.uniform(-30.0, 30.0, (4, N_STATES))
    out = [np.asarray(v) for v in dynamics.standing_function(model).map(N_STATES)(q, qd, qdd, load, assist)]
    tau, zmp, grf_r, grf_l, w, free = out
    grips = grips_local(model)
    for k in range(N_STATES):
        args = (q[:, k], qd[:, k], qdd[:, k])
        ref.fk(q[:, k])
        forces = [(seg, ref.world_point(seg, local),
                   0.5 * load[k] * (model.gravity - ref.point_acceleration(seg, local, *args)))
                  for seg, local in grips.items()]
        moments = []
        for seg, grf, share in (("right_hindfoot", grf_r[:, k], w[0, k]), ("left_hindfoot", grf_l[:, k], 1 - w[0, k])):
            ref.fk(q[:, k])
            y = ref.dh_frame(model.segment_dof(seg))[1, 3]
            forces.append((seg, np.array([zmp[0, k], y, 0.0]), grf))
            moments.append((seg, np.array([0.0, 0.0, share * free[0, k]])))
        for j, name in enumerate(dynamics.ASSIST_JOINTS):
            prox, dist, sign = dynamics._ASSIST_SEGMENTS[name]
            m = np.array([0.0, sign * assist[j, k], 0.0])
            moments += [(dist, m), (prox, -m)]
        expected = ref.rnea(*args, forces, moments)
        assert_torques_close(tau[:, k], expected, f"state {k}")
        assert np.max(np.abs(expected[:6])) < 1e-8, f"state {k}: global residual {expected[:6]}"


def test_mass_matrix_positive_definite_at_zero_posture(model: HumanModel) -> None:
    """Lower and upper neck rotation are coaxial at q = 0: M(0) is regular only because the neck link
    between them has inertia about that axis (with a massless neck M(0) had a null vector)."""
    m0 = np.asarray(dynamics.mass_matrix_function(model)(np.zeros(model.ndof), np.zeros(model.ndof))[0])
    assert np.min(np.linalg.eigvalsh(m0)) > 1e-9 * np.max(np.abs(m0))
    assert model.segment("neck").mass > 0


def test_kinetic_and_potential_energy(model: HumanModel) -> None:
    rng = np.random.default_rng(5)
    energy = dynamics.energy_function(model)
    mm = dynamics.mass_matrix_function(model)
    for _ in range(20):
        q, qd, _ = random_motion(model, rng)
        k, v = (float(x) for x in energy(q, qd))
        m_mat = np.asarray(mm(q, qd)[0])
        assert math.isclose(k, 0.5 * qd @ m_mat @ qd, rel_tol=1e-10)
        com = kinematics.forward_kinematics(model, q).com
        assert math.isclose(v, model.total_mass * G * com[2], rel_tol=1e-10)
    assert float(energy(np.zeros(model.ndof), np.zeros(model.ndof))[0]) == 0.0


def test_energy_balance_of_a_simulated_motion(model: HumanModel) -> None:
    """Forward dynamics q̈ = M⁻¹(τ − h): Δ(K + V) = ∫ q̇·τ dt, K and V from Eq. (8)-(9), M and h from Eq. (10).

    The applied torque is a smooth tracking torque τ = h + M(q̈_ref + Kp(q_ref − q) + Kd(q̇_ref − q̇)) about a
    sinusoidal reference: the open-loop body is a chain of light passive pendula (hands, toes, neck; the
    shoulder near gimbal lock) whose M is badly conditioned (condition number ~1e7), so an open-loop
    torque profile that moves the big joints spins the light links. The identity holds for any τ.
    """
    rng = np.random.default_rng(6)
    mm = dynamics.mass_matrix_function(model)
    energy = dynamics.energy_function(model)
    n = model.ndof
    q0 = random_state(model, rng, margin=0.25)
    amp = rng.uniform(0.05, 0.25, n) * rng.choice([-1.0, 1.0], n)
    amp[:3] *= 0.3  # m for the prismatic global DOF
    omega = rng.uniform(4.0, 12.0, n)
    phase = rng.uniform(0, 2 * np.pi, n)
    kp, kd = 400.0, 40.0

    def reference(t: float):
        s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
        return q0 + amp * (s - np.sin(phase)), amp * omega * c, -amp * omega ** 2 * s

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:n], y[n:2 * n]
        m_mat, h = (np.asarray(v) for v in mm(q, qd))
        h = h.ravel()
        q_ref, qd_ref, qdd_ref = reference(t)
        tau = h + m_mat @ (qdd_ref + kp * (q_ref - q) + kd * (qd_ref - qd))
        qdd = np.linalg.solve(m_mat, tau - h)
        return np.concatenate([qd, qdd, [qd @ tau]])

    t_end = 0.3
    _, qd0, _ = reference(0.0)
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([q0, qd0, [0.0]]), method="RK45", rtol=1e-10, atol=1e-10)
    assert sol.success, sol.message
    q1, qd1, work = sol.y[:n, -1], sol.y[n:2 * n, -1], sol.y[-1, -1]
    k0, v0 = (float(x) for x in energy(q0, qd0))
    k1, v1 = (float(x) for x in energy(q1, qd1))
    scale = max(abs(work), abs(k1 - k0), abs(v1 - v0))
    assert scale > 10.0, "the motion should exchange a noticeable amount of energy"
    assert abs((k1 + v1) - (k0 + v0) - work) <= 1e-6 * scale, (
        f"ΔK={k1 - k0:.9g} ΔV={v1 - v0:.9g} work={work:.9g}")
    assert np.max(np.abs(q1 - reference(t_end)[0])) < 1e-6  # it followed the reference
    assert np.max(np.abs(q1 - q0)) > 0.05  # and actually moved


def _standing_cross_check(model, ref, grip_acc, q, qd, qdd, load, assist):
    """Rebuild the standing torques from the StandingResult's ground reaction with the hanging model
    (our inverse_dynamics) and with Pinocchio's RNEA; both must equal the standing torques."""
    res = dynamics.standing_inverse_dynamics(model, q, qd, qdd, load, assist)
    pose = kinematics.forward_kinematics(model, q)
    g = model.gravity
    grips = grips_local(model)
    acc = [np.asarray(a).ravel() for a in grip_acc(q, qd, qdd)]
    # the grip accelerations agree with Pinocchio's classical point accelerations
    for seg, a in zip(("right_hand", "left_hand"), acc):
        assert np.allclose(a, ref.point_acceleration(seg, grips[seg], q, qd, qdd), rtol=1e-9, atol=1e-9)
    forces, pin_forces = [], []
    for (seg, local), a, p in zip(grips.items(), acc, (pose.right_grip, pose.left_grip)):
        f = 0.5 * load * (g - a)
        forces.append(ExternalForce(seg, local, f))
        pin_forces.append((seg, p, f))
    moments, pin_moments = [], []
    for seg, frame, grf, share in (("right_hindfoot", pose.right_foot, res.grf_right, res.weight_right),
                                   ("left_hindfoot", pose.left_foot, res.grf_left, 1 - res.weight_right)):
        cop = np.array([res.zmp[0], frame[1, 3], 0.0])
        local = frame[:3, :3].T @ (cop - frame[:3, 3])
        forces.append(ExternalForce(seg, local, grf))
        pin_forces.append((seg, cop, grf))
        m = np.array([0.0, 0.0, share * res.free_moment])
        moments.append(ExternalMoment(seg, m))
        pin_moments.append((seg, m))
    for k, name in enumerate(dynamics.ASSIST_JOINTS):  # exo pair: +G on the distal segment, −G on the proximal
        prox, dist, sign = dynamics._ASSIST_SEGMENTS[name]
        m = np.array([0.0, sign * assist[k], 0.0])
        for seg, mm in ((dist, m), (prox, -m)):
            moments.append(ExternalMoment(seg, mm))
            pin_moments.append((seg, mm))
    hanging = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces, moments=moments)
    assert_torques_close(res.tau, hanging, "standing vs hanging with the ground reaction", rtol=1e-9)
    assert_torques_close(res.tau, ref.rnea(q, qd, qdd, pin_forces, pin_moments), "standing vs Pinocchio")
    return res, forces, moments


def test_standing_squat_knee_torque_sanity(model: HumanModel) -> None:
    """In a squat the ground reaction loads the knees in extension; hanging from the pelvis it does not."""
    q = np.zeros(model.ndof)
    for side in ("right_", "left_"):
        q[model.dof_index(side + "hip_flexion")] = math.radians(70)
        q[model.dof_index(side + "knee_flexion")] = math.radians(100)
        q[model.dof_index(side + "ankle_dorsiflexion")] = math.radians(15)
    q[model.dof_index("global_pitch")] = -math.radians(15)
    z = np.zeros(model.ndof)
    stand = dynamics.standing_inverse_dynamics(model, q, z, z, 15.0)
    hang = dynamics.inverse_dynamics(model, q, z, z)
    for side in ("right_", "left_"):
        k = model.dof_index(side + "knee_flexion")
        assert abs(stand.tau[k] - hang[k]) > 50.0, (stand.tau[k], hang[k])
    assert np.all(np.abs(stand.tau[:6]) < 1e-9)


def test_static_standing_with_load(model: HumanModel, ref: PinRef, grip_accel_function) -> None:
    z = np.zeros(model.ndof)
    load = 15.0
    res = dynamics.standing_inverse_dynamics(model, z, z, z, load)
    weight = (model.total_mass + load) * G
    total = res.grf_right + res.grf_left
    assert math.isclose(total[2], weight, rel_tol=1e-12)
    assert np.all(np.abs(total[:2]) < 1e-9)
    pose = kinematics.forward_kinematics(model, z)
    com = (model.total_mass * pose.com + load * 0.5 * (pose.right_grip + pose.left_grip)) / (model.total_mass + load)
    assert np.allclose(res.zmp, com[:2], atol=1e-12)
    assert np.all(np.abs(res.tau[:6]) < 1e-9), res.tau[:6]
    assert math.isclose(res.weight_right, 0.5, abs_tol=1e-12)  # symmetric posture
    assert abs(res.free_moment) < 1e-9
    hanging = dynamics.inverse_dynamics(model, z, z, z)
    assert math.isclose(hanging[2], model.total_mass * G, rel_tol=1e-12)  # hanging: all weight on global z
    _standing_cross_check(model, ref, grip_accel_function, z, z, z, load, np.zeros(4))


def test_standing_dynamic_random_states(model: HumanModel, ref: PinRef, grip_accel_function) -> None:
    rng = np.random.default_rng(8)
    knees = [model.dof_index("right_knee_flexion"), model.dof_index("left_knee_flexion")]
    for n in range(40):
        # near the zero posture (feet near the ground): q within the limits, shrunk towards 0
        q = 0.2 * random_state(model, rng)
        qd = rng.uniform(-1.0, 1.0, model.ndof)
        qdd = rng.uniform(-3.0, 3.0, model.ndof)
        load = float(rng.uniform(0.0, 25.0))
        assist = rng.uniform(-30.0, 30.0, 4)
        res, forces, moments = _standing_cross_check(model, ref, grip_accel_function, q, qd, qdd, load, assist)
        assert np.all(np.abs(res.tau[:6]) < 1e-9), f"state {n}: global residual {res.tau[:6]}"
        # ground wrench = what the hanging body asks of the global DOF (force part)
        hanging_loaded = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces[:2], moments=moments[2:])
        total = res.grf_right + res.grf_left
        assert np.allclose(total, hanging_loaded[:3], rtol=1e-10, atol=1e-9)
        assert total[2] > 0
        # standing knee torque = hanging knee torque minus the contact forces' contribution
        feet_only = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces[2:], moments=moments[:2])
        free_only = dynamics.inverse_dynamics(model, q, qd, qdd)
        hanging_all = dynamics.inverse_dynamics(model, q, qd, qdd, forces=forces[:2], moments=moments[2:])
        contact_part = feet_only - free_only
        for k in knees:
            assert math.isclose(res.tau[k], hanging_all[k] + contact_part[k], rel_tol=1e-9, abs_tol=1e-9)
        legs = [i for i, nm in enumerate(model.dof_names) if any(j in nm for j in ("_hip_", "_knee_", "_ankle_"))]
        assert len(legs) == 12
        assert np.max(np.abs(res.tau[legs] - hanging_all[legs])) > 20.0  # standing differs from hanging (sanity)
        assert np.allclose(res.grf_right, res.weight_right * total) and np.allclose(res.grf_left, (1 - res.weight_right) * total)


def test_static_zmp_is_the_combined_com(model: HumanModel) -> None:
    """Static posture: the ZMP is the ground projection of the centre of mass of body + load."""
    rng = np.random.default_rng(9)
    z = np.zeros(model.ndof)
    for _ in range(10):
        q = 0.3 * random_state(model, rng)
        load = float(rng.uniform(0.0, 30.0))
        res = dynamics.standing_inverse_dynamics(model, q, z, z, load)
        pose = kinematics.forward_kinematics(model, q)
        com = (model.total_mass * pose.com + load * 0.5 * (pose.right_grip + pose.left_grip)) / (model.total_mass + load)
        assert np.allclose(res.zmp, com[:2], atol=1e-12)
        assert np.allclose(res.grf_right + res.grf_left, [0, 0, (model.total_mass + load) * G], rtol=1e-12, atol=1e-9)
        assert np.all(np.abs(res.tau[:6]) < 1e-9)


def test_bad_state_input(model: HumanModel) -> None:
    z = np.zeros(model.ndof)
    with pytest.raises(ValueError, match=r"\bq\b"):
        dynamics.inverse_dynamics(model, np.zeros(54), z, z)
    with pytest.raises(ValueError, match=r"\bqd\b"):
        dynamics.inverse_dynamics(model, z, np.zeros(56), z)
    with pytest.raises(ValueError, match=r"\bqdd\b"):
        dynamics.inverse_dynamics(model, z, z, np.zeros((55, 1)))
    bad = z.copy()
    bad[7] = np.nan
    with pytest.raises(ValueError, match=r"\bq\b.*finite"):
        dynamics.inverse_dynamics(model, bad, z, z)
    bad[7] = np.inf
    with pytest.raises(ValueError, match=r"\bqd\b.*finite"):
        dynamics.inverse_dynamics(model, z, bad, z)
    with pytest.raises(ValueError, match=r"\bqdd\b.*finite"):
        dynamics.standing_inverse_dynamics(model, z, z, -bad)
    with pytest.raises(ValueError, match=r"\bq\b"):
        kinematics.forward_kinematics(model, np.zeros(3))
    with pytest.raises(ValueError, match=r"\bq\b.*finite"):
        kinematics.forward_kinematics(model, bad)
    with pytest.raises(ValueError, match="load_mass"):
        dynamics.standing_inverse_dynamics(model, z, z, z, -1.0)
    with pytest.raises(ValueError, match="load_mass"):
        dynamics.standing_inverse_dynamics(model, z, z, z, float("nan"))
    with pytest.raises(ValueError, match="assist"):
        dynamics.standing_inverse_dynamics(model, z, z, z, 0.0, (1.0, 2.0))
    with pytest.raises(ValueError, match="assist"):
        dynamics.standing_inverse_dynamics(model, z, z, z, 0.0, (1.0, 2.0, np.inf, 0.0))
    with pytest.raises(ValueError, match="dynamics must be one of"):
        dynamics.standing_inverse_dynamics(model, z, z, z, 0.0, method="euler")
    with pytest.raises(ValueError, match="dynamics must be one of"):
        dynamics.inverse_dynamics(model, z, z, z, method="rnea")
    q = ca.SX.sym("q", model.ndof)
    with pytest.raises(ValueError, match="Lagrangian form needs"):  # positions-only frames lack B, C
        dynamics.standing_dynamics(model, kinematics.recursion(model, q), q, q, ca.SX(0), ca.SX.zeros(4), "lagrangian")


def test_bad_load_input(model: HumanModel) -> None:
    z = np.zeros(model.ndof)
    with pytest.raises(ValueError, match="segment.*'right_paw'"):
        dynamics.inverse_dynamics(model, z, z, z, forces=[ExternalForce("right_paw", (0, 0, 0), (0, 0, 1))])
    with pytest.raises(ValueError, match="segment.*'tail'"):
        dynamics.inverse_dynamics(model, z, z, z, moments=[ExternalMoment("tail", (0, 0, 1))])
    with pytest.raises(ValueError, match="force point"):
        dynamics.inverse_dynamics(model, z, z, z, forces=[ExternalForce("head", (0, 0), (0, 0, 1))])
    with pytest.raises(ValueError, match="force"):
        dynamics.inverse_dynamics(model, z, z, z, forces=[ExternalForce("head", (0, 0, 0), (0, np.nan, 1))])
    with pytest.raises(ValueError, match="moment"):
        dynamics.inverse_dynamics(model, z, z, z, moments=[ExternalMoment("head", (0, 0, 1, 0))])
    with pytest.raises(ValueError, match="segment.*'knee'"):
        model.segment("knee")
    with pytest.raises(ValueError, match="segment.*'knee'"):
        model.segment_dof("knee")
    with pytest.raises(ValueError, match="DOF name.*'right_knee'"):
        model.dof_index("right_knee")
    assert model.dof_index("right_knee_flexion") == model.dof_names.index("right_knee_flexion")
