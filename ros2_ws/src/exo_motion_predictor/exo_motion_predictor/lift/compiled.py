"""The per-time-point functions of problem.py compiled to machine code once and cached.

CasADi generates C for each function, the machine's C compiler (``$CC``, default gcc) builds a shared library
of it in the cache directory (``$EXO_CODEGEN_CACHE``, default ``~/.cache/exo_motion_predictor/codegen``), at
most two compilers at a time, and ``casadi.external`` loads it. The generated code performs the operations of
CasADi's virtual machine in the same order (no -ffast-math, no contraction into fused multiply-adds), so the
compiled functions return the same values bit for bit and a solve takes the same iterates. A library is named
by the function's name and a hash of what determines its source (the modules that build the graphs and the
body data, the CasADi version and the problem's ``key``) and of the compiler command, so it is built once per
subject (the reference subject's point functions serve every subject, similarity.py; an initial guess's are per
subject), symmetry mode, Hessian kind and form of the dynamics, and found without the function's graph (built
only to be compiled, or to run in the virtual machine). ``COMPILED`` are ProblemOptions.compiled's
modes: "cached" loads the libraries the cache has (``exo-predict compile`` builds them; the set-up does for the
default subject) and leaves the others in the virtual machine (a warning names them once), "build" compiles
what is missing first (under two minutes for the default mode on two cores), "off" uses none. Without a
compiler, or when a compilation fails, the functions stay in the virtual machine (same results, slower) and a
warning says why. Loading a library marks it used (its modification time); before it compiles, a build removes the
libraries of the cache not used for PRUNE_AGE (those of sources, subjects or modes gone out of use: each change of
the sources names new ones) and build directories left by interrupted builds. Compilers still running when the
process exits (a planner stopped while its prebuild compiles) are killed with their children.
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import shutil
import signal
import subprocess
import tempfile
import time
from functools import lru_cache
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca

COMPILED = ("cached", "build", "off")
FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
"""-O1; -O0 compiles faster but runs little faster than the virtual machine (docs/performance.md)."""
JOBS = 2
PRUNE_AGE = 30 * 24 * 3600.0  # s: a cached library not loaded for this long goes at the next build
_RUNNING: set[subprocess.Popen] = set()
"""The compilers running in this process, each the leader of its own process group (``stop_compilers``)."""
_LOG = logging.getLogger(__name__)
_PACKAGE = Path(__file__).resolve().parents[1]
_GRAPH_MODULES = ("body/body_model", "body/kinematics", "body/dynamics", "body/derivatives", "body/passive",
                  "body/splines", "lift/tasks", "lift/problem")
_OTHER_DATA = ("battery.csv", "human_gates.csv")
"""Data files no graph module reads (lift/battery.py's tasks, lift/measures.py's gates): not in the sources' digest."""


def cache_dir() -> Path:
    return Path(os.environ.get("EXO_CODEGEN_CACHE", Path.home() / ".cache" / "exo_motion_predictor" / "codegen"))


def _sources_digest() -> str:
    """Hash of the CasADi version and of the sources and data that build the functions' graphs."""
    h = hashlib.sha256(ca.__version__.encode())
    data = [p for p in sorted((_PACKAGE / "data").glob("*.csv")) if p.name not in _OTHER_DATA]
    for path in [*(_PACKAGE / f"{m}.py" for m in _GRAPH_MODULES), *data]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _compiler() -> tuple[str, ...] | None:
    cc = shutil.which(os.environ.get("CC", "gcc"))
    return None if cc is None else (cc,)


