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
from pathlib import Path
from typing import Any

import gymnasium as gym

from .adaptive import AdaptiveController
from .base import Agent
from .pid import PIDController

__all__ = ["BUILTIN_AGENTS", "agent_card", "files_hash", "make_agent"]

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
_ALIASES = {"pid": "pid:B", "PID-B": "pid:B", "PID-A": "pid:A"}


def _canonical(spec: str) -> str:
    return _ALIASES.get(spec, spec)


def make_agent(spec: str, env: gym.Env) -> Agent:
    """Build the agent named by ``spec`` for ``env``.

    :param spec: a built-in name (:data:`BUILTIN_AGENTS`) or the folder of a saved agent.
    :param env: the environment the agent will control (controllers read its nominal model).
    :raises ValueError: for an unknown spec.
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
    path = Path(spec)
    if path.is_dir() and (path / "agent.json").is_file():
        from .loading import load_agent

        return load_agent(path, env)
    raise ValueError(f"unknown agent {spec!r}: use one of {sorted(BUILTIN_AGENTS)} or a saved agent's folder")


def files_hash(path: str | Path) -> str:
    """SHA-256 over the files of a saved agent's folder (names and contents, sorted)."""
    h = hashlib.sha256()
    root = Path(path)
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def agent_card(spec: str) -> dict[str, Any]:
    """What the leaderboard shows of an agent: name, kind, base, observations, knowledge, model hash."""
    spec = _canonical(spec)
    if spec in BUILTIN_AGENTS:
        return {**BUILTIN_AGENTS[spec], "spec": spec, "model_hash": None}
    path = Path(spec)
    if path.is_dir() and (path / "agent.json").is_file():
        import json

        meta = json.loads((path / "agent.json").read_text())
        res = meta.get("residual", {})
        base = res.get("base")
        base_spec = {"pid": "pid:B", "adaptive": "adaptive"}.get(base, base)
        algo = str(meta.get("algo", "rl")).upper()
        train = meta.get("training") or {}
        steps, env_id, drift = train.get("timesteps", "?"), train.get("env_id", "?"), train.get("drift", "?")
        trained = f"trained {steps} steps on {env_id}, drift {drift}"
        if base in (None, "none"):
            name, kind, base_name, knows = f"{algo} (plain RL)", "rl", None, f"nothing of the plant; {trained}"
        else:
            card = BUILTIN_AGENTS[base_spec]
            name, kind, base_name = f"{algo} residual on {card['name']}", "residual", card["name"]
            knows = f"what its base knows ({card['knows']}); {trained}"
        observes = list(meta.get("obs_names", [])) + (["a_base"] if res.get("include_base_action") else [])
        return {
            "name": name,
            "kind": kind,
            "base": base_name,
            "observes": observes,
            "knows": knows,
            "spec": str(path),
            "model_hash": files_hash(path),
            "training": {"algo": meta.get("algo"), **train, "residual": res},
        }
    raise ValueError(f"unknown agent {spec!r}: use one of {sorted(BUILTIN_AGENTS)} or a saved agent's folder")
