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
    "MAX_TIMESTEPS",
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "VEC_ENGINES",
    "build_config",
    "config_schema",
    "config_sha256",
    "deep_merge",
    "dotted_slot",
    "env_kwargs_of",
    "is_finished",
    "load_hyperparams",
    "load_yaml",
    "parse_overrides",
    "residual_spec_of",
    "run_dir_for",
    "run_hash",
    "validate_config",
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
#: Largest ``n_timesteps`` of a run (10^9 agent steps: days on one core; more is a typo).
MAX_TIMESTEPS: int = 10**9
#: Caps of a YAML file read by :func:`load_yaml` (hyperparameters, sweep files), checked before
#: it is parsed: its size [bytes], its nesting depth, and its values counted with every alias
#: expanded (so that a "billion laughs" file is refused, not hashed).
MAX_YAML_BYTES: int = 256 * 1024
MAX_YAML_DEPTH: int = 32
MAX_YAML_NODES: int = 100_000
#: Upper bound of ``residual.action_penalty`` [reward units per env step at a full residual].
MAX_ACTION_PENALTY: float = 100.0
#: Upper bound of ``residual.rate_penalty`` [reward units per decision at a unit change of the residual].
MAX_RATE_PENALTY: float = 100.0
#: Upper bound of ``residual.log_cost_floor`` and ``residual.relative_cost_floor`` [m s of IAE]
#: (0 is off; the score's floor is 1e-7).
MAX_COST_FLOOR: float = 1e-3
#: How the training envs are stepped (``vec``): the native vector env, or SB3's DummyVecEnv.
VEC_ENGINES: tuple[str, ...] = ("native", "dummy")
#: Configuration keys that change how a run executes but not what it computes (not in :func:`run_hash`).
EXECUTION_KEYS: tuple[str, ...] = ("progress_bar", "vec")
#: Bounds of the delay-aware observation options (owned by :mod:`dhc_bench.agents.residual_spec`,
#: which imports numpy: repeated here, and a test checks they agree).
_MAX_ACTION_HISTORY: int = 50
_MAX_FRAME_STACK: int = 16
_MAX_ERROR_GATE: float = 1e-3
#: The values of the delay-aware options, the rate price and the error gate that mean "off": left out of a
#: configuration, so that its hash is the one of a configuration that never named them.
_RESIDUAL_DEFAULTS: dict[str, float] = {
    "action_history": 0,
    "frame_stack": 1,
    "rate_penalty": 0.0,
    "error_gate": 0.0,
    "log_cost_floor": 0.0,
    "relative_cost_floor": 0.0,
}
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


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``over``, nested mappings merged key by key (neither is changed).

    Parameters
    ----------
    base : mapping
        The defaults.
    over : mapping
        What replaces them: a mapping value under a mapping of ``base`` is merged into it, any other
        value replaces (a deep copy).

    Returns
    -------
    dict
        A new, deep-copied dict.
    """
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # ``<<: *anchor``: its keys may be overridden
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:  # an unhashable key: SafeLoader refuses it below
                break
            if dup:
                mark = key_node.start_mark
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {str(key)[:60]!r} is given twice (line {mark.line + 1})", mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_OPEN_TOKENS = (
    yaml.BlockMappingStartToken,
    yaml.BlockSequenceStartToken,
    yaml.FlowMappingStartToken,
    yaml.FlowSequenceStartToken,
)
_CLOSE_TOKENS = (yaml.BlockEndToken, yaml.FlowMappingEndToken, yaml.FlowSequenceEndToken)


def _count_nodes(data: Any, where: str) -> None:
    """Refuse more than :data:`MAX_YAML_NODES` values, counting each alias as the copy it stands for."""
    n, stack = 0, [data]
    while stack:
        item = stack.pop()
        n += 1
        if n > MAX_YAML_NODES:
            raise ValueError(f"{where}: more than {MAX_YAML_NODES} values (with its aliases expanded)")
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """Parse a YAML file within caps: size and depth before parsing, duplicate keys and size after.

    Parameters
    ----------
    path : str or Path
        The file (a sweep or hyperparameter file).
    what : str
        What it is, for the error of a missing file (``"sweep file"``).

    Returns
    -------
    Any
        The parsed document (``yaml.safe_load``'s types).

    Raises
    ------
    ValueError
        One line naming the file: larger than :data:`MAX_YAML_BYTES`, nested deeper than
        :data:`MAX_YAML_DEPTH`, more than :data:`MAX_YAML_NODES` values, a key given twice, or
        not valid YAML (``FileNotFoundError`` for a missing one).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such {what}: {p}")
    size = p.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ValueError(f"{p}: file of {size} bytes is larger than the limit of {MAX_YAML_BYTES} bytes")
    try:
        with open(p, "rb") as f:
            text = f.read(MAX_YAML_BYTES + 1).decode("utf-8")
        if len(text.encode("utf-8")) > MAX_YAML_BYTES:
            raise ValueError(f"{p}: larger than the limit of {MAX_YAML_BYTES} bytes")
        depth = 0
        for token in yaml.scan(text, Loader=yaml.SafeLoader):  # iterative: no recursion on deep input
            if isinstance(token, _OPEN_TOKENS):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    line = token.start_mark.line + 1
                    raise ValueError(f"{p}: nested deeper than {MAX_YAML_DEPTH} levels (line {line})")
            elif isinstance(token, _CLOSE_TOKENS):
                depth -= 1
        data = yaml.load(text, Loader=_StrictLoader)
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not valid YAML (not UTF-8 text)") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{p}: not valid YAML ({' '.join(str(exc).split())[:300]})") from None
    _count_nodes(data, str(p))
    return data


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
    data = _load_cached(str(p))
    if not isinstance(data, dict) or not isinstance(data.get("default"), dict):
        raise ValueError(f"{p}: must be a mapping with a 'default' block")
    block = data.get(env_id) or {}
    if not isinstance(block, dict):
        raise ValueError(f"{p}: block {env_id!r} must be a mapping")
    return deep_merge(data["default"], block)


