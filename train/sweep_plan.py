"""The sweep file of ``dhc-bench sweep``: its schema, its loading and the runs it plans.

:func:`load_sweep` reads and validates a sweep file (:func:`sweep_schema`); :func:`plan_runs`
expands its specs (``defaults`` merged in, ``grid`` points as specs of their own) into one
:class:`RunPlan` per spec and seed, each configuration built and validated by
:func:`dhc_bench.train.config.build_config`. :mod:`dhc_bench.train.sweep` describes the file
and re-exports these names.
"""

from __future__ import annotations

import copy
import itertools
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.agents import schema
from dhc_bench.train import config as _config

__all__ = [
    "GRID_KEYS",
    "MAX_RUNS",
    "MAX_RUNS_LIMIT",
    "MAX_SEEDS",
    "SPEC_KEYS",
    "RunPlan",
    "count_runs",
    "load_sweep",
    "plan_runs",
    "sweep_schema",
]

#: Keys of a spec (besides ``grid``).
SPEC_KEYS: tuple[str, ...] = ("name", "algo", "base", "task", "drift", "seeds", "timesteps", "hyperparams", "set")
#: Keys a grid may sweep directly (plus any ``set.KEY``).
GRID_KEYS: tuple[str, ...] = ("algo", "base", "task", "drift", "timesteps", "hyperparams")
#: Largest number of seeds of one spec; runs of one sweep unless ``max_runs`` (``--max-runs``) says
#: more, and the most ``max_runs`` may say. The count is taken from the file before any run is
#: planned, so a sweep over the cap is refused at once.
MAX_SEEDS: int = 1000
MAX_RUNS: int = 1000
MAX_RUNS_LIMIT: int = 100_000


@dataclass(frozen=True)
class RunPlan:
    """One training run of a sweep: its spec, seed, validated configuration and folder."""

    spec: str
    seed: int
    cfg: dict[str, Any] = field(repr=False)
    run_hash: str
    run_dir: Path


def _seeds_rule(value: Any) -> str | None:
    if isinstance(value, int) and not isinstance(value, bool):
        return None if 1 <= value <= MAX_SEEDS else f"must be a count in [1, {MAX_SEEDS}], got {value}"
    if isinstance(value, list) and 1 <= len(value) <= MAX_SEEDS:
        ok = all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= _config.MAX_SEED for s in value)
        if ok and len(set(value)) == len(value):
            return None
    return f"must be a count or a list of distinct seeds in [0, {_config.MAX_SEED}], got {value!r}"


def _grid_rule(value: Any) -> str | None:
    if not isinstance(value, dict) or not value:
        return f"must be a mapping of keys to lists, got {value!r}"
    for k, v in value.items():
        if not (k in GRID_KEYS or (isinstance(k, str) and k.startswith("set.") and len(k) > 4)):
            return f"key {k!r} is not one of {list(GRID_KEYS)} or set.KEY"
        if not isinstance(v, list) or not v:
            return f"key {k!r} must list at least one value, got {v!r}"
    return None


def _spec_schema(required: bool, present: bool = True) -> schema.Field:
    return schema.mapping(
        {
            "name": schema.string(pattern=r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}", required=False),
            "algo": schema.string(choices=_config.ALGOS, required=required),
            "base": schema.string(choices=_config.BASES, required=False),
            "task": schema.string(required=False),
            "drift": schema.string(required=False),
            "seeds": schema.anything(check=_seeds_rule, required=required, nullable=False),
            "timesteps": schema.integer(1, _config.MAX_TIMESTEPS, required=False, nullable=True),
            "hyperparams": schema.string(required=False, nullable=True),
            "set": schema.mapping(extra=True, required=False),
            "grid": schema.anything(check=_grid_rule, required=False, nullable=False),
        },
        required=present,
    )


def sweep_schema() -> schema.Field:
    """The schema of a sweep file (:mod:`dhc_bench.agents.schema`)."""
    return schema.mapping(
        {
            "name": schema.string(pattern=r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}", required=False),
            "out": schema.string(required=False),
            "defaults": _spec_schema(required=False, present=False),
            "specs": schema.array(schema.anything(nullable=False), min_items=1),
        }
    )


