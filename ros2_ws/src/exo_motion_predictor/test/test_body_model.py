"""The body model (chapter section 2.2): URDF export (loaded by Pinocchio), segment masses, COM, scaling to a
subject, DOF structure, subject validation and the `exo-predict model` command."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from exo_motion_predictor import cli
from exo_motion_predictor.body import dynamics, kinematics
from exo_motion_predictor.body.body_model import HumanModel, random_state
from pinocchio_reference import PinRef, assert_torques_close, random_motion, read_data


def test_urdf_loads_in_pinocchio(model: HumanModel, ref: PinRef, tmp_path) -> None:
    path = tmp_path / "h.urdf"
    path.write_text(model.to_urdf(), encoding="utf-8")
    pm = pin.buildModelFromUrdf(str(path))
    assert pm.nq == pm.nv == model.ndof == 55
    assert sorted(pm.names[1:]) == sorted(model.dof_names)
    assert sorted(ref.idx.tolist()) == list(range(55))
    assert math.isclose(sum(pm.inertias[j].mass for j in range(pm.njoints)), model.total_mass, rel_tol=1e-12)
    lo, hi = model.limits()
    assert np.allclose(ref.from_pin(pm.lowerPositionLimit), lo) and np.allclose(ref.from_pin(pm.upperPositionLimit), hi)
    assert np.allclose(pm.gravity.linear, model.gravity)


def test_urdf_visuals_follow_the_body_in_pinocchio(model: HumanModel, ref: PinRef) -> None:
    """The URDF's visuals, placed by Pinocchio at a random posture: every surface sphere where the model's
    own frames put it, a sphere for each segment without surface spheres, and bones that join a link's
    origin to a child joint's origin."""
    urdf = model.to_urdf()
    gm = pin.buildGeomFromUrdfString(ref.pm, urdf, pin.GeometryType.VISUAL)
    gd = gm.createData()
    q = random_state(model, np.random.default_rng(7), 0.05)
    ref.fk(q)
    pin.updateGeometryPlacements(ref.pm, ref.pd, gm, gd)
    spheres, bones = [], []
    for g, placement in zip(gm.geometryObjects, gd.oMg):
        kind = type(g.geometry).__name__
        (spheres if kind == "Sphere" else bones).append((g, placement))
        assert kind in ("Sphere", "Cylinder")
    surface = model.surface()
    with_surface = {s.dof for s in surface}
    assert len(spheres) == len(surface) + sum(s.dof not in with_surface for s in model.segments)
    placed = [(p.translation, g.geometry.radius) for g, p in spheres]
    for s in surface:
        a = ref.dh_frame(s.dof)
        want = a[:3, :3] @ s.centre + a[:3, 3]
        assert any(np.allclose(c, want, atol=1e-9) and math.isclose(r, s.radius, rel_tol=1e-9) for c, r in placed), s.name
    origins = [ref.pd.oMi[j].translation for j in ref.jid]
    assert bones
    for g, p in bones:
        half = g.geometry.halfLength * p.rotation[:, 2]
        ends = (p.translation - half, p.translation + half)
        parent = next(i for i, j in enumerate(ref.jid) if j == g.parentJoint)
        children = [origins[c.index] for c in model.dofs if c.parent == parent]
        assert np.allclose(ends[0], origins[parent], atol=1e-9)
        assert any(np.allclose(ends[1], c, atol=1e-9) for c in children), g.name


def _capsule_surface(capsule, n_axis: int = 81, n_around: int = 24) -> np.ndarray:
    """Points on a tapered capsule's side (its cone between the two end circles), in its DOF frame."""
    axis = capsule.end - capsule.start
    u = axis / np.linalg.norm(axis)
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    f = np.linspace(0.0, 1.0, n_axis)[:, None, None]
    a = np.linspace(0.0, 2 * math.pi, n_around, endpoint=False)[None, :, None]
    radius = capsule.r_start * (1 - f) + capsule.r_end * f
    return (capsule.start + f * axis + radius * (np.cos(a) * e1 + np.sin(a) * e2)).reshape(-1, 3)