def _load_cached(path: str) -> Any:
    """:func:`load_yaml` of a hyperparameter file, parsed once per (path, size, mtime): a sweep plans many runs."""
    st = Path(path).stat()
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _YAML_CACHE:
        if len(_YAML_CACHE) >= 16:
            _YAML_CACHE.clear()
        _YAML_CACHE[key] = load_yaml(path, "hyperparameter file")
    return copy.deepcopy(_YAML_CACHE[key])


_YAML_CACHE: dict[tuple[str, int, int], Any] = {}


def dotted_slot(out: dict[str, Any], key: Any, dotted: str, where: str, what: str) -> tuple[dict[str, Any], str]:
    """Where the dotted key ``dotted`` goes in the nested dict ``out``: ``(its dict, its last part)``.

    The dicts on the way are made as needed.

    Parameters
    ----------
    out : dict
        The nested dict being filled.
    key : Any
        The key as the user gave it (named in the error).
    dotted : str
        The dotted path, e.g. ``"model.gamma"``.
    where : str
        Prefix of the error (``"--set"``, ``"set"``).
    what : str
        What the other keys are called in the error (``"override"``, ``"key"``).

    Returns
    -------
    tuple
        ``(dict, last part)``: ``out``'s nested dict that holds the value and its key there.

    Raises
    ------
    ValueError
        For a bad key (an empty part) or one that runs through a value set by another key.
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
        node, last = dotted_slot(out, key, key.strip(), "--set", "override")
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


def _model_fields(algo: str | None) -> dict[str, schema.Field]:
    """The SB3 keyword arguments ``model`` may set for ``algo``, each with its type and range.

    The keys are those of the algorithm's constructor that a run may change (``seed``, ``env``,
    ``policy``, ``tensorboard_log`` and ``device`` are set by the run); ``action_noise_std`` (SAC,
    TD3) is the standard deviation of a Gaussian action noise built by the run [action units].
    """
    opt: dict[str, Any] = {"required": False}
    common = {
        "learning_rate": schema.number(0.0, 1.0, exclusive_minimum=True, **opt),
        "gamma": schema.number(0.0, 1.0, **opt),
        "batch_size": schema.integer(1, 1_000_000, **opt),
        "verbose": schema.integer(0, 2, **opt),
        "stats_window_size": schema.integer(1, 1_000_000, **opt),
    }
    if algo in ("ppo", "recurrent-ppo"):
        return {
            **common,
            "n_steps": schema.integer(1, 1_000_000, **opt),
            "n_epochs": schema.integer(1, 1000, **opt),
            "gae_lambda": schema.number(0.0, 1.0, **opt),
            "clip_range": schema.number(0.0, 10.0, exclusive_minimum=True, **opt),
            "clip_range_vf": schema.number(0.0, 10.0, exclusive_minimum=True, nullable=True, **opt),
            "normalize_advantage": schema.boolean(**opt),
            "ent_coef": schema.number(0.0, 10.0, **opt),
            "vf_coef": schema.number(0.0, 10.0, **opt),
            "max_grad_norm": schema.number(0.0, 1e6, exclusive_minimum=True, **opt),
            "target_kl": schema.number(0.0, 10.0, exclusive_minimum=True, nullable=True, **opt),
        }
    off_policy = {
        **common,
        "buffer_size": schema.integer(1, 100_000_000, **opt),
        "learning_starts": schema.integer(0, MAX_TIMESTEPS, **opt),
        "tau": schema.number(0.0, 1.0, exclusive_minimum=True, **opt),
        "train_freq": schema.integer(1, 1_000_000, **opt),
        "gradient_steps": schema.anything(check=_gradient_steps_rule, **opt),
        "optimize_memory_usage": schema.boolean(**opt),
        "action_noise_std": schema.number(0.0, 10.0, **opt),
    }
    if algo == "sac":
        return {
            **off_policy,
            "ent_coef": schema.anything(check=_ent_coef_rule, **opt),
            "target_update_interval": schema.integer(1, 1_000_000, **opt),
            "target_entropy": schema.anything(check=_target_entropy_rule, **opt),
        }
    if algo == "td3":
        return {
            **off_policy,
            "policy_delay": schema.integer(1, 1000, **opt),
            "target_policy_noise": schema.number(0.0, 10.0, **opt),
            "target_noise_clip": schema.number(0.0, 10.0, **opt),
        }
    return {}


#: ``policy_kwargs`` of sb3-contrib's ``MlpLstmPolicy`` that a ``recurrent-ppo`` run may set.
_LSTM_POLICY_FIELDS: dict[str, schema.Field] = {
    "lstm_hidden_size": schema.integer(1, 1024, required=False),
    "n_lstm_layers": schema.integer(1, 4, required=False),
    "enable_critic_lstm": schema.boolean(required=False),
    "shared_lstm": schema.anything(
        check=lambda v: None if v is False else "must be false (export needs the actor's own LSTM)", required=False
    ),
}


def _is_number(value: Any) -> bool:
    import math

    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _gradient_steps_rule(value: Any) -> str | None:
    ok = isinstance(value, int) and not isinstance(value, bool) and (value == -1 or 1 <= value <= 1_000_000)
    return None if ok else f"must be -1 (as many as env steps) or an integer in [1, 1000000], got {value!r}"


def _ent_coef_rule(value: Any) -> str | None:
    if value == "auto" or (_is_number(value) and 0 <= value <= 10):
        return None
    if isinstance(value, str) and value.startswith("auto_"):
        try:
            init = float(value[5:])
        except ValueError:
            init = float("nan")
        if _is_number(init) and 0 < init <= 10:
            return None
    return f"must be 'auto', 'auto_X' (X in (0, 10]) or a number in [0, 10], got {value!r}"


def _target_entropy_rule(value: Any) -> str | None:
    if value == "auto" or (_is_number(value) and -1000 <= value <= 1000):
        return None
    return f"must be 'auto' or a number in [-1000, 1000], got {value!r}"


def config_schema(algo: str | None = None) -> schema.Field:
    """The schema of a run configuration (:mod:`dhc_bench.agents.schema`).

    Parameters
    ----------
    algo : str, optional
        The algorithm whose SB3 keyword arguments ``model`` may hold (:func:`_model_fields`: every
        key typed and ranged, unknown keys refused); without it, ``model``'s keys are not checked.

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
            "n_timesteps": schema.integer(1, MAX_TIMESTEPS),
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
                    "rate_penalty": schema.number(0.0, MAX_RATE_PENALTY, required=False),
                    "log_cost_floor": schema.number(0.0, MAX_COST_FLOOR, required=False),
                    "relative_cost_floor": schema.number(0.0, MAX_COST_FLOOR, required=False),
                    "action_history": schema.integer(0, _MAX_ACTION_HISTORY, required=False),
                    "frame_stack": schema.integer(1, _MAX_FRAME_STACK, required=False),
                    "error_gate": schema.number(0.0, _MAX_ERROR_GATE, required=False),
                }
            ),
            "eval": schema.mapping(
                {
                    "env_id": schema.string(choices=ids),
                    "scenarios": schema.array(schema.string(choices=scenarios)),
                    "seeds": schema.array(schema.integer(0, MAX_SEED)),
                    "freq": schema.integer(0),
                    "env_kwargs": schema.mapping(
                        {k: schema.forbidden(by_run) for k in (*_RUN_ENV_KWARGS, "drift")}, extra=True, required=False
                    ),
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
                            "log_std_init": schema.number(-20.0, 2.0, required=False),
                            "ortho_init": schema.boolean(required=False),
                            "n_critics": schema.integer(1, 10, required=False),
                            "share_features_extractor": schema.boolean(required=False),
                            **(_LSTM_POLICY_FIELDS if algo == "recurrent-ppo" else {}),
                        },
                        extra=algo not in ALGOS,
                        required=False,
                        nullable=True,
                    ),
                    **_model_fields(algo),
                },
                extra=algo not in ALGOS,
            ),
        }
    )


