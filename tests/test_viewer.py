"""The live viser view: scene graph, GUI handles, pacing, live knobs, robustness, replay, CLI, a
real browser."""

import dataclasses
import math
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request

import msgspec
import numpy as np
import pytest
import viser
from conftest import case
from websockets.sync.client import connect

from famsim.apps.frf import FrfOptions, excited_case, run_case
from famsim.apps.view import LiveView, network_warning
from famsim.apps.view.bode import AdmittanceRecord, bode_curves
from famsim.apps.view.buffers import DecimatingBuffer, RingBuffer
from famsim.apps.view.gui import envelope
from famsim.apps.view.knobs import Rejected, case_with, clean
from famsim.apps.view.pacing import IDLE_S, MAX_LAG_S, Meter, Pacer
from famsim.apps.view.sources import WINDOW_S, LiveSource, ReplaySource
from famsim.config.paths import scene_path
from famsim.config.scene import Scene, load_scene, with_overrides
from famsim.errors import FamsimError, SceneError
from famsim.metrics import frf as est
from famsim.metrics.loop import desired_admittance
from famsim.metrics.response import emulation_metrics
from famsim.model.display import GHOST_GROW, bladder_scale, display_model
from famsim.records import COLUMNS, load_recording, save_recording
from famsim.sim.inputs import force_at
from famsim.sim.simulation import Simulation

X_DES, X_REF, X_ACT = (COLUMNS.index(c) for c in ("x_des", "x_ref", "x_act"))


def _wait(cond, timeout=20.0):
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


class Page:
    """A minimal viser client on the websocket: it reports a camera (viser counts a client as
    connected from its first camera message) and sends GUI updates as a browser page does —
    any value at all, as a hostile page could."""

    def __init__(self, port: int) -> None:
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None)
        threading.Thread(target=self._drain, daemon=True).start()
        self._send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (1.0, -1.0, 0.6),
                    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                    "look_at": (0.0, 0.0, 0.3), "up_direction": (0.0, 0.0, 1.0)})

    def _drain(self) -> None:
        try:
            for _ in self.ws:
                pass
        except Exception:  # noqa: BLE001, S110 - the server went away: the test decides what that means
            pass

    def _send(self, message: dict) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def set(self, handle, value) -> None:
        """What a page sends when a control changes (the handle's wire id is viser-internal)."""
        self._send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})

    def click(self, group, value: str) -> None:
        self.set(group, value)

    def close(self) -> None:
        self.ws.close()


def knob(view, key: str):
    return next(h for k, h in view.gui.sliders.items() if k.key == key)


def choice(view, section: str):
    return next(h for c, h in view.gui.choices.items() if c.section == section)


@pytest.fixture
def bare():
    """A view with no browser connected."""
    v = LiveView(load_scene(scene_path("paper_table1.yaml")), "m5_z1", port=0).start()
    yield v
    v.close()


@pytest.fixture
def view(bare):
    """The same, watched by one page."""
    page = Page(bare.port)
    assert _wait(lambda: bare.loop.viewers == 1)
    bare.page = page
    yield bare
    page.close()


def watched(v):
    v.page = Page(v.port)
    assert _wait(lambda: v.loop.viewers == 1)
    return v


# ----------------------------------------------------------------------------- pure parts


def test_pacer_owes_wall_time_times_speed_and_drops_the_debt_when_capped():
    p = Pacer(speed=0.5)
    assert p.due(10.0, 1e-3) == 0  # the first reading only starts the clock
    assert p.due(11.0, 1e-3) == 500  # 1 s of wall time at x0.5
    p.paid(500, 1e-3, behind=False)
    assert abs(p.owed) < 1e-9 and not p.capped
    assert p.due(11.1, 1e-3) == 50
    p.paid(20, 1e-3, behind=True)  # the frame's time ran out with 30 ticks still owed:
    assert not p.capped and p.owed == pytest.approx(0.03)  # a moment's lag, caught up next frame
    assert p.due(12.1, 1e-3) == 530
    p.paid(20, 1e-3, behind=True)  # 0.51 s owed: more than MAX_LAG_S of wall time behind
    assert p.capped and p.owed == pytest.approx(MAX_LAG_S * 0.5)  # dropped, not raced after
    p.restart()
    assert p.due(50.0, 1e-3) == 0 and not p.capped  # nothing owed for the paused time


def test_meter_measures_real_time_factor_and_frames_per_second():
    m = Meter(window_s=1.0)
    m.add(0.0)
    for k in range(1, 31):
        m.add(k / 30, sim_s=0.5 / 30, frames=1)
    assert m.rtf == pytest.approx(0.5) and m.fps == pytest.approx(30.0)
    m.stop()
    assert m.rtf is None and m.fps is None


