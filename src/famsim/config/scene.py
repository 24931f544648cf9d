"""Scene files: typed, validated configuration loaded from YAML.

A scene is a ``name``, an optional ``description``, ``defaults`` (any section of a case) and a
list of ``cases``; each case is the defaults deep-merged with its own keys. Every parameter of
docs/model.md §5 is a key here with that default; the *estimate* ones are marked below.

Every field carries its allowed range. A wrong key, type or value raises :class:`SceneError`,
whose one-line message names the file, the key path and what is allowed.
"""

from __future__ import annotations

import dataclasses
import keyword
import math
import re
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal


from famsim.bridge import DEFAULT_URL, parse_url
from famsim.config.expect import Bound, parse_expect
from famsim.config.paths import data_root, is_file
from famsim.config.profile import load_command, load_profile
from famsim.config.values import parse_values
from famsim.config.yamlfile import load_yaml, read_scene_text
from famsim.errors import SceneError, brief

MAX_NAME = 64  # a case name is a file name (<case>.csv) and a table column


def num(default: float | None, lo: float | None = None, hi: float | None = None,
        *, lo_open: bool = False, hi_open: bool = False, doc: str = "") -> Any:
    """A numeric field with its allowed range (open or closed at either end)."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open,
                                            "hi_open": hi_open, "doc": doc})


def _range_text(meta: dict) -> str:
    parts = []
    if meta.get("lo") is not None:
        parts.append(f"{'>' if meta['lo_open'] else '>='} {meta['lo']:g}")
    if meta.get("hi") is not None:
        parts.append(f"{'<' if meta['hi_open'] else '<='} {meta['hi']:g}")
    return " and ".join(parts)


def is_plugin(name: str) -> bool:
    """Whether a type names a plug-in class: ``module:Class`` or ``file.py:Class``."""
    return ":" in name


def plugin_file(name: str) -> str | None:
    """The file of a ``file.py:Class`` plug-in, else None (a module on the import path)."""
    module = name.rpartition(":")[0]
    return module if module.endswith(".py") else None


_MODULE = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")
_IDENT = re.compile(r"[A-Za-z_]\w*")


def _type_parser(*builtin: str) -> Callable[[Any, str, str], str]:
    """The reader of a ``type`` key: one of ``builtin``, or a plug-in class (``module:Class``, a
    dotted module on the import path, or ``file.py:Class``, the file relative to the scene)."""
    def parse(value: Any, source: str, key: str) -> str:
        if isinstance(value, str) and value in builtin:
            return value
        module, _, cls = value.rpartition(":") if isinstance(value, str) else ("", "", "")
        if not (_IDENT.fullmatch(cls) and (module.endswith(".py") or _MODULE.fullmatch(module))):
            raise SceneError(source, key, f"{value!r} is not allowed; use "
                             + ", ".join(repr(b) for b in builtin) + ", module:Class or file.py:Class")
        return value
    return parse


# Keyword arguments famsim passes to a plug-in's constructor itself; a parameter may not shadow one.
RESERVED_PARAMS = ("rig", "dt", "gravity")


def _param(value: Any, source: str, key: str) -> Any:
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise SceneError(source, key, f"{value!r} is not a finite number")
        return value
    if isinstance(value, (list, tuple)):
        return [_param(v, source, f"{key}[{i}]") for i, v in enumerate(value)]
    raise SceneError(source, key, f"{value!r} is a {type(value).__name__}; a parameter is a number, "
                     "a string, true/false or a list of them")


def parse_params(value: Any, source: str, key: str) -> dict[str, Any]:
    """A plug-in's ``params``: names (keyword arguments of its constructor) to numbers, strings,
    booleans or lists of them."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SceneError(source, key, f"expected a mapping of parameter names to values, got {value!r}")
    out = {}
    for name, v in value.items():
        sub = f"{key}.{name}"
        if not isinstance(name, str) or not _IDENT.fullmatch(name) or keyword.iskeyword(name):
            hint = "; YAML reads on/off/yes/no as true/false: quote the name" if isinstance(name, bool) else ""
            raise SceneError(source, sub, f"a parameter name is an identifier (letters, digits, _){hint}")
        if name in RESERVED_PARAMS:
            raise SceneError(source, sub, f"famsim passes {name!r} itself; rename the parameter")
        out[name] = _param(v, source, sub)
    return out


def _params_field() -> Any:
    return field(default_factory=dict, metadata={"parse": parse_params})


def _parse_url(value: Any, source: str, key: str) -> str:
    try:
        parse_url(value if isinstance(value, str) else repr(value))
    except ValueError as exc:
        raise SceneError(source, key, str(exc)) from None
    return value


