"""Hostile model files for ``dhc-bench export``: each case is one line of error (or a success), no traceback.

The set is a table, as the env fuzz set is: every case builds its files from a small model trained
here (a PPO, a SAC and a PPO behind ``VecNormalize``), runs ``dhc-bench export`` in-process and
checks the outcome: exit 0 and a loadable agent folder, or exit 2 with one line on stderr matching
the case's pattern. Several cases carry a pickle payload that would create a canary file if it
were ever unpickled (in ``data``'s serialized fields, in ``policy.pth``, in ``vecnormalize.pkl``):
the canary must never appear. The tests after the table check that the export reads the same
weights as SB3 does (byte-identical agent folders) and applies VecNormalize as SB3 does.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from dhc_bench.agents.sb3_zip import MAX_MEMBER_BYTES

Members = dict[str, bytes]


class _Canary:
    """Pickles to ``open(path, "w")``: unpickling it creates the file."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple:
        return (open, (self.path, "w"))


def canary_pickle(path: Path) -> bytes:
    """A pickle whose loading creates ``path``."""
    return pickle.dumps(_Canary(path))


def read_members(zpath: Path) -> Members:
    with zipfile.ZipFile(zpath) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def write_zip(dst: Path, members: Members | list[tuple[str, bytes]], method: int = zipfile.ZIP_DEFLATED) -> Path:
    items = members.items() if isinstance(members, dict) else members
    with zipfile.ZipFile(dst, "w", method) as zf:
        for name, data in items:
            zf.writestr(zipfile.ZipInfo(name, (2020, 1, 1, 0, 0, 0)), data, compress_type=method)
    return dst


def mutate_data(members: Members, change: Callable[[dict], object]) -> Members:
    data = json.loads(members["data"])
    out = change(data)
    members["data"] = json.dumps(data if out is None else out).encode()
    return members


def torch_bytes(obj: object) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def evil_pth(canary: Path) -> bytes:
    """A torch archive whose ``data.pkl`` is a canary pickle."""
    import torch

    inner = read_members_bytes(torch_bytes({"w": torch.zeros(1)}))
    pkl = next(n for n in inner if n.endswith("data.pkl"))
    inner[pkl] = canary_pickle(canary)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name, data in inner.items():
            zf.writestr(name, data)
    return buf.getvalue()


def read_members_bytes(blob: bytes) -> Members:
    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def big_sparse(path: Path, size: int) -> Path:
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def lying_size(dst: Path, members: Members, name: str, declared: int) -> Path:
    """A zip whose member ``name`` declares ``declared`` bytes in both headers (its data is small)."""
    write_zip(dst, members)
    raw = bytearray(dst.read_bytes())
    with zipfile.ZipFile(dst) as zf:
        info = zf.getinfo(name)
    real = info.file_size.to_bytes(4, "little")
    fake = declared.to_bytes(4, "little")
    lh = info.header_offset  # local header: file_size at +22
    assert raw[lh + 22 : lh + 26] == real
    raw[lh + 22 : lh + 26] = fake
    i = 0
    while (i := raw.find(b"PK\x01\x02", i)) >= 0:  # central directory entries: file_size at +24
        nlen = int.from_bytes(raw[i + 28 : i + 30], "little")
        if raw[i + 46 : i + 46 + nlen] == name.encode():
            raw[i + 24 : i + 28] = fake
        i += 4
    dst.write_bytes(bytes(raw))
    return dst


@dataclass
class Models:
    ppo: Path
    sac: Path
    ppon: Path  # PPO trained behind VecNormalize(norm_obs=True)
    ppon_pkl: Path


