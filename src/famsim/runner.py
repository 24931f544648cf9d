"""Headless runs of a scene: simulate each case, compute metrics, write the output folder.

Outputs go to a temporary sibling folder that is renamed onto the destination only when every
case has finished, so a failed or interrupted run leaves no half-written folder behind.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from famsim.analysis import delay_s, emulation_metrics, linearized, response_metrics
from famsim.plots import bundle_figure, case_figure, overview_figure
from famsim.scene import CaseConfig, Scene
from famsim.sim import COLUMNS, Record, Simulation


def case_summary(case: CaseConfig, rec: Record) -> dict:
    """The summary.json entry of one case."""
    t = rec["t"]
    desired = response_metrics(t, rec["x_des"])
    return {
        "name": case.name,
        "load": load_summary(case, desired["x_ss"]),
        "controller": asdict(case.controller),
        "cylinder_model": case.cylinder.model,
        "pressure": asdict(case.pressure),
        "desired": desired,
        "actual": response_metrics(t, rec["x_act"]),
        "emulation": emulation_metrics(t, rec["x_act"], rec["x_des"]),
        # How far the piston lags the emulated load it is told to follow (position loop alone).
        "tracking_delay_ms": 1e3 * delay_s(t, rec["x_act"], rec["x_ref"]),
        "hit_end_stop": rec.hit_end_stop,
        **task_summary(case, rec),
        "sim_time_s": float(t[-1]),
        "wall_s": rec.wall_s,
        "wall_desired_s": rec.wall_desired_s,
    }


def task_summary(case: CaseConfig, rec: Record) -> dict:
    """Bundles and tasks: joint tracking error (emulated and desired), recruitment, energy."""
    out: dict = {}
    if case.task.type != "none":
        from famsim.task import angle_target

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


def load_summary(case: CaseConfig, x_op: float) -> dict:
    """The load's fields as fit its type (a limb has a file and FAM path, not m, k, zeta)."""
    load = case.load
    if load.type == "mjcf":
        return {"type": "mjcf", "file": load.file, "origin": load.origin, "via": list(load.via),
                "insertion": load.insertion, "tendon": load.tendon, "rest_key": load.rest_key}
    return {"type": "mass_spring_damper", "m": load.m, "k": load.k, "zeta": load.zeta, "c": load.c,
            **linearized(case, x_op)}


def load_title(case: CaseConfig) -> str:
    load = case.load
    if case.task.type != "none":
        return (f"{case.name}: {Path(load.file).stem}, {case.task.type} {case.task.joint} task, "
                f"{case.bundle.recruitment} recruitment")
    if load.type == "mjcf":
        return f"{case.name}: {Path(load.file).stem} ({case.controller.type}, {case.pressure.type})"
    return f"{case.name}: m={load.m:g} k={load.k:g} zeta={load.zeta:g} ({case.controller.type})"


def json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def write_csv(rec: Record, path: Path) -> None:
    np.savetxt(path, rec.data, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.9g")


def run_scene(scene: Scene, out: Path, cases: list[CaseConfig] | None = None,
              on_case: Callable[[dict], None] | None = None, figures: bool = True,
              record: bool = False) -> dict:
    """Run ``cases`` (default: all of the scene) and write ``out`` atomically; return the summary."""
    cases = list(scene.cases if cases is None else cases)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        entries, items = [], []
        for case in cases:
            sim = Simulation(case)
            rec = sim.run()
            entry = case_summary(case, rec)
            if record:  # states for `famsim view --replay`
                from famsim.viewer import save_recording

                save_recording(tmp / f"{case.name}.npz", case, rec.data, sim.pressure, sim.dt, rec.limb_qpos)
            entries.append(entry)
            write_csv(rec, tmp / f"{case.name}.csv")
            nrmse = entry["emulation"]["nrmse"]
            title = load_title(case)
            if figures:
                case_figure(rec, title, nrmse, tmp / f"{case.name}.png")
                if rec.mu_pressure is not None:
                    bundle_figure(rec, title, rec.energy, tmp / f"{case.name}_bundle.png")
            items.append((f"{case.name} ({case.controller.type})", rec, nrmse))
            if on_case:
                on_case(entry)
        if figures:
            overview_figure(items, scene.name, tmp / "overview.png")
        summary = json_safe({"scene": scene.name, "source": scene.source, "cases": entries})
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        _replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return summary


def _replace_dir(new: Path, dest: Path) -> None:
    """Move ``new`` onto ``dest``, replacing a previous run's folder only at the very end."""
    if dest.exists():
        old = dest.with_name(f".{dest.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        dest.rename(old)
        new.rename(dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        new.rename(dest)