@dataclass(frozen=True)
class BundleConfig:
    """A variable-recruitment bundle: FAMs in parallel, grouped into motor units (MUs).

    ``mu_fams`` lists the FAMs of each MU, smallest first (e.g. [2, 2, 2]); empty is the single
    FAM of the paper. ``mu_pressure`` is ``instant`` (each MU at its commanded pressure),
    ``hydraulic``: each MU fed by its own proportional valve from its supply, through its hose,
    against the oil's (and bladder's) compliance and the FAMs' volume change (estimates),
    ``pneumatic``: the same with polytropic air and an ISO 6358 valve, or ``pneumatic_lag``: a
    first-order lag ``tau`` toward the command, rate-limited by the valve (``max_rate``), without
    volume coupling or energy. ``mu_fam`` gives each MU its own FAM: one entry per MU, each
    deep-merged over the case's ``fam`` when the scene is read.
    """

    mu_fams: tuple[int, ...] = ()
    mu_pressure: Literal["instant", "hydraulic", "pneumatic", "pneumatic_lag"] = "instant"
    mu_fam: tuple[FamConfig, ...] = ()
    supply_pressure: float = num(700e3, 1e3, 1e7, doc="MU supply, Pa gauge (7 bar, the fits' range)")
    tank_pressure: float = num(0.0, 0.0, 1e6, doc="Pa gauge")
    bulk_modulus: float = num(5e7, 1e5, 1e10, doc="effective E of oil + bladder + hose, Pa (estimate)")
    dead_volume: float = num(5e-6, 0.0, 1e-3, doc="hose volume per MU, m^3 (estimate)")
    valve_flow: float = num(4.7e-4, 0.0, 1e-2, lo_open=True,
                            doc="MU valve flow at full opening and full supply drop, m^3/s (a G761, "
                                "63 L/min at 35 bar, at 7 bar: 28 L/min)")
    pressure_band: float = num(200e3, 1.0, 1e7, doc="proportional band of the MU valve, Pa (estimate)")
    sonic_conductance: float = num(1.5e-9, 0.0, 1e-5, doc="pneumatic MU valve: ISO 6358 C at full "
                                   "opening, m^3/(s Pa) (0.15 dm^3/(s bar): a 1 mm orifice, estimate); "
                                   "0 seals the MU")
    critical_ratio: float = num(0.3, 0.0, 0.99, doc="pneumatic MU valve: ISO 6358 b (estimate)")
    polytropic_index: float = num(1.4, 1.0, 1.67, doc="pneumatic MU air: P V^n = const (1.4: "
                                                      "adiabatic, 1: isothermal)")
    tau: float = num(0.03, 1e-4, 10.0, doc="pneumatic_lag MU: time constant, s (estimate)")
    max_rate: float = num(5e6, 1.0, 1e9, doc="pneumatic_lag MU: valve-limited dP/dt, Pa/s (estimate)")
    # all | orderly | a plug-in class (famsim.sim.recruitment), with a task
    recruitment: str = field(default="all", metadata={"parse": _type_parser("all", "orderly")})

    @property
    def n_fams(self) -> int:
        return sum(self.mu_fams) or 1


@dataclass(frozen=True)
class TaskConfig:
    """A joint-angle trajectory the FAM (bundle) tracks on a limb load, instead of a pressure
    input: angle -> FAM contraction (the limb's own path geometry) -> PID force demand ->
    recruitment -> MU pressure commands. ``steps`` alternates offset and offset + amplitude."""

    type: Literal["none", "sine", "steps"] = "none"
    joint: str | None = None
    offset_deg: float = num(15.0, -180.0, 180.0)
    amplitude_deg: float = num(10.0, 0.0, 180.0)
    frequency_hz: float = num(0.5, 0.0, 50.0, lo_open=True)
    kp: float = num(20000.0, 0.0, 1e8, doc="N/m on the FAM contraction")
    ki: float = num(40000.0, 0.0, 1e9, doc="N/(m s)")
    kd: float = num(300.0, 0.0, 1e6, doc="N s/m")


@dataclass(frozen=True)
class HysteresisConfig:
    """Strand-on-strand friction of the braid: ``elements`` elasto-slide (Maxwell-slip) elements
    along the FAM, together of initial stiffness ``stiffness`` and slip force ``force`` (the
    half-width of the hysteresis band); force 0 is off (docs/model.md §2)."""

    force: float = num(0.0, 0.0, 1e4, doc="N (0: no hysteresis)")
    stiffness: float = num(2e4, 1.0, 1e7, doc="N/m, all elements sticking")
    elements: int = num(1, 1, 8, doc="elements (1: an elasto-plastic loop; more: rounder loops)")


# Meller et al. (2014) latex fits, eq. 14-15 (as famsim.physics.fam.EPS_FIT_COEFFS, F_FIT_COEFFS)
_EPS_FIT = (1.242e-18, -2.167e-12, 1.342e-6, -0.0377)
_F_FIT = (6.239e-4, -3.479)


@dataclass(frozen=True)
class FamConfig:
    """One FAM: its model (docs/model.md §2), geometry, bladder and hysteresis (seed Table 1 and
    eq. 13-15 by default). ``braid_length`` and ``turns``, when given, set the geometry instead of
    ``r0`` and ``theta0_deg``: cos theta0 = L0 / B, r0 = B sin theta0 / (2 pi N)."""

    model: Literal["kappa", "ideal", "thick_wall"] = "kappa"
    L0: float = num(0.127, 0.01, 0.4, doc="unpressurized length, m")
    r0: float = num(0.00635, 0.001, 0.05, doc="unpressurized outer (braid) radius, m")
    theta0_deg: float = num(28.7, 5.0, 54.0, lo_open=True, hi_open=True,
                            doc="unpressurized braid angle, deg (< 54.7, the neutral angle)")
    braid_length: float | None = num(None, 0.01, 2.0, doc="B: thread length of the braid, m")
    turns: float | None = num(None, 0.05, 100.0, lo_open=True, doc="N: turns of a braid thread")
    r_inner: float | None = num(None, 1e-4, 0.05, doc="thick_wall: bladder inner radius at rest, m")
    bladder_modulus: float = num(1.0e6, 1e3, 1e9, doc="thick_wall: Young's modulus of the bladder, "
                                                      "Pa (estimate: latex)")
    bladder_stiffness: float = num(100.0, 0.0, 1e6, doc="ideal, kappa: the bladder's resistance to "
                                   "being shortened (ideal: from L0; kappa: beyond its free strain), "
                                   "N/m (estimate)")
    eps_fit: tuple[float, ...] = _EPS_FIT
    f_fit: tuple[float, ...] = _F_FIT
    hysteresis: HysteresisConfig = field(default_factory=HysteresisConfig)

    @property
    def theta0(self) -> float:
        """Braid angle at rest, rad."""
        if self.braid_length is not None and self.turns is not None:
            return math.acos(self.L0 / self.braid_length)
        return math.radians(self.theta0_deg)

    @property
    def radius(self) -> float:
        """Outer (braid) radius at rest, m."""
        if self.braid_length is not None and self.turns is not None:
            return self.braid_length * math.sin(self.theta0) / (2.0 * math.pi * self.turns)
        return self.r0


