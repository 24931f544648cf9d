"""MuJoCo step callbacks: FAM tendon force and hydraulic cylinder dynamics.

famsim's custom actuators are MuJoCo ``general`` actuators with ``dyntype="user"`` and/or
``biastype="user"``; their physics lives in :mod:`famsim.physics.fam`, :mod:`famsim.physics.bundle`
and :mod:`famsim.physics.hydraulics` and is reached through ``mjcb_act_dyn`` (activation rates:
chamber psi, spool, MU pressure states and energies, FAM hysteresis sliders) and ``mjcb_act_bias``
(forces). The actuator kind (``KIND_*``) picks the branch here; the FAM model is a code in the
FAM's own parameter vector, dispatched inside :func:`famsim.physics.fam.fam_force`. Every parameter is read from the model itself (``actuator_user``: a kind code, then the
parameter vector), so the callbacks are pure functions of (mjModel, mjData): any number of
famsim models, in any thread, share one installation without fighting over it.

The callbacks are numba ``cfunc``s: no Python and no GIL per call. They receive raw ``mjModel*``
and ``mjData*``; the word offsets of the few struct members they read are measured once per
process from a probe model (the pointer value of each numpy view is looked up in the struct), so
no header layout is hard-coded. The offsets are compile-time constants of closures that numba
caches on disk keyed on their values: each struct layout is compiled once, later processes load it.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import threading
from collections.abc import Iterator

import mujoco
import numpy as np
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from famsim.errors import FamsimError
from famsim.physics import bundle, fam, hydraulics as hy, kernels_stamp

# Actuator kinds (actuator_user[:, 0]); module globals are compile-time constants in the cfuncs.
KIND_FAM = 1.0  # a FAM at the pressure of its ctrl
KIND_CYLINDER = 2.0
KIND_CYLINDER_REDUCED = 3.0
KIND_FAM_MU = 4.0  # a FAM whose pressure is a state, fed by its motor unit's oil valve (famsim.bundle)
KIND_FAM_LAG = 5.0  # a FAM whose pressure lags its command (user data: FAM, tau, max rate)
KIND_FAM_GAS = 6.0  # a FAM whose air is a state, fed by its motor unit's pneumatic valve
KIND_CYLINDER_FAST = 7.0  # the reduced cylinder with its stiff damper left to MuJoCo's joint damping
NUSER = 1 + max(fam.N_PARAMS + 2, hy.N_PARAMS, bundle.N_PARAMS)

# Activation states of each kind (a FAM's hysteresis elements come after them, see
# fam.hysteresis_states): cylinder (psi_A, psi_B, spool, spool rate, Stribeck relief), reduced
# and fast (spool, rate, relief), MU pressure state and energy integrals, the lag's pressure.
ACTDIM = {KIND_FAM: 0, KIND_CYLINDER: 5, KIND_CYLINDER_REDUCED: 3, KIND_CYLINDER_FAST: 3,
          KIND_FAM_MU: bundle.ACTDIM, KIND_FAM_LAG: 1, KIND_FAM_GAS: bundle.ACTDIM}
MAX_ACT = bundle.ACTDIM + fam.MAX_HYST + 1

_PROBE_XML = f"""
<mujoco>
  <size nuser_actuator="{NUSER}"/>
  <worldbody>
    <body name="a"><joint name="s" type="slide"/><geom size=".1"/>
      <site name="p"/></body>
    <body name="b" mocap="true"><site name="q"/></body>
  </worldbody>
  <tendon><spatial name="t"><site site="p"/><site site="q"/></spatial></tendon>
  <actuator>
    <general name="c" joint="s" dyntype="user" actdim="2" biastype="user"/>
    <general tendon="t" biastype="user"/>
  </actuator>
  <sensor><actuatorfrc actuator="c"/></sensor>
</mujoco>
"""

_DATA_FIELDS = ("act", "act_dot", "ctrl", "actuator_length", "actuator_velocity")
_MODEL_FIELDS = ("actuator_user", "actuator_actadr")


def _word_offset(struct_address: int, array: np.ndarray, name: str) -> int:
    """Index of the 8-byte word of a struct that holds ``array``'s data pointer."""
    target = array.ctypes.data
    chunk = 4096
    for start in range(0, 1 << 20, chunk):  # mjData is ~160 kB; the bound only guards a bug
        words = np.ctypeslib.as_array((ctypes.c_uint64 * chunk).from_address(struct_address + 8 * start))
        hits = np.flatnonzero(words == target)
        if hits.size:
            return start + int(hits[0])
    raise FamsimError(f"cannot locate mjData/mjModel member {name!r}")


@functools.cache
def _offsets() -> dict[str, int]:
    m = mujoco.MjModel.from_xml_string(_PROBE_XML)
    d = mujoco.MjData(m)
    out = {f: _word_offset(d._address, getattr(d, f), f) for f in _DATA_FIELDS}
    out |= {f: _word_offset(m._address, getattr(m, f), f) for f in _MODEL_FIELDS}
    return out


