"""``famsim fit``: scene keys identified from recordings, and the fitted scene.

Each recording (a data spec, or a famsim run CSV) is replayed through its case of the scene
(:mod:`famsim.fit.replay`); the named keys are fitted by least squares from the scene's values
(:mod:`famsim.fit.solve`). The output folder gets ``fitted.yaml`` (the scene with the fitted
values, which ``famsim run`` takes as it is), ``fit.json`` (estimates, 95 % intervals,
correlations, NRMSE of every signal before and after, on the fitted and on held-out
recordings), ``report.md`` and one figure per recording (measured, start and fitted signals and
the residuals). A fit that does not converge writes all of it, says so, and exits 1.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from matplotlib.figure import Figure

from famsim.apps.outputs import Mark, staged, writing
from famsim.config.scene import CaseConfig, Scene, parse_scene
from famsim.config.yamlfile import load_yaml, read_scene_text
from famsim.fit import replay as rp, solve
from famsim.fit.keys import FitKey
from famsim.measurements import Measured, data_spec, read_measurement

UNITS = {"x_act": (1e3, "mm"), "F_cell": (1.0, "N"), "P_A": (1e-6, "MPa"), "P_B": (1e-6, "MPa"),
         "u_cmd": (1.0, "V"), "P_fam": (1e-3, "kPa")}


def fit_mark(scene: Scene) -> Mark:
    return Mark("fit", scene.name)


def load_recordings(scene: Scene, paths: list[str], case_name: str | None) -> list[tuple[CaseConfig, Measured]]:
    """Each recording with its case: the spec's ``case``, else ``case_name``, else the first."""
    out = []
    for p in paths:
        spec = data_spec(p)
        name = spec.case or case_name
        case = scene.case(name) if name else scene.cases[0]
        out.append((case, read_measurement(spec, case.valve.u_max)))
    return out


def _tag(i: int, meas: Measured) -> str:
    return f"{i + 1}_{Path(meas.source.split(': ')[-1]).stem}"[:60]


@dataclasses.dataclass
class FitOutcome:
    result: solve.FitResult
    nrmse: dict  # recording -> signal -> {"start", "fitted"}
    holdout: dict


