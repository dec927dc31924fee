"""The configuration of a training run: hyperparameter files, overrides, schema, hash and folder.

A run's configuration is the per-algorithm YAML of :data:`HYPERPARAMS_DIR` (its ``default``
block, then the block of the training env ID, merged key by key by :func:`load_hyperparams`),
then the ``--set`` overrides (:func:`parse_overrides`), then the command line's ``algo``,
``task``, ``base``, ``drift`` and ``seed``; :func:`build_config` assembles and validates it
against :func:`config_schema`. :func:`run_hash` identifies what a run computes (the
configuration without :data:`EXECUTION_KEYS`) and names its folder (:func:`run_dir_for`);
:func:`is_finished` tells a finished run by the hash its shipped agent records.

:mod:`dhc_bench.train.run` trains from such a configuration and re-exports every public name here.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from dhc_bench.agents import names as _names
from dhc_bench.agents import schema

__all__ = [
    "ALGOS",
    "BASES",
    "EXECUTION_KEYS",
    "HYPERPARAMS_DIR",
    "MAX_DECISION_PERIOD",
    "MAX_ENVS",
    "MAX_SEED",
    "VEC_ENGINES",
    "build_config",
    "config_schema",
    "config_sha256",
    "env_kwargs_of",
    "is_finished",
    "load_hyperparams",
    "parse_overrides",
    "run_dir_for",
    "run_hash",
]

#: Algorithms ``--algo`` accepts (owned by :mod:`dhc_bench.agents.names`).
ALGOS: tuple[str, ...] = _names.ALGOS
#: Bases ``--base`` accepts (owned by :mod:`dhc_bench.agents.names`).
BASES: tuple[str, ...] = _names.BASE_NAMES
#: Folder of the per-algorithm YAML files.
HYPERPARAMS_DIR: Path = Path(__file__).resolve().parent / "hyperparams"
#: Upper bounds of the configuration's counts (a run beyond them is a typo, not an experiment).
MAX_ENVS: int = 256
MAX_DECISION_PERIOD: int = 1000
MAX_SEED: int = 2**32 - 1
#: Upper bound of ``residual.action_penalty`` [reward units per env step at a full residual].
MAX_ACTION_PENALTY: float = 100.0
#: How the training envs are stepped (``vec``): the native vector env, or SB3's DummyVecEnv.
VEC_ENGINES: tuple[str, ...] = ("native", "dummy")
#: Configuration keys that change how a run executes but not what it computes (not in :func:`run_hash`).
EXECUTION_KEYS: tuple[str, ...] = ("progress_bar", "vec")
#: Env keyword arguments set by the run itself, not by ``env_kwargs``.
_RUN_ENV_KWARGS: tuple[str, ...] = (
    "task",
    "version",
    "drift",
    "render_mode",
    "num_envs",
    "autoreset_mode",
    "num_threads",
)


def _deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id``: the YAML's ``default`` block, then ``env_id``'s.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
        The algorithm (file ``train/hyperparams/{algo}.yml``).
    env_id : str
        The env ID whose block is merged over ``default`` (if the file has one).
    path : str or Path, optional
        Another YAML file of the same layout.

    Returns
    -------
    dict
        The merged block (validated by :func:`build_config` later).
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    p = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not p.is_file():
        raise ValueError(f"no such hyperparameter file: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        reason = " ".join(str(exc).split())
        raise ValueError(f"{p}: not valid YAML ({reason})") from None
    if not isinstance(data, dict) or not isinstance(data.get("default"), dict):
        raise ValueError(f"{p}: must be a mapping with a 'default' block")
    block = data.get(env_id) or {}
    if not isinstance(block, dict):
        raise ValueError(f"{p}: block {env_id!r} must be a mapping")
    return _deep_merge(data["default"], block)


def _dotted_slot(out: dict[str, Any], key: Any, dotted: str, where: str, what: str) -> tuple[dict[str, Any], str]:
    """Where the dotted key ``dotted`` goes in the nested dict ``out``: ``(its dict, its last part)``.

    The dicts on the way are made as needed; a bad key (an empty part) or one that runs through a
    value set by another key raises ``ValueError`` naming ``key``, prefixed ``where`` (the other
    key called ``what``).
    """
    parts = dotted.split(".")
    if not all(parts):
        raise ValueError(f"{where}: bad key {key!r}")
    node = out
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"{where}: {key!r} conflicts with another {what}")
    return node, parts[-1]


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """The ``--set KEY=VALUE`` overrides as a nested dict (dotted keys, YAML values).

    Parameters
    ----------
    items : sequence of str
        ``KEY=VALUE`` strings, e.g. ``"residual.decision_period=2"``.

    Returns
    -------
    dict
        The nested overrides, e.g. ``{"residual": {"decision_period": 2}}``.

    Raises
    ------
    ValueError
        For an item without ``=``, an empty key part, conflicting keys or a value that is not YAML.
    """
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set needs KEY=VALUE (e.g. residual.decision_period=2), got {item!r}")
        key, raw = item.split("=", 1)
        node, last = _dotted_slot(out, key, key.strip(), "--set", "override")
        try:
            node[last] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"--set {key}: value {raw!r} is not valid YAML") from None
    return out


def _net_arch_rule(value: Any) -> str | None:
    from dhc_bench.agents.loading import MAX_LAYER_WIDTH, MAX_LINEAR_LAYERS, MAX_PARAMETERS, parameter_count

    layers = value.get("pi") if isinstance(value, dict) else value
    if not isinstance(layers, list):
        return None  # SB3 checks other forms; only the actor's layers are exported
    ok = all(isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_LAYER_WIDTH for n in layers)
    if ok and len(layers) <= MAX_LINEAR_LAYERS - 1 and parameter_count([9, *layers, 1]) <= MAX_PARAMETERS:
        return None
    return (
        f"must list at most {MAX_LINEAR_LAYERS - 1} hidden layer sizes, each an integer in [1, {MAX_LAYER_WIDTH}], "
        f"with at most {MAX_PARAMETERS} actor parameters (the limits of a shipped agent), got {value!r}"
    )


def config_schema() -> schema.Field:
    """The schema of a run configuration (:mod:`dhc_bench.agents.schema`).

    Returns
    -------
    Field
        The schema; :func:`build_config` validates with it (error prefix ``config``).
    """
    import dhc_env

    ids, scenarios = list(dhc_env.ENV_IDS), sorted(dhc_env.SCENARIOS)
    by_run = "is set by the run, not by the hyperparameters"
    return schema.mapping(
        {
            "algo": schema.string(choices=ALGOS),
            "task": schema.string(choices=ids),
            "base": schema.string(choices=BASES),
            "drift": schema.string(choices=scenarios),
            "seed": schema.integer(0, MAX_SEED),
            "n_timesteps": schema.integer(1),
            "n_envs": schema.integer(1, MAX_ENVS),
            "policy": schema.string(),
            "normalize_reward": schema.boolean(),
            "vec": schema.string(choices=VEC_ENGINES),
            "env_kwargs": schema.mapping(
                {k: schema.forbidden(by_run) for k in _RUN_ENV_KWARGS}, extra=True, required=False
            ),
            "residual": schema.mapping(
                {
                    "scale": schema.number(0.0, 1.0, exclusive_minimum=True, nullable=True),
                    "decision_period": schema.integer(1, MAX_DECISION_PERIOD),
                    "include_base_action": schema.boolean(),
                    "action_penalty": schema.number(0.0, MAX_ACTION_PENALTY, required=False),
                }
            ),
            "eval": schema.mapping(
                {
                    "env_id": schema.string(choices=ids),
                    "scenarios": schema.array(schema.string(choices=scenarios)),
                    "seeds": schema.array(schema.integer(0, MAX_SEED)),
                    "freq": schema.integer(0),
                }
            ),
            "checkpoint_freq": schema.integer(0),
            "progress_bar": schema.boolean(),
            "model": schema.mapping(
                {
                    **{k: schema.forbidden(by_run) for k in ("seed", "env", "policy", "tensorboard_log", "device")},
                    "policy_kwargs": schema.mapping(
                        {
                            "activation_fn": schema.string(choices=_names.ACTIVATIONS, required=False),
                            "net_arch": schema.anything(check=_net_arch_rule, required=False),
                        },
                        extra=True,
                        required=False,
                        nullable=True,
                    ),
                },
                extra=True,
            ),
        }
    )


def _validate(cfg: Mapping[str, Any]) -> None:
    schema.validate(cfg, config_schema(), "config")
    try:
        _spec(cfg)
    except ValueError as exc:
        raise schema.fail("config", "residual", f"is not valid: {exc}") from None
    if cfg.get("env_kwargs"):
        import gymnasium

        import dhc_env  # noqa: F401  (registers the IDs)

        try:
            gymnasium.make(cfg["task"], drift=cfg["drift"], **env_kwargs_of(cfg)).close()
        except (TypeError, ValueError) as exc:
            raise schema.fail("config", "env_kwargs", f"is not valid: {' '.join(str(exc).split())}") from None


def env_kwargs_of(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The training env's keyword arguments besides ``drift`` (YAML lists as tuples, e.g. ``delay: [1, 2]``).

    Parameters
    ----------
    cfg : mapping
        A run configuration.

    Returns
    -------
    dict
        ``cfg["env_kwargs"]`` with list values as tuples.
    """
    return {k: tuple(v) if isinstance(v, list) else v for k, v in (cfg.get("env_kwargs") or {}).items()}