def train_models(folder: Path) -> Models:
    """Three tiny models (a few seconds in all)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import dhc_env  # noqa: F401

    torch.set_num_threads(1)
    ppo = PPO("MlpPolicy", gym.make("DHC-Step-v0"), n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    ppo.learn(64)
    ppo.save(folder / "ppo.zip")
    sac = SAC("MlpPolicy", gym.make("DHC-Step-v0"), learning_starts=8, batch_size=8, seed=0, device="cpu")
    sac.policy_kwargs  # noqa: B018
    sac.learn(16)
    sac.save(folder / "sac.zip")
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("DHC-Step-v0")]), norm_obs=True, norm_reward=True)
    ppon = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    ppon.learn(128)
    (folder / "norm").mkdir()
    ppon.save(folder / "norm" / "DHC-Step-v0.zip")
    (folder / "norm" / "DHC-Step-v0").mkdir()
    venv.save(str(folder / "norm" / "DHC-Step-v0" / "vecnormalize.pkl"))
    return Models(
        folder / "ppo.zip",
        folder / "sac.zip",
        folder / "norm" / "DHC-Step-v0.zip",
        folder / "norm" / "DHC-Step-v0" / "vecnormalize.pkl",
    )


# ----- the table -----------------------------------------------------------------------------------
#: ``build(models, tmp, canary) -> argv after "export"`` (``--out`` is added); ``expect``: None for
#: a success, else a regular expression the one error line must match.
Build = Callable[[Models, Path, Path], list[str]]


@dataclass(frozen=True)
class ExportCase:
    name: str
    build: Build
    expect: str | None


def _z(models: Models, tmp: Path, change: Callable[[Members], object], algo: str = "ppo") -> list[str]:
    members = read_members(models.ppo if algo == "ppo" else models.sac)
    change(members)
    return [str(write_zip(tmp / "m.zip", members)), "--algo", algo]


def _d(change: Callable[[dict], object]) -> Build:
    return lambda m, t, c: _z(m, t, lambda mem: mutate_data(mem, change))


def _serialized(key: str) -> Callable[[dict], object]:
    def change(canary: Path) -> Callable[[dict], object]:
        def f(d: dict) -> None:
            field = d[key] if isinstance(d.get(key), dict) else {}
            field.setdefault(":type:", "<class 'dict'>")
            field[":serialized:"] = base64.b64encode(canary_pickle(canary)).decode()
            d[key] = field

        return f

    return change  # type: ignore[return-value]


def _canary_in(key: str) -> Build:
    return lambda m, t, c: _z(m, t, lambda mem: mutate_data(mem, _serialized(key)(c)))  # type: ignore[operator]


def _vecnorm(payload: Callable[[Models, Path, Path], bytes]) -> Build:
    def build(m: Models, t: Path, c: Path) -> list[str]:
        (t / "vn.pkl").write_bytes(payload(m, t, c))
        return [str(m.ppon), "--algo", "ppo", "--vecnormalize", str(t / "vn.pkl")]

    return build


def _vecnorm_obj(change: Callable[[object], None]) -> Callable[[Models, Path, Path], bytes]:
    def payload(m: Models, t: Path, c: Path) -> bytes:
        obj = own_vecnormalize(m.ppon_pkl)
        change(obj)
        return pickle.dumps(obj)

    return payload


def own_vecnormalize(path: Path) -> object:
    """Our own VecNormalize file, loaded by SB3 (it unpickles: fine for a file this test wrote)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    return VecNormalize.load(str(path), DummyVecEnv([lambda: gym.make("DHC-Step-v0")]))


def _set(attr: str, value: object) -> Callable[[object], None]:
    def change(obj: object) -> None:
        target, name = (obj.obs_rms, attr.split(".")[1]) if attr.startswith("obs_rms.") else (obj, attr)  # type: ignore[attr-defined]
        setattr(target, name, value)

    return change


