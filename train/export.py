"""``dhc-bench export``: turn a user's own Stable-Baselines3 model into an agent folder the benchmark scores.

The model's ``.zip`` is loaded with SB3's ``load``, which **unpickles** it: it can run arbitrary
code, so export only models you trust (your own). The agent folder written
(``agent.json`` + ``policy.safetensors``, :func:`dhc_bench.agents.loading.export_agent`) holds the
actor's weights only and loads without unpickling; it is what ``dhc-bench evaluate`` and the
leaderboard take.

The model acts on the 8 observations of a DHC env (9 with ``--include-base-action``). With
``--base none`` (a plain agent) its action is applied with full authority (``--scale`` 1 unless
given): exactly as it acted on the env it was trained on. With a base (``pid``, ``adaptive``) it
is a residual ``clip(a_base + scale a, -1, 1)``, the scale defaulting to the base's
(:data:`dhc_bench.agents.residual.DEFAULT_SCALES`).
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

__all__ = ["add_export_arguments", "export_model"]


def export_model(
    model_path: str | Path,
    algo: str,
    base: str,
    out: str | Path,
    scale: float | None = None,
    decision_period: int = 1,
    include_base_action: bool = False,
    overwrite: bool = False,
) -> Path:
    """Export an SB3 model file to an agent folder.

    Parameters
    ----------
    model_path : str or Path
        The model's ``.zip`` (unpickled by SB3: trusted files only).
    algo : {"ppo", "sac", "td3"}
        Its algorithm.
    base : {"pid", "adaptive", "none"}
        The base it acts on (``"none"``: a plain agent).
    out : str or Path
        The agent folder to write (must not exist, or be empty, unless ``overwrite``).
    scale : float, optional
        Residual scale in (0, 1] [env action units]; default full authority (1) for ``"none"``,
        the base's default otherwise.
    decision_period : int
        Env steps per decision of the model.
    include_base_action : bool
        Whether the model observes the base action (a 9th entry, ``a_base / scale``).
    overwrite : bool
        Replace the files of an existing agent folder.

    Returns
    -------
    Path
        The folder, loaded back once (:func:`dhc_bench.agents.loading.load_agent`) to check it.
    """
    from dhc_bench.agents.names import ALGOS
    from dhc_bench.agents.residual import ResidualSpec

    src = Path(model_path)
    if not src.is_file():
        raise FileNotFoundError(f"no such model file: {src}")
    if algo not in ALGOS:
        raise ValueError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
    given = {} if scale is None else {"scale": scale}
    spec = ResidualSpec(base, decision_period=decision_period, include_base_action=include_base_action, **given)
    dest = Path(out)
    if dest.exists() and (not dest.is_dir() or (any(dest.iterdir()) and not overwrite)):
        raise FileExistsError(f"--out {dest} exists and is not an empty folder; pass --overwrite to replace its agent")

    import torch
    from stable_baselines3 import PPO, SAC, TD3

    from dhc_bench.agents.loading import export_agent, load_agent

    torch.set_num_threads(1)
    try:
        model = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo].load(src, device="cpu")
    except (ValueError, KeyError, RuntimeError, OSError, EOFError) as exc:
        raise ValueError(f"{src}: not a loadable {algo.upper()} model ({' '.join(str(exc).split())})") from None
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    training = {"source": "export", "model_file": src.name, "model_sha256": digest}
    export_agent(model, dest, spec, algo, training)
    load_agent(dest)
    return dest


def add_export_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench export`` to ``parser`` (and set ``func``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("export")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    from dhc_bench.agents.names import ALGOS, BASE_NAMES

    parser.add_argument("model", help="the SB3 model .zip (unpickled: export only models you trust)")
    parser.add_argument("--algo", choices=ALGOS, required=True, help="the model's algorithm")
    parser.add_argument("--base", choices=BASE_NAMES, default="none", help="base it acts on (default: none, plain)")
    parser.add_argument(
        "--scale", type=float, default=None, help="residual scale in (0, 1] (default: 1 for base none, else the base's)"
    )
    parser.add_argument("--decision-period", type=int, default=1, help="env steps per decision (default: 1)")
    parser.add_argument("--include-base-action", action="store_true", help="the model observes a_base / scale")
    parser.add_argument("--out", required=True, help="the agent folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing agent folder's files")
    parser.set_defaults(func=_cmd_export)
    return parser


def _cmd_export(args: argparse.Namespace) -> int:
    out = export_model(
        args.model,
        args.algo,
        args.base,
        args.out,
        scale=args.scale,
        decision_period=args.decision_period,
        include_base_action=args.include_base_action,
        overwrite=args.overwrite,
    )
    print(f"agent folder: {out} (score it with: dhc-bench evaluate {out})")
    return 0