def build_config(
    algo: str,
    task: str,
    base: str,
    drift: str,
    seed: int,
    timesteps: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    hyperparams: str | Path | None = None,
) -> dict[str, Any]:
    """The exact configuration of a run: YAML (default block + task block) + overrides, validated.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
        The algorithm.
    task : str
        Training env ID, e.g. ``"DHC-Tracking-v0"``.
    base : {"pid", "adaptive", "none"}
        The base controller.
    drift : str
        Drift scenario of the training env (``dhc_env.SCENARIOS``), e.g. ``"random"``.
    seed : int
        Training seed (SB3 model and env seeds).
    timesteps : int, optional
        Agent steps; overrides ``n_timesteps``.
    overrides : mapping, optional
        Nested overrides merged last (what ``--set`` gives).
    hyperparams : str or Path, optional
        A YAML file used instead of ``train/hyperparams/{algo}.yml``.

    Returns
    -------
    dict
        The configuration, as saved to ``config.yml``.
    """
    cfg = {"vec": "native", "env_kwargs": {}, **load_hyperparams(algo, task, hyperparams)}
    if overrides:
        cfg = _deep_merge(cfg, overrides)
    if timesteps is not None:
        cfg["n_timesteps"] = timesteps
    cfg = {"algo": algo, "task": task, "base": base, "drift": drift, "seed": seed, **cfg}
    _validate(cfg)
    if cfg["residual"]["scale"] is None:  # save the scale it runs with, not "the default"
        cfg["residual"]["scale"] = _spec(cfg).scale
    return cfg


