"""An external controller in the loop (famsim.bridge, famsim.sim.external): the packets byte by
byte, lock-step runs identical to the built-in controllers (Python and C clients), real-time
pacing, and every fault a lab's target can produce."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import Served, builtin_loop, case, external
from famsim import bridge
from famsim.apps import cli
from famsim.bridge import (COMMAND_SIZE, Client, MEASUREMENT_SIZE, Command, Malformed, Measurement, WrongVersion,
                           pack_command, pack_measurement, parse_url, unpack_command, unpack_measurement)
from famsim.config.scene import BridgeConfig, load_scene
from famsim.errors import BridgeError
from famsim.metrics.response import emulation_metrics
from famsim.records import COLUMNS, write_csv
from famsim.sim.external import ExternalController
from famsim.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
U = COLUMNS.index("u_cmd")
M = Measurement(7, 0.007, 0.001, 51.5, -0.002, 3.1e6, 3.7e6, (2e5, 1e5), 0.011, 0.02, -0.3)


# ----------------------------------------------------------------------------- packets


def test_packet_layout_is_the_documented_one():
    """Sizes and offsets of the README's table, read back with plain struct calls."""
    assert (MEASUREMENT_SIZE, COMMAND_SIZE) == (184, 128)
    pkt = pack_measurement(M, bridge.END)
    assert pkt[:4] == b"FAMm" and struct.unpack_from("<HHIHH", pkt, 4) == (1, 1, 7, 2, 0)
    assert struct.unpack_from("<9d", pkt, 16) == (0.007, 0.001, 51.5, -0.002, 3.1e6, 3.7e6, 0.011, 0.02, -0.3)
    assert struct.unpack_from("<12d", pkt, 88) == (2e5, 1e5) + (0.0,) * 10
    assert unpack_measurement(pkt) == (bridge.END, M)
    cmd = pack_command(7, Command(-2.5, (3e5, 4e5), 0.012))
    assert cmd[:4] == b"FAMc" and struct.unpack_from("<HHII2d", cmd, 4) == (1, 6, 7, 0, -2.5, 0.012)
    assert struct.unpack_from("<2d", cmd, 32) == (3e5, 4e5)
    assert unpack_command(cmd, 2) == (7, bridge.PRESSURE | bridge.X_REF, Command(-2.5, (3e5, 4e5), 0.012))
    assert unpack_command(pack_command(9, Command(1.0)), 1) == (9, 0, Command(1.0))


def test_both_ends_send_the_packets_of_pack_measurement_and_pack_command():
    """The ends pack in place (famsim's measurement, the client's bare valve command): the same
    bytes as the module functions, a bundle's pressures included; a bare command after one with
    pressures has none left over. A reply beyond the valve's rated input comes back saturated."""
    ec = ExternalController(BridgeConfig(url="udp://127.0.0.1:0"), 0.001, 10.0, n_mu=2)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as target:
        target.settimeout(5.0)
        target.connect(ec.address)
        target.send(bridge.pack_hello())
        target.send(pack_command(7, Command(25.0)))  # queued before the measurement: read at once
        assert ec.command(M) == Command(10.0)
        assert target.recv(MEASUREMENT_SIZE + 1) == pack_measurement(M)
    ec.close()

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as famsim:
        famsim.settimeout(5.0)
        famsim.bind(("127.0.0.1", 0))
        with Client(f"udp://127.0.0.1:{famsim.getsockname()[1]}", timeout_s=5.0) as client:
            famsim.sendto(pack_measurement(M), client.sock.getsockname())
            assert client.recv_measurement() == M
            for out in (1.5, Command(-2.5, (3e5, 4e5), 0.012), -2, Command(3.0)):
                client.send_command(out)
                while (got := famsim.recv(COMMAND_SIZE + 1)) == bridge.pack_hello():
                    pass
                assert got == pack_command(7, bridge.as_command(out))
            famsim.sendto(pack_measurement(M, bridge.END), client.sock.getsockname())
            assert client.recv_measurement() is None


@pytest.mark.parametrize("packet", [
    b"FAMc",  # too short
    pack_command(1, Command(1.0)) + b"\0",  # too long
    b"XXXX" + pack_command(1, Command(1.0))[4:],  # wrong magic
    pack_command(1, Command(1.0))[:6] + b"\x08\x00" + pack_command(1, Command(1.0))[8:],  # unknown flag
    pack_command(1, Command(float("nan"))),
    pack_command(1, Command(1.0, (float("inf"),))),
])
def test_malformed_commands_are_refused(packet):
    with pytest.raises(Malformed):
        unpack_command(packet, 1)


