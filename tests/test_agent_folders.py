"""Saved agent folders: caps checked before anything is allocated or read, one validator, clear errors."""

from __future__ import annotations

import hashlib
import json
import shutil
import struct
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dhc_env  # noqa: F401  (registers the IDs)
from dhc_bench.agents import loading
from dhc_bench.agents.loading import (
    MAX_LAYER_WIDTH,
    MAX_PARAMETERS,
    MLPActor,
    load_agent,
    read_agent_json,
    read_safetensors,
    read_safetensors_header,
    write_safetensors,
)
from dhc_bench.agents.registry import ZOO_DIR, agent_card, make_agent

ZOO_AGENTS = sorted(p for p in ZOO_DIR.iterdir() if (p / "agent.json").is_file())


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A copy of a shipped agent (PPO residual on PID-B)."""
    out = tmp_path / "agent"
    shutil.copytree(ZOO_DIR / "ppo_pid_s0", out)
    return out


def _meta(folder: Path) -> dict:
    return json.loads((folder / "agent.json").read_text())


def _write_meta(folder: Path, meta: dict) -> None:
    (folder / "agent.json").write_text(json.dumps(meta))


def _write_agent(folder: Path, layer_sizes: list[int], tensors: dict, activation: str = "tanh") -> None:
    """Replace the folder's weights and architecture (with a matching SHA-256)."""
    write_safetensors(folder / "policy.safetensors", tensors)
    meta = _meta(folder)
    meta["architecture"].update(layer_sizes=layer_sizes, activation=activation)
    meta["obs_dim"] = layer_sizes[0]
    meta["weights"]["sha256"] = hashlib.sha256((folder / "policy.safetensors").read_bytes()).hexdigest()
    _write_meta(folder, meta)


def _raw_safetensors(path: Path, header: dict, data: bytes) -> None:
    h = json.dumps(header).encode()
    path.write_bytes(struct.pack("<Q", len(h)) + h + data)