def test_ring_buffer_keeps_the_last_rows_in_fixed_memory():
    ring = RingBuffer(5, 2)
    data, nbytes = ring.data, ring.data.nbytes
    for k in range(12):
        ring.append((k, 10 * k))
    assert len(ring) == 5 and ring.data is data and ring.data.nbytes == nbytes
    np.testing.assert_array_equal(ring.array()[:, 0], [7, 8, 9, 10, 11])
    assert tuple(ring.last()) == (11, 110)
    ring.clear()
    assert len(ring.array()) == 0


def test_decimating_buffer_spans_the_whole_run_in_bounded_rows():
    buf = DecimatingBuffer(8, 1)
    for k in range(100):
        buf.append((k,))
    # 100 samples in at most 8 rows: every 16th, from the first
    np.testing.assert_array_equal(buf.array()[:, 0], np.arange(0, 100, 16))
    assert buf.stride == 16


def test_plot_envelope_keeps_the_amplitude_of_fast_ringing():
    t = np.arange(3001) / 1000.0
    rows = np.column_stack([t, np.sin(2 * np.pi * 306.0 * t)])  # 306 Hz at a 1 kHz rate
    env = envelope(rows, 400)
    assert len(env) <= 800 and np.all(np.diff(env[:, 0]) >= 0)
    for quarter in np.array_split(env, 4):  # every part of the window shows the full swing
        assert quarter[:, 1].max() > 0.95 and quarter[:, 1].min() < -0.95
    assert envelope(rows[:300], 400) is not None and len(envelope(rows[:300], 400)) == 300


def test_client_values_are_cleaned_and_cases_checked_with_the_scene_ranges():
    assert clean("Kp", 1e12, 0.0, 50000.0) == (50000.0, "Kp: 1e+12 clamped to 50000 (allowed: 0 to 50000)")
    assert clean("m", 5.0, 1.0, 20.0) == (5.0, None)
    for bad in (math.nan, math.inf, "5", None, True):
        with pytest.raises(Rejected, match="m: .* rejected"):
            clean("m", bad, 1.0, 20.0)
    c = case()
    assert case_with(c, {}) == c
    assert case_with(c, {("load", "m"): 7.0}).load.m == 7.0
    with pytest.raises(SceneError, match=r"^famsim view: load.m: -5.0 is out of range; allowed: > 0 and <= 10000$"):
        case_with(c, {("load", "m"): -5.0})
    with pytest.raises(SceneError, match=r"sensors.filter_hz: 0.05 is out of range; allowed: >= 0.1"):
        case_with(c, {("sensors", "filter_hz"): 0.05})
    with pytest.raises(SceneError, match="a pressure profile needs its CSV file"):
        case_with(c, {("pressure", "type"): "profile"})


def test_live_source_holds_a_bounded_window_and_the_batch_nrmse():
    c = case(duration=6.0)
    src = LiveSource(c)
    capacity = round(WINDOW_S / src.dt) + 1
    rows, nbytes = src.rows.data, src.rows.data.nbytes
    assert src.nrmse() is None  # x_des has not moved: no error relative to it yet
    assert src.step(5000) == 5000
    assert len(src.window()) == capacity and src.rows.data is rows and rows.nbytes == nbytes
    w = src.window()
    assert w[-1, 0] == pytest.approx(4.999) and w[0, 0] == pytest.approx(4.999 - WINDOW_S)
    assert src.metrics.history.n <= 4096 and src.metrics.history.array()[0, 0] == 0.0
    rec = Simulation(c).run()  # the same run in batch: the running NRMSE is the batch one
    ref = emulation_metrics(rec["t"][:5000], rec["x_act"][:5000], rec["x_des"][:5000])["nrmse"]
    assert src.nrmse() == pytest.approx(ref, rel=1e-9)
    assert src.step(5000) == 1000 and src.finished  # the end: fewer ticks than asked
    z = src.zeta()
    assert z.lin is not None and 0 < z.lin < 1


def test_admittance_record_keeps_the_last_rows_and_their_felt_forces_computed_piecewise():
    c = case()
    rng = np.random.default_rng(1)
    n = 1000
    p = 2e5 + 1e4 * rng.standard_normal(n)
    x_des, x_act = 0.011 + 1e-3 * rng.random(n), 0.011 + 1e-3 * rng.random(n)
    rec = AdmittanceRecord(300)
    data = rec.data
    for k in range(n):
        rec.append(p[k], x_des[k], x_act[k])
        if k % 70 == 0:  # an estimate now and then: only the rows added since get their forces
            rec.rows(c)
    rows = rec.rows(c)
    assert rec.data is data and 300 <= len(rows) <= 600 and rec.first == n - len(rows)
    np.testing.assert_array_equal(rows[:, 0], p[rec.first:])
    np.testing.assert_array_equal(rows[:, 2], x_act[rec.first:])
    # as famsim frf computes them over the whole record, the pressure steps blended in
    np.testing.assert_allclose(rows[:, 3], est.felt_force(c, p, x_des)[rec.first:], rtol=1e-12)
    np.testing.assert_allclose(rows[:, 4], est.felt_force(c, p, x_act)[rec.first:], rtol=1e-12)


