"""How fast this machine is right now: a shared VM's speed drifts by a factor of up to 3 over a day
(host contention that the load average does not show, and that thread CPU time does not remove),
so the benchmarks print this reference beside their numbers; compare absolute speeds only at a
like reference (ratios measured side by side hold). ``timed`` is the benchmarks' one clock."""

from __future__ import annotations

import time


def reference_s() -> float:
    """Seconds of a fixed pure-Python loop (10 million additions): 0.33 s on this 2-core VM at its
    fastest."""
    t0, total = time.perf_counter(), 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - t0


def timed(fn) -> tuple[object, float, float]:
    """(fn(), wall s, CPU s of this thread): the thread's CPU time is what a loaded machine leaves
    intact, the wall time what a user waits."""
    w, c = time.perf_counter(), time.thread_time()
    out = fn()
    return out, time.perf_counter() - w, time.thread_time() - c
