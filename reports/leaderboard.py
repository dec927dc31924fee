"""The leaderboard pages: ``README.md``, and ``index.html`` with a trajectory plot of every entry per task."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dhc_bench.agents.registry import make_agent
from dhc_bench.eval.entries import EntryError, LoadedEntry, load_entries
from dhc_bench.eval.render import ranked, render_html, render_markdown
from dhc_bench.eval.rollout import rollout
from dhc_bench.reports.figures import pyplot
from dhc_env import ENV_IDS, PAPER_IDS

__all__ = ["plot_tasks", "render"]


def plot_tasks(entries: Sequence[LoadedEntry], out: Path) -> list[Path]:
    """Per-task tracking-error plots of the entries' first agents (drift none, seed 0).

    Parameters
    ----------
    entries : sequence of LoadedEntry
        The entries to draw, in ranking order; an agent that cannot be built here is named in
        the legend and skipped.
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
    for env_id in PAPER_IDS:
        fig, ax = plt.subplots(figsize=(8, 3.2))
        for i, le in enumerate(ranked(entries)):
            spec = le.entry["agents"][0]
            try:
                ep = rollout(lambda env, s=spec: make_agent(s, env), env_id, seed=0)
            except (ValueError, OSError) as exc:  # an agent that cannot be built here is skipped, named
                ax.plot([], [], label=f"{le.entry['name']} (not run: {exc})")
                continue
            t = ep.column("t")
            ax.plot(t, (ep.column("x_ref") - ep.column("x")) * 1e6, lw=1, color=f"C{i % 10}", label=le.entry["name"])
        ax.set_xlabel("t [s]")
        ax.set_ylabel("error x_ref - x [um]")
        ax.set_title(f"{env_id}, drift none, seed 0", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        p = out / f"{ENV_IDS[env_id]}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def render(root: str | Path = "leaderboard", plots: bool = True) -> tuple[Path, list[EntryError]]:
    """Render ``README.md`` and ``index.html`` (with plots unless ``plots`` is false) of a leaderboard folder.

    Parameters
    ----------
    root : str or Path
        The leaderboard folder (its ``entries/`` are read).
    plots : bool
        Run every current entry's first agent on the paper tasks and draw it into ``root/plots``.

    Returns
    -------
    tuple of (Path, list of EntryError)
        The README's path and the validation errors found (also listed in the README).
    """
    root = Path(root)
    entries, errors = load_entries(root)
    readme = root / "README.md"
    readme.write_text(render_markdown(entries, errors))
    plot_paths = plot_tasks([e for e in entries if not e.stale], root / "plots") if plots and entries else []
    (root / "index.html").write_text(render_html(entries, errors, plot_paths, root))
    return readme, errors
