"""Agents by name: one table of registered agents, saved-agent folders, and outside ``module:Class`` specs.

An agent **spec** is the string the command line and the leaderboard use to build an agent. It is,
in the order they are tried:

1. a **registered name** (:func:`register`; :func:`registered` lists them):

   ============================  ==============================================================
   spec                          agent
   ============================  ==============================================================
   ``pid:B`` (alias ``pid``)     :class:`~dhc_bench.agents.pid.PIDController`, PID-B gains
   ``pid:A``                     PID-A gains
   ``lqg``                       :class:`~dhc_bench.agents.lqg.LQGController`, a delay-aware LQG
                                 (needs the ``control`` extra)
   ``arc``                       :class:`~dhc_bench.agents.arc.ARCController`, adaptive robust control
   ``pid+ff``                    :class:`~dhc_bench.agents.feedforward.FeedforwardController` (the 0)
   ``adaptive``                  :class:`~dhc_bench.agents.adaptive.AdaptiveController`
   ``adaptive:fixed``            the adaptive law with adaptation off (estimates fixed at 0.5x)
   ``adaptive:v1``               :class:`~dhc_bench.agents.adaptive_servo.AdaptiveServoController`,
                                 the paper's adaptive LuGre compensation engineered for the v1 sensors
   ``pid+ff:tuned``              the same, gains and bands from :func:`dhc_bench.eval.tuning.tune`
   ``adaptive:v1:tuned``,        ``adaptive:v1``, ``lqg``, ``arc`` with the configurations
   ``lqg:tuned``, ``arc:tuned``  :func:`dhc_bench.eval.tuning.tune` chose (records in ``agents/tuned/``)
   ``privileged``                :class:`~dhc_bench.agents.privileged.FrictionPrivilegedController`
                                 (reads the true friction and load; a reference row)
   ``full-information``          :class:`~dhc_bench.agents.privileged.FullInformationController`
                                 (exact sensing, no delay, true friction; a reference row)
   ``oracle``                    :class:`~dhc_bench.agents.oracle.OracleController` (privileged)
   ============================  ==============================================================

2. the **folder of a saved agent** (``agent.json`` + weights), loaded without unpickling;
3. an **outside controller** ``package.module:Class``: a class with SB3's ``predict`` whose
   constructor takes the env (``Class(env)``), imported from the installed packages or the current
   folder. Its card comes from its ``describe()`` (``name``, ``observes``, ``knows``, optionally
   ``kind``) and its model hash is the SHA-256 of its module's source file, so that ``verify``
   notices when the code changed.

A registration holds a ``module:attribute`` factory (called as ``factory(env, **kwargs)``) and the
card fields that are the registry's to say (display ``name``, ``kind``, ``base``, and
``reference``: a reference row is shown on every suite and never ranked, e.g. a privileged
controller). What an agent observes and knows comes from the controller itself, through its
``describe()``, so the card cannot drift from the code. Adding a controller is one
:func:`register` call, here or in a user's own code.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import os
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import gymnasium as gym

from .base import Agent
from .schema import one_line

__all__ = [
    "BUILTIN_AGENTS",
    "CARD_KINDS",
    "ZOO_DIR",
    "Registration",
    "agent_card",
    "agent_folder",
    "base_spec",
    "canonical",
    "card_env",
    "files_hash",
    "is_reference",
    "is_registered",
    "make_agent",
    "register",
    "registered",
    "resolve_class",
]

#: The kinds of agent a card can state: model-based (``fixed``), learned from scratch (``rl``),
#: a learned residual on a base (``residual``).
CARD_KINDS: tuple[str, ...] = ("fixed", "rl", "residual")
#: The card fields a registration states; ``observes`` and ``knows`` come from ``describe()``.
_CARD_FIELDS: frozenset[str] = frozenset({"name", "kind", "base", "reference"})
#: ``package.module:Class`` (dotted identifiers, one colon, an identifier).
_FACTORY_RE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")
#: The env a registered agent is built on to read its ``describe()`` for the card.
_CARD_ENV_ID = "DHC-Step-v1"


@dataclass(frozen=True)
class Registration:
    """One registered agent: its factory, constructor arguments and the registry's card fields.

    Parameters
    ----------
    name : str
        The spec (e.g. ``"pid:B"``).
    factory : str
        ``"package.module:attribute"``, called as ``attribute(env, **kwargs)``.
    card : mapping
        ``name`` (display name), ``kind`` (:data:`CARD_KINDS`), ``base`` (``None`` or a display
        name) and optionally ``reference`` (``True``: shown, never ranked).
    kwargs : mapping
        Constructor keyword arguments.
    aliases : tuple of str
        Other names of the same agent (e.g. ``"pid"`` for ``"pid:B"``).
    env_kwargs : mapping
        Keyword arguments of ``gym.make("DHC-Step-v1", ...)`` for the env its card is read on (and
        the benchmark times it on): empty, or e.g. exact sensing for a reference that needs it.
    """

    name: str
    factory: str
    card: Mapping[str, Any]
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    aliases: tuple[str, ...] = ()
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)


_REGISTRY: dict[str, Registration] = {}
_ALIASES: dict[str, str] = {}
_CARDS: dict[str, Mapping[str, Any]] = {}
#: The registry's card fields of every registered spec, by spec (a read-only view of the table).
BUILTIN_AGENTS: Mapping[str, Mapping[str, Any]] = MappingProxyType(_CARDS)


def register(
    name: str,
    factory: str,
    *,
    card: Mapping[str, Any],
    kwargs: Mapping[str, Any] | None = None,
    aliases: tuple[str, ...] = (),
    env_kwargs: Mapping[str, Any] | None = None,
) -> Registration:
    """Register an agent under ``name`` (and its ``aliases``).

    Parameters
    ----------
    name : str
        The spec, non-empty, printable, without whitespace or a path separator.
    factory : str
        ``"package.module:attribute"``; imported only when the agent is built.
    card : mapping
        ``name`` (display name, required), ``kind`` (one of :data:`CARD_KINDS`, required),
        ``base`` (``None`` or the base's display name, required), ``reference`` (bool, optional).
    kwargs : mapping, optional
        Constructor keyword arguments (``factory(env, **kwargs)``).
    aliases : tuple of str
        Other names of the same agent.
    env_kwargs : mapping, optional
        The env the agent's card is read on, as ``gym.make("DHC-Step-v1", **env_kwargs)``
        (default the registered plant as it is).

    Returns
    -------
    Registration
        The new registration.

    Raises
    ------
    ValueError
        For a name or alias already taken or malformed, a factory not of the form
        ``module:attribute``, or a card with unknown or missing fields.
    """
    for n in (name, *aliases):
        if not isinstance(n, str) or not n or not n.isprintable() or any(c.isspace() or c in "/\\" for c in n):
            raise ValueError(f"agent name must be a non-empty printable string without spaces or slashes, got {n!r}")
        if n in _REGISTRY or n in _ALIASES:
            raise ValueError(f"agent name {n!r} is already registered")
    if not isinstance(factory, str) or not _FACTORY_RE.match(factory):
        raise ValueError(f"factory of {name!r} must be 'package.module:attribute', got {factory!r}")
    unknown = set(card) - _CARD_FIELDS
    if unknown:
        raise ValueError(f"card of {name!r} has unknown field(s) {sorted(unknown)}; allowed: {sorted(_CARD_FIELDS)}")
    missing = {"name", "kind", "base"} - set(card)
    if missing:
        raise ValueError(f"card of {name!r} lacks field(s) {sorted(missing)}")
    if card["kind"] not in CARD_KINDS:
        raise ValueError(f"card kind of {name!r} must be one of {CARD_KINDS}, got {card['kind']!r}")
    reg = Registration(
        name,
        factory,
        MappingProxyType(dict(card)),
        MappingProxyType(dict(kwargs or {})),
        aliases,
        MappingProxyType(dict(env_kwargs or {})),
    )
    _REGISTRY[name] = reg
    _CARDS[name] = reg.card
    for a in aliases:
        _ALIASES[a] = name
    _card_of_registered.cache_clear()
    return reg


def registered() -> list[str]:
    """The registered specs, in registration order (aliases not included)."""
    return list(_REGISTRY)


def card_env(spec: str) -> gym.Env:
    """A new env a registered agent can be built on: ``DHC-Step-v1`` with its registration's ``env_kwargs``.

    Parameters
    ----------
    spec : str
        A registered name or alias.

    Returns
    -------
    gymnasium.Env
        The env (the caller closes it).
    """
    reg = _REGISTRY[canonical(str(spec))]
    return gym.make(_CARD_ENV_ID, **dict(reg.env_kwargs))


def canonical(spec: str) -> str:
    """The registered name ``spec`` stands for (an alias resolved), or ``spec`` itself.

    Parameters
    ----------
    spec : str
        An agent name or alias (``"pid"``, ``"pid+ff:tuned"``), or anything else.

    Returns
    -------
    str
        The registered name of an alias; any other ``spec`` unchanged (registered or not).
    """
    return _ALIASES.get(spec, spec)


def is_registered(spec: str) -> bool:
    """Whether ``spec`` is a registered name or alias.

    Parameters
    ----------
    spec : str
        The agent spec to look up (converted with ``str``).

    Returns
    -------
    bool
        True when ``spec``, or the name its alias stands for, is in the registry.
    """
    return canonical(str(spec)) in _REGISTRY


def is_reference(spec: str) -> bool:
    """Whether ``spec`` is a registered reference row (shown on every suite, never ranked).

    Parameters
    ----------
    spec : str
        The agent spec to look up (converted with ``str``; an alias is resolved).

    Returns
    -------
    bool
        True when it is registered and its card has ``reference: true``; False for an unregistered
        spec.
    """
    reg = _REGISTRY.get(canonical(str(spec)))
    return bool(reg is not None and reg.card.get("reference", False))


#: The shipped agents (``agents/zoo/`` in the repository, ``dhc_bench/agents/zoo/`` installed).
ZOO_DIR: Path = Path(__file__).resolve().parent / "zoo"


def _import_attribute(target: str, spec: str) -> Any:
    """``module:attribute`` imported (the current folder is searched last), or a one-line ValueError."""
    module_name, attr = target.split(":")
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.append(cwd)  # an outside controller in the user's folder; last, so it shadows nothing
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # an outside module may raise anything on import
        raise ValueError(
            f"agent {spec!r}: cannot import module {module_name!r} ({type(exc).__name__}: {one_line(exc)})"
        ) from exc
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ValueError(f"agent {spec!r}: module {module_name!r} has no attribute {attr!r}") from None


def resolve_class(spec: str) -> type:
    """The class an outside spec ``package.module:Class`` names, checked to be a controller class.

    Parameters
    ----------
    spec : str
        ``"package.module:Class"``.

    Returns
    -------
    type
        The class (not yet instantiated).

    Raises
    ------
    ValueError
        One line: the spec is malformed, the module cannot be imported, the attribute is missing,
        or it is not a class with a ``predict`` method (a function or any other object is refused
        before it is called).
    """
    if not _FACTORY_RE.match(spec):
        raise ValueError(f"agent {spec!r} is not of the form 'package.module:Class'")
    obj = _import_attribute(spec, spec)
    if not inspect.isclass(obj):
        raise ValueError(f"agent {spec!r} names a {type(obj).__name__}, not a class ('package.module:Class')")
    if not callable(getattr(obj, "predict", None)):
        raise ValueError(f"agent {spec!r}: class {obj.__name__} has no predict(obs, state, episode_start, ...)")
    return obj


def _is_outside_spec(spec: str) -> bool:
    return bool(_FACTORY_RE.match(spec)) and not is_registered(spec) and not Path(spec).exists()


def agent_folder(spec: str | Path) -> Path:
    """The folder of a saved agent named by ``spec``, checked to exist and to hold ``agent.json``.

    Parameters
    ----------
    spec : str or Path
        A folder path (not a registered name).

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    ValueError
        ``unknown agent ...`` for a bare name that is neither registered nor a folder; ``no such
        folder: ...`` for a path that does not exist; ``not a folder`` / ``no agent.json in ...``.
    """
    path = Path(spec)
    if not path.exists():
        text = str(spec)
        if "/" not in text and "\\" not in text and not text.startswith("."):
            raise ValueError(
                f"unknown agent {text!r}: not one of {registered()}, not a saved agent's folder, "
                "and not a 'package.module:Class'"
            )
        raise ValueError(f"no such folder: {text} (an agent is a registered name or a saved agent's folder)")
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
        A registered name or alias (:func:`registered`), the folder of a saved agent, or an
        outside ``package.module:Class``.
    env : gymnasium.Env
        The environment the agent will control (controllers read its nominal model).

    Returns
    -------
    Agent
        The controller, loaded residual agent, or outside controller.

    Raises
    ------
    ValueError
        For an unknown name, a missing folder, an invalid saved agent
        (:func:`~dhc_bench.agents.loading.load_agent`), or an outside class that cannot be
        imported or built, or whose instance has no ``predict``.
    """
    spec = canonical(str(spec))
    reg = _REGISTRY.get(spec)
    if reg is not None:
        return _import_attribute(reg.factory, spec)(env, **reg.kwargs)
    if _is_outside_spec(spec):
        cls = resolve_class(spec)
        try:
            agent = cls(env)
        except Exception as exc:  # an outside constructor may raise anything
            why = f"{type(exc).__name__}: {one_line(exc)}"
            raise ValueError(f"agent {spec!r}: {cls.__name__}(env) failed ({why})") from exc
        return agent
    from .loading import load_agent

    return load_agent(agent_folder(spec), env)


def files_hash(path: str | Path) -> str:
    """SHA-256 over the files of a saved agent (names and contents, sorted, read in chunks).

    The files are those of :func:`~dhc_bench.agents.loading.agent_files` (``agent.json``, its
    weights, the training curve), each checked against its size cap first; anything else in the
    folder is never read.

    Parameters
    ----------
    path : str or Path
        The agent folder (validated as :func:`~dhc_bench.agents.loading.agent_files` does).

    Returns
    -------
    str
        The hex SHA-256 digest (64 characters).

    Raises
    ------
    ValueError
        For an invalid agent folder, or a file over its size cap.
    """
    from .loading import agent_files

    h = hashlib.sha256()
    root = Path(path)
    for f in agent_files(root):
        h.update(f.name.encode())
        with open(f, "rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
    return h.hexdigest()


def base_spec(residual: Mapping[str, Any]) -> str:
    """The registered spec of a residual agent's base (``agent.json``'s ``residual`` block).

    Parameters
    ----------
    residual : mapping
        ``base`` (``"pid"``, ``"adaptive"``, ``"pid+ff:tuned"`` or ``"adaptive:v1"``) and
        ``base_kwargs`` (``{}``, or ``{"tuning": "A"}``
        or ``{"tuning": "B"}`` for ``pid``).

    Returns
    -------
    str
        ``"pid:B"``, ``"pid:A"``, ``"adaptive"``, ``"pid+ff:tuned"``, ``"adaptive:v1"`` or ``"adaptive:v1:tuned"``.

    Raises
    ------
    ValueError
        For base ``"none"`` (a plain agent has no base), or base kwargs that no registered spec names.
    """
    base, kwargs = residual.get("base"), dict(residual.get("base_kwargs") or {})
    if base == "pid" and set(kwargs) <= {"tuning"} and kwargs.get("tuning", "B") in ("A", "B"):
        return f"pid:{kwargs.get('tuning', 'B')}"
    if base in ("adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned") and not kwargs:
        return str(base)
    raise ValueError(
        f"no built-in spec for base {base!r} with base_kwargs {kwargs!r}; "
        "allowed: pid (tuning A or B), adaptive, pid+ff:tuned, adaptive:v1, adaptive:v1:tuned (no base_kwargs)"
    )


def _described(agent: Any, spec: str) -> dict[str, Any]:
    """``observes`` and ``knows`` from the agent's ``describe()``, checked."""
    describe: Callable[[], Any] | None = getattr(agent, "describe", None)
    info = describe() if callable(describe) else {}
    if not isinstance(info, Mapping):
        raise ValueError(f"agent {spec!r}: describe() must return a dict, got {type(info).__name__}")
    observes = info.get("observes", [])
    if not isinstance(observes, list | tuple) or not all(isinstance(o, str) for o in observes):
        raise ValueError(f"agent {spec!r}: describe()['observes'] must be a list of signal names, got {observes!r}")
    knows = info.get("knows", "not stated")
    if not isinstance(knows, str):
        raise ValueError(f"agent {spec!r}: describe()['knows'] must be a string, got {knows!r}")
    return {"observes": list(observes), "knows": knows, "info": info}


@functools.cache
def _card_of_registered(spec: str) -> tuple[tuple[str, Any], ...]:
    reg = _REGISTRY[spec]
    env = card_env(spec)
    try:
        d = _described(make_agent(spec, env), spec)
    finally:
        env.close()
    card = {
        "name": reg.card["name"],
        "kind": reg.card["kind"],
        "base": reg.card["base"],
        "observes": d["observes"],
        "knows": d["knows"],
    }
    if d["info"].get("privileged"):  # it reads the simulator's truth (its describe() lists what)
        card["privileged"] = True
    if reg.card.get("reference"):
        card["reference"] = True
    return tuple(card.items())


def _source_hash(cls: type) -> str | None:
    try:
        source = inspect.getsourcefile(cls)
    except TypeError:
        return None
    if source is None or not Path(source).is_file():
        return None
    return hashlib.sha256(Path(source).read_bytes()).hexdigest()


def _outside_card(spec: str) -> dict[str, Any]:
    cls = resolve_class(spec)
    env = gym.make(_CARD_ENV_ID)
    try:
        agent = make_agent(spec, env)
        d = _described(agent, spec)
    finally:
        env.close()
    kind = d["info"].get("kind", "fixed")
    if kind not in CARD_KINDS:
        raise ValueError(f"agent {spec!r}: describe()['kind'] must be one of {CARD_KINDS}, got {kind!r}")
    name = d["info"].get("name") or cls.__name__
    if not isinstance(name, str) or not name.strip() or not name.isprintable():
        raise ValueError(f"agent {spec!r}: describe()['name'] must be a non-empty printable string, got {name!r}")
    return {
        "name": name,
        "kind": kind,
        "base": None,
        "observes": d["observes"],
        "knows": d["knows"],
        "spec": spec,
        "model_hash": _source_hash(cls),
    }


def agent_card(spec: str) -> dict[str, Any]:
    """What the leaderboard shows of an agent: name, kind, base, observations, knowledge, model hash.

    A registered agent is built once on ``DHC-Step-v1`` to read its ``describe()`` (cached); a saved
    agent is loaded and validated first (:func:`~dhc_bench.agents.loading.load_actor`:
    ``agent.json``, caps, weights), so a bad folder raises ``ValueError`` naming the problem; an
    outside ``module:Class`` is imported and built (its model hash is its source file's).

    Parameters
    ----------
    spec : str
        A registered name, a saved agent's folder, or ``package.module:Class``.

    Returns
    -------
    dict
        ``name``, ``kind``, ``base``, ``observes``, ``knows``, ``spec``, ``model_hash`` (and
        ``training`` for a saved agent; ``privileged`` for an agent that reads the simulator's
        truth, ``reference`` for a reference row: both only when true).
    """
    spec = canonical(str(spec))
    if spec in _REGISTRY:
        return {**dict(_card_of_registered(spec)), "spec": spec, "model_hash": None}
    if _is_outside_spec(spec):
        return _outside_card(spec)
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
        card = agent_card(base_spec(res))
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


# ----- the registered agents ------------------------------------------------------------------------
register(
    "pid:B",
    "dhc_bench.agents.pid:PIDController",
    kwargs={"tuning": "B"},
    aliases=("pid", "PID-B"),
    card={"name": "PID-B", "kind": "fixed", "base": None},
)
register(
    "pid:A",
    "dhc_bench.agents.pid:PIDController",
    kwargs={"tuning": "A"},
    aliases=("PID-A",),
    card={"name": "PID-A", "kind": "fixed", "base": None},
)
register(
    "adaptive",
    "dhc_bench.agents.adaptive:AdaptiveController",
    card={"name": "adaptive LuGre", "kind": "fixed", "base": None},
)
register(
    "adaptive:fixed",
    "dhc_bench.agents.adaptive:AdaptiveController",
    kwargs={"adapt": False},
    card={"name": "adaptive LuGre (adaptation off)", "kind": "fixed", "base": None},
)
register(
    "adaptive:v1",
    "dhc_bench.agents.adaptive_servo:AdaptiveServoController",
    card={"name": "adaptive LuGre servo (v1 sensors)", "kind": "fixed", "base": None},
)
register(
    "lqg",
    "dhc_bench.agents.lqg:LQGController",
    card={"name": "LQG (delay-aware Kalman filter + LQR)", "kind": "fixed", "base": None},
)
register(
    "arc",
    "dhc_bench.agents.arc:ARCController",
    card={"name": "ARC (adaptive robust control)", "kind": "fixed", "base": None},
)
register(
    "adaptive:v1:tuned",
    "dhc_bench.agents.adaptive_servo:AdaptiveServoController",
    kwargs={"tuned": True},
    card={"name": "adaptive LuGre servo (v1 sensors), tuned", "kind": "fixed", "base": None},
)
register(
    "lqg:tuned",
    "dhc_bench.agents.lqg:LQGController",
    kwargs={"tuned": True},
    card={"name": "LQG (delay-aware Kalman filter + LQR), tuned", "kind": "fixed", "base": None},
)
register(
    "arc:tuned",
    "dhc_bench.agents.arc:ARCController",
    kwargs={"tuned": True},
    card={"name": "ARC (adaptive robust control), tuned", "kind": "fixed", "base": None},
)
register(
    "pid+ff",
    "dhc_bench.agents.feedforward:FeedforwardController",
    card={"name": "PID-B + static feed-forward", "kind": "fixed", "base": None},
)
register(
    "pid+ff:tuned",
    "dhc_bench.agents.feedforward:FeedforwardController",
    kwargs={"tuned": True},
    card={"name": "PID-B + static feed-forward, tuned", "kind": "fixed", "base": None},
)
register(
    "privileged",
    "dhc_bench.agents.privileged:FrictionPrivilegedController",
    card={"name": "friction-privileged pid+ff (not ranked)", "kind": "fixed", "base": None, "reference": True},
)
register(
    "full-information",
    "dhc_bench.agents.privileged:FullInformationController",
    card={"name": "full information (exact sensing, not ranked)", "kind": "fixed", "base": None, "reference": True},
    env_kwargs={"sensing": "ideal", "delay": 0},
)
register(
    "oracle",
    "dhc_bench.agents.oracle:OracleController",
    card={"name": "oracle (privileged, not ranked)", "kind": "fixed", "base": None, "reference": True},
)