def compile_functions(names: Sequence[str], key: str, make: Callable[[str], ca.Function], build: bool = True,
                      flags: Sequence[str] = FLAGS) -> dict[str, ca.Function]:
    """The machine code of the functions `names` from the cache, by name; if `build`, those it lacks are compiled
    first, from their graphs ``make(name)`` (a CasADi function named `name`; called for nothing else). A function
    without a library (not built, or its compilation failed) is left out: the caller evaluates ``make(name)`` in
    the virtual machine."""
    cc = _compiler()
    if cc is None:
        if build:
            _LOG.warning("no C compiler (%s): the per-point functions run in CasADi's virtual machine",
                         os.environ.get("CC", "gcc"))
        return {}
    libs = {name: cache_dir() / f"{name}-{_digest(cc, key, tuple(flags))}.so" for name in names}
    missing = [name for name, lib in libs.items() if not lib.exists()]
    if build and missing:
        failed = _build(cc, flags, [(name, libs[name]) for name in missing], make)
        if failed:
            _LOG.warning("compiling %s failed (%s): those functions run in CasADi's virtual machine",
                         ", ".join(failed), cc[0])
    elif missing:
        _not_cached(str(cache_dir()), key, tuple(missing))
    found = {name: lib for name, lib in libs.items() if lib.exists()}
    for lib in found.values():
        try:
            os.utime(lib)  # used now (PRUNE_AGE)
        except OSError:  # a cache the user cannot write to: kept as it is
            pass
    return {name: ca.external(name, str(lib)) for name, lib in found.items()}


@lru_cache(maxsize=None)
def _not_cached(cache: str, key: str, names: tuple[str, ...]) -> None:
    """Say once per cache and problem key which functions the cache lacks (a new subject or mode, or sources
    changed since the set-up compiled them): they run in the virtual machine, several times slower."""
    _LOG.warning("no machine code in %s for %s of this problem (%s): they run in CasADi's virtual machine; "
                 "`exo-predict compile` (or ProblemOptions.compiled='build') builds them", cache, ", ".join(names),
                 key)


@lru_cache(maxsize=None)
def _digest(cc: tuple[str, ...], key: str, flags: tuple[str, ...]) -> str:
    """What names a library: the sources and data, the problem's key, the compiler's version and flags."""
    version = subprocess.run([*cc, "--version"], capture_output=True, text=True).stdout
    return hashlib.sha256("\0".join([_sources_digest(), key, version, *flags]).encode()).hexdigest()[:20]


def _build(cc: tuple[str, ...], flags: Sequence[str], missing: list[tuple[str, Path]],
           make: Callable[[str], ca.Function]) -> list[str]:
    """Generate and compile the `missing` functions' libraries, JOBS compilers at a time (each graph built while
    the compilers of the previous ones run); the libraries that failed."""
    out_dir = cache_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    _prune(out_dir)
    failed: list[str] = []
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        running: list[tuple[subprocess.Popen, Path, Path]] = []
        for name, lib in missing:
            cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            cg.add(make(name))
            cg.generate(tmp + os.sep)
            if len(running) == JOBS:
                failed += _finish(*running.pop(0))
            part = Path(tmp) / lib.name
            proc = subprocess.Popen([*cc, *flags, str(Path(tmp) / f"{name}.c"), "-o", str(part)],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
            _RUNNING.add(proc)
            running.append((proc, part, lib))
        for job in running:
            failed += _finish(*job)
    return failed


def _prune(directory: Path, age: float = PRUNE_AGE) -> list[Path]:
    """Remove the libraries of the cache `directory` not used (loaded or built) for `age` s, and the build
    directories (interrupted builds) as old; what was removed."""
    limit = time.time() - age
    gone = []
    for path in directory.iterdir():
        try:
            if path.stat().st_mtime >= limit:
                continue
            if path.is_file() and path.suffix == ".so":
                path.unlink()
            elif path.is_dir() and path.name.startswith("tmp"):
                shutil.rmtree(path)
            else:
                continue
        except OSError:  # removed meanwhile by another process, or not ours to remove
            continue
        gone.append(path)
    if gone:
        _LOG.info("code cache %s: removed %d entries not used for %.0f days", directory, len(gone), age / 86400)
    return gone


def _finish(proc: subprocess.Popen, part: Path, lib: Path) -> list[str]:
    """Wait for one compiler; move its library into place (atomically: parallel processes may race)."""
    _, err = proc.communicate()
    _RUNNING.discard(proc)
    if proc.returncode != 0:
        _LOG.debug("%s", err)
        return [lib.name]
    os.replace(part, lib)
    return []


@atexit.register
def stop_compilers() -> None:
    """Kill the compilers still running and their children (cc1, as, ...), at the process's exit (and before an
    ``os._exit``, which skips that): a build left in a thread (the planner's prebuild) does not outlive it."""
    for proc in list(_RUNNING):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:  # it ended meanwhile
            pass
