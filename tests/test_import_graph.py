"""The house's floors: every import points down, and no module imports itself through others.

The modules are read as the wheel installs them (``[tool.setuptools.package-dir]`` of
pyproject.toml applied: ``agents/residual.py`` is ``dhc_bench.agents.residual``), and every import
counts, also those inside functions (a lazy import is still an arrow of the design), except those
under ``if TYPE_CHECKING:`` (annotations only).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / ".ci"))
from package_tree import package_dirs  # noqa: E402

#: Each floor and the floors it may import (README "Layout"; DESIGN section 8).
ALLOWED: dict[str, set[str]] = {
    "dhc_env": set(),
    "dhc_bench.agents": {"dhc_env"},
    "dhc_bench.eval": {"dhc_bench.agents", "dhc_env"},
    "dhc_bench.board": {"dhc_bench.eval", "dhc_bench.agents", "dhc_env"},
    # the benchmark measures every floor below the command line, training included
    "dhc_bench.bench": {"dhc_bench.train", "dhc_bench.board", "dhc_bench.eval", "dhc_bench.agents", "dhc_env"},
    "dhc_bench.reports": {"dhc_bench.board", "dhc_bench.eval", "dhc_bench.agents", "dhc_env"},
    "dhc_bench.train": {"dhc_bench.board", "dhc_bench.eval", "dhc_bench.agents", "dhc_env"},
    "dhc_bench": {
        "dhc_bench.train", "dhc_bench.reports", "dhc_bench.bench", "dhc_bench.board",
        "dhc_bench.eval", "dhc_bench.agents", "dhc_env",
    },
}  # fmt: skip


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, folder in package_dirs().items():
        for f in sorted(folder.glob("*.py")):
            name = pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"
            mods[name] = f
    return mods


MODULES = _modules()


def _floor(module: str) -> str:
    return max((f for f in ALLOWED if module == f or module.startswith(f + ".")), key=len)


def _imports(name: str, path: Path) -> set[str]:
    """The modules of ours that ``name`` imports anywhere in its file."""
    is_pkg = path.stem == "__init__"
    here = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    typing_only = {  # imports under `if TYPE_CHECKING:` are for annotations, not arrows at run time
        id(n)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
        for stmt in branch.body
        for n in ast.walk(stmt)
    }
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.rsplit(".", node.level - 1)[0] if node.level > 1 else here
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            while t and t not in MODULES:  # `from pkg import name`: name may be a module or an attribute
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_the_walk_sees_the_layout():
    assert "dhc_bench.agents.registry" in MODULES and "dhc_env.plant" in MODULES and "dhc_bench.cli" in MODULES
    assert "dhc_bench.agents.base" in GRAPH["dhc_bench.agents.registry"]  # a relative import resolved
    assert "dhc_env.params" in GRAPH["dhc_env.core"] or "dhc_env.plant" in GRAPH["dhc_env.core"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    floor = _floor(module)
    up = sorted(t for t in GRAPH[module] if _floor(t) != floor and _floor(t) not in ALLOWED[floor])
    assert not up, f"{module} (floor {floor}) imports {up}"


def test_no_circle():
    state: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if t.startswith(m + ".") or m.startswith(t + "."):  # a package and its own modules
                continue
            if state.get(t) == 1:
                circles.append([*stack[stack.index(t) :], t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_nothing_below_the_command_line_imports_it():
    # the command line is the top floor: no module of another floor may import it, lazily or not
    assert _floor("dhc_bench.cli") == "dhc_bench" and "dhc_bench" not in ALLOWED["dhc_bench.train"]
    users = sorted(m for m, targets in GRAPH.items() if "dhc_bench.cli" in targets and _floor(m) != "dhc_bench")
    assert not users, f"{users} import dhc_bench.cli"
