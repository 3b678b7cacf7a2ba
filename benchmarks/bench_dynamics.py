#!/usr/bin/env python3
"""Inverse dynamics of the 55-DOF body model: our CasADi Eq. (10) versus Pinocchio, side by side.

At one random state of the default model this measures, per call from Python (median of many):

* our torques: the CasADi Functions of ``dynamics`` (hanging inverse dynamics, standing with the ground
  reaction) in the CasADi virtual machine, the same torques compiled to C, and the full Python-level
  ``model.inverse_dynamics`` / ``model.standing_inverse_dynamics`` calls (input checks included);
* torques + Jacobian w.r.t. (q, q̇, q̈) — the derivative information an optimiser needs — as one SX
  Function built from ``kinematics.recursion`` and ``dynamics.lagrangian_torques`` (Eq. (10)), and the same
  from ``dynamics.newton_euler_torques`` (the fast path), in the VM and compiled (CasADi code generation,
  ``gcc -shared -fPIC``, loaded with ``casadi.external``);
* Pinocchio on the model's URDF: ``pin.rnea`` and ``pin.computeRNEADerivatives``.

The Eq. (10) tau + Jacobian Function has ~640k SX instructions in one C function (~17 MB of C); gcc -O2 needs
several minutes for it (register allocation), so it compiles in the background while the rest is
measured, and is skipped with a note if it does not finish within ``--compile-timeout`` seconds (default
300). An unoptimised -O0 build (about a minute) is measured as well unless ``--no-fallback``. Usage::

    python benchmarks/bench_dynamics.py [--compile-timeout 300] [--cflags "-O2"] [--seconds 0.5] [--keep]
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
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

from exo_motion_predictor import dynamics, kinematics  # noqa: E402
from exo_motion_predictor.body_model import HumanModel, random_state  # noqa: E402
from exo_motion_predictor.dynamics import ExternalForce, ExternalMoment  # noqa: E402


def per_call(fn, seconds: float, samples: int = 15) -> float:
    """Median time per call (s) over `samples` batches filling about `seconds` in total."""
    fn()
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    batch = max(1, int(seconds / samples / once))
    times = []
    for _ in range(samples):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - t0) / batch)
    return statistics.median(times)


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compile-timeout", type=float, default=300.0,
                        help="s allowed for the optimised tau + Jacobian compile (default 300)")
    parser.add_argument("--cflags", default="-O2", help="gcc optimisation flags (default -O2)")
    parser.add_argument("--no-fallback", action="store_true",
                        help="do not also compile tau + Jacobian with -O0 (fast to compile, slow to run)")
    parser.add_argument("--seconds", type=float, default=0.5, help="measuring time per row (default 0.5 s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", action="store_true", help="keep the generated C and .so files")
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

    # the long compile starts first and runs in the background while everything else is measured
    workdir = Path(tempfile.mkdtemp(prefix="bench_dynamics_"))
    cflags = args.cflags.split()
    job_jac = Compile(jac_fn, workdir, cflags, {})
    job_tau = Compile(tau_fn, workdir, cflags, {})
    job_ne = Compile(ne_jac_fn, workdir, cflags, {})

    # ---------------------------------------------------------------- Pinocchio
    pm = pin.buildModelFromXML(model.to_urdf())
    pd = pm.createData()
    idx = np.array([pm.joints[pm.getJointId(name)].idx_q for name in model.dof_names])

    def to_pin(v: np.ndarray) -> np.ndarray:
        out = np.zeros(pm.nq)
        out[idx] = v
        return out

    qp, vp, ap = to_pin(q), to_pin(qd), to_pin(qdd)

    # ---------------------------------------------------------------- correctness at this state
    e = np.zeros((3, 0))
    tau_ours = np.asarray(free(q, qd, qdd, e, e, e)).ravel()
    tau_pin = pin.rnea(pm, pd, qp, vp, ap)[idx]
    tau_j, jac = (np.asarray(v) for v in jac_fn(q, qd, qdd))
    dq, dv, da = (np.asarray(m) for m in pin.computeRNEADerivatives(pm, pd, qp, vp, ap))
    da = np.triu(da) + np.triu(da, 1).T  # Pinocchio fills the upper triangle of ∂τ/∂q̈ = M
    jac_pin = np.hstack([d[np.ix_(idx, idx)] for d in (dq, dv, da)])
    err_tau = np.max(np.abs(tau_ours - tau_pin)) / np.max(np.abs(tau_pin))
    err_jac = np.max(np.abs(jac - jac_pin)) / np.max(np.abs(jac_pin))
    tau_ne, jac_ne = (np.asarray(v) for v in ne_jac_fn(q, qd, qdd))
    err_ne = max(np.max(np.abs(tau_ne.ravel() - tau_pin)) / np.max(np.abs(tau_pin)),
                 np.max(np.abs(jac_ne - jac_pin)) / np.max(np.abs(jac_pin)))

    def compiled_check(ext: ca.Function, reference: list[np.ndarray]) -> float:
        outs = [np.asarray(v) for v in ext.call([q, qd, qdd])]
        return max(float(np.max(np.abs(a.reshape(b.shape) - b)) / max(np.max(np.abs(b)), 1.0))
                   for a, b in zip(outs, reference))

    def compiled_row(rows: list, job: Compile, label: str, check: str, reference: list[np.ndarray]) -> None:
        """Wait for a compilation; check its outputs against the VM's and time it, or note why it is missing."""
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
    jac_rows.append(("ours, Eq. (10): tau + Jacobian (VM)", per_call(lambda: jac_fn(q, qd, qdd), max(sec, 2.0), 7), ""))
    jac_rows.append(("ours, N-E: tau + Jacobian (VM)", per_call(lambda: ne_jac_fn(q, qd, qdd), max(sec, 2.0), 7), ""))
    compiled_row(jac_rows, job_ne, f"ours, N-E: tau + Jacobian compiled (gcc {args.cflags})",
                 "compiled Newton–Euler tau + Jacobian", [tau_ne, jac_ne])
    jobs = [("tau", job_tau), ("tau_jac", job_jac), ("ne_tau_jac", job_ne)]
    if not args.no_fallback:  # unoptimised build: compiles in about a minute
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

    # ---------------------------------------------------------------- report
    print(f"model: {model.summary()}")
    print(f"state: random within the joint limits (seed {args.seed}); |qd| <= 2, |qdd| <= 10; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"check: tau vs pin.rnea {err_tau:.1e}; Jacobian vs computeRNEADerivatives {err_jac:.1e}; Newton–Euler "
          f"tau and Jacobian {err_ne:.1e} (max abs difference / max abs value)")
    for c in checks:
        print(f"check: {c}")
    print()
    print("SX instructions:")
    print(f"  Eq. (10) inverse_dynamics     {free.n_instructions():>9,d}   (built with standing in {build_ours:.2f} s)")
    print(f"  Newton–Euler standing_function {standing.n_instructions():>8,d}")
    print(f"  tau (script)                  {tau_fn.n_instructions():>9,d}")
    print(f"  tau + Jacobian (55 x 165)     {jac_fn.n_instructions():>9,d}   (built in {build_jac:.2f} s; "
          f"Jacobian nonzeros {jac_sx.nnz()} of {55 * 165})")
    print(f"  Newton–Euler tau              {ne_tau_fn.n_instructions():>9,d}")
    print(f"  Newton–Euler tau + Jacobian   {ne_jac_fn.n_instructions():>9,d}")
    print()
    print("compile (CasADi codegen, then gcc FLAGS -shared -fPIC; the tau + Jacobian build runs in the "
          "background during the measurements):")
    for key, job in jobs:
        size = job.c_file.stat().st_size / 1e6
        took = f"gcc {' '.join(job.cmd[1:-5])}: {job.compile_s:.1f} s" if job.compile_s is not None else job.note
        print(f"  {key:<12} codegen {job.codegen_s:4.1f} s, C file {size:5.1f} MB, {took}")
    print()
    header = f"{'':56s} {'µs/call':>10s} {'ours/Pinocchio':>15s}"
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
    return 0


def run(argv: list[str] | None = None) -> int:
    try:
        return main(argv)
    finally:  # never leave a compiler behind (error, Ctrl-C)
        for job in list(Compile.running):
            job.kill()


if __name__ == "__main__":
    sys.exit(run())
