"""The package's layers import only downward, with no circle and no import hidden in a function
(docs/architecture.md). Parsed with ast from the source: nothing is imported to check it."""

from __future__ import annotations

import ast
from pathlib import Path

import famsim

PACKAGE = Path(famsim.__file__).parent
# Lowest first; a module may import famsim modules of its own layer or of layers before it.
# bridge (the controller interface and its packets) sits just above errors: external controller
# processes import it with the standard library alone; config reads its URLs, sim speaks it.
LAYERS = ("errors", "bridge", "config", "physics", "records", "measurements", "model", "sim", "metrics", "fit",
          "apps")
TOP = ("famsim", "famsim.__main__", "famsim.__init__")
# The one kind of deferred import allowed: the CLI loading a heavy leaf application only for the
# command that needs it (no cycle is involved; nothing imports these back).
DEFERRED = {("famsim.apps.cli", "famsim.apps.view"): "viser and trimesh take ~4 s to import",
            ("famsim.apps.cli", "famsim.apps.video"): "MuJoCo's offscreen renderer, only for --video",
            ("famsim.apps.cli", "famsim.apps.frf"): "scipy.signal takes ~0.6 s to import, half of famsim run's start-up"}


def _module(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def _imports(tree: ast.Module, module: str) -> list[tuple[str, int, bool]]:
    """(famsim module imported, line, at module level?) for every import in the file."""
    top = {id(n) for n in tree.body}
    for node in tree.body:  # `if TYPE_CHECKING:` / try blocks at module level count as top level
        if isinstance(node, (ast.If, ast.Try)):
            top |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            base = node.module
            if node.level:  # relative import
                base = ".".join(module.split(".")[: -node.level] + [node.module])
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for name in names:
            if name == "famsim" or name.startswith("famsim."):
                out.append((name, node.lineno, id(node) in top))
    return out


def _graph() -> dict[str, list[tuple[str, int, bool]]]:
    modules = {_module(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for mod, path in modules.items():
        deps = []
        for name, line, at_top in _imports(ast.parse(path.read_text()), mod):
            # `from famsim.physics import fam` names the module famsim.physics.fam
            target = name if name in modules else name.rsplit(".", 1)[0]
            if target in modules and target != mod:
                deps.append((target, line, at_top))
        graph[mod] = deps
    return graph


def test_every_module_belongs_to_a_layer():
    loose = [m for m in _graph() if _layer(m) is None and m not in TOP]
    assert not loose, f"modules outside the layers {LAYERS}: {loose}"


def test_no_import_runs_up_the_layers():
    upward = [f"{m}:{line} imports {t}" for m, deps in _graph().items() for t, line, _ in deps
              if _layer(m) is not None and _layer(t) is not None and _layer(t) > _layer(m)]
    assert not upward, "\n".join(upward)


def test_famsim_imports_sit_at_module_level():
    hidden = [f"{m}:{line} imports {t} inside a function" for m, deps in _graph().items()
              for t, line, at_top in deps if not at_top and (m, t) not in DEFERRED]
    assert not hidden, "\n".join(hidden)


def test_no_import_circle():
    graph = {m: {t for t, _, _ in deps} for m, deps in _graph().items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_the_checker_sees_a_planted_upward_import(tmp_path):
    """The rule is not vacuous: an import from config to apps is reported as upward."""
    tree = ast.parse("from famsim.apps.cli import main\n")
    (name, line, at_top), = [d for d in _imports(tree, "famsim.config.scene") if d[0] == "famsim.apps.cli"]
    assert _layer("famsim.config.scene") < _layer(name) and at_top and line == 1
    inner = ast.parse("def f():\n    from famsim.sim import simulation\n")
    assert not any(at_top for _, _, at_top in _imports(inner, "famsim.apps.cli"))


def test_the_bridge_needs_only_the_standard_library():
    """An external controller process imports famsim.bridge without numpy, MuJoCo or numba."""
    import subprocess
    import sys

    code = ("import sys, famsim.bridge; heavy = {'numpy', 'mujoco', 'numba', 'yaml'} & set(sys.modules); "
            "print(sorted(m for m in sys.modules if m.startswith('famsim')), sorted(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['famsim', 'famsim.bridge', 'famsim.errors'] []"
