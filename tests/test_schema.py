"""The declarative validator: dotted field names, ranges and allowed values in every message."""

from __future__ import annotations

import math

import pytest

from dhc_bench.agents import schema as s

SCHEMA = s.mapping(
    {
        "seed": s.integer(0, 10),
        "scale": s.number(0.0, 1.0, exclusive_minimum=True, nullable=True),
        "algo": s.string(choices=["ppo", "sac"]),
        "flag": s.boolean(required=False),
        "sizes": s.array(s.integer(1, 4), min_items=2, max_items=3),
        "nested": s.mapping({"freq": s.integer(0), "deep": s.mapping({"name": s.string(pattern="[a-z]+")})}),
        "free": s.mapping(extra=True, required=False),
        "metrics": s.mapping({"n": s.integer(0)}, values=s.number(nullable=True), required=False),
        "device": s.forbidden("is set by the run"),
        "odd": s.anything(check=lambda v: None if v % 2 else "must be odd", required=False),
    }
)
GOOD = {"seed": 3, "scale": 0.5, "algo": "ppo", "sizes": [1, 2], "nested": {"freq": 0, "deep": {"name": "ab"}}}


def _with(**changes):
    d = {**GOOD, "nested": {**GOOD["nested"], "deep": dict(GOOD["nested"]["deep"])}}
    d.update(changes)
    return d


def test_good_document_passes() -> None:
    s.validate(GOOD, SCHEMA, "doc")
    s.validate(_with(scale=None, flag=True, free={"anything": [1]}, odd=3), SCHEMA, "doc")
    s.validate(_with(metrics={"n": 2, "iae": 1e-6, "rms": None}), SCHEMA, "doc")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_with(seed=11), "doc: field 'seed' must be an integer in [0, 10], got 11"),
        (_with(seed=True), "doc: field 'seed' must be an integer in [0, 10], got True"),
        (_with(seed=2.0), "doc: field 'seed' must be an integer in [0, 10], got 2.0"),
        (_with(scale=0.0), "doc: field 'scale' must be a finite number in (0.0, 1.0], got 0.0"),
        (_with(scale=math.inf), "doc: field 'scale' must be a finite number in (0.0, 1.0], got inf"),
        (_with(algo="dqn"), "doc: field 'algo' must be one of ['ppo', 'sac'], got 'dqn'"),
        (_with(flag=1), "doc: field 'flag' must be true or false, got 1"),
        (
            _with(sizes=[1]),
            "doc: field 'sizes' must be a list of 2 to 3 entries, each an integer in [1, 4], got 1 entries",
        ),
        (_with(sizes=[1, 5]), "doc: field 'sizes[1]' must be an integer in [1, 4], got 5"),
        (_with(nested={"freq": -1, "deep": {"name": "a"}}), "doc: field 'nested.freq' must be an integer >= 0, got -1"),
        (_with(nested={"freq": 1, "deep": {"name": "A1"}}), "doc: field 'nested.deep.name' must be a string matching"),
        (_with(nested={"freq": 1}), "doc: field 'nested.deep' is missing"),
        (_with(nested={"freq": 1, "deep": {"name": "a", "x": 1}}), "doc: field 'nested.deep.x' is not allowed here"),
        (_with(bogus=1), "doc: field 'bogus' is not allowed here; allowed: ['algo', 'flag', "),
        (_with(device="cpu"), "doc: field 'device' is set by the run"),
        (_with(odd=2), "doc: field 'odd' must be odd"),
        (_with(metrics={"n": 1, "iae": math.nan}), "doc: field 'metrics.iae' must be a finite number, got nan"),
        (_with(metrics={"n": -1}), "doc: field 'metrics.n' must be an integer >= 0, got -1"),
        ([], "doc: the document must be an object, got []"),
    ],
)
def test_errors_name_the_dotted_field_and_the_allowed_values(data, message: str) -> None:
    with pytest.raises(s.SchemaError) as info:
        s.validate(data, SCHEMA, "doc")
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)


def test_error_exposes_field_and_reason_for_other_formats() -> None:
    with pytest.raises(s.SchemaError) as info:
        s.validate(_with(sizes=[1, 9]), SCHEMA, "entry.json")
    assert (info.value.where, info.value.field) == ("entry.json", "sizes[1]")
    assert info.value.reason == "must be an integer in [1, 4], got 9"
