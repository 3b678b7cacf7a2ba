#!/usr/bin/env python3
"""The body model as a bioMod file (biorbd's model format), for the biorbd-casadi peer of bench_dynamics.py.

The bioMod is converted from the model's URDF export (``HumanModel.to_urdf()``), the file Pinocchio loads in
the tests and benchmarks, so that both peers see the same rigid-body tree: one bioMod segment per URDF link,
its ``parent`` the parent link (``world`` is biorbd's root), ``RT`` the joint origin as a 4×4 matrix
(``RTinMatrix 1``: no Euler sequence to get wrong), one DOF along or about the joint axis (every joint of the
export moves about its local z: ``translations z`` / ``rotations z``), and the link's mass, centre of mass and
inertia about the centre of mass in the link frame (bioMod and URDF mean the same by them). Links without an
``<inertial>`` get mass 0. biorbd numbers its generalised coordinates in segment order, which is the order of
the URDF joints, i.e. ``model.dof_names``. Usage::

    scripts/run.sh python benchmarks/peers/biomod.py [--out human55.bioMod] [--stature 1.80 --mass 85]
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "exo_motion_predictor"))

from exo_motion_predictor.body.body_model import HumanModel  # noqa: E402


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's rpy: fixed-axis rotations about x, then y, then z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(elem: ET.Element | None) -> np.ndarray:
    """The 4×4 pose of a URDF <origin> (identity when absent)."""
    t = np.eye(4)
    if elem is not None:
        t[:3, :3] = _rpy_matrix(*(float(v) for v in elem.get("rpy", "0 0 0").split()))
        t[:3, 3] = [float(v) for v in elem.get("xyz", "0 0 0").split()]
    return t


def _num(v: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(v))


def _rows(m: np.ndarray, indent: str) -> list[str]:
    return [indent + " ".join(_num(v) for v in row) for row in m]


def urdf_to_biomod(urdf: str, gravity: np.ndarray) -> tuple[str, list[str]]:
    """bioMod text of a URDF tree of 1-DOF z-axis joints, and the joint names in biorbd's coordinate order."""
    robot = ET.fromstring(urdf)
    links = {link.get("name"): link for link in robot.findall("link")}
    root = set(links) - {j.find("child").get("link") for j in robot.findall("joint")}
    out = ["version 4", "", f"// converted from the URDF of {robot.get('name')} (benchmarks/peers/biomod.py)", "",
           "gravity " + " ".join(_num(g) for g in gravity), ""]
    names = []
    for joint in robot.findall("joint"):
        kind = joint.get("type")
        axis = [float(v) for v in joint.find("axis").get("xyz").split()]
        if kind not in ("revolute", "prismatic") or axis != [0.0, 0.0, 1.0]:
            raise ValueError(f"joint {joint.get('name')}: only revolute/prismatic joints about z are converted")
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        out += [f"segment {child}"] + ([] if parent in root else [f"    parent {parent}"])
        out += ["    RTinMatrix 1", "    RT"] + _rows(_origin(joint.find("origin")), " " * 8)
        out.append("    translations z" if kind == "prismatic" else "    rotations z")
        limit = joint.find("limit")
        if limit is not None:
            out.append(f"    rangesQ {_num(limit.get('lower'))} {_num(limit.get('upper'))}")
        inertial = links[child].find("inertial")
        if inertial is None:
            out += ["    mass 0", "    com 0 0 0", "    inertia", *_rows(np.zeros((3, 3)), " " * 8)]
        else:
            pose = _origin(inertial.find("origin"))
            i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
            tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                               [i["ixz"], i["iyz"], i["izz"]]])
            tensor = pose[:3, :3] @ tensor @ pose[:3, :3].T  # to link axes (the export writes rpy 0 0 0)
            out += [f"    mass {_num(inertial.find('mass').get('value'))}",
                    "    com " + " ".join(_num(v) for v in pose[:3, 3]), "    inertia", *_rows(tensor, " " * 8)]
        out += ["endsegment", ""]
        names.append(joint.get("name"))
    return "\n".join(out), names


def model_biomod(model: HumanModel) -> tuple[str, list[str]]:
    """The bioMod of `model` (from its URDF export) and its DOF names in biorbd's order."""
    text, names = urdf_to_biomod(model.to_urdf(), model.gravity)
    if names != model.dof_names:
        raise AssertionError("the URDF joints are not in the model's DOF order")
    return text, names


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("human55.bioMod"))
    parser.add_argument("--stature", type=float, default=None, help="m (default: the default subject)")
    parser.add_argument("--mass", type=float, default=None, help="kg (default: the default subject)")
    args = parser.parse_args(argv)
    text, names = model_biomod(HumanModel(stature=args.stature, mass=args.mass))
    args.out.write_text(text, encoding="utf-8")
    print(f"{args.out}: {len(names)} segments, one DOF each")
    return 0


if __name__ == "__main__":
    sys.exit(main())
