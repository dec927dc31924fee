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

That zero-tolerance comparison is **rule v1**, kept for the reports made with it. The default of
:func:`select_authority`, :func:`deploy_spec` and ``dhc-bench safety`` is **rule v2**
(:func:`dhc_bench.train.noninferiority.check_noninferiority`): non-inferiority per metric within
the measured paired null, a one-sided bound on the mean log ratio, and hard limits (no
termination, no cell above 1.5x the base); :func:`deploy_spec` then also runs the
``generalization`` suite (references outside the training distribution) under the same rule, and
ships a spec only if ``heldout`` and ``generalization`` both pass.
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
from dhc_bench.train.noninferiority import NoninferiorityReport, check_noninferiority, format_v2, worst_seed

__all__ = [
    "AUTHORITY_FACTORS",
    "RULES",
    "AuthorityChoice",
    "Deployment",
    "SafetyReport",
    "add_safety_arguments",
    "base_rows",
    "check_rule",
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
#: The safety rules: ``"v1"`` (:func:`check_safety`, zero tolerance) and ``"v2"`` (the default,
#: :func:`dhc_bench.train.noninferiority.check_noninferiority`).
RULES: tuple[str, ...] = ("v1", "v2")


def check_rule(
    rule: str, rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]]
) -> SafetyReport | NoninferiorityReport:
    """Check ``rows`` against ``base_rows`` by safety rule ``rule`` (``"v1"`` or ``"v2"``).

    Parameters
    ----------
    rule : str
        ``"v1"`` (:func:`check_safety`) or ``"v2"`` (:func:`~dhc_bench.train.noninferiority.check_noninferiority`
        with the committed paired-null table).
    rows : sequence of mapping
        The agent's rows, tagged with ``agent_index``.
    base_rows : sequence of mapping
        The base's rows on the same cells.

    Returns
    -------
    SafetyReport or NoninferiorityReport
        A :class:`SafetyReport` for v1, a :class:`~dhc_bench.train.noninferiority.NoninferiorityReport` for v2.
    """
    if rule == "v1":
        return check_safety(rows, base_rows)
    if rule == "v2":
        return check_noninferiority(rows, base_rows)
    raise ValueError(f"rule must be one of {list(RULES)}, got {rule!r}")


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
        """The worst seed and its ratio on ``task`` by ``metric``: :func:`~.noninferiority.worst_seed`.

        Parameters
        ----------
        task, metric : str
            The task (e.g. ``"step"``) and metric (``"iae"`` or the task's friction metric).
        """
        return worst_seed(self.ratios, task, metric)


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
    """Every agent's :class:`~dhc_bench.eval.suite.CellResult` list on ``suite``, in ``folders`` order.

    Parameters
    ----------
    folders : sequence of str or pathlib.Path
        Agent folders (one per training seed), each run as the agent spec ``str(folder)``.
    suite : Suite or str
        The suite run (a :class:`~dhc_bench.eval.suite.Suite` or a name of
        :data:`~dhc_bench.eval.suite.SUITES`).
    workers : int, optional
        Worker processes of :func:`~dhc_bench.eval.suite.run_suite` (its default when None).

    Returns
    -------
    list of list of CellResult
        One list per folder, in ``folders`` order, each in the suite's cell order.
    """
    from dhc_bench.eval.suite import run_suite

    return [run_suite(str(f), suite, workers=workers, progress=False) for f in folders]


def tagged_rows(results: Sequence[Sequence[Any]]) -> list[dict[str, Any]]:
    """Result rows of several agents, each tagged with ``agent_index`` (the agent's place in ``results``).

    Parameters
    ----------
    results : sequence of sequence of CellResult
        One result list per agent, as :func:`suite_results` gives.

    Returns
    -------
    list of dict
        Every result's :meth:`~dhc_bench.eval.suite.CellResult.to_dict` with ``agent_index`` (0 for the
        first agent) added, agent by agent.
    """
    return [{**r.to_dict(), "agent_index": i} for i, res in enumerate(results) for r in res]


