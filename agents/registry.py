"""Agents by name: the strings the command line and the leaderboard use to build an agent.

============================  ==============================================================
spec                          agent
============================  ==============================================================
``pid`` / ``pid:B``           :class:`~dhc_bench.agents.pid.PIDController`, PID-B gains (the 0 reference)
``pid:A``                     PID-A gains
``adaptive``                  :class:`~dhc_bench.agents.adaptive.AdaptiveController` (the 100 reference)
``adaptive:fixed``            the adaptive law with adaptation off (estimates fixed at 0.5x)
a folder path                 a saved agent (``agent.json`` + weights), loaded without unpickling
============================  ==============================================================
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

from .adaptive import AdaptiveController
from .base import Agent
from .feedforward import REFERENCE_AGENTS
from .pid import PIDController

__all__ = ["BUILTIN_AGENTS", "ZOO_DIR", "agent_card", "agent_folder", "base_spec", "files_hash", "make_agent"]

#: Built-in specs and their leaderboard cards.
BUILTIN_AGENTS: dict[str, dict[str, Any]] = {
    "pid:B": {
        "name": "PID-B",
        "kind": "fixed",
        "base": None,
        "observes": ["error", "v_ref", "v"],
        "knows": "nothing of the plant (gains tuned on the frictionless linear model, Ms <= 1.4)",
    },
    "pid:A": {
        "name": "PID-A",
        "kind": "fixed",
        "base": None,
        "observes": ["error", "v_ref", "v"],
        "knows": "nothing of the plant (gains tuned on the frictionless linear model, Ms <= 1.2)",
    },
    "adaptive": {
        "name": "adaptive LuGre",
        "kind": "fixed",
        "base": None,
        "observes": ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
        "knows": "nominal hydraulic and LuGre parameters (estimates of sigma0..2 start at 0.5x and adapt)",
    },
    "adaptive:fixed": {
        "name": "adaptive LuGre (adaptation off)",
        "kind": "fixed",
        "base": None,
        "observes": ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
        "knows": "nominal hydraulic and LuGre parameters (estimates fixed at 0.5x)",
    },
}
BUILTIN_AGENTS.update({k: card for k, (card, _) in REFERENCE_AGENTS.items()})  # scale v1: the 0 and the oracle
_ALIASES = {"pid": "pid:B", "PID-B": "pid:B", "PID-A": "pid:A"}


#: The shipped agents (``agents/zoo/`` in the repository, ``dhc_bench/agents/zoo/`` installed).
ZOO_DIR: Path = Path(__file__).resolve().parent / "zoo"


def _canonical(spec: str) -> str:
    return _ALIASES.get(spec, spec)


def agent_folder(spec: str | Path) -> Path:
    """The folder of a saved agent named by ``spec``, checked to exist and to hold ``agent.json``.

    Parameters
    ----------
    spec : str or Path
        A folder path (not a built-in name).

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    ValueError
        ``unknown agent ...`` for a bare name that is neither built in nor a folder; ``no such
        folder: ...`` for a path that does not exist; ``not a folder`` / ``no agent.json in ...``.
    """
    path = Path(spec)
    if not path.exists():
        text = str(spec)
        if "/" not in text and "\\" not in text and not text.startswith("."):
            raise ValueError(f"unknown agent {text!r}: not one of {sorted(BUILTIN_AGENTS)}, and no such folder")
        raise ValueError(f"no such folder: {text} (an agent is a built-in name or a saved agent's folder)")
    if not path.is_dir():
        raise ValueError(f"not a folder: {spec} (a saved agent is a folder with agent.json and its weights)")
    if not (path / "agent.json").is_file():
        raise ValueError(f"no agent.json in {spec} (a saved agent is a folder with agent.json and its weights)")
    return path


def make_agent(spec: str, env: gym.Env) -> Agent:
    """Build the agent named by ``spec`` for ``env``.

    Parameters
    ----------
    spec : str
        A built-in name (:data:`BUILTIN_AGENTS`, or an alias ``pid``, ``PID-A``, ``PID-B``) or the
        folder of a saved agent.
    env : gymnasium.Env
        The environment the agent will control (controllers read its nominal model).

    Returns
    -------
    Agent
        The controller or loaded residual agent.

    Raises
    ------
    ValueError
        For an unknown name, a missing folder or an invalid saved agent (:func:`agent_folder`,
        :func:`~dhc_bench.agents.loading.load_agent`).
    """
    spec = _canonical(spec)
    if spec == "pid:B":
        return PIDController(env, tuning="B")
    if spec == "pid:A":
        return PIDController(env, tuning="A")
    if spec == "adaptive":
        return AdaptiveController(env)
    if spec == "adaptive:fixed":
        return AdaptiveController(env, adapt=False)
    if spec in REFERENCE_AGENTS:
        return REFERENCE_AGENTS[spec][1](env)
    from .loading import load_agent

    return load_agent(agent_folder(spec), env)


def files_hash(path: str | Path) -> str:
    """SHA-256 over the files of a saved agent (names and contents, sorted, read in chunks).

    The files are those of :func:`~dhc_bench.agents.loading.agent_files` (``agent.json``, its
    weights, the training curve), each checked against its size cap first; anything else in the
    folder is never read.
    """
    from .loading import agent_files

    h = hashlib.sha256()
    root = Path(path)
    for f in agent_files(root):
        h.update(f.name.encode())
        with open(f, "rb") as fh:
            for chunk in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def base_spec(residual: Mapping[str, Any]) -> str:
    """The built-in spec of a residual agent's base (``agent.json``'s ``residual`` block).

    Parameters
    ----------
    residual : mapping
        ``base`` (``"pid"`` or ``"adaptive"``) and ``base_kwargs`` (``{}``, or ``{"tuning": "A"}``
        or ``{"tuning": "B"}`` for ``pid``).

    Returns
    -------
    str
        ``"pid:B"``, ``"pid:A"`` or ``"adaptive"``.

    Raises
    ------
    ValueError
        For base ``"none"`` (a plain agent has no base), or base kwargs that no built-in spec names.
    """
    base, kwargs = residual.get("base"), dict(residual.get("base_kwargs") or {})
    if base == "pid" and set(kwargs) <= {"tuning"} and kwargs.get("tuning", "B") in ("A", "B"):
        return f"pid:{kwargs.get('tuning', 'B')}"
    if base == "adaptive" and not kwargs:
        return "adaptive"
    raise ValueError(
        f"no built-in spec for base {base!r} with base_kwargs {kwargs!r}; allowed: pid (tuning A or B), adaptive"
    )


def agent_card(spec: str) -> dict[str, Any]:
    """What the leaderboard shows of an agent: name, kind, base, observations, knowledge, model hash.

    A saved agent is loaded and validated first (:func:`~dhc_bench.agents.loading.load_actor`:
    ``agent.json``, caps, weights), so a bad folder raises ``ValueError`` naming the problem.

    Parameters
    ----------
    spec : str
        A built-in name or a saved agent's folder.

    Returns
    -------
    dict
        ``name``, ``kind``, ``base``, ``observes``, ``knows``, ``spec``, ``model_hash`` (and
        ``training`` for a saved agent).
    """
    spec = _canonical(spec)
    if spec in BUILTIN_AGENTS:
        return {**BUILTIN_AGENTS[spec], "spec": spec, "model_hash": None}
    from .loading import load_actor

    path = agent_folder(spec)
    _, meta = load_actor(path)
    res = meta["residual"]
    base = res["base"]
    algo = meta["algo"].upper()
    train = dict(meta.get("training") or {})
    steps, env_id, drift = train.get("timesteps", "?"), train.get("env_id", "?"), train.get("drift", "?")
    trained = f"trained {steps} steps on {env_id}, drift {drift}"
    if base == "none":
        name, kind, base_name, knows = f"{algo} (plain RL)", "rl", None, f"nothing of the plant; {trained}"
    else:
        card = BUILTIN_AGENTS[base_spec(res)]
        name, kind, base_name = f"{algo} residual on {card['name']}", "residual", card["name"]
        knows = f"what its base knows ({card['knows']}); {trained}"
        deploy = meta.get("deployment")
        if isinstance(deploy, Mapping) and "authority" in deploy:
            knows += f"; deployed at {deploy['authority']:g}x its training authority (scale {res['scale']:g})"
    observes = list(meta.get("obs_names", [])) + (["a_base"] if res["include_base_action"] else [])
    return {
        "name": name,
        "kind": kind,
        "base": base_name,
        "observes": observes,
        "knows": knows,
        "spec": str(path),
        "model_hash": files_hash(path),
        "training": {"algo": meta["algo"], **train, "residual": res},
    }