SHORT_FRF = FrfOptions(band=(1.0, 40.0), duration=4.0)  # 1 s lead-in, 1 Hz lines: 1 settles, 2 averaged


@pytest.mark.parametrize("excitation", ["pressure", "force"])
def test_bode_panel_estimates_what_famsim_frf_estimates_from_the_same_run(excitation, tmp_path):
    """A multisine of 1 Hz lines after a 1 s lead-in, of the FAM pressure or of a clevis force:
    nothing is shown before two periods after a settling one; then the panel's emulated and
    desired admittances, coherences and models are famsim frf's on the same record, line for
    line (with a force input, the force is the reference and is felt beside the FAM's); a replay
    of the run shows the same."""
    opts = dataclasses.replace(SHORT_FRF, input=excitation)
    c, where = excited_case(case(ctrl="pi_ff"), opts, "t.yaml", "cases[0]")
    src = LiveSource(c)
    src.step(2500)
    b = src.bode()
    assert not b.ready and b.status == ("Bode: not enough data yet: 0 of 2 periods of 1 s to average "
                                        "(at t = 4.0 s)")
    src.step(1000)
    assert src.bode().status.startswith("Bode: not enough data yet: 1 of 2 periods")
    src.step(10_000)
    assert src.finished
    b = src.bode()
    path = tmp_path / "run.npz"  # a replay of the run shows the same estimate
    save_recording(path, c, src.sim.run(), src.sim.dt)
    replayed = ReplaySource(load_recording(path))
    replayed.step(10_000)
    again = replayed.bode()
    assert again.status == b.status
    np.testing.assert_array_equal(again.emulated, b.emulated)
    r = run_case(c, where)
    assert b.ready and b.span == (2000, 4000)
    assert b.averages == 2 == r.summary["excitation"]["periods_averaged"]
    np.testing.assert_allclose(b.f, r.emulated.f)
    for shown, ref in ((b.emulated, r.emulated), (b.desired, r.desired)):
        assert np.array_equal(np.isfinite(shown), ref.adequate) and ref.adequate.sum() >= 35
        np.testing.assert_allclose(shown[ref.adequate], ref.h[ref.adequate], rtol=1e-9)
    np.testing.assert_allclose(b.coherence_emu, r.emulated.coherence, rtol=1e-9)
    np.testing.assert_allclose(b.analytic, desired_admittance(c, b.f))
    np.testing.assert_allclose(b.model, r.emulated_lin)
    assert b.min_coherence == est.min_coherence(2)
    f_t = r.summary["transparency_hz"]
    assert f_t is not None and f"transparency band {f_t:.1f} Hz" in b.status
    # the page's curves: dB re 1 m/N and degrees, unwrapped
    mag, phase = bode_curves(b.analytic)
    assert mag[0] == pytest.approx(20 * math.log10(abs(desired_admittance(c, np.array([1.0]))[0])))
    assert np.all(np.diff(phase) < 0) and -180 < phase[-1] < -170  # the mass line: towards -180


def test_a_live_change_of_a_force_input_drives_the_new_excitation():
    """The view's knobs change a clevis-force excitation as they change a pressure one: the
    force from the present tick on is the new input's, the ticks before stay as they were; the
    kind of input cannot change under a running simulation."""
    c, _ = excited_case(case(ctrl="pi_ff"), dataclasses.replace(SHORT_FRF, input="force"), "t.yaml", "cases[0]")
    src = LiveSource(c)
    src.step(1500)
    before = src.sim.force.copy()
    new = with_overrides(c, pressure={"type": "chirp"})
    src.apply_live(new)
    want = np.array([force_at(new.pressure, k * src.sim.dt) for k in range(len(before))])
    np.testing.assert_array_equal(src.sim.force[:1500], before[:1500])
    np.testing.assert_array_equal(src.sim.force[1500:], want[1500:])
    assert not np.array_equal(want[1500:], before[1500:])
    with pytest.raises(FamsimError, match="pressure.input: cannot change"):
        src.sim.set_pressure(dataclasses.replace(new.pressure, input="pressure"))


