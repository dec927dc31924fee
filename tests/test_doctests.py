"""The docstring examples run: every module of the installed packages with a ``>>>`` example.

The modules are found by walking ``dhc_env`` and ``dhc_bench`` under their installed names (the
``[tool.setuptools.package-dir]`` mapping applied by the install), and reading each one's source for
an example line, so that a module gains its doctest run by gaining an example.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pkgutil
import re
from pathlib import Path

import pytest

import dhc_bench
import dhc_env

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

#: Modules whose examples are all ``+SKIP``, with the reason; every other module with examples must
#: run at least one.
ONLY_SKIPPED = {
    "dhc_bench.train.distributed": "its example starts a Dask LocalCluster of worker processes",
    # baseline: to be made runnable (the module is being rewritten); it loads a zoo folder by a path
    # relative to the repository root
    "dhc_bench.agents.loading": "loads agents/zoo/ppo_pid_s0 by a path relative to the repository root",
}

_EXAMPLE = re.compile(r"^\s*>>> ", flags=re.M)


def _modules() -> list[str]:
    """Every module of the two packages (the shipped zoo and ``__main__`` aside)."""
    names = []
    for pkg in (dhc_env, dhc_bench):
        names.append(pkg.__name__)
        names += [
            m.name
            for m in pkgutil.walk_packages(pkg.__path__, f"{pkg.__name__}.")
            if ".zoo" not in m.name and not m.name.endswith("__main__")
        ]
    return sorted(names)


def _has_examples(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.origin is not None, name
    return bool(_EXAMPLE.search(Path(spec.origin).read_text(encoding="utf-8")))


WITH_EXAMPLES = [name for name in _modules() if _has_examples(name)]


def test_the_walk_finds_the_examples():
    # the env's spec and the residual wrapper carry examples: a walk that misses them is broken
    assert {"dhc_env.env", "dhc_env.vector", "dhc_bench.agents.residual"} <= set(WITH_EXAMPLES)
    assert set(ONLY_SKIPPED) <= set(WITH_EXAMPLES), "an ONLY_SKIPPED module has no examples any more"


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples_run(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=FLAGS)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed (output above)"
    if name in ONLY_SKIPPED:
        assert result.attempted == 0, f"{name} runs examples now: remove it from ONLY_SKIPPED"
    else:
        assert result.attempted >= 1, f"every example of {name} is skipped (add a reason to ONLY_SKIPPED)"