def test_another_version_is_named():
    pkt = bytearray(pack_command(1, Command(1.0)))
    pkt[4:6] = (2).to_bytes(2, "little")
    with pytest.raises(WrongVersion, match="version 2, this famsim speaks 1"):
        unpack_command(bytes(pkt), 1)


def test_urls():
    assert parse_url("udp://127.0.0.1:47000") == ("127.0.0.1", 47000)
    assert parse_url("udp://[::1]:5") == ("::1", 5)
    for bad in ("tcp://127.0.0.1:1", "udp://127.0.0.1", "udp://127.0.0.1:70000", "127.0.0.1:4"):
        with pytest.raises(ValueError, match="use udp://HOST:PORT"):
            parse_url(bad)


# ----------------------------------------------------------------------------- lock-step


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]



@pytest.mark.parametrize("ctrl", ["pi", "pi_ff"])
def test_lock_step_python_client_gives_the_builtin_run_bit_for_bit(tmp_path, ctrl):
    c = case(ctrl=ctrl, duration=0.4, sensors={"load_cell_noise": 0.5, "filter_hz": 60.0, "seed": 3})
    ref = Simulation(c).run()
    sim = Simulation(external(c))
    with Served(sim, builtin_loop(c, sim.dt)) as client:
        rec = sim.run()
    assert client.ticks == sim.n_ticks and client.error is None
    np.testing.assert_array_equal(rec.data, ref.data)
    write_csv(ref, tmp_path / "builtin.csv")
    write_csv(rec, tmp_path / "external.csv")
    assert (tmp_path / "builtin.csv").read_bytes() == (tmp_path / "external.csv").read_bytes()
    b = rec.bridge
    assert (b["mode"], b["ticks"], b["replies"], b["misses"], b["malformed"], b["stale"]) == (
        "lock-step", sim.n_ticks, sim.n_ticks, 0, 0, 0)
    assert 0.0 < b["latency_ms"]["p50"] <= b["latency_ms"]["p90"] <= b["latency_ms"]["p99"] <= b["latency_ms"]["max"]


def test_c_client_gives_the_same_nrmse_case_after_case(tmp_path):
    """examples/bridge_client.c, built with cc, serving two cases in a row on one port (famsim
    ends each with END and binds again for the next; the client says hello again)."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    exe = tmp_path / "bridge_client"
    subprocess.run(["cc", "-O2", "-ffp-contract=off", "-o", str(exe), str(ROOT / "examples/bridge_client.c")],
                   check=True, capture_output=True, timeout=60)
    port = _free_port()
    proc = subprocess.Popen([str(exe), "127.0.0.1", str(port), "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    ticks = 0
    for c in (case(duration=0.4), case(m=7.0, k=175.0, duration=0.3)):
        ref = Simulation(c).run()
        with Simulation(external(c, url=f"udp://127.0.0.1:{port}")) as sim:
            rec = sim.run()
        ticks += sim.n_ticks
        nrmse = [emulation_metrics(r["t"], r["x_act"], r["x_des"])["nrmse"] for r in (rec, ref)]
        assert nrmse[0] == pytest.approx(nrmse[1], abs=1e-9) and nrmse[1] > 0.01  # the paper's PI: a few %
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and out.strip() == f"bridge_client: {ticks} ticks answered", err


def test_pressure_and_x_ref_owned_by_the_controller():
    """PRESSURE flag: the MU pressure acts from the next tick on, rig and twin alike: a client
    commanding 30 psi from tick 0 is exactly the scene's step at t0 = one tick. X_REF: recorded."""
    p = 206840.0
    ref = Simulation(case(duration=0.3, pressure={"t0": 1e-3})).run()
    c = case(duration=0.3, pressure={"value": 0.0})
    sim = Simulation(external(c))
    loop = builtin_loop(c, sim.dt)
    with Served(sim, lambda m: Command(loop.command(m), (p,), m.x_ref + 1e-3)):
        rec = sim.run()
    cols = [COLUMNS.index(k) for k in COLUMNS if k != "x_ref"]
    np.testing.assert_array_equal(rec.data[:, cols], ref.data[:, cols])
    np.testing.assert_array_equal(rec["x_ref"][1:], ref["x_ref"][1:] + 1e-3)
    assert rec.pressure[0] == 0.0 and np.all(rec.pressure[1:] == p)


