"""famsim's errors: one base class, so a caller (the CLI) catches every famsim failure at once.

Each ``str()`` is one line a user can act on. Bad input (:class:`SceneError`, :class:`DataError`)
and an output folder famsim may not write (:class:`OutputError`) end the CLI with exit 2; a run that
fails (:class:`DivergenceError`, :class:`PluginError`, :class:`BridgeError`) with exit 1.
"""

from __future__ import annotations

import reprlib


def brief(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for quoting a user's value in an error: a
    value can be huge (or expand to billions of items through YAML aliases)."""
    rep = reprlib.Repr()  # its strings cut at limit too (a file's list of columns is long)
    rep.maxlevel, rep.maxlist, rep.maxtuple, rep.maxdict, rep.maxstring, rep.maxother = 2, 4, 4, 4, limit, limit
    try:
        text = rep.repr(value)
    except ValueError:  # an int past Python's 4300-digit str() limit
        text = f"<a {type(value).__name__} too long to print>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _line(text: str, limit: int) -> str:
    """``text`` on one line of at most ``limit`` characters: the last guard of the promise of
    one short line, whatever a file name or a wrapped exception holds."""
    text = " ".join(str(text).splitlines())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class FamsimError(Exception):
    """Base of every error famsim raises on purpose."""


class SceneError(FamsimError, ValueError):
    """A scene (or a value for one) that cannot be run: ``file: key: problem``."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        # A user's values are quoted short (brief) where the message is made; the caps only guard
        # a line; the problem may list every valid name (the ~60 metric names are 1.2 kB).
        source, key, problem = _line(source, 300), _line(key, 200), _line(problem, 2000)
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{source}: {key}: {problem}" if key else f"{source}: {problem}")

    def __reduce__(self):  # rebuilt from its parts: a sweep's worker sends it back to the parent
        return type(self), (self.source, self.key, self.problem)



class ModelError(SceneError):
    """A model file (MJCF) that famsim cannot use: ``file: element: problem``."""


class DataError(SceneError):
    """A data file (recording, profile, measurement) that famsim cannot read."""


class OutputError(FamsimError):
    """An output folder famsim refuses or cannot write: ``path: problem``."""

    def __init__(self, path: str, problem: str) -> None:
        self.path, self.problem = path, problem
        super().__init__(f"{path}: {problem}")

    def __reduce__(self):
        return type(self), (self.path, self.problem)


class DivergenceError(FamsimError, RuntimeError):
    """The physics blew up (non-finite state, MuJoCo's bad-acceleration warning) or the
    emulated load left the stroke: the run's result cannot mean anything."""


class PluginError(FamsimError, RuntimeError):
    """A plug-in controller, load or recruitment that failed during a run (raised, or returned
    something famsim cannot use): which one, what, and the tick's time."""


class BridgeError(FamsimError, RuntimeError):
    """The external controller's link failed: no controller, one that stopped answering or went
    away, a version mismatch, an address famsim cannot bind."""