def test_bode_panel_says_what_it_needs_and_starts_over_when_the_input_changes():
    assert "needs a periodic pressure input" in LiveSource(case()).bode().status  # a step
    sine = {"type": "sine", "amplitude": 2e4, "frequency_hz": 2.0}
    src = LiveSource(case(duration=12.5, pressure=sine))
    src.step(6000)  # segments of 2 s (4 cycles): a settling one, then two to average
    b = src.bode()
    assert b.ready and b.span == (2000, 6000) and len(b.f) == 1 and b.f[0] == pytest.approx(2.0)
    assert np.isfinite(b.emulated[0]) and b.coherence_emu[0] > b.min_coherence  # the one line it excites
    src.apply_live(with_overrides(src.case, pressure={**sine, "frequency_hz": 4.0}))
    b = src.bode()  # another input from t = 6 s: a settling segment, then two of its own
    assert not b.ready and b.status.endswith("0 of 2 periods of 2 s to average (at t = 12.0 s)")
    src.step(6000)
    b = src.bode()
    assert b.ready and b.f[0] == pytest.approx(4.0) and b.span == (8000, 12000) and np.isfinite(b.emulated[0])


def test_the_bode_panel_shows_the_estimate_on_the_page():
    c, _ = excited_case(case(ctrl="pi_ff"), SHORT_FRF, "t.yaml", "cases[0]")
    v = LiveView(Scene("bode", (c,)), port=0)  # the loop not started: this test steps it
    try:
        v._slow()
        assert v.gui.bode.status.content.startswith("Bode: not enough data yet")
        assert not v.gui.bode.magnitude.visible  # nothing drawn but the line saying why
        v.source.step(10_000)
        v._slow()
        b = v.source.bode()
        assert v.gui.bode.status.content == b.status and "averaged" in b.status
        assert v.gui.bode.magnitude.visible and v.gui.bode.coherence.visible
        f, analytic_db, model_db, des_db, emu_db = v.gui.bode.magnitude.data
        np.testing.assert_allclose(f, b.f)
        np.testing.assert_allclose(emu_db, 20 * np.log10(np.abs(b.emulated)))
        np.testing.assert_allclose(analytic_db, 20 * np.log10(np.abs(b.analytic)))
        _, needed, _, coh_emu = v.gui.bode.coherence.data
        np.testing.assert_allclose(coh_emu, b.coherence_emu)
        assert np.all(needed == est.min_coherence(2))
    finally:
        v.close()


# ----------------------------------------------------------------------------- the page


def test_scene_graph_holds_rig_load_ghost_and_bladder(view):
    m = view.rig_scene.model
    names = [m.body(i).name for i in range(m.nbody)]
    assert names == ["world", "piston", "clevis", "load/mass", "ghost/mass"]
    scene = view.rig_scene.scene
    moving = {name for g in scene._mesh_groups for name in [m.body(int(b)).name for b in g.body_ids]}
    assert {"piston", "clevis", "load/mass"} <= moving
    assert scene._fixed_geom_handles  # frame, barrel, crosshead, floor
    rig = view.rig_scene  # the ghost: translucent meshes of its own (mjviser's would be opaque)
    assert {m.geom(g).name for g in rig.ghost_geoms} == {"ghost/anchor", "ghost/mass"}
    assert all(h.batched_opacities[0] < 0.5 for h in rig.ghost) and not moving & {"ghost/mass"}
    mass = rig.ghost[[m.geom(g).name for g in rig.ghost_geoms].index("ghost/mass")]
    assert _wait(lambda: np.allclose(mass.position, rig.data.geom_xpos[m.geom("ghost/mass").id]))
    assert view.rig_scene.bladder is not None


def test_ghost_is_a_shell_around_the_load_so_they_never_share_a_surface():
    for scene, name in (("paper_table1.yaml", "m5_z1"), ("arm_2dof.yaml", "sine_pi_ff")):
        m = display_model(load_scene(scene_path(scene)).case(name))
        geoms = {m.geom(i).name: i for i in range(m.ngeom)}
        pairs = [(geoms[n], geoms["ghost/" + n[5:]]) for n in geoms if n.startswith("load/") and "ghost/" + n[5:] in geoms]
        assert pairs
        for load, ghost in pairs:  # same place, every size 4 % larger
            np.testing.assert_allclose(m.geom_pos[ghost], m.geom_pos[load])
            np.testing.assert_allclose(m.geom_size[ghost], GHOST_GROW * m.geom_size[load])
        tendons = [m.tendon(i).name for i in range(m.ntendon)]
        assert "ghost/spring" not in tendons and "ghost/floor_pad" not in geoms  # they would coincide
        assert m.tendon_width[m.tendon("ghost/fam").id] > m.tendon_width[m.tendon("load/fam").id]


def test_bladder_keeps_its_braid_length():
    theta0 = np.radians(28.7)
    assert bladder_scale(0.127, 0.127, theta0) == pytest.approx(1.0)
    # 10 % contraction: cos(theta) = 0.9 cos(theta0), r / r0 = sin(theta) / sin(theta0) > 1
    expected = np.sqrt(1 - (0.9 * np.cos(theta0)) ** 2) / np.sin(theta0)
    assert bladder_scale(0.9 * 0.127, 0.127, theta0) == pytest.approx(expected)
    assert expected > 1.2