def test_snapshot_restore_with_an_external_controller():
    """The view's path (step, snapshot, restore) with a stateless client (a P loop: the client's
    own state is its business) replays exactly; reset starts the client at tick 0 again."""
    c = case(duration=0.5)
    sim = Simulation(external(c))
    ticks = []

    def p_loop(m):
        ticks.append(m.tick)
        return 6000.0 * (m.x_ref - m.x)

    with Served(sim, p_loop):
        from conftest import assert_replays_exactly

        assert_replays_exactly(sim, before=50, after=50)
        sim.reset()
        sim.step()
    assert ticks[:3] == [0, 1, 2] and ticks[-1] == 0 and ticks.count(60) == 2  # replayed ticks asked again


def _readme_client(port: int) -> str:
    """The README's minimal client (standard library only), pointed at ``port``."""
    text = (ROOT / "README.md").read_text()
    start = text.index("import socket, struct  # a minimal famsim bridge client")
    code = text[start:text.index("```", start)]
    assert len(code.strip().splitlines()) <= 22 and "47000" in code
    return code.replace("47000", str(port))


def test_cli_run_with_an_external_controller(tmp_path, capsys):
    """`famsim run --controller external` against the README's minimal client in its own
    process: the same CSV bytes as the built-in pi, the bridge in the summary and on the row."""
    scene = tmp_path / "s.yaml"
    scene.write_text("name: s\ndefaults: {sim: {duration: 0.3}}\ncases: [{name: a}]\n")
    port = _free_port()
    client = subprocess.Popen([sys.executable, "-c", _readme_client(port)])
    code = cli.main(["run", str(scene), "--controller", "external", "--bridge", f"udp://127.0.0.1:{port}",
                     "--out", str(tmp_path / "ext")])
    out = capsys.readouterr().out
    assert code == 0 and client.wait(timeout=20) == 0  # it left at the END packet
    assert f"famsim: waiting for the controller on udp://127.0.0.1:{port} (lock-step" in out
    assert "bridge (lock-step, 127.0.0.1:" in out and "300 ticks, 0 misses, 0 missed deadlines" in out
    ref = Simulation(load_scene(scene).cases[0]).run()
    write_csv(ref, tmp_path / "pi.csv")
    assert (tmp_path / "ext/a.csv").read_bytes() == (tmp_path / "pi.csv").read_bytes()
    entry = json.loads((tmp_path / "ext/summary.json").read_text())["cases"][0]
    assert entry["controller"]["type"] == "external" and entry["controller"]["bridge"]["url"] == f"udp://127.0.0.1:{port}"
    assert entry["bridge"]["replies"] == 300 and entry["bridge"]["misses"] == 0


@pytest.mark.parametrize("flags, code, line", [
    (["--controller", "external", "--bridge", "udp://127.0.0.1:0", "--bridge-wait", "0.3"], 1,
     r"udp://127\.0\.0\.1:\d+: no controller said hello within bridge\.wait_s = 0\.3 s \(start one: "
     r"famsim\.bridge\.Client, examples/bridge_client\.c\)"),
    (["--bridge", "udp://127.0.0.1:1"], 2,
     r"command line: --bridge: the bridge flags are for an external controller; case 'a' has "
     r"controller\.type 'pi' \(add --controller external\)"),
    (["--controller", "external", "--bridge", "udp://nowhere"], 2,
     r"command line: bridge\.url: 'udp://nowhere': use udp://HOST:PORT, e\.g\. udp://127\.0\.0\.1:47000 "
     r"\(port 0-65535\)"),
    (["--controller", "external", "--bridge-timeout", "0"], 2,
     r"command line: bridge\.timeout_s: 0\.0 is out of range; allowed: > 0 and <= 600"),
])
def test_cli_faults_are_one_line(tmp_path, capsys, flags, code, line):
    scene = tmp_path / "s.yaml"
    scene.write_text("name: s\ndefaults: {sim: {duration: 0.3}}\ncases: [{name: a}]\n")
    assert cli.main(["run", str(scene), "--out", str(tmp_path / "out"), *flags]) == code
    err = capsys.readouterr().err
    assert re.fullmatch(f"famsim: error: {line}\n", err), err
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- real time


