"""The shape of the code: the core imports without MuJoCo (and pyads), and no subpackage imports another that
imports it back (docs/architecture.md)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "magbot6d"

_BLOCKER = """
import sys
class _Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {blocked!r}:
            raise ImportError('blocked for the test: ' + name)
        return None
sys.meta_path.insert(0, _Blocked())
import {module}
print('ok')
"""


@pytest.mark.parametrize(
    ("module", "blocked"),
    [
        ("magbot6d.workspace", ("mujoco", "pyads")),
        ("magbot6d.cell", ("mujoco", "pyads")),
        ("magbot6d.motion.guard", ("mujoco", "pyads")),
        ("magbot6d.motion.run", ("mujoco", "pyads")),
        ("magbot6d.motion.execution", ("mujoco", "pyads")),
        ("magbot6d.motion.docking", ("mujoco", "pyads")),
        ("magbot6d.planning.scenario", ("mujoco", "pyads")),
        ("magbot6d.planning.platform", ("mujoco", "pyads")),
        ("magbot6d.backends.base", ("mujoco", "pyads")),
        ("magbot6d.mechanism.load", ("mujoco", "pyads")),
        ("magbot6d.backends.ads", ("mujoco",)),
    ],
)
def test_the_core_imports_without_mujoco(module: str, blocked: tuple[str, ...]) -> None:
    code = _BLOCKER.format(blocked=set(blocked), module=module)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _imports(path: Path) -> set[str]:
    """magbot6d modules imported by ``path`` at run time (also inside functions; not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(n) for sub in node.body for n in ast.walk(sub))
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("magbot6d."):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("magbot6d."))
    return found


def _room_graph() -> dict[str, dict[str, set[str]]]:
    graph: dict[str, dict[str, set[str]]] = {}
    for path in SRC.rglob("*.py"):
        module = ".".join(path.relative_to(SRC.parent).with_suffix("").parts)
        source = _room(module)
        for target in map(_room, _imports(path)):
            if target != source:
                graph.setdefault(source, {}).setdefault(target, set()).add(path.name)
    return graph


def test_no_import_cycles_between_subpackages() -> None:
    graph = _room_graph()
    # strongly connected components (Tarjan): any with more than one room is a cycle
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(component)

    for room in list(graph):
        if room not in index:
            visit(room)
    described = []
    for component in cycles:
        edges = [f"{a} -> {b} in {sorted(graph[a][b])}" for a in component for b in component if b in graph[a]]
        described.append(" <-> ".join(component) + ": " + "; ".join(edges))
    assert not cycles, described


def test_the_core_does_not_import_the_rooms_above_it() -> None:
    """motion imports neither sim nor backends; sim never imports motion; the cell imports none of them."""
    graph = _room_graph()
    forbidden = {
        "motion": {"sim", "backends", "experiments", "commands", "cli", "envs"},
        "cell": {"motion", "sim", "backends", "experiments", "commands", "cli", "envs"},
        "sim": {"motion", "backends", "experiments", "commands", "cli", "envs"},
        "workspace": {"motion", "sim", "backends", "cell"},
    }
    broken = {room: sorted(set(graph.get(room, {})) & bad) for room, bad in forbidden.items()}
    assert not any(broken.values()), {r: {t: sorted(graph[r][t]) for t in b} for r, b in broken.items() if b}


MAX_MODULE_LINES = 600
"""Small modules, one concept each: a module past this is split by concept."""


def test_no_module_is_over_600_lines() -> None:
    sizes = {
        path.relative_to(SRC.parent): len(path.read_text(encoding="utf-8").splitlines()) for path in SRC.rglob("*.py")
    }
    assert len(sizes) > 100  # the walk found the package
    too_long = {str(path): n for path, n in sizes.items() if n > MAX_MODULE_LINES}
    assert not too_long, f"split these modules by concept: {too_long}"
