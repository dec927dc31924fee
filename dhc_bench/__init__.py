"""The ``dhc-bench`` command line: argument parsing only; the work lives in the packages below."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    #: The installed distribution's version (one owner: ``pyproject.toml``).
    __version__: str = version("dhc-bench")
except PackageNotFoundError:  # pragma: no cover - running from a source tree that was never installed
    __version__ = "0+unknown"