def test_realtime_paces_ticks_by_the_wall_clock_and_holds_a_late_reply():
    """0.3 s of real time at 1 kHz takes >= 0.3 s; tick 100 gets no reply: its command is the
    last one held (a missed deadline, not a miss: the controller was not silent for timeout_s)."""
    c = case(duration=0.3)
    sim = Simulation(external(c, realtime=True))
    loop = builtin_loop(c, sim.dt)

    def skip_100(m):
        return None if m.tick == 100 else loop.command(m)

    t0 = time.perf_counter()
    with Served(sim, _Skipping(skip_100)):
        rec = sim.run()
    assert time.perf_counter() - t0 >= 0.3
    b = rec.bridge
    assert b["mode"] == "realtime" and b["ticks"] == 300 and b["misses"] == 0
    assert b["missed_deadlines"] >= 1 and b["missed_pct"] == pytest.approx(100 * b["missed_deadlines"] / 300)
    assert rec.data[100, U] == rec.data[99, U] != 0.0


class _Skipping:
    """A bridge client's controller that leaves some ticks unanswered (``fn`` returns None)."""

    def __init__(self, fn) -> None:
        self.fn = fn

    def command(self, m):
        return self.fn(m)


def _raw_client(url: str, answer, hello: bytes | None = None):
    """A client by hand: say hello (or ``hello``), then for each measurement send the packets
    ``answer(measurement)`` returns (a list; empty: no reply). Returns its thread."""
    host, port = parse_url(url)

    def run():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect((host, port))
            s.settimeout(1.0)
            s.send(hello or bridge.pack_hello())
            try:
                while True:
                    flags, m = unpack_measurement(s.recv(MEASUREMENT_SIZE))
                    if flags & bridge.END:
                        return
                    for pkt in answer(m):
                        s.send(pkt)
            except (OSError, ValueError):
                return

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


# ----------------------------------------------------------------------------- faults


def test_a_missed_reply_in_lock_step_centres_the_valve_and_the_run_goes_on():
    c = case(duration=0.2)
    sim = Simulation(external(c, timeout_s=0.05))
    loop = builtin_loop(c, sim.dt)
    with Served(sim, _Skipping(lambda m: None if m.tick == 50 else loop.command(m))):
        rec = sim.run()
    assert rec.data[50, U] == 0.0 != rec.data[49, U]
    assert rec.bridge["misses"] == 1 and rec.bridge["replies"] == 199


def test_a_controller_that_never_answers_ends_the_run_after_max_misses():
    sim = Simulation(external(case(duration=0.3), timeout_s=0.05, max_misses=3))
    th = _raw_client(sim.controller.url, lambda m: [])
    t0 = time.perf_counter()
    with pytest.raises(BridgeError) as err:
        sim.run()
    took = time.perf_counter() - t0
    sim.close()
    th.join(5)
    assert 0.15 <= took < 2.0
    assert re.fullmatch(rf"{sim.controller.url}: no reply from the controller at 127\.0\.0\.1:\d+ for "
                        r"3 x 0\.05 s \(bridge\.max_misses x bridge\.timeout_s\), at t = 0\.0020 s \(tick 2\)",
                        str(err.value)), err.value


def test_no_controller_at_all():
    sim = Simulation(external(case(duration=0.3), wait_s=0.2))
    t0 = time.perf_counter()
    with pytest.raises(BridgeError, match=r"no controller said hello within bridge.wait_s = 0.2 s"):
        sim.run()
    assert time.perf_counter() - t0 < 2.0
    sim.close()


def test_malformed_and_out_of_order_packets_are_dropped_and_counted():
    """Before each right reply: a short packet, a wrong magic, a NaN and the previous tick's
    reply; the run is still the built-in one."""
    c = case(duration=0.2)
    ref = Simulation(c).run()
    sim = Simulation(external(c))
    loop = builtin_loop(c, sim.dt)

    def answer(m):
        right = pack_command(m.tick, Command(loop.command(m)))
        junk = [b"FAMc\x01\x00", b"XXXX" + right[4:], pack_command(m.tick, Command(float("nan")))]
        return junk + [pack_command(m.tick - 1, Command(9.0))] * (m.tick > 0) + [right]

    th = _raw_client(sim.controller.url, answer)
    rec = sim.run()
    sim.close()
    th.join(5)
    np.testing.assert_array_equal(rec.data, ref.data)
    assert (rec.bridge["malformed"], rec.bridge["stale"], rec.bridge["misses"]) == (3 * 200, 199, 0)


