"""``controller.type: external``: the position loop in another process, over UDP.

It answers the tick as a plug-in controller does (``command(measurement) -> Command``,
``reset``, ``state``, ``set_state``, ``close``): :meth:`ExternalController.command` sends the
tick's measurement (:mod:`famsim.bridge`) and waits for the answer, so ``run``, ``view`` and
snapshots need nothing special for it. Its state is famsim's side only (the command held): the
controller process keeps its own.

- **Lock-step** (default): each tick waits for its reply, up to ``bridge.timeout_s``;
  deterministic, as fast as the controller answers. A tick without a reply centres the valve
  (a miss).
- **Real time** (``bridge.realtime``): tick k is released at t0 + k dt of the wall clock and its
  reply is due one period later; a late or lost reply holds the last command (a missed
  deadline). A controller silent for ``timeout_s`` centres the valve (a miss, one per
  ``timeout_s`` of silence). The physics still advances in whole ticks: a reply in time acts
  over the whole tick, whatever its latency.

``bridge.max_misses`` misses in a row end the run (:class:`~famsim.errors.BridgeError`). Packets
of the wrong size, magic or flags, or with non-finite values, are dropped and counted
(``malformed``), as are replies to another tick (``stale``); a packet of another protocol
version ends the run at once, as does a controller that went away (an ICMP "port unreachable"
for a controller on this host). The summary's ``bridge`` section reports these counts and the
round-trip latency distribution.
"""

from __future__ import annotations

import gc
import os
import select
import socket
import struct
import time

import numpy as np

from famsim.bridge import (COMMAND_FORMAT, COMMAND_MAGIC, COMMAND_SIZE, END, HELLO, MEASUREMENT_MAGIC,
                           MEASUREMENT_SIZE, SPIN_S, VERSION, Command, Malformed, Measurement, WrongVersion,
                           pack_measurement, parse_url, unpack_command)
from famsim.config.scene import BridgeConfig
from famsim.errors import BridgeError

_END = pack_measurement(Measurement(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (), 0.0, 0.0, 0.0), END)
_RING = 256  # send times kept for the latency of replies that come late
_COMMAND_HEAD = struct.Struct(COMMAND_FORMAT[:-3])  # magic .. x_ref: all a bare valve command uses
# Real time: sleep until this long before a tick's start, then poll the clock (a sleep ends
# 50-100 us late: the kernel's timer slack and the wake-up)
_SLEEP_MARGIN_S = 100e-6