def load_sweep(path: str | Path) -> dict[str, Any]:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : str or Path
        The YAML file.

    Returns
    -------
    dict
        Its content (``defaults`` filled in as ``{}`` if absent).
    """
    p = Path(path)
    data = _config.load_yaml(p, "sweep file")  # size, depth, duplicate keys and aliases checked
    where = p.name
    schema.validate(data, sweep_schema(), where)
    defaults = data.get("defaults") or {}
    for i, spec in enumerate(data["specs"]):
        if not isinstance(spec, dict):
            raise schema.fail(where, f"specs[{i}]", f"must be a mapping, got {spec!r}")
        merged = {**defaults, **spec}
        schema.validate(merged, _spec_schema(required=True), f"{where} specs[{i}]")
    return {**data, "defaults": defaults}


def _nested(dotted: Mapping[str, Any]) -> dict[str, Any]:
    """``{"model.learning_rate": 1e-4}`` -> ``{"model": {"learning_rate": 1e-4}}`` (nested values merged)."""
    out: dict[str, Any] = {}
    for key, value in dotted.items():
        node, last = _config.dotted_slot(out, key, str(key), "set", "key")
        if isinstance(value, Mapping) and isinstance(node.get(last), dict):
            node[last] = _config.deep_merge(node[last], value)
        else:
            node[last] = copy.deepcopy(value)
    return out


def _label(value: Any) -> str:
    return json.dumps(value, separators=(",", ":")) if not isinstance(value, str) else value


def _expand(spec: Mapping[str, Any], index: int) -> Iterator[tuple[str, dict[str, Any]]]:
    """The grid points of a (merged) spec: ``(name, spec without grid)``."""
    base_name = spec.get("name") or f"{spec['algo']}-{spec.get('base', 'pid')}-{index}"
    grid = spec.get("grid") or {}
    keys = sorted(grid)
    for values in itertools.product(*(grid[k] for k in keys)):
        point = {k: v for k, v in spec.items() if k != "grid"}
        point["set"] = dict(point.get("set") or {})
        for k, v in zip(keys, values, strict=True):
            if k.startswith("set."):
                point["set"][k[4:]] = v
            else:
                point[k] = v
        label = ",".join(f"{k.removeprefix('set.')}={_label(v)}" for k, v in zip(keys, values, strict=True))
        yield (f"{base_name}[{label}]" if keys else base_name), point


def _n_seeds(seeds: Any) -> int:
    return seeds if isinstance(seeds, int) else len(seeds)


def count_runs(sweep: Mapping[str, Any]) -> int:
    """The number of runs of a sweep (:func:`load_sweep`), from its grids and seeds, without expanding them.

    Parameters
    ----------
    sweep : mapping
        A validated sweep.

    Returns
    -------
    int
        The sum over specs of (grid points) x (seeds).
    """
    defaults = sweep.get("defaults") or {}
    total = 0
    for raw in sweep["specs"]:
        merged = {**defaults, **raw}
        points = 1
        for values in (merged.get("grid") or {}).values():
            points *= len(values)
        total += points * _n_seeds(merged["seeds"])
    return total


def plan_runs(sweep: Mapping[str, Any], out: str | Path, max_runs: int = MAX_RUNS) -> list[RunPlan]:
    """Every run of a sweep, its configuration built and validated, in file order.

    Parameters
    ----------
    sweep : mapping
        A sweep (:func:`load_sweep`).
    out : str or Path
        Root of the run folders.
    max_runs : int
        The most runs planned (default :data:`MAX_RUNS`, at most :data:`MAX_RUNS_LIMIT`): a sweep
        with more (:func:`count_runs`, before any expansion) is refused.

    Returns
    -------
    list of RunPlan
        One per (spec, seed); raises ``ValueError`` naming the spec for a bad configuration, two
        specs of the same name, or two runs of the same configuration.
    """
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or not 1 <= max_runs <= MAX_RUNS_LIMIT:
        raise ValueError(f"--max-runs must be an integer in [1, {MAX_RUNS_LIMIT}], got {max_runs!r}")
    n_runs = count_runs(sweep)
    if n_runs > max_runs:
        raise ValueError(
            f"the sweep has {n_runs} runs (grid points x seeds), more than the cap of {max_runs}; "
            f"pass --max-runs N (up to {MAX_RUNS_LIMIT}) to plan it"
        )
    defaults = sweep.get("defaults") or {}
    plans: list[RunPlan] = []
    names: set[str] = set()
    hashes: dict[str, str] = {}
    for i, raw in enumerate(sweep["specs"]):
        merged = {**defaults, **raw, "set": {**(defaults.get("set") or {}), **(raw.get("set") or {})}}
        for name, point in _expand(merged, i):
            if name in names:
                raise ValueError(f"specs[{i}]: spec name {name!r} is used twice")
            names.add(name)
            seeds = point["seeds"]
            seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
            for seed in seeds:
                try:
                    cfg = _config.build_config(
                        point["algo"],
                        point.get("task", "DHC-Tracking-v0"),
                        point.get("base", "pid"),
                        point.get("drift", "random"),
                        seed,
                        timesteps=point.get("timesteps"),
                        overrides=_nested(point.get("set") or {}),
                        hyperparams=point.get("hyperparams"),
                    )
                except ValueError as exc:
                    raise ValueError(f"spec {name!r}: {' '.join(str(exc).split())}") from None
                h = _config.run_hash(cfg)
                if h in hashes:
                    raise ValueError(f"spec {name!r} seed {seed} is the same run as one of spec {hashes[h]!r}")
                hashes[h] = name
                plans.append(RunPlan(name, seed, cfg, h, _config.run_dir_for(cfg, out)))
    return plans
