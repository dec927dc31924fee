"""Scores of dhc-bench: the v1 friction scale (log-ratio between a shipped baseline and a stated floor).

Scale v1 (the leaderboard's; reasons in ``docs/scoring.md``)
-------------------------------------------------------------
Every cell ``(task, scenario, seed)`` is scored on the friction costs of its task,
:data:`COST_COMPONENTS` (keys of :data:`dhc_bench.eval.metrics.METRICS`, all measured after the
start transient), each against the **base** (:data:`BASE_SPEC`, ``"pid+ff"``: PID-B plus
reference, static Stribeck-friction and load feed-forward on the nominal model) on the *same* cell
and a stated **floor** ``J_floor`` (half an encoder count of the v1 encoder, 0.05 um, over the
metric's window)::

    s_i = 100 * log(max(J0_i, F_i) / max(J_i, F_i)) / log(max(J0_i, 4 F_i) / F_i)   if J_i <= J0_i
    s_i = -100 * log(J_i / max(J0_i, F_i)) / log(100)                               if J_i >  J0_i
    cell score = mean_i s_i

so the base scores 0, a tracker at or below the floor on every cost (a perfect one) scores exactly
:data:`PERFECT_SCORE` = 100, each halving of a cost moves the score by the same amount, and an agent
100 times (:data:`WORSE_RANGE`) worse than the base on a cost bottoms out at -100. A terminated episode scores -100
(:data:`WORST_SCORE`). Where the base is already within :data:`MIN_HEADROOM` (4) x the floor, the
denominator is held at ``log 4`` (:func:`component_score`): the cost still penalizes doing worse
than the base, and its best score is below 100 (:func:`score_cell` lists those costs as ``capped``). The **oracle**
(:data:`ORACLE_SPEC`, privileged: it reads the true friction) is scored on the same scale and shown
on every suite, never ranked (:func:`is_ranked`).

Aggregation (:func:`aggregate_entry`, statistics in :mod:`dhc_bench.eval.stats`): IQM over
training seeds x (task, scenario) columns, with a stratified bootstrap interval over training seeds
(and, nested, over evaluation seeds), per-task IQMs, per-seed scores, the worst seed, the
optimality gap to 100 and the probability of improvement over the base.

Public API (what the leaderboard calls)
---------------------------------------
* :func:`score_cells` ``(rows, base_rows) -> [cell score]``: one score per result row.
* :func:`aggregate_entry` ``(rows, base_rows, kind=...) -> {"scale", "score", "ci", "per_task",
  "per_seed", "worst_seed", "optimality_gap", "prob_improvement", "n_seeds", "provisional",
  "ranked", "rows"}``.
* :func:`score_cell` for one cell with its components; :func:`component_score`.
* :func:`base_spec` ``(suite) -> spec``: the zero of a suite (its :attr:`~dhc_bench.eval.suite.Suite.base`,
  else :data:`BASE_SPEC`; ``pid+ff:tuned`` on the v2 suites).
* References: :data:`BASE_SPEC` (0), :data:`COST_COMPONENTS` (costs and floors), :data:`ORACLE_SPEC`
  (shown, not ranked), :data:`REFERENCE_ROWS` (the rows every suite shows), :data:`SCALE_VERSION`.

Scale v0 (kept for the entries scored with it): ``normalized_score``, ``iqm``, ``bootstrap_ci``,
``aggregate`` below - the IAE normalized between PID-B (0) and the adaptive law (100), IQM over
cells with a percentile bootstrap over cells.

References
----------
.. [1] R. Agarwal et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice",
   NeurIPS 2021 (IQM, stratified bootstrap, optimality gap, probability of improvement).
.. [2] J. Fu et al., "D4RL: Datasets for Deep Data-Driven Reinforcement Learning", 2020 (normalized scores).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dhc_bench.eval import stats as _stats
from dhc_env.tasks import ENCODER_HALF_COUNT, Cost, TaskView

__all__ = [
    "BASE_SPEC",
    "COST_COMPONENTS",
    "ENCODER_HALF_COUNT",
    "MIN_HEADROOM",
    "ORACLE_SPEC",
    "PERFECT_SCORE",
    "REFERENCE_ROWS",
    "SCALE_VERSION",
    "WORSE_RANGE",
    "WORST_SCORE",
    "Aggregate",
    "CellScore",
    "Cost",
    "aggregate",
    "aggregate_entry",
    "base_spec",
    "bootstrap_ci",
    "card_reference",
    "component_score",
    "iqm",
    "is_ranked",
    "normalized_score",
    "rank_status",
    "score_cell",
    "score_cells",
    "training_seed_count",
]


def normalized_score(j: float, j_pid: float, j_adaptive: float) -> float:
    """Scale-v0 score ``100 (J_PID - J) / (J_PID - J_adaptive)`` [-]; raises if the references coincide.

    Parameters
    ----------
    j : float
        The agent's cost on the cell (the IAE [m s] on scale v0; any cost in the unit of the two
        references).
    j_pid : float
        PID-B's cost on the same cell (the score's 0), same unit.
    j_adaptive : float
        The adaptive law's cost on the same cell (the score's 100), same unit.

    Returns
    -------
    float
        The score: 0 at ``j_pid``, 100 at ``j_adaptive``, unbounded either way (above 100 for a cost
        below the adaptive law's, negative for one above PID-B's).

    Raises
    ------
    ValueError
        If ``j_pid - j_adaptive`` is zero or not finite.
    """
    denom = j_pid - j_adaptive
    if not np.isfinite(denom) or denom == 0:
        raise ValueError(f"references must differ: J_PID = {j_pid!r}, J_adaptive = {j_adaptive!r}")
    return float(100.0 * (j_pid - j) / denom)


#: The interquartile mean and the flat percentile bootstrap of scale v0: one owner, :mod:`dhc_bench.eval.stats`.
iqm = _stats.iqm
bootstrap_ci = _stats.bootstrap_ci


@dataclass(frozen=True)
class Aggregate:
    """IQM of a set of scores with its 95 % bootstrap interval and the number of values."""

    iqm: float
    ci: tuple[float, float]
    n: int

    def to_dict(self) -> dict[str, float | list[float] | int]:
        """JSON form."""
        return {"iqm": self.iqm, "ci": [self.ci[0], self.ci[1]], "n": self.n}


def aggregate(values: Sequence[float] | np.ndarray, seed: int = 0) -> Aggregate:
    """IQM and percentile bootstrap interval of ``values`` (both from :mod:`dhc_bench.eval.stats`).

    Parameters
    ----------
    values : array_like
        Scores [-].
    seed : int
        Bootstrap generator seed (deterministic).

    Returns
    -------
    Aggregate
    """
    x = np.asarray(values, dtype=float)
    return Aggregate(_stats.iqm(x), _stats.bootstrap_ci(x, seed=seed), int(x.size))


# ==============================================================================================
# scale v1
# ==============================================================================================
#: Version of the scale below (stored in entries as ``scores.scale``).
SCALE_VERSION: str = "v1-logratio"
#: The 0 of the scale: PID-B plus static feed-forward on the nominal model (:mod:`dhc_bench.agents.feedforward`),
#: on every suite that does not name its own (:func:`base_spec`). It is also the key of the base's rows
#: in a mapping of reference rows (:func:`dhc_bench.board.submission.trusted_references`), whichever
#: spec the suite's zero is.
BASE_SPEC: str = "pid+ff"
#: The privileged oracle (:mod:`dhc_bench.agents.oracle`): scored and shown on every suite, never ranked.
ORACLE_SPEC: str = "oracle"
#: The reference rows every suite shows: the base (0), the two classic controllers, the oracle (not ranked).
REFERENCE_ROWS: tuple[str, ...] = (BASE_SPEC, "pid:B", "adaptive", ORACLE_SPEC)
#: Score of a tracker at or below the floor on every cost (a perfect tracker) [-].
PERFECT_SCORE: float = 100.0
#: Lowest score of a cost, and the score of a terminated episode [-].
WORST_SCORE: float = -100.0
#: Worse than the base, a cost ``WORSE_RANGE`` times the base's scores -100 (a fixed, per-decade penalty) [-].
WORSE_RANGE: float = 100.0
#: Headroom H: where the base is within H x the floor, the improving side of a cost is scaled by log H [-].
MIN_HEADROOM: float = 4.0


def base_spec(suite: Any) -> str:
    """The registered spec of a suite's zero: the agent whose rows on the same cells score 0.

    Parameters
    ----------
    suite : str or Suite
        A suite or its name (:func:`dhc_bench.eval.suite.get_suite`).

    Returns
    -------
    str
        The suite's :attr:`~dhc_bench.eval.suite.Suite.base` if it names one (``"pid+ff:tuned"`` on
        ``standard-v2``, ``heldout-v2`` and their diagnostics), else :data:`BASE_SPEC` (``"pid+ff"``:
        every v1 suite keeps its zero).

    Raises
    ------
    ValueError
        For an unknown suite name.

    Examples
    --------
    >>> base_spec("standard"), base_spec("standard-v2")
    ('pid+ff', 'pid+ff:tuned')
    """
    from dhc_bench.eval.suite import get_suite

    return get_suite(suite).base or BASE_SPEC


#: The costs of each task and their floors (a view of :data:`dhc_env.tasks.TASKS`; reasons in docs/scoring.md).
COST_COMPONENTS: Mapping[str, tuple[Cost, ...]] = TaskView(lambda t: t.costs)


def component_score(j: float | None, j0: float, floor: float, headroom: float = MIN_HEADROOM) -> float:
    r"""Log-ratio score of one cost, clipped to [-100, 100].

    .. math:: s = 100 \frac{\log(\max(J_0, F) / \max(J, F))}{\log(\max(J_0, H F) / F)}

    for :math:`J \le J_0`, and :math:`s = -100 \log(J / \max(J_0, F)) / \log R` above (:math:`R` =
    :data:`WORSE_RANGE`, 100: two decades worse than the base is -100), with :math:`F` the floor and
    :math:`H` the headroom: 0 at ``J = J0``, 100 at ``J <= F`` when the base leaves at least ``H``
    times the floor (``J0 >= H F``); where it does not, the denominator is held at ``log H`` and the
    best score of the cost is ``100 log(max(J0, F)/F) / log H`` < 100.

    Parameters
    ----------
    j : float or None
        The agent's cost (``None``, NaN or inf: the worst score).
    j0 : float
        The base's cost on the same cell (finite, >= 0).
    floor : float
        ``J_floor`` > 0.
    headroom : float
        ``H`` > 1; default :data:`MIN_HEADROOM`.

    Returns
    -------
    float
        Score in [-100, 100] [-].
    """
    if not (floor > 0 and math.isfinite(floor)):
        raise ValueError(f"floor must be finite and > 0, got {floor!r}")
    if not (math.isfinite(j0) and j0 >= 0):
        raise ValueError(f"the base cost must be finite and >= 0, got {j0!r}")
    if not headroom > 1:
        raise ValueError(f"headroom must be > 1, got {headroom!r}")
    if j is None or not math.isfinite(j):
        return WORST_SCORE
    if j < 0:
        raise ValueError(f"costs are >= 0, got {j!r}")
    b = max(j0, floor)
    if j <= b:
        s = PERFECT_SCORE * math.log(b / max(j, floor)) / math.log(max(j0, headroom * floor) / floor)
    else:  # worse than the base: a fixed range, WORSE_RANGE times worse = -100
        s = WORST_SCORE * math.log(j / b) / math.log(WORSE_RANGE)
    return float(min(PERFECT_SCORE, max(WORST_SCORE, s)))


@dataclass(frozen=True)
class CellScore:
    """Score of one cell: the mean of its components' scores.

    Attributes
    ----------
    score : float
        Cell score [-] (NaN if no component could be scored).
    components : dict of str to float
        Score of each cost that was scored.
    capped : tuple of str
        Costs on which the base is within :data:`MIN_HEADROOM` x the floor (their best score is < 100).
    """

    score: float
    components: dict[str, float]
    capped: tuple[str, ...] = ()


def _num(v: Any) -> float | None:
    return None if v is None else float(v)


def score_cell(
    task: str, metrics: Mapping[str, float | None], base_metrics: Mapping[str, float | None], terminated: bool = False
) -> CellScore:
    """Score one cell against the base's metrics on the same cell.

    Parameters
    ----------
    task : str
        The task (a key of :data:`COST_COMPONENTS`).
    metrics : mapping
        The agent's metrics [SI] (``None``/NaN: not computed).
    base_metrics : mapping
        The base's metrics on the same cell [SI].
    terminated : bool
        The agent's episode terminated (every component scores :data:`WORST_SCORE`).

    Returns
    -------
    CellScore
        The cell's score and components.
    """
    if task not in COST_COMPONENTS:
        raise ValueError(f"unknown task {task!r}; allowed: {sorted(COST_COMPONENTS)}")
    comps: dict[str, float] = {}
    capped: list[str] = []
    for c in COST_COMPONENTS[task]:
        j0 = _num(base_metrics.get(c.key))
        if j0 is None or not math.isfinite(j0):
            raise ValueError(f"the base has no finite {c.key!r} on this cell")
        if j0 < MIN_HEADROOM * c.floor:
            capped.append(c.key)
        comps[c.key] = WORST_SCORE if terminated else component_score(_num(metrics.get(c.key)), j0, c.floor)
    return CellScore(float(np.mean(list(comps.values()))), comps, tuple(capped))


def _key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    return (row["env_id"], row["scenario"], int(row["seed"]))


def score_cells(rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]]) -> list[float]:
    """The v1 score of every result row, against the base's row of the same cell.

    Parameters
    ----------
    rows : sequence of mapping
        Result rows (``env_id, task, scenario, seed, metrics, terminated``, as
        :meth:`dhc_bench.eval.suite.CellResult.to_dict` gives them).
    base_rows : sequence of mapping
        The base's (:data:`BASE_SPEC`) rows on the same suite.

    Returns
    -------
    list of float
        One score per row, in order [-].

    Raises
    ------
    ValueError
        When a row's cell has no base row.
    """
    base = {_key(r): r for r in base_rows}
    out = []
    for r in rows:
        b = base.get(_key(r))
        if b is None:
            raise ValueError(f"cell {_key(r)} has no base result")
        out.append(score_cell(r["task"], r["metrics"], b["metrics"], bool(r.get("terminated"))).score)
    return out


def _builtin_card(spec: str) -> Mapping[str, Any] | None:
    """The registered card of a built-in agent spec, or ``None`` for a saved agent's folder (or an unknown name)."""
    from dhc_bench.agents.registry import agent_card, is_registered

    if not is_registered(spec):
        # a saved agent's folder (its agent.json never makes it a reference) or an outside module:Class,
        # which reading the board must never import
        return None
    try:
        return agent_card(spec)
    except ValueError:
        return None


