#!/usr/bin/env python3
"""Inverse dynamics of the 55-DOF body model: our CasADi Eq. (10) versus Pinocchio (and biorbd-casadi), side by side.

At one random state of the default model this measures, per call from Python (median of many):

* our torques: the CasADi Functions of ``dynamics`` (hanging inverse dynamics, standing with the ground
  reaction) in the CasADi virtual machine, the same torques compiled to C, and the full Python-level
  ``model.inverse_dynamics`` / ``model.standing_inverse_dynamics`` calls (input checks included);
* torques + Jacobian w.r.t. (q, q̇, q̈) — the derivative information an optimiser needs — as one SX
  Function built from ``kinematics.recursion`` and ``dynamics.lagrangian_torques`` (Eq. (10)), the same
  from ``dynamics.newton_euler_torques``, both by CasADi's AD, and the Newton–Euler torques with the analytic
  RNEA derivatives (``derivatives.hanging_jacobian``, the fast path), in the VM and compiled (CasADi code
  generation, ``gcc -shared -fPIC``, loaded with ``casadi.external``);
* Pinocchio on the model's URDF: ``pin.rnea`` and ``pin.computeRNEADerivatives``;
* biorbd-casadi (bioptim's dynamics engine), an optional peer: if ``.venv-peers`` exists
  (``benchmarks/peers/setup_biorbd.sh``; it needs casadi 3.8.1, the project pins 3.8.2), the model's URDF
  converted to a bioMod (``peers/biomod.py``) and ``--peer-states`` states (the timing state first) go to
  ``peers/biorbd_peer.py`` in that venv: its InverseDynamics torques and SX torques + Jacobian in the VM, timed
  the same way; its torques and Jacobians must equal ours and Pinocchio's (to ``PEER_TOL`` relative) at every
  state, or the run exits 1. Without the peer one line says it was skipped.

The Eq. (10) tau + Jacobian Function has ~640k SX instructions in one C function (~17 MB of C); gcc -O2 needs
several minutes for it (register allocation), so it compiles in the background while the rest is
measured, and is skipped with a note if it does not finish within ``--compile-timeout`` seconds (default
300). An unoptimised -O0 build (about a minute) is measured as well unless ``--no-fallback``. Usage::

    python benchmarks/bench_dynamics.py [--compile-timeout 300] [--cflags "-O2"] [--seconds 0.5] [--keep]
        [--no-compile] [--peer-states 20]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ros2_ws" / "src" / "exo_motion_predictor"))

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from exo_motion_predictor.body import derivatives, dynamics, kinematics  # noqa: E402
from exo_motion_predictor.body.body_model import HumanModel, random_state  # noqa: E402
from exo_motion_predictor.body.dynamics import ExternalForce, ExternalMoment  # noqa: E402
from peers.biomod import model_biomod  # noqa: E402
from timing import per_call  # noqa: E402

PEER_PYTHON = REPO / ".venv-peers" / "bin" / "python"
PEER_SCRIPT = REPO / "benchmarks" / "peers" / "biorbd_peer.py"
PEER_TOL = 1e-8
"""Largest relative difference (max |Δ| / max |value| over a state) allowed between biorbd's torques or
Jacobian and ours or Pinocchio's."""


class Compile:
    """CasADi codegen of `fn` to C, then gcc into a shared library in the background."""

    running: list["Compile"] = []

    def __init__(self, fn: ca.Function, workdir: Path, cflags: list[str], codegen_opts: dict) -> None:
        self.name = fn.name()
        t0 = time.perf_counter()
        cwd = os.getcwd()
        os.chdir(workdir)
        try:
            fn.generate(f"{self.name}.c", codegen_opts)
        finally:
            os.chdir(cwd)
        self.codegen_s = time.perf_counter() - t0
        self.c_file = workdir / f"{self.name}.c"
        self.so_file = workdir / f"{self.name}.so"
        self.cmd = ["gcc", *cflags, "-shared", "-fPIC", str(self.c_file), "-o", str(self.so_file)]
        self.t_start = time.perf_counter()
        # own process group, so that a timeout kills gcc's cc1 as well
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        Compile.running.append(self)
        self.compile_s: float | None = None
        self.note = ""

    def wait(self, deadline_s: float) -> ca.Function | None:
        remaining = deadline_s - (time.perf_counter() - self.t_start)
        try:
            out, _ = self.proc.communicate(timeout=max(remaining, 0.0))
        except subprocess.TimeoutExpired:
            self.kill()
            self.note = f"skipped: `{' '.join(self.cmd[:-3])} ...` did not finish within {deadline_s:.0f} s"
            return None
        self.compile_s = time.perf_counter() - self.t_start
        Compile.running.remove(self)
        if self.proc.returncode != 0:
            self.note = f"skipped: gcc failed ({self.proc.returncode}): {out.decode(errors='replace')[:300]}"
            return None
        return ca.external(self.name, str(self.so_file))

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.communicate()
        if self in Compile.running:
            Compile.running.remove(self)


