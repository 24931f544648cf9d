"""The scene keys a fit identifies: ``section.key`` (a number of a case, e.g. ``valve.c_v``),
``section.key[i]`` (an entry of a coefficient list, e.g. ``fam.eps_fit[2]``), each with its
bounds: given as ``KEY=LO:HI``, else the key's range in the scene schema, else (a list entry)
zero to twice its start, on the start's side of zero."""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from dataclasses import dataclass

from famsim.config.scene import CaseConfig, with_overrides
from famsim.errors import SceneError, brief

_KEY = re.compile(r"([a-z_]+(?:\.[a-z_0-9]+)+)(?:\[(\d+)\])?")


@dataclass(frozen=True)
class FitKey:
    """One identified key: its dotted ``path`` (fields), an entry ``index`` of a tuple field, and
    bounds in its own units."""

    name: str
    path: tuple[str, ...]
    index: int | None
    lo: float
    hi: float

    def value(self, case: CaseConfig) -> float:
        v = case
        for p in self.path:
            v = getattr(v, p)
        return float(v if self.index is None else v[self.index])

    def set(self, case: CaseConfig, value: float) -> CaseConfig:
        if self.index is not None:
            old = list(_get(case, self.path))
            old[self.index] = float(value)
            value = tuple(old)
        change: dict = {self.path[-1]: value}
        for p in reversed(self.path[1:-1]):
            change = {p: change}
        return with_overrides(case, **{self.path[0]: change})


def _get(case: CaseConfig, path: tuple[str, ...]):
    v = case
    for p in path:
        v = getattr(v, p)
    return v


def _field(path: tuple[str, ...], source: str, name: str) -> dataclasses.Field:
    cls, f = CaseConfig, None
    for i, p in enumerate(path):
        fields = {x.name: x for x in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
        if p not in fields:
            where = ".".join(path[:i]) or "a case"
            allowed = ", ".join(fields) if fields else "nothing (not a section)"
            raise SceneError(source, name, f"not a scene key: {where} has no {p!r}; allowed: {allowed}")
        f = fields[p]
        cls = typing.get_type_hints(cls)[p]
    return f, cls


def parse_keys(items: list[str], case: CaseConfig, source: str = "--fit") -> list[FitKey]:
    """``--fit KEY[,KEY...]`` (each optionally ``KEY=LO:HI``), checked against the scene schema
    and the start ``case``: a numeric key, bounds that hold the start."""
    keys: list[FitKey] = []
    for item in (s.strip() for part in items for s in part.split(",")):
        if not item:
            continue
        text, _, bounds = item.partition("=")
        m = _KEY.fullmatch(text)
        if not m:
            raise SceneError(source, brief(item), "a fitted key is section.key or section.key[i], e.g. valve.c_v")
        path, index = tuple(m.group(1).split(".")), m.group(2)
        f, tp = _field(path, source, text)
        start_val = _get(case, path)
        if index is not None:
            if typing.get_origin(tp) is not tuple or not isinstance(start_val, tuple):
                raise SceneError(source, text, "only a list of coefficients takes an index")
            if int(index) >= len(start_val):
                raise SceneError(source, text, f"index {index} beyond its {len(start_val)} entries")
            start = float(start_val[int(index)])
        else:
            if not isinstance(start_val, float):
                raise SceneError(source, text, f"{brief(start_val)} is not a number famsim can fit (a float key)")
            start = start_val
        if bounds:
            try:
                lo, hi = (float(b) for b in bounds.split(":"))
            except ValueError:
                raise SceneError(source, text, f"bounds {brief(bounds)}: give LO:HI") from None
            if not lo < hi:
                raise SceneError(source, text, f"bounds {bounds}: LO must be below HI")
        else:
            lo, hi = _schema_bounds(f.metadata, start, source, text, index is not None)
        if not lo <= start <= hi:
            raise SceneError(source, text, f"bounds {lo:g}:{hi:g} exclude the start {start:g} (the scene's value)")
        if start == 0.0:
            raise SceneError(source, text, "starts at 0: a fit scales each key by its start; give a start "
                             "(--set or the scene) away from 0")
        if any(k.name == text for k in keys):
            raise SceneError(source, text, "named twice")
        keys.append(FitKey(text, path, None if index is None else int(index), lo, hi))
    if not keys:
        raise SceneError(source, "", "name at least one key to fit")
    return keys


def _schema_bounds(meta: dict, start: float, source: str, key: str, entry: bool) -> tuple[float, float]:
    if entry or (meta.get("lo") is None and meta.get("hi") is None):
        if start == 0.0:
            raise SceneError(source, key, "starts at 0 and has no range: give bounds, KEY=LO:HI")
        return (0.0, 2.0 * start) if start > 0 else (2.0 * start, 0.0)
    lo = -math.inf if meta.get("lo") is None else meta["lo"]
    hi = math.inf if meta.get("hi") is None else meta["hi"]
    # An open end is approached, not reached: a relative margin from it.
    if meta.get("lo_open"):
        lo = lo + 1e-6 * abs(start) if lo == 0.0 else lo * (1 + 1e-9 * math.copysign(1, lo))
    if meta.get("hi_open"):
        hi = hi * (1 - 1e-9 * math.copysign(1, hi))
    return lo, hi
