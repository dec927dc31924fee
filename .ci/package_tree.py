"""Build the installed package layout as a tree of symlinks, for tools that read source folders.

The repository keeps its floors as top-level folders (``agents/``, ``eval/``, ...) that install as
``dhc_bench.agents``, ``dhc_bench.eval``, ... (``[tool.setuptools.package-dir]`` in pyproject.toml).
A type checker reading the folders would see modules named ``agents.x`` while the code imports
``dhc_bench.agents.x``; this script writes ``OUT/dhc_bench/agents -> ../../agents`` and so on, so that
``mypy OUT/dhc_env OUT/dhc_bench`` checks the code under the names it is imported by.

Usage: ``python .ci/package_tree.py OUT``.
"""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the dev extra installs tomli, the same parser
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def package_dirs() -> dict[str, Path]:
    """Every package of pyproject.toml's ``[tool.setuptools]`` and the folder that holds it."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = cfg.get("package-dir", {})
    out = {}
    for pkg in cfg["packages"]:
        if pkg in mapping:
            out[pkg] = ROOT / mapping[pkg]
        else:  # a subpackage of a mapped package
            parent = max((p for p in mapping if pkg.startswith(p + ".")), key=len)
            out[pkg] = ROOT / mapping[parent] / Path(*pkg[len(parent) + 1 :].split("."))
    return out


def build(out: Path) -> None:
    """Write the symlink tree under ``out`` (replacing an earlier one)."""
    for pkg, folder in sorted(package_dirs().items()):
        link = out / Path(*pkg.split("."))
        if not folder.is_dir():
            continue
        link.parent.mkdir(parents=True, exist_ok=True)
        if link.is_symlink() or link.exists():
            if link.is_symlink():
                link.unlink()
            else:
                continue  # a real folder made for a parent package: its children are linked inside
        if pkg.count(".") == 0 and any(p.startswith(pkg + ".") for p in package_dirs()):
            # a top package with mapped children: a real folder, its own modules linked one by one
            link.mkdir(exist_ok=True)
            for f in folder.glob("*.py"):
                (link / f.name).symlink_to(f)
            continue
        link.symlink_to(folder, target_is_directory=True)


if __name__ == "__main__":
    build(Path(sys.argv[1]))
