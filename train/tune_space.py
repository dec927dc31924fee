"""The space file of a study (``dhc-bench tune SPACE.yml``): its schema, its checks, and its configurations.

A *space file* (YAML, beside the sweep files: ``train/sweeps/tune_*.yml``) names a recipe (a sweep
spec without seeds), the hyperparameters to search with their ranges, the budget (trials x agent
steps) and the objective::

    name: tune-ppo-residual-pid          # the study's name (and folder, {out}/{name}/)
    budget:
      trials: 24                         # trials of the study (--n-trials overrides)
      timesteps: 100000                  # agent steps of every trial
      reports: 4                         # the trial trains in this many chunks; pruned between them
    recipe:                              # what a trial trains: a sweep spec without seeds
      algo: ppo
      base: pid
      task: DHC-Tracking-v1
      drift: randomized
      set: {env_kwargs.delay: [1, 2]}
    seed: 0                              # the training seed of every trial
    sampler: {seed: 0, n_startup_trials: 8}        # TPE (optuna.samplers.TPESampler)
    pruner: {n_startup_trials: 4, n_warmup_steps: 0}   # median (optuna.pruners.MedianPruner)
    objective:                           # the validation suite only (never standard or heldout)
      suite: validation
      intermediate: {scenarios: [box_soft, randomized], seeds: [100]}
    space:                               # dotted keys of the run configuration (as --set)
      model.learning_rate: {distribution: float, low: 3.0e-5, high: 1.0e-3, log: true}
      model.n_epochs: {distribution: int, low: 3, high: 20}
      model.policy_kwargs.net_arch: {distribution: categorical, choices: [[64, 64], [128, 128]]}
    start: [{model.learning_rate: 3.0e-4, model.n_epochs: 10}]  # optional: trials run first
    best: {seeds: 10}                    # the sweep file of the best configuration

:func:`load_space` reads and checks it (one line naming the field for an unknown parameter, a
``low`` above its ``high``, an unknown distribution, an objective on another suite).

A point of the space is trained as the run configuration :func:`trial_config` builds (the recipe
with the point's values in its ``set``), and the best one is written as the sweep file
:func:`best_sweep` gives. The study itself is :mod:`dhc_bench.train.tune`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.agents import schema
from dhc_bench.train import config as _config
from dhc_bench.train import sweep_plan as _plan
from dhc_bench.train.tune_cells import OBJECTIVE_SUITE, TEST_SUITES, objective_cells

__all__ = [
    "DISTRIBUTIONS",
    "MAX_REPORTS",
    "MAX_TRIALS",
    "MIN_BEST_SEEDS",
    "TRIAL_SET",
    "Param",
    "TuneSpec",
    "best_sweep",
    "load_space",
    "trial_config",
]

#: The distributions of a searched parameter.
DISTRIBUTIONS: tuple[str, ...] = ("float", "int", "categorical")
#: Keys a space may not search: the study sets them (``seed``, the budget) or they do not change
#: what a run computes.
_STUDY_KEYS: tuple[str, ...] = ("seed", "algo", "task", "base", "drift", "n_timesteps")
_EXECUTION_ONLY: tuple[str, ...] = ("progress_bar", "vec", "checkpoint_freq", "eval")
#: Overrides of every trial's run (not of the best configuration's): no held-out drift evaluation
#: of the run itself (the study scores on validation), no checkpoints, no progress bar. Neither
#: changes the trained weights.
TRIAL_SET: dict[str, Any] = {"eval.scenarios": [], "checkpoint_freq": 0, "progress_bar": False}
_NAME = r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}"
MAX_TRIALS: int = 10_000
MAX_REPORTS: int = 100
MIN_BEST_SEEDS: int = 10


# ----- the space file ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """One searched hyperparameter.

    Attributes
    ----------
    key : str
        Dotted key of the run configuration (as ``dhc-bench train --set KEY=VALUE``).
    distribution : {"float", "int", "categorical"}
        How it is drawn.
    low, high : float or int or None
        The range (``float``, ``int``), ``low < high``; both > 0 with ``log``.
    log : bool
        Drawn on a log scale.
    step : float or int or None
        Discretization step of the range.
    choices : tuple or None
        The values (``categorical``): scalars, or lists (e.g. ``net_arch``), at least two.
    """

    key: str
    distribution: str
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Any, ...] | None = None

    @property
    def encoded(self) -> bool:
        """Whether the choices are stored in Optuna as JSON text (some are lists or mappings)."""
        return self.choices is not None and any(isinstance(c, (list, dict)) for c in self.choices)

    def to_optuna(self) -> Any:
        """The Optuna distribution (``optuna`` imported here)."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

        if self.distribution == "float":
            return FloatDistribution(float(self.low), float(self.high), log=self.log, step=self.step)  # type: ignore[arg-type]
        if self.distribution == "int":
            return IntDistribution(int(self.low), int(self.high), log=self.log, step=int(self.step or 1))  # type: ignore[arg-type]
        assert self.choices is not None
        return CategoricalDistribution([self.encode(c) for c in self.choices])

    def encode(self, value: Any) -> Any:
        """A value as Optuna stores it (JSON text for the choices of an encoded categorical).

        Parameters
        ----------
        value : Any
            A value of the configuration (one of the choices, or a number in the range).

        Returns
        -------
        Any
            The value Optuna stores.
        """
        return json.dumps(value, separators=(",", ":")) if self.encoded else value

    def decode(self, value: Any) -> Any:
        """A value as Optuna stores it, back to the configuration's value.

        Parameters
        ----------
        value : Any
            The value Optuna stores (:meth:`encode`).

        Returns
        -------
        Any
            The configuration's value (an ``int`` or ``float`` for a range).
        """
        if self.encoded:
            return json.loads(value)
        if self.distribution == "int":
            return int(value)
        if self.distribution == "float":
            return float(value)
        return value

    def to_dict(self) -> dict[str, Any]:
        """JSON form (as in the file)."""
        out: dict[str, Any] = {"distribution": self.distribution}
        if self.choices is not None:
            out["choices"] = list(self.choices)
        else:
            out.update(low=self.low, high=self.high, log=self.log)
            if self.step is not None:
                out["step"] = self.step
        return out


