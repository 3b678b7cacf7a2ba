"""How the benchmarks time a call: shared by bench_dynamics.py, bench_oracle.py and the biorbd-casadi peer
(benchmarks/peers/biorbd_peer.py, which runs in its own venv: so this module imports nothing of the project)."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def per_call(fn: Callable[[], object], seconds: float, samples: int = 15) -> float:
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