def test_the_run_starts_when_the_first_browser_connects_and_idles_without_one(bare):
    passes = bare.loop.passes
    cpu = time.process_time()
    time.sleep(2.0)
    assert bare.source.sim.tick == 0  # nobody watching: nothing stepped
    assert time.process_time() - cpu < 0.04  # under 2 % of a core
    assert bare.loop.passes - passes <= 2.0 / IDLE_S + 2  # asleep, woken only by its timeout
    assert bare.gui.status.value == "waiting for a browser"
    page = Page(bare.port)
    assert _wait(lambda: bare.source.sim.time > 0.5 and bare.gui.status.value == "playing")
    second = Page(bare.port)  # a second viewer changes nothing for the first
    assert _wait(lambda: bare.loop.viewers == 2)
    t = bare.source.sim.time
    assert _wait(lambda: bare.source.sim.time > t)
    second.close()
    page.close()
    assert _wait(lambda: bare.loop.viewers == 0)
    t = bare.source.sim.time
    time.sleep(0.5)
    assert bare.source.sim.time == t  # everyone gone: idle again
    page = Page(bare.port)  # the next first viewer sees the run from its start
    assert _wait(lambda: 0.0 < bare.source.sim.time < t)
    page.close()


def test_gui_handles_and_real_time_pacing(view):
    assert view.gui.case.value == "m5_z1" and knob(view, "m").value == 5.0 and knob(view, "zeta").value == 1.0
    assert choice(view, "controller").value == "pi" and knob(view, "kp").value == 6000.0
    sim = view.source.sim
    t0, w0 = sim.time, time.time()
    time.sleep(1.5)
    rate = (sim.time - t0) / (time.time() - w0)
    assert 0.5 < rate < 1.1  # real time, capped at x1 (a slow machine shows "capped" instead)
    assert _wait(lambda: view.gui.time.value != "0.000")
    assert _wait(lambda: view.gui.nrmse.value != "–")
    assert float(view.gui.nrmse.value) >= 0.0
    assert _wait(lambda: view.gui.rtf.value != "–" and 0.5 < float(view.gui.rtf.value) < 1.1)


def test_live_knobs_go_through_the_queue(view):
    sim = view.source.sim
    knob(view, "value").value = 300.0  # as a browser would: the callback only posts
    assert _wait(lambda: sim.pressure[-1] == pytest.approx(300e3))
    assert sim.case.pressure.value == pytest.approx(300e3)
    choice(view, "controller").value = "pi_ff"
    assert _wait(lambda: sim.controller.feedforward)
    knob(view, "m").value = 7.0  # applies at reset
    time.sleep(0.2)
    assert view.source.sim.case.load.m == 5.0
    view.loop.post(view.reset)
    assert _wait(lambda: view.source.sim.case.load.m == 7.0)
    view.loop.post(view.pause)
    assert _wait(lambda: not view.loop.playing)
    t = view.source.sim.time
    time.sleep(0.3)
    assert view.source.sim.time == t
    view.loop.post(view.step_once)
    assert _wait(lambda: view.source.sim.time == pytest.approx(t + 0.001))


def test_values_from_a_client_are_clamped_or_refused_before_the_simulation(view):
    page = view.page
    page.set(knob(view, "kp"), 1e12)
    assert _wait(lambda: knob(view, "kp").value == 50000.0)  # clamped to the slider
    assert _wait(lambda: view.source.sim.case.controller.kp == 50000.0)
    assert _wait(lambda: "Kp (V/m): 1e+12 clamped to 50000" in view.gui.status.value)  # at the next refresh
    page.set(knob(view, "m"), float("nan"))  # refused: the slider goes back
    assert _wait(lambda: knob(view, "m").value == 5.0 and "m (kg): nan rejected" in view.gui.status.value)
    page.set(knob(view, "m"), -5.0)
    assert _wait(lambda: knob(view, "m").value == 1.0 and "clamped to 1" in view.gui.status.value)
    page.set(knob(view, "m"), 5.0)
    page.set(knob(view, "filter_hz"), 0.05)  # inside the slider, outside the scene's range
    assert _wait(lambda: "sensors.filter_hz: 0.05 is out of range" in view.gui.status.value)
    assert _wait(lambda: knob(view, "filter_hz").value == 0.0)  # put back on the sim thread
    page.set(choice(view, "controller"), "bang_bang")  # not one of the dropdown's options
    assert _wait(lambda: "type: 'bang_bang' rejected" in view.gui.status.value)
    assert choice(view, "controller").value == "pi" and view.source.sim.case.controller.type == "pi"
    page.set(view.gui.speed, "x1000")
    assert _wait(lambda: "speed: 'x1000' rejected" in view.gui.status.value)
    assert view.loop.pacer.speed == 1.0 and view.gui.speed.value == "x1"
    page.click(view.gui.buttons, "explode")  # an unknown button is ignored
    view.loop.post(view.reset)
    assert _wait(lambda: view.source.sim.time > 0.1)
    c = view.source.sim.case
    assert (c.load.m, c.sensors.filter_hz, c.controller.kp) == (5.0, None, 50000.0)
    assert view.loop.thread.is_alive()


