"""Documentation checks: every parameter documented with its unit, every public function and method
with a docstring (the docstring examples run in test_doctests.py)."""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveGains
from dhc_env.drift import Profile
from dhc_env.params import CylinderParams, LuGreParams


@pytest.mark.parametrize("cls", [CylinderParams, LuGreParams])
def test_every_physical_parameter_has_unit_default_and_source(cls):
    doc = inspect.getdoc(cls)
    for f in dataclasses.fields(cls):
        m = re.search(rf"^{f.name} : .*?\n((?:    .*\n?)+)", doc, flags=re.M)
        assert m, f"{cls.__name__}.{f.name} is not documented"
        text = m.group(1)
        assert "[" in text and "]" in text, f"{cls.__name__}.{f.name}: no unit in brackets"
        assert "Default" in text, f"{cls.__name__}.{f.name}: no default"


@pytest.mark.parametrize("cls", [AdaptiveGains, Profile])
def test_every_option_is_documented(cls):
    doc = inspect.getdoc(cls)
    for f in dataclasses.fields(cls):
        assert re.search(rf"(:param {f.name}:|^{f.name} :)", doc, flags=re.M), f"{cls.__name__}.{f.name} undocumented"


def test_env_docstring_is_its_spec():
    doc = inspect.getdoc(dhc_env.DHCEnv)
    for section in (
        "## Description",
        "## Action Space",
        "## Observation Space",
        "## Rewards",
        "## Starting State",
        "## Episode End",
        "## Arguments",
        "## Version History",
    ):
        assert section in doc
    for name in dhc_env.OBS_NAMES:
        assert f"| {name}" in doc
    assert doctest.testmod(importlib.import_module("dhc_env.env")).attempted >= 1


def _all_modules() -> list[str]:
    """Every module of the two packages (the console script's too), by its installed name.

    Read from pyproject.toml's package mapping (``.ci/package_tree.py``): walking
    ``dhc_bench.__path__`` sees only ``dhc_bench/`` in an editable install, not the mapped folders.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / ".ci"))
    from package_tree import package_dirs

    return sorted(
        pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"
        for pkg, folder in package_dirs().items()
        for f in folder.glob("*.py")
        if f.stem != "__main__"
    )


def test_the_module_walk_sees_the_mapped_folders():
    mods = _all_modules()
    assert {"dhc_bench.cli", "dhc_bench.agents.pid", "dhc_bench.eval.metrics", "dhc_env.env"} <= set(mods)


def test_public_functions_have_docstrings():
    missing = []
    for modname in _all_modules():
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and not inspect.getdoc(obj):
                missing.append(f"{modname}.{name}")
            if inspect.isclass(obj):  # its public methods and properties (a docstring may be inherited)
                fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
                for attr, value in vars(obj).items():
                    if attr.startswith("_") or attr in fields:
                        continue
                    func = value.fget if isinstance(value, property) else getattr(value, "__func__", value)
                    if inspect.isfunction(func) and not inspect.getdoc(getattr(obj, attr, func)):
                        missing.append(f"{modname}.{name}.{attr}")
    assert not missing, missing