def seed_rows(folders: Sequence[str | Path], suite: Any, workers: int | None = None) -> list[dict[str, Any]]:
    """Every agent's rows on ``suite``, each tagged with ``agent_index`` (its place in ``folders``).

    Parameters
    ----------
    folders : sequence of str or pathlib.Path
        Agent folders (one per training seed), as for :func:`suite_results`.
    suite : Suite or str
        The suite run (a :class:`~dhc_bench.eval.suite.Suite` or a name of
        :data:`~dhc_bench.eval.suite.SUITES`).
    workers : int, optional
        Worker processes of :func:`~dhc_bench.eval.suite.run_suite` (its default when None).

    Returns
    -------
    list of dict
        The rows of :func:`tagged_rows` over :func:`suite_results`.
    """
    return tagged_rows(suite_results(folders, suite, workers))


def base_rows(folder: str | Path, suite: Any, workers: int | None = None) -> list[dict[str, Any]]:
    """The rows of a residual agent's base on ``suite`` (:func:`dhc_bench.agents.registry.base_spec`).

    Parameters
    ----------
    folder : str or pathlib.Path
        A residual agent folder; its ``agent.json`` names the residual (``"residual"``) whose base is run.
    suite : Suite or str
        The suite run (a :class:`~dhc_bench.eval.suite.Suite` or a name of
        :data:`~dhc_bench.eval.suite.SUITES`).
    workers : int, optional
        Worker processes of :func:`~dhc_bench.eval.suite.run_suite` (its default when None).

    Returns
    -------
    list of dict
        The base's result rows (:meth:`~dhc_bench.eval.suite.CellResult.to_dict`), in the suite's cell
        order, without ``agent_index``.

    Raises
    ------
    OSError
        If the folder has no readable ``agent.json``.
    KeyError
        If ``agent.json`` has no ``"residual"`` entry.
    """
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
    reports: dict[float, SafetyReport | NoninferiorityReport]
    selected_on: dict[str, str]