@pytest.mark.parametrize("stature,mass", [(1.755, 78.0), (1.60, 55.0), (1.90, 100.0)])
def test_the_spheres_cover_the_capsules_to_2_mm(stature: float, mass: float) -> None:
    """Every point of every capsule's surface lies within its max_gap (2 mm at the reference stature, scaled by
    stature: 1.8 mm at 1.60 m, 2.2 mm at 1.90 m) of the capsule's spheres, which lie within the capsule but where
    it tapers: a box outside the spheres enters the capsule by at most max_gap (with 7 spheres on a thigh it
    entered by 1 cm)."""
    from exo_motion_predictor.body.body_model import subject_model

    for capsule in subject_model(stature, mass).capsules():
        spheres = capsule.spheres()
        centres = np.array([s.centre for s in spheres])
        radii = np.array([s.radius for s in spheres])
        points = _capsule_surface(capsule)
        depth = (np.linalg.norm(points[:, None, :] - centres[None], axis=2) - radii[None]).min(axis=1)
        assert capsule.max_gap == pytest.approx(0.002 * stature / 1.755, rel=1e-12)
        assert depth.max() <= capsule.max_gap, (capsule.name, depth.max())
        # the spheres' envelope lies outside the cone by r·(1 − cos α) where the radius tapers at angle α: < 0.5 mm
        assert depth.min() >= -0.5e-3, (capsule.name, depth.min())


def test_total_mass_from_segment_data(model: HumanModel) -> None:
    rows = read_data("segments.csv")
    bilateral = {"clavicle", "upper_arm", "forearm", "hand", "thigh", "shank", "hindfoot", "toes"}
    # each de Leva row counted once (split rows share the row), bilateral rows twice
    deleva = {r["deleva"]: float(r["mass_frac"]) * (2 if r["segment"] in bilateral else 1)
              for r in rows if r["part"] != "none"}
    assert math.isclose(sum(deleva.values()), 1.0, abs_tol=1e-9)
    assert math.isclose(model.total_mass, 78.0, rel_tol=1e-12)
    assert math.isclose(model.total_mass, sum(s.mass for s in model.segments), rel_tol=1e-15)
    frac = {r["segment"]: float(r["mass_frac"]) for r in rows}
    assert math.isclose(model.segment("pelvis").mass, frac["pelvis"] * 78.0, rel_tol=1e-12)
    assert math.isclose(model.segment("lumbar").mass + model.segment("lower_thorax").mass, frac["lumbar"] * 78.0, rel_tol=1e-12)
    for side in ("right_", "left_"):
        assert math.isclose(model.segment(side + "thigh").mass, frac["thigh"] * 78.0, rel_tol=1e-12)
        foot = model.segment(side + "hindfoot").mass + model.segment(side + "toes").mass
        assert math.isclose(foot, frac["hindfoot"] * 78.0, rel_tol=1e-12)
    expected = set()
    for r in rows:
        names = {"right_" + r["segment"], "left_" + r["segment"]} if r["segment"] in bilateral else {r["segment"]}
        expected |= names if r["part"] != "none" else set()
    assert {s.name for s in model.segments} == expected
    assert set(model.massless_segments) == {"right_clavicle", "left_clavicle"}
    for s in model.segments:
        assert s.mass > 0 and np.all(np.linalg.eigvalsh(s.inertia) > 0), s.name
        assert np.allclose(s.inertia, s.inertia.T)
        j = s.pseudo_inertia()
        assert np.all(np.linalg.eigvalsh(j) > -1e-15), f"{s.name}: pseudo-inertia not PSD"