@dataclass(frozen=True)
class TuneSpec:
    """A space file, checked (:func:`load_space`).

    Attributes
    ----------
    name : str
        The study's name.
    path : Path
        The file.
    n_trials : int
        Trials of the study.
    timesteps : int
        Agent steps of every trial.
    reports : int
        Chunks of a trial (``reports - 1`` intermediate reports, then the objective).
    recipe : dict
        The sweep spec trained (``algo``, ``base``, ``task``, ``drift``, ``hyperparams``, ``set``).
    seed : int
        Training seed of every trial.
    sampler, pruner : dict
        Keyword arguments of ``TPESampler`` (``seed``, ``n_startup_trials``) and ``MedianPruner``.
    objective : dict
        ``suite`` and the cell filters (``tasks``, ``scenarios``, ``seeds``, ``intermediate``).
    space : dict of str to Param
        The searched parameters, in file order.
    start : list of dict
        Parameters of the trials run first (enqueued when the study is created).
    best : dict
        ``seeds``, ``name``, ``timesteps``, ``out`` of the best configuration's sweep file.
    """

    name: str
    path: Path
    n_trials: int
    timesteps: int
    reports: int
    recipe: dict[str, Any]
    seed: int
    sampler: dict[str, Any]
    pruner: dict[str, Any]
    objective: dict[str, Any]
    space: dict[str, Param]
    start: list[dict[str, Any]] = field(default_factory=list)
    best: dict[str, Any] = field(default_factory=dict)

    @property
    def report_steps(self) -> list[int]:
        """The agent steps after which a trial reports an intermediate value (``reports - 1`` of them)."""
        return [self.timesteps * k // self.reports for k in range(1, self.reports)]

    def fingerprint(self) -> str:
        """SHA-256 (16 hex digits) of everything that decides a trial's result (not ``n_trials``)."""
        data = {
            "recipe": self.recipe,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "reports": self.reports,
            "sampler": self.sampler,
            "pruner": self.pruner,
            "objective": self.objective,
            "space": {k: p.to_dict() for k, p in self.space.items()},
            "start": self.start,
        }
        blob = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def budget_line(self) -> str:
        """The budget in one line: trials x agent steps, and the evaluation per trial."""
        final, inter = objective_cells(self.objective)
        n_out = len(objective_cells(self.objective, keep_shared=True)[0]) - len(final)
        total = self.n_trials * self.timesteps
        return (
            f"budget: {self.n_trials} trials x {self.timesteps:,} agent steps = {total:,} agent steps "
            f"(at most); {self.reports - 1} intermediate report(s) per trial on {len(inter)} validation cells, "
            f"objective on {len(final)} validation cells"
            + (f" ({n_out} left out: episodes of a test suite too)" if n_out else "")
        )


def _positive_int(lo: int, hi: int, required: bool = True) -> schema.Field:
    return schema.integer(lo, hi, required=required)


def _space_file_schema() -> schema.Field:
    cell_filter = {
        "tasks": schema.array(schema.string(), min_items=1, required=False),
        "scenarios": schema.array(schema.string(), min_items=1, required=False),
        "seeds": schema.array(schema.integer(0, _config.MAX_SEED), min_items=1, required=False),
    }
    return schema.mapping(
        {
            "name": schema.string(pattern=_NAME),
            "budget": schema.mapping(
                {
                    "trials": _positive_int(1, MAX_TRIALS),
                    "timesteps": _positive_int(1, _config.MAX_TIMESTEPS),
                    "reports": _positive_int(1, MAX_REPORTS, required=False),
                }
            ),
            "recipe": schema.mapping(
                {
                    "algo": schema.string(choices=_config.ALGOS),
                    "base": schema.string(choices=_config.BASES, required=False),
                    "task": schema.string(required=False),
                    "drift": schema.string(required=False),
                    "hyperparams": schema.string(required=False, nullable=True),
                    "set": schema.mapping(extra=True, required=False),
                }
            ),
            "seed": schema.integer(0, _config.MAX_SEED, required=False),
            "sampler": schema.mapping(
                {
                    "seed": schema.integer(0, _config.MAX_SEED, required=False),
                    "n_startup_trials": schema.integer(0, MAX_TRIALS, required=False),
                },
                required=False,
            ),
            "pruner": schema.mapping(
                {
                    "n_startup_trials": schema.integer(0, MAX_TRIALS, required=False),
                    "n_warmup_steps": schema.integer(0, _config.MAX_TIMESTEPS, required=False),
                    "interval_steps": schema.integer(1, _config.MAX_TIMESTEPS, required=False),
                    "n_min_trials": schema.integer(1, MAX_TRIALS, required=False),
                },
                required=False,
            ),
            "objective": schema.mapping(
                {
                    "suite": schema.string(required=False),
                    **cell_filter,
                    "intermediate": schema.mapping(cell_filter, required=False),
                },
                required=False,
            ),
            "space": schema.mapping(extra=True),
            "start": schema.array(schema.mapping(extra=True), required=False),
            "best": schema.mapping(
                {
                    "seeds": schema.integer(MIN_BEST_SEEDS, _plan.MAX_SEEDS, required=False),
                    "name": schema.string(pattern=_NAME, required=False),
                    "timesteps": schema.integer(1, _config.MAX_TIMESTEPS, required=False),
                    "out": schema.string(required=False),
                },
                required=False,
            ),
        }
    )


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _parse_param(where: str, key: Any, raw: Any) -> Param:
    """One entry of ``space``, checked; errors name ``space.KEY`` and the bad field."""
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise schema.fail(where, f"space.{key}", "must be a dotted key of the run configuration, e.g. model.gamma")
    name = f"space.{key}"
    top = key.split(".")[0]
    if key in _STUDY_KEYS or top in _STUDY_KEYS:
        raise schema.fail(where, name, "is set by the study (seed, budget, recipe), not searched")
    if top in _EXECUTION_ONLY:
        raise schema.fail(where, name, "does not change what a run computes; search a hyperparameter")
    if not isinstance(raw, dict):
        raise schema.fail(where, name, f"must be a mapping with a 'distribution' ({', '.join(DISTRIBUTIONS)})")
    dist = raw.get("distribution")
    if dist not in DISTRIBUTIONS:
        raise schema.fail(where, f"{name}.distribution", f"must be one of {list(DISTRIBUTIONS)}, got {dist!r}")
    allowed = {"distribution", "choices"} if dist == "categorical" else {"distribution", "low", "high", "log", "step"}
    for k in raw:
        if k not in allowed:
            raise schema.fail(
                where, f"{name}.{k}", f"is not a field of a {dist} distribution (allowed: {sorted(allowed)})"
            )
    if dist == "categorical":
        return _parse_choices(where, key, raw)
    return _parse_range(where, key, dist, raw)


def _parse_choices(where: str, key: str, raw: Mapping[str, Any]) -> Param:
    name = f"space.{key}"
    choices = raw.get("choices")
    if not isinstance(choices, list) or len(choices) < 2:
        raise schema.fail(where, f"{name}.choices", f"must list at least two values, got {choices!r}")
    texts = [json.dumps(c, sort_keys=True) for c in choices]
    if len(set(texts)) != len(texts):
        raise schema.fail(where, f"{name}.choices", f"must be distinct, got {choices!r}")
    return Param(key, "categorical", choices=tuple(choices))


def _parse_range(where: str, key: str, dist: str, raw: Mapping[str, Any]) -> Param:
    name = f"space.{key}"
    num = _is_int if dist == "int" else _is_num
    kind = "an integer" if dist == "int" else "a finite number"
    for k in ("low", "high"):
        if k not in raw:
            raise schema.fail(where, f"{name}.{k}", "is required")
        if not num(raw[k]):
            raise schema.fail(where, f"{name}.{k}", f"must be {kind}, got {raw[k]!r}")
    low, high = raw["low"], raw["high"]
    if not low < high:
        raise schema.fail(where, name, f"low ({low!r}) must be below high ({high!r})")
    log = raw.get("log", False)
    if not isinstance(log, bool):
        raise schema.fail(where, f"{name}.log", f"must be true or false, got {log!r}")
    if log and low <= 0:
        raise schema.fail(where, f"{name}.low", f"must be > 0 on a log scale, got {low!r}")
    step = raw.get("step")
    if step is not None:
        if not num(step) or step <= 0:
            raise schema.fail(where, f"{name}.step", f"must be {kind} > 0, got {step!r}")
        if log:
            raise schema.fail(where, f"{name}.step", "cannot be combined with log: true")
    return Param(key, dist, low, high, log, step)


def _filter_values(where: str, name: str, values: Any, allowed: Sequence[Any]) -> None:
    for v in values:
        if v not in allowed:
            raise schema.fail(where, name, f"{v!r} is not in the {OBJECTIVE_SUITE} suite (allowed: {list(allowed)})")


def _check_objective(where: str, objective: Mapping[str, Any]) -> None:
    suite = objective.get("suite", OBJECTIVE_SUITE)
    if suite in TEST_SUITES:
        raise schema.fail(
            where,
            "objective.suite",
            f"{suite!r} is a test suite and never enters tuning; a study is scored on {OBJECTIVE_SUITE!r} only",
        )
    if suite != OBJECTIVE_SUITE:
        raise schema.fail(
            where, "objective.suite", f"must be {OBJECTIVE_SUITE!r} (the only tuning suite), got {suite!r}"
        )
    from dhc_bench.eval.suite import get_suite

    s = get_suite(OBJECTIVE_SUITE)
    tasks = sorted({c.task for c in s.cells()})
    for prefix, block in (("objective", objective), ("objective.intermediate", objective.get("intermediate") or {})):
        _filter_values(where, f"{prefix}.tasks", block.get("tasks") or (), tasks)
        _filter_values(where, f"{prefix}.scenarios", block.get("scenarios") or (), s.scenarios)
        _filter_values(where, f"{prefix}.seeds", block.get("seeds") or (), s.random_seeds)
    final, inter = objective_cells(objective)
    if not final:
        raise schema.fail(where, "objective", "selects no validation cell that is not also an episode of a test suite")
    if not inter:
        raise schema.fail(where, "objective.intermediate", "selects no cell of the validation suite")


def load_space(path: str | Path) -> TuneSpec:
    """Read and check a space file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The YAML file.

    Returns
    -------
    TuneSpec
        The checked study. Every parameter is checked against the run configuration at its
        range's ends (and at every choice) by building the trial's configuration, so that an
        unknown key or a value the configuration refuses fails here, in one line naming it.

    Raises
    ------
    ValueError
        One line naming the file and the field (``SchemaError`` is a ``ValueError``).
    """
    p = Path(path)
    data = _config.load_yaml(p, "space file")
    where = p.name
    schema.validate(data, _space_file_schema(), where)
    space = {}
    for key, raw in (data.get("space") or {}).items():
        space[key] = _parse_param(where, key, raw)
    if not space:
        raise schema.fail(where, "space", "must name at least one parameter to search")
    recipe = dict(data["recipe"])
    fixed = set((recipe.get("set") or {}).keys())
    for key in space:
        if key in fixed:
            raise schema.fail(where, f"space.{key}", "is also fixed in recipe.set; keep one of them")
    objective = dict(data.get("objective") or {})
    objective.setdefault("suite", OBJECTIVE_SUITE)
    _check_objective(where, objective)
    spec = TuneSpec(
        name=data["name"],
        path=p,
        n_trials=data["budget"]["trials"],
        timesteps=data["budget"]["timesteps"],
        reports=data["budget"].get("reports", 4),
        recipe=recipe,
        seed=data.get("seed", 0),
        sampler=dict(data.get("sampler") or {}),
        pruner=dict(data.get("pruner") or {}),
        objective=objective,
        space=space,
        start=[dict(s) for s in data.get("start") or []],
        best=dict(data.get("best") or {}),
    )
    if spec.reports > 1 and spec.timesteps // spec.reports < 1:
        raise schema.fail(where, "budget.reports", f"leaves chunks of no agent step ({spec.timesteps} steps)")
    # every parameter at its ends (and every choice), alone, against the run configuration
    for key, prm in space.items():
        values = list(prm.choices) if prm.choices is not None else [prm.low, prm.high]
        for value in values:
            try:
                trial_config(spec, {key: value}, ".")
            except ValueError as exc:
                why = re.sub(r"^spec '[^']*': ", "", schema.one_line(exc, 400))
                if "is not allowed here" in why:
                    raise schema.fail(
                        where, f"space.{key}", f"is not a parameter of the run configuration ({why})"
                    ) from None
                raise schema.fail(where, f"space.{key}", f"value {value!r} is refused ({why})") from None
    for i, point in enumerate(spec.start):
        for key, value in point.items():
            if key not in space:
                raise schema.fail(where, f"start[{i}].{key}", f"is not a parameter of the space ({sorted(space)})")
            _check_in(where, f"start[{i}].{key}", space[key], value)
        try:
            trial_config(spec, point, ".")
        except ValueError as exc:
            why = re.sub(r"^spec '[^']*': ", "", schema.one_line(exc, 400))
            raise schema.fail(where, f"start[{i}]", f"is refused ({why})") from None
    return spec


def _check_in(where: str, name: str, prm: Param, value: Any) -> None:
    if prm.choices is not None:
        if json.dumps(value, sort_keys=True) not in {json.dumps(c, sort_keys=True) for c in prm.choices}:
            raise schema.fail(where, name, f"must be one of {list(prm.choices)}, got {value!r}")
        return
    ok = (_is_int(value) if prm.distribution == "int" else _is_num(value)) and prm.low <= value <= prm.high
    if not ok:
        raise schema.fail(where, name, f"must be in [{prm.low}, {prm.high}], got {value!r}")


# ----- configurations ----------------------------------------------------------------------------
def _spec_of(spec: TuneSpec, params: Mapping[str, Any], seeds: Any, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The sweep spec of a configuration: the recipe with ``params`` (and ``extra``) in its ``set``."""
    r = spec.recipe
    out: dict[str, Any] = {"algo": r["algo"], "seeds": seeds}
    for k in ("base", "task", "drift", "hyperparams"):
        if r.get(k) is not None:
            out[k] = r[k]
    out["set"] = {**copy.deepcopy(r.get("set") or {}), **copy.deepcopy(dict(params)), **copy.deepcopy(dict(extra))}
    return out


def trial_config(spec: TuneSpec, params: Mapping[str, Any], out: str | Path) -> dict[str, Any]:
    """The run configuration of a trial: the recipe, its parameters, the study's seed and budget.

    Built as :func:`dhc_bench.train.sweep_plan.plan_runs` builds a sweep's (the best
    configuration's sweep file trains the same configuration at its seeds), with
    :data:`TRIAL_SET` added (no held-out drift evaluation, checkpoints or progress bar: the same
    weights, less time).

    Parameters
    ----------
    spec : TuneSpec
        The study.
    params : mapping
        ``{dotted key: value}`` of the trial (configuration values, not Optuna's encoding).
    out : str or Path
        Root of the trial's run folder.

    Returns
    -------
    dict
        The validated configuration (raises ``ValueError`` naming the field otherwise).
    """
    sweep = {"specs": [{**_spec_of(spec, params, [spec.seed], TRIAL_SET), "timesteps": spec.timesteps}]}
    return _plan.plan_runs(sweep, out, max_runs=1)[0].cfg


def best_sweep(spec: TuneSpec, params: Mapping[str, Any], header: str = "") -> str:
    """The text of the sweep file that trains ``params`` at the file's ``best.seeds`` (default 10).

    Parameters
    ----------
    spec : TuneSpec
        The study.
    params : mapping
        The configuration's values (``{dotted key: value}``).
    header : str
        Comment lines put first (each without its ``#``).

    Returns
    -------
    str
        YAML that :func:`dhc_bench.train.sweep_plan.load_sweep` and ``plan_runs`` accept.
    """
    import yaml

    b = spec.best
    body = _spec_of(spec, params, int(b.get("seeds", MIN_BEST_SEEDS)), {})
    body = {"name": b.get("name") or f"{spec.name}-best", **body, "timesteps": int(b.get("timesteps", spec.timesteps))}
    doc = {"name": b.get("name") or f"{spec.name}-best", "out": b.get("out", "runs"), "specs": [body]}
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return lines + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