def select_authority(
    folders: Sequence[str | Path],
    work: str | Path,
    suite: str = "validation",
    factors: Sequence[float] = AUTHORITY_FACTORS,
    workers: int | None = None,
    log: Any = None,
    rule: str = "v2",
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
        Factors tried, largest first; the first that passes the rule (:func:`check_rule`) is taken.
    workers : int, optional
        Worker processes per suite run.
    log : callable, optional
        Called with one line per factor tried.
    rule : str
        ``"v2"`` (default) or ``"v1"`` (:data:`RULES`).

    Returns
    -------
    AuthorityChoice
    """
    from dhc_bench.eval.suite import get_suite

    if suite == "heldout":
        raise ValueError("suite must not be 'heldout': the held-out suite tests the choice, it does not make it")
    if rule not in RULES:
        raise ValueError(f"rule must be one of {list(RULES)}, got {rule!r}")
    s = get_suite(suite)
    selected_on = {"suite": s.name, "hash": s.hash}
    base = base_rows(folders[0], s, workers=workers)
    reports: dict[float, SafetyReport | NoninferiorityReport] = {}
    for f in sorted(factors, reverse=True):
        cand = [
            with_authority(d, Path(work) / f"authority_{f:g}" / str(i), f, selected_on) for i, d in enumerate(folders)
        ]
        rep = check_rule(rule, seed_rows(cand, s, workers=workers), base)
        reports[f] = rep
        if log is not None:
            log(
                f"authority {f:g}: {'passes' if rep.ok else 'fails'} rule {rule} on {s.name} "
                f"({len(rep.failures)} failures)"
            )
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
    generalization : SafetyReport or None
        Rule v2 only: the ``generalization`` suite's test of the choice (``None`` otherwise).
    rule : str
        The safety rule (:data:`RULES`).
    """

    folders: list[Path] | None
    choice: AuthorityChoice
    heldout: SafetyReport | NoninferiorityReport | None
    heldout_results: list[list[Any]] | None = None
    generalization: SafetyReport | NoninferiorityReport | None = None
    rule: str = "v1"

    @property
    def failures(self) -> list[str]:
        """Why the spec does not ship (empty when it does): the tests' failures, or no factor passing."""
        if self.heldout is None:
            return [] if self.folders is not None else [f"no authority passes validation (rule {self.rule})"]
        out = list(self.heldout.failures)
        if self.generalization is not None:
            out += [f"generalization: {f}" for f in self.generalization.failures]
        return out

    def summary(self) -> dict[str, Any]:
        """JSON form (written as ``safety.json`` beside the deployed agents)."""

        def rep(r: SafetyReport | NoninferiorityReport) -> dict[str, Any]:
            if isinstance(r, NoninferiorityReport):
                return r.to_dict()
            worst = {f"{t}/{m}": r.worst(t, m) for (t, m) in {(t, m) for (_, t, m) in r.ratios}}
            return {
                "ok": r.ok,
                "failures": r.failures,
                "worst": {k: {"seed": s, "ratio": v} for k, (s, v) in sorted(worst.items())},
            }

        out = {
            "shipped": self.folders is not None,
            "rule": self.rule,
            "authority": self.choice.factor,
            "validation": {
                "suite": self.choice.selected_on,
                **{f"{f:g}": rep(r) for f, r in self.choice.reports.items()},
            },
            "heldout": None if self.heldout is None else rep(self.heldout),
        }
        if self.rule != "v1":  # a v1 report keeps its form
            from dhc_bench.eval.suite import get_suite

            g = get_suite("generalization")
            out["generalization"] = (
                None
                if self.generalization is None
                else {"suite": {"suite": g.name, "hash": g.hash}, **rep(self.generalization)}
            )
        else:
            del out["rule"]
        return out


def deploy_spec(
    folders: Sequence[str | Path],
    out: str | Path,
    name: str | None = None,
    workers: int | None = None,
    log: Any = None,
    rule: str = "v2",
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
    rule : str
        ``"v2"`` (default): the authority chosen by rule v2 on ``validation``, then ``heldout`` and
        ``generalization`` run once each, both under rule v2; ``"v1"``: ``heldout`` by rule v1.

    Returns
    -------
    Deployment
        The deployed folders if the tests pass, else ``None`` (the spec does not ship).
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
        choice = select_authority(folders, work, workers=workers, log=log, rule=rule)
    heldout = None
    general = None
    results = None
    deployed: list[Path] | None = None
    if choice.factor is not None:
        deployed = [
            with_authority(f, out / f"{prefix}s{seed}", choice.factor, choice.selected_on)
            for f, seed in zip(folders, seeds, strict=True)
        ]
        s = get_suite("heldout")
        results = suite_results(deployed, s, workers=workers)
        heldout = check_rule(rule, tagged_rows(results), base_rows(deployed[0], s, workers=workers))
        if log is not None:
            log(_format(heldout, f"{len(deployed)} seeds at authority {choice.factor:g} against their base on heldout"))
        if rule == "v2":
            g = get_suite("generalization")
            general = check_rule(rule, seed_rows(deployed, g, workers=workers), base_rows(deployed[0], g, workers))
            if log is not None:
                log(_format(general, f"{len(deployed)} seeds at authority {choice.factor:g} on generalization"))
    passed = heldout is not None and heldout.ok and (general is None or general.ok)
    result = Deployment(deployed if passed else None, choice, heldout, results, general, rule)
    (out / (f"{name}.safety.json" if name else "safety.json")).write_text(json.dumps(result.summary(), indent=2) + "\n")
    return result


def _format(report: SafetyReport | NoninferiorityReport, title: str) -> str:
    return format_v2(report, title) if isinstance(report, NoninferiorityReport) else format_report(report, title)


def format_report(report: SafetyReport, title: str) -> str:
    """A plain-text table of a report: the worst seed per task and metric, terminations, verdict.

    Parameters
    ----------
    report : SafetyReport
        A rule v1 report (:func:`check_safety`).
    title : str
        First line of the table.

    Returns
    -------
    str
        The lines (no trailing newline): the title, one row per task and metric (worst seed and its
        ratio [-]), the number of terminated episodes, the verdict and up to 20 failures.
    """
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
    parser.add_argument(
        "--rule",
        choices=RULES,
        default="v2",
        help="v2 (default: non-inferiority within the measured null, hard limits, and the generalization suite "
        "after heldout) or v1 (every seed no worse, zero tolerance)",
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
        dep = deploy_spec(folders, args.select_authority, workers=args.workers, log=print, rule=args.rule)
        print(f"{'shipped' if dep.folders else 'NOT shipped'}: {Path(args.select_authority) / 'safety.json'}")
        return 0 if dep.folders else 1
    suite = get_suite(args.suite)
    rows = seed_rows(folders, suite, workers=args.workers)
    report = check_rule(args.rule, rows, base_rows(folders[0], suite, args.workers))
    print(_format(report, f"{len(folders)} seeds against their base on {suite.name} (rule {args.rule})"))
    return 0 if report.ok else 1