def test_com_zero_posture(model: HumanModel) -> None:
    pose = kinematics.forward_kinematics(model, np.zeros(model.ndof))
    expected = model.com_zero_posture()
    assert np.allclose(pose.com, expected, atol=1e-12)
    assert abs(expected[1]) < 1e-12  # left-right symmetric
    assert 0.5 * model.stature < expected[2] < 0.6 * model.stature
    segment_com = sum(s.mass * c for s, c in zip(model.segments, pose.segment_coms)) / model.total_mass
    assert np.allclose(segment_com, expected, atol=1e-12)


@pytest.mark.parametrize("stature,mass", [(1.9, 95.0), (1.6, 55.0)])
def test_scaled_model(model: HumanModel, stature: float, mass: float) -> None:
    scaled = HumanModel.from_subject(stature, mass)
    r, mr = stature / model.stature, mass / model.total_mass
    assert math.isclose(scaled.total_mass, mass, rel_tol=1e-12)
    assert math.isclose(scaled.landmarks["VERT"][2], stature, rel_tol=1e-12)  # vertex height = stature
    for k, v in model.landmarks.items():
        assert np.allclose(scaled.landmarks[k], r * v, atol=1e-12), k
    for a, b in zip(model.dofs, scaled.dofs):
        assert a.name == b.name and a.prismatic == b.prismatic
        assert math.isclose(b.d, r * a.d, abs_tol=1e-12) and math.isclose(b.a, r * a.a, abs_tol=1e-12)
        assert math.isclose(b.theta0, a.theta0, abs_tol=1e-12) and math.isclose(b.alpha, a.alpha, abs_tol=1e-12)
        assert np.allclose(b.pre[:3, :3], a.pre[:3, :3]) and np.allclose(b.pre[:3, 3], r * a.pre[:3, 3])
    for a, b in zip(model.segments, scaled.segments):
        assert math.isclose(b.mass, mr * a.mass, rel_tol=1e-12)
        assert np.allclose(b.com, r * a.com, atol=1e-12)
        assert np.allclose(b.inertia, mr * r ** 2 * a.inertia, rtol=1e-10, atol=1e-15)
    lo, hi = model.torque_limits()
    lo2, hi2 = scaled.torque_limits()
    body = model.body_dofs
    assert np.allclose(hi2[body], hi[body] * mr * r) and np.allclose(lo2[body], lo[body] * mr * r)
    assert np.allclose(scaled.com_zero_posture(), r * model.com_zero_posture())
    assert np.array_equal(scaled.limits()[0], model.limits()[0])


def test_scaled_model_matches_pinocchio(tmp_path) -> None:
    scaled = HumanModel.from_subject(1.9, 95.0)
    ref = PinRef(scaled, scaled.to_urdf())
    rng = np.random.default_rng(7)
    for n in range(20):
        q, qd, qdd = random_motion(scaled, rng)
        assert_torques_close(dynamics.inverse_dynamics(scaled, q, qd, qdd), ref.rnea(q, qd, qdd), f"scaled state {n}")


@pytest.mark.parametrize("kwargs,name", [
    ({"stature": 0.0, "mass": 78.0}, "stature"), ({"stature": -1.7, "mass": 78.0}, "stature"),
    ({"stature": float("nan"), "mass": 78.0}, "stature"), ({"stature": float("inf"), "mass": 78.0}, "stature"),
    ({"stature": 1.75, "mass": 0.0}, "mass"), ({"stature": 1.75, "mass": -70.0}, "mass"),
    ({"stature": 1.75, "mass": float("nan")}, "mass"), ({"stature": 3.0, "mass": 78.0}, "stature"),
    ({"stature": 1.75, "mass": 500.0}, "mass"),
])
def test_bad_subject(kwargs, name) -> None:
    with pytest.raises(ValueError, match=name):
        HumanModel.from_subject(**kwargs)
    with pytest.raises(ValueError, match=name):
        HumanModel(**kwargs)


