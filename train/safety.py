"""Safety under mismatch: a learned agent, seed by seed, against its base on the held-out suite.

The acceptance rule of a shipped residual agent (README, "Learned agents"): on the ``heldout`` suite
(plant mismatch the training never saw), its **worst training seed** is no worse than its base on
**every task**, by the IAE and by the task's friction metric
(:func:`dhc_bench.eval.metrics.primary_metric`), and **no episode terminates**. Per seed and task,
the agent's cost is the mean over the task's held-out cells, compared with the base's mean over the
same cells.

The recipe's own choice, the residual's deployed *authority*, is made before that test and apart
from it (:func:`select_authority`): every seed's residual scale is multiplied by the largest factor
of :data:`AUTHORITY_FACTORS` whose worst seed passes the same rule on the ``validation`` suite (the
corners of the training distribution's hydraulic box and fresh draws of the training scenario,
:data:`dhc_bench.eval.suite.VALIDATION_CONDITIONS`). Only then is ``heldout`` run, once, as the
acceptance test. :func:`with_authority` writes the deployed agent folder, with the factor, the
training scale and the validation suite's hash under ``deployment`` in its ``agent.json``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.eval.metrics import primary_metric

__all__ = [
    "AUTHORITY_FACTORS",
    "AuthorityChoice",
    "Deployment",
    "SafetyReport",
    "add_safety_arguments",
    "base_rows",
    "check_safety",
    "copy_agent",
    "deploy_spec",
    "format_report",
    "seed_rows",
    "select_authority",
    "suite_results",
    "tagged_rows",
    "with_authority",
]

#: Deployed authority factors tried by :func:`select_authority`, largest first [-].
AUTHORITY_FACTORS: tuple[float, ...] = (1.0, 0.75, 0.5, 0.35, 0.25)


@dataclass
class SafetyReport:
    """The outcome of :func:`check_safety`.

    Attributes
    ----------
    ok : bool
        Whether every seed passes on every task and metric, with no termination.
    ratios : dict
        ``{(seed, task, metric): agent cost / base cost}`` [-] (1 is the base; lower is better).
    terminated : list
        ``(seed, env_id, scenario, eval_seed)`` of every terminated episode of the agent.
    failures : list of str
        One line per failed comparison or termination.
    """

    ok: bool
    ratios: dict[tuple[int, str, str], float] = field(default_factory=dict)
    terminated: list[tuple[int, str, str, int]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def worst(self, task: str, metric: str) -> tuple[int, float]:
        """The worst seed and its ratio on ``task`` by ``metric``."""
        cand = [(s, r) for (s, t, m), r in self.ratios.items() if t == task and m == metric]
        return max(cand, key=lambda sr: sr[1])


def check_safety(
    rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]], tol: float = 0.0
) -> SafetyReport:
    """Compare an agent's held-out rows, seed by seed, with its base's.

    Parameters
    ----------
    rows : sequence of mapping
        The agent's result rows (``task, env_id, scenario, seed, metrics, terminated`` and
        ``agent_index``, the training seed), e.g. an entry's ``results``.
    base_rows : sequence of mapping
        The base's rows on the same cells.
    tol : float
        Relative tolerance [-]: a ratio up to ``1 + tol`` passes. Default 0 (no worse at all).

    Returns
    -------
    SafetyReport
        The ratios per seed, task and metric, the terminations and the failures.
    """
    base = {(r["env_id"], r["scenario"], r["seed"]): r for r in base_rows}
    report = SafetyReport(ok=True)
    seeds = sorted({int(r.get("agent_index", 0)) for r in rows})
    tasks = sorted({r["task"] for r in rows})
    for s in seeds:
        mine = [r for r in rows if int(r.get("agent_index", 0)) == s]
        for r in mine:
            if r.get("terminated"):
                report.terminated.append((s, r["env_id"], r["scenario"], int(r["seed"])))
                report.failures.append(f"seed {s}: {r['env_id']} {r['scenario']} seed {r['seed']} terminated")
        for t in tasks:
            cells = [r for r in mine if r["task"] == t and not r.get("terminated")]
            for metric in dict.fromkeys(("iae", primary_metric(t))):
                j = [float(r["metrics"][metric]) for r in cells]
                j0 = [float(base[(r["env_id"], r["scenario"], r["seed"])]["metrics"][metric]) for r in cells]
                if not cells:
                    continue
                ratio = float(np.mean(j) / np.mean(j0)) if np.mean(j0) > 0 else float("inf")
                report.ratios[(s, t, metric)] = ratio
                if not ratio <= 1.0 + tol:
                    report.failures.append(f"seed {s}: {t} {metric} is {ratio:.3g}x the base's")
    report.ok = not report.failures
    return report


def suite_results(folders: Sequence[str | Path], suite: Any, workers: int | None = None) -> list[list[Any]]:
    """Every agent's :class:`~dhc_bench.eval.suite.CellResult` list on ``suite``, in ``folders`` order."""
    from dhc_bench.eval.suite import run_suite

    return [run_suite(str(f), suite, workers=workers, progress=False) for f in folders]


