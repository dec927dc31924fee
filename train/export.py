"""``dhc-bench export``: turn a Stable-Baselines3 model into an agent folder the benchmark scores.

The model's ``.zip`` is read as data (:mod:`dhc_bench.agents.sb3_zip`), never loaded with SB3's
``load``: its member list, sizes and compression ratios are checked first, the policy's weights
come through ``torch.load(weights_only=True)`` and the architecture from the zip's JSON fields,
and no pickled field is ever decoded, so a model from a stranger cannot run code here. A model
whose actor cannot be read that way (a custom policy, a non-default features extractor) is
refused with one line saying so. The agent folder written (``agent.json`` +
``policy.safetensors``, :func:`dhc_bench.agents.loading.write_agent_folder`) holds the actor's
weights only and loads without unpickling; it is what ``dhc-bench evaluate`` and the leaderboard
take. For a model saved by ``dhc-bench train`` the folder is byte for byte what the former
export (SB3's ``load``, then :func:`~dhc_bench.agents.loading.export_agent`) wrote, besides the
card fields below.

The model acts on the 8 observations of a DHC env (9 with ``--include-base-action``; with
``--frame-stack k`` and ``--action-history d``, ``k`` such frames and ``d`` past applied actions,
the layout of :class:`~dhc_bench.agents.residual_spec.ResidualSpec`). With
``--base none`` (a plain agent) its action is applied with full authority (``--scale`` 1 unless
given): exactly as it acted on the env it was trained on. With a base (``pid``, ``adaptive``) it
is a residual ``clip(a_base + scale a, -1, 1)``, the scale defaulting to the base's
(:data:`dhc_bench.agents.residual.DEFAULT_SCALES`).

A model trained behind SB3's ``VecNormalize`` (rl_zoo3's ``normalize: true``) needs its
observation statistics: ``--vecnormalize`` names the file, and without it a ``vecnormalize.pkl``
next to the zip, or in the folder named after the zip's stem (rl_zoo3's layout), is used. It is
read through a restricted unpickler and stored in ``agent.json``'s ``observation_normalization``
block, which the loaded agent applies (:func:`dhc_bench.agents.sb3_zip.read_vecnormalize`).

The card (``training`` in ``agent.json``) records the env trained on (``--env``), its drift
scenario (``--drift``, the env's default ``none`` unless given), the timesteps and seed (read from
the zip; ``--timesteps`` and ``--seed`` fill them in when the zip has none, and are refused when
they disagree with it), the zip's file name and SHA-256.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
from typing import Any

__all__ = ["add_export_arguments", "export_model", "find_vecnormalize"]

#: The file name SB3's ``VecNormalize.save`` is given by rl_zoo3 and ``dhc-bench train``.
VECNORMALIZE_FILE = "vecnormalize.pkl"


def find_vecnormalize(model_path: str | Path) -> Path | None:
    """The ``vecnormalize.pkl`` that belongs to a model file, where rl_zoo3 or ``dhc-bench train`` put it.

    Parameters
    ----------
    model_path : str or Path
        The model's ``.zip``.

    Returns
    -------
    Path or None
        ``<folder>/vecnormalize.pkl`` (``dhc-bench train``'s run folder) or
        ``<folder>/<stem>/vecnormalize.pkl`` (rl_zoo3: ``DHC-Step-v1.zip`` beside
        ``DHC-Step-v1/vecnormalize.pkl``), the first that exists; None if neither does.
    """
    src = Path(model_path)
    for cand in (src.parent / VECNORMALIZE_FILE, src.parent / src.stem / VECNORMALIZE_FILE):
        if cand.is_file():
            return cand
    return None


def _card_value(name: str, given: int | None, stored: int | None, src: Path) -> int | None:
    if given is not None and (isinstance(given, bool) or not isinstance(given, int) or given < 0):
        raise ValueError(f"--{name} must be an integer >= 0, got {given!r}")
    if given is not None and stored is not None and given != stored:
        raise ValueError(f"--{name} {given} disagrees with the {stored} stored in {src.name}; leave it out")
    return stored if stored is not None else given


def export_model(
    model_path: str | Path,
    algo: str,
    base: str,
    out: str | Path,
    scale: float | None = None,
    decision_period: int = 1,
    include_base_action: bool = False,
    overwrite: bool = False,
    env_id: str | None = None,
    drift: str | None = None,
    timesteps: int | None = None,
    seed: int | None = None,
    vecnormalize: str | Path | None = None,
    action_history: int = 0,
    frame_stack: int = 1,
) -> Path:
    """Export an SB3 model file to an agent folder, reading the file as data (no unpickling).

    Parameters
    ----------
    model_path : str or Path
        The model's ``.zip`` (``model.save``), read by :func:`dhc_bench.agents.sb3_zip.read_sb3_zip`.
    algo : {"ppo", "sac", "td3"}
        Its algorithm.
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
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
    env_id : str, optional
        The registered DHC env the model was trained on (the card's ``env_id``).
    drift : str, optional
        Its drift scenario (``dhc_env.SCENARIOS``); default ``"none"``, the env's, when ``env_id`` is given.
    timesteps, seed : int, optional
        Env steps trained and the training seed, for a zip that does not hold them.
    vecnormalize : str or Path, optional
        The model's ``VecNormalize`` file; default :func:`find_vecnormalize`.
    action_history : int
        Past applied actions the model observes, in [0, 50] [env steps] (:class:`ResidualSpec`).
    frame_stack : int
        Frames stacked in its observation, in [1, 16] (:class:`ResidualSpec`).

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
    if algo == "recurrent-ppo":
        raise ValueError(
            "--algo recurrent-ppo: a RecurrentPPO zip is not read as data (its LSTM actor); "
            "dhc-bench train --algo recurrent-ppo writes its agent folder"
        )
    given = {} if scale is None else {"scale": scale}
    spec = ResidualSpec(
        base,
        decision_period=decision_period,
        include_base_action=include_base_action,
        action_history=action_history,
        frame_stack=frame_stack,
        **given,
    )
    dest = Path(out)
    if dest.exists() and (not dest.is_dir() or (any(dest.iterdir()) and not overwrite)):
        raise FileExistsError(f"--out {dest} exists and is not an empty folder; pass --overwrite to replace its agent")
    card: dict[str, Any] = {}
    if env_id is not None or drift is not None:
        card.update(_env_card(env_id, drift))
    norm_file = Path(vecnormalize) if vecnormalize is not None else find_vecnormalize(src)

    import torch

    from dhc_bench.agents.loading import load_agent, write_agent_folder
    from dhc_bench.agents.sb3_zip import read_sb3_zip, read_vecnormalize

    torch.set_num_threads(1)
    actor = read_sb3_zip(src, algo)
    steps = _card_value("timesteps", timesteps, actor.num_timesteps, src)
    trained_seed = _card_value("seed", seed, actor.seed, src)
    if steps is not None:
        card["timesteps"] = steps
    if trained_seed is not None:
        card["seed"] = trained_seed
    norm = read_vecnormalize(norm_file, actor.layer_sizes[0]) if norm_file is not None else None
    if actor.layer_sizes[0] != spec.obs_dim:
        raise ValueError(
            f"{src.name}: the model observes {actor.layer_sizes[0]} entries but --include-base-action="
            f"{include_base_action}, --frame-stack {frame_stack} and --action-history {action_history} "
            f"give {spec.obs_dim}"
        )
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    training = {"source": "export", "model_file": src.name, "model_sha256": digest, **card}
    if actor.sb3_version is not None:
        training["stable_baselines3"] = actor.sb3_version  # replaced by the installed version, if any
    write_agent_folder(
        dest, actor.tensors, actor.layer_sizes, actor.activation, actor.output, spec, algo, training, norm
    )
    load_agent(dest)
    return dest


def _env_card(env_id: str | None, drift: str | None) -> dict[str, Any]:
    """``env_id`` and ``drift`` for the card, checked against the registered DHC envs and scenarios."""
    import gymnasium as gym

    import dhc_env

    if env_id is None:
        raise ValueError("--drift needs --env (the env the model was trained on)")
    ids = sorted(k for k in gym.registry if k.startswith("DHC-"))
    if env_id not in ids:
        raise ValueError(f"--env must be a registered DHC env, one of {ids}, got {env_id!r}")
    scenarios = sorted(dhc_env.SCENARIOS)
    drift = "none" if drift is None else drift
    if drift not in scenarios:
        raise ValueError(f"--drift must be one of {scenarios}, got {drift!r}")
    return {"env_id": env_id, "drift": drift}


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

    parser.add_argument("model", help="the SB3 model .zip (read as data: never unpickled)")
    parser.add_argument("--algo", choices=ALGOS, required=True, help="the model's algorithm")
    parser.add_argument("--base", choices=BASE_NAMES, default="none", help="base it acts on (default: none, plain)")
    parser.add_argument(
        "--scale", type=float, default=None, help="residual scale in (0, 1] (default: 1 for base none, else the base's)"
    )
    parser.add_argument("--decision-period", type=int, default=1, help="env steps per decision (default: 1)")
    parser.add_argument("--include-base-action", action="store_true", help="the model observes a_base / scale")
    parser.add_argument(
        "--action-history", type=int, default=0, help="past applied actions observed, 0 to 50 (default: 0)"
    )
    parser.add_argument("--frame-stack", type=int, default=1, help="observations stacked, 1 to 16 (default: 1)")
    parser.add_argument("--out", required=True, help="the agent folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing agent folder's files")
    parser.add_argument("--env", required=True, help="the registered DHC env the model was trained on (for its card)")
    parser.add_argument("--drift", default=None, help="the training env's drift scenario (default: none, the env's)")
    parser.add_argument("--timesteps", type=int, default=None, help="env steps trained, if the zip does not say")
    parser.add_argument("--seed", type=int, default=None, help="the training seed, if the zip does not say")
    parser.add_argument(
        "--vecnormalize",
        default=None,
        help=f"the model's VecNormalize file (default: a {VECNORMALIZE_FILE} beside the zip or in <stem>/)",
    )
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
        env_id=args.env,
        drift=args.drift,
        timesteps=args.timesteps,
        seed=args.seed,
        vecnormalize=args.vecnormalize,
        action_history=args.action_history,
        frame_stack=args.frame_stack,
    )
    print(f"agent folder: {out} (score it with: dhc-bench evaluate {out})")
    return 0