def test_dof_structure(model: HumanModel) -> None:
    names = model.dof_names
    assert model.ndof == len(names) == 55 and len(set(names)) == 55
    assert len(model.body_dofs) == 49
    assert [n for n in names if n.startswith("global_")] == names[:6]
    spine = ("lumbar_", "thoracolumbar_", "thoracic_", "upper_thoracic_")
    arm = ("clavicle_", "shoulder_", "elbow_", "wrist_")
    leg = ("hip_", "knee_", "ankle_", "toe_")

    def count(prefixes):
        return sum(n.startswith(prefixes) for n in names)

    assert count(spine) == 12
    assert count(("lower_neck_", "upper_neck_")) == 5
    for side in ("right_", "left_"):
        assert count(tuple(side + p for p in arm)) == 9
        assert count(tuple(side + p for p in leg)) == 7
    # the tree: arms and head hang from the top of the spine, the legs from the pelvis
    top = model.dof_index("upper_thoracic_rotation")
    pelvis = model.segment_dof("pelvis")
    assert model.dofs[model.dof_index("right_clavicle_elevation")].parent == top
    assert model.dofs[model.dof_index("left_clavicle_elevation")].parent == top
    assert model.dofs[model.dof_index("lower_neck_flexion")].parent == top
    assert model.dofs[model.dof_index("right_hip_flexion")].parent == pelvis
    assert model.dofs[model.dof_index("left_hip_flexion")].parent == pelvis
    assert model.ancestors(model.segment_dof("right_hand"))[:6] == list(range(6))
    assert len(model.ancestors(model.segment_dof("right_hand"))) == 6 + 12 + 9
    assert len(model.ancestors(model.segment_dof("head"))) == 6 + 12 + 5
    assert len(model.ancestors(model.segment_dof("left_toes"))) == 6 + 7
    assert [d.prismatic for d in model.dofs[:6]] == [True] * 3 + [False] * 3
    assert not any(d.prismatic for d in model.dofs[6:])
    for d in model.dofs:
        assert d.parent < d.index
        assert d.dh_fixed().shape == (4, 4)
    lo, hi = model.limits()
    assert lo.shape == hi.shape == (55,) and np.all(lo < hi)
    assert np.all(lo <= 0) and np.all(hi >= 0)  # the zero posture is admissible
    tlo, thi = model.torque_limits()
    body = model.body_dofs
    assert np.all(np.isfinite(tlo[body])) and np.all(np.isfinite(thi[body]))
    assert np.all(tlo[body] < 0) and np.all(thi[body] > 0)
    assert np.all(np.isinf(tlo[:6])) and np.all(np.isinf(thi[:6]))


def test_random_state_respects_limits_and_margin(model: HumanModel) -> None:
    rng = np.random.default_rng(10)
    lo, hi = model.limits()
    span = hi - lo
    for _ in range(100):
        q = random_state(model, rng, margin=0.1)
        assert np.all(q >= lo + 0.1 * span - 1e-15) and np.all(q <= hi - 0.1 * span + 1e-15)


def test_cli_model_writes_urdf(tmp_path, capsys) -> None:
    path = tmp_path / "h.urdf"
    assert cli.main(["model", "--urdf", str(path)]) == 0
    out = capsys.readouterr().out
    pm = pin.buildModelFromUrdf(str(path))
    assert pm.nq == 55
    assert "DOF: 55" in out
    assert f"segments: {len(HumanModel().segments)}" in out
    assert "78.00 kg" in out


def test_cli_model_prints_only_the_urdf_with_dash(capsys) -> None:
    assert cli.main(["model", "--urdf", "-", "--stature", "1.9"]) == 0
    assert capsys.readouterr().out == HumanModel(stature=1.9).to_urdf()


def test_cli_scaled_and_bad_subject(tmp_path, capsys) -> None:
    assert cli.main(["model", "--stature", "1.9", "--mass", "95"]) == 0
    assert "95.00 kg" in capsys.readouterr().out
    assert cli.main(["model", "--mass", "-5"]) == 2
    assert "mass" in capsys.readouterr().err