@dataclass(frozen=True)
class CylinderConfig:
    """Drive cylinder, oil and supply (docs/model.md §4-5)."""

    model: Literal["full", "reduced", "fast"] = "full"
    bore: float = num(0.0635, 0.005, 0.5, lo_open=True, doc="D, m (2.5 in)")
    rod: float = num(0.0254, 0.001, 0.4, lo_open=True, doc="d, m (1 in)")
    stroke: float = num(0.1524, 0.01, 2.0, doc="L_s, m (estimate)")
    dead_volume_a: float = num(5e-5, 0.0, 0.01, lo_open=True, doc="V_A0, m^3 (estimate)")
    dead_volume_b: float = num(5e-5, 0.0, 0.01, lo_open=True, doc="V_B0, m^3 (estimate)")
    moving_mass: float = num(3.0, 0.0, 1000.0, lo_open=True,
                             doc="m_p: piston, rod, load cell and clevis, kg (estimate)")
    clevis_mass: float = num(0.05, 0.0, 10.0, lo_open=True,
                             doc="mass beyond the load cell (clevis), kg (estimate)")
    load_cell_mass: float = num(0.1, 0.0, 10.0, lo_open=True, doc="kg (estimate)")
    bulk_modulus: float = num(1.2e9, 1e7, 1e10, doc="E, Pa (textbook)")
    supply_pressure: float = num(6.9e6, 1e5, 1e8, doc="P_S, Pa gauge (estimate)")
    tank_pressure: float = num(0.0, 0.0, 1e7, doc="P_T, Pa gauge (estimate)")
    relief_pressure: float = num(1.03e7, 1e5, 1e8, doc="chamber relief, Pa (estimate)")
    laminar_dp: float = num(1e5, 1.0, 1e7, doc="orifice laminar band of the signed root, Pa "
                                               "(estimate)")
    reduced_kv: float = num(1.5e4, 1.0, 1e8, lo_open=True,
                            doc="reduced model: stiffness of the algebraic velocity constraint, "
                                "N s/m")
    fast_kv: float = num(2e5, 1.0, 1e8, lo_open=True,
                         doc="fast model: stiffness of its velocity constraint (the joint's implicit "
                             "damper), N s/m")
    internal_leakage: float = num(0.0, 0.0, 1e-9, doc="piston-seal leakage A -> B, m^3/(s Pa) "
                                                      "(full model)")
    external_leakage: float = num(0.0, 0.0, 1e-9, doc="rod/cap-seal leakage of each chamber to the "
                                                      "outside, m^3/(s Pa) (full model)")

    @property
    def kv(self) -> float:
        """The velocity constraint's stiffness of the model in use (reduced or fast), N s/m."""
        return self.fast_kv if self.model == "fast" else self.reduced_kv


@dataclass(frozen=True)
class ValveConfig:
    """MOOG G761 servovalve (docs/model.md §5)."""

    c_v: float = num(5.61e-8, 0.0, 1e-5, lo_open=True, doc="m^3/(s V Pa^0.5) (derived)")
    bandwidth_hz: float = num(100.0, 1.0, 2000.0, doc="spool omega_v / 2 pi (estimate)")
    damping: float = num(0.7, 0.05, 5.0, doc="spool zeta_v (estimate)")
    u_max: float = num(10.0, 0.0, 100.0, lo_open=True, doc="rated input, V")


@dataclass(frozen=True)
class FrictionConfig:
    """Piston seal friction: Stribeck + Coulomb + viscous (docs/model.md §4, estimates)."""

    coulomb: float = num(150.0, 0.0, 1e5, doc="F_C, N")
    static: float = num(200.0, 0.0, 1e5, doc="F_S, N (>= F_C)")
    stribeck_velocity: float = num(0.01, 1e-6, 10.0, doc="v_S, m/s")
    viscous: float = num(1000.0, 0.0, 1e6, doc="sigma_v, N s/m")
    memory_time: float = num(1e-3, 0.0, 1.0, lo_open=True,
                             doc="tau_F, s: the Stribeck relief lags the sliding velocity by it")