def config_sha256(cfg: Mapping[str, Any]) -> str:
    """SHA-256 of a configuration's canonical JSON (sorted keys)."""
    return hashlib.sha256(json.dumps(cfg, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def run_hash(cfg: Mapping[str, Any]) -> str:
    """SHA-256 of a configuration without its :data:`EXECUTION_KEYS`: what the run computes.

    Parameters
    ----------
    cfg : mapping
        A configuration (:func:`build_config`).

    Returns
    -------
    str
        64 hex digits; the run folder carries the first 8 (:func:`run_dir_for`).
    """
    return config_sha256({k: v for k, v in cfg.items() if k not in EXECUTION_KEYS})


def run_dir_for(cfg: Mapping[str, Any], out: str | Path) -> Path:
    """``{out}/{algo}/{task}_{base}_{seed}_{hash8}``, ``hash8`` the first 8 hex digits of :func:`run_hash`."""
    return Path(out) / cfg["algo"] / f"{cfg['task']}_{cfg['base']}_{cfg['seed']}_{run_hash(cfg)[:8]}"


def is_finished(cfg: Mapping[str, Any], out: str | Path) -> bool:
    """Whether the run of ``cfg`` under ``out`` has finished: its ``agent/agent.json`` records the same run hash.

    Parameters
    ----------
    cfg : mapping
        The configuration.
    out : str or Path
        Root folder of the runs.

    Returns
    -------
    bool
        True if ``run_dir_for(cfg, out) / "agent" / "agent.json"`` exists and its
        ``training.run_hash`` is :func:`run_hash` of ``cfg``.
    """
    path = run_dir_for(cfg, out) / "agent" / "agent.json"
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    training = meta.get("training") if isinstance(meta, dict) else None
    return isinstance(training, dict) and training.get("run_hash") == run_hash(cfg)


def _spec(cfg: Mapping[str, Any]) -> Any:
    """The :class:`~dhc_bench.agents.residual.ResidualSpec` of a configuration (its ``base`` and ``residual``)."""
    from dhc_bench.agents.residual import DEFAULT_SCALES, ResidualSpec

    r = cfg["residual"]
    scale = DEFAULT_SCALES[cfg["base"]] if r["scale"] is None else r["scale"]
    return ResidualSpec(cfg["base"], scale, r["decision_period"], r["include_base_action"])