class ExternalController:
    """The far end of the bridge as a controller. Binds ``cfg.url`` when built (port 0: any free
    port, see :attr:`address`); waits for the controller's hello at the first tick."""

    def __init__(self, cfg: BridgeConfig, dt: float, u_max: float, n_mu: int, owns_pressure: bool = True) -> None:
        self.cfg, self.dt, self.u_max, self.n_mu, self.owns_pressure = cfg, dt, u_max, n_mu, owns_pressure
        host, port = parse_url(cfg.url)
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise BridgeError(f"{cfg.url}: cannot bind ({exc.strerror or exc})") from None
        self.address: tuple[str, int] = self.sock.getsockname()[:2]
        self.peer: tuple[str, int] | None = None
        self._buf = bytearray(COMMAND_SIZE + 1)  # one byte more: an oversized packet shows
        self._view = memoryview(self._buf)
        # A measurement with n_mu pressures, packed in place (the rest of p_mu stays 0)
        self._out = bytearray(MEASUREMENT_SIZE)
        self._measurement = struct.Struct(f"<4sHHIHH{9 + n_mu}d")
        self._sent = [(-1, 0.0)] * _RING  # (seq, send time) of recent ticks
        self._frozen = False  # real time: gc.freeze() done (undone at close)
        self.reset()

    @property
    def url(self) -> str:
        return f"udp://{self.address[0]}:{self.address[1]}"

    def reset(self) -> None:
        self.last = Command(0.0)  # the command held: the valve centred until a reply
        self.ticks = self.replies = self.misses = self.missed_deadlines = 0
        self.overruns = self.malformed = self.stale = 0
        self.latency: list[float] = []
        self._in_row = 0
        self._t0: float | None = None  # real time: wall-clock time of tick 0
        self._tick = -1
        self._heard = time.perf_counter()  # the last valid reply (the watchdog's start)

    def state(self) -> Command:
        return self.last

    def set_state(self, state: Command) -> None:
        self.last = state

    def close(self) -> None:
        """End the session: tell the controller the run is over, release the port."""
        if self._frozen:
            gc.unfreeze()
            self._frozen = False
        if self.sock.fileno() < 0:
            return
        if self.peer is not None:
            try:
                self.sock.send(_END)
            except OSError:
                pass  # it is gone already
        self.sock.close()

    # ------------------------------------------------------------------ the tick

    def command(self, m: Measurement) -> Command:
        if self.peer is None:
            self._hello()
        deadline = self._release(m.tick) if self.cfg.realtime else None
        seq = m.tick & 0xFFFFFFFF
        sent = time.perf_counter()
        self._sent[seq % _RING] = (seq, sent)
        if len(m.p_mu) == self.n_mu:
            self._measurement.pack_into(self._out, 0, MEASUREMENT_MAGIC, VERSION, 0, seq, self.n_mu, 0, m.t, m.dt,
                                        m.force, m.x, m.p_a, m.p_b, m.x_ref, m.v_ref, m.a_ref, *m.p_mu)
            packet = self._out
        else:
            packet = pack_measurement(m)
        try:
            self.sock.send(packet)
        except ConnectionRefusedError:
            raise self._gone(m) from None
        except BlockingIOError:
            pass  # the send buffer is full: the packet is lost, as on a busy network
        self.ticks += 1
        reply = self._await(m, seq, sent + self.cfg.timeout_s if deadline is None else deadline)
        if reply is not None:
            self.replies += 1
            self._in_row = 0
            self._heard = self._got
            self.last = reply
        elif deadline is None:  # lock-step: a miss every timeout
            self._miss(m)
        else:
            self.missed_deadlines += 1  # the last command holds ...
            if time.perf_counter() - self._heard >= (self._in_row + 1) * self.cfg.timeout_s:
                self._miss(m)  # ... unless the controller has been silent for a timeout
        return self.last

    def _release(self, tick: int) -> float:
        """Real time: sleep until tick's wall-clock start; return its reply's deadline. A tick
        famsim itself starts over a period late (or a jump: reset, restore) re-anchors the clock."""
        if self._t0 is None and not self._frozen:
            # The objects alive now (MuJoCo's, numba's, the run's arrays: ~1e5) out of the
            # collector's view: its young generations then take ~0.1 ms, not several (measured)
            gc.collect()
            gc.freeze()
            self._frozen = True
        now = time.perf_counter()
        if self._t0 is None or tick != self._tick + 1 or now > self._t0 + (tick + 1) * self.dt:
            if self._t0 is not None and tick == self._tick + 1:
                self.overruns += 1
            self._t0 = now - tick * self.dt
        self._tick = tick
        start = self._t0 + tick * self.dt
        if start - now > _SLEEP_MARGIN_S:
            time.sleep(start - now - _SLEEP_MARGIN_S)
        while time.perf_counter() < start:
            _yield()
        return start + self.dt

    def _await(self, m: Measurement, seq: int, until: float) -> Command | None:
        """The reply to ``seq`` if it comes before ``until`` (perf_counter time). In lock-step,
        polls the socket for up to ``SPIN_S`` (a process woken from sleep runs tens of
        microseconds late; in real time the CPU time polled costs more than it saves on a loaded
        machine: measured, benchmarks/bench_bridge.py), then waits in select(), whose timeout has microseconds (a socket timeout waits in whole
        milliseconds: a reply due in 0.3 ms would be given up on 1 ms late, and the next tick
        sent late)."""
        sock, buf = self.sock, self._buf
        spin_until = time.perf_counter() + (0.0 if self.cfg.realtime else SPIN_S)
        while (left := until - (now := time.perf_counter())) > 0.0:  # also bounds a flood of junk
            try:
                n = sock.recv_into(buf)
            except BlockingIOError:
                if now < spin_until:
                    _yield()
                elif not select.select((sock,), (), (), left)[0]:
                    return None
                continue
            except ConnectionRefusedError:
                raise self._gone(m) from None
            if n == COMMAND_SIZE:  # the usual reply, a bare valve command within range, read in place
                magic, version, flags, got, _, u, _ = _COMMAND_HEAD.unpack_from(buf)
                if got == seq and flags == 0 and magic == COMMAND_MAGIC and version == VERSION and \
                        -self.u_max <= u <= self.u_max:  # (False for NaN)
                    self._got = time.perf_counter()
                    self.latency.append(self._got - self._sent[seq % _RING][1])
                    return Command(u)
            try:
                got, flags, cmd = unpack_command(self._view[:n], self.n_mu)
            except WrongVersion as exc:
                raise BridgeError(f"{self.url}: the controller at {_where(self.peer)} speaks {exc}") from None
            except Malformed:
                self.malformed += 1
                continue
            if flags & HELLO:  # a controller still saying hello: not an answer
                continue
            if got != seq:
                self.stale += 1
                old_seq, old_sent = self._sent[got % _RING]
                if old_seq == got:  # a late reply to a recent tick: its round trip counts too
                    self.latency.append(time.perf_counter() - old_sent)
                continue
            self._got = time.perf_counter()
            self.latency.append(self._got - self._sent[seq % _RING][1])
            if cmd.p_mu is not None and not self.owns_pressure:
                raise BridgeError(f"{self.url}: the controller sent MU pressures at t = {m.t:.4f} s "
                                  f"(tick {m.tick}), but the task's recruitment sets them")
            if not -self.u_max <= cmd.u <= self.u_max:  # the servo amplifier's rated input
                cmd = Command(min(max(cmd.u, -self.u_max), self.u_max), cmd.p_mu, cmd.x_ref)
            return cmd
        return None

    def _miss(self, m: Measurement) -> None:
        self.misses += 1
        self._in_row += 1
        self.last = Command(0.0, self.last.p_mu)  # valve centred; MU pressures held
        if self._in_row >= self.cfg.max_misses:
            raise BridgeError(
                f"{self.url}: no reply from the controller at {_where(self.peer)} for {self._in_row} x "
                f"{self.cfg.timeout_s:g} s (bridge.max_misses x bridge.timeout_s), at t = {m.t:.4f} s "
                f"(tick {m.tick})")

    def _gone(self, m: Measurement) -> BridgeError:
        return BridgeError(f"{self.url}: the controller at {_where(self.peer)} went away (port unreachable) "
                           f"at t = {m.t:.4f} s (tick {m.tick})")

    def _hello(self) -> None:
        """Wait for a controller's hello; answer only its address from then on."""
        give_up = time.monotonic() + self.cfg.wait_s
        while (left := give_up - time.monotonic()) > 0.0:
            self.sock.settimeout(left)
            try:
                n, addr = self.sock.recvfrom_into(self._buf)
            except TimeoutError:
                break
            try:
                _, flags, _ = unpack_command(bytes(self._buf[:n]), self.n_mu)
            except WrongVersion as exc:
                raise BridgeError(f"{self.url}: the controller at {_where(addr)} speaks {exc}") from None
            except Malformed:
                self.malformed += 1
                continue
            if flags & HELLO:
                self.sock.connect(addr)
                self.sock.setblocking(False)  # from now on every wait is _await's select()
                self.peer = addr[:2]
                self._heard = time.perf_counter()
                return
        raise BridgeError(f"{self.url}: no controller said hello within bridge.wait_s = {self.cfg.wait_s:g} s "
                          f"(start one: famsim.bridge.Client, examples/bridge_client.c)")

    # ------------------------------------------------------------------ the summary

    def report(self) -> dict:
        """The summary's ``bridge`` section."""
        lat = 1e3 * np.asarray(self.latency)
        pct = dict(zip(("p50", "p90", "p99"), (float(v) for v in np.percentile(lat, (50, 90, 99))))) if lat.size else {}
        return {"url": self.url, "controller": _where(self.peer), "mode": "realtime" if self.cfg.realtime else "lock-step",
                "ticks": self.ticks, "replies": self.replies, "misses": self.misses,
                "missed_deadlines": self.missed_deadlines,
                "missed_pct": 100.0 * self.missed_deadlines / self.ticks if self.ticks else 0.0,
                "overruns": self.overruns, "malformed": self.malformed, "stale": self.stale,
                "latency_ms": {**pct, "max": float(lat.max())} if lat.size else None}


_yield = getattr(os, "sched_yield", lambda: None)  # not on Windows


def _where(addr: tuple[str, int] | None) -> str:
    return "(none)" if addr is None else f"{addr[0]}:{addr[1]}"
