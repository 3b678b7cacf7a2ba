#!/usr/bin/env python3
"""biorbd-casadi's inverse dynamics of a bioMod model at given states, and its time per call: the peer of
bench_dynamics.py.

Runs in the optional peer environment .venv-peers/ (benchmarks/peers/setup_biorbd.sh; biorbd-casadi needs
casadi 3.8.1, the project pins 3.8.2), so it imports only numpy, casadi and biorbd_casadi, not the project.

biorbd-casadi builds ``Model.InverseDynamics(q, q̇, q̈)`` (RBDL's recursive Newton–Euler, free body: no
contact, no external force) as a CasADi MX graph; it is expanded to an SX Function (``Function.expand``), and
the torques + Jacobian w.r.t. (q, q̇, q̈) are one SX Function of that SX graph, as our own are. Times are per
call from Python in CasADi's virtual machine, median of batches (timing.per_call), at
the state ``time_state``; the MX graph's torques are timed too.

Input JSON: ``{"biomod": TEXT}`` or ``{"biomod_path": PATH}``, and ``"q"``, ``"qd"``, ``"qdd"``: lists of
states in biorbd's generalised-coordinate order; optional ``"time_state"`` (0) and ``"seconds"`` (0.5, per
timing). Output JSON: ``dof_names``, ``versions``, ``symbolic`` ("SX"), ``n_instructions``, ``build_s``, and per
state ``tau`` (n) and ``jac`` (n × 3n), and ``per_call_s`` {``tau``, ``tau_jac``, ``tau_mx``}. Usage::

    .venv-peers/bin/python benchmarks/peers/biorbd_peer.py IN.json [--out OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import biorbd_casadi as biorbd
import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from timing import per_call  # noqa: E402  (benchmarks/timing.py: no project imports)


def load_model(spec: dict) -> biorbd.Model:
    """The biorbd model of the input's bioMod text or path (biorbd reads files only)."""
    if "biomod_path" in spec:
        return biorbd.Model(str(spec["biomod_path"]))
    with tempfile.TemporaryDirectory(prefix="biorbd_peer_") as tmp:
        path = Path(tmp) / "model.bioMod"
        path.write_text(spec["biomod"], encoding="utf-8")
        return biorbd.Model(str(path))


def run(spec: dict) -> dict:
    model = load_model(spec)
    n = model.nbQ()
    t0 = time.perf_counter()
    q, qd, qdd = (ca.MX.sym(name, n) for name in ("q", "qd", "qdd"))
    tau_mx = ca.Function("biorbd_tau_mx", [q, qd, qdd], [model.InverseDynamics(q, qd, qdd).to_mx()])
    tau_fn = tau_mx.expand("biorbd_tau")
    qs, qds, qdds = tau_fn.sx_in()
    tau = tau_fn(qs, qds, qdds)
    jac_fn = ca.Function("biorbd_tau_jac", [qs, qds, qdds], [tau, ca.jacobian(tau, ca.vertcat(qs, qds, qdds))])
    build_s = time.perf_counter() - t0

    states = [np.array(spec[key], dtype=float).reshape(-1, n) for key in ("q", "qd", "qdd")]
    taus, jacs = [], []
    for x in zip(*states):
        t, j = jac_fn(*x)
        taus.append(np.asarray(t).ravel().tolist())
        jacs.append(np.asarray(ca.densify(j)).tolist())
    x0 = [s[spec.get("time_state", 0)] for s in states]
    seconds = float(spec.get("seconds", 0.5))
    return {
        "dof_names": [name.to_string() for name in model.nameDof()],
        "versions": {"biorbd_casadi": biorbd.__version__, "casadi": ca.__version__},
        "symbolic": "SX",
        "n_instructions": {"tau_mx": tau_mx.n_instructions(), "tau": tau_fn.n_instructions(),
                           "tau_jac": jac_fn.n_instructions()},
        "build_s": build_s,
        "tau": taus,
        "jac": jacs,
        "per_call_s": {"tau": per_call(lambda: tau_fn(*x0), seconds),
                       "tau_jac": per_call(lambda: jac_fn(*x0), max(seconds, 2.0), 7),
                       "tau_mx": per_call(lambda: tau_mx(*x0), seconds)},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("input", type=Path, help="input JSON (model and states)")
    parser.add_argument("--out", type=Path, default=None, help="output JSON (default: stdout)")
    args = parser.parse_args(argv)
    result = json.dumps(run(json.loads(args.input.read_text(encoding="utf-8"))))
    if args.out is None:
        print(result)
    else:
        args.out.write_text(result, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
