"""The learned specs that were trained but not shipped: what their safety reports say, for the board.

A residual spec is deployed only when its safety rule passes (``dhc-bench safety`` and the sweep's
``--submit``, :mod:`dhc_bench.train.safety`). One that fails leaves its report,
``<spec>.safety.json``, in the agent zoo and no entry on the board. :func:`unshipped_verdicts`
reads those reports so that the board says which specs failed, under which rule and by how much:
per authority factor tried on ``validation``, the number of failures, the single cells above the
hard limit and the worst single cell.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["unshipped_verdicts", "verdict_rows"]

_CELL = re.compile(r" is ([0-9.eE+-]+)x the base's \(hard limit")


def _factor_row(factor: str, report: Mapping[str, Any]) -> dict[str, Any] | None:
    failures = report.get("failures")
    if not isinstance(failures, list) or not all(isinstance(f, str) for f in failures):
        return None
    cells = [float(m.group(1)) for f in failures if (m := _CELL.search(f))]
    cells = [c for c in cells if math.isfinite(c)]
    return {
        "factor": factor,
        "ok": bool(report.get("ok")),
        "failures": len(failures),
        "cells": len(cells),
        "worst_cell": max(cells) if cells else None,
    }


def _factor_key(factor: str) -> float:
    try:
        return -float(factor)
    except ValueError:
        return math.inf


def unshipped_verdicts(zoo: str | Path) -> list[dict[str, Any]]:
    """The safety reports of ``zoo`` whose spec was not shipped, one dict per spec, sorted by name.

    Parameters
    ----------
    zoo : str or Path
        An agent zoo folder (``agents/zoo``); a missing folder gives no verdict.

    Returns
    -------
    list of dict
        ``{"spec", "file", "rule", "suite", "factors"}``: the spec's name, its report's file name,
        the rule (``"v2"``, or ``"v1"`` for a report that names none), the validation suite and
        per authority factor (largest first) ``{"factor", "ok", "failures", "cells",
        "worst_cell"}``. A report that cannot be read, or whose spec was shipped, is left out (a
        shipped spec has entries on the board).
    """
    zoo = Path(zoo)
    if not zoo.is_dir():
        return []
    out = []
    for path in sorted(zoo.glob("*.safety.json")):
        try:
            rep = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if not isinstance(rep, dict) or rep.get("shipped") is not False:
            continue
        val = rep.get("validation")
        if not isinstance(val, dict):
            continue
        suite = val.get("suite", {}).get("suite", "validation") if isinstance(val.get("suite"), dict) else "validation"
        factors = [
            row
            for k in sorted((k for k in val if k != "suite"), key=_factor_key)
            if isinstance(val[k], dict) and (row := _factor_row(k, val[k])) is not None
        ]
        if not factors:
            continue
        out.append(
            {
                "spec": path.name.removesuffix(".safety.json"),
                "file": path.name,
                "rule": str(rep.get("rule") or "v1"),
                "suite": str(suite),
                "factors": factors,
            }
        )
    return out


def verdict_rows(verdicts: Sequence[Mapping[str, Any]]) -> list[tuple[str, str, str, str]]:
    """One display row per spec: ``(spec, rule, failures per factor, worst single cell per factor)``.

    Parameters
    ----------
    verdicts : sequence of mapping
        :func:`unshipped_verdicts`.

    Returns
    -------
    list of tuple of str
        E.g. ``("ppo-residual-pidff-gated-v2", "v2", "1: 130 · 0.25: 20", "1: 289x · 0.25: 4.0x")``.
    """
    rows = []
    for v in verdicts:
        fails = " · ".join(f"{f['factor']}: {f['failures']}" for f in v["factors"])
        worst = " · ".join(
            f"{f['factor']}: {'–' if f['worst_cell'] is None else format(f['worst_cell'], '.3g') + 'x'}"
            for f in v["factors"]
        )
        rows.append((str(v["spec"]), str(v["rule"]), fails, worst))
    return rows
