"""Output folders: famsim writes only into folders it made, and never leaves half of one behind.

The rule (README, "Running scenes"):

- A default folder is ``runs/<name>`` with the name reduced to ``[A-Za-z0-9_.-]``, no leading
  dot and at most 80 characters per part, so no scene or case name can point outside ``runs/``.
- Every folder famsim makes carries :data:`MARKER`, a small JSON file saying which kind of output
  (``run`` or ``sweep``) of which scene (and, for a run, which cases) it holds.
- An existing folder is used only when it is empty or its marker says it holds the same kind of
  output of the same scene (a run: the same cases too). Anything else, a plain file, the current
  folder or one above it is refused with one line and left as it was.
- A run is written into a hidden sibling folder and swapped in as a whole at the end
  (:func:`staged`); a failure or an interrupt removes the sibling, and the previous folder stays.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

import famsim
from famsim.errors import OutputError

MARKER = ".famsim-run.json"
NAME_LIMIT = 80
# The signals that end a command like Ctrl-C (the CLI turns SIGTERM and SIGHUP into it).
INTERRUPTS = tuple(getattr(signal, s) for s in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, s))


@dataclasses.dataclass(frozen=True)
class Mark:
    """What an output folder holds: ``kind`` ``run`` or ``sweep``, of ``scene``; a run's ``cases``
    (a sweep folder gathers runs of any of its scene's cases)."""

    kind: str
    scene: str
    cases: tuple[str, ...] = ()

    def replaces(self, other: Mark) -> bool:
        return (self.kind, self.scene, sorted(self.cases)) == (other.kind, other.scene, sorted(other.cases))

    def describe(self) -> str:
        cases = f" (cases {', '.join(self.cases)})" if self.cases else ""
        return f"a famsim {self.kind} of scene {self.scene!r}{cases}"


def safe_name(name: str) -> str:
    """``name`` as one harmless path component: other characters become ``_``, runs of dots one
    dot, no leading dot (no ``..``, no hidden folder), at most :data:`NAME_LIMIT` characters,
    never empty."""
    return re.sub(r"\.{2,}", ".", re.sub(r"[^A-Za-z0-9_.-]", "_", name)).lstrip(".")[:NAME_LIMIT] or "scene"


def default_out(*parts: str | None, suffix: str = "") -> Path:
    """``runs/<part>__<part>...<suffix>`` from the given (non-None) parts, each made safe."""
    return Path("runs") / ("__".join(safe_name(p) for p in parts if p) + suffix)


@contextlib.contextmanager
def writing(out: Path) -> Iterator[None]:
    """Report a failure to write (full disk, no permission, a name too long) as one line naming
    ``out``, the folder the user chose, rather than the hidden one famsim was filling."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(str(out), f"cannot write: {exc.strerror or exc}") from None


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP until the block is done, then deliver the first one to the
    handler that was in place: a swap or a clean-up is never left half-done by an interrupt."""
    if threading.current_thread() is not threading.main_thread():
        yield  # Python runs signal handlers in the main thread only: nothing can interrupt here
        return
    caught: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _frame: caught.append(signum)) for s in INTERRUPTS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
        if caught:
            signal.raise_signal(caught[0])


def read_mark(folder: Path) -> Mark | None:
    """The marker of ``folder``, or None where there is none or it is not famsim's."""
    try:
        data = json.loads((folder / MARKER).read_text())
        return Mark(str(data["kind"]), str(data["scene"]), tuple(map(str, data.get("cases", ()))))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_mark(folder: Path, mark: Mark) -> None:
    data = {"famsim": famsim.__version__, "kind": mark.kind, "scene": mark.scene, "cases": list(mark.cases)}
    write_atomic(folder / MARKER, json.dumps(data, indent=1) + "\n")


def write_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all (a full disk or an interrupt leaves no partial file)."""
    tmp = path.with_name(f".famsim-{secrets.token_hex(4)}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except BaseException:
        with deferred_signals():
            tmp.unlink(missing_ok=True)
        raise


def check_out(out: Path, mark: Mark) -> Path:
    """Refuse an output folder famsim may not (re)write for ``mark``; return its absolute path."""
    out = Path(out)
    with writing(out):  # a name too long, a folder that cannot be read
        real = out.resolve()
        cwd = Path.cwd().resolve()
        if real == cwd or real in cwd.parents:
            raise OutputError(str(out), "is the current folder or one above it; name a folder for the output")
        if real.exists() and not real.is_dir():
            raise OutputError(str(out), "exists and is not a folder; choose another --out")
        if not real.is_dir():
            return real
        found = read_mark(real)
        if found is None and any(real.iterdir()):
            raise OutputError(str(out), f"is not empty and famsim did not make it (no {MARKER}); "
                              "choose another --out, or move its files away yourself")
    if found is not None and not mark.replaces(found):
        raise OutputError(str(out), f"holds {found.describe()}; {mark.describe()} may not replace "
                          "it: choose another --out")
    if not os.access(real, os.W_OK):
        raise OutputError(str(out), "cannot write: permission denied")
    return real


@contextlib.contextmanager
def staged(out: Path, mark: Mark) -> Iterator[Path]:
    """A new hidden sibling of ``out`` to write the run into; when the block ends normally it
    replaces ``out`` as a whole, else it is removed, with the folders above it made for it, and
    ``out`` stays as it was."""
    real = check_out(out, mark)
    made = [p for p in real.parents if not p.exists()]  # removed again if the run does not finish
    tmp = real.with_name(f".famsim-{secrets.token_hex(4)}.tmp")  # short: any legal name of out fits
    ours = False
    try:
        with writing(out):
            real.parent.mkdir(parents=True, exist_ok=True)
            tmp.mkdir()
            ours = True
            write_mark(tmp, mark)
        yield tmp
        check_out(out, mark)  # again: the folder may have changed while the cases ran
        with deferred_signals(), writing(out):
            _swap(tmp, real)
    except BaseException:
        with deferred_signals():
            if ours:
                shutil.rmtree(tmp, ignore_errors=True)
            for folder in made:  # innermost first; one that something else wrote into stays
                with contextlib.suppress(OSError):
                    folder.rmdir()
        raise


def _swap(new: Path, dest: Path) -> None:
    """Move ``new`` onto ``dest``; a previous ``dest`` goes only once ``new`` is in its place."""
    if not dest.exists():
        new.rename(dest)
        return
    old = dest.with_name(f".famsim-{secrets.token_hex(4)}.old")
    dest.rename(old)
    try:
        new.rename(dest)
    except OSError:
        old.rename(dest)
        raise
    shutil.rmtree(old, ignore_errors=True)
