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
from dhc_bench.board.render import ScoredEntry, one_line, render_html, render_markdown, score_entries
from dhc_bench.board.submission import resolve_spec
from dhc_bench.eval.progress import note
from dhc_bench.eval.rollout import rollout
from dhc_bench.reports.figures import pyplot
from dhc_env import ENV_IDS, PAPER_IDS

__all__ = ["MAX_PLOTTED", "plot_label", "plot_tasks", "render"]

#: Most entries drawn in the trajectory plots (the first ones in board order).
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


def plot_tasks(entries: Sequence[ScoredEntry], out: Path) -> list[Path]:
    """Per-task tracking-error plots of the entries' first agents (drift none, seed 0).

    Parameters
    ----------
    entries : sequence of ScoredEntry
        The entries to draw, in board order (at most :data:`MAX_PLOTTED`); an agent that cannot be
        built or run here is named in the legend and skipped.
    out : Path
        Folder of the plots (created).

    Returns
    -------
    list of Path
        One PNG per paper task, ``out / "<task>.png"``, error in [um] over t [s].
    """
    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with plt.rc_context({"text.usetex": False}):
        for env_id in PAPER_IDS:
            fig, ax = plt.subplots(figsize=(8, 3.2))
            for i, s in enumerate(entries[:MAX_PLOTTED]):
                spec = resolve_spec(s.entry["agents"][0], s.path.parent.parent)
                name = plot_label(s.entry["name"])
                try:
                    ep = rollout(functools.partial(_build, spec), env_id, seed=0)
                except Exception as exc:  # an agent that cannot be built or run here is skipped, named
                    ax.plot([], [], label=f"{name} (not run: {plot_label(exc, 80)})")
                    continue
                t = ep.column("t")
                err = (ep.column("x_ref") - ep.column("x")) * 1e6
                ax.plot(t, err, lw=1, color=f"C{i % 10}", label=name)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("error x_ref - x [um]")
            ax.set_title(f"{env_id}, drift none, seed 0", fontsize=9)
            ax.legend(fontsize=7, loc="upper right")
            fig.tight_layout()
            p = out / f"{ENV_IDS[env_id]}.png"
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110)
            write_bytes_atomic(p, buf.getvalue())  # a killed render never leaves a torn plot
            plt.close(fig)
            paths.append(p)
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

    Parameters
    ----------
    root : str or Path
        The leaderboard folder (its ``entries/`` are read).
    plots : bool
        Run the scored entries' first agents on the paper tasks and draw them into ``root/plots``.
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
    readme = root / "README.md"
    write_text_atomic(readme, render_markdown(entries, errors, scored, attributions=attr))  # every page whole
    if plots and scored:
        note(f"leaderboard: plotting the first {min(len(scored), MAX_PLOTTED)} entries on {len(PAPER_IDS)} tasks")
    plot_paths = plot_tasks(scored, root / "plots") if plots and scored else []
    html = render_html(entries, errors, plot_paths, root, scored, repo_url=repo_url, attributions=attr)
    write_text_atomic(root / "index.html", html)
    return readme, errors