@dataclass(frozen=True)
class SensorConfig:
    """Load cell (SSM-1K) and LVDT (docs/model.md §5; noise off by default)."""

    load_cell_noise: float = num(0.0, 0.0, 1000.0, doc="N RMS (0.5 is the estimate when on)")
    load_cell_full_scale: float = num(4448.0, 1.0, 1e6, doc="N")
    lvdt_noise: float = num(0.0, 0.0, 0.01, doc="m RMS (5e-6 is the estimate when on)")
    filter_hz: float | None = num(None, 0.1, 10000.0,
                                  doc="2nd-order Butterworth low-pass on the force, Hz; null = off")
    seed: int = num(0, 0, 2**63 - 1, doc="noise seed")
    tare: bool = True  # subtract the clevis weight, as a real rig zeroes its load cell


@dataclass(frozen=True)
class ControllerConfig:
    """Position loop that makes the piston follow the emulated load (docs/model.md §5-6).

    ``type`` is ``pi``, ``pi_ff``, ``replay`` (open loop: the recorded valve command of ``file``,
    CSV rows ``t, u`` in s and V, interpolated and held past its ends), ``external`` (a controller
    in another process, over the ``bridge``) or a plug-in class (``module:Class`` or
    ``file.py:Class``, the file relative to the scene: :mod:`famsim.sim.control`), built with the
    keyword arguments ``params``. ``kp``, ``ki`` and ``ff_lead_s`` are the built-ins' gains;
    ``rate_hz`` is every type's; ``delay_s`` delays the built-ins' command (pi, pi_ff, replay) by a
    transport delay, whole ticks and a linear blend between them."""

    type: str = field(default="pi", metadata={"parse": _type_parser("pi", "pi_ff", "replay", "external")})
    kp: float = num(6000.0, 0.0, 1e7, doc="V/m (tuned here)")
    ki: float = num(30000.0, 0.0, 1e9, doc="V/(m s) (tuned here)")
    rate_hz: float = num(1000.0, 10.0, 100000.0, doc="control rate, zero-order hold")
    ff_lead_s: float | None = num(None, 0.0, 0.1,
                                  doc="pi_ff: velocity feed-forward lead, s; null = the valve's "
                                      "own lag 2 zeta_v / omega_v")
    delay_s: float = num(0.0, 0.0, 1.0, doc="transport delay of the command, s (pi, pi_ff, replay)")
    file: str | None = None  # replay: the recorded valve command, CSV rows t, u (s, V)
    params: dict[str, Any] = _params_field()  # a plug-in's constructor arguments


@dataclass(frozen=True)
class BridgeConfig:
    """The link to an external controller (``controller.type: external``, :mod:`famsim.bridge`).

    famsim binds ``url`` (127.0.0.1 unless you name another interface) and waits up to
    ``wait_s`` for the controller's hello. Lock-step (default): each tick waits for its reply,
    up to ``timeout_s``; ``realtime``: ticks paced by the wall clock at the control rate, a reply
    later than its tick's period holds the last command. A tick without a reply for
    ``timeout_s`` centres the valve; ``max_misses`` of them in a row end the run."""

    url: str = field(default=DEFAULT_URL, metadata={"parse": _parse_url})
    realtime: bool = False
    timeout_s: float = num(1.0, 0.0, 600.0, lo_open=True, doc="s without a reply that make a miss")
    max_misses: int = num(3, 1, 10**9, doc="misses in a row that end the run")
    wait_s: float = num(30.0, 0.0, 3600.0, lo_open=True, doc="s to wait for the controller's hello")


@dataclass(frozen=True)
class LoadConfig:
    """The emulated load: the mass-spring-damper of eq. 12 (seed Tables 1-2), or a limb MJCF.

    For ``type: mjcf`` the FAM runs from the ``origin`` site (fixed side) through the ``via``
    sites to the ``insertion`` site (on the limb), or along an existing spatial ``tendon``; famsim
    adds that path tendon and its actuator, and moves the origin along the first segment so that
    the FAM is exactly L0 long in the rest pose (keyframe ``rest_key``, else qpos0). x is the
    tendon's shortening from L0. ``file`` is relative to the scene file, else to famsim's data.
    Any other ``type`` is a plug-in class (``module:Class`` or ``file.py:Class``) of
    :class:`famsim.sim.loads.Load`, built with the keyword arguments ``params``.
    """

    type: str = field(default="msd", metadata={"parse": _type_parser("msd", "mjcf")})
    m: float = num(5.0, 0.0, 1e4, lo_open=True, doc="m_des, kg")
    k: float = num(125.0, 0.0, 1e7, doc="k_des, N/m")
    zeta: float = num(1.0, 0.0, 1e3, doc="zeta: c = 2 zeta sqrt(k m)")
    file: str | None = None
    origin: str | None = None
    insertion: str | None = None
    via: tuple[str, ...] = ()
    tendon: str | None = None
    rest_key: str | None = None
    params: dict[str, Any] = _params_field()  # a plug-in's constructor arguments

    @property
    def c(self) -> float:
        return 2.0 * self.zeta * math.sqrt(self.k * self.m)


