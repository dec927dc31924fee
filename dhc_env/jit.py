"""Two helpers around numba's dispatch and on-disk cache, shared by the compiled env step."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numba as nb

__all__ = ["entry_point", "refresh_cache"]


def refresh_cache(dispatchers: Sequence[Any], dependencies: Sequence[str]) -> None:
    """Drop the on-disk numba caches of ``dispatchers`` when a source file they depend on changed.

    ``cache=True`` checks only the file that defines a function; these kernels compile the plant's
    integrator (:mod:`dhc_env.plant`) into themselves, so an edit of ``plant.py`` alone would
    otherwise leave them running the old integrator. A digest of ``dependencies`` is kept next to
    each cache index; on a mismatch the index is flushed and the kernel recompiles once.

    Parameters
    ----------
    dispatchers : sequence
        The ``numba.njit(cache=True)`` dispatchers to check; one without an on-disk cache is skipped.
    dependencies : sequence of str
        Paths of the source files the kernels compile in. If one cannot be read, nothing is done.
    """
    try:
        digest = hashlib.sha1(b"".join(Path(f).read_bytes() for f in dependencies)).hexdigest()
    except OSError:
        return
    for fn in dispatchers:
        cache = getattr(fn, "_cache", None)
        path = getattr(cache, "cache_path", None)
        if cache is None or path is None:
            continue
        stamp = Path(path) / f"{fn.py_func.__module__}.{fn.py_func.__qualname__}.deps"
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        try:
            cache.flush()
            stamp.write_text(digest)
        except OSError:
            pass


def entry_point(dispatcher: Any, args: tuple) -> Any:
    """The compiled function of ``dispatcher`` for the types of ``args``, called without numba's dispatch.

    Numba's dispatcher resolves the argument types at every call (~0.3 us for the batch of one's
    eleven arguments, a tenth of a single-env step). A batch keeps its arrays' types for life, so
    it resolves them once here; if anything about that fails, the dispatcher itself is returned.

    Parameters
    ----------
    dispatcher : numba dispatcher
        The ``numba.njit`` function.
    args : tuple
        Example arguments of the calls to come; only their numba types are used (the function is
        compiled for them if it was not).

    Returns
    -------
    callable
        The compiled entry point for those types, or ``dispatcher`` itself.
    """
    try:
        sig = tuple(nb.typeof(a) for a in args)
        dispatcher.compile(sig)
        return dispatcher.overloads[sig].entry_point
    except Exception:  # whatever changes in numba internals: fall back to the dispatcher
        return dispatcher