def validate_config(cfg: Mapping[str, Any]) -> None:
    """Check a whole run configuration: its schema, its residual spec and its environment keywords.

    Parameters
    ----------
    cfg : mapping
        The configuration (:func:`build_config` builds and checks one).

    Raises
    ------
    ValueError
        Naming the field at fault (``config.<field>``).
    """
    schema.validate(cfg, config_schema(cfg.get("algo")), "config")
    try:
        residual_spec_of(cfg)
    except ValueError as exc:
        raise schema.fail("config", "residual", f"is not valid: {exc}") from None
    if cfg.get("env_kwargs"):
        _check_env(cfg["task"], cfg["drift"], env_kwargs_of(cfg), "env_kwargs")
    if cfg["eval"].get("env_kwargs"):
        eval_kwargs = env_kwargs_of({"env_kwargs": cfg["eval"]["env_kwargs"]})
        _check_env(cfg["eval"]["env_id"], "none", eval_kwargs, "eval.env_kwargs")


def _check_env(env_id: str, drift: str, kwargs: Mapping[str, Any], field: str) -> None:
    """Build the env once (cached) to check its keyword arguments; a bad one fails naming ``field``."""
    import gymnasium

    import dhc_env  # noqa: F401  (registers the IDs)

    key = json.dumps([env_id, drift, kwargs], sort_keys=True, default=repr)
    if key not in _ENV_CHECKED:  # a sweep plans many runs of the same env: build each env once
        try:
            gymnasium.make(env_id, drift=drift, **kwargs).close()
        except (TypeError, ValueError) as exc:
            raise schema.fail("config", field, f"is not valid: {' '.join(str(exc).split())}") from None
        if len(_ENV_CHECKED) > 256:
            _ENV_CHECKED.clear()
        _ENV_CHECKED.add(key)