def test_thread_survives_a_diverging_reset_and_recovers(view):
    view.page.set(knob(view, "m"), 1.0)  # the slider's own minimum: the emulation is unstable
    assert _wait(lambda: knob(view, "m").value == 1.0)
    view.page.click(view.gui.buttons, "reset")
    assert _wait(lambda: view.gui.status.value.startswith("error: case 'm5_z1': at t = "))
    assert "beyond the" in view.gui.status.value and view.gui.status.value.endswith("(press reset)")
    assert not view.loop.playing and view.loop.thread.is_alive()
    with urllib.request.urlopen(f"http://127.0.0.1:{view.port}", timeout=10) as r:
        assert r.status == 200  # the server still serves the page
    view.page.set(knob(view, "m"), 5.0)
    view.page.click(view.gui.buttons, "reset")
    assert _wait(lambda: view.source.sim.time > 0.3 and view.gui.status.value == "playing")


def test_any_exception_pauses_the_run_with_the_error(view, monkeypatch):
    def boom(n):
        raise RuntimeError("boom")

    monkeypatch.setattr(view.source, "step", boom)
    assert _wait(lambda: view.gui.status.value == "error: boom (press reset)")
    assert view.loop.thread.is_alive() and view.gui.rtf.value == "–"
    monkeypatch.undo()
    view.loop.post(view.reset)
    assert _wait(lambda: view.source.sim.time > 0.2 and view.gui.status.value == "playing")


def test_finished_runs_show_no_real_time_factor_and_loop_starts_again():
    v = watched(LiveView(Scene("short", (case(duration=0.3),)), port=0).start())
    try:
        assert _wait(lambda: v.gui.status.value.startswith("finished"))
        assert v.gui.rtf.value == "–" and v.gui.fps.value == "–" and v.source.finished
        cpu = time.process_time()
        time.sleep(2.0)
        assert time.process_time() - cpu < 0.04  # watched but finished: asleep too
        v.page.set(v.gui.loop, True)
        v.page.click(v.gui.buttons, "play")
        assert _wait(lambda: v.source.sim.tick < 100 and v.loop.playing)  # round again
        assert _wait(lambda: v.source.sim.tick > 200)
        assert _wait(lambda: v.source.sim.tick < 100 and v.loop.playing)
    finally:
        v.close()


def test_magnification_and_cameras_are_for_the_eye_only(view):
    view.loop.post(view.pause)
    view.gui.magnify.value = "x10"
    assert _wait(lambda: view.magnification == 10.0)
    view.loop.post(view.step_once)
    time.sleep(0.3)
    m, d = view.rig_scene.model, view.rig_scene.data
    row = view.source.frame().row
    assert d.qpos[m.joint("load/x").qposadr[0]] == pytest.approx(10 * row[X_REF])
    assert d.qpos[m.joint("ghost/x").qposadr[0]] == pytest.approx(10 * row[X_DES])
    assert d.qpos[m.joint("piston").qposadr[0]] == pytest.approx(row[X_ACT])  # true to scale
    assert view.source.sim.load.x == pytest.approx(row[X_REF], abs=1e-3)  # the run itself is untouched
    view.gui.camera.value = "close-up"
    position, look_at = view.rig_scene.cameras["close-up"]
    assert _wait(lambda: np.allclose(view.server.initial_camera.look_at, look_at))
    client = next(iter(view.server.get_clients().values()))
    assert np.allclose(client.camera.position, position) and np.allclose(client.camera.look_at, look_at)
    # It looks at the FAM, from a third of a metre.
    assert np.allclose(look_at[:2], 0.0) and d.site("fam_clevis").xpos[2] < look_at[2] < d.site("fam_anchor").xpos[2]
    assert 0.2 < np.linalg.norm(np.subtract(position, look_at)) < 0.4


