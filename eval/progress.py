"""Progress of long steps (the leaderboard's scoring, the demo's parts): a bar on a terminal, lines in a log.

On a terminal, :func:`steps` draws a ``tqdm`` bar on stderr; when stderr is not a terminal (a log
file, CI, a pipe) it writes one plain line per step instead, ``"<what> 3/25: <label>"``, and a last
line with the count and the time taken, so a log shows where a long job is and never a wall of
carriage returns. :func:`note` writes one such line. ``DHC_BENCH_PROGRESS=0`` silences both.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TypeVar

__all__ = ["enabled", "note", "steps"]

T = TypeVar("T")


def enabled() -> bool:
    """Whether progress is shown (``DHC_BENCH_PROGRESS`` is not ``0``)."""
    return os.environ.get("DHC_BENCH_PROGRESS", "1").strip() not in ("0", "false", "no", "off")


def note(line: str) -> None:
    """Write one progress line to stderr (flushed), unless progress is off.

    Parameters
    ----------
    line : str
        The line, without its newline.
    """
    if enabled():
        print(line, file=sys.stderr, flush=True)


def steps(
    items: Sequence[T] | Iterable[T],
    what: str,
    label: Callable[[T], str] | None = None,
    total: int | None = None,
    show: bool = True,
) -> Iterator[T]:
    """Yield ``items``, showing the progress of the step each one is.

    Parameters
    ----------
    items : iterable
        The steps.
    what : str
        What is done to each, e.g. ``"scoring entry"``.
    label : callable, optional
        ``label(item)``, named on each line (plain lines only).
    total : int, optional
        Number of steps (default ``len(items)`` if it has one).
    show : bool
        ``False`` shows nothing.

    Yields
    ------
    object
        Each item, in order.
    """
    n = total if total is not None else (len(items) if isinstance(items, Sequence) else None)
    if not (show and enabled()):
        yield from items
        return
    if sys.stderr.isatty():
        from tqdm.auto import tqdm

        bar = tqdm(items, total=n, desc=what, leave=False, file=sys.stderr)
        try:
            yield from bar
        finally:
            bar.close()
        return
    t0 = time.perf_counter()
    k = 0
    for k, item in enumerate(items, 1):
        tail = f": {label(item)}" if label is not None else ""
        print(f"{what} {k}/{n if n is not None else '?'}{tail}", file=sys.stderr, flush=True)
        yield item
    print(f"{what}: {k} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