def tagged_rows(results: Sequence[Sequence[Any]]) -> list[dict[str, Any]]:
    """Result rows of several agents, each tagged with ``agent_index`` (the agent's place in ``results``)."""
    return [{**r.to_dict(), "agent_index": i} for i, res in enumerate(results) for r in res]


def seed_rows(folders: Sequence[str | Path], suite: Any, workers: int | None = None) -> list[dict[str, Any]]:
    """Every agent's rows on ``suite``, each tagged with ``agent_index`` (its place in ``folders``)."""
    return tagged_rows(suite_results(folders, suite, workers))


def base_rows(folder: str | Path, suite: Any, workers: int | None = None) -> list[dict[str, Any]]:
    """The rows of a residual agent's base on ``suite`` (:func:`dhc_bench.agents.registry.base_spec`)."""
    from dhc_bench.agents.registry import base_spec
    from dhc_bench.eval.suite import run_suite

    meta = json.loads((Path(folder) / "agent.json").read_text())
    return [r.to_dict() for r in run_suite(base_spec(meta["residual"]), suite, workers=workers, progress=False)]


def copy_agent(folder: str | Path, out: str | Path, meta: Mapping[str, Any] | None = None) -> Path:
    """Copy a saved agent's ``agent.json`` (or ``meta`` in its place), weights and training curve to ``out``.

    Parameters
    ----------
    folder : str or Path
        A saved agent. Its training curve ``evaluations.csv`` (in the folder, or in the run folder
        above it, ``run/agent/``) is copied along when present.
    out : str or Path
        The copy (replaced if it exists).
    meta : mapping, optional
        The ``agent.json`` to write (default: the folder's own).

    Returns
    -------
    Path
        ``out``.
    """
    src, dst = Path(folder), Path(out)
    meta = dict(meta) if meta is not None else json.loads((src / "agent.json").read_text())
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    shutil.copy2(src / meta["weights"]["file"], dst / meta["weights"]["file"])
    for curve in (src / "evaluations.csv", src.parent / "evaluations.csv"):  # its own, or its run folder's
        if curve.is_file():
            shutil.copy2(curve, dst / "evaluations.csv")
            break
    (dst / "agent.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return dst


def with_authority(folder: str | Path, out: str | Path, factor: float, selected_on: Mapping[str, Any]) -> Path:
    """Copy a saved residual agent to ``out`` with its residual scale multiplied by ``factor``.

    Parameters
    ----------
    folder : str or Path
        A saved agent (copied as by :func:`copy_agent`).
    out : str or Path
        The deployed agent's folder (replaced if it exists).
    factor : float
        Authority factor in (0, 1] [-], of the scale the agent was trained with.
    selected_on : mapping
        Where the factor was chosen (``{"suite", "hash"}``), stored under ``deployment``.

    Returns
    -------
    Path
        ``out``.
    """
    if not 0.0 < float(factor) <= 1.0:
        raise ValueError(f"factor must be in (0, 1], got {factor!r}")
    src = Path(folder)
    meta = json.loads((src / "agent.json").read_text())
    if meta["residual"]["base"] == "none":
        raise ValueError(f"{src}: a plain agent (base 'none') has no base to keep authority over")
    trained = float(meta.get("deployment", {}).get("trained_scale", meta["residual"]["scale"]))
    meta["residual"]["scale"] = trained * float(factor)
    meta["deployment"] = {"authority": float(factor), "trained_scale": trained, "selected_on": dict(selected_on)}
    return copy_agent(src, out, meta)


@dataclass
class AuthorityChoice:
    """The outcome of :func:`select_authority`.

    Attributes
    ----------
    factor : float or None
        The largest factor that passed on the validation suite; ``None`` if none did.
    reports : dict
        ``{factor: SafetyReport}`` of every factor tried, in the order tried.
    selected_on : dict
        ``{"suite", "hash"}`` of the validation suite.
    """

    factor: float | None
    reports: dict[float, SafetyReport]
    selected_on: dict[str, str]


def select_authority(
    folders: Sequence[str | Path],
    work: str | Path,
    suite: str = "validation",
    factors: Sequence[float] = AUTHORITY_FACTORS,
    workers: int | None = None,
    log: Any = None,
) -> AuthorityChoice:
    """The largest authority factor whose every seed is no worse than the base on ``suite``.

    Parameters
    ----------
    folders : sequence of str or Path
        The training seeds of one residual spec (saved-agent folders, one base).
    work : str or Path
        Scratch folder for the candidate deployed agents.
    suite : str
        The suite the choice is made on; never ``heldout`` (that is the test of the choice).
    factors : sequence of float
        Factors tried, largest first; the first that passes :func:`check_safety` is taken.
    workers : int, optional
        Worker processes per suite run.
    log : callable, optional
        Called with one line per factor tried.

    Returns
    -------
    AuthorityChoice
    """
    from dhc_bench.eval.suite import get_suite

    if suite == "heldout":
        raise ValueError("suite must not be 'heldout': the held-out suite tests the choice, it does not make it")
    s = get_suite(suite)
    selected_on = {"suite": s.name, "hash": s.hash}
    base = base_rows(folders[0], s, workers=workers)
    reports: dict[float, SafetyReport] = {}
    for f in sorted(factors, reverse=True):
        cand = [
            with_authority(d, Path(work) / f"authority_{f:g}" / str(i), f, selected_on) for i, d in enumerate(folders)
        ]
        rep = check_safety(seed_rows(cand, s, workers=workers), base)
        reports[f] = rep
        if log is not None:
            log(f"authority {f:g}: {'passes' if rep.ok else 'fails'} on {s.name} ({len(rep.failures)} failures)")
        if rep.ok:
            return AuthorityChoice(f, reports, selected_on)
    return AuthorityChoice(None, reports, selected_on)


@dataclass
class Deployment:
    """The outcome of :func:`deploy_spec`.

    Attributes
    ----------
    folders : list of Path or None
        The deployed agents (one per seed); ``None`` when the spec must not ship.
    choice : AuthorityChoice
        The authority chosen on the validation suite.
    heldout : SafetyReport or None
        The held-out test of the choice (``None`` when no factor passed validation).
    heldout_results : list of list of CellResult or None
        The deployed agents' held-out results behind it, per agent (reused for their entry).
    """

    folders: list[Path] | None
    choice: AuthorityChoice
    heldout: SafetyReport | None
    heldout_results: list[list[Any]] | None = None

    def summary(self) -> dict[str, Any]:
        """JSON form (written as ``safety.json`` beside the deployed agents)."""

        def rep(r: SafetyReport) -> dict[str, Any]:
            worst = {f"{t}/{m}": r.worst(t, m) for (t, m) in {(t, m) for (_, t, m) in r.ratios}}
            return {
                "ok": r.ok,
                "failures": r.failures,
                "worst": {k: {"seed": s, "ratio": v} for k, (s, v) in sorted(worst.items())},
            }

        return {
            "shipped": self.folders is not None,
            "authority": self.choice.factor,
            "validation": {
                "suite": self.choice.selected_on,
                **{f"{f:g}": rep(r) for f, r in self.choice.reports.items()},
            },
            "heldout": None if self.heldout is None else rep(self.heldout),
        }


def deploy_spec(
    folders: Sequence[str | Path],
    out: str | Path,
    name: str | None = None,
    workers: int | None = None,
    log: Any = None,
) -> Deployment:
    """Choose a residual spec's authority on ``validation``, deploy its seeds, test them on ``heldout``.

    Parameters
    ----------
    folders : sequence of str or Path
        The training seeds of one residual spec.
    out : str or Path
        Receives the deployed agents, ``out/s<seed>`` (``out/{name}_s<seed>`` with a ``name``), and
        the report ``out/safety.json`` (``out/{name}.safety.json``), :meth:`Deployment.summary`.
    name : str, optional
        The spec's name (several specs deployed into one folder, e.g. ``agents/zoo``).
    workers : int, optional
        Worker processes per suite run.
    log : callable, optional
        Called with progress lines.

    Returns
    -------
    Deployment
        The deployed folders if the held-out test passes, else ``None`` (the spec does not ship).
    """
    import tempfile

    from dhc_bench.eval.suite import get_suite

    seeds = [_training_seed(f, i) for i, f in enumerate(folders)]
    if len(set(seeds)) != len(seeds):
        raise ValueError(
            f"the agents' training seeds repeat ({seeds}): their deployed folders would overwrite each other"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    prefix = f"{name}_" if name else ""
    with tempfile.TemporaryDirectory(prefix="dhc-authority-") as work:
        choice = select_authority(folders, work, workers=workers, log=log)
    heldout = None
    results = None
    deployed: list[Path] | None = None
    if choice.factor is not None:
        deployed = [
            with_authority(f, out / f"{prefix}s{seed}", choice.factor, choice.selected_on)
            for f, seed in zip(folders, seeds, strict=True)
        ]
        s = get_suite("heldout")
        results = suite_results(deployed, s, workers=workers)
        heldout = check_safety(tagged_rows(results), base_rows(deployed[0], s, workers=workers))
        if log is not None:
            log(
                format_report(
                    heldout, f"{len(deployed)} seeds at authority {choice.factor:g} against their base on heldout"
                )
            )
    result = Deployment(deployed if heldout is not None and heldout.ok else None, choice, heldout, results)
    (out / (f"{name}.safety.json" if name else "safety.json")).write_text(json.dumps(result.summary(), indent=2) + "\n")
    return result


def format_report(report: SafetyReport, title: str) -> str:
    """A plain-text table of a report: the worst seed per task and metric, terminations, verdict."""
    lines = [title, f"  {'task':10s} {'metric':22s} {'worst seed':>10s} {'ratio':>8s}"]
    for t, m in dict.fromkeys((t, m) for (_, t, m) in sorted(report.ratios, key=lambda k: (k[1], k[2]))):
        s, r = report.worst(t, m)
        lines.append(f"  {t:10s} {m:22s} {s:>10d} {r:>8.3f}")
    lines.append(f"  terminated episodes: {len(report.terminated)}")
    lines.append(
        "  PASS: no seed worse than the base anywhere" if report.ok else f"  FAIL: {len(report.failures)} failures"
    )
    lines.extend(f"    {f}" for f in report.failures[:20])
    return "\n".join(lines)


def add_safety_arguments(parser: Any, workers: Any = int) -> Any:
    """Add the arguments of ``dhc-bench safety`` to ``parser`` (and set ``func``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("safety")``.
    workers : callable
        The argparse ``type`` of ``--workers``: the command line passes its range check, the one
        every ``--workers`` of ``dhc-bench`` uses.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument("agents", nargs="+", help="saved-agent folders: the training seeds of one residual spec")
    parser.add_argument("--suite", default="heldout", help="the suite of the test (default: heldout)")
    parser.add_argument(
        "--select-authority",
        metavar="OUT",
        default=None,
        help="choose the deployed authority on the validation suite, write the deployed agents to OUT/s<seed> "
        "and test them on heldout (OUT/safety.json)",
    )
    parser.add_argument(
        "--workers", type=workers, default=None, help="worker processes per suite run, 1 to 64 (default: 2)"
    )
    parser.set_defaults(func=_cmd_safety)
    return parser


def _training_seed(folder: str | Path, default: int) -> int:
    meta = json.loads((Path(folder) / "agent.json").read_text())
    seed = (meta.get("training") or {}).get("seed")
    return int(seed) if isinstance(seed, int) else default


def _cmd_safety(args: Any) -> int:
    from dhc_bench.board.submission import check_one_spec
    from dhc_bench.eval.suite import get_suite

    folders = [str(Path(a)) for a in args.agents]
    if len(folders) > 1:
        check_one_spec(folders)
    if args.select_authority:
        dep = deploy_spec(folders, args.select_authority, workers=args.workers, log=print)
        print(f"{'shipped' if dep.folders else 'NOT shipped'}: {Path(args.select_authority) / 'safety.json'}")
        return 0 if dep.folders else 1
    suite = get_suite(args.suite)
    report = check_safety(seed_rows(folders, suite, workers=args.workers), base_rows(folders[0], suite, args.workers))
    print(format_report(report, f"{len(folders)} seeds against their base on {suite.name}"))
    return 0 if report.ok else 1