def run_biorbd(model: HumanModel, states: list[tuple[np.ndarray, ...]], seconds: float, workdir: Path) -> dict:
    """The biorbd peer's output (biorbd_peer.py in .venv-peers) for the model's bioMod at `states` (q, q̇, q̈),
    timed at the first; SystemExit if it fails or numbers its coordinates otherwise than ``model.dof_names``."""
    text, names = model_biomod(model)
    peer_dir = workdir / "biorbd"
    peer_dir.mkdir()
    (peer_dir / "model.bioMod").write_text(text, encoding="utf-8")
    spec = {"biomod_path": str(peer_dir / "model.bioMod"), "seconds": seconds, "time_state": 0}
    for k, key in enumerate(("q", "qd", "qdd")):
        spec[key] = [x[k].tolist() for x in states]
    (peer_dir / "in.json").write_text(json.dumps(spec), encoding="utf-8")
    cmd = [str(PEER_PYTHON), str(PEER_SCRIPT), str(peer_dir / "in.json"), "--out", str(peer_dir / "out.json")]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_dynamics: error: the biorbd peer failed ({proc.returncode}): {proc.stderr[-800:]}")
    out = json.loads((peer_dir / "out.json").read_text(encoding="utf-8"))
    expected = [f"{name}_link_{'TransZ' if d.prismatic else 'RotZ'}" for name, d in zip(names, model.dofs)]
    if out["dof_names"] != expected:
        raise SystemExit(f"bench_dynamics: error: biorbd's coordinates are not the model's DOF: {out['dof_names']}")
    return out