def _bomb(size: int) -> Build:
    def build(m: Models, t: Path, c: Path) -> list[str]:
        members = read_members(m.ppo)
        with zipfile.ZipFile(t / "m.zip", "w", zipfile.ZIP_DEFLATED) as zf:
            for name, data in members.items():
                if name != "policy.optimizer.pth":
                    zf.writestr(name, data)
            info = zipfile.ZipInfo("policy.optimizer.pth")
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as f:
                chunk = b"\0" * (1 << 24)
                for _ in range(size // len(chunk)):
                    f.write(chunk)
        return [str(t / "m.zip"), "--algo", "ppo"]

    return build


def _nested(depth: int) -> Callable[[Members], None]:
    def change(mem: Members) -> None:
        mem["data"] = b"[" * depth + b"]" * depth

    return change


CASES: list[ExportCase] = [
    # ----- the model as trained: a success
    ExportCase("plain PPO zip", lambda m, t, c: [str(m.ppo), "--algo", "ppo"], None),
    ExportCase("plain SAC zip", lambda m, t, c: [str(m.sac), "--algo", "sac"], None),
    ExportCase(
        "VecNormalize found beside the zip (rl_zoo3 layout)", lambda m, t, c: [str(m.ppon), "--algo", "ppo"], None
    ),
    # ----- pickle payloads: never run (serialized fields are ignored; policy.pth goes through weights_only)
    ExportCase("canary pickle in data.policy_kwargs", _canary_in("policy_kwargs"), None),
    ExportCase("canary pickle in data.observation_space", _canary_in("observation_space"), None),
    ExportCase("canary pickle in data.policy_class", _canary_in("policy_class"), None),
    ExportCase("canary pickle in data.lr_schedule", _canary_in("lr_schedule"), None),
    ExportCase(
        "canary pickle in policy.pth",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("policy.pth", evil_pth(c))),
        r"policy\.pth is not a readable state dict",
    ),
    ExportCase(
        "canary pickle as vecnormalize.pkl",
        _vecnorm(lambda m, t, c: canary_pickle(c)),
        r"vn\.pkl: not a VecNormalize file read as data \(it names .*open",
    ),
    # ----- wrong members
    ExportCase(
        "zip without policy.pth", lambda m, t, c: _z(m, t, lambda mem: mem.pop("policy.pth")), r"no 'policy\.pth'"
    ),
    ExportCase("zip without data", lambda m, t, c: _z(m, t, lambda mem: mem.pop("data")), r"no 'data' member"),
    ExportCase(
        "member with a path",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("../../etc/evil", b"x")),
        r"member '\.\./\.\./etc/evil' is not part of a Stable-Baselines3 model archive",
    ),
    ExportCase(
        "foreign member",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("run.sh", b"rm -rf /")),
        r"member 'run\.sh' is not part",
    ),
    ExportCase(
        "duplicate member",
        lambda m, t, c: [
            str(write_zip(t / "m.zip", [*read_members(m.ppo).items(), ("data", b"{}")])),
            "--algo",
            "ppo",
        ],
        r"member 'data' appears twice",
    ),
    ExportCase(
        "too many members",
        lambda m, t, c: _z(m, t, lambda mem: mem.update({f"x{i}.pth": b"" for i in range(100)})),
        r"zip has \d+ members",
    ),
    ExportCase(
        "not a zip", lambda m, t, c: [str(_write(t / "m.zip", b"hello")), "--algo", "ppo"], r"not a readable zip"
    ),
    ExportCase("empty file", lambda m, t, c: [str(_write(t / "m.zip", b"")), "--algo", "ppo"], r"not a readable zip"),
    ExportCase(
        "truncated zip", lambda m, t, c: [str(_write(t / "m.zip", m.ppo.read_bytes()[:5000])), "--algo", "ppo"], r"zip"
    ),
    ExportCase("a folder as the model", lambda m, t, c: [str(t), "--algo", "ppo"], r"no such model file"),
    ExportCase("missing model", lambda m, t, c: [str(t / "nope.zip"), "--algo", "ppo"], r"no such model file"),
    # ----- sizes
    ExportCase(
        "sparse 8 GB zip",
        lambda m, t, c: [str(big_sparse(t / "m.zip", 8 << 30)), "--algo", "ppo"],
        r"larger than the cap",
    ),
    ExportCase(
        "member declaring 2 GiB (decompression bomb header)",
        lambda m, t, c: [str(lying_size(t / "m.zip", read_members(m.ppo), "policy.pth", 2 << 30)), "--algo", "ppo"],
        r"declares 2147483648 bytes, more than the cap",
    ),
    ExportCase("300 MiB of zeros (decompression bomb)", _bomb(300 << 20), r"declares \d+ bytes, more than the cap"),
    ExportCase("64 MiB of zeros (ratio over the cap)", _bomb(64 << 20), r"inflates \d+x, more than the cap"),
    # ----- data
    ExportCase(
        "data is a JSON list",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("data", b"[1, 2]")),
        r"JSON list, an object expected",
    ),
    ExportCase(
        "data is not JSON",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("data", b"\x80\x81")),
        r"not valid JSON",
    ),
    ExportCase(
        "data nested 100,000 deep", lambda m, t, c: _z(m, t, _nested(100_000)), r"not valid JSON \(nested too deeply\)"
    ),
    ExportCase(
        "policy_kwargs is a list",
        _d(lambda d: d.__setitem__("policy_kwargs", [1, 2])),
        r"'policy_kwargs' must be an object",
    ),
    ExportCase(
        "observation_space is a list",
        _d(lambda d: d.__setitem__("observation_space", [8])),
        r"'observation_space' is not a gymnasium Box",
    ),
    ExportCase(
        "observation_space of shape 3",
        _d(lambda d: d["observation_space"].__setitem__("_shape", [3])),
        r"do not match obs_dim 3",
    ),
    ExportCase("action_space not [-1, 1]", _d(lambda d: d["action_space"].__setitem__("high", "[2.]")), r"Box\(-1, 1"),
    ExportCase(
        "custom policy class",
        _d(lambda d: d["policy_class"].__setitem__("__module__", "mypkg.policies")),
        r"cannot be read without unpickling",
    ),
    ExportCase("policy_class missing", _d(lambda d: d.pop("policy_class")), r"cannot be read without unpickling"),
    ExportCase(
        "custom features extractor",
        _d(
            lambda d: d.__setitem__(
                "policy_kwargs", {":type:": "<class 'dict'>", "features_extractor_class": "<class 'x.Y'>"}
            )
        ),
        r"policy_kwargs\.features_extractor_class changes the policy .* cannot be read without unpickling",
    ),
    ExportCase(
        "custom activation",
        _d(lambda d: d.__setitem__("policy_kwargs", {"activation_fn": "<class 'mypkg.Swish'>"})),
        r"activation_fn .* cannot be read without unpickling",
    ),
    ExportCase(
        "pickled policy_kwargs of another type",
        _d(lambda d: d.__setitem__("policy_kwargs", {":type:": "<class 'functools.partial'>", ":serialized:": "AA=="})),
        r"cannot be read without unpickling",
    ),
    ExportCase("gSDE", _d(lambda d: d.__setitem__("use_sde", True)), r"gSDE"),
    ExportCase("SAC zip exported as PPO", lambda m, t, c: [str(m.sac), "--algo", "ppo"], r"not PPO's MlpPolicy"),
    # ----- policy.pth
    ExportCase(
        "garbage policy.pth",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("policy.pth", os.urandom(4096))),
        r"policy\.pth is not a torch archive",
    ),
    ExportCase(
        "policy.pth holds a list",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("policy.pth", torch_bytes([1, 2]))),
        r"policy\.pth holds a list, a state dict",
    ),
    ExportCase(
        "policy.pth without the actor",
        lambda m, t, c: _z(m, t, lambda mem: mem.__setitem__("policy.pth", torch_bytes({}))),
        r"policy\.pth lacks action_net\.weight",
    ),
    ExportCase("NaN weights", lambda m, t, c: _z(m, t, _nan_weights), r"non-finite"),
    ExportCase(
        "a foreign tensor", lambda m, t, c: _z(m, t, _extra_tensor), r"entry 'features_extractor\.w' is not part"
    ),
    # ----- VecNormalize
    ExportCase("VecNormalize as saved", _vecnorm(lambda m, t, c: m.ppon_pkl.read_bytes()), None),
    ExportCase("VecNormalize garbage", _vecnorm(lambda m, t, c: os.urandom(512)), r"not a VecNormalize file"),
    # a string length past the platform's maximum (random bytes hit it now and then): OverflowError in pickle
    ExportCase(
        "VecNormalize string of 2**63 bytes",
        _vecnorm(lambda m, t, c: b"\x80\x04\x8d" + (2**63 + 5).to_bytes(8, "little")),
        r"not a VecNormalize file",
    ),
    ExportCase(
        "VecNormalize of 3 observations",
        _vecnorm(_vecnorm_obj(_set("obs_rms.mean", np.zeros(3)))),
        r"obs_rms\.mean must be 8",
    ),
    ExportCase(
        "VecNormalize with NaN mean", _vecnorm(_vecnorm_obj(_set("obs_rms.mean", np.full(8, np.nan)))), r"non-finite"
    ),
    ExportCase(
        "VecNormalize with a list for var",
        _vecnorm(_vecnorm_obj(_set("obs_rms.var", [1.0] * 8))),
        r"obs_rms\.var must be",
    ),
    ExportCase(
        "VecNormalize with clip_obs 0",
        _vecnorm(_vecnorm_obj(_set("clip_obs", 0.0))),
        r"clip_obs must be a finite number > 0",
    ),
    ExportCase(
        "VecNormalize that is a dict",
        _vecnorm(lambda m, t, c: pickle.dumps({"norm_obs": True})),
        r"not a VecNormalize file",
    ),
    ExportCase(
        "VecNormalize sparse 8 GB",
        lambda m, t, c: [str(m.ppon), "--algo", "ppo", "--vecnormalize", str(big_sparse(t / "vn.pkl", 8 << 30))],
        r"larger than the cap",
    ),
    # ----- the card
    ExportCase(
        "--timesteps disagreeing with the zip",
        lambda m, t, c: [str(m.ppo), "--algo", "ppo", "--timesteps", "5"],
        r"--timesteps 5 disagrees with the 64",
    ),
    ExportCase(
        "--env not a DHC env",
        lambda m, t, c: [str(m.ppo), "--algo", "ppo", "--env", "CartPole-v1"],
        r"--env must be a registered DHC env",
    ),
    ExportCase(
        "--drift unknown", lambda m, t, c: [str(m.ppo), "--algo", "ppo", "--drift", "nope"], r"--drift must be one of"
    ),
]


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _nan_weights(mem: Members) -> None:
    import torch

    state = torch.load(io.BytesIO(mem["policy.pth"]), weights_only=True)
    state["action_net.weight"] = torch.full_like(state["action_net.weight"], float("nan"))
    mem["policy.pth"] = torch_bytes(state)