def test_pickers_switch_scene_and_case(view):
    view.gui.case.value = "m7_z2"
    assert _wait(lambda: view.source.sim.case.name == "m7_z2" and knob(view, "m").value == 7.0)
    view.gui.scene.value = "paper_table2"
    assert _wait(lambda: view.source.sim.case.name == "m5_z25" and knob(view, "zeta").value == 25.0)
    view.gui.scene.value = "arm_1dof"  # a limb: the 3D scene is rebuilt around it
    assert _wait(lambda: view.source.sim.case.load.type == "mjcf")
    assert _wait(lambda: "load/forearm" in {view.rig_scene.model.body(i).name for i in range(view.rig_scene.model.nbody)})
    assert _wait(lambda: view.source.sim.time > 0.1 and view.gui.status.value.startswith("playing"))
    assert not view.gui.plots.mus.visible  # one FAM: no motor-units plot
    view.gui.scene.value = "bundle_msd"  # a case beyond a slider's range widens it
    assert _wait(lambda: view.source.sim.case.name == "instant" and knob(view, "m").value == 30.0)
    assert knob(view, "m").max == 30.0 and len(view.rig_scene.fam_tendons) == 6
    assert _wait(lambda: view.gui.plots.mus.visible and not view.gui.plots.efficiency.visible)
    assert view.gui.camera.value == "close-up"  # a bundle's FAMs are made out from close by


def test_record_and_replay(tmp_path):
    c = case(ctrl="pi_ff", duration=0.5)
    sim = Simulation(c)
    rec = sim.run()
    path = tmp_path / "t.npz"
    save_recording(path, c, rec, sim.dt)
    replay = load_recording(path)
    np.testing.assert_array_equal(replay["data"], rec.data)
    assert replay["case"] == c
    v = watched(LiveView(Scene("replay", (replay["case"],)), replay=replay, port=0).start())
    try:
        # Opens at t = 0, paused, with no error yet to speak of.
        assert _wait(lambda: v.gui.status.value == "paused")
        assert (v.gui.time.value, v.gui.nrmse.value, v.gui.rtf.value) == ("0.000", "–", "–")
        assert not v.gui.plots.mus.visible and not v.gui.sliders
        v.gui.timeline.value = 0.25
        assert _wait(lambda: v.source.tick == 250)
        assert _wait(lambda: v.gui.time.value == "0.250")
        row = rec.data[250]
        assert v.rig_scene.data.qpos[0] == pytest.approx(row[3])  # piston posed from the record
        ref = emulation_metrics(rec["t"][:251], rec["x_act"][:251], rec["x_des"][:251])["nrmse"]
        assert float(v.gui.nrmse.value) == pytest.approx(100 * ref, abs=0.006)
        v.page.set(v.gui.timeline, float("nan"))  # refused, the timeline put back
        assert _wait(lambda: "t (s): nan rejected" in v.gui.status.value and v.source.tick == 250)
        v.loop.post(v.play)
        assert _wait(lambda: v.gui.status.value.startswith("finished") and v.gui.rtf.value == "–")
        assert v.gui.timeline.value == pytest.approx(0.5)  # the timeline follows the playback
    finally:
        v.close()


def _famsim(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "famsim", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_view_cli_bad_scene_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("cases: [{name: a, load: {zeta: -1}}]\n")
    p = _famsim("view", bad, "--port", "0")
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.strip() == f"famsim: error: {bad}: cases[0].load.zeta: -1.0 is out of range; allowed: >= 0 and <= 1000"
    p = _famsim("view", "--replay", tmp_path / "none.npz")
    assert p.wait(timeout=120) == 2


def test_view_cli_serves_until_sigterm_and_exits_0():
    p = _famsim("view", "--port", "0")
    line = ""
    end = time.time() + 120
    while "famsim view: http://" not in line and time.time() < end:
        line = p.stdout.readline()
    assert "famsim view: http://127.0.0.1:" in line
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=10) == 0
    assert "warning" not in p.stderr.read()


def test_view_cli_warns_once_when_serving_to_the_network():
    assert network_warning("127.0.0.1") is None and network_warning("localhost") is None
    assert network_warning("::1") is None
    for host in ("0.0.0.0", "192.168.1.20", "myhost.example.org"):
        assert f"serving on {host}" in network_warning(host) and "\n" not in network_warning(host)
    p = _famsim("view", "--port", "0", "--host", "0.0.0.0")
    line = ""
    end = time.time() + 120
    while "famsim view: http://" not in line and time.time() < end:
        line = p.stdout.readline()
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=10) == 0
    err = [ln for ln in p.stderr.read().splitlines() if ln.strip()]
    assert [ln for ln in err if "warning" in ln] == [network_warning("0.0.0.0")]


def test_view_help_gives_the_defaults():
    out = subprocess.run([sys.executable, "-m", "famsim", "view", "--help"], capture_output=True, text=True, check=True,
                         timeout=60, env={**os.environ, "COLUMNS": "200"}).stdout
    assert "port (default 8080;" in out and "(default 127.0.0.1;" in out


CHROMIUM = "/usr/bin/chromium"