def max_relative(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| / max |b|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compile-timeout", type=float, default=300.0,
                        help="s allowed for the optimised tau + Jacobian compile (default 300)")
    parser.add_argument("--cflags", default="-O2", help="gcc optimisation flags (default -O2)")
    parser.add_argument("--no-fallback", action="store_true",
                        help="do not also compile tau + Jacobian with -O0 (fast to compile, slow to run)")
    parser.add_argument("--seconds", type=float, default=0.5, help="measuring time per row (default 0.5 s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-compile", action="store_true",
                        help="no C builds: the VM rows, Pinocchio and biorbd-casadi, no gcc in the background")
    parser.add_argument("--keep", action="store_true", help="keep the generated C and .so files")
    parser.add_argument("--peer-states", type=int, default=20,
                        help="random states at which biorbd-casadi is checked against ours and Pinocchio (default 20)")
    args = parser.parse_args(argv)
    t_run = time.perf_counter()

    model = HumanModel()
    n = model.ndof
    rng = np.random.default_rng(args.seed)
    q = random_state(model, rng, 0.05)
    qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-10, 10, n)

    # ---------------------------------------------------------------- our functions
    t0 = time.perf_counter()
    free = dynamics._free_function(model, (), (), "lagrangian")
    standing = dynamics.standing_function(model)
    build_ours = time.perf_counter() - t0
    qs, qds, qdds = dynamics._sym(model)
    t0 = time.perf_counter()
    fr = kinematics.recursion(model, qs, qds, qdds)
    tau_sx = dynamics.lagrangian_torques(model, fr, dynamics.Loads([], [], []))
    tau_fn = ca.Function("tau", [qs, qds, qdds], [tau_sx], ["q", "qd", "qdd"], ["tau"])
    jac_sx = ca.jacobian(tau_sx, ca.vertcat(qs, qds, qdds))
    jac_fn = ca.Function("tau_jac", [qs, qds, qdds], [tau_sx, jac_sx], ["q", "qd", "qdd"], ["tau", "jac"])
    build_jac = time.perf_counter() - t0
    fr_pos = kinematics.recursion(model, qs)
    ne_sx = dynamics.newton_euler_torques(model, fr_pos, qds, qdds, dynamics.Loads([], [], []))
    ne_tau_fn = ca.Function("ne_tau", [qs, qds, qdds], [ne_sx], ["q", "qd", "qdd"], ["tau"])
    ne_jac_fn = ca.Function("ne_tau_jac", [qs, qds, qdds], [ne_sx, ca.jacobian(ne_sx, ca.vertcat(qs, qds, qdds))],
                            ["q", "qd", "qdd"], ["tau", "jac"])
    an_jac_fn = ca.Function("an_tau_jac", [qs, qds, qdds],
                            [ne_sx, derivatives.hanging_jacobian(model, fr_pos, qds, qdds, 0.0, np.eye(n))],
                            ["q", "qd", "qdd"], ["tau", "jac"])

    # the long compile starts first and runs in the background while everything else is measured
    workdir = Path(tempfile.mkdtemp(prefix="bench_dynamics_"))
    cflags = args.cflags.split()
    job_jac, job_tau, job_ne, job_an = (None if args.no_compile else Compile(fn, workdir, cflags, {})
                                        for fn in (jac_fn, tau_fn, ne_jac_fn, an_jac_fn))

    # ---------------------------------------------------------------- Pinocchio
    pm = pin.buildModelFromXML(model.to_urdf())
    pd = pm.createData()
    idx = np.array([pm.joints[pm.getJointId(name)].idx_q for name in model.dof_names])

    def to_pin(v: np.ndarray) -> np.ndarray:
        out = np.zeros(pm.nq)
        out[idx] = v
        return out

    qp, vp, ap = to_pin(q), to_pin(qd), to_pin(qdd)

    def pin_tau_jac(x: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's torques and ∂τ/∂(q, q̇, q̈) at state x = (q, q̇, q̈), in our DOF order."""
        xp = [to_pin(v) for v in x]
        dq, dv, da = (np.asarray(m) for m in pin.computeRNEADerivatives(pm, pd, *xp))
        da = np.triu(da) + np.triu(da, 1).T  # Pinocchio fills the upper triangle of ∂τ/∂q̈ = M
        return pin.rnea(pm, pd, *xp)[idx], np.hstack([d[np.ix_(idx, idx)] for d in (dq, dv, da)])

    # ---------------------------------------------------------------- correctness at this state
    e = np.zeros((3, 0))
    tau_ours = np.asarray(free(q, qd, qdd, e, e, e)).ravel()
    tau_pin, jac_pin = pin_tau_jac((q, qd, qdd))
    tau_j, jac = (np.asarray(v) for v in jac_fn(q, qd, qdd))
    err_tau = max_relative(tau_ours, tau_pin)
    err_jac = max_relative(jac, jac_pin)
    tau_ne, jac_ne = (np.asarray(v) for v in ne_jac_fn(q, qd, qdd))
    err_ne = max(max_relative(tau_ne.ravel(), tau_pin), max_relative(jac_ne, jac_pin))
    tau_an, jac_an = (np.asarray(v) for v in an_jac_fn(q, qd, qdd))
    err_an = max(max_relative(tau_an.ravel(), tau_pin), max_relative(jac_an, jac_pin))

    def compiled_check(ext: ca.Function, reference: list[np.ndarray]) -> float:
        outs = [np.asarray(v) for v in ext.call([q, qd, qdd])]
        return max(float(np.max(np.abs(a.reshape(b.shape) - b)) / max(np.max(np.abs(b)), 1.0))
                   for a, b in zip(outs, reference))

    def compiled_row(rows: list, job: Compile | None, label: str, check: str, reference: list[np.ndarray]) -> None:
        """Wait for a compilation; check its outputs against the VM's and time it, or note why it is missing."""
        if job is None:
            rows.append((label, None, "not compiled (--no-compile)"))
            return
        ext = job.wait(args.compile_timeout)
        if ext is None:
            rows.append((label, None, job.note))
            return
        checks.append(f"{check} vs VM: {compiled_check(ext, reference):.1e}")
        rows.append((label, per_call(lambda: ext(q, qd, qdd), sec), ""))

    # ---------------------------------------------------------------- timings
    sec = args.seconds
    forces = [ExternalForce("right_hand", model.local_point("right_hand", "GRIP"), (0, 0, -70.0)),
              ExternalForce("left_hand", model.local_point("left_hand", "L_GRIP"), (0, 0, -70.0))]
    moments = [ExternalMoment("pelvis", (0, 5.0, 0))]
    dynamics.inverse_dynamics(model, q, qd, qdd, forces, moments)  # build its Function before timing
    tau_rows: list[tuple[str, float | None, str]] = []
    jac_rows: list[tuple[str, float | None, str]] = []
    checks: list[str] = []
    tau_rows.append(("ours, Eq. (10): inverse_dynamics Function (VM)", per_call(lambda: free(q, qd, qdd, e, e, e), sec), ""))
    compiled_row(tau_rows, job_tau, f"ours, Eq. (10): torques compiled (gcc {args.cflags})", "compiled tau",
                 [tau_ours])
    tau_rows.append(("ours, N-E: torques (VM)", per_call(lambda: ne_tau_fn(q, qd, qdd), sec), ""))
    tau_rows.append(("ours, N-E: standing_function (VM, ground + load)",
                     per_call(lambda: standing(q, qd, qdd, 15.0, np.zeros(4)), sec), ""))
    tau_rows.append(("ours: dynamics.inverse_dynamics(model, ...) Python API",
                     per_call(lambda: dynamics.inverse_dynamics(model, q, qd, qdd), sec), ""))
    tau_rows.append(("ours: model.inverse_dynamics, 2 forces + 1 moment",
                     per_call(lambda: dynamics.inverse_dynamics(model, q, qd, qdd, forces, moments), sec), ""))
    tau_rows.append(("ours: dynamics.standing_inverse_dynamics(model, ...) API",
                     per_call(lambda: dynamics.standing_inverse_dynamics(model, q, qd, qdd, 15.0), sec), ""))
    t_pin_rnea = per_call(lambda: pin.rnea(pm, pd, qp, vp, ap), sec)
    tau_rows.append(("Pinocchio: pin.rnea", t_pin_rnea, ""))

    # ---------------------------------------------------------------- biorbd-casadi, the optional peer
    # (timed here, while the compiles run, as our VM rows are)
    peer: dict | None = None
    peer_errors: dict[str, float] = {}
    if PEER_PYTHON.exists():
        states = [(q, qd, qdd)] + [(random_state(model, rng, 0.05), rng.uniform(-2, 2, n), rng.uniform(-10, 10, n))
                                   for _ in range(args.peer_states - 1)]
        peer = run_biorbd(model, states, sec, workdir)
        for x, tau_b, jac_b in zip(states, peer["tau"], peer["jac"]):
            tau_p, jac_p = pin_tau_jac(x)
            tau_o, jac_o = (np.asarray(v) for v in jac_fn(*x))
            for key, a, b in (("tau vs ours", tau_b, tau_o.ravel()), ("tau vs pin.rnea", tau_b, tau_p),
                              ("Jacobian vs ours", jac_b, jac_o),
                              ("Jacobian vs computeRNEADerivatives", jac_b, jac_p)):
                peer_errors[key] = max(peer_errors.get(key, 0.0), max_relative(np.asarray(a), b))
        symbolic = f"{peer['symbolic']}, casadi {peer['versions']['casadi']}"
        tau_rows.append((f"biorbd-casadi: InverseDynamics ({symbolic}, VM)", peer["per_call_s"]["tau"], ""))
        tau_rows.append(("biorbd-casadi: InverseDynamics (its MX graph, VM)", peer["per_call_s"]["tau_mx"], ""))

    jac_rows.append(("ours, Eq. (10): tau + Jacobian (VM)", per_call(lambda: jac_fn(q, qd, qdd), max(sec, 2.0), 7), ""))
    jac_rows.append(("ours, N-E: tau + Jacobian (VM)", per_call(lambda: ne_jac_fn(q, qd, qdd), max(sec, 2.0), 7), ""))
    compiled_row(jac_rows, job_ne, f"ours, N-E: tau + Jacobian compiled (gcc {args.cflags})",
                 "compiled Newton–Euler tau + Jacobian", [tau_ne, jac_ne])
    jac_rows.append(("ours, N-E: tau + analytic Jacobian (VM)", per_call(lambda: an_jac_fn(q, qd, qdd), sec), ""))
    compiled_row(jac_rows, job_an, f"ours, N-E: tau + analytic Jacobian compiled (gcc {args.cflags})",
                 "compiled analytic tau + Jacobian", [tau_an, jac_an])
    jobs = [(key, job) for key, job in (("tau", job_tau), ("tau_jac", job_jac), ("ne_tau_jac", job_ne),
                                        ("an_tau_jac", job_an)) if job]
    if not (args.no_fallback or args.no_compile):  # unoptimised build: compiles in about a minute
        fb_dir = workdir / "O0"
        fb_dir.mkdir()
        job_fb = Compile(jac_fn, fb_dir, ["-O0"], {})
        compiled_row(jac_rows, job_fb, "ours, Eq. (10): tau + Jacobian compiled (gcc -O0)",
                     "compiled (-O0) tau + Jacobian", [tau_j, jac])
        jobs.append(("tau_jac -O0", job_fb))
    compiled_row(jac_rows, job_jac, f"ours, Eq. (10): tau + Jacobian compiled (gcc {args.cflags})",
                 f"compiled ({args.cflags}) tau + Jacobian", [tau_j, jac])
    t_pin_der = per_call(lambda: pin.computeRNEADerivatives(pm, pd, qp, vp, ap), sec)
    jac_rows.append(("Pinocchio: pin.computeRNEADerivatives", t_pin_der, ""))
    if peer is not None:
        jac_rows.append((f"biorbd-casadi: tau + Jacobian ({symbolic}, VM)", peer["per_call_s"]["tau_jac"], ""))

    # ---------------------------------------------------------------- report
    print(f"model: {model.summary()}")
    print(f"state: random within the joint limits (seed {args.seed}); |qd| <= 2, |qdd| <= 10; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"check: tau vs pin.rnea {err_tau:.1e}; Jacobian vs computeRNEADerivatives {err_jac:.1e}; Newton–Euler "
          f"tau and Jacobian {err_ne:.1e}, with the analytic Jacobian {err_an:.1e} (max abs difference / max abs value)")
    for c in checks:
        print(f"check: {c}")
    if peer is None:
        print("biorbd-casadi: skipped (optional peer: benchmarks/peers/setup_biorbd.sh)")
    else:
        print(f"check: biorbd-casadi {peer['versions']['biorbd_casadi']} at {args.peer_states} states (the first is "
              "the timing state): " + "; ".join(f"{k} {v:.1e}" for k, v in peer_errors.items())
              + f" (max over the states; tolerance {PEER_TOL:.0e})")
    print()
    print("SX instructions:")
    print(f"  Eq. (10) inverse_dynamics     {free.n_instructions():>9,d}   (built with standing in {build_ours:.2f} s)")
    print(f"  Newton–Euler standing_function {standing.n_instructions():>8,d}")
    print(f"  tau (script)                  {tau_fn.n_instructions():>9,d}")
    print(f"  tau + Jacobian (55 x 165)     {jac_fn.n_instructions():>9,d}   (built in {build_jac:.2f} s; "
          f"Jacobian nonzeros {jac_sx.nnz()} of {55 * 165})")
    print(f"  Newton–Euler tau              {ne_tau_fn.n_instructions():>9,d}")
    print(f"  Newton–Euler tau + Jacobian   {ne_jac_fn.n_instructions():>9,d}")
    print(f"  N-E tau + analytic Jacobian   {an_jac_fn.n_instructions():>9,d}")
    if peer is not None:
        ni = peer["n_instructions"]
        print(f"  biorbd tau, MX graph          {ni['tau_mx']:>9,d}   (MX instructions; built, expanded to SX and "
              f"differentiated in {peer['build_s']:.2f} s)")
        print(f"  biorbd tau, SX                {ni['tau']:>9,d}")
        print(f"  biorbd tau + Jacobian         {ni['tau_jac']:>9,d}")
    print()
    if jobs:
        print("compile (CasADi codegen, then gcc FLAGS -shared -fPIC; the tau + Jacobian build runs in the "
              "background during the measurements):")
        for key, job in jobs:
            size = job.c_file.stat().st_size / 1e6
            took = f"gcc {' '.join(job.cmd[1:-5])}: {job.compile_s:.1f} s" if job.compile_s is not None else job.note
            print(f"  {key:<12} codegen {job.codegen_s:4.1f} s, C file {size:5.1f} MB, {took}")
        print()
    header = f"{'':56s} {'µs/call':>10s} {'/ Pinocchio':>15s}"
    print(header)
    print("-" * len(header))
    for title, rows, ref_t in (("joint torques (ratio to pin.rnea)", tau_rows, t_pin_rnea),
                               ("torques + ∂τ/∂(q, q̇, q̈) (ratio to pin.computeRNEADerivatives)", jac_rows, t_pin_der)):
        print(title)
        for label, t, note in rows:
            if t is None:
                print(f"  {label:54s} {'—':>10s} {'':>15s}  {note}")
            else:
                print(f"  {label:54s} {t * 1e6:10.1f} {t / ref_t:15.1f}")
    print()
    print(f"total run time {time.perf_counter() - t_run:.0f} s")
    if args.keep:
        print(f"generated files kept in {workdir}")
    else:
        shutil.rmtree(workdir, ignore_errors=True)
    if any(v > PEER_TOL for v in peer_errors.values()):
        print(f"bench_dynamics: error: biorbd-casadi differs from ours or Pinocchio by more than {PEER_TOL:.0e}: "
              + ", ".join(f"{k} {v:.1e}" for k, v in peer_errors.items()), file=sys.stderr)
        return 1
    return 0


def run(argv: list[str] | None = None) -> int:
    try:
        return main(argv)
    finally:  # never leave a compiler behind (error, Ctrl-C)
        for job in list(Compile.running):
            job.kill()


if __name__ == "__main__":
    sys.exit(run())