@dataclass(frozen=True)
class PressureConfig:
    """FAM pressure input (gauge): a step, a ramp or a sine about ``value``, or a recorded
    ``profile``: a CSV file of ``t, P`` rows (s, Pa; a header line is allowed), interpolated
    linearly and held past its ends.

    The excitations ``chirp``, ``multisine`` and ``steps`` (frequency response, ``famsim frf``)
    bring the pressure to ``value`` over ``lead_in`` by a raised-cosine ramp, then add a signal
    of peak ``amplitude``, periodic in 1/``f1_hz``, with content from ``f1_hz`` to ``f2_hz``: a
    logarithmic sweep, equal tones at every multiple of ``f1_hz`` with phases drawn from
    ``seed``, or +-amplitude steps of a maximum-length sequence (the same power at every
    multiple of ``f1_hz``; at least 2.5 steps per period of ``f2_hz``; ``seed`` picks its start).

    ``input: force`` (an excitation only) holds the pressure at ``value`` after the lead-in and
    applies the excitation instead as an external force of peak ``force_amplitude`` at the FAM
    end of the load, the rig's clevis and the twin's mass alike (a pure test of the emulator)."""

    type: Literal["step", "ramp", "sine", "profile", "chirp", "multisine", "steps"] = "step"
    value: float = num(206840.0, 0.0, 1e6, doc="Pa (30 psi)")
    t0: float = num(0.0, 0.0, 1e4, doc="s, start of the input")
    ramp_time: float = num(0.5, 0.0, 1e4, lo_open=True, doc="ramp: s from 0 to value")
    amplitude: float = num(50000.0, 0.0, 1e6, doc="sine and excitations: Pa (peak)")
    frequency_hz: float = num(1.0, 0.0, 1e3, lo_open=True, doc="sine: Hz")
    file: str | None = None
    f1_hz: float = num(0.5, 0.0, 1e3, lo_open=True, doc="excitations: lowest frequency and period 1/f1, Hz")
    f2_hz: float = num(50.0, 0.0, 1e4, lo_open=True, doc="excitations: highest frequency, Hz")
    lead_in: float = num(1.0, 0.0, 1e4, lo_open=True, doc="excitations: s to ramp up to value")
    seed: int = num(0, 0, 2**63 - 1, doc="multisine phases, start of the steps sequence")
    input: Literal["pressure", "force"] = "pressure"
    force_amplitude: float = num(10.0, 0.0, 1e4, lo_open=True,
                                 doc="input force: N (peak) of the excitation force at the clevis")

    @property
    def excitation(self) -> bool:
        return self.type in EXCITATIONS

    @property
    def force_input(self) -> bool:
        """The excitation is an external force at the FAM end of the load (pressure held)."""
        return self.input == "force"


EXCITATIONS = ("chirp", "multisine", "steps")


@dataclass(frozen=True)
class SimConfig:
    duration: float = num(3.0, 0.0, 3600.0, lo_open=True, doc="s")
    timestep: float = num(2e-4, 0.0, 0.01, lo_open=True, doc="physics step h, s")
    gravity: float = num(9.81, 0.0, 100.0, doc="m/s^2")


