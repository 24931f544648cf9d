"""The summary of one case: its inputs and every metric, as summary.json and sweeps store it."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from famsim.config.scene import CaseConfig, is_plugin
from famsim.metrics.expect import evaluate
from famsim.metrics.linear import linearized
from famsim.metrics.response import delay_s, emulation_metrics, final_value, response_metrics
from famsim.metrics.sinusoid import sine_metrics
from famsim.metrics.warnings import case_warnings, still_band
from famsim.model.build import is_limb
from famsim.records import Record
from famsim.sim.task import angle_target


def input_kind(case: CaseConfig) -> str:
    """What drives the case, which decides the metrics that mean something for it: ``step``
    (a pressure step or ramp: step-response metrics), ``sine`` (a pressure sine or a sine task:
    gain and phase at its frequency), ``task`` (a task of steps) or ``profile``."""
    if case.task.type != "none":
        return "sine" if case.task.type == "sine" else "task"
    return {"step": "step", "ramp": "step", "sine": "sine"}.get(case.pressure.type, "profile")


def drive_frequency(case: CaseConfig) -> float:
    """The frequency of a ``sine`` case's drive (Hz)."""
    return case.task.frequency_hz if case.task.type == "sine" else case.pressure.frequency_hz


def input_metrics(case: CaseConfig, rec: Record) -> dict:
    """The metrics of the case's kind of input (:func:`input_kind`): ``desired`` and ``actual``
    step-response metrics for steps, ``sine`` (x_act against x_des at the drive frequency) for
    sines, nothing more for profiles and step tasks (their emulation and task metrics say it)."""
    kind, t = input_kind(case), rec["t"]
    if kind == "step":
        p, still = case.pressure, still_band(case)
        t0 = p.t0 if p.type == "step" else None  # a ramp's peak time is no half period
        return {"desired": response_metrics(t, rec["x_des"], still, t0),
                "actual": response_metrics(t, rec["x_act"], still, t0)}
    if kind == "sine":
        t0 = 0.0 if case.task.type != "none" else case.pressure.t0
        return {"sine": sine_metrics(t, rec["x_act"], rec["x_des"], drive_frequency(case), t0)}
    return {}


def case_summary(case: CaseConfig, rec: Record) -> dict:
    """The summary.json entry of one case, its acceptance bounds evaluated (``expectations``)."""
    t = rec["t"]
    entry = {
        "name": case.name,
        "input": input_kind(case),
        "load": load_summary(case, final_value(rec["x_des"])),
        "controller": controller_summary(case),
        "cylinder_model": case.cylinder.model,
        "pressure": pressure_summary(case),
        **input_metrics(case, rec),
        "emulation": emulation_metrics(t, rec["x_act"], rec["x_des"]),
        # How far the piston lags the emulated load it is told to follow (position loop alone).
        "tracking_delay_ms": 1e3 * delay_s(t, rec["x_act"], rec["x_ref"]),
        "hit_end_stop": rec.hit_end_stop,
        "warnings": case_warnings(case, rec),  # what the numbers cannot mean (metrics.warnings)
        **task_summary(case, rec),
        **({"bridge": rec.bridge} if rec.bridge is not None else {}),
        "sim_time_s": float(t[-1]),
        "wall_s": rec.wall_s,
        "wall_desired_s": rec.wall_desired_s,
    }
    entry["expectations"] = evaluate(entry, case.expect)
    return entry


def task_summary(case: CaseConfig, rec: Record) -> dict:
    """Bundles and tasks: joint tracking error (emulated and desired), recruitment, energy."""
    out: dict = {}
    if case.task.type != "none":
        t = rec["t"]
        target = np.array([angle_target(case.task, tk) for tk in t])
        nq, q = rec.limb_qpos.shape[1] // 2, rec.task_qadr
        settled = t >= min(1.0, 0.25 * t[-1])  # after the first approach
        rms = lambda a: float(np.degrees(np.sqrt(np.mean((a - target)[settled] ** 2))))  # noqa: E731
        out["task"] = {"type": case.task.type, "joint": case.task.joint, "recruitment": case.bundle.recruitment,
                       "tracking_rms_deg_actual": rms(rec.limb_qpos[:, q]),
                       "tracking_rms_deg_desired": rms(rec.limb_qpos[:, nq + q]),
                       "mean_active_mus": float(np.mean(rec.active_mus))}
    if rec.energy is not None:
        out["energy"] = rec.energy
    return out


def pressure_summary(case: CaseConfig) -> dict:
    """The pressure input's fields; ``input`` and ``force_amplitude`` only for a clevis force."""
    out = asdict(case.pressure)
    if not case.pressure.force_input:
        del out["input"], out["force_amplitude"]
    return out


def controller_summary(case: CaseConfig) -> dict:
    """The controller's fields; ``params`` only for a plug-in, ``bridge`` only for an external one."""
    out = asdict(case.controller)
    if not out["params"]:
        del out["params"]
    if case.controller.type == "external":
        out["bridge"] = asdict(case.bridge)
    return out


def load_summary(case: CaseConfig, x_op: float) -> dict:
    """The load's fields as fit its type (a limb has a file and FAM path, not m, k, zeta; a
    plug-in its class and params)."""
    load = case.load
    if is_plugin(load.type):
        return {"type": load.type, "params": load.params}
    if is_limb(case):
        return {"type": "mjcf", "file": load.file, "origin": load.origin, "via": list(load.via),
                "insertion": load.insertion, "tendon": load.tendon, "rest_key": load.rest_key}
    return {"type": "mass_spring_damper", "m": load.m, "k": load.k, "zeta": load.zeta, "c": load.c,
            **linearized(case, x_op)}


def pressure_text(case: CaseConfig) -> str:
    """The pressure input in words with units: ``sine 206.8 +- 50 kPa at 1 Hz``."""
    p = case.pressure
    if p.type == "profile":
        return f"pressure profile {Path(p.file).name}"
    if p.type == "sine":
        return f"sine {p.value / 1e3:g} \u00b1 {p.amplitude / 1e3:g} kPa at {p.frequency_hz:g} Hz"
    if p.type == "ramp":
        return f"ramp to {p.value / 1e3:g} kPa over {p.ramp_time:g} s"
    return f"step to {p.value / 1e3:g} kPa"


def load_title(case: CaseConfig) -> str:
    """A figure's title for the case: its load with units, controller and input."""
    load = case.load
    if case.task.type != "none":
        return (f"{case.name}: {Path(load.file).stem}, {case.task.type} {case.task.joint} task, "
                f"{case.bundle.recruitment} recruitment")
    if is_limb(case):
        return f"{case.name}: {Path(load.file).stem} ({case.controller.type}, {pressure_text(case)})"
    if is_plugin(load.type):
        return f"{case.name}: {load.type.rpartition(':')[2]} ({case.controller.type}, {pressure_text(case)})"
    return (f"{case.name}: m = {load.m:g} kg, k = {load.k:g} N/m, \u03b6 = {load.zeta:g} "
            f"({case.controller.type})")


def json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj
