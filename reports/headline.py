"""The headline comparison figures of the leaderboard, per suite, and the learned agents' sample efficiency.

:func:`write_headline` (``make demo``: ``results/headline/``) draws per suite ``iqm_<suite>.png``
(:func:`iqm_rows`), ``profiles_<suite>.png`` and ``improvement_<suite>.png`` (:func:`improvement_rows`),
and ``learning_curves.png`` from training folders with an ``evaluations.csv`` (:func:`learning_curves`),
beside the board's score of the same agents (:func:`board_points`): the curves measure IAE on the
training runs' own evaluation cells, the board friction costs on the suite's cells, and each panel
says which (the curves' line at 1 is pid+ff's IAE there, the board panel's zero line the board's zero).
Every score is the board's (:func:`dhc_bench.board.render.score_entries` recomputes it from the
per-cell metrics; stored ``scores`` are never read); every label from an entry goes through
:func:`dhc_bench.reports.leaderboard.plot_label`, so no name is read as mathtext.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.agents.registry import BUILTIN_AGENTS, make_agent
from dhc_bench.board.entries import LEARNED_KINDS
from dhc_bench.board.render import SUITE_ORDER, ScoredEntry, suite_order, zero_spec
from dhc_bench.board.submission import resolve_spec
from dhc_bench.eval import stats
from dhc_bench.eval.metrics import Trajectory, iae
from dhc_bench.eval.progress import note
from dhc_bench.eval.rollout import rollout
from dhc_bench.eval.scores import BASE_SPEC, training_seed_count
from dhc_bench.reports.figures import plot_performance_profiles, pyplot
from dhc_bench.reports.leaderboard import plot_label

__all__ = ["SUITE_ORDER", "board_points", "board_zero", "improvement_rows", "iqm_rows", "learning_curves"]
__all__ += ["plot_learning_curves", "plot_rows", "prob_improvement_ci", "rollout_base_iae", "suites", "write_headline"]
#: Built-in spec of each card name (an entry's ``base`` is its base's card name, e.g. ``"PID-B"``).
_SPEC_OF_NAME = {card["name"]: spec for spec, card in BUILTIN_AGENTS.items()}
#: (colour, marker, filled, legend) of model-based, learned, provisional learned and reference rows.
_LEGEND = (("C0", "o", True, "model-based"), ("C1", "s", True, "learned"), ("C1", "s", False, "learned, provisional"))
_LEGEND += (("0.55", "D", True, "reference, not ranked"),)
#: A cell's base IAE: a mapping ``{(env_id, scenario, seed): J0}`` or a callable ``(env_id, scenario, seed) -> J0``.
BaseIAE = Mapping[tuple[str, str, int], float] | Callable[[str, str, int], float]


def suites(scored: Sequence[ScoredEntry]) -> list[str]:
    """The suites of ``scored`` in the board's order (:data:`SUITE_ORDER` first, then any other by name).

    Parameters
    ----------
    scored : sequence of ScoredEntry
        Scored entries.

    Returns
    -------
    list of str
        :func:`dhc_bench.board.render.suite_order` of their suites.
    """
    return suite_order(s.entry["suite"]["name"] for s in scored)


def _labels(group: Sequence[ScoredEntry]) -> list[str]:
    """One distinct label per entry: its escaped name and its status (a repeated name gets ``#2``, ...)."""
    out: list[str] = []
    seen: dict[str, int] = {}
    for s in group:
        status = {"reference": "reference, not ranked", "provisional": "provisional"}.get(s.status, f"rank {s.rank}")
        if s.status == "provisional":
            status += f", {training_seed_count(s.entry)} seeds"
        name = plot_label(s.entry["name"])
        said = s.status == "reference" and "not ranked" in name  # the oracle's name already says it
        base = name if said else f"{name} ({status})"
        seen[base] = seen.get(base, 0) + 1  # a base label ends in ")", so "#k" never meets another
        out.append(base if seen[base] == 1 else f"{base} #{seen[base]}")
    return out


def _row(s: ScoredEntry, label: str, ci: Sequence[float], **values: Any) -> dict[str, Any]:
    """One row of a chart: its label, entry, interval and style ``(colour, marker, filled)``."""
    learned = s.entry["kind"] in LEARNED_KINDS
    style = _LEGEND[3 if s.status == "reference" else (2 if s.status == "provisional" else 1) if learned else 0][:3]
    return {"label": label, "name": s.entry["name"], "kind": s.entry["kind"], "status": s.status, "file": s.path.name,
            "ci": [float(v) for v in ci], "style": style, **values}  # fmt: skip


def _table(s: ScoredEntry) -> stats.ScoreTable:
    """The entry's board-recomputed cell scores, by (task, scenario) column, run and evaluation seed."""
    return stats.ScoreTable.from_rows(s.entry["results"], s.scores["rows"])


def iqm_rows(scored: Sequence[ScoredEntry], suite: str) -> list[dict[str, Any]]:
    """The rows of the IQM chart of one suite, in board order (ranked, provisional, reference).

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.
    suite : str
        The suite.

    Returns
    -------
    list of dict
        ``label``, ``name``, ``kind``, ``status``, ``file``, ``style`` (colour, marker, filled), ``iqm``
        and ``ci`` ([lo, hi], 95 %) of the board's overall score [-].
    """
    group = [s for s in scored if s.entry["suite"]["name"] == suite]
    return [_row(s, lab, s.scores["overall"]["ci"], iqm=s.iqm) for s, lab in zip(group, _labels(group), strict=True)]


def plot_rows(
    rows: Sequence[Mapping[str, Any]], path: str | Path, key: str, title: str, xlabel: str, marks: Sequence[float]
) -> Path:
    """Draw rows (:func:`iqm_rows`, :func:`improvement_rows`) as points with 95 % interval bars, top to bottom.

    Parameters
    ----------
    rows : sequence of mapping
        The rows (``label``, ``ci``, ``style`` and the value ``key``, ``"iqm"`` or ``"value"``).
    path : str or Path
        Output PNG.
    key, title, xlabel : str
        The value drawn; title and x label (escaped).
    marks : sequence of float
        Values marked by vertical lines (dashed, then dotted).

    Returns
    -------
    Path
        The written file.
    """
    with pyplot().rc_context({"text.usetex": False}):
        fig, ax = pyplot().subplots(figsize=(9, 1.3 + 0.38 * max(len(rows), 1)))
        for m, ls in zip(marks, ("--", ":"), strict=False):
            ax.axvline(m, color="0.45", ls=ls, lw=1)
        for i, r in enumerate(rows):
            (colour, marker, filled), v, (lo, hi) = r["style"], r[key], r["ci"]
            mfc = colour if filled else "white"
            ax.errorbar(v, -i, xerr=[[max(v - lo, 0)], [max(hi - v, 0)]], fmt=marker, color=colour, mfc=mfc, capsize=3)
        ax.set_yticks([-i for i in range(len(rows))], [r["label"] for r in rows], fontsize=8)
        ax.set_ylim(-max(len(rows), 1) + 0.4, 0.6)
        ax.grid(axis="x", alpha=0.3)
        handles = [ax.plot([], [], m, color=c, mfc=c if f else "white", ls="")[0] for c, m, f, _ in _LEGEND]
        ax.legend(handles, [t for *_, t in _LEGEND], fontsize=7)
        ax.set_xlabel(xlabel, fontsize=9)
        ax.set_title(title, fontsize=10)
        return _save(fig, Path(path))


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    return path


def _profiles(scored: Sequence[ScoredEntry], suite: str, path: Path) -> dict[str, Any]:
    """Performance profiles of every entry of a suite: the figure, and the fractions it draws."""
    group = [s for s in scored if s.entry["suite"]["name"] == suite]
    taus = np.arange(-100.0, 100.0 + 1e-9, 2.0)
    tables = {lab: _table(s) for s, lab in zip(group, _labels(group), strict=True)}
    with pyplot().rc_context({"text.usetex": False}):
        plot_performance_profiles(tables, path, taus, title=f"Performance profiles, suite {plot_label(suite)}")
    return {"taus": taus, "profiles": {k: stats.performance_profile(t, taus) for k, t in tables.items()}}


#: ``P(X > Y)`` of two entries with its bootstrap interval: :func:`dhc_bench.eval.stats.probability_of_improvement_ci`.
prob_improvement_ci = stats.probability_of_improvement_ci


def improvement_rows(scored: Sequence[ScoredEntry], suite: str, n_resamples: int = 2000, seed: int = 0) -> list[dict]:
    """Probability of improvement of each entry of a suite over its comparator, with a 95 % interval.

    A learned entry is compared with its base, the suite's entry of the built-in controller its
    ``base`` names (:func:`prob_improvement_ci`); any other (model-based, plain RL, a residual whose
    base is not on the suite) with the suite's zero (:func:`~dhc_bench.board.render.zero_spec`:
    ``pid+ff``, ``pid+ff:tuned`` on the v2 suites), 0 on every cell, which is the board's own
    ``prob_improvement``. The zero's entry itself is left out.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.
    suite : str
        The suite.
    n_resamples, seed : int
        Bootstrap of the learned-over-base comparisons.

    Returns
    -------
    list of dict
        As :func:`iqm_rows`, with ``label`` ``"<entry> vs <comparator>"``, ``against``, and ``value``
        and ``ci`` of ``P(entry > comparator)`` [-].
    """
    group = [s for s in scored if s.entry["suite"]["name"] == suite]
    by_spec: dict[str, ScoredEntry] = {}
    for s in group:
        if s.entry["kind"] == "fixed" and len(s.entry["agents"]) == 1:
            by_spec.setdefault(s.entry["agents"][0], s)
    zero = zero_spec(suite)
    rows = []
    for s, lab in zip(group, _labels(group), strict=True):
        if s.entry["kind"] == "fixed" and s.entry["agents"] == [zero]:
            continue
        base = _SPEC_OF_NAME.get(s.entry.get("base") or "") if s.entry["kind"] in LEARNED_KINDS else None
        other = by_spec.get(base or "")
        value, ci = s.scores["prob_improvement"]["value"], s.scores["prob_improvement"]["ci"]
        if other is not None:
            try:
                value, ci = prob_improvement_ci(_table(s), _table(other), n_resamples, seed)
            except ValueError:  # not the same cells: against the zero
                other = None
        against = plot_label(other.entry["name"]) if other is not None else zero
        rows.append(_row(s, f"{lab} vs {against}", ci, value=float(value), against=against))
    return rows


def _folder_meta(folder: Path) -> tuple[str, str, int]:
    """``(algo, base, decision period)``: the first of ``agent.json``, ``config.yml``, ... that names both."""
    import yaml

    for name in ("agent.json", "config.yml", "agent/agent.json", "run_info.json"):
        try:
            d = (json.loads if name.endswith(".json") else yaml.safe_load)((folder / name).read_text())
        except (OSError, ValueError, yaml.YAMLError):
            continue
        d = d if isinstance(d, dict) else {}
        res = d["residual"] if isinstance(d.get("residual"), dict) else {}
        algo, base = d.get("algo"), d.get("base", res.get("base"))
        if algo and base:
            return str(algo), str(base), int(res.get("decision_period") or d.get("decision_period") or 1)
    raise ValueError(f"{folder}: no agent.json, config.yml or run_info.json names the algorithm and the base")


def rollout_base_iae(env_id: str, scenario: str, seed: int) -> float:
    """IAE [m s] of the scale's zero ``pid+ff`` on one evaluation cell, run as training evaluates (``train/run.py``).

    Parameters
    ----------
    env_id : str
        Registered ID of the cell (e.g. ``"DHC-Step-v1"``).
    scenario : str
        Drift scenario name of the cell, given to the env as ``drift=`` (e.g. ``"warmup"``).
    seed : int
        Reset seed of the episode (>= 0).

    Returns
    -------
    float
        IAE over the whole episode [m s] (:func:`dhc_bench.eval.metrics.iae` from ``t = 0``, also
        when the episode terminated early).
    """
    ep = rollout(lambda env: make_agent(BASE_SPEC, env), env_id, seed=seed, env_kwargs={"drift": scenario})
    return iae(Trajectory.from_infos(ep.infos))


def learning_curves(
    folders: Sequence[str | Path], base_iae: BaseIAE | None = None, n_resamples: int = 2000, seed: int = 0
) -> dict[tuple[str, str], dict[str, Any]]:
    """Sample-efficiency curves of training runs: normalized IAE against env steps, IQM over training seeds.

    Each folder (a training run or an agent folder: one training seed) holds an ``evaluations.csv``
    (``timesteps, env_id, scenario, seed, iae, ...``) and names its algorithm and base in
    ``agent.json``, ``config.yml``, ``agent/agent.json`` or ``run_info.json``; folders are grouped by
    ``(algo, base)``. A run's value at an evaluation is the mean over its cells of ``iae / J0``, ``J0``
    the IAE of ``pid+ff`` on the same cell (1: as good as the scale's zero; lower is better; IAE as
    recorded, also when terminated). Per group and step: the IQM over the runs evaluated at that step
    and a 95 % percentile bootstrap interval over them. Steps: recorded timesteps x decision period.

    Parameters
    ----------
    folders : sequence of str or Path
        The folders, each with an ``evaluations.csv``.
    base_iae : mapping or callable, optional
        ``J0`` per cell ``(env_id, scenario, seed)`` [m s]; default :func:`rollout_base_iae` (once per cell).
    n_resamples, seed : int
        The bootstrap over runs.

    Returns
    -------
    dict
        ``{(algo, base): {"label", "folders", "steps" (n,), "per_run" (runs, n; NaN where a run did
        not evaluate), "iqm" (n,), "ci" (n, 2), "n_runs" (n,), "cells" (the evaluation cells
        ``(env_id, scenario, seed)``)}}``, steps in env steps, values [-];
        ``OSError`` or ``ValueError`` for a folder without evaluations or a record of algo and base.
    """
    memo: dict[tuple[str, str, int], float] = {}
    get = base_iae.__getitem__ if isinstance(base_iae, Mapping) else lambda c: (base_iae or rollout_base_iae)(*c)
    runs: dict[tuple[str, str], list[tuple[Path, dict[int, float]]]] = {}
    cells: dict[tuple[str, str], set[tuple[str, str, int]]] = {}
    for f in map(Path, folders):
        algo, base, period = _folder_meta(f)
        rows = list(csv.DictReader((f / "evaluations.csv").read_text().splitlines()))
        if not rows:
            raise ValueError(f"{f / 'evaluations.csv'}: no evaluations")
        ratios: dict[int, list[float]] = {}
        for r in rows:
            cell = (r["env_id"], r["scenario"], int(r["seed"]))
            j0 = memo[cell] = memo[cell] if cell in memo else float(get(cell))
            ratios.setdefault(int(r["timesteps"]) * period, []).append(float(r["iae"]) / j0)
        runs.setdefault((algo, base), []).append((f, {t: float(np.mean(v)) for t, v in ratios.items()}))
        cells.setdefault((algo, base), set()).update((r["env_id"], r["scenario"], int(r["seed"])) for r in rows)
    rng = np.random.default_rng(seed)
    out = {}
    for (algo, base), group in sorted(runs.items()):
        steps = np.array(sorted({t for _, vals in group for t in vals}))
        per_run = np.array([[vals.get(t, np.nan) for t in steps] for _, vals in group])
        present = [col[~np.isnan(col)] for col in per_run.T]
        label = plot_label(f"{algo.upper()} " + ("plain" if base == "none" else f"residual on {base}"))
        out[(algo, base)] = {"label": label, "folders": [str(f) for f, _ in group], "steps": steps, "per_run": per_run,
                             "iqm": np.array([stats.iqm(v) for v in present]),
                             "ci": np.array([stats.iqm_bootstrap_interval(v, rng, n_resamples) for v in present]),
                             "n_runs": np.array([v.size for v in present]),
                             "cells": sorted(cells[(algo, base)])}  # fmt: skip
    return out


def board_zero(scored: Sequence[ScoredEntry], suite: str) -> float:
    """The board's zero on ``suite``: the score IQM [-] the board gives the suite's base there.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.
    suite : str
        The suite.

    Returns
    -------
    float
        The recomputed overall IQM of the suite's entry of its zero
        (:func:`~dhc_bench.board.render.zero_spec`: ``pid+ff``, ``pid+ff:tuned`` on the v2 suites);
        0.0 where the suite has none (every cell of the base scores 0 against itself,
        :func:`dhc_bench.eval.scores.component_score`).
    """
    zero = zero_spec(suite)
    for s in scored:
        if s.entry["suite"]["name"] == suite and s.entry["agents"] == [zero]:
            return s.iqm
    return 0.0


def _folders_of(s: ScoredEntry) -> set[Path]:
    """The saved-agent folders an entry's agents name on this machine (built-in specs left out)."""
    out = set()
    for spec in s.entry["agents"]:
        p = Path(resolve_spec(str(spec), s.path.parent.parent))
        if p.is_dir():
            out.add(p.resolve())
    return out


def board_points(
    curves: Mapping[tuple[str, str], Mapping[str, Any]], scored: Sequence[ScoredEntry]
) -> list[dict[str, Any]]:
    """The board's score of the agents behind each learning curve: one row per (curve, suite) it is on.

    An entry belongs to a curve when every agent of it is a saved-agent folder among the curve's
    ``folders`` (the final policies of those training runs).

    Parameters
    ----------
    curves : mapping
        :func:`learning_curves` output.
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.

    Returns
    -------
    list of dict
        In curve order, then :func:`suites` order: ``key`` (algo, base), ``suite``, ``name``,
        ``file``, ``status``, ``iqm`` and ``ci`` (the board's overall score [-], recomputed), and
        ``zero`` (:func:`board_zero` of the suite) and ``zero_spec``, the spec scoring it
        (:func:`~dhc_bench.board.render.zero_spec`).
    """
    rows = []
    for key, c in curves.items():
        folders = {Path(f).resolve() for f in c["folders"]}
        for suite in suites(scored):
            for s in scored:
                if s.entry["suite"]["name"] != suite:
                    continue
                mine = _folders_of(s)
                if mine and len(mine) == len(s.entry["agents"]) and mine <= folders:
                    rows.append({"key": key, "suite": suite, "name": s.entry["name"], "file": s.path.name,
                                 "status": s.status, "iqm": s.iqm, "ci": [float(v) for v in s.scores["overall"]["ci"]],
                                 "zero": board_zero(scored, suite), "zero_spec": zero_spec(suite)})  # fmt: skip
    return rows


def _cells_text(cells: Sequence[tuple[str, str, int]]) -> str:
    ids = sorted({c[0] for c in cells})
    scen = sorted({c[1] for c in cells})
    seeds = sorted({c[2] for c in cells})
    span = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}" if seeds else "-"
    return f"{', '.join(ids)}; {', '.join(scen)}; seeds {span}"


def plot_learning_curves(
    curves: Mapping[tuple[str, str], Mapping[str, Any]],
    path: str | Path,
    board: Sequence[Mapping[str, Any]] | None = None,
) -> Path:
    """Draw :func:`learning_curves` beside the board's score of the same agents, each labelled exactly.

    Left: per (algo, base), the IQM (line) and 95 % interval (band) over training seeds of
    ``IAE / IAE of pid+ff`` on the runs' own evaluation cells (log scale); the line at 1 is labelled
    as what it is, pid+ff's IAE on those cells, not the board's zero. Right (with ``board``): the
    board's overall score [95 % interval] of those agents on each suite they are on, with the
    board's zero (:func:`board_zero`, the base pid+ff) and the perfect tracker (100) marked, so that
    a curve under 1 next to a score under 0 reads as what it is: better IAE on the training cells,
    worse on the board's costs and cells.

    Parameters
    ----------
    curves : mapping
        :func:`learning_curves` output.
    path : str or Path
        Output PNG.
    board : sequence of mapping, optional
        :func:`board_points` of the curves (none: the left panel alone).

    Returns
    -------
    Path
        The written file.
    """
    from dhc_bench.eval.scores import PERFECT_SCORE

    plt = pyplot()
    with plt.rc_context({"text.usetex": False}):
        if board is not None:
            fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [1.4, 1]})
        else:
            fig, ax = plt.subplots(figsize=(7, 4.6))
            bx = None
        colour = {key: f"C{i % 10}" for i, key in enumerate(curves)}
        cells: set[tuple[str, str, int]] = set()
        for key, c in curves.items():
            ax.plot(c["steps"], c["iqm"], color=colour[key], label=f"{c['label']} ({max(c['n_runs'])} seeds)")
            ax.fill_between(c["steps"], c["ci"][:, 0], c["ci"][:, 1], color=colour[key], alpha=0.2)
            cells.update(map(tuple, c.get("cells", ())))
        ax.axhline(1.0, color="0.4", ls="--", lw=1, label="1 = pid+ff's IAE on these cells (not the board's zero)")
        ax.set_yscale("log")
        ax.set_xlabel("env steps")
        ax.set_ylabel("IAE / pid+ff's IAE, same cells\n(mean over cells, IQM over seeds; lower is better)")
        where = plot_label(_cells_text(sorted(cells)), 110) if cells else "the runs' evaluation cells"
        ax.set_title(f"Training evaluations, IAE only: {where}", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        if bx is not None:
            _plot_board_points(bx, curves, board or [], colour, PERFECT_SCORE)
            fig.suptitle(
                "Left: what training measured (IAE on its evaluation cells). Right: what the board ranks "
                "(friction costs on the suite's cells, scale v1).",
                fontsize=9,
            )
        return _save(fig, Path(path))


def _plot_board_points(
    bx: Any,
    curves: Mapping[tuple[str, str], Mapping[str, Any]],
    board: Sequence[Mapping[str, Any]],
    colour: Mapping[tuple[str, str], str],
    perfect: float,
) -> None:
    """The right panel of :func:`plot_learning_curves`: the board's scores, its zero and the perfect score."""
    zeros: dict[float, list[str]] = {}
    for r in board:
        specs = zeros.setdefault(float(r["zero"]), [])
        if r.get("zero_spec", BASE_SPEC) not in specs:
            specs.append(r.get("zero_spec", BASE_SPEC))
    for z, specs in sorted((zeros or {0.0: [BASE_SPEC]}).items()):
        bx.axvline(z, color="0.4", ls="--", lw=1, label=f"{' / '.join(specs)} = the board's zero ({z:g})")
    bx.axvline(perfect, color="0.4", ls=":", lw=1, label=f"perfect tracker ({perfect:g})")
    for i, r in enumerate(board):
        v, (lo, hi) = r["iqm"], r["ci"]
        mfc = "white" if r["status"] != "ranked" else colour[r["key"]]
        bx.errorbar(v, -i, xerr=[[max(v - lo, 0)], [max(hi - v, 0)]], fmt="o", color=colour[r["key"]], mfc=mfc,
                    capsize=3, gid=f"board:{r['file']}")  # fmt: skip
    labels = [plot_label(f"{curves[r['key']]['label']}: {r['name']} ({r['suite']}, {r['status']})", 70) for r in board]
    bx.set_yticks([-i for i in range(len(board))], labels, fontsize=7)
    bx.set_ylim(-max(len(board), 1) + 0.4, 0.6)
    bx.yaxis.tick_right()
    if not board:
        bx.text(0.5, 0.5, "these agents are not on the board", ha="center", va="center", transform=bx.transAxes)
    bx.set_xlabel("board score IQM [95 % interval] (scale v1)", fontsize=8)
    bx.set_title("The board's score of the final agents", fontsize=9)
    bx.grid(axis="x", alpha=0.3)
    bx.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)