def _extra_tensor(mem: Members) -> None:
    import torch

    state = torch.load(io.BytesIO(mem["policy.pth"]), weights_only=True)
    state["features_extractor.w"] = torch.zeros(3)
    mem["policy.pth"] = torch_bytes(state)


def with_env(argv: list[str]) -> list[str]:
    """``--env`` (required) unless the case gives its own."""
    return argv if "--env" in argv else [*argv, "--env", "DHC-Step-v0"]


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> Models:
    return train_models(tmp_path_factory.mktemp("models"))


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_export_is_one_line_or_a_success(case, models, tmp_path, capsys, one_torch_thread):
    from dhc_bench.agents.loading import load_agent
    from dhc_bench.cli import main

    canary = tmp_path / "CANARY"
    work = tmp_path / "work"
    work.mkdir()
    argv = ["export", *with_env(case.build(models, work, canary)), "--out", str(tmp_path / "agent")]
    code = main(argv)
    err = capsys.readouterr().err
    assert not canary.exists(), "a pickle payload ran"
    if case.expect is None:
        assert code == 0, err
        load_agent(tmp_path / "agent")
    else:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, err
        assert "Traceback" not in err
        assert __import__("re").search(case.expect, lines[0]), lines[0]


def test_the_bomb_cap_is_below_a_gigabyte():
    assert MAX_MEMBER_BYTES < 300 << 20  # the 300 MiB case above is over it


