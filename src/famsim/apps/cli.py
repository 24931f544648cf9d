"""Command line.

``famsim run [SCENE] [--out DIR] [--case NAME] [--controller pi|pi_ff|external] [--set KEY=VALUE ...] [--workers N]``
``famsim sweep SCENE --set KEY=VALUES [--set ...] [--case NAME] [--workers N] [--out DIR]``
``famsim view [SCENE] [--case NAME] [--controller ...] [--host 127.0.0.1] [--port 8080] [--replay FILE]``
``famsim characterize SCENE [--case NAME] [--out DIR]``
``famsim frf SCENE [--case NAME] [--controller pi|pi_ff] [--set KEY=VALUE] [--band F1:F2]
[--excitation chirp|multisine|steps] [--input pressure|force] [--amplitude PA|N] [--out DIR]``
``famsim compare SCENE --data SPEC|CSV [--data ...] [--case NAME] [--closed] [--out DIR]``
``famsim fit SCENE --data SPEC|CSV [--data ...] --fit KEY[=LO:HI][,KEY...] [--holdout SPEC|CSV]
[--case NAME] [--workers N] [--max-iter N] [--out DIR]``

run and view also take the external controller's ``--bridge udp://HOST:PORT``, ``--realtime``,
``--bridge-timeout S``, ``--max-misses N`` and ``--bridge-wait S`` (the scene's ``bridge:``).

run and sweep also take ``--expect KEY<=VALUE`` and ``--junit FILE`` (famsim.apps.gate). Exit
status: 0 done (every acceptance bound held), 1 a bound or a run failed, 2 bad input, 128 + N
ended by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP, 141 stdout's reader gone).
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import os
import select
import signal
import sys
import time
from pathlib import Path
from typing import NoReturn

# MuJoCo chooses its offscreen GL backend at import: EGL works headless, on a CPU too (--video).
os.environ.setdefault("MUJOCO_GL", "egl")

from famsim import __version__
from famsim.apps import gate
from famsim.apps.budget import check_run, check_sweep, check_sweep_size
from famsim.apps.characterize import characterize_scene
from famsim.apps.compare import compare_mark, rows as compare_rows, run_compare
from famsim.apps.fit import fit_mark, load_recordings, print_result, run_fit
from famsim.apps.outputs import INTERRUPTS, Mark, check_out, default_out
from famsim.apps.runner import run_mark, run_scene
from famsim.apps.ranking import Rank, best_lines
from famsim.apps.sweep import expand, finished, ranking_figure, run_sweep
from famsim.apps.table import LEGEND, Table
from famsim.config.paths import data_root, is_file, scene_path
from famsim.config.scene import (EXCITATIONS, BridgeConfig, CaseConfig, Scene, build, load_scene,
                                  with_overrides)
from famsim.config.values import parse_sets
from famsim.errors import DivergenceError, FamsimError, OutputError, SceneError
from famsim.fit.keys import parse_keys
from famsim.fit.solve import FitFailed
from famsim.model.checks import check_scene
from famsim.records import load_recording
from famsim.sim.simulation import check_plugins

DEFAULT_SCENE = "paper_table1.yaml"


def _scene_file(arg: str | None) -> Path:
    """A scene path as given, else the shipped one of that name (``scenes/arm_1dof.yaml`` or
    ``arm_1dof.yaml`` work from any folder, installed editable or from a wheel)."""
    if arg is None:
        return scene_path(DEFAULT_SCENE)
    path = Path(arg)
    if is_file(path) or path.is_absolute():
        return path
    for candidate in (data_root() / path, data_root() / "scenes" / path):
        if is_file(candidate):
            return candidate
    return path


def _task_row(e: dict, indent: int) -> str:
    """A second line for bundle tasks: tracking error, recruitment and energy."""
    parts = []
    if "task" in e:
        t = e["task"]
        parts.append(f"{t['recruitment']} recruitment: tracking RMS {t['tracking_rms_deg_actual']:.2f} deg "
                     f"(desired {t['tracking_rms_deg_desired']:.2f}), mean active MUs {t['mean_active_mus']:.2f}")
    if "energy" in e:
        b = e["energy"]["bundle"]
        parts.append(f"supplied {b['supplied']:.2f} J, throttled {b['throttling']:.2f} J, mechanical "
                     f"{b['mech_work_positive']:.3f} J, efficiency {100 * b['efficiency']:.2f} %")
    return ("\n" + " " * indent + "; ".join(parts)) if parts else ""


def _bridge_row(e: dict, indent: int) -> str:
    """A line under an externally controlled case: how the link held."""
    if "bridge" not in e:
        return ""
    b, lat = e["bridge"], e["bridge"]["latency_ms"]
    trip = ("no replies" if lat is None else
            f"round trip p50 {lat['p50']:.3f} / p90 {lat['p90']:.3f} / p99 {lat['p99']:.3f} / max {lat['max']:.3f} ms")
    return (f"\n{' ' * indent}bridge ({b['mode']}, {b['controller']}): {b['ticks']} ticks, {b['misses']} misses, "
            f"{b['missed_deadlines']} missed deadlines ({b['missed_pct']:.3f} %), "
            f"{b['malformed'] + b['stale']} packets dropped; {trip}")


def _warning_rows(e: dict, indent: int) -> str:
    """One line under the case's row per warning: a run that finished but cannot mean much."""
    return "".join(f"\n{' ' * indent}warning: {w}" for w in e["warnings"])


