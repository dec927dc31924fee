"""No module reaches into another's private names, and no module re-exports one.

The modules are read with :mod:`ast` as the wheel installs them (the ``[tool.setuptools.package-dir]``
mapping of pyproject.toml applied, as in ``tests/test_import_graph.py``). Refused, where ``X`` is
another module of ours:

- ``from X import _name`` (an import of a private name, which also re-exports it);
- ``X._name`` on an imported module ``X`` (``import X``, ``import X as m``, ``from pkg import X``).

Dunder names (``__version__``) are public. A private name used only inside its own module is the
point of the underscore; what another module needs is public, documented, in ``__all__``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / ".ci"))
from package_tree import package_dirs  # noqa: E402

#: ``"module: name"`` reach-ins allowed, each with its reason. Empty: none is needed. An entry that
#: no module uses any more fails :func:`test_the_allowlist_is_used`.
ALLOWED: dict[str, str] = {}


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, folder in package_dirs().items():
        for f in sorted(folder.glob("*.py")):
            mods[pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"] = f
    return mods


MODULES = _modules()


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _from_module(name: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module of a ``from ... import``, relative imports resolved."""
    if not node.level:
        return node.module or ""
    here = name if path.stem == "__init__" else name.rpartition(".")[0]
    base = here.rsplit(".", node.level - 1)[0] if node.level > 1 else here
    return f"{base}.{node.module}" if node.module else base


def reach_ins(name: str, source: str, path: Path) -> list[tuple[str, int, str]]:
    """``(module reached into, line, private name)`` for each reach-in of module ``name``'s source."""
    tree = ast.parse(source, str(path))
    found: list[tuple[str, int, str]] = []
    bound: dict[str, str] = {}  # local name -> our module it stands for
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = _from_module(name, path, node)
            for a in node.names:
                if f"{mod}.{a.name}" in MODULES:
                    bound[a.asname or a.name] = f"{mod}.{a.name}"
                elif mod in MODULES and mod != name and _private(a.name):
                    found.append((mod, node.lineno, a.name))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES:
                    bound[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        dotted = ast.unparse(node.value)
        head = dotted.split(".")[0]
        if head in bound:
            target = bound[head] + dotted[len(head) :]
            if target in MODULES and target != name:
                found.append((target, node.lineno, node.attr))
    return found


FOUND = {name: reach_ins(name, path.read_text(encoding="utf-8"), path) for name, path in MODULES.items()}


def test_the_walk_catches_both_forms():
    path = MODULES["dhc_bench.train.tune_trial"]
    src = (
        "from dhc_bench.train import engines as _engines\n"
        "from dhc_bench.train.config import _spec\n"
        "import dhc_env.plant\n"
        "from . import sweep_plan\n"
        "_engines._dask_client(1)\n"
        "dhc_env.plant._rhs\n"
        "sweep_plan._x, _engines.__doc__, _engines.run_task\n"
    )
    got = sorted(reach_ins("dhc_bench.train.tune_trial", src, path))
    assert got == [
        ("dhc_bench.train.config", 2, "_spec"),
        ("dhc_bench.train.engines", 5, "_dask_client"),
        ("dhc_bench.train.sweep_plan", 7, "_x"),
        ("dhc_env.plant", 6, "_rhs"),
    ]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_reach_in(module):
    bad = [f"{module}:{line} uses {target}.{attr}" for target, line, attr in FOUND[module]]
    bad = [b for b, (t, _, a) in zip(bad, FOUND[module], strict=True) if f"{module}: {t}.{a}" not in ALLOWED]
    assert not bad, "private names of another module (make them public, documented): " + "; ".join(bad)


def test_the_allowlist_is_used():
    used = {f"{m}: {t}.{a}" for m, hits in FOUND.items() for t, _, a in hits}
    assert not set(ALLOWED) - used, f"unused ALLOWED entries: {sorted(set(ALLOWED) - used)}"


#: Helpers that once had copies in several modules (issue "the house v2"): each is defined once.
ONE_OWNER = (
    "is_ranked",
    "rank_status",
    "card_reference",
    "training_seed_count",
    "iqm",
    "stratified_bootstrap_ci",
    "residual_action",
    "slug",
    "_slug",
    "_one_line",
    "is_real",
    "_is_real",
)


def test_each_shared_helper_has_one_owner():
    where: dict[str, list[str]] = {n: [] for n in ONE_OWNER}
    for name, path in MODULES.items():
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name in where:
                where[node.name].append(name)
    twice = {n: mods for n, mods in where.items() if len(mods) > 1}
    assert not twice, f"defined in more than one module: {twice}"
    assert where["rank_status"] == ["dhc_bench.eval.scores"] and where["is_ranked"] == ["dhc_bench.eval.scores"]
