"""The leaderboard pages: ``README.md``, and ``index.html`` with a trajectory plot of the entries per task."""

from __future__ import annotations

import functools
import io
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dhc_bench.agents.registry import make_agent
from dhc_bench.board.attribution import board_attributions
from dhc_bench.board.entries import EntryError, load_entries, write_bytes_atomic, write_text_atomic
from dhc_bench.board.render import ScoredEntry, one_line, render_html, render_markdown, score_entries, suite_order
from dhc_bench.board.sensitivity import board_sensitivity
from dhc_bench.board.submission import resolve_spec
from dhc_bench.board.verdicts import unshipped_verdicts
from dhc_bench.eval.progress import note
from dhc_bench.eval.rollout import rollout
from dhc_bench.reports.figures import pyplot
from dhc_env import ENV_IDS
from dhc_env.tasks import board_tasks

__all__ = ["MAX_PLOTTED", "agent_colours", "plot_groups", "plot_label", "plot_tasks", "render"]

#: Most agents drawn in one trajectory plot (the first ones in board order, each agent once).
MAX_PLOTTED = 12


def _build(spec: str, env: Any) -> Any:
    """The agent of ``spec`` for ``env`` (a picklable factory for :func:`rollout`)."""
    return make_agent(spec, env)


def plot_label(text: Any, limit: int = 60) -> str:
    """Free text made literal for a matplotlib label: one line, ``$`` escaped (no mathtext), no leading ``_``.

    Parameters
    ----------
    text : Any
        A name or message.
    limit : int
        Longest label [characters].

    Returns
    -------
    str
        The label.
    """
    s = one_line(text, limit).replace("\\", "/")
    s = re.sub(r"\$", r"\\$", s)
    return ("\u200b" + s) if s.startswith("_") else s


def _plant_ids(entry: Mapping[str, Any]) -> list[str]:
    """The env IDs of the board tasks among ``entry``'s cells (the plant its suite runs), in task order."""
    order = {t: i for i, t in enumerate(board_tasks())}
    ids = {str(r.get("env_id")) for r in entry["results"]}
    return sorted((i for i in ids if ENV_IDS.get(i) in order), key=lambda i: (order[ENV_IDS[i]], i))


def plot_groups(entries: Sequence[ScoredEntry]) -> dict[str, list[tuple[str, str, ScoredEntry]]]:
    """What :func:`plot_tasks` draws: per env ID, each agent once, on the plant its entries' suites run.

    Parameters
    ----------
    entries : sequence of ScoredEntry
        The scored entries, in board order (:func:`~dhc_bench.board.render.score_entries`: the
        headline suite first).

    Returns
    -------
    dict
        ``{env_id: [(agent key, legend name, first entry of that agent), ...]}``: the env IDs of the
        board tasks of the entries' suites (v1 IDs for the v1 suites, v0 for ``paper``), in the order
        they first appear; per ID the distinct first agents (key: the spec as stored) of the entries
        whose suite runs it, in board order, at most :data:`MAX_PLOTTED`. An agent keeps one legend
        name everywhere: its first entry's name (with the spec added if another agent has that name).
    """
    names: dict[str, str] = {}
    for s in entries:
        names.setdefault(str(s.entry["agents"][0]), plot_label(s.entry["name"]))
    taken: dict[str, int] = {}
    for n in names.values():
        taken[n] = taken.get(n, 0) + 1
    names = {k: (n if taken[n] == 1 else plot_label(f"{n} ({k})", 90)) for k, n in names.items()}
    groups: dict[str, list[tuple[str, str, ScoredEntry]]] = {}
    for s in entries:
        key = str(s.entry["agents"][0])
        for env_id in _plant_ids(s.entry):
            group = groups.setdefault(env_id, [])
            if len(group) < MAX_PLOTTED and all(k != key for k, _, _ in group):
                group.append((key, names[key], s))
    return groups


