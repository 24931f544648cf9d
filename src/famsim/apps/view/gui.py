"""The page's controls, readouts and plots: viser handles whose callbacks only post commands.

Nothing here touches a simulation. A callback posts one of the :class:`Commands` on the pacing
loop, keyed so that a burst of updates from one handle is applied once; the command reads the
handles' values there (and checks them, :mod:`famsim.apps.view.knobs`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from contextlib import contextmanager
from functools import partial
from typing import Protocol

import numpy as np
import viser
from viser import uplot

from famsim.apps.view.bode import BodeData, bode_curves
from famsim.apps.view.buffers import RingBuffer
from famsim.apps.view.knobs import CHOICES, FOLDERS, SLIDERS, Choice, Knob
from famsim.apps.view.pacing import REFRESH_HZ, Stats
from famsim.apps.view.scene3d import CAMERAS, MAGNIFICATIONS
from famsim.apps.view.sources import WINDOW_S, MuState, Zeta
from famsim.config.scene import CaseConfig, Scene
from famsim.records import COLUMNS

SPEEDS = (0.1, 0.25, 0.5, 1.0)
BUTTONS = ("play", "pause", "step", "reset")
PLOT_BUCKETS = 400  # a plot gets at most 2 x this many points a series
NONE = "–"


class Commands(Protocol):
    """What the GUI can ask for; each runs on the pacing loop's thread."""

    def play(self) -> None: ...
    def pause(self) -> None: ...
    def step_once(self) -> None: ...
    def reset(self) -> None: ...
    def set_speed(self) -> None: ...
    def pick_scene(self) -> None: ...
    def pick_case(self) -> None: ...
    def aim(self) -> None: ...
    def magnify(self) -> None: ...
    def seek(self) -> None: ...
    def knob_changed(self, knob: Knob | Choice) -> None: ...


def fmt(value: float | None, spec: str) -> str:
    return NONE if value is None else format(value, spec)


def zeta_text(z: Zeta) -> str:
    """ζ_app of the actual and desired responses so far (none yet, or no step response: –)
    and of the linearization."""
    def one(v: float | None) -> str:
        return NONE if v is None or v < 0 else f"{v:.3f}"
    return f"{one(z.act)} / {one(z.des)} / {one(z.lin)}"


def status_text(stats: Stats, finished: bool, notice: str | None) -> str:
    if stats.error is not None:
        state = f"error: {stats.error} (press reset)"
    elif not stats.watched:
        state = "waiting for a browser"
    elif finished:
        state = "finished: press reset (or tick loop)"
    elif stats.playing:
        state = "playing (capped: this machine cannot keep up)" if stats.capped else "playing"
    else:
        state = "paused"
    return f"{state}; {notice}" if notice else state