def write_headline(
    scored: Sequence[ScoredEntry],
    out: str | Path,
    curve_folders: Sequence[str | Path] = (),
    base_iae: BaseIAE | None = None,
    n_resamples: int = 2000,
) -> dict[str, Any]:
    """Write every headline figure of ``scored`` (and the learning curves of ``curve_folders``) into ``out``.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.
    out : str or Path
        Output folder (created).
    curve_folders : sequence of str or Path
        Training folders with an ``evaluations.csv`` (:func:`learning_curves`); none: no curves.
    base_iae : mapping or callable, optional
        ``J0`` of the curves (default :func:`rollout_base_iae`).
    n_resamples : int
        Bootstrap resamples of the intervals computed here (learned over base, learning curves).

    Returns
    -------
    dict
        ``paths`` (list of Path), ``suites`` ({suite: {"iqm", "profiles", "improvement"}}: the data
        drawn; profiles ``{"taus", "profiles": {label: fractions}}``), ``curves`` (or ``None``) and
        ``board_points`` (:func:`board_points` of the curves, drawn beside them; or ``None``).
    """
    out = Path(out)
    paths: list[Path] = []
    data: dict[str, Any] = {}
    all_suites = suites(scored)
    for k, suite in enumerate(all_suites, 1):
        note(f"headline: suite {suite} ({k}/{len(all_suites)}): IQM, profiles and improvement figures")
        slug, name = re.sub(r"[^A-Za-z0-9_-]+", "-", suite), plot_label(suite)
        iqm_r = iqm_rows(scored, suite)
        x = f"score IQM [95 % interval] (scale v1: base {zero_spec(suite)} = 0, floor = 100)"
        paths.append(plot_rows(iqm_r, out / f"iqm_{slug}.png", "iqm", f"suite {name}: overall score", x, (0, 100)))
        prof = _profiles(scored, suite, out / f"profiles_{slug}.png")
        paths.append(out / f"profiles_{slug}.png")
        imp = improvement_rows(scored, suite, n_resamples=n_resamples)
        title, x = f"suite {name}: probability of improvement", "P(entry > comparator) [95 % interval]"
        paths.append(plot_rows(imp, out / f"improvement_{slug}.png", "value", title, x, (0.5,)))
        data[suite] = {"iqm": iqm_r, "profiles": prof, "improvement": imp}
    curves, points = None, None
    if curve_folders:
        note(f"headline: learning curves of {len(curve_folders)} training folders (pid+ff runs once per cell)")
        curves = learning_curves(curve_folders, base_iae, n_resamples=n_resamples)
        points = board_points(curves, scored)
        paths.append(plot_learning_curves(curves, out / "learning_curves.png", points))
    return {"paths": paths, "suites": data, "curves": curves, "board_points": points}