def test_export_reads_the_weights_sb3_loads_byte_for_byte(models, tmp_path, one_torch_thread):
    """The zip read as data gives the agent folder SB3's load + export_agent gives (the shipped agents' path)."""
    from stable_baselines3 import PPO, SAC

    from dhc_bench.agents.loading import export_agent
    from dhc_bench.agents.residual import ResidualSpec
    from dhc_bench.train.export import export_model

    for zpath, cls, algo in ((models.ppo, PPO, "ppo"), (models.sac, SAC, "sac")):
        training = {"source": "export", "model_file": zpath.name}
        model = cls.load(zpath, device="cpu")  # our own file
        export_agent(model, tmp_path / f"live_{algo}", ResidualSpec("none"), algo, training)
        export_model(zpath, algo, "none", tmp_path / f"zip_{algo}")
        live, zipped = tmp_path / f"live_{algo}", tmp_path / f"zip_{algo}"
        assert (live / "policy.safetensors").read_bytes() == (zipped / "policy.safetensors").read_bytes()
        a, b = json.loads((live / "agent.json").read_text()), json.loads((zipped / "agent.json").read_text())
        card = b["training"]
        assert card.pop("model_sha256") and card.pop("timesteps") == model.num_timesteps and card.pop("seed") == 0
        assert a == b


def test_vecnormalize_is_applied_inside_the_agent_as_sb3_does(models, tmp_path, one_torch_thread):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from dhc_bench.agents.loading import load_agent
    from dhc_bench.train.export import export_model

    export_model(models.ppon, "ppo", "none", tmp_path / "agent", env_id="DHC-Step-v0")
    meta = json.loads((tmp_path / "agent" / "agent.json").read_text())
    assert set(meta["observation_normalization"]) == {"mean", "var", "epsilon", "clip"}
    model = PPO.load(models.ppon, device="cpu")
    vn = own_vecnormalize(models.ppon_pkl)
    assert isinstance(vn, VecNormalize)
    obs = np.random.default_rng(0).normal(0, 3, size=(200, 8)).astype(np.float32)
    expected, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    got = load_agent(tmp_path / "agent").predict(obs)[0]
    np.testing.assert_array_equal(got.reshape(-1), np.clip(expected, -1, 1).reshape(-1))
    unnormalized, _ = model.predict(obs, deterministic=True)
    assert not np.array_equal(unnormalized, expected)  # the statistics matter on these observations


def test_the_card_is_complete(models, tmp_path, one_torch_thread):
    from dhc_bench.agents.registry import agent_card
    from dhc_bench.cli import main

    assert main(["export", str(models.ppo), "--algo", "ppo", "--env", "DHC-Step-v1", "--out", str(tmp_path / "a")]) == 0
    knows = agent_card(str(tmp_path / "a"))["knows"]
    assert "trained 64 steps on DHC-Step-v1, drift none" in knows, knows
