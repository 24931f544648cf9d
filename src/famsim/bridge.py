"""The controller interface: what a control tick measures, what a controller answers, and the
UDP packets that carry both to a controller in another process (``--controller external``).

This module imports only the standard library (and :mod:`famsim.errors`), so that a controller
process, a test rig's host PC or a notebook can ``import famsim.bridge`` without MuJoCo or numba.
Plug-in controllers (:mod:`famsim.sim.control`) see the same :class:`Measurement` and answer
the same :class:`Command`, so one Python controller class runs in-process or over the bridge.

Protocol version 1, every field little-endian, fixed size (README, "Your own controller and load"):

- famsim binds a UDP socket (``udp://127.0.0.1:47000`` unless told otherwise) and waits for a
  controller's **hello**: a command packet with :data:`HELLO` set. It answers only that address.
- Each control tick famsim sends a **measurement** (:data:`MEASUREMENT_FORMAT`) whose ``seq`` is
  the tick number; the controller answers a **command** (:data:`COMMAND_FORMAT`) with the same
  ``seq``. Tick 0 starts a run: reset your controller's state there.
- A measurement with :data:`END` set ends the run; it wants no answer.
"""

from __future__ import annotations

import math
import os
import re
import select
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

from famsim.errors import BridgeError

VERSION = 1
DEFAULT_URL = "udp://127.0.0.1:47000"
MAX_MU = 12  # pressure slots in a packet: a bundle has at most 12 FAMs, so at most 12 MUs

MEASUREMENT_MAGIC = b"FAMm"
COMMAND_MAGIC = b"FAMc"
# magic, version, flags, seq, n_mu, reserved | t, dt, force, x, p_a, p_b, x_ref, v_ref, a_ref | p_mu[12]
MEASUREMENT_FORMAT = "<4sHHIHH9d12d"
# magic, version, flags, seq, reserved | u, x_ref | p_mu[12]
COMMAND_FORMAT = "<4sHHII2d12d"
MEASUREMENT_SIZE = struct.calcsize(MEASUREMENT_FORMAT)  # 184 bytes
COMMAND_SIZE = struct.calcsize(COMMAND_FORMAT)  # 128 bytes

END = 0x1  # measurement flag: the run is over, no answer wanted
HELLO = 0x1  # command flags: a controller announcing itself (seq and values ignored)
PRESSURE = 0x2  # p_mu holds the MU pressure commands (else the scene's pressure input applies)
X_REF = 0x4  # x_ref holds the emulated load's position as the controller integrates it
_COMMAND_FLAGS = HELLO | PRESSURE | X_REF

# How long a waiting end of the bridge polls its socket before it sleeps in the kernel, s: a
# lock-step round trip and famsim's tick are a few tens of microseconds each (benchmarks/bench_bridge.py)
SPIN_S = 200e-6
_yield = getattr(os, "sched_yield", lambda: None)  # not on Windows

_MEASUREMENT = struct.Struct(MEASUREMENT_FORMAT)
_COMMAND = struct.Struct(COMMAND_FORMAT)
_COMMAND_HEAD = struct.Struct(COMMAND_FORMAT[:-3])  # the command up to p_mu (32 bytes)
_URL = re.compile(r"udp://(?P<host>[A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})")


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the position loop sees at one control tick (SI units)."""

    tick: int  # control tick k (the packets' seq, mod 2**32); 0 starts a run
    t: float  # k dt, s
    dt: float  # control period, s
    force: float  # load-cell force as the controller sees it (noise, tare, filter), N, + = FAM tension
    x: float  # LVDT piston position, m, + = FAM contraction (0 = mid-stroke, FAM at L0)
    p_a: float  # chamber pressures, Pa gauge (NaN for the reduced-order cylinder)
    p_b: float
    p_mu: tuple[float, ...]  # each motor unit's pressure in the rig, Pa (one for a single FAM)
    x_ref: float  # the emulated load after this tick's step under ``force``: position, m,
    v_ref: float  # velocity, m/s,
    a_ref: float  # and acceleration, m/s^2 (what the position loop is to follow)


@dataclass(frozen=True, slots=True)
class Command:
    """What a controller answers: the valve command, held over the tick (zero-order hold).

    ``p_mu`` (one pressure per MU, Pa) replaces the scene's pressure input from the next tick
    on, in the rig and in the direct-coupled twin alike; ``x_ref`` is recorded in place of
    famsim's own emulated load (a controller that integrates the admittance law itself)."""

    u: float  # valve command, V (famsim saturates it at +-valve.u_max, as the servo amplifier)
    p_mu: tuple[float, ...] | None = None
    x_ref: float | None = None