_ENV_CHECKED: set[str] = set()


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
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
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
        cfg = deep_merge(cfg, overrides)
    if timesteps is not None:
        cfg["n_timesteps"] = timesteps
    cfg = {"algo": algo, "task": task, "base": base, "drift": drift, "seed": seed, **cfg}
    validate_config(cfg)
    if cfg["residual"]["scale"] is None:  # save the scale it runs with, not "the default"
        cfg["residual"]["scale"] = residual_spec_of(cfg).scale
    for key, off in _RESIDUAL_DEFAULTS.items():  # an option set to "off" is the run without it
        if key in cfg["residual"] and cfg["residual"][key] == off:
            del cfg["residual"][key]
    return cfg


def config_sha256(cfg: Mapping[str, Any]) -> str:
    """SHA-256 of a configuration's canonical JSON (sorted keys).

    Parameters
    ----------
    cfg : mapping
        A JSON-serialisable configuration (:func:`build_config`); every key counts, execution keys
        included (:func:`run_hash` leaves those out).

    Returns
    -------
    str
        64 lowercase hex digits of the SHA-256 of ``json.dumps(cfg, sort_keys=True,
        separators=(",", ":"))`` in UTF-8: the same for equal configurations, whatever their key
        order, across processes.
    """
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
    """``{out}/{algo}/{task}_{base}_{seed}_{hash8}``, ``hash8`` the first 8 hex digits of :func:`run_hash`.

    Parameters
    ----------
    cfg : mapping
        A configuration (:func:`build_config`).
    out : str or pathlib.Path
        The root of the run folders.

    Returns
    -------
    pathlib.Path
        The run's folder. The base is written as a path-safe name: ``+`` dropped and ``:`` as ``-``
        (``pid+ff:tuned`` -> ``pidff-tuned``), since ``:`` marks an outside ``module:Class`` spec.
    """
    base = str(cfg["base"]).replace("+", "").replace(":", "-")
    return Path(out) / cfg["algo"] / f"{cfg['task']}_{base}_{cfg['seed']}_{run_hash(cfg)[:8]}"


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


def residual_spec_of(cfg: Mapping[str, Any]) -> Any:
    """The :class:`~dhc_bench.agents.residual.ResidualSpec` of a configuration (its ``base`` and ``residual``).

    Parameters
    ----------
    cfg : mapping
        A run configuration: ``base`` and ``residual`` (``scale`` None for the base's default).

    Returns
    -------
    ResidualSpec
        The residual law the run trains.
    """
    from dhc_bench.agents.residual import DEFAULT_SCALES, ResidualSpec

    r = cfg["residual"]
    scale = DEFAULT_SCALES[cfg["base"]] if r["scale"] is None else r["scale"]
    return ResidualSpec(
        cfg["base"],
        scale,
        r["decision_period"],
        r["include_base_action"],
        action_history=r.get("action_history", 0),
        frame_stack=r.get("frame_stack", 1),
        error_gate=r.get("error_gate", 0.0),
    )