def run_fit(scene: Scene, recordings: list[tuple[CaseConfig, Measured]], keys: list[FitKey], out: Path,
            holdout: list[tuple[CaseConfig, Measured]] = (), workers: int | None = None, max_iter: int = 50,
            progress: Callable[[str], None] | None = None) -> FitOutcome:
    """Fit ``keys`` to ``recordings`` and write the output folder (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="famsim-fit-") as tmp:
        folder = Path(tmp)
        targets = [rp.Target.of(c, m, folder, _tag(i, m)) for i, (c, m) in enumerate(recordings)]
        held = [rp.Target.of(c, m, folder, "holdout_" + _tag(i, m)) for i, (c, m) in enumerate(holdout)]
        start = np.array([k.value(targets[0].case) for k in keys])
        with rp.Rollouts(targets, keys, workers) as ev:
            res = solve.least_squares(ev, [k.name for k in keys], start, np.array([k.lo for k in keys]),
                                      np.array([k.hi for k in keys]), max_iter=max_iter, progress=progress)
        before = rp.predictions(targets + held, keys, start)
        after = rp.predictions(targets + held, keys, res.value)
    nr = {tg.name: _nrmse(tg, b, a) for tg, b, a in zip(targets + held, before, after, strict=True)}
    outcome = FitOutcome(res, {k: v for k, v in nr.items() if not k.startswith("holdout_")},
                         {k[len("holdout_"):]: v for k, v in nr.items() if k.startswith("holdout_")})
    with staged(out, fit_mark(scene)) as tmp_out, writing(out):
        (tmp_out / "fitted.yaml").write_text(fitted_scene(scene, keys, res.value))
        parse_scene(load_yaml((tmp_out / "fitted.yaml").read_text(), "fitted.yaml"), str(tmp_out / "fitted.yaml"))
        doc = {"scene": scene.source, "recordings": [m.source for _, m in recordings],
               "holdout": [m.source for _, m in holdout], **res.as_dict(),
               "nrmse": outcome.nrmse, "nrmse_holdout": outcome.holdout}
        (tmp_out / "fit.json").write_text(json.dumps(doc, indent=2))
        (tmp_out / "report.md").write_text(report(scene, outcome, recordings, holdout))
        for tg, b, a in zip(targets + held, before, after, strict=True):
            figure(tg, b, a, tmp_out / f"fit_{tg.name}.png")
    return outcome


def _nrmse(tg: rp.Target, before: dict | None, after: dict | None) -> dict:
    out = {}
    for s, y in tg.measured.items():
        out[s] = {"start": None if before is None else rp.nrmse(before[s], y),
                  "fitted": None if after is None else rp.nrmse(after[s], y)}
    return out


def fitted_scene(scene: Scene, keys: list[FitKey], values: np.ndarray) -> str:
    """The scene's YAML with the fitted values in ``defaults`` and in every case that sets the key
    itself; relative files made absolute (the fitted scene lives elsewhere)."""
    data = load_yaml(read_scene_text(Path(scene.source)), scene.source)
    here = Path(scene.source).resolve().parent
    fitted = {k.name: (k, float(v)) for k, v in zip(keys, values, strict=True)}
    case0 = scene.cases[0]
    for k, v in fitted.values():
        case0 = k.set(case0, v)
    sections = [data.setdefault("defaults", {})] + list(data["cases"])
    for i, sec in enumerate(sections):
        for k, _ in fitted.values():
            node = sec
            for p in k.path[:-1]:
                if i > 0 and not isinstance(node.get(p), dict):
                    node = None
                    break
                node = node.setdefault(p, {})
            if node is None or (i > 0 and k.path[-1] not in node):
                continue
            leaf = getattr(_section(case0, k.path[:-1]), k.path[-1])
            node[k.path[-1]] = list(leaf) if isinstance(leaf, tuple) else leaf
        for name in ("load", "pressure", "controller"):
            f = (sec.get(name) or {}).get("file") if isinstance(sec.get(name), dict) else None
            if f and not Path(f).is_absolute() and (here / f).exists():
                sec[name]["file"] = str((here / f).resolve())
    data["name"] = f"{scene.name}_fitted"
    lines = ", ".join(f"{n} = {v:.6g}" for n, (_, v) in fitted.items())
    data["description"] = (str(data.get("description", "")).strip() + f" Fitted by famsim fit: {lines}.").strip()
    return yaml.safe_dump(data, sort_keys=False, width=100)


def _section(case: CaseConfig, path: tuple[str, ...]):
    v = case
    for p in path:
        v = getattr(v, p)
    return v


def _fmt(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.5g}"


def report(scene: Scene, o: FitOutcome, recordings, holdout) -> str:
    r = o.result
    lines = [f"# famsim fit of {scene.name}", "",
             f"{len(recordings)} recording(s): " + ", ".join(m.source for _, m in recordings),
             f"{r.n_residuals} residuals, {r.iterations} iterations, {r.evaluations} rollouts, {r.wall_s:.1f} s; "
             f"solver: {r.status}; " + ("converged" if r.converged else "**did not converge**"),
             f"cost {r.cost_start:.6g} -> {r.cost:.6g}; residual sigma {r.s:.3g} (1 = down to the noise)", "",
             "| key | start | estimate | 95 % interval | identified |", "|---|---|---|---|---|"]
    for i, n in enumerate(r.names):
        lo, hi = r.ci95[i]
        ok = "yes" if n not in r.unidentified else f"**no**: {r.unidentified[n]}"
        lines.append(f"| `{n}` | {_fmt(r.start[i])} | {_fmt(r.value[i])} | {_fmt(lo)} .. {_fmt(hi)} | {ok} |")
    lines += ["", "Correlations:", "", "| | " + " | ".join(f"`{n}`" for n in r.names) + " |",
              "|---" * (len(r.names) + 1) + "|"]
    for i, n in enumerate(r.names):
        lines.append(f"| `{n}` | " + " | ".join("-" if math.isnan(c) else f"{c:+.3f}" for c in r.corr[i]) + " |")
    for title, table in (("NRMSE (of the range), fitted recordings", o.nrmse),
                         ("NRMSE (of the range), held-out recordings", o.holdout)):
        if not table:
            continue
        lines += ["", title + ":", "", "| recording | signal | start | fitted |", "|---|---|---|---|"]
        for rec, sigs in table.items():
            for s, v in sigs.items():
                lines.append(f"| {rec} | {s} | {_pct(v['start'])} | {_pct(v['fitted'])} |")
    return "\n".join(lines) + "\n"


def _pct(v: float | None) -> str:
    return "diverged" if v is None else f"{100 * v:.3g} %"


def figure(tg: rp.Target, before: dict | None, after: dict | None, path: Path) -> None:
    """Each compared signal: measured, start and fitted simulation; under it the fitted residual."""
    sigs = list(tg.measured)
    fig = Figure(figsize=(4.2 * len(sigs), 5.2))
    axes = fig.subplots(2, len(sigs), squeeze=False, gridspec_kw={"height_ratios": [2.2, 1]}, sharex=True)
    for j, s in enumerate(sigs):
        f, unit = UNITS.get(s, (1.0, "SI"))
        ax, axr = axes[0, j], axes[1, j]
        y = tg.measured[s]
        ax.plot(tg.t, f * y, color="0.6", lw=1.6, label="measured")
        if before is not None:
            ax.plot(tg.t, f * before[s][: len(y)], color="tab:blue", lw=0.9, ls=":", label="start")
        if after is not None:
            ax.plot(tg.t, f * after[s][: len(y)], color="tab:red", lw=0.9, ls="--", label="fitted")
            axr.plot(tg.t, f * (after[s][: len(y)] - y), color="tab:red", lw=0.6)
        ax.set_title(f"{s} ({unit})", fontsize=9)
        axr.set_ylabel(f"fitted \u2212 measured ({unit})", fontsize=8)
        axr.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        axr.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{tg.name}: recording vs. simulation", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def print_result(o: FitOutcome, file=sys.stdout) -> None:
    r = o.result
    width = max(len(n) for n in r.names)
    print(f"{'key':<{width}}  {'start':>11} {'estimate':>11}  {'95 % interval':>25}  identified", file=file)
    for i, n in enumerate(r.names):
        lo, hi = r.ci95[i]
        ok = "yes" if n not in r.unidentified else f"NO: {r.unidentified[n]}"
        print(f"{n:<{width}}  {_fmt(r.start[i]):>11} {_fmt(r.value[i]):>11}  {_fmt(lo):>11} .. {_fmt(hi):<11}  {ok}",
              file=file)
    for title, table in (("fitted", o.nrmse), ("held out", o.holdout)):
        for rec, sigs in table.items():
            parts = ", ".join(f"{s} {_pct(v['start'])} -> {_pct(v['fitted'])}" for s, v in sigs.items())
            print(f"NRMSE {title} {rec}: {parts}", file=file)