def agent_colours(keys: Sequence[str]) -> dict[str, tuple[Any, str]]:
    """One distinct ``(colour, line style)`` per agent key: 20 colours (tab20, dark shades first), then dashed.

    Parameters
    ----------
    keys : sequence of str
        The agents, each once.

    Returns
    -------
    dict
        ``{key: (RGBA colour, line style)}``; no two keys share both.
    """
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    palette = [cmap(i) for i in (*range(0, 20, 2), *range(1, 20, 2))]
    styles = ("-", "--", ":", "-.")
    return {k: (palette[i % 20], styles[(i // 20) % 4]) for i, k in enumerate(dict.fromkeys(keys))}


def plot_tasks(entries: Sequence[ScoredEntry], out: Path) -> list[Path]:
    """Tracking-error plots of the entries' first agents, each on the plant its suite runs (drift none, seed 0).

    Parameters
    ----------
    entries : sequence of ScoredEntry
        The entries, in board order (:func:`plot_groups` picks at most :data:`MAX_PLOTTED` agents
        per plot); an agent that cannot be built or run here is named in the legend and skipped.
    out : Path
        Folder of the plots (created; PNGs in it that this render did not write are removed).

    Returns
    -------
    list of Path
        One PNG per env ID of the board tasks of the entries' suites, ``out / "<env_id>.png"``,
        error in [um] over t [s]. Every agent has one colour and one legend name in all of them.
    """
    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    groups = plot_groups(entries)
    colours = agent_colours([k for g in groups.values() for k, _, _ in g])
    paths = []
    with plt.rc_context({"text.usetex": False}):
        for env_id, group in groups.items():
            suites = suite_order(s.entry["suite"]["name"] for _, _, s in group)
            fig, ax = plt.subplots(figsize=(8, 3.4))
            for key, name, s in group:
                colour, ls = colours[key]
                spec = resolve_spec(key, s.path.parent.parent)
                try:
                    ep = rollout(functools.partial(_build, spec), env_id, seed=0)
                except Exception as exc:  # an agent that cannot be built or run here is skipped, named
                    ax.plot([], [], color=colour, ls=ls, label=f"{name} (not run: {plot_label(exc, 80)})")
                    continue
                err = (ep.column("x_ref") - ep.column("x")) * 1e6
                ax.plot(ep.column("t"), err, lw=1, color=colour, ls=ls, label=name)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("error x_ref - x [um]")
            title = f"{env_id}, drift none, seed 0: agents of suite {', '.join(suites)}"
            ax.set_title(plot_label(title, 120), fontsize=9)
            ax.legend(fontsize=7, loc="upper right", ncol=2 if len(group) > 6 else 1)
            fig.tight_layout()
            p = out / f"{env_id}.png"
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110)
            write_bytes_atomic(p, buf.getvalue())  # a killed render never leaves a torn plot
            plt.close(fig)
            paths.append(p)
    for old in out.glob("*.png"):  # plots of an earlier layout (step.png, ...) or of a plant no longer drawn
        if old not in paths:
            old.unlink(missing_ok=True)
    return paths


def render(
    root: str | Path = "leaderboard",
    plots: bool = True,
    references: Callable[[str], Mapping[str, Sequence[Mapping[str, Any]]]] | None = None,
    repo_url: str | None = None,
    attribution: str = "none",
) -> tuple[Path, list[EntryError]]:
    """Render ``README.md`` and ``index.html`` (with plots unless ``plots`` is false) of a leaderboard folder.

    Every score is recomputed from the entries' per-cell metrics against reference runs
    (:func:`~dhc_bench.board.render.score_entries`); a bad file is reported and never stops the render.
    Both pages mark the ranked entries whose order flips under a variant of the scale and list the
    flipping pairs per suite (:func:`~dhc_bench.board.sensitivity.board_sensitivity`, the numbers
    of ``dhc-bench leaderboard sensitivity``, from the stored metrics: no episode). The learned
    specs trained but not shipped are listed with their safety reports' failures, read from the
    agent zoo beside the board (``root/../agents/zoo``, :func:`~dhc_bench.board.verdicts.unshipped_verdicts`).

    Parameters
    ----------
    root : str or Path
        The leaderboard folder (its ``entries/`` are read).
    plots : bool
        Run the scored entries' first agents, each on its suite's plant (:func:`plot_tasks`), and draw
        them into ``root/plots``.
    references : callable, optional
        ``references(suite_name) -> rows`` of PID-B and adaptive (default: run and cached,
        :func:`~dhc_bench.board.submission.trusted_references`).
    repo_url : str, optional
        Web address of the repository, for links to commits and agent files.
    attribution : str
        The friction and sensing attribution section
        (:func:`~dhc_bench.board.attribution.board_attributions`): ``"none"`` (default, so that a
        render costs no episodes) reads the cached diagnostic rows only; ``"registered"`` runs the
        diagnostic suites of registered specs (cached) and reads saved agents' from the cache;
        ``"all"`` runs every entry's; ``"off"`` leaves the section out.

    Returns
    -------
    tuple of (Path, list of EntryError)
        The README's path and the errors found (also listed on the pages).
    """
    root = Path(root)
    entries, errors = load_entries(root)
    scored, more = score_entries(entries, references)
    errors = errors + more
    attr = None if attribution == "off" else board_attributions(scored, references, run=attribution)
    sens = board_sensitivity(scored, references, log=note)
    verdicts = unshipped_verdicts(root.resolve().parent / "agents" / "zoo")
    readme = root / "README.md"
    md = render_markdown(
        entries, errors, scored, attributions=attr, repo_url=repo_url, root=root, sensitivity=sens, verdicts=verdicts
    )
    write_text_atomic(readme, md)  # every page whole
    if plots and scored:
        groups = plot_groups(scored)
        n_runs = sum(map(len, groups.values()))
        note(f"leaderboard: plotting {n_runs} episodes: each agent on its suite's plant, {len(groups)} env IDs")
    plot_paths = plot_tasks(scored, root / "plots") if plots and scored else []
    html = render_html(
        entries,
        errors,
        plot_paths,
        root,
        scored,
        repo_url=repo_url,
        attributions=attr,
        sensitivity=sens,
        verdicts=verdicts,
    )
    write_text_atomic(root / "index.html", html)
    return readme, errors