@pytest.fixture
def no_torch_allocation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a torch layer is built."""
    from torch import nn

    def forbidden(*args, **kwargs):
        raise AssertionError("a torch layer was allocated before the agent folder was validated")

    monkeypatch.setattr(nn.Linear, "__init__", forbidden)


# ----- shipped agents --------------------------------------------------------------------------------
@pytest.mark.parametrize("path", ZOO_AGENTS, ids=[p.name for p in ZOO_AGENTS])
def test_every_zoo_agent_loads_and_acts(path: Path, one_torch_thread: None) -> None:
    env = gym.make("DHC-Step-v0")
    obs, _ = env.reset(seed=0)
    agent = make_agent(str(path), env)
    a, _ = agent.predict(obs, episode_start=np.array([True]))
    assert a.shape == (1,) and np.isfinite(a).all()
    card = agent_card(str(path))
    assert card["model_hash"] and card["kind"] in ("residual", "rl")


def test_zoo_card_names_match_the_shipped_entries() -> None:
    assert agent_card(str(ZOO_DIR / "ppo_pid_s0"))["name"] == "PPO residual on PID-B"
    assert agent_card(str(ZOO_DIR / "ppo_adaptive_s0"))["name"] == "PPO residual on adaptive LuGre"
    assert agent_card(str(ZOO_DIR / "ppo_none_s0"))["name"] == "PPO (plain RL)"


# ----- caps before allocation ---------------------------------------------------------------------
def test_huge_layers_are_refused_before_anything_is_allocated_or_read(folder: Path, no_torch_allocation) -> None:
    # used to make torch allocate 14.4 GB before the weights were looked at
    meta = _meta(folder)
    meta["architecture"]["layer_sizes"] = [8, 60000, 60000, 1]
    _write_meta(folder, meta)
    (folder / "policy.safetensors").unlink()  # the error must come from agent.json alone
    t0 = time.perf_counter()
    with pytest.raises(
        ValueError, match=rf"architecture\.layer_sizes\[1\]' must be an integer in \[1, {MAX_LAYER_WIDTH}\]"
    ):
        load_agent(folder)
    with pytest.raises(ValueError, match=r"architecture\.layer_sizes\[1\]"):
        agent_card(str(folder))
    assert time.perf_counter() - t0 < 5.0


def test_parameter_count_is_capped(folder: Path, no_torch_allocation) -> None:
    meta = _meta(folder)
    meta["architecture"]["layer_sizes"] = [8, 1024, 1024, 1024, 1]
    _write_meta(folder, meta)
    with pytest.raises(
        ValueError, match=rf"layer_sizes' gives \d+ parameters, more than the limit of {MAX_PARAMETERS}"
    ):
        read_agent_json(folder)


def test_layer_count_is_capped(folder: Path, no_torch_allocation) -> None:
    meta = _meta(folder)
    meta["architecture"]["layer_sizes"] = [8, *[4] * 9, 1]
    _write_meta(folder, meta)
    with pytest.raises(ValueError, match=r"architecture\.layer_sizes' must be a list of 2 to 9 entries"):
        read_agent_json(folder)


def test_mlp_actor_refuses_huge_layers_itself(no_torch_allocation) -> None:
    with pytest.raises(ValueError, match=r"layer_sizes must be 2 to 9 integers in \[1, 1024\]"):
        MLPActor([8, 60000, 60000, 1], "tanh", "clip", {})


def test_huge_agent_json_is_not_read(folder: Path) -> None:
    (folder / "agent.json").write_bytes(b" " * (loading.MAX_AGENT_JSON_BYTES + 1))
    with pytest.raises(ValueError, match="larger than the limit"):
        read_agent_json(folder)


def test_huge_weights_file_is_refused_without_reading_it(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # used to be read whole, twice (SHA-256, then the data)
    path = folder / "policy.safetensors"
    with open(path, "r+b") as f:
        f.truncate(5 * 1024**3)  # sparse: 5 GB on paper, nothing on disk
    monkeypatch.setattr(loading, "read_safetensors_data", lambda *a: pytest.fail("the weights data was read"))
    read_bytes = Path.read_bytes

    def guarded(self: Path) -> bytes:
        if self.suffix == ".safetensors":
            pytest.fail(f"{self} was read whole")
        return read_bytes(self)

    monkeypatch.setattr(Path, "read_bytes", guarded)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"policy\.safetensors: file of 5368709120 bytes is larger than"):
        load_agent(folder)
    assert time.perf_counter() - t0 < 5.0


# ----- the safetensors header, read alone and checked first --------------------------------------------
def test_header_shapes_are_checked_against_the_architecture_before_the_data(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    tensors, _ = read_safetensors(folder / "policy.safetensors")
    tensors["layers.1.weight"] = tensors["layers.1.weight"][:32]
    tensors["layers.1.bias"] = tensors["layers.1.bias"][:32]
    _write_agent(folder, [8, 64, 64, 1], tensors)
    monkeypatch.setattr(loading, "read_safetensors_data", lambda *a: pytest.fail("the weights data was read"))
    with pytest.raises(
        ValueError, match=r"layers\.1\.weight has shape \(32, 64\), architecture\.layer_sizes needs \(64, 64\)"
    ):
        load_agent(folder)


def test_header_with_missing_tensor_is_refused(folder: Path) -> None:
    tensors, _ = read_safetensors(folder / "policy.safetensors")
    del tensors["layers.2.bias"]
    _write_agent(folder, [8, 64, 64, 1], tensors)
    with pytest.raises(ValueError, match=r"missing \['layers\.2\.bias'\]"):
        load_agent(folder)


def test_non_float32_dtype_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "x.safetensors"
    _raw_safetensors(path, {"w": {"dtype": "F16", "shape": [2], "data_offsets": [0, 4]}}, b"\0" * 4)
    with pytest.raises(ValueError, match=r"tensor 'w' must have dtype F32"):
        read_safetensors_header(path)


@pytest.mark.parametrize(
    ("header", "nbytes", "match"),
    [
        ({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 4]}}, 8, "do not fit shape"),
        ({"a": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}}, 8, "hole or overlap"),
        (
            {
                "a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
                "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]},
            },
            12,
            "hole or overlap",
        ),
        ({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}}, 8, "cover 4 bytes, but the file holds 8"),
        ({"a": {"dtype": "F32", "shape": [-1], "data_offsets": [0, 4]}}, 4, "bad shape"),
        ({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0]}}, 4, "bad data_offsets"),
    ],
)
def test_bad_offsets_are_refused(tmp_path: Path, header: dict, nbytes: int, match: str) -> None:
    path = tmp_path / "x.safetensors"
    _raw_safetensors(path, header, b"\0" * nbytes)
    with pytest.raises(ValueError, match=match):
        read_safetensors(path)


def test_header_length_beyond_the_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "x.safetensors"
    path.write_bytes(struct.pack("<Q", 10**12) + b"{}")
    with pytest.raises(ValueError, match="bad safetensors header length"):
        read_safetensors_header(path)


# ----- non-finite weights and actions -----------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_weights_are_caught_at_load(folder: Path, bad: float) -> None:
    tensors, _ = read_safetensors(folder / "policy.safetensors")
    tensors["layers.1.weight"][3, 5] = bad
    _write_agent(folder, [8, 64, 64, 1], tensors)
    with pytest.raises(ValueError, match=r"weights layers\.1\.weight hold non-finite values"):
        load_agent(folder)


def _overflowing_weights() -> dict:
    big = np.float32(3e38)
    return {
        "layers.0.weight": np.full((2, 8), big, np.float32),
        "layers.0.bias": np.zeros(2, np.float32),
        "layers.1.weight": np.array([[big, -big]], np.float32),
        "layers.1.bias": np.zeros(1, np.float32),
    }


def test_finite_weights_giving_nan_actions_are_caught_at_load(folder: Path) -> None:
    # used to give a NaN action that aborted an evaluation in the middle of the suite
    _write_agent(folder, [8, 2, 1], _overflowing_weights(), activation="relu")
    with pytest.raises(ValueError, match="NaN actions on probe observations"):
        load_agent(folder)
    with pytest.raises(ValueError, match="NaN actions"):
        agent_card(str(folder))


def test_actor_refuses_to_return_a_nan_action() -> None:
    actor = MLPActor([8, 2, 1], "relu", "clip", _overflowing_weights())
    obs = np.zeros((1, 8), np.float32)
    assert actor(obs)[0, 0] == 0.0
    obs[0, 0] = 1.0
    with pytest.raises(ValueError, match="output is not finite"):
        actor(obs)


# ----- one validator, used by agent_card too -------------------------------------------------------
@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda m: m.update(residual="pid"), r"field 'residual' must be an object"),
        (lambda m: m.pop("residual"), r"field 'residual' is missing"),
        (lambda m: m.update(training=5), r"field 'training' must be an object"),
        (lambda m: m.update(obs_names="error"), r"field 'obs_names' must be a list"),
        (lambda m: m.update(algo=None), r"field 'algo' must be one of \['ppo', 'sac', 'td3', 'recurrent-ppo'\]"),
        (lambda m: m["residual"].update(base="lqr"), r"field 'residual\.base' must be one of"),
        (lambda m: m["residual"].update(scale=float("nan")), r"field 'residual\.scale' must be a finite number"),
        (lambda m: m["architecture"].update(layer_sizes=[8, True, 1]), r"layer_sizes\[1\]' must be an integer"),
        (lambda m: m.clear(), r"field 'format' is missing"),
    ],
)
def test_agent_card_validates_like_load_agent(folder: Path, mutate, match: str) -> None:
    # agent_card used to read agent.json unvalidated: KeyError / AttributeError on a bad folder
    meta = _meta(folder)
    mutate(meta)
    _write_meta(folder, meta)
    with pytest.raises(ValueError, match=match):
        agent_card(str(folder))
    with pytest.raises(ValueError, match=match):
        load_agent(folder)


@pytest.mark.parametrize("text", ["[]", '"agent"', "{", "\xff"])
def test_agent_json_that_is_not_an_object(folder: Path, text: str) -> None:
    (folder / "agent.json").write_text(text, encoding="latin-1")
    with pytest.raises(ValueError, match=r"agent\.json: (the document must be an object|not valid JSON)"):
        agent_card(str(folder))


# ----- missing folders -----------------------------------------------------------------------------
def test_missing_folder_says_no_such_folder(tmp_path: Path) -> None:
    # used to be reported as "unknown agent"
    env = gym.make("DHC-Step-v0")
    missing = str(tmp_path / "no" / "such")
    for call in (lambda: make_agent(missing, env), lambda: agent_card(missing), lambda: load_agent(missing)):
        with pytest.raises(ValueError, match=r"no such folder: .*no/such"):
            call()


def test_unknown_bare_name_says_unknown_agent() -> None:
    with pytest.raises(ValueError, match=r"unknown agent 'pidd': not one of \[.*'pid:B'.*\], not a saved agent's"):
        agent_card("pidd")


def test_folder_without_agent_json(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"no agent\.json in"):
        agent_card(str(tmp_path))
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        agent_card(str(tmp_path / "file.txt"))
