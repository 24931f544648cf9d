"""The live view: a viser server, a source (a live Simulation or a recording), a pacing loop.

The view drives the same :class:`famsim.sim.simulation.Simulation` as the batch runner (no
second physics). Its parts, each in its own module: :mod:`.sources` (what is shown),
:mod:`.pacing` (the one thread: timing, commands, errors), :mod:`.gui` (handles whose callbacks
only post commands), :mod:`.scene3d` (the 3D scene), :mod:`.knobs` (every client value checked).
The commands below run on the pacing loop's thread, between ticks.
"""

from __future__ import annotations

import ipaddress
import time
from collections.abc import Callable

import viser

from famsim.apps.view.gui import Gui, zeta_text
from famsim.apps.view.knobs import Choice, Knob, Rejected, case_with, choose, clean
from famsim.apps.view.pacing import PacingLoop, Stats
from famsim.apps.view.scene3d import RigScene, display_key
from famsim.apps.view.sources import LiveSource, ReplaySource
from famsim.config.paths import data_root
from famsim.config.scene import CaseConfig, Scene, load_scene
from famsim.errors import FamsimError, SceneError
from famsim.model.checks import check_scene

NOTICE_S = 10.0  # how long a rejected or clamped value stays in the status line


def network_warning(host: str) -> str | None:
    """One line when ``host`` serves the page beyond this machine, else None."""
    if host == "localhost":
        return None
    try:
        if ipaddress.ip_address(host).is_loopback:
            return None
    except ValueError:  # a host name: it may well be reachable from elsewhere
        pass
    return (f"famsim view: warning: serving on {host}: anyone who can reach this machine can open "
            "the page and drive the run")


def _scene_choices(extra: Scene) -> dict[str, Scene]:
    scenes = {}
    for path in sorted((data_root() / "scenes").glob("*.yaml")):
        try:
            scenes[path.stem] = check_scene(load_scene(path))
        except FamsimError:  # a broken extra file must not stop the view
            continue
    scenes[extra.name] = extra
    return scenes


def _guarded(command: Callable[..., None]) -> Callable[..., None]:
    """A command whose rejected values become a notice, not a failure of the run."""
    def run(self: LiveView, *args) -> None:
        try:
            command(self, *args)
        except Rejected as exc:
            self.note(str(exc))
    run.__name__ = command.__name__
    run.__doc__ = command.__doc__
    return run


