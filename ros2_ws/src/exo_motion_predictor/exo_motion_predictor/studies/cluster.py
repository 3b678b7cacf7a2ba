"""Where an assist-design study's solves run: a Dask cluster, or this process.

One Dask task per case on a ``dask.distributed`` cluster: by default a ``LocalCluster`` of worker processes
(one per core, one thread each), or an existing cluster given by its scheduler address (``tcp://HOST:PORT``).
Each worker process keeps the core's process-local caches (the NLP is built once per process and re-solved for
every task). Without a client (``scheduler="synchronous"``) the cases run in this process instead (debugging,
profiling).

The warm-start tree (studies/policy.py) is the task graph: a case is submitted when the case it warm-starts from
has finished, with that case's outcome. A lost worker's case is retried once; a case lost twice is a failed
record, and its children start cold.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
import time
from typing import Any, Callable, Iterator, Sequence

from ..lift.results import Prediction
from .grid import Case, StudyError
from .policy import CaseJob, failure_record, solve_case, solve_from_neighbour
from .store import CaseOutcome

SYNCHRONOUS = "synchronous"


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def check_scheduler(scheduler: str | None) -> None:
    """StudyError unless `scheduler` is None (a new local cluster), SYNCHRONOUS or a scheduler address."""
    if scheduler is None or scheduler == SYNCHRONOUS:
        return
    if not isinstance(scheduler, str) or not re.fullmatch(r"(tcp|tls|ws|wss|ucx|inproc)://\S+", scheduler):
        raise StudyError(f"scheduler must be an address like tcp://HOST:PORT (or '{SYNCHRONOUS}'), "
                         f"got {scheduler!r}")


@contextlib.contextmanager
def _quiet_dask():
    """Keep Dask's logging to errors (the progress bar is the output)."""
    names = ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.worker",
             "distributed.core", "distributed.comm", "tornado", "bokeh")
    old = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.ERROR)
    try:
        yield
    finally:
        for n, lvl in old.items():
            logging.getLogger(n).setLevel(lvl)


@contextlib.contextmanager
def open_client(scheduler: str | None = None, n_workers: int | None = None, connect_timeout: float = 10.0,
                dashboard: bool = False):
    """A dask.distributed Client: to the scheduler at `scheduler` (tcp://HOST:PORT), or to a new LocalCluster
    of `n_workers` processes (default: one per core) with one thread each. StudyError if unreachable."""
    import dask
    from distributed import Client, LocalCluster

    check_scheduler(scheduler)
    cfg = {"distributed.scheduler.worker-ttl": None, "distributed.admin.tick.limit": "1h",
           "distributed.worker.daemon": False, "distributed.scheduler.work-stealing": True}
    with _quiet_dask(), dask.config.set(cfg):
        if scheduler is None:
            n = _default_workers() if n_workers is None else n_workers
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":8787" if dashboard else None, silence_logs=logging.ERROR)
            client = Client(cluster)
            try:
                if dashboard:
                    print(f"Dask dashboard: {client.dashboard_link}", flush=True)
                yield client
            finally:
                client.close()
                cluster.close()
            return
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError) as exc:
            raise StudyError(f"cannot reach the Dask scheduler at {scheduler} within {connect_timeout:g} s "
                             f"({type(exc).__name__}: {exc})") from None
        try:
            try:
                client.wait_for_workers(1, timeout=connect_timeout)
            except (OSError, TimeoutError):
                raise StudyError(f"the Dask scheduler at {scheduler} has no workers") from None
            missing = {w: ok for w, ok in client.run(_has_core).items() if not ok}
            if missing:
                raise StudyError(f"exo_motion_predictor is not importable on the workers {', '.join(missing)} "
                                 f"of {scheduler}: install it there")
            yield client
        finally:
            client.close()


def _has_core() -> bool:
    import importlib.util

    return importlib.util.find_spec("exo_motion_predictor.lift.solve") is not None