class Malformed(ValueError):
    """A packet of the wrong size, magic, flags or with non-finite values: dropped."""


class WrongVersion(ValueError):
    """A famsim packet of another protocol version."""

    def __init__(self, version: int) -> None:
        super().__init__(f"bridge protocol version {version}, this famsim speaks {VERSION}")
        self.version = version


def parse_url(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port); ValueError naming what is allowed."""
    m = _URL.fullmatch(url)
    if not m or int(m["port"]) > 65535:
        raise ValueError(f"{url!r}: use udp://HOST:PORT, e.g. {DEFAULT_URL} (port 0-65535)")
    return m["host"].strip("[]"), int(m["port"])


def _head(data: bytes, size: int, magic: bytes) -> None:
    if len(data) != size or data[:4] != magic:
        raise Malformed(f"{len(data)} bytes, magic {bytes(data[:4])!r}")
    version = int.from_bytes(data[4:6], "little")
    if version != VERSION:
        raise WrongVersion(version)


def pack_measurement(m: Measurement, flags: int = 0) -> bytes:
    n = len(m.p_mu)
    return _MEASUREMENT.pack(MEASUREMENT_MAGIC, VERSION, flags, m.tick & 0xFFFFFFFF, n, 0, m.t, m.dt, m.force,
                             m.x, m.p_a, m.p_b, m.x_ref, m.v_ref, m.a_ref, *m.p_mu, *(0.0,) * (MAX_MU - n))


def unpack_measurement(data: bytes | bytearray | memoryview) -> tuple[int, Measurement]:
    """(flags, measurement); :class:`Malformed` or :class:`WrongVersion` otherwise."""
    _head(data, MEASUREMENT_SIZE, MEASUREMENT_MAGIC)
    v = _MEASUREMENT.unpack(data)
    n = v[4]
    if n > MAX_MU:
        raise Malformed(f"n_mu {n} > {MAX_MU}")
    return v[2], Measurement(v[3], v[6], v[7], v[8], v[9], v[10], v[11], v[15:15 + n], v[12], v[13], v[14])


def pack_command(seq: int, cmd: Command, flags: int = 0) -> bytes:
    p = () if cmd.p_mu is None else tuple(cmd.p_mu)
    if len(p) > MAX_MU:
        raise ValueError(f"{len(p)} MU pressures; at most {MAX_MU}")
    flags |= (PRESSURE if cmd.p_mu is not None else 0) | (X_REF if cmd.x_ref is not None else 0)
    return _COMMAND.pack(COMMAND_MAGIC, VERSION, flags, seq & 0xFFFFFFFF, 0, cmd.u,
                         0.0 if cmd.x_ref is None else cmd.x_ref, *p, *(0.0,) * (MAX_MU - len(p)))


def pack_hello() -> bytes:
    return pack_command(0, Command(0.0), HELLO)


def unpack_command(data: bytes, n_mu: int) -> tuple[int, int, Command]:
    """(seq, flags, command) with the first ``n_mu`` pressures; :class:`Malformed` (unknown
    flags, a non-finite value that the command uses) or :class:`WrongVersion` otherwise."""
    _head(data, COMMAND_SIZE, COMMAND_MAGIC)
    _, _, flags, seq, _, u, x_ref, *p = _COMMAND.unpack(data)
    if flags & ~_COMMAND_FLAGS:
        raise Malformed(f"unknown flags {flags:#x}")
    p_mu = tuple(p[:n_mu]) if flags & PRESSURE else None
    used = (u, *(p_mu or ()), *((x_ref,) if flags & X_REF else ()))
    if not all(math.isfinite(v) for v in used):
        raise Malformed("non-finite value")
    return seq, flags, Command(u, p_mu, x_ref if flags & X_REF else None)


def as_command(out: float | Command) -> Command:
    """A controller's answer as a :class:`Command` (a bare number is the valve command)."""
    return out if isinstance(out, Command) else Command(float(out))