def with_sets(scene: Scene, cases: list, items: list[str] | None) -> list:
    """``cases`` with ``--set KEY=VALUE`` applied to each, validated as a scene file is (one
    value per key: several are a sweep)."""
    grid = parse_sets(items or [])
    for key, values in grid.items():
        if len(values) != 1:
            raise SceneError("--set", key, f"{len(values)} values; famsim run takes one per key "
                                           "(famsim sweep runs several)")
    if not grid:
        return cases
    return [c for c, _ in expand(dataclasses.replace(scene, cases=tuple(cases)), grid)]


def _load(arg: str | None) -> Scene:
    """The scene a command names, read and checked, its plug-ins loaded once."""
    scene = check_scene(load_scene(_scene_file(arg)))
    for i, case in enumerate(scene.cases):
        check_plugins(case, scene.source, f"cases[{i}]")
    return scene


_BRIDGE_FLAGS = (("bridge", "url"), ("realtime", "realtime"), ("bridge_timeout", "timeout_s"),
                 ("max_misses", "max_misses"), ("bridge_wait", "wait_s"))


def _controlled(cases: list[CaseConfig], args: argparse.Namespace) -> list[CaseConfig]:
    """--controller and the --bridge flags applied to every case."""
    flags = {key: getattr(args, arg) for arg, key in _BRIDGE_FLAGS if getattr(args, arg) is not None}
    out = []
    for c in cases:
        if args.controller:
            c = with_overrides(c, controller={"type": args.controller})
        if flags:
            if c.controller.type != "external":
                raise SceneError("command line", "--bridge", f"the bridge flags are for an external controller; "
                                 f"case {c.name!r} has controller.type {c.controller.type!r} "
                                 f"(add --controller external)")
            c = dataclasses.replace(c, bridge=build(BridgeConfig, {**dataclasses.asdict(c.bridge), **flags},
                                                    "command line", "bridge"))
        out.append(c)
    return out


def _waiting(cases: list[CaseConfig]) -> None:
    """Tell the user that an external controller is awaited, and where."""
    for c in cases:
        if c.controller.type == "external":
            b = c.bridge
            print(f"famsim: waiting for the controller on {b.url} ({'real time' if b.realtime else 'lock-step'}; "
                  f"up to {b.wait_s:g} s for its hello, each case)", flush=True)
            return


