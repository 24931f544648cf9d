"""Speed of an external controller in the loop (famsim.bridge over UDP on this host).

The controller is the paper's PI (Kp 6000, Ki 30000, +-10 V) in a separate Python process
using ``famsim.bridge.Client`` (standard library only), on the Table 1 case m = 5, zeta = 1:

  - the floor: a bare UDP ping-pong of the bridge's packet sizes between two Python processes
    (blocking recv on both sides), the round trip no Python client can beat on this host;
  - lock-step: ticks per second of a 3 s run, best of REPEATS, as the real-time factor (the
    issue's target: >= 10x real time), beside the built-in ``pi`` (numba: no Python per tick)
    and the same PI as an in-process plug-in (famsim's Python tick, the part of a bridge tick
    that is not the bridge); the bridge's cost per tick is the difference to the plug-in's;
  - real time: one run of REALTIME_S seconds paced at 1 kHz by the wall clock: missed
    deadlines (target <= 0.1 %), famsim's own overruns, round-trip latency percentiles.

The load of the machine (os.getloadavg) is printed beside: on a shared machine the real-time
numbers are the machine's as much as famsim's.

    python benchmarks/bench_bridge.py [--realtime-s 60] [--no-realtime | --realtime-only]

On a loaded machine, real-time priority for famsim and its controller (inherited by the client
process) takes the scheduler out of the deadlines: ``chrt -f 50 python benchmarks/bench_bridge.py
--realtime-only`` (needs the right to, e.g. root or CAP_SYS_NICE).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from famsim.config.scene import BridgeConfig, CaseConfig, ControllerConfig, LoadConfig, SimConfig
from famsim.sim.simulation import Simulation

REPEATS = 3
PING_PONGS = 20000
CLIENT = """
import sys
from famsim.bridge import Client
class PI:
    def reset(self): self.i = 0.0
    def command(self, m):
        e = m.x_ref - m.x
        u = 6000.0 * e + 30000.0 * self.i
        if -10.0 < u < 10.0 or (u > 0.0) != (e > 0.0):
            self.i += e * m.dt
        return max(-10.0, min(10.0, u))
print(Client(sys.argv[1]).serve(PI()))
"""
ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
buf = bytearray(256)
n, peer = s.recvfrom_into(buf)
s.connect(peer)
reply = bytes(128)
while s.recv_into(buf) != 1:
    s.send(reply)
"""


class PI:
    """The client's PI as an in-process plug-in controller (``controller.type: FILE:PI``)."""

    def __init__(self, rig) -> None:
        self.reset()

    def reset(self) -> None:
        self.i = 0.0

    def state(self) -> float:
        return self.i

    def set_state(self, state: float) -> None:
        self.i = state

    def command(self, m) -> float:
        e = m.x_ref - m.x
        u = 6000.0 * e + 30000.0 * self.i
        if -10.0 < u < 10.0 or (u > 0.0) != (e > 0.0):
            self.i += e * m.dt
        return max(-10.0, min(10.0, u))


def case(duration: float, **bridge) -> CaseConfig:
    return CaseConfig(name="m5_z1", load=LoadConfig(m=5.0, k=125.0, zeta=1.0), sim=SimConfig(duration=duration),
                      controller=ControllerConfig(type="external"),
                      bridge=BridgeConfig(url="udp://127.0.0.1:0", **bridge))


def served(c: CaseConfig, runs: int = 1) -> list:
    """Run ``c`` ``runs`` times against one client process (one session: tick 0 restarts it)."""
    with Simulation(c) as sim:
        client = subprocess.Popen([sys.executable, "-c", CLIENT, sim.controller.url],
                                  stdout=subprocess.PIPE, text=True)
        recs = [sim.run() for _ in range(runs)]
    client.communicate(timeout=60)
    return recs


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.1f} / {five:.1f} / {fifteen:.1f} on {os.cpu_count()} cores"


def floor() -> float:
    """Round trips of a bare Python UDP ping-pong between two processes: (p50, p99) in s."""
    echo = subprocess.Popen([sys.executable, "-c", ECHO], stdout=subprocess.PIPE, text=True)
    port = int(echo.stdout.readline())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("127.0.0.1", port))
        s.send(b"hello")
        packet, buf, clock, rt = bytes(184), bytearray(256), time.perf_counter, []
        for _ in range(PING_PONGS):
            t = clock()
            s.send(packet)
            s.recv_into(buf)
            rt.append(clock() - t)
        s.send(b"!")
    echo.wait(10)
    rt.sort()
    return rt[len(rt) // 2], rt[99 * len(rt) // 100]


def lock_step() -> None:
    c = case(3.0)
    builtin = dataclasses.replace(c, controller=ControllerConfig(type="pi"))
    plugin = dataclasses.replace(c, controller=ControllerConfig(type=f"{Path(__file__).resolve()}:PI"))
    Simulation(builtin).run()  # numba caches warm
    t_builtin = min(Simulation(builtin).run().wall_s for _ in range(REPEATS))
    with Simulation(plugin) as sim:
        t_plugin = min(sim.run().wall_s for _ in range(REPEATS))
    p50, p99 = floor()
    recs = served(c, REPEATS)
    best = min(recs, key=lambda r: r.wall_s)
    n = len(best.data) - 1
    lat = best.bridge["latency_ms"]
    print(f"lock-step, Python client process ({load()}):")
    print(f"  floor: bare Python UDP ping-pong between two processes, round trip p50 {1e3 * p50:.3f} ms, "
          f"p99 {1e3 * p99:.3f} ms")
    print(f"  {n / best.wall_s:,.0f} ticks/s = {c.sim.duration / best.wall_s:.1f}x real time "
          f"(built-in pi: {c.sim.duration / t_builtin:.1f}x, the PI as an in-process plug-in: "
          f"{c.sim.duration / t_plugin:.1f}x); round trip p50 {lat['p50']:.3f} ms, p99 {lat['p99']:.3f} ms")
    print(f"  per tick: {1e6 * best.wall_s / n:.0f} us = famsim's Python tick {1e6 * t_plugin / n:.0f} us "
          f"+ the bridge {1e6 * (best.wall_s - t_plugin) / n:.0f} us (the floor's round trip: {1e6 * p50:.0f} us)")


def real_time(seconds: float) -> None:
    print(f"real time, {seconds:g} s at 1 kHz, Python client process ({load()} before):")
    t0 = time.perf_counter()
    (rec,) = served(case(seconds, realtime=True))
    wall = time.perf_counter() - t0
    b, lat = rec.bridge, rec.bridge["latency_ms"]
    print(f"  {b['ticks']} ticks in {wall:.1f} s wall; missed deadlines {b['missed_deadlines']} "
          f"({b['missed_pct']:.3f} %), overruns {b['overruns']}, misses {b['misses']}, dropped "
          f"{b['malformed'] + b['stale']}")
    print(f"  round trip p50 {lat['p50']:.3f} / p90 {lat['p90']:.3f} / p99 {lat['p99']:.3f} / max {lat['max']:.3f} ms"
          f"  ({load()} after)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realtime-s", type=float, default=60.0, help="length of the real-time run (default 60)")
    ap.add_argument("--no-realtime", action="store_true", help="lock-step only")
    ap.add_argument("--realtime-only", action="store_true", help="the real-time run only")
    args = ap.parse_args()
    if not args.realtime_only:
        lock_step()
    if not args.no_realtime:
        real_time(args.realtime_s)


if __name__ == "__main__":
    main()
