"""Timing helpers shared by the pytest benchmarks and the comparison script.

* :func:`pedantic` runs ``benchmark.pedantic`` (warm-up rounds first, then timed rounds) and adds
  the tail percentiles that pytest-benchmark does not report (p90, p99 [s]) and the sizes of the
  scene to ``benchmark.extra_info``, so that they land in the ``--benchmark-json`` file.
* :func:`step_times` times single calls with ``time.perf_counter_ns`` after a warm-up, for
  scripts that run outside pytest.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

#: Tail percentiles reported next to pytest-benchmark's median and quartiles.
PERCENTILES = (90, 99)


def percentiles(samples_s) -> dict[str, float]:
    """Median and tail percentiles [s] of per-call times [s]."""
    data = np.asarray(samples_s, float)
    out = {"median_s": float(np.median(data))}
    out.update({f"p{p}_s": float(np.percentile(data, p)) for p in PERCENTILES})
    return out


def pedantic(benchmark, fn: Callable[[], object], *, rounds: int, warmup_rounds: int,
             iterations: int = 1, **extra_info):
    """``benchmark.pedantic(fn, ...)`` plus percentiles and ``extra_info``; returns fn's result."""
    benchmark.extra_info.update(extra_info)
    result = benchmark.pedantic(fn, rounds=rounds, warmup_rounds=warmup_rounds,
                                iterations=iterations)
    metadata = getattr(benchmark, "stats", None)
    data = getattr(getattr(metadata, "stats", None), "data", None)
    if data:
        benchmark.extra_info.update(percentiles(data))
    return result


def median_of(benchmark) -> float | None:
    """The median [s] of a finished benchmark (None when benchmarks are disabled)."""
    metadata = getattr(benchmark, "stats", None)
    data = getattr(getattr(metadata, "stats", None), "data", None)
    return float(np.median(data)) if data else None


def step_times(fn: Callable[[], object], *, rounds: int, warmup_rounds: int) -> np.ndarray:
    """Per-call wall times [s] of ``rounds`` calls of fn after ``warmup_rounds`` untimed calls."""
    for _ in range(warmup_rounds):
        fn()
    times = np.empty(rounds)
    clock = time.perf_counter_ns
    for i in range(rounds):
        start = clock()
        fn()
        times[i] = clock() - start
    return times * 1e-9