class LiveView:
    """A viser server showing one Simulation live, or one recording (``replay``, as loaded by
    :func:`famsim.records.load_recording`). The run starts when the first browser connects."""

    def __init__(self, scene: Scene, case_name: str | None = None, host: str = "127.0.0.1",
                 port: int = 8080, replay: dict | None = None) -> None:
        case = scene.case(case_name) if case_name else scene.cases[0]
        self.source: LiveSource | ReplaySource = LiveSource(case) if replay is None else ReplaySource(replay)
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(control_width="large")
        self.scene = scene
        self.scenes = _scene_choices(scene) if replay is None else {scene.name: scene}
        self.autoplay = replay is None  # a recording opens at t = 0, paused
        self.magnification = 1.0
        self._notice: tuple[str, float] | None = None
        self.rig_scene = RigScene(self.server, self.source.case)
        self.loop = PacingLoop(self.source, self._render, self._refresh, self._slow, self._ended)
        timeline = self.source.duration if isinstance(self.source, ReplaySource) else None
        self.gui = Gui(self.server, list(self.scenes), scene, case, self.loop.post, self,
                       knobs=replay is None, timeline=timeline)
        # The last value taken from each knob (by knob) and dropdown (by label): what a refused
        # value is replaced with.
        self._accepted: dict[Knob | Choice | str, object] = {
            "scene": scene.name, "case": case.name, "speed": self.gui.speed.value,
            "magnify load": self.gui.magnify.value}
        self._show_case(self.source.case)
        self._aim_default()
        self.server.on_client_connect(lambda _: self.loop.post(self._viewer_joined))
        self.server.on_client_disconnect(lambda _: self.loop.post(self._viewer_left))

    # -- lifecycle

    @property
    def port(self) -> int:
        return self.server.get_port()

    def start(self) -> LiveView:
        self.loop.start()
        return self

    def close(self) -> None:
        self.loop.close()
        self.source.close()  # a live run's controller lets go of its link
        self.server.stop()

    def note(self, text: str) -> None:
        """Show ``text`` beside the run's state for a while."""
        self._notice = (text, time.monotonic() + NOTICE_S)

    # -- the pacing loop's hooks

    def _render(self) -> None:
        with self.server.atomic():
            self.rig_scene.show(self.source.frame(), self.magnification)

    def _refresh(self, stats: Stats) -> None:
        src = self.source
        notice = self._notice[0] if self._notice and time.monotonic() < self._notice[1] else None
        self.gui.show(stats, src.time, src.nrmse(), src.finished, notice)
        self.gui.plots.update(src.window())
        self.gui.plots.update_mus(src.time, src.mus())

    def _slow(self) -> None:
        self.gui.zeta.value = zeta_text(self.source.zeta())
        self.gui.bode.update(self.source.bode())

    def _ended(self) -> bool:
        if self.gui.loop.value:
            self.source.reset()
            return True
        return False

    def _viewer_joined(self) -> None:
        self.loop.viewers += 1
        if self.loop.viewers == 1:  # someone is watching: from the start
            self.source.reset()
            self.loop.clear_error()
            self.loop.playing = self.autoplay

    def _viewer_left(self) -> None:
        self.loop.viewers = max(self.loop.viewers - 1, 0)

    # -- commands (posted by the GUI)

    def play(self) -> None:
        self.loop.play()

    def pause(self) -> None:
        self.loop.pause()

    def step_once(self) -> None:
        self.loop.pause()
        self.source.step(1)

    @_guarded
    def reset(self) -> None:
        """Back to t = 0 and play: a live run restarts with the knobs' values (the load and the
        sensors apply here)."""
        if isinstance(self.source, LiveSource):  # a recording has no knobs to take
            self.source.restart(self._knob_case())
        else:
            self.source.reset()
        self.loop.clear_error()
        self.loop.play()

    @_guarded
    def set_speed(self) -> None:
        value = self._choose(self.gui.speed, "speed")
        self.loop.set_speed(float(value[1:]))

    @_guarded
    def aim(self) -> None:
        self.rig_scene.aim(self._camera())

    @_guarded
    def magnify(self) -> None:
        self.magnification = float(self._choose(self.gui.magnify, "magnify load")[1:])

    @_guarded
    def seek(self) -> None:
        handle = self.gui.timeline
        try:
            t, note = clean("t (s)", handle.value, handle.min, handle.max)
        except Rejected:
            with self.gui.quiet():
                handle.value = self.source.time
            raise
        if note:
            self.note(note)
        self.loop.pause()
        self.source.seek(t)

    @_guarded
    def pick_scene(self) -> None:
        scene = self.scenes[self._choose(self.gui.scene, "scene")]
        self.scene = scene
        with self.gui.quiet():
            self.gui.case.options = [c.name for c in scene.cases]
            self.gui.case.value = self._accepted["case"] = scene.cases[0].name
        self._load(scene.cases[0])

    @_guarded
    def pick_case(self) -> None:
        name = self._choose(self.gui.case, "case")
        if name != self.source.case.name:
            self._load(self.scene.case(name))

    @_guarded
    def knob_changed(self, knob: Knob | Choice) -> None:
        """Check the new value at once (restoring the knob if it is refused); apply it now if
        it is a live one, else at the next reset."""
        case = self._knob_case(changed=knob)
        if knob.live:
            self.source.apply_live(case)

    # -- helpers (on the loop's thread)

    def _choose(self, handle, label: str) -> str:
        """A dropdown's value if it is one of its options (else put back the last one taken)."""
        try:
            value = choose(label, handle.value, tuple(handle.options))
        except Rejected:
            with self.gui.quiet():
                handle.value = self._accepted.get(label, handle.options[0])
            raise
        self._accepted[label] = value
        return value

    def _camera(self) -> str:
        return self._choose(self.gui.camera, "camera")

    def _load(self, case: CaseConfig) -> None:
        """Make ``case`` current: a fresh run of it, the knobs at its values."""
        self.source.restart(case)
        if display_key(case) != display_key(self.rig_scene.case):  # another load: redraw all
            self.server.scene.reset()
            self.rig_scene = RigScene(self.server, case)
            self._aim_default()
        self._show_case(case)
        self.loop.clear_error()
        self.loop.play()

    def _aim_default(self) -> None:
        with self.gui.quiet():
            self.gui.camera.value = self._accepted["camera"] = self.rig_scene.default_camera()
        self.rig_scene.aim(self.gui.camera.value)

    def _show_case(self, case: CaseConfig) -> None:
        self.gui.show_case(case)
        self._accepted.update({k: h.value for k, h in [*self.gui.sliders.items(), *self.gui.choices.items()]})

    def _knob_case(self, changed: Knob | Choice | None = None) -> CaseConfig:
        """The case the knobs make, every value checked (:mod:`famsim.apps.view.knobs`). A
        refused value puts its knob (``changed``, if the case as a whole is refused) back."""
        values, notes = {}, []
        for knob, handle in self.gui.sliders.items():
            try:
                v, note = clean(knob.label, handle.value, handle.min, handle.max)
            except Rejected:
                self._restore(knob)
                raise
            if note:
                notes.append(note)
                with self.gui.quiet():
                    handle.value = v
            values[(knob.section, knob.key)] = knob.to_case(v)
        for choice, handle in self.gui.choices.items():
            try:
                values[(choice.section, choice.key)] = choose(choice.label, handle.value, tuple(handle.options))
            except Rejected:
                self._restore(choice)
                raise
        try:
            case = case_with(self.source.case, values)
        except SceneError as exc:
            if changed is not None:
                self._restore(changed)
            raise Rejected(f"{exc} (not applied)") from None
        self._accepted.update({k: h.value for k, h in [*self.gui.sliders.items(), *self.gui.choices.items()]})
        if notes:
            self.note("; ".join(notes))
        return case

    def _restore(self, knob: Knob | Choice) -> None:
        handle = self.gui.sliders[knob] if knob in self.gui.sliders else self.gui.choices[knob]
        with self.gui.quiet():
            handle.value = self._accepted[knob]