def solve_tree(client: Any, todo: Sequence[Case], jobs: dict[str, CaseJob],
               sources: dict[str, Case | Prediction | None], record: Callable[[CaseOutcome], None]) -> int:
    """Solve `todo` on the Dask `client` (None: in this process, in order), each case from its warm start
    (`sources`, studies.policy.warm_sources), calling `record` with each outcome as it arrives. Returns the number
    of workers."""
    if client is None:
        outcomes: dict[str, CaseOutcome] = {}
        for n, c in enumerate(todo):
            src = sources[c.id]
            outcomes[c.id] = solve_case(jobs[c.id], outcomes.get(src.id) if isinstance(src, Case) else src)
            record(outcomes[c.id])
            needed = {s.id for later in todo[n + 1:] if isinstance(s := sources[later.id], Case)}
            for other in [o for o in outcomes if o not in needed]:  # keep only later warm starts
                outcomes.pop(other)
        return 1
    with _quiet_dask():
        info = client.scheduler_info(n_workers=-1) if _accepts_n_workers(client) else client.scheduler_info()
        _run_on_dask(client, todo, jobs, sources, record)
    return len(info["workers"])


def _accepts_n_workers(client: Any) -> bool:
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False


def _run_on_dask(client: Any, todo: Sequence[Case], jobs: dict[str, CaseJob],
                 sources: dict[str, Case | Prediction | None], record: Callable[[CaseOutcome], None]) -> None:
    """Submit the cases whose warm start is known at once, and each other case when its parent has finished,
    with the parent's outcome: a parent that failed, even by losing its worker, leaves its children a cold start
    instead of failing them."""
    from distributed import as_completed

    token = hashlib.sha256(f"{time.time_ns()}-{os.getpid()}".encode()).hexdigest()[:8]
    children: dict[str, list[Case]] = {}
    for c in todo:
        src = sources[c.id]
        if isinstance(src, Case):
            children.setdefault(src.id, []).append(c)
    by_key: dict[str, Case] = {}
    submitted: list[Any] = []
    pending = as_completed()

    def submit(c: Case, previous: Any) -> None:
        fut = client.submit(solve_case, jobs[c.id], previous, key=f"case-{c.id}-{token}", pure=False, retries=1)
        by_key[fut.key] = c
        submitted.append(fut)
        pending.add(fut)

    try:
        for c in todo:
            if not isinstance(sources[c.id], Case):
                submit(c, sources[c.id])
        for fut in pending:
            c = by_key[fut.key]
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost twice (solve_case itself never raises)
                outcome = CaseOutcome(c, failure_record(c, "error", f"{type(exc).__name__}: {exc}",
                                                        time.perf_counter()))
            record(outcome)
            fut.release()
            for child in children.pop(c.id, []):
                submit(child, outcome)
    except BaseException:
        client.cancel(submitted, force=True)
        raise


def solve_starts(client: Any, proposals: Sequence[tuple[Case, Case, Prediction]],
                 jobs: dict[str, CaseJob]) -> Iterator[CaseOutcome]:
    """The outcomes of one round's neighbour starts, as they finish (on Dask, or in this process)."""
    if client is None:
        for c, nb, src in proposals:
            yield solve_from_neighbour(jobs[c.id], nb, src)
        return
    from distributed import as_completed

    futures = {client.submit(solve_from_neighbour, jobs[c.id], nb, src, pure=False, retries=1): c
               for c, nb, src in proposals}
    try:
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost twice: the case stays as it was
                c = futures[fut]
                yield CaseOutcome(c, failure_record(c, "error", f"{type(exc).__name__}: {exc}", time.perf_counter()))
            fut.release()
    except BaseException:
        client.cancel(list(futures), force=True)
        raise


__all__ = ("SYNCHRONOUS", "check_scheduler", "open_client", "solve_starts", "solve_tree")
