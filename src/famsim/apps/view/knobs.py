"""The live view's knobs, and the check every value a browser sends goes through.

A client can send anything over the websocket — NaN, 1e12, a string no dropdown offers — so a
slider value must be a finite number (else it is rejected), is clamped to the slider's range,
and the case it makes is rebuilt through the scene files' own validation: the field ranges of
:func:`famsim.config.scene.build`, then the relations and stability limits of
:func:`famsim.model.checks.check_case`. Only a case that passes reaches a Simulation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from famsim.config.scene import CaseConfig, build
from famsim.model.checks import check_case

SOURCE = "famsim view"  # what a rejected value's message names as its origin


class Rejected(ValueError):
    """A value from a client that is not used (one line: the knob, the value, what is allowed)."""


@dataclass(frozen=True)
class Knob:
    """A slider for one numeric field of a case."""

    section: str
    key: str
    label: str
    lo: float
    hi: float
    step: float
    scale: float = 1.0  # the case's value = the slider's x scale (kPa on the slider, Pa in the case)
    live: bool = False  # applied at once; else at the next reset
    off_at_zero: bool = False  # 0 on the slider is null in the case (filter off)

    def from_case(self, case: CaseConfig) -> float:
        value = getattr(getattr(case, self.section), self.key)
        return 0.0 if value is None else value / self.scale

    def to_case(self, value: float) -> float | None:
        return None if self.off_at_zero and value == 0.0 else value * self.scale


@dataclass(frozen=True)
class Choice:
    """A dropdown for one literal field of a case."""

    section: str
    key: str
    label: str
    options: tuple[str, ...]
    live: bool = True

    def from_case(self, case: CaseConfig) -> str:
        return getattr(getattr(case, self.section), self.key)


FOLDERS = ("Mass-spring-damper load (at reset)", "FAM pressure (live)", "Controller (live)",
           "Sensors (at reset)")
SLIDERS: dict[str, tuple[Knob, ...]] = {
    FOLDERS[0]: (Knob("load", "m", "m (kg)", 1.0, 20.0, 0.1),
                 Knob("load", "k", "k (N/m)", 0.0, 1000.0, 5.0),
                 Knob("load", "zeta", "zeta", 0.0, 30.0, 0.1)),
    FOLDERS[1]: (Knob("pressure", "value", "P (kPa)", 0.0, 600.0, 1.0, 1e3, live=True),
                 Knob("pressure", "amplitude", "sine / excitation amplitude (kPa)", 0.0, 200.0, 1.0, 1e3,
                      live=True),
                 Knob("pressure", "frequency_hz", "sine frequency (Hz)", 0.1, 10.0, 0.1, live=True)),
    FOLDERS[2]: (Knob("controller", "kp", "Kp (V/m)", 0.0, 50000.0, 100.0, live=True),
                 Knob("controller", "ki", "Ki (V/(m s))", 0.0, 200000.0, 500.0, live=True)),
    FOLDERS[3]: (Knob("sensors", "load_cell_noise", "load-cell noise (N RMS)", 0.0, 5.0, 0.05),
                 Knob("sensors", "filter_hz", "filter cut-off (Hz, 0 = off)", 0.0, 200.0, 1.0,
                      off_at_zero=True)),
}
CHOICES: dict[str, tuple[Choice, ...]] = {
    FOLDERS[1]: (Choice("pressure", "type", "input",
                        ("step", "ramp", "sine", "profile", "chirp", "multisine", "steps")),),
    FOLDERS[2]: (Choice("controller", "type", "type", ("pi", "pi_ff")),),
}


def clean(label: str, raw: Any, lo: float, hi: float) -> tuple[float, str | None]:
    """A slider's value as a case may use it: a finite number, clamped to [lo, hi] (with a note
    saying so). Anything else is :class:`Rejected`."""
    allowed = f"allowed: {lo:g} to {hi:g}"
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise Rejected(f"{label}: {raw!r} rejected, not a number; {allowed}")
    value = float(raw)
    if not math.isfinite(value):
        raise Rejected(f"{label}: {value!r} rejected; {allowed}")
    clamped = min(max(value, lo), hi)
    if clamped != value:
        return clamped, f"{label}: {value:g} clamped to {clamped:g} ({allowed})"
    return value, None


def choose(label: str, raw: Any, options: tuple[str, ...] | list[str]) -> str:
    """A dropdown's value, if it is one of its options."""
    if raw not in options:
        raise Rejected(f"{label}: {raw!r} rejected; allowed: {', '.join(options)}")
    return raw


def case_with(case: CaseConfig, values: dict[tuple[str, str], Any]) -> CaseConfig:
    """``case`` with ``values`` ((section, key) -> value in the case's units) put in, validated
    as a scene file's case is (SceneError, naming the key and its allowed range, if not)."""
    data = dataclasses.asdict(case)
    for (section, key), value in values.items():
        data[section][key] = value
    new = build(CaseConfig, data, SOURCE, "")
    check_case(new, SOURCE, new.name)
    return new