def card_reference(agents: Sequence[str]) -> str | None:
    """Why agents are a reference row (never ranked), from their registered cards, or ``None``.

    Parameters
    ----------
    agents : sequence of str
        An entry's agent specs.

    Returns
    -------
    str or None
        ``"privileged"`` (the card says the agent reads what a controller cannot measure, e.g. the
        oracle), ``"reference"`` (the card marks it a reference) or ``None`` (rankable).
    """
    for spec in agents:
        card = _builtin_card(spec)
        if card is None:
            continue
        if card.get("privileged"):
            return "privileged"
        if card.get("reference"):
            return "reference"
    return None


def training_seed_count(entry: Mapping[str, Any]) -> int:
    """Independent training seeds behind an entry: distinct weights, distinct agents, and seeds if listed.

    Seeds are what their weights are: agents whose weights files hash alike
    (``provenance.weight_hashes``) count once, whatever their ``agent.json`` says (a copied folder
    with another ``training.seed`` is the same seed). An entry without weight hashes is counted by
    distinct agent specs and model hashes; ``dhc-bench leaderboard verify`` recomputes both.

    Parameters
    ----------
    entry : mapping
        A validated entry: ``agents`` and, if present, ``provenance.model_hashes``,
        ``provenance.weight_hashes`` and ``training.seeds``.

    Returns
    -------
    int
        The smallest of the counts of distinct (agent, model hash) pairs, distinct hashes and
        distinct listed seeds, >= 0.
    """
    agents = entry["agents"]
    prov = entry.get("provenance") or {}
    hashes = prov.get("model_hashes") or [None] * len(agents)
    n = len({(a, h) for a, h in zip(agents, hashes, strict=False)})
    for key in ("model_hashes", "weight_hashes"):
        hs = prov.get(key) or []
        if any(h is not None for h in hs):
            n = min(n, len({h for h in hs if h is not None}))
    seeds = (entry.get("training") or {}).get("seeds")
    if seeds is not None:
        n = min(n, len({s for s in seeds if s is not None}))
    return n


