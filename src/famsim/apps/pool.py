"""The local worker processes that sweeps and multi-case runs share.

Workers are forked with famsim imported (and its compiled callbacks loaded, when the caller has
warmed them), answer no interrupt themselves (the parent ends them at once on Ctrl-C, SIGTERM or
SIGHUP) and return what the function returns; an exception in a worker is raised in the parent.
"""

from __future__ import annotations

import concurrent.futures as cf
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

from famsim.apps.outputs import INTERRUPTS, deferred_signals

T = TypeVar("T")
R = TypeVar("R")


def _worker_signals() -> None:
    """In a worker: the parent alone answers Ctrl-C and hang-ups (it ends the workers), and
    SIGTERM kills as usual (a forked worker would otherwise inherit the CLI's handler)."""
    for s in INTERRUPTS:
        signal.signal(s, signal.SIG_DFL if s == signal.SIGTERM else signal.SIG_IGN)


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Drop the runs not started and end the running ones now: an interrupted run neither waits
    for its workers nor leaves them behind."""
    procs = list((pool._processes or {}).values())  # no public handle before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(2.0)
        if p.is_alive():
            p.kill()
            p.join()


def processes(fn: Callable[[T], R], items: Iterable[T], workers: int, ordered: bool = False) -> Iterator[tuple[T, R]]:
    """(item, fn(item)) from ``workers`` local processes: as they finish, or in the order of
    ``items`` when ``ordered``. An interrupt, a worker's error or the caller closing the generator
    stops every worker at once."""
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_worker_signals)
    try:
        futures = {pool.submit(fn, item): item for item in items}
        for fut in (futures if ordered else cf.as_completed(futures)):
            yield futures[fut], fut.result()
    except BaseException:
        with deferred_signals():
            _stop(pool)
        raise
    pool.shutdown()