def test_a_client_that_goes_away_mid_run():
    sim = Simulation(external(case(duration=0.5), timeout_s=2.0))
    loop = builtin_loop(sim.case, sim.dt)
    host, port = parse_url(sim.controller.url)

    def leave_at_100():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect((host, port))
            s.send(bridge.pack_hello())
            for _ in range(100):
                _, m = unpack_measurement(s.recv(MEASUREMENT_SIZE))
                s.send(pack_command(m.tick, Command(loop.command(m))))
        # closed: the next measurement finds the port unreachable

    th = threading.Thread(target=leave_at_100, daemon=True)
    th.start()
    t0 = time.perf_counter()
    with pytest.raises(BridgeError, match=r"went away \(port unreachable\) at t = 0\.10[01]0 s \(tick 10[01]\)"):
        sim.run()
    # Not after max_misses (3) timeouts of 2 s: at once, or after one timeout when measurement 101
    # reached the client's queue just before it closed (UDP: then only the next send finds the
    # port unreachable).
    assert time.perf_counter() - t0 < 2.0 + 1.0
    sim.close()
    th.join(5)


def test_a_version_mismatch_ends_the_run_at_the_first_packet():
    sim = Simulation(external(case(duration=0.3), timeout_s=5.0))
    hello = bytearray(bridge.pack_hello())
    hello[4:6] = (2).to_bytes(2, "little")
    th = _raw_client(sim.controller.url, lambda m: [], hello=bytes(hello))
    t0 = time.perf_counter()
    with pytest.raises(BridgeError, match=r"speaks bridge protocol version 2, this famsim speaks 1$"):
        sim.run()
    assert time.perf_counter() - t0 < 1.0
    sim.close()
    th.join(5)


def test_a_port_in_use_is_one_line(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(BridgeError, match=rf"^udp://127.0.0.1:{port}: cannot bind \(Address already in use\)$"):
            Simulation(external(case(duration=0.3), url=f"udp://127.0.0.1:{port}"))


def test_the_realtime_report_is_a_distribution():
    """Percentiles of the round trips measured, in ms (linear between order statistics)."""
    sim = Simulation(external(case(duration=0.3)))
    sim.controller.latency = [1e-3 * v for v in range(1, 101)]
    sim.controller.ticks = 100
    lat = sim.controller.report()["latency_ms"]
    sim.close()
    assert lat == pytest.approx({"p50": 50.5, "p90": 90.1, "p99": 99.01, "max": 100.0})


def test_with_a_task_an_external_controller_may_not_send_mu_pressures():
    c = load_scene(ROOT / "scenes/recruitment_arm.yaml").cases[0]
    c = dataclasses.replace(c, sim=dataclasses.replace(c.sim, duration=0.05))
    sim = Simulation(external(c))
    with Served(sim, lambda m: Command(0.0, (1e5,) * len(m.p_mu))):
        with pytest.raises(BridgeError, match=r"sent MU pressures at t = 0\.0000 s \(tick 0\), but the task's "
                                              r"recruitment sets them$"):
            sim.run()


def test_the_live_view_steps_an_external_controller():
    """`famsim view --controller external` as the view drives it: the external controller is the
    simulation's controller; closing the view ends the client's run."""
    from famsim.apps.view import LiveView  # viser: only here
    from famsim.config.scene import Scene
    from test_viewer import Page

    c = external(case(duration=5.0))
    view = LiveView(Scene("ext", (c,)), port=0)
    sim = view.source.sim
    served = Served(sim, builtin_loop(c, sim.dt))
    served.thread.start()
    view.start()
    page = Page(view.port)  # the run starts when a page connects
    try:
        end = time.time() + 30
        while sim.time < 0.2 and time.time() < end:
            time.sleep(0.05)
        assert sim.time >= 0.2 and sim.controller.replies >= 200
    finally:
        page.close()
        view.close()
    served.thread.join(10)
    assert served.error is None and served.ticks >= 200