def rank_status(spec_or_entry: str | Mapping[str, Any]) -> tuple[bool, str]:
    """Whether an agent or an entry may be ranked, and else why (``"reference"`` or ``"provisional"``).

    The one owner of the ranking rule (:func:`is_ranked` is its bool view; the leaderboard calls
    both). A reference row (shown apart, never ranked) is one whose agent's registered card is
    privileged or a reference (:func:`card_reference`, e.g. the oracle), one flagged ``privileged``,
    or one on a diagnostic suite (:attr:`~dhc_bench.eval.suite.Suite.ranked` false); an entry file's
    own ``ranked`` flag decides nothing (``dhc-bench leaderboard verify`` reports it when it
    disagrees). A learned entry (``kind`` in :data:`dhc_bench.eval.stats.LEARNED_KINDS`) from fewer
    than :data:`dhc_bench.eval.stats.MIN_RANKED_SEEDS` training seeds (:func:`training_seed_count`)
    is provisional.

    Parameters
    ----------
    spec_or_entry : str or mapping
        An agent spec (e.g. ``"pid+ff"``), or an entry: a mapping with ``agents`` (the specs, one
        per training seed; missing or empty for none) and optionally ``privileged`` (default
        False), ``suite`` (``{"name": ...}``), ``kind`` and the provenance
        :func:`training_seed_count` reads.

    Returns
    -------
    tuple
        ``(True, "")`` when ranked, else ``(False, "reference")`` or ``(False, "provisional")``.
    """
    from dhc_bench.eval.suite import SUITES

    entry: Mapping[str, Any] = {"agents": [spec_or_entry]} if isinstance(spec_or_entry, str) else spec_or_entry
    agents = list(entry.get("agents") or [])
    if entry.get("privileged", False) or card_reference(agents) is not None:
        return False, "reference"
    suite = SUITES.get(str((entry.get("suite") or {}).get("name")))
    if suite is not None and not suite.ranked:
        return False, "reference"
    if entry.get("kind") in _stats.LEARNED_KINDS and training_seed_count(entry) < _stats.MIN_RANKED_SEEDS:
        return False, "provisional"
    return True, ""


