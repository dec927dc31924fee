"""The docstring examples run: every module of the installed packages with a ``>>>`` example.

The modules are the files of each package of pyproject.toml under its installed name (the
``[tool.setuptools.package-dir]`` mapping applied, as ``.ci/package_tree.py`` does: ``agents/pid.py``
is ``dhc_bench.agents.pid``; walking ``dhc_bench.__path__`` would miss the mapped folders of an
editable install). A module whose source has an example line gets its doctests run, so a module gains
its run by gaining an example.
"""

from __future__ import annotations

import doctest
import importlib
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / ".ci"))
from package_tree import package_dirs  # noqa: E402

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

#: Modules whose examples are all ``+SKIP``, with the reason; every other module with examples must
#: run at least one.
ONLY_SKIPPED = {
    "dhc_bench.train.distributed": "its example starts a Dask LocalCluster of worker processes",
}

_EXAMPLE = re.compile(r"^\s*>>> ", flags=re.M)


def _with_examples() -> list[str]:
    """The installed names of the modules whose source has a ``>>>`` line."""
    names = []
    for pkg, folder in package_dirs().items():
        for f in sorted(folder.glob("*.py")):
            if f.stem != "__main__" and _EXAMPLE.search(f.read_text(encoding="utf-8")):
                names.append(pkg if f.stem == "__init__" else f"{pkg}.{f.stem}")
    return sorted(names)


WITH_EXAMPLES = _with_examples()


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
