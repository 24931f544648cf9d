"""Many runs at once, on threads: the compiled tick loop releases the GIL (``nogil``), so each
thread's run goes on while the others' do.

MuJoCo 4.0.1 ships no ``mujoco.batch``, and ``mujoco.rollout`` steps open-loop controls given in
advance: the admittance loop computes each tick's valve command from that tick's load-cell
reading, and famsim's physics is in process-global callbacks that read their parameters from each
model's ``actuator_user``, so threads over the compiled loop are the batch here.

Runs that differ only in their controller's gains and type (a Kp x Ki sweep) share one
:class:`Simulation` per thread: it is rebuilt only when the rest of the case changes, and every
run starts from :meth:`Simulation.reset` with the case's own controller. Runs whose desired twin
is the same (same FAM, load, pressure input, step and rate: any rig, controller or sensor) share
its run (:meth:`Simulation.desired`), made once per batch: the twin is about 40 % of a run's
cost. Each run gives the same bits as ``Simulation(case).run()`` alone, at any number of threads
(tests/test_batch.py).
"""

from __future__ import annotations

import dataclasses
import json
import queue
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from famsim.config.scene import (BridgeConfig, CaseConfig, ControllerConfig, CylinderConfig, FrictionConfig,
                                 SensorConfig, ValveConfig)
from famsim.errors import DivergenceError
from famsim.records import Record
from famsim.sim import compiled
from famsim.sim.simulation import Halted, Simulation


def supports(case: CaseConfig) -> bool:
    """Whether a thread runs this case in parallel with the others: the compiled loop's cases.
    Any other runs too, in the Python loop, which holds the GIL (one at a time)."""
    return compiled.supports(case)


def _structure(case: CaseConfig) -> str:
    """The case without what :meth:`Simulation.set_controller` changes on a built simulation
    (the built-ins' type and gains; the rate sets the step and stays) or what no run reads."""
    ctl = ControllerConfig(rate_hz=case.controller.rate_hz)
    return json.dumps(dataclasses.asdict(dataclasses.replace(case, controller=ctl, expect={})),
                      sort_keys=True, default=str)


def _twin(case: CaseConfig) -> str:
    """The case without what the desired twin does not depend on: the rig (cylinder, valve,
    friction, sensors), the controller but its rate, the bridge, the bounds, the name."""
    bare = dataclasses.replace(case, name="", cylinder=CylinderConfig(), valve=ValveConfig(),
                               friction=FrictionConfig(), sensors=SensorConfig(),
                               controller=ControllerConfig(rate_hz=case.controller.rate_hz),
                               bridge=BridgeConfig(), expect={})
    return json.dumps(dataclasses.asdict(bare), sort_keys=True, default=str)


class _Twins:
    """The desired twins' runs of a batch, each run once, by the first thread that needs it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._runs: dict[str, list] = {}

    def get(self, case: CaseConfig, sim: Simulation) -> compiled.Desired:
        with self._lock:
            entry = self._runs.setdefault(_twin(case), [threading.Lock(), None])
        with entry[0]:
            if entry[1] is None:
                entry[1] = sim.desired()
            return entry[1]


def _reusable(case: CaseConfig) -> bool:
    return supports(case) and not case.controller.params


class _Worker:
    """One thread's simulation, kept while the cases it is given share its structure; compiled
    runs read their twin from ``twins``."""

    def __init__(self, twins: _Twins, halt: np.ndarray) -> None:
        self.twins, self.halt = twins, halt
        self.key: str | None = None
        self.sim: Simulation | None = None

    def run(self, case: CaseConfig) -> Record:
        key = _structure(case) if _reusable(case) else None
        if key is None or key != self.key:
            self.close()
            self.sim = Simulation(case)
            self.sim.halt = self.halt
            self.key = key
        else:
            self.sim.set_controller(case.controller)
        try:
            if key is None:
                return self.sim.run()
            if not compiled.shares_twin(case):  # a limb's or a task's twin is stepped in its run
                return self.sim.run()
            return self.sim.run(self.twins.get(case, self.sim))
        finally:
            if key is None:
                self.close()

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
        self.sim, self.key = None, None


def record_or_error(case: CaseConfig, record: Record | None, error: DivergenceError | None) -> Any:
    """The default of :func:`imap`'s ``then``: the record, or the run's DivergenceError."""
    return record if error is None else error


def imap(cases: Sequence[CaseConfig], threads: int = 1,
         then: Callable[[CaseConfig, Record | None, DivergenceError | None], Any] = record_or_error,
         ) -> Iterator[tuple[int, Any]]:
    """(index into ``cases``, ``then(case, record, error)``) as runs finish, ``threads`` at once.

    ``then`` runs in the worker thread (a summary of the record, say), so the record need not
    outlive it. A DivergenceError is a result (``record`` None); any other error stops the batch
    and is raised here. Closing the iterator early (an interrupt) halts the compiled runs under
    way within a tick (a Python-loop run finishes) and starts no more."""
    todo: queue.SimpleQueue = queue.SimpleQueue()
    for i, case in enumerate(cases):
        todo.put((i, case))
    done: queue.SimpleQueue = queue.SimpleQueue()
    halt = np.zeros(1, dtype=np.int8)  # set: the compiled runs under way stop within a tick
    twins = _Twins()

    def work() -> None:
        worker = _Worker(twins, halt)
        try:
            while not halt[0]:
                try:
                    i, case = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    rec, err = worker.run(case), None
                except DivergenceError as exc:
                    rec, err = None, exc
                done.put((i, then(case, rec, err), None))
        except Halted:
            pass
        except BaseException as exc:  # noqa: BLE001 -- handed to the caller's thread
            done.put((-1, None, exc))
        finally:
            worker.close()

    pool = [threading.Thread(target=work, daemon=True, name=f"famsim-batch-{k}")
            for k in range(max(1, min(threads, len(cases))))]
    for t in pool:
        t.start()
    try:
        for _ in range(len(cases)):
            while True:
                try:
                    i, result, exc = done.get(timeout=0.1)  # a timeout: signals reach the main thread
                    break
                except queue.Empty:
                    if not any(t.is_alive() for t in pool) and done.empty():
                        raise RuntimeError("batch workers ended early") from None
            if exc is not None:
                raise exc
            yield i, result
    finally:
        halt[0] = 1
        for t in pool:
            t.join()


def run_many(cases: Sequence[CaseConfig], threads: int = 1,
             then: Callable[[CaseConfig, Record | None, DivergenceError | None], Any] = record_or_error,
             ) -> list[Any]:
    """``then(case, record, error)`` of every case, in the order of ``cases`` (:func:`imap`)."""
    out: list[Any] = [None] * len(cases)
    for i, result in imap(cases, threads, then):
        out[i] = result
    return out
