"""``make demo``: the benchmark's main job, end to end, in about a minute.

1. the paper's reproduction (Figures 4-7 and the validation table, :mod:`dhc_bench.reports.reproduce`);
2. a plot of every registered task under both baselines and a shipped residual agent, the
   randomized tracking task included;
3. the leaderboard of the shipped entries, rendered (Markdown and HTML with plots) into ``out``
   (the repository's own ``leaderboard/`` is left as it is; its entries and ``SUBMITTING.md`` are
   copied, and the pages link only to what is in the copy);
4. the headline figures of those entries and, for the shipped agent folders that hold an
   ``evaluations.csv``, their learning curves (:mod:`dhc_bench.reports.headline`) into ``out/headline``.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from pathlib import Path

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.pid import PIDController
from dhc_bench.agents.registry import ZOO_DIR, make_agent
from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import score_entries
from dhc_bench.eval.progress import note
from dhc_bench.eval.rollout import rollout
from dhc_bench.reports.figures import pyplot
from dhc_bench.reports.headline import write_headline
from dhc_bench.reports.leaderboard import render
from dhc_bench.reports.reproduce import reproduce

__all__ = ["COPIED_FILES", "copy_board", "plot_tasks", "run_demo"]


#: A shipped residual agent drawn beside the baselines (if present): the v0 zoo's on the v0 IDs,
#: the v1 agent (trained on v1, deployed at its chosen authority) on the v1 IDs.
RESIDUAL_AGENT = ZOO_DIR / "ppo_pid_s0"
RESIDUAL_AGENT_V1 = ZOO_DIR / "ppo-residual-pid-v1_s0"


def _residual_for(env_id: str) -> Path:
    """The shipped residual agent drawn on ``env_id``."""
    return RESIDUAL_AGENT_V1 if env_id.endswith("-v1") else RESIDUAL_AGENT


def plot_tasks(out: Path, seed: int = 0) -> Path:
    """One panel per registered ID: reference, PID-B, adaptive and a residual agent.

    Parameters
    ----------
    out : Path
        Output folder.
    seed : int
        Reset seed of every episode [-].

    Returns
    -------
    Path
        The PNG, ``out / "tasks.png"`` (positions in um over t in s).
    """
    plt = pyplot()
    ids = list(dhc_env.ENV_IDS)
    fig, axes = plt.subplots(len(ids), 1, figsize=(8, 2.4 * len(ids)), sharex=True)
    agents = [
        ("PID-B", lambda env: PIDController(env), "C0"),
        ("adaptive", lambda env: AdaptiveController(env), "C3"),
    ]
    for ax, env_id in zip(axes, ids, strict=True):
        residual = _residual_for(env_id)
        r_v1 = residual == RESIDUAL_AGENT_V1
        drawn = list(agents)
        if (residual / "agent.json").is_file():
            label = f"PPO residual on PID-B ({residual.name})"  # the v0 and the v1 agent are two agents
            drawn.append((label, lambda env, r=residual: make_agent(str(r), env), "C2" if r_v1 else "C4"))
        for label, factory, style in drawn:
            ep = rollout(factory, env_id, seed=seed)
            t = ep.column("t")
            if label == "PID-B":
                ax.plot(t, ep.column("x_ref") * 1e6, "k--", lw=1, label="reference")
            ax.plot(t, ep.column("x") * 1e6, style, lw=1, label=label)
        ax.set_title(f"{env_id} (seed {seed})", fontsize=9)
        ax.set_ylabel("x [um]")
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    path = out / "tasks.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


#: The shipped leaderboard.
LEADERBOARD = Path(__file__).resolve().parent.parent / "leaderboard"
#: Files of the leaderboard folder copied beside its ``entries/`` (the pages link to them).
COPIED_FILES = ("SUBMITTING.md",)


def copy_board(leaderboard: str | Path, board: str | Path) -> Path:
    """Copy a leaderboard's ``entries/`` and :data:`COPIED_FILES` into ``board`` (replacing its entries).

    The saved-agent folders the entries name are not copied: the pages rendered there name them
    without a link (:func:`dhc_bench.board.render.render_html` links only to what exists).

    Parameters
    ----------
    leaderboard : str or Path
        The source leaderboard folder (with ``entries/``).
    board : str or Path
        The copy (created).

    Returns
    -------
    Path
        ``board``.
    """
    src, board = Path(leaderboard), Path(board)
    shutil.rmtree(board / "entries", ignore_errors=True)
    shutil.copytree(src / "entries", board / "entries")
    for name in COPIED_FILES:  # what the pages link to
        if (src / name).is_file():
            shutil.copyfile(src / name, board / name)
    return board


def run_demo(
    out: str | Path = "results",
    leaderboard: str | Path = LEADERBOARD,
    curve_folders: Sequence[str | Path] | None = None,
) -> None:
    """Run the demo and write everything under ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder: ``reproduce/``, ``tasks.png``, ``leaderboard/`` and ``headline/``.
    leaderboard : str or Path
        The leaderboard whose ``entries/`` are copied and rendered into ``out``.
    curve_folders : sequence of str or Path, optional
        Training folders with an ``evaluations.csv`` for the learning curves (default: the shipped
        agent folders, ``agents/zoo/*/``, that hold one).
    """
    out = Path(out)
    t_start = time.perf_counter()
    board = out / "leaderboard"
    copied = (Path(leaderboard) / "entries").is_dir()

    def step(k: int, what: str) -> None:
        note(f"demo step {k}/4: {what} ({time.perf_counter() - t_start:.0f} s so far)")

    step(1, f"the paper's reproduction into {out / 'reproduce'}")
    reproduce(out / "reproduce")
    step(2, f"the task overview, {len(dhc_env.ENV_IDS)} registered IDs")
    path = plot_tasks(out)
    print(f"task overview written to {path}")
    step(3, f"the leaderboard of {leaderboard}/entries" if copied else f"no leaderboard: no {leaderboard}/entries")
    if copied:
        copy_board(leaderboard, board)
        readme, errors = render(board)
        for err in errors:
            print(f"rejected leaderboard entry: {err}")
        print(readme.read_text())
        print(f"leaderboard rendered to {readme} and {board / 'index.html'}")
    step(4, "the headline figures")
    t0 = time.perf_counter()
    scored = score_entries(load_entries(board)[0], progress=False)[0] if copied else []  # the render's, memoized
    if curve_folders is None:
        curve_folders = sorted(p for p in ZOO_DIR.glob("*") if (p / "evaluations.csv").is_file())
        if not curve_folders:
            print(f"no learning curves: no shipped agent folder ({ZOO_DIR}/*/) holds an evaluations.csv")
    head = write_headline(scored, out / "headline", curve_folders)
    for p in head["paths"]:
        print(f"headline figure written to {p}")
    print(f"headline figures took {time.perf_counter() - t0:.1f} s")
    note(f"demo: done in {time.perf_counter() - t_start:.0f} s")