@pytest.mark.skipif(not os.path.exists(CHROMIUM) and not os.environ.get("CI"),
                    reason="Debian chromium not installed (CI installs it)")
def test_browser_draws_the_rig_and_the_gui_changes_the_readout(bare, tmp_path):
    from playwright.sync_api import sync_playwright

    view = bare
    args = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--disable-background-networking", "--disable-component-update", "--no-first-run"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=args, headless=True)
        # A small page: software WebGL draws every pixel on the CPU (1200 x 800 took 2.5 times as long).
        page = browser.new_page(viewport={"width": 900, "height": 600})
        page.goto(f"http://127.0.0.1:{view.port}", timeout=60_000)
        page.wait_for_selector("canvas", timeout=60_000)
        assert _wait(lambda: view.loop.viewers == 1 and view.loop.playing, 30)  # the page started the run
        time.sleep(3.0)  # software WebGL: let the meshes arrive and draw
        shot = tmp_path / "view.png"
        page.screenshot(path=str(shot))
        from PIL import Image

        img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
        canvas = img[:, : int(img.shape[1] * 0.6)]  # the 3D view, left of the panel
        assert np.std(canvas) > 5  # something was drawn, not a blank page
        # Press "reset", then "pause", in the page: the simulation restarts, then holds, and the
        # status readout in the page says so.
        page.get_by_role("button", name="reset").click(timeout=30_000)
        assert _wait(lambda: view.source.sim.time < 2.0 and view.loop.playing, 30)
        page.get_by_role("button", name="pause").click(timeout=30_000)
        assert _wait(lambda: not view.loop.playing, 30)
        assert _wait(lambda: view.gui.status.value.startswith("paused"), 30)
        page.wait_for_function("() => [...document.querySelectorAll('input')].some(e => e.value.startsWith('paused'))",
                               timeout=30_000)
        # Pick speed x0.5 in the page's dropdown and play: the real-time-factor readout follows.
        page.get_by_role("button", name="play").click(timeout=30_000)
        page.get_by_role("combobox", name="speed").click(timeout=30_000)
        page.get_by_role("option", name="x0.5").click(timeout=30_000)
        assert _wait(lambda: view.loop.pacer.speed == 0.5, 30)
        page.get_by_role("button", name="reset").click(timeout=30_000)  # 6 s of wall time at x0.5
        page.wait_for_function(
            "() => [...document.querySelectorAll('input')].some(e => /^0\\.(4[5-9]|5[0-5])$/.test(e.value))",
            timeout=30_000)
        # A second browser watching, then leaving, changes nothing for the first.
        other = browser.new_page(viewport={"width": 400, "height": 300})
        other.goto(f"http://127.0.0.1:{view.port}", timeout=60_000)
        other.wait_for_selector("canvas", timeout=60_000)
        other.close()
        page.get_by_role("button", name="reset").click(timeout=30_000)  # the first page still drives
        assert _wait(lambda: 0.2 < view.source.sim.time < 2.0 and view.loop.playing, 30)
        assert "Connected" in page.content()
        browser.close()


def test_limb_scene_shows_the_limb_beside_the_rig():
    v = watched(LiveView(load_scene(scene_path("arm_2dof.yaml")), "sine_pi_ff", port=0).start())
    try:
        m = v.rig_scene.model
        names = {m.body(i).name for i in range(m.nbody)}
        assert {"load/upper_arm", "load/forearm", "ghost/upper_arm", "ghost/forearm"} <= names
        assert _wait(lambda: v.source.sim.time > 0.3)
        d = v.rig_scene.data
        elbow = m.joint("load/elbow").qposadr[0]
        assert _wait(lambda: abs(d.qpos[elbow]) > 1e-3)  # the emulated forearm swings in the view
        assert v.gui.zeta.value.endswith(" / –")  # no mass-spring-damper to linearize
    finally:
        v.close()


def test_bundle_scene_colours_the_mus_and_plots_recruitment():
    v = watched(LiveView(load_scene(scene_path("recruitment_arm.yaml")), "orderly_sine", port=0).start())
    try:
        assert _wait(lambda: v.source.sim.time > 0.5)
        m = v.rig_scene.model
        tendons = v.rig_scene.fam_tendons
        assert len(tendons) == 6 and not v.rig_scene.bladder.visible
        assert _wait(lambda: m.tendon_rgba[tendons[0], 3] == 1.0 and m.tendon_rgba[tendons[-1], 3] < 0.5)
        plots = v.gui.plots
        assert _wait(lambda: len(plots.mu_rows) > 2 and plots.mu_rows.array()[:, 1].max() == 1.0)  # one MU
        assert plots.mus.visible and plots.efficiency.visible  # hydraulic MUs: energy accounted
        assert v.gui.camera.value == "close-up"
    finally:
        v.close()