def envelope(rows: np.ndarray, buckets: int = PLOT_BUCKETS) -> np.ndarray:
    """At most 2 x ``buckets`` rows keeping each column's min and max per bucket of rows, at the
    bucket's first and last time: ringing faster than the plot's resolution keeps its amplitude,
    where taking every k-th row would alias it. Column 0 is time."""
    k = -(-len(rows) // buckets)
    if k <= 1:
        return rows
    m = len(rows) // k * k
    chunks = rows[len(rows) - m:].reshape(-1, k, rows.shape[1])  # the oldest few rows fall off
    out = np.empty((2 * len(chunks), rows.shape[1]))
    out[0::2], out[1::2] = chunks.min(axis=1), chunks.max(axis=1)
    out[0::2, 0], out[1::2, 0] = chunks[:, 0, 0], chunks[:, -1, 0]
    return out


def _plot(gui, title: str, labels: tuple[str, ...], colours: tuple[str, ...],
          visible: bool = True) -> viser.GuiUplotHandle:
    series = (uplot.Series(label="t (s)"),) + tuple(
        uplot.Series(label=lab, stroke=col, width=1.5) for lab, col in zip(labels, colours, strict=True))
    empty = tuple(np.zeros(1) for _ in range(len(labels) + 1))
    return gui.add_uplot(data=empty, series=series, title=title,
                         scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                         legend=uplot.Legend(show=True), aspect=2.0, visible=visible)


class Plots:
    """Position, the motor units (bundles only), load-cell force, chamber pressures and valve
    command over a rolling window."""

    def __init__(self, gui) -> None:
        with gui.add_folder("Plots"):
            self.position = _plot(gui, "position (mm)", ("x_des", "x_ref", "x_act"),
                                  ("#222222", "#1f77b4", "#d62728"))
            self.mus = _plot(gui, "motor units recruited", ("recruited",), ("#000000",), visible=False)
            self.efficiency = _plot(gui, "bundle efficiency so far (%)", ("efficiency",), ("#2ca02c",),
                                    visible=False)
            self.force = _plot(gui, "load cell (N)", ("F_cell",), ("#ff7f0e",))
            self.pressure = _plot(gui, "chambers (MPa)", ("P_A", "P_B"), ("#2ca02c", "#9467bd"))
            self.valve = _plot(gui, "valve (V)", ("u_cmd", "spool"), ("#8c564b", "#17becf"))
        self.mu_rows = RingBuffer(int(WINDOW_S * REFRESH_HZ) + 1, 3)  # t, recruited, efficiency %

    def update(self, rows: np.ndarray) -> None:
        if len(rows) < 2:
            return
        rows = envelope(rows)
        t = rows[:, 0]
        col = {n: rows[:, i] for i, n in enumerate(COLUMNS)}
        self.position.data = (t, 1e3 * col["x_des"], 1e3 * col["x_ref"], 1e3 * col["x_act"])
        self.force.data = (t, col["F_cell"])
        self.pressure.data = (t, 1e-6 * col["P_A"], 1e-6 * col["P_B"])
        self.valve.data = (t, col["u_cmd"], col["spool"])

    def update_mus(self, t: float, state: MuState | None) -> None:
        self.mus.visible = state is not None
        self.efficiency.visible = state is not None and state.efficiency is not None
        if state is None:
            return
        if len(self.mu_rows) and t < self.mu_rows.last()[0]:  # a reset
            self.mu_rows.clear()
        eta = 100.0 * state.efficiency if state.efficiency is not None else 0.0
        self.mu_rows.append((t, state.recruited, eta))
        rows = self.mu_rows.array()
        self.mus.data = (rows[:, 0], rows[:, 1])
        if state.efficiency is not None:
            self.efficiency.data = (rows[:, 0], rows[:, 2])


# Drawn in this order: the models as lines under the estimates' dots (NaN: not good enough).
_BODE = (("1/(ms²+cs+k)", "#bbbbbb", 4.0), ("linear loop model", "#1f77b4", 1.5),
         ("desired (twin)", "#222222", 0.0), ("emulated", "#d62728", 0.0))
_COHERENCE = (("needed", "#2ca02c", 1.5), ("desired (twin)", "#222222", 0.0), ("emulated", "#d62728", 0.0))


def _bode_plot(gui, title: str, labels: tuple[tuple[str, str, float], ...]) -> viser.GuiUplotHandle:
    """A plot over log frequency: a line of the given width, or dots where it is 0."""
    series = (uplot.Series(label="f (Hz)"),) + tuple(
        uplot.Series(label=lab, stroke=col, width=width) if width else
        uplot.Series(label=lab, stroke=col, width=0.0,
                     points=uplot.Series_Points(show=True, size=5, fill=col))
        for lab, col, width in labels)
    empty = tuple(np.ones(1) for _ in range(len(labels) + 1))
    return gui.add_uplot(data=empty, series=series, title=title,
                         scales={"x": uplot.Scale(time=False, distr=3, log=10), "y": uplot.Scale(auto=True)},
                         legend=uplot.Legend(show=True), aspect=2.0, visible=False)


class BodePanel:
    """The admittance the FAM feels, estimated from the run so far (:mod:`famsim.apps.view.bode`):
    magnitude and phase of the emulated and desired estimates beside the analytic and linear
    models, and the coherence of each against the threshold it needs. Until there is an
    estimate, only the line saying why."""

    def __init__(self, gui) -> None:
        with gui.add_folder("Bode (run so far)", expand_by_default=False):
            self.status = gui.add_markdown("Bode: not enough data yet")  # wraps, where a text field cuts
            self.magnitude = _bode_plot(gui, "|X/F| (dB re 1 m/N)", _BODE)
            self.phase = _bode_plot(gui, "phase of X/F (deg)", _BODE)
            self.coherence = _bode_plot(gui, "coherence", _COHERENCE)

    def update(self, data: BodeData) -> None:
        self.status.content = data.status
        for plot in (self.magnitude, self.phase, self.coherence):
            plot.visible = data.ready
        if not data.ready:
            return
        f = data.f
        model = data.model if data.model is not None else np.full(len(f), np.nan, complex)
        curves = [bode_curves(h) for h in (data.analytic, model, data.desired, data.emulated)]
        self.magnitude.data = (f, *(c[0] for c in curves))
        self.phase.data = (f, *(c[1] for c in curves))
        self.coherence.data = (f, np.full(len(f), data.min_coherence), data.coherence_des, data.coherence_emu)


class Gui:
    """Every handle of the page. ``knobs`` are built only for a live source (a recording
    cannot be tuned), the timeline only for a recording of length ``timeline``."""

    def __init__(self, server: viser.ViserServer, scenes: list[str], scene: Scene, case: CaseConfig,
                 post: Callable[[Callable[[], None], Hashable | None], None], commands: Commands,
                 *, knobs: bool, timeline: float | None = None) -> None:
        gui = server.gui
        self._post = post
        self._local = threading.local()  # quiet(): per thread, so a client's update is never lost
        gui.add_markdown("**famsim** — hydraulic dynamometer emulating a load on a FAM")
        with gui.add_folder("Run"):
            self.scene = gui.add_dropdown("scene", scenes, initial_value=scene.name, disabled=not knobs)
            self.case = gui.add_dropdown("case", [c.name for c in scene.cases], initial_value=case.name,
                                         disabled=not knobs)
            self.buttons = gui.add_button_group("", BUTTONS)
            self.speed = gui.add_dropdown("speed", [f"x{s:g}" for s in SPEEDS], initial_value="x1")
            self.loop = gui.add_checkbox("loop", False, hint="start again at the end")
            self.status = gui.add_text("status", "", disabled=True)
        with gui.add_folder("View"):
            self.camera = gui.add_dropdown("camera", CAMERAS, initial_value=CAMERAS[0])
            self.magnify = gui.add_dropdown("magnify load", [f"x{g:g}" for g in MAGNIFICATIONS],
                                            initial_value="x1",
                                            hint="the load's and the ghost's displacements, drawn larger")
        with gui.add_folder("Readouts"):
            self.time = gui.add_text("sim time (s)", "0.000", disabled=True)
            self.rtf = gui.add_text("real-time factor", NONE, disabled=True)
            self.fps = gui.add_text("frames/s", NONE, disabled=True)
            self.nrmse = gui.add_text("NRMSE so far (%)", NONE, disabled=True)
            self.zeta = gui.add_text("zeta_app act / des / lin", NONE, disabled=True)
        self.plots = Plots(gui)
        self.bode = BodePanel(gui)
        self.sliders: dict[Knob, viser.GuiSliderHandle] = {}
        self.choices: dict[Choice, viser.GuiDropdownHandle] = {}
        for folder in FOLDERS if knobs else ():
            with gui.add_folder(folder, expand_by_default=False):
                for choice in CHOICES.get(folder, ()):
                    self.choices[choice] = gui.add_dropdown(choice.label, _options(choice, case),
                                                            initial_value=choice.from_case(case))
                for knob in SLIDERS[folder]:
                    self.sliders[knob] = gui.add_slider(knob.label, knob.lo, knob.hi, knob.step,
                                                        min(max(knob.from_case(case), knob.lo), knob.hi))
        self.timeline = None
        if timeline is not None:
            with gui.add_folder("Replay"):
                self.timeline = gui.add_slider("t (s)", 0.0, timeline, 1e-3, 0.0)
        self._bind(commands)

    def _bind(self, c: Commands) -> None:
        actions = dict(zip(BUTTONS, (c.play, c.pause, c.step_once, c.reset), strict=True))

        def on(handle, command: Callable[[], None], key: Hashable) -> None:
            handle.on_update(lambda _: None if getattr(self._local, "quiet", False) else self._post(command, key))

        # A button group's value is whatever a client sends: an unknown one is ignored.
        self.buttons.on_click(lambda e: self._post(actions[e.target.value], None)
                              if isinstance(e.target.value, str) and e.target.value in actions else None)
        on(self.speed, c.set_speed, "speed")
        if not self.scene.disabled:  # a recording's scene and case are its own
            on(self.scene, c.pick_scene, "scene")
            on(self.case, c.pick_case, "case")
        on(self.camera, c.aim, "camera")
        on(self.magnify, c.magnify, "magnify")
        for knob, handle in [*self.sliders.items(), *self.choices.items()]:
            on(handle, partial(c.knob_changed, knob), knob)
        if self.timeline is not None:
            on(self.timeline, c.seek, "seek")

    @contextmanager
    def quiet(self):
        """Set handles from the server without their callbacks posting anything (viser calls
        them synchronously on a server-side assignment)."""
        self._local.quiet = True
        try:
            yield
        finally:
            self._local.quiet = False

    def show_case(self, case: CaseConfig) -> None:
        """Every knob at ``case``'s value; a slider's range widened where the case lies beyond it."""
        with self.quiet():
            for knob, handle in self.sliders.items():
                v = knob.from_case(case)
                handle.min, handle.max = min(knob.lo, v), max(knob.hi, v)
                handle.value = v
            for choice, handle in self.choices.items():
                handle.options = _options(choice, case)
                handle.value = choice.from_case(case)

    def show(self, stats: Stats, t: float, nrmse: float | None, finished: bool, notice: str | None) -> None:
        self.status.value = status_text(stats, finished, notice)
        self.time.value = f"{t:.3f}"
        self.rtf.value = fmt(stats.rtf, ".2f")
        self.fps.value = fmt(stats.fps, ".0f")
        self.nrmse.value = fmt(None if nrmse is None else 100.0 * nrmse, ".2f")
        if self.timeline is not None:
            with self.quiet():
                self.timeline.value = t


def _options(choice: Choice, case: CaseConfig) -> tuple[str, ...]:
    """A dropdown's options: the built-in ones, and the case's own value where it is another
    (a plug-in controller, the external one)."""
    own = choice.from_case(case)
    return choice.options if own in choice.options else (*choice.options, own)