def _pointer_at(dtype):
    """A numba intrinsic turning an integer address into a typed pointer (LLVM inttoptr)."""

    @intrinsic
    def at(typingctx, addr):
        sig = types.CPointer(dtype)(types.uint64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))

        return sig, codegen

    return at


_f64_at = _pointer_at(types.float64)
_i32_at = _pointer_at(types.int32)

_SIG = types.float64(types.CPointer(types.uint64), types.CPointer(types.uint64), types.int32)


@njit(cache=True)
def _fam_state(kind, act, eps, p):
    """(pressure, index of the first hysteresis state) of a FAM actuator with pressure states."""
    if kind == KIND_FAM_MU:
        return bundle.mu_pressure(act[0], eps, p), bundle.ACTDIM
    if kind == KIND_FAM_GAS:
        return bundle.gas_pressure(act[0], eps, p), bundle.ACTDIM
    return max(act[0], 0.0), 1  # KIND_FAM_LAG


@functools.cache
def _compiled():
    """The two cfuncs for this process's struct layout, from numba's disk cache when it has them.

    The closures hold the word offsets and the kernels' stamp, the values numba keys its cache
    on: each layout (MuJoCo build) and physics version is compiled once, later processes load it."""
    o = _offsets()
    return _cfuncs(max(o.values()) + 1, o["act"], o["act_dot"], o["ctrl"], o["actuator_length"],
                   o["actuator_velocity"], o["actuator_user"], o["actuator_actadr"], kernels_stamp())


def warm() -> None:
    """Load the cfuncs now (about a second from numba's cache): before forking workers, so that
    each inherits them instead of loading them again."""
    _compiled()


def _cfuncs(n_words: int, o_act: int, o_act_dot: int, o_ctrl: int, o_len: int, o_vel: int, o_user: int,
            o_adr: int, stamp: int):
    @cfunc(_SIG, cache=True)
    def act_dyn(m, d, i):
        stamp  # noqa: B018 -- a closure value, so in the cache key
        mw = carray(m, (n_words,))
        dw = carray(d, (n_words,))
        prm = carray(_f64_at(mw[o_user] + np.uint64(8 * NUSER * i)), (NUSER,))
        kind = prm[0]
        p = prm[1:]
        adr = carray(_i32_at(mw[o_adr]), (i + 1,))[i]
        act = carray(_f64_at(dw[o_act] + np.uint64(8 * adr)), (MAX_ACT,))
        act_dot = carray(_f64_at(dw[o_act_dot] + np.uint64(8 * adr)), (MAX_ACT,))
        u_cmd = carray(_f64_at(dw[o_ctrl]), (i + 1,))[i]
        if kind == KIND_CYLINDER:
            x = carray(_f64_at(dw[o_len]), (i + 1,))[i]
            v = carray(_f64_at(dw[o_vel]), (i + 1,))[i]
            ra, rb = hy.psi_rates(x, v, act[hy.PSI_A], act[hy.PSI_B], act[hy.SPOOL], p)
            act_dot[hy.PSI_A] = ra
            act_dot[hy.PSI_B] = rb
            act_dot[hy.SPOOL] = act[hy.SPOOL_RATE]
            act_dot[hy.SPOOL_RATE] = hy.spool_acceleration(act[hy.SPOOL], act[hy.SPOOL_RATE], u_cmd, p)
            act_dot[hy.RELIEF] = hy.relief_rate(act[hy.RELIEF], v, p)
            return 0.0
        if kind == KIND_CYLINDER_REDUCED or kind == KIND_CYLINDER_FAST:
            act_dot[hy.R_SPOOL] = act[hy.R_SPOOL_RATE]
            act_dot[hy.R_SPOOL_RATE] = hy.spool_acceleration(act[hy.R_SPOOL], act[hy.R_SPOOL_RATE], u_cmd, p)
            v = carray(_f64_at(dw[o_vel]), (i + 1,))[i]
            act_dot[hy.R_RELIEF] = hy.relief_rate(act[hy.R_RELIEF], v, p)
            return 0.0
        # A FAM: ctrl is its pressure (KIND_FAM) or its MU's pressure command
        l0 = p[fam.L0]
        x = l0 - carray(_f64_at(dw[o_len]), (i + 1,))[i]
        eps = x / l0
        if kind == KIND_FAM:
            pressure, base = u_cmd, 0
        else:
            pressure, base = _fam_state(kind, act, eps, p)
        if kind == KIND_FAM_MU or kind == KIND_FAM_GAS:
            eps_rate = -carray(_f64_at(dw[o_vel]), (i + 1,))[i] / l0
            tension = fam.fam_tension(pressure, x, act[base:], p)
            if kind == KIND_FAM_MU:
                bundle.mu_rates(act[0], u_cmd, eps, eps_rate, tension, p, act_dot)
            else:
                bundle.gas_rates(act[0], u_cmd, eps, eps_rate, tension, p, act_dot)
        elif kind == KIND_FAM_LAG:
            act_dot[0] = bundle.lag_rate(act[0], u_cmd, p[fam.N_PARAMS], p[fam.N_PARAMS + 1])
        if p[fam.HYST_N] > 0.0:
            fam.hysteresis_rates(x, act[base:], p, act_dot[base:])
        return act_dot[0]  # MuJoCo takes a one-state actuator's rate from the return value

    @cfunc(_SIG, cache=True)
    def act_bias(m, d, i):
        stamp  # noqa: B018 -- a closure value, so in the cache key
        mw = carray(m, (n_words,))
        dw = carray(d, (n_words,))
        prm = carray(_f64_at(mw[o_user] + np.uint64(8 * NUSER * i)), (NUSER,))
        kind = prm[0]
        p = prm[1:]
        length = carray(_f64_at(dw[o_len]), (i + 1,))[i]
        adr = carray(_i32_at(mw[o_adr]), (i + 1,))[i]
        act = carray(_f64_at(dw[o_act] + np.uint64(8 * adr)), (MAX_ACT,))
        if kind == KIND_CYLINDER or kind == KIND_CYLINDER_REDUCED or kind == KIND_CYLINDER_FAST:
            v = carray(_f64_at(dw[o_vel]), (i + 1,))[i]
            if kind == KIND_CYLINDER:
                pa, pb, _, _ = hy.chamber_pressures(length, act[hy.PSI_A], act[hy.PSI_B], p)
                return hy.hydraulic_force(pa, pb, p) + act[hy.RELIEF]
            if kind == KIND_CYLINDER_FAST:  # the joint's damping adds -kv v, implicitly
                return hy.fast_force(hy.spool_opening(act[hy.R_SPOOL], p), v, p) + act[hy.R_RELIEF]
            return hy.reduced_force(hy.spool_opening(act[hy.R_SPOOL], p), v, p) + act[hy.R_RELIEF]
        # A FAM on a tendon pulls: a negative tendon force
        l0 = p[fam.L0]
        x = l0 - length
        if kind == KIND_FAM:
            pressure, base = carray(_f64_at(dw[o_ctrl]), (i + 1,))[i], 0
        else:
            pressure, base = _fam_state(kind, act, x / l0, p)
        return -fam.fam_tension(pressure, x, act[base:], p)

    return act_dyn, act_bias