def is_ranked(spec_or_entry: str | Mapping[str, Any]) -> bool:
    """Whether an agent (a spec) or an entry may be ranked: the bool view of :func:`rank_status`.

    Parameters
    ----------
    spec_or_entry : str or mapping
        An agent spec (e.g. ``"pid+ff"``) or an entry, as :func:`rank_status` takes.

    Returns
    -------
    bool
        True unless :func:`rank_status` calls it a reference row or provisional.

    Examples
    --------
    >>> is_ranked("pid+ff"), is_ranked("oracle"), is_ranked({"agents": ["oracle"]})
    (True, False, False)
    """
    return rank_status(spec_or_entry)[0]


def aggregate_entry(
    rows: Sequence[Mapping[str, Any]],
    base_rows: Sequence[Mapping[str, Any]],
    kind: str = "fixed",
    agents: Sequence[str] = (),
    n_resamples: int = 2000,
    seed: int = 0,
) -> dict[str, Any]:
    """Scores of an entry on scale v1: the leaderboard's one call.

    Parameters
    ----------
    rows : sequence of mapping
        The entry's result rows; ``agent_index`` (default 0) names the training seed (run) of a row.
    base_rows : sequence of mapping
        The base's rows on the same suite (:data:`BASE_SPEC`).
    kind : str
        The entry's kind (``"fixed"``, ``"rl"``, ``"residual"``): learned kinds need
        :data:`dhc_bench.eval.stats.MIN_RANKED_SEEDS` seeds to be ranked.
    agents : sequence of str
        The entry's agent specs (a privileged one, the oracle, is never ranked).
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Bootstrap generator seed (deterministic).

    Returns
    -------
    dict
        ``scale`` (:data:`SCALE_VERSION`), ``score`` (IQM [-]), ``ci`` ([lo, hi], 95 %),
        ``per_task`` ({task: {"iqm", "ci"}}), ``per_seed`` ([score of each run]), ``worst_seed``
        ({"index", "score"}), ``optimality_gap`` (to 100), ``prob_improvement`` (over the base),
        ``n_seeds``, ``provisional``, ``ranked``, ``rows`` (the cell scores, in order).
    """
    cell = score_cells(rows, base_rows)
    table = _stats.ScoreTable.from_rows(rows, cell)
    summary = _stats.summarize(table, n_resamples=n_resamples, seed=seed)
    provisional = _stats.is_provisional({"kind": kind, "n_seeds": table.n_runs})
    ranked = is_ranked({"agents": list(agents)}) and not provisional
    return {"scale": SCALE_VERSION, **summary, "provisional": provisional, "ranked": ranked, "rows": cell}