class Client:
    """A controller's end of the bridge, in Python.

    ``Client(url).serve(controller)`` answers every measurement of one famsim run with
    ``controller(m)`` (or ``controller.command(m)``, calling its ``reset()`` at tick 0). Or drive
    it yourself: :meth:`recv_measurement` (None once famsim ends the run), :meth:`send_command`.
    Until famsim's first measurement arrives the client says hello every 0.1 s, so either side
    may start first; ``timeout_s`` bounds every wait (then :class:`~famsim.errors.BridgeError`).

    During a run the client polls for the next measurement for up to ``spin_s`` before it
    sleeps in the kernel, as long as the last one came within ``spin_s`` of its reply: a process
    that slept is woken late (tens of microseconds, more on a virtual machine whose idle CPUs
    halt), while famsim's next lock-step tick comes a few tens of microseconds after the reply
    (in real time it comes a period later: no polling then). Between polls it yields the CPU to
    any other process that wants it. ``spin_s=0`` always sleeps.
    """

    def __init__(self, url: str = DEFAULT_URL, timeout_s: float = 30.0, spin_s: float = SPIN_S) -> None:
        self.url, self.timeout_s, self.spin_s = url, timeout_s, spin_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(parse_url(url))  # famsim's packets only; ICMP errors reach us
        self._buf = bytearray(MEASUREMENT_SIZE + 1)  # one byte more: an oversized packet shows
        self._view = memoryview(self._buf)
        self._out = bytearray(COMMAND_SIZE)  # a bare valve command: no pressures, so p_mu stays 0
        self._seq = 0
        self._running = False
        self._replied = 0.0  # perf_counter time of the last packet sent
        self._spin = True  # the last measurement came within spin_s of the reply before it

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *_) -> None:
        self.close()

    def close(self) -> None:
        self.sock.close()

    def recv_measurement(self) -> Measurement | None:
        """The next measurement of the run; None when famsim ends it."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            n = self._next_packet(deadline) if self._running else self._hello_packet(deadline)
            if n < 0:
                continue
            try:
                flags, m = unpack_measurement(self._view[:n])
            except WrongVersion as exc:
                raise BridgeError(f"{self.url}: famsim speaks {exc}") from None
            except Malformed:
                continue
            if flags & END:
                self._running = False
                return None
            if not self._running:
                self.sock.setblocking(False)  # from now on every wait is _next_packet's
                self._running = True
            self._seq = m.tick
            return m

    def _hello_packet(self, deadline: float) -> int:
        """Say hello, wait up to 0.1 s for famsim's packet: its size, or -1 (none yet)."""
        left = deadline - time.monotonic()
        if left <= 0.0:
            raise BridgeError(f"{self.url}: no measurement from famsim for {self.timeout_s:g} s")
        self._send(pack_hello())
        self.sock.settimeout(min(left, 0.1))
        try:
            return self.sock.recv_into(self._buf)
        except TimeoutError:
            return -1
        except ConnectionRefusedError:  # nobody bound there (yet, or any more)
            time.sleep(min(0.1, max(0.0, left)))
            return -1

    def _next_packet(self, deadline: float) -> int:
        """A run's next packet (non-blocking socket): polled for up to spin_s, then waited for
        in select() until ``deadline`` (monotonic time). Its size."""
        sock, buf, clock = self.sock, self._buf, time.perf_counter
        spin_until = self._replied + self.spin_s if self._spin else 0.0
        while True:
            try:
                n = sock.recv_into(buf)
                self._spin = clock() < self._replied + self.spin_s
                return n
            except BlockingIOError:
                pass
            except ConnectionRefusedError:  # an ICMP "port unreachable": famsim's port is closed
                raise BridgeError(f"{self.url}: famsim went away") from None
            if clock() < spin_until:
                _yield()
                continue
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise BridgeError(f"{self.url}: no measurement from famsim for {self.timeout_s:g} s")
            select.select((sock,), (), (), left)

    def send_command(self, command: float | Command, seq: int | None = None) -> None:
        """Answer the last measurement (or the one of tick ``seq``)."""
        seq = self._seq if seq is None else seq
        if isinstance(command, Command):
            self._send(pack_command(seq, command))
        else:  # a bare valve command: packed in place (the same bytes as pack_command's)
            _COMMAND_HEAD.pack_into(self._out, 0, COMMAND_MAGIC, VERSION, 0, seq & 0xFFFFFFFF, 0, float(command), 0.0)
            self._send(self._out)

    def _send(self, packet: bytes | bytearray) -> None:
        self._replied = time.perf_counter()
        try:
            self.sock.send(packet)
        except ConnectionRefusedError:  # an ICMP error of an earlier packet: nobody bound yet
            pass
        except BlockingIOError:  # the send buffer is full: the packet is lost, as on a busy network
            pass

    def serve(self, controller: Callable[[Measurement], float | Command | None] | object, runs: int = 1) -> int:
        """Answer ``runs`` famsim runs with ``controller``; return the ticks answered. An answer
        of None leaves that tick unanswered (to try how famsim copes with a late controller)."""
        command = getattr(controller, "command", controller)
        reset = getattr(controller, "reset", None)
        recv, send = self.recv_measurement, self.send_command
        ticks = 0
        for _ in range(runs):
            while (m := recv()) is not None:
                if m.tick == 0 and reset is not None:
                    reset()
                if (out := command(m)) is not None:
                    send(out)
                    ticks += 1
        return ticks