@dataclass(frozen=True)
class CaseConfig:
    name: str = "case"
    load: LoadConfig = field(default_factory=LoadConfig)
    fam: FamConfig = field(default_factory=FamConfig)
    bundle: BundleConfig = field(default_factory=BundleConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    cylinder: CylinderConfig = field(default_factory=CylinderConfig)
    valve: ValveConfig = field(default_factory=ValveConfig)
    friction: FrictionConfig = field(default_factory=FrictionConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    pressure: PressureConfig = field(default_factory=PressureConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    # metric -> acceptance bound (famsim.config.expect); read by its own parser
    expect: dict[str, Bound] = field(default_factory=dict, metadata={"parse": parse_expect})

    def fam_of(self, mu: int) -> FamConfig:
        """The FAM of motor unit ``mu``: its ``bundle.mu_fam`` entry, else ``fam``."""
        return self.bundle.mu_fam[mu] if self.bundle.mu_fam else self.fam

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(1.0 / (self.controller.rate_hz * self.sim.timestep))

    @property
    def n_ticks(self) -> int:
        return round(self.sim.duration * self.controller.rate_hz)


@dataclass(frozen=True)
class Scene:
    name: str
    cases: tuple[CaseConfig, ...]
    description: str = ""
    source: str = "<scene>"
    sweep: dict[str, list] = field(default_factory=dict)  # dotted key -> values (famsim sweep)

    def case(self, name: str) -> CaseConfig:
        for c in self.cases:
            if c.name == name:
                return c
        raise SceneError(self.source, "cases", f"no case named {brief(name)}; the cases are "
                         + ", ".join(c.name for c in self.cases))


# ----------------------------------------------------------------------------- validation


def _type_name(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    names = [getattr(a, "__name__", str(a)).replace("NoneType", "null") for a in
             (typing.get_args(tp) or (tp,))]
    return " or ".join(names)


def _coerce(value: Any, tp: Any, source: str, key: str) -> Any:
    """Check ``value`` against the annotation ``tp``; return it (ints widened to float)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, source, key)
    if origin is tuple:  # tuple[str, ...] from a YAML list (or a config's own tuple)
        if not isinstance(value, (list, tuple)):
            raise SceneError(source, key, f"{brief(value)} is a {type(value).__name__}; expected a list")
        (inner, _) = typing.get_args(tp)
        if dataclasses.is_dataclass(inner):  # e.g. bundle.mu_fam: a list of sections
            return tuple(build(inner, v, source, f"{key}[{i}]") for i, v in enumerate(value))
        return tuple(_coerce(v, inner, source, f"{key}[{i}]") for i, v in enumerate(value))
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise SceneError(source, key, f"{brief(value)} is not allowed; use {_type_name(tp)}")
        return value
    ok = {
        float: isinstance(value, (int, float)) and not isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        bool: isinstance(value, bool),
        str: isinstance(value, str),
    }.get(tp)
    if not ok:
        raise SceneError(source, key, f"{brief(value)} is a {type(value).__name__}; expected "
                         f"{_type_name(tp)}")
    if tp is float:
        try:
            return float(value)
        except OverflowError:  # an integer beyond any float
            raise SceneError(source, key, f"{brief(value)} is too large for a number") from None
    return value


def _check_range(value: Any, meta: dict, source: str, key: str) -> None:
    if value is None or meta.get("lo", None) is None and meta.get("hi", None) is None:
        return
    lo, hi = meta["lo"], meta["hi"]
    bad = isinstance(value, float) and not math.isfinite(value)  # ints: any size compares
    bad |= lo is not None and (value <= lo if meta["lo_open"] else value < lo)
    bad |= hi is not None and (value >= hi if meta["hi_open"] else value > hi)
    if bad:
        raise SceneError(source, key, f"{brief(value)} is out of range; allowed: {_range_text(meta)}")


def build(cls: type, data: Any, source: str, key: str) -> Any:
    """Build dataclass ``cls`` from a YAML mapping, validating every key, type and range."""
    if not isinstance(data, dict):
        raise SceneError(source, key or "(top level)", f"expected a mapping, got {brief(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for name, value in data.items():
        sub = f"{key}.{_key_text(name)}" if key else _key_text(name)
        if name not in fields:
            raise SceneError(source, sub, "unknown key; allowed: " + ", ".join(fields))
        tp = hints[name]
        if "parse" in fields[name].metadata:  # a section with its own reader (expect)
            kwargs[name] = fields[name].metadata["parse"](value, source, sub)
        elif dataclasses.is_dataclass(tp):
            kwargs[name] = build(tp, value, source, sub)
        else:
            kwargs[name] = _coerce(value, tp, source, sub)
            _check_range(kwargs[name], fields[name].metadata, source, sub)
    return cls(**kwargs)


def _key_text(name: Any) -> str:
    """A key as an error message names it: a key can be any length."""
    text = str(name)
    return text if len(text) <= 60 else text[:57] + "..."


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _merge_mu_fams(raw: dict) -> dict:
    """A case mapping with each ``bundle.mu_fam`` entry deep-merged over its ``fam`` section."""
    entries = (raw.get("bundle") or {}).get("mu_fam") if isinstance(raw.get("bundle"), dict) else None
    if not isinstance(entries, list):
        return raw
    base = raw.get("fam") if isinstance(raw.get("fam"), dict) else {}
    merged = [_merge(base, e) if isinstance(e, dict) else e for e in entries]
    return _merge(raw, {"bundle": {"mu_fam": merged}})


def _validate_fam(f: FamConfig, source: str, key: str) -> None:
    if len(f.eps_fit) != 4:
        raise SceneError(source, f"{key}.eps_fit", "give the 4 coefficients of eq. 14: [P^3, P^2, P, 1]")
    if len(f.f_fit) != 2:
        raise SceneError(source, f"{key}.f_fit", "give the 2 coefficients of eq. 15: [P, 1]")
    if (f.braid_length is None) != (f.turns is None):
        raise SceneError(source, f"{key}.braid_length", "give braid_length and turns together")
    lo, hi = (f.L0 / math.cos(math.radians(a)) for a in (5.0, 54.0))
    if f.braid_length is not None and not lo < f.braid_length < hi:
        raise SceneError(source, f"{key}.braid_length", f"{f.braid_length:g} m must lie between L0 / cos 5 deg "
                         f"({lo:.4g} m) and L0 / cos 54 deg ({hi:.4g} m): theta0 = acos(L0 / B)")
    if f.model == "thick_wall" and (f.r_inner is None or f.r_inner >= f.radius):
        raise SceneError(source, f"{key}.r_inner", f"the thick_wall model needs the bladder's inner radius, "
                         f"below the outer radius {f.radius:g} m")


def validate_case(case: CaseConfig, source: str = "<config>", key: str = "case") -> None:
    """Relations between fields that one field's range cannot express (SceneError if broken).

    Limits that need the physics (stable time steps) are checked where the model is built:
    :func:`famsim.model.checks.check_case`."""
    cyl, fr, load = case.cylinder, case.friction, case.load
    if load.type == "mjcf":
        if not load.file:
            raise SceneError(source, f"{key}.load.file", "a load of type mjcf needs its MJCF file")
        if not load.tendon and not (load.origin and load.insertion):
            raise SceneError(source, f"{key}.load", "name the FAM's origin and insertion sites, or a tendon")
        if not is_file(load.file):
            raise SceneError(source, f"{key}.load.file", f"{load.file}: no such MJCF file")
    if any(n < 1 for n in case.bundle.mu_fams):
        raise SceneError(source, f"{key}.bundle.mu_fams", "each MU needs at least one FAM")
    _validate_fam(case.fam, source, f"{key}.fam")
    mu_fam = case.bundle.mu_fam
    for j, f in enumerate(mu_fam):
        _validate_fam(f, source, f"{key}.bundle.mu_fam[{j}]")
    if mu_fam and len(mu_fam) != len(case.bundle.mu_fams):
        raise SceneError(source, f"{key}.bundle.mu_fam", f"{len(mu_fam)} entries for "
                         f"{len(case.bundle.mu_fams)} MUs: give one per MU (or none)")
    if mu_fam and case.task.type != "none" and any(f != mu_fam[0] for f in mu_fam):
        raise SceneError(source, f"{key}.bundle.mu_fam", "a joint-angle task's recruitment needs the same "
                         "FAM in every MU")
    if any(f.L0 != case.fam.L0 for f in mu_fam) and load.type == "mjcf":
        raise SceneError(source, f"{key}.bundle.mu_fam", "on a limb the FAMs share one path: every MU "
                         f"needs L0 = fam.L0 ({case.fam.L0:g} m)")
    if case.task.type != "none" and (load.type != "mjcf" or not case.task.joint):
        raise SceneError(source, f"{key}.task", "a joint-angle task needs a limb load (load.type mjcf) and task.joint")
    for section in ("controller", "load"):
        cfg = getattr(case, section)
        if cfg.params and not is_plugin(cfg.type):
            raise SceneError(source, f"{key}.{section}.params", f"params are a plug-in's; {section}.type "
                             f"{cfg.type!r} takes none")
    for name, spec in _plugin_types(case):
        file = plugin_file(spec)
        if file and not Path(file).is_file():
            raise SceneError(source, f"{key}.{name}", f"{file}: no such file")
    if case.bundle.recruitment not in ("all", "orderly") and ":" not in case.bundle.recruitment:
        raise SceneError(source, f"{key}.bundle.recruitment",
                         f"{brief(case.bundle.recruitment)}: use all, orderly or module:Class")
    if case.bundle.recruitment != "all" and case.task.type == "none":
        raise SceneError(source, f"{key}.bundle.recruitment",
                         f"{brief(case.bundle.recruitment)} recruits MUs for a joint-angle task; with no "
                         "task (task.type none) every MU follows the pressure input: set a task or use all")
    if case.bundle.n_fams > 12:
        raise SceneError(source, f"{key}.bundle.mu_fams", "at most 12 FAMs in a bundle")
    ctl = case.controller
    if ctl.type == "replay":
        if not ctl.file:
            raise SceneError(source, f"{key}.controller.file", "a replayed controller needs its CSV file "
                             "of t, u rows (s, V)")
        try:
            load_command(ctl.file)
        except (OSError, ValueError) as exc:
            raise SceneError(source, f"{key}.controller.file", str(exc)) from None
    elif ctl.file:
        raise SceneError(source, f"{key}.controller.file", f"a command file is replay's; controller.type "
                         f"{brief(ctl.type)} takes none")
    if ctl.delay_s and ctl.type not in ("pi", "pi_ff", "replay"):
        raise SceneError(source, f"{key}.controller.delay_s", f"delays the built-in controllers' command "
                         f"(pi, pi_ff, replay); controller.type {brief(ctl.type)} delays its own")
    if case.pressure.type == "profile":
        if not case.pressure.file:
            raise SceneError(source, f"{key}.pressure.file", "a pressure profile needs its CSV file")
        try:
            load_profile(case.pressure.file)
        except (OSError, ValueError) as exc:
            raise SceneError(source, f"{key}.pressure.file", str(exc)) from None
    if case.pressure.force_input and not case.pressure.excitation:
        raise SceneError(source, f"{key}.pressure.input", f"force needs an excitation pressure.type "
                         f"({', '.join(EXCITATIONS)}), not {case.pressure.type}")
    if case.pressure.force_input and (case.load.type != "msd" or case.task.type != "none"):
        raise SceneError(source, f"{key}.pressure.input", "force acts on the built-in mass-spring-damper "
                         "load (load.type msd) without a task")
    if case.pressure.excitation:
        _validate_excitation(case, source, f"{key}.pressure")
    if cyl.rod >= cyl.bore:
        raise SceneError(source, f"{key}.cylinder.rod", f"{cyl.rod:g} must be < bore ({cyl.bore:g})")
    if fr.static < fr.coulomb:
        raise SceneError(source, f"{key}.friction.static",
                         f"{fr.static:g} must be >= coulomb ({fr.coulomb:g})")
    if not cyl.tank_pressure < cyl.supply_pressure <= cyl.relief_pressure:
        raise SceneError(source, f"{key}.cylinder.supply_pressure",
                         "must satisfy tank_pressure < supply_pressure <= relief_pressure")
    if cyl.clevis_mass + cyl.load_cell_mass >= cyl.moving_mass:
        raise SceneError(source, f"{key}.cylinder.moving_mass",
                         f"{cyl.moving_mass:g} must exceed clevis_mass + load_cell_mass")
    ratio = 1.0 / (case.controller.rate_hz * case.sim.timestep)
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise SceneError(source, f"{key}.sim.timestep",
                         f"{case.sim.timestep:g} s must divide the control period "
                         f"1/{case.controller.rate_hz:g} s into whole steps")
    if case.n_ticks < 2:
        raise SceneError(source, f"{key}.sim.duration", "shorter than two control ticks")


def _validate_excitation(case: CaseConfig, source: str, key: str) -> None:
    """An excitation needs a band below the Nyquist frequency of the held input and an
    amplitude that keeps the FAM pressurized."""
    p, nyquist = case.pressure, 0.5 * case.controller.rate_hz
    if p.f2_hz <= p.f1_hz:
        raise SceneError(source, f"{key}.f2_hz", f"{p.f2_hz:g} Hz must exceed f1_hz ({p.f1_hz:g} Hz)")
    if p.f2_hz >= nyquist:
        raise SceneError(source, f"{key}.f2_hz", f"{p.f2_hz:g} Hz is not below the Nyquist frequency "
                         f"{nyquist:g} Hz of the {case.controller.rate_hz:g} Hz control rate")
    if not p.force_input and not 0.0 < p.amplitude < p.value:
        raise SceneError(source, f"{key}.amplitude", f"{p.amplitude:g} Pa is out of range; allowed: > 0 "
                         f"and < value ({p.value:g} Pa)")


def _plugin_types(case: CaseConfig) -> list[tuple[str, str]]:
    """(dotted key, plug-in type) of each plug-in the case names."""
    keys = (("controller.type", case.controller.type), ("load.type", case.load.type),
            ("bundle.recruitment", case.bundle.recruitment))
    return [(k, v) for k, v in keys if is_plugin(v)]


def _found(name: str, here: Path) -> str | None:
    """A relative file looked up beside the scene file, then in famsim's data, then in the
    working directory: its absolute path, or None."""
    for base in (here, data_root(), Path.cwd()):
        if is_file(base / name):
            return str((base / name).resolve())
    return None


def _resolve_files(case: CaseConfig, source: str) -> CaseConfig:
    """Relative load, pressure and plug-in files made absolute (:func:`_found`): a sweep's
    worker or a recording finds them from any folder."""
    here = Path(source).parent if source != "<scene>" else Path.cwd()
    for section in ("load", "pressure", "controller"):
        name = getattr(case, section).file
        if name and not Path(name).is_absolute() and (path := _found(name, here)):
            case = with_overrides(case, **{section: {"file": path}})
    for dotted, spec in _plugin_types(case):
        file, cls = plugin_file(spec), spec.rpartition(":")[2]
        if file and not Path(file).is_absolute() and (path := _found(file, here)):
            section, leaf = dotted.split(".")
            case = with_overrides(case, **{section: {leaf: f"{path}:{cls}"}})
    return case


def parse_scene(data: Any, source: str = "<scene>", default_name: str = "scene") -> Scene:
    """Validate a scene mapping (as loaded from YAML) into a :class:`Scene`."""
    if not isinstance(data, dict):
        raise SceneError(source, "", "a scene file must be a mapping with a 'cases' list")
    allowed = ("name", "description", "defaults", "cases", "sweep")
    for k in data:
        if k not in allowed:
            raise SceneError(source, _key_text(k), "unknown key; allowed: " + ", ".join(allowed))
    name = data.get("name", default_name)
    description = data.get("description", "")
    for k, v in (("name", name), ("description", description)):
        if not isinstance(v, str):
            raise SceneError(source, k, f"{brief(v)} is not a string")
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise SceneError(source, "defaults", "expected a mapping")
    if "name" in defaults:
        raise SceneError(source, "defaults.name", "each case names itself")
    build(CaseConfig, defaults, source, "defaults")
    raw_cases = data.get("cases")
    if not isinstance(raw_cases, list) or not raw_cases:
        raise SceneError(source, "cases", "expected a non-empty list of cases")
    cases, seen = [], set()
    for i, raw in enumerate(raw_cases):
        key = f"cases[{i}]"
        if not isinstance(raw, dict):
            raise SceneError(source, key, "expected a mapping")
        case = build(CaseConfig, _merge_mu_fams(_merge(defaults, raw)), source, key)
        case = _resolve_files(case, source)
        if "name" not in raw:
            case = dataclasses.replace(case, name=f"case{i}")
        if case.name in seen:
            raise SceneError(source, f"{key}.name", f"{brief(case.name)} is used twice")
        if not case.name.replace("_", "").replace("-", "").isalnum():
            raise SceneError(source, f"{key}.name", f"{brief(case.name)}: use letters, digits, _ and -")
        if len(case.name) > MAX_NAME:
            raise SceneError(source, f"{key}.name", f"{brief(case.name)} is {len(case.name)} characters "
                             f"long; allowed: at most {MAX_NAME}")
        seen.add(case.name)
        validate_case(case, source, key)
        cases.append(case)
    sweep = data.get("sweep") or {}
    if not isinstance(sweep, dict):
        raise SceneError(source, "sweep", "expected a mapping of dotted keys to value lists")
    grid = {}
    for k, v in sweep.items():
        if isinstance(v, str):
            try:
                v = parse_values(v)
            except ValueError as exc:
                raise SceneError(source, f"sweep.{_key_text(k)}", str(exc)) from None
        if not isinstance(v, list) or not v:
            raise SceneError(source, f"sweep.{_key_text(k)}", "expected a non-empty list or 'start:stop:n'")
        grid[str(k)] = v
    return Scene(name=name, cases=tuple(cases), description=description, source=source, sweep=grid)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file."""
    path = Path(path)
    source = str(path)
    return parse_scene(load_yaml(read_scene_text(path), source), source, default_name=path.stem)


def _replaced(obj: Any, changes: dict[str, Any]) -> Any:
    """``obj`` with fields replaced; a mapping for a nested section replaces fields inside it."""
    return dataclasses.replace(obj, **{
        k: _replaced(getattr(obj, k), v) if isinstance(v, dict) and dataclasses.is_dataclass(getattr(obj, k))
        else v for k, v in changes.items()})


def with_overrides(case: CaseConfig, **sections: dict[str, Any]) -> CaseConfig:
    """A copy of ``case`` with some fields of its sections replaced, e.g. controller={"type": ...}
    (or fam={"hysteresis": {"force": 5.0}} inside a nested section)."""
    return _replaced(case, sections)