def _check_video(target: Path) -> None:
    """Where ``--video`` writes must be a writable folder, known before the run (the video is made
    after it)."""
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(str(target), f"cannot write: the folder {folder}/ does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(str(target), "cannot write: permission denied")
    if target.is_dir():
        raise OutputError(str(target), "is a folder; name the video file, e.g. run.mp4")


def cmd_run(args: argparse.Namespace) -> int:
    scene = _load(args.scene)
    cases = [scene.case(args.case)] if args.case else list(scene.cases)
    cases = with_sets(scene, _controlled(cases, args), args.set)
    cases = gate.with_bounds(cases, args.expect)
    out = Path(args.out) if args.out else default_out(scene.name, args.case, args.controller, *(args.set or []))
    check_out(out, run_mark(scene, cases))  # before any work: a refused folder costs no wait
    if args.video:
        _check_video(Path(args.video))
    print(f"famsim: {check_run(scene, cases, args.yes)}")
    print(f"famsim: {scene.name} ({len(cases)} case{'s' * (len(cases) != 1)}) -> {out}/")
    _waiting(cases)
    table = Table(cases)
    print(table.header())
    t0 = time.perf_counter()
    filmed, done = [], []

    def on_case(e: dict) -> None:
        done.append(e)
        i = table.indent
        print(table.row(e) + _task_row(e, i) + _bridge_row(e, i) + _warning_rows(e, i) + gate.failure_lines(e, i),
              flush=True)

    try:
        run_scene(scene, out, cases, on_case=on_case, record=args.record,
                  on_record=(lambda *r: filmed.append(r)) if args.video else None, workers=args.workers)
    except DivergenceError as exc:
        gate.report_divergence(args.junit, scene.name, done, cases[len(done)], str(exc))
        raise
    print(LEGEND)
    extra = f", {len(cases)} recordings (.npz)" if args.record else ""
    print(f"wrote {out}/summary.json, {len(cases)} CSV + PNG, overview.png{extra} "
          f"in {time.perf_counter() - t0:.1f} s")
    status = gate.verdict(scene.name, [(e["name"], e) for e in done], args.junit)
    if args.video:
        from famsim.apps.video import write_video  # MuJoCo's renderer: only when filming

        target = Path(args.video)
        for case, rec, dt in filmed:
            path = target if len(cases) == 1 else target.with_name(f"{target.stem}_{case.name}{target.suffix}")
            frames = write_video(case, rec.data, dt, path, fps=args.fps, limb_qpos=rec.limb_qpos)
            print(f"wrote {path} ({frames} frames at {args.fps:g} fps)")
    return status


def cmd_view(args: argparse.Namespace) -> int:
    import signal
    import threading

    replay = None
    if args.replay:
        replay = load_recording(args.replay)
        scene = Scene(name=f"replay {Path(args.replay).name}", cases=(replay["case"],), source=args.replay)
        case = None
    else:
        scene = _load(args.scene)
        scene = dataclasses.replace(scene, cases=tuple(_controlled(list(scene.cases), args)))
        case = scene.case(args.case).name if args.case else None
        _waiting([scene.case(case) if case else scene.cases[0]])
    from famsim.apps.view import LiveView, network_warning  # viser: only for the view

    stop = threading.Event()  # handlers first: a signal right after the URL line must stop cleanly
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    view = LiveView(scene, case, host=args.host, port=args.port, replay=replay).start()
    warning = network_warning(args.host)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    print(f"famsim view: http://{args.host}:{view.port}  (Ctrl-C to stop; the run starts when a "
          "browser connects)", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        view.close()
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    scene = _load(args.scene)
    if args.case:
        scene = dataclasses.replace(scene, cases=(scene.case(args.case),))
    scene = dataclasses.replace(scene, cases=tuple(gate.with_bounds(scene.cases, args.expect)))
    grid = {**scene.sweep, **parse_sets(args.set or [])}
    if not grid:
        raise SceneError(str(args.scene), "sweep", "nothing to sweep: give --set KEY=VALUES or a sweep: section")
    check_sweep_size(len(scene.cases), grid, str(args.scene), args.yes, args.workers)
    rank = Rank.parse(args.rank)
    out = Path(args.out) if args.out else default_out(scene.name, args.case, suffix="_sweep")
    check_out(out, Mark("sweep", scene.name))
    runs = expand(scene, grid)
    print(f"famsim: {check_sweep(runs, str(args.scene), args.yes, args.workers)}")
    print(f"famsim: sweep {scene.name}: {len(runs)} runs over {', '.join(grid)} -> {out}/")
    t0 = time.perf_counter()
    done, rows = run_sweep(runs, out, workers=args.workers, label=scene.name, backend=args.backend,
                           address=args.ray_address)
    print(f"{done} run{'s' * (done != 1)} done now, {rows - done} reused; "
          f"{out}/results.csv has {rows} rows ({time.perf_counter() - t0:.1f} s)")
    ranked = finished(runs, out)
    if ranked:
        print(best_lines(ranked, rank))
        varied = [k for k, values in grid.items() if len(set(map(str, values))) > 1]  # axes of the figure
        if varied:
            print(f"wrote {ranking_figure(ranked, varied, rank, out)}")
    return gate.sweep_verdict(scene.name, runs, out, args.junit)


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP, ended like Ctrl-C: finished work kept, nothing partial left."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, _frame) -> None:
    raise Interrupted(signum)


def cmd_characterize(args) -> int:
    scene = _load(args.scene)
    cases = [scene.case(args.case)] if args.case else list(scene.cases)
    out = Path(args.out) if args.out else default_out(f"{scene.name}_characterize", args.case, None)
    t0 = time.perf_counter()
    files = characterize_scene(scene, out, cases)
    print(f"famsim: characterized {len(cases)} FAM{'s' * (len(cases) != 1)} -> {out}/ "
          f"({len(files)} files, {time.perf_counter() - t0:.1f} s)")
    return 0


def cmd_frf(args: argparse.Namespace) -> int:
    from famsim.apps.frf import FRF_HEADER, FrfOptions, frf_row, frf_runs, parse_band, run_frf  # scipy.signal

    scene = _load(args.scene)
    sets = parse_sets(args.set or [])
    if args.controller:
        sets["controller.type"] = [args.controller]
    opts = FrfOptions(band=parse_band(args.band) if args.band else None, excitation=args.excitation,
                      amplitude=args.amplitude, input=args.input, duration=sets.get("sim.duration", [None])[0])
    runs = frf_runs(scene, args.case, sets, opts)
    out = Path(args.out) if args.out else default_out(f"{scene.name}_frf", args.case, args.controller)
    print(f"famsim: frf {scene.name} ({len(runs)} case{'s' * (len(runs) != 1)}) -> {out}/")
    print(FRF_HEADER)
    t0 = time.perf_counter()
    run_frf(runs, out, scene.name, scene.source, on_case=lambda e: print(frf_row(e), flush=True))
    print(f"wrote {out}/summary.json, frf.csv, {len(runs)} Bode PNG, transparency.png "
          f"in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    scene = _load(args.scene)
    recordings = load_recordings(scene, args.data, args.case)
    out = Path(args.out) if args.out else default_out(f"{scene.name}_compare", args.case)
    check_out(out, compare_mark(scene))
    t0 = time.perf_counter()
    results = run_compare(scene, recordings, out, closed=args.closed)
    print("\n".join(compare_rows(results)))
    print(f"wrote {out}/compare.json and {len(results)} figure{'s' * (len(results) != 1)} "
          f"in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_fit(args: argparse.Namespace) -> int:
    scene = _load(args.scene)
    recordings = load_recordings(scene, args.data, args.case)
    holdout = load_recordings(scene, args.holdout or [], args.case)
    keys = parse_keys(args.fit, recordings[0][0])
    out = Path(args.out) if args.out else default_out(f"{scene.name}_fit", args.case)
    check_out(out, fit_mark(scene))  # before any work
    n = sum(len(m.t) for _, m in recordings)
    print(f"famsim: fit {len(keys)} key{'s' * (len(keys) != 1)} of {scene.name} to {len(recordings)} "
          f"recording{'s' * (len(recordings) != 1)} ({n} samples) -> {out}/", flush=True)
    try:
        o = run_fit(scene, recordings, keys, out, holdout, workers=args.workers, max_iter=args.max_iter,
                    progress=lambda line: print(line, flush=True))
    except FitFailed as exc:
        print(f"famsim: error: {exc}", file=sys.stderr)
        return 1
    print_result(o)
    r = o.result
    print(f"wrote {out}/fitted.yaml, fit.json, report.md and {len(recordings) + len(holdout)} figure"
          f"{'s' * (len(recordings) + len(holdout) != 1)} ({r.iterations} iterations, {r.evaluations} rollouts, "
          f"{r.wall_s:.1f} s)")
    if r.unidentified:
        print(f"famsim: {len(r.unidentified)} key{'s' * (len(r.unidentified) != 1)} not identified by these data: "
              + ", ".join(r.unidentified))
    if not r.converged:
        print(f"famsim: error: the fit did not converge ({r.status}); its report says where it stopped",
              file=sys.stderr)
        return 1
    return 0


def _controller_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", choices=("pi", "pi_ff", "external"),
                   help="override every case's controller (external: another process, over --bridge)")
    p.add_argument("--bridge", metavar="udp://HOST:PORT",
                   help="where famsim listens for the external controller (default udp://127.0.0.1:47000)")
    p.add_argument("--realtime", action="store_true", default=None,
                   help="pace the ticks by the wall clock; a late reply holds the last command")
    p.add_argument("--bridge-timeout", type=float, metavar="S",
                   help="seconds without a reply that make a miss (valve centred; default 1)")
    p.add_argument("--max-misses", type=int, metavar="N", help="misses in a row that end the run (default 3)")
    p.add_argument("--bridge-wait", type=float, metavar="S",
                   help="seconds to wait for the controller's hello (default 30)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="famsim", description="FAM load-emulator testbed")
    parser.add_argument("--version", action="version", version=f"famsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene headless and write summary, CSV and figures")
    run.add_argument("scene", nargs="?", help=f"scene YAML (default: the shipped {DEFAULT_SCENE})")
    run.add_argument("--out", help="output folder (default: runs/<scene name>/)")
    run.add_argument("--case", help="run only this case")
    _controller_arguments(run)
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="set a dotted scene key in every case, e.g. load.m=6 (repeatable; after --controller)")
    run.add_argument("--record", action="store_true",
                     help="also save each case's states (<case>.npz) for famsim view --replay")
    run.add_argument("--video", metavar="FILE.mp4",
                     help="render each case offscreen to FILE.mp4 (several cases: FILE_<case>.mp4)")
    run.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    run.add_argument("--workers", type=int, help="processes for the cases (default: all cores; 1: in this one)")
    gate.add_arguments(run)
    run.add_argument("--yes", action="store_true", help="run even if estimated to take over 10 min")
    run.set_defaults(func=cmd_run)
    view = sub.add_parser("view", help="live web view of a scene (viser)")
    view.add_argument("scene", nargs="?", help=f"scene YAML (default: the shipped {DEFAULT_SCENE})")
    view.add_argument("--case", help="case to show first")
    _controller_arguments(view)
    view.add_argument("--host", default="127.0.0.1",
                      help="interface to bind (default %(default)s; another serves the page to the network)")
    view.add_argument("--port", type=int, default=8080, help="port (default %(default)s; 0 = any free one)")
    view.add_argument("--replay", metavar="FILE", help="scrub a recording of famsim run --record")
    view.set_defaults(func=cmd_view)
    sweep = sub.add_parser("sweep", help="run the cartesian product of values over scene keys")
    sweep.add_argument("scene", help="scene YAML (its cases are each swept)")
    sweep.add_argument("--set", action="append", metavar="KEY=VALUES",
                       help="dotted key and values: a,b,c or start:stop:n (repeatable)")
    sweep.add_argument("--case", help="sweep only this case of the scene")
    sweep.add_argument("--workers", type=int,
                       help="threads (every run compiled) or processes (default: all cores)")
    sweep.add_argument("--out", help="output folder (default: runs/<scene name>_sweep/)")
    sweep.add_argument("--rank", metavar="METRIC[:max]",
                       help="print the best runs by this metric and draw it (default emulation.nrmse, "
                            "smallest first; :max for largest first)")
    sweep.add_argument("--backend", choices=("processes", "ray"), default="processes",
                       help="local processes (default) or a Ray cluster (pip install 'famsim[ray]')")
    sweep.add_argument("--ray-address", help="ray.init(address=...); default: start a local one")
    gate.add_arguments(sweep)
    sweep.add_argument("--yes", action="store_true",
                       help="run even if estimated to take over 10 min or to need over 10000 runs")
    sweep.set_defaults(func=cmd_sweep)
    char = sub.add_parser("characterize", help="isobaric, isometric and free-contraction maps of each "
                                                "case's FAM (CSV and figures)")
    char.add_argument("scene", help="scene YAML (each case's fam and pressure.value)")
    char.add_argument("--case", help="characterize only this case")
    char.add_argument("--out", help="output folder (default: runs/<scene name>_characterize/)")
    char.set_defaults(func=cmd_characterize)
    frf = sub.add_parser("frf", help="admittance the FAM feels, desired vs. emulated, over frequency")
    frf.add_argument("scene", help="scene YAML (each mass-spring-damper case is excited)")
    frf.add_argument("--case", help="only this case")
    frf.add_argument("--controller", choices=("pi", "pi_ff"), help="override every case's controller")
    frf.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="a dotted scene key and one value, e.g. sensors.filter_hz=60 (repeatable)")
    frf.add_argument("--band", metavar="F1:F2", help="band in Hz; F1 is also the resolution (default 0.5:50)")
    frf.add_argument("--excitation", choices=EXCITATIONS, help="FAM pressure excitation (default multisine)")
    frf.add_argument("--input", choices=("pressure", "force"),
                     help="excite the FAM pressure (default) or, the pressure held, a force on the clevis")
    frf.add_argument("--amplitude", type=float, metavar="PA|N",
                     help="peak about pressure.value (default 20000 Pa), or of the clevis force (default 10 N)")
    frf.add_argument("--out", help="output folder (default: runs/<scene name>_frf/)")
    frf.set_defaults(func=cmd_frf)
    cmp = sub.add_parser("compare", help="replay recordings of the rig through a scene; overlay and score them")
    cmp.add_argument("scene", help="scene YAML")
    cmp.add_argument("--data", action="append", required=True, metavar="SPEC|CSV",
                     help="a data spec (YAML beside the CSV) or a famsim run CSV (repeatable)")
    cmp.add_argument("--case", help="the case of recordings whose spec names none (default: the first)")
    cmp.add_argument("--closed", action="store_true",
                     help="run the scene's own controller, not the recorded valve command")
    cmp.add_argument("--out", help="output folder (default: runs/<scene name>_compare/)")
    cmp.set_defaults(func=cmd_compare)
    fit = sub.add_parser("fit", help="identify scene keys from recordings; write a fitted scene and a report")
    fit.add_argument("scene", help="scene YAML (the start and the model)")
    fit.add_argument("--data", action="append", required=True, metavar="SPEC|CSV",
                     help="a data spec (YAML beside the CSV) or a famsim run CSV (repeatable)")
    fit.add_argument("--fit", action="append", required=True, metavar="KEY[=LO:HI][,KEY...]",
                     help="dotted scene keys to identify, e.g. valve.c_v,friction.coulomb=50:400")
    fit.add_argument("--holdout", action="append", metavar="SPEC|CSV",
                     help="a recording predicted, not fitted (repeatable)")
    fit.add_argument("--case", help="the case of recordings whose spec names none (default: the first)")
    fit.add_argument("--workers", type=int, help="processes for the rollouts (default: all cores)")
    fit.add_argument("--max-iter", type=int, default=50, help="solver iterations at most (default 50)")
    fit.add_argument("--out", help="output folder (default: runs/<scene name>_fit/)")
    fit.set_defaults(func=cmd_fit)
    args = parser.parse_args(argv)
    # SIGTERM and SIGHUP end a command like Ctrl-C (Python's own SIGINT handler); one ignored
    # when famsim starts (nohup) stays ignored.
    previous = {s: signal.signal(s, _interrupt) for s in INTERRUPTS
                if s != signal.SIGINT and signal.getsignal(s) is not signal.SIG_IGN}
    try:
        return args.func(args)
    except (SceneError, OutputError) as exc:  # bad input: a scene, a model or data file, --out
        print(f"famsim: error: {exc}", file=sys.stderr)
        return 2
    except DivergenceError as exc:
        print(f"famsim: error: {exc}", file=sys.stderr)
        return 1
    except FamsimError as exc:
        print(f"famsim: error: {exc}", file=sys.stderr)
        return 1
    except (FileNotFoundError, ValueError) as exc:  # a missing or broken file outside famsim's checks
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"famsim: error: {first}", file=sys.stderr)
        return 2
    except BrokenPipeError as exc:
        if not _reader_gone(sys.stdout):  # another pipe broke: an error like any other
            print(f"famsim: error: {exc}", file=sys.stderr)
            return 1
        return 128 + signal.SIGPIPE  # stdout's reader left (famsim run | head): stop as SIGPIPE would
    except KeyboardInterrupt as exc:
        print("famsim: interrupted (a run writes nothing; a sweep keeps its finished runs)",
              file=sys.stderr)
        return 128 + getattr(exc, "signum", signal.SIGINT)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _reader_gone(stream) -> bool:
    """Whether ``stream`` is a pipe whose reader has closed it (the pipe then polls as an error)."""
    try:
        poll = select.poll()
        poll.register(stream.fileno(), select.POLLOUT)
    except (AttributeError, OSError, ValueError):  # no poll here, or no file behind the stream
        return False
    return any(events & select.POLLERR for _, events in poll.poll(0))


def _flush(stream) -> None:
    try:
        stream.flush()
    except (BrokenPipeError, ValueError):  # its reader is gone, or it is closed: nothing to keep
        pass


def entry() -> NoReturn:
    """The ``famsim`` command: :func:`main`, then an exit that skips the interpreter's teardown of
    its modules (numba's and MuJoCo's take 0.4-0.5 s, an eighth of the main job) once every
    command has written and closed its files and joined its workers. The atexit handlers (temp
    folders, logging, ray) still run, and stdout and stderr are flushed."""
    code = main()
    atexit._run_exitfuncs()  # noqa: SLF001 -- what a normal exit runs before tearing modules down
    _flush(sys.stdout)
    _flush(sys.stderr)
    os._exit(code)


if __name__ == "__main__":
    entry()