class _Warnings(threading.local):
    """MuJoCo's warnings, kept per thread: a warning is raised synchronously in the thread whose
    mj_step met it, so each simulation sees its own."""

    def __init__(self) -> None:
        self.messages: list[str] = []


_warned = _Warnings()


_KEPT = 100  # MuJoCo warns once per kind and model until a reset; this only bounds a runaway thread


def _keep_warning(message: str) -> None:
    if len(_warned.messages) < _KEPT:
        _warned.messages.append(message)


def mujoco_warnings() -> list[str]:
    """MuJoCo's warnings in this thread while famsim's callbacks were installed, oldest first.

    Kept instead of MuJoCo's default of printing ``WARNING: ...`` and appending to
    ``MUJOCO_LOG.TXT`` in the current folder; the caller reports them and clears the list."""
    return _warned.messages


class _Installation:
    """The process's single installation of famsim's MuJoCo callbacks and warning handler.

    MuJoCo's callbacks are process-global C function pointers, so this one object (and only it)
    sets and clears them: the first user installs, the last one out removes them, and anything
    else already installed there is refused rather than overwritten. A warning handler that
    other code set is put back when the last user leaves.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._warning_handler = None

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        dyn, bias = _compiled()
        with self._lock:
            if self._users == 0:
                for getter in (mujoco.get_mjcb_act_dyn, mujoco.get_mjcb_act_bias):
                    if getter() is not None:
                        raise FamsimError("MuJoCo actuator callbacks are already set by other code")
                mujoco.set_mjcb_act_dyn(dyn.ctypes)
                mujoco.set_mjcb_act_bias(bias.ctypes)
                self._warning_handler = mujoco.get_mju_user_warning()
                mujoco.set_mju_user_warning(_keep_warning)
            self._users += 1
        try:
            yield
        finally:
            with self._lock:
                self._users -= 1
                if self._users == 0:
                    mujoco.set_mjcb_act_dyn(None)
                    mujoco.set_mjcb_act_bias(None)
                    mujoco.set_mju_user_warning(self._warning_handler)


installed = _Installation()
"""Context manager: ``with installed(): mujoco.mj_step(...)``. Re-entrant and thread-safe."""


def actuator_user(kind: float, params: np.ndarray) -> list[float]:
    """The ``user`` data of a famsim actuator: kind code, parameter vector, zero padding."""
    row = [kind, *map(float, params)]
    if len(row) > NUSER:
        raise ValueError("too many actuator parameters")
    return row + [0.0] * (NUSER - len(row))
