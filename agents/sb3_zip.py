"""Read a Stable-Baselines3 model ``.zip`` (and a ``vecnormalize.pkl``) as data, never running its code.

SB3's ``model.save`` writes a zip archive: ``data`` (a JSON object of the algorithm's attributes;
those JSON cannot hold, such as classes, spaces and arrays, are stored as a base64 *pickle* under
``":serialized:"``, next to a few plain-text copies of their first-level attributes),
``policy.pth`` (the policy's ``state_dict`` saved by ``torch.save``), optimizer states and two
text members. SB3's own ``load`` unpickles the ``":serialized:"`` fields, which can run any code.
This module reads instead:

- the archive's member list first: names, declared sizes and compression ratios against the caps
  below, so that a decompression bomb or a foreign archive is refused before anything is inflated;
- ``data`` with ``json.loads`` only, using its plain JSON fields (``num_timesteps``, ``seed``,
  ``use_sde``, the plain-text copies of ``policy_class``, ``policy_kwargs``, ``observation_space``
  and ``action_space``) and never decoding a ``":serialized:"`` field;
- ``policy.pth`` with ``torch.load(weights_only=True)``, torch's restricted unpickler that admits
  only tensors and containers, after checking its own inner archive the same way.

The actor network follows from the state dict (the linear layers' names and shapes) and from the
JSON fields (the activation, the policy class). A model whose actor cannot be told that way (a
custom policy or features extractor, a non-default ``policy_kwargs`` entry stored only pickled,
gSDE) is refused with one line saying so.

:func:`read_vecnormalize` reads the observation statistics of SB3's ``VecNormalize`` (what
rl_zoo3 saves with ``normalize: true``) through a restricted unpickler that admits only the numpy
array classes and stand-ins for the few SB3/gymnasium classes in that file: their code never runs.
"""

from __future__ import annotations

import io
import json
import math
import pickle
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:  # numpy >= 2 keeps its scalar constructor in numpy._core (numpy.core is a deprecated alias)
    from numpy._core.multiarray import scalar as _np_scalar
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.multiarray import scalar as _np_scalar  # type: ignore[no-redef]

__all__ = [
    "MAX_COMPRESSION_RATIO",
    "MAX_DATA_BYTES",
    "MAX_MEMBERS",
    "MAX_MEMBER_BYTES",
    "MAX_VECNORMALIZE_BYTES",
    "MAX_ZIP_BYTES",
    "SB3Actor",
    "read_sb3_zip",
    "read_vecnormalize",
]

#: Caps checked on the archive before anything is inflated: the zip file on disk [bytes], its
#: number of members, the declared size of ``data`` and of any other member [bytes], and the ratio
#: of a member's declared size to its compressed size (for members over 1 MiB).
MAX_ZIP_BYTES: int = 1 << 30
MAX_MEMBERS: int = 64
MAX_DATA_BYTES: int = 16 << 20
MAX_MEMBER_BYTES: int = 256 << 20
MAX_COMPRESSION_RATIO: float = 100.0
#: Largest ``vecnormalize.pkl`` read [bytes] (the statistics of 8 observations take ~2 kB).
MAX_VECNORMALIZE_BYTES: int = 1 << 20
_RATIO_FLOOR = 1 << 20  # members smaller than this may compress as well as they like
_MAX_INNER_MEMBERS = 4096  # records of a torch archive (one per tensor, plus a few)

_TEXT_MEMBERS = ("data", "_stable_baselines3_version", "system_info.txt")
_PTH = re.compile(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*\.pth")
_BOX_TYPES = ("<class 'gymnasium.spaces.box.Box'>", "<class 'gym.spaces.box.Box'>")
#: The MlpPolicy class of each algorithm, as SB3 stores its module and ``__init__``'s name.
_POLICY_CLASSES = {
    "ppo": ("stable_baselines3.common.policies", "ActorCriticPolicy"),
    "sac": ("stable_baselines3.sac.policies", "SACPolicy"),
    "td3": ("stable_baselines3.td3.policies", "TD3Policy"),
}
#: Where each algorithm keeps its actor in the state dict: hidden layers ``{prefix}{j}`` (j even,
#: as in an ``nn.Sequential`` of Linear/activation), then the output layer; and the other state
#: dict prefixes it holds (critics, log std), which are not read.
_ACTOR_KEYS = {
    "ppo": ("mlp_extractor.policy_net.", "action_net", ("log_std", "mlp_extractor.value_net.", "value_net.")),
    "sac": ("actor.latent_pi.", "actor.mu", ("actor.log_std.", "critic.", "critic_target.")),
    "td3": ("actor.mu.", None, ("actor_target.", "critic.", "critic_target.")),
}
_DEFAULT_ACTIVATION = {"ppo": "tanh", "sac": "relu", "td3": "relu"}
_ACTIVATION_REPRS = {
    "<class 'torch.nn.modules.activation.Tanh'>": "tanh",
    "<class 'torch.nn.modules.activation.ReLU'>": "relu",
    "<class 'torch.nn.modules.activation.ELU'>": "elu",
    "<class 'torch.nn.modules.activation.LeakyReLU'>": "leaky_relu",
}
#: ``policy_kwargs`` entries that leave the deterministic actor as the state dict shows it.
_HARMLESS_KWARGS = {
    "net_arch",
    "ortho_init",
    "log_std_init",
    "n_critics",
    "share_features_extractor",
    "optimizer_class",
    "optimizer_kwargs",
    "normalize_images",
    "full_std",
    "use_expln",
    "clip_mean",
}
_MUST_BE_FALSE = ("use_sde", "squash_output")


@dataclass(frozen=True)
class SB3Actor:
    """The deterministic actor of an SB3 model, read from its ``.zip`` without unpickling.

    Parameters
    ----------
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"``.
    layer_sizes : list of int
        ``[obs_dim, hidden..., action_dim]``.
    activation : str
        The hidden activation's name (:data:`dhc_bench.agents.names.ACTIVATIONS`).
    output : str
        ``"clip"`` (PPO) or ``"tanh"`` (SAC, TD3).
    tensors : dict of str to numpy.ndarray
        ``layers.{i}.weight`` and ``layers.{i}.bias`` as float32.
    num_timesteps : int or None
        The zip's ``num_timesteps`` (env steps trained).
    seed : int or None
        The zip's ``seed`` (None when the model was not seeded).
    sb3_version : str or None
        The zip's ``_stable_baselines3_version``.
    """

    algo: str
    layer_sizes: list[int]
    activation: str
    output: str
    tensors: dict[str, np.ndarray] = field(repr=False)
    num_timesteps: int | None = None
    seed: int | None = None
    sb3_version: str | None = None


def _say(src: Path, reason: str) -> ValueError:
    return ValueError(f"{src.name}: {reason}")


def _check_members(src: Path, infos: list[zipfile.ZipInfo], allowed: Any, what: str) -> dict[str, zipfile.ZipInfo]:
    """Names, declared sizes and compression ratios of an archive's members, before any is read."""
    if len(infos) > (MAX_MEMBERS if what == "zip" else _MAX_INNER_MEMBERS):
        raise _say(src, f"{what} has {len(infos)} members, more than a model archive holds")
    by_name: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in infos:
        name = info.filename
        if not allowed(name):
            raise _say(src, f"{what} member {name[:80]!r} is not part of a Stable-Baselines3 model archive")
        if name in by_name:
            raise _say(src, f"{what} member {name[:80]!r} appears twice")
        if info.flag_bits & 0x1:
            raise _say(src, f"{what} member {name[:80]!r} is encrypted")
        cap = MAX_DATA_BYTES if (what == "zip" and name == "data") else MAX_MEMBER_BYTES
        if info.file_size > cap:
            raise _say(src, f"{what} member {name[:80]!r} declares {info.file_size} bytes, more than the cap of {cap}")
        if info.file_size > _RATIO_FLOOR and info.file_size > MAX_COMPRESSION_RATIO * max(info.compress_size, 1):
            ratio = info.file_size / max(info.compress_size, 1)
            raise _say(
                src,
                f"{what} member {name[:80]!r} inflates {ratio:.0f}x, more than the cap of "
                f"{MAX_COMPRESSION_RATIO:g}x (a decompression bomb?)",
            )
        total += info.file_size
        by_name[name] = info
    if total > MAX_MEMBER_BYTES:
        raise _say(src, f"{what} members declare {total} bytes in all, more than the cap of {MAX_MEMBER_BYTES}")
    return by_name


def _read_member(src: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    """A member's bytes, reading no more than it declares (zipfile stops there and checks the CRC)."""
    with zf.open(info) as f:
        data = f.read(info.file_size + 1)
    if len(data) != info.file_size:
        raise _say(src, f"member {info.filename!r} does not hold the {info.file_size} bytes it declares")
    return data


def _outer_name_ok(name: str) -> bool:
    return name in _TEXT_MEMBERS or _PTH.fullmatch(name) is not None


def _inner_name_ok(name: str) -> bool:
    # torch.save: "<archive>/data.pkl", "<archive>/data/<n>", "<archive>/version", ... (one folder level)
    parts = name.split("/")
    return 2 <= len(parts) <= 3 and all(p and p not in (".", "..") and "\\" not in p for p in parts)


def _space_shape(data: Mapping[str, Any], key: str, src: Path) -> list[int]:
    space = data.get(key)
    if not isinstance(space, Mapping) or space.get(":type:") not in _BOX_TYPES:
        got = space.get(":type:") if isinstance(space, Mapping) else type(space).__name__
        raise _say(src, f"data field {key!r} is not a gymnasium Box ({str(got)[:80]}); a flat Box space is needed")
    shape = space.get("_shape")
    if not (isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and 1 <= shape[0] <= 1024):
        raise _say(
            src, f"data field {key}._shape must be a one-entry list of an integer in [1, 1024], got {str(shape)[:80]}"
        )
    if space.get("dtype") != "float32":
        raise _say(src, f"data field {key}.dtype must be 'float32', got {str(space.get('dtype'))[:40]!r}")
    return shape


def _activation(src: Path, algo: str, data: Mapping[str, Any]) -> str:
    """The hidden activation from ``policy_kwargs``' JSON fields; refuses entries that change the actor."""
    kwargs = data.get("policy_kwargs", {})
    if kwargs is None:
        kwargs = {}
    if not isinstance(kwargs, Mapping):
        raise _say(src, f"data field 'policy_kwargs' must be an object, got {type(kwargs).__name__}")
    if ":serialized:" in kwargs and kwargs.get(":type:") != "<class 'dict'>":
        raise _say(
            src,
            f"data field 'policy_kwargs' is a pickled {str(kwargs.get(':type:'))[:60]}, not a dict: "
            "its architecture cannot be read without unpickling",
        )
    activation = _DEFAULT_ACTIVATION[algo]
    for key, value in kwargs.items():
        if key in (":type:", ":serialized:") or key in _HARMLESS_KWARGS:
            continue
        if key in _MUST_BE_FALSE:
            if value is not False:
                raise _say(src, f"policy_kwargs.{key} is {str(value)[:40]}: export supports {key}=False only")
        elif key == "activation_fn":
            if value not in _ACTIVATION_REPRS:
                raise _say(
                    src,
                    f"policy_kwargs.activation_fn is {str(value)[:80]!r}: export reads only the torch classes "
                    f"{sorted(_ACTIVATION_REPRS.values())} (anything else cannot be read without unpickling)",
                )
            activation = _ACTIVATION_REPRS[value]
        else:
            raise _say(
                src,
                f"policy_kwargs.{str(key)[:60]} changes the policy in a way that cannot be read without "
                "unpickling (export supports the default MlpPolicy with net_arch and activation_fn)",
            )
    return activation


def _check_policy_class(src: Path, algo: str, data: Mapping[str, Any]) -> None:
    module, name = _POLICY_CLASSES[algo]
    pc = data.get("policy_class")
    init = pc.get("__init__") if isinstance(pc, Mapping) else None
    if not (
        isinstance(pc, Mapping)
        and pc.get("__module__") == module
        and isinstance(init, str)
        and init.startswith(f"<function {name}.__init__ ")
    ):
        raise _say(
            src,
            f"data field 'policy_class' is not {algo.upper()}'s MlpPolicy ({module}.{name}) as far as its "
            "JSON fields tell: its architecture cannot be read without unpickling",
        )


def _load_state_dict(src: Path, blob: bytes) -> Mapping[str, Any]:
    """``policy.pth`` through ``torch.load(weights_only=True)``, after checking its inner archive."""
    import torch

    try:
        with zipfile.ZipFile(io.BytesIO(blob)) as inner:
            _check_members(src, inner.infolist(), _inner_name_ok, "policy.pth")
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        if isinstance(exc, ValueError) and str(exc).startswith(src.name):
            raise
        raise _say(src, "policy.pth is not a torch archive (torch.save's zip format)") from None
    try:
        state = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt file; all mean the same here
        reason = " ".join(str(exc).split())[:200]
        raise _say(src, f"policy.pth is not a readable state dict ({type(exc).__name__}: {reason})") from None
    if not isinstance(state, Mapping):
        raise _say(src, f"policy.pth holds a {type(state).__name__}, a state dict (a mapping of tensors) expected")
    for key, value in state.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise _say(src, f"policy.pth entry {str(key)[:80]!r} is not a named tensor")
    return state


def _actor_layer_names(src: Path, algo: str, state: Mapping[str, Any]) -> list[str]:
    """The names of the actor's linear layers in the state dict, in order (every other key refused)."""
    from .loading import MAX_LINEAR_LAYERS

    hidden, last, others = _ACTOR_KEYS[algo]
    pattern = re.compile(re.escape(hidden) + r"(\d+)\.(weight|bias)")
    indices: set[int] = set()
    for key in state:
        m = pattern.fullmatch(key)
        if m:
            indices.add(int(m.group(1)))
        elif last is not None and key in (f"{last}.weight", f"{last}.bias"):
            continue
        elif not key.startswith(others):
            raise _say(src, f"policy.pth entry {key[:80]!r} is not part of {algo.upper()}'s MlpPolicy")
    order = sorted(indices)
    if order != list(range(0, 2 * len(order), 2)):
        raise _say(src, f"policy.pth: the actor's layers {hidden}{order} are not Linear/activation pairs")
    names = [f"{hidden}{j}" for j in order] + ([last] if last is not None else [])
    if not names:
        raise _say(src, f"policy.pth holds no actor layers ({hidden}*)")
    if len(names) > MAX_LINEAR_LAYERS:
        raise _say(src, f"the actor has {len(names)} linear layers, more than the limit of {MAX_LINEAR_LAYERS}")
    return names


def _actor_tensors(src: Path, algo: str, state: Mapping[str, Any]) -> tuple[list[int], dict[str, np.ndarray]]:
    """The actor's linear layers from the state dict: their names, order and shapes, as float32 arrays."""
    import torch

    from .loading import MAX_LAYER_WIDTH

    names = _actor_layer_names(src, algo, state)
    sizes: list[int] = []
    tensors: dict[str, np.ndarray] = {}
    for i, name in enumerate(names):
        w, b = state.get(f"{name}.weight"), state.get(f"{name}.bias")
        if w is None or b is None:
            raise _say(src, f"policy.pth lacks {name}.weight or {name}.bias")
        if w.ndim != 2 or b.ndim != 1 or b.shape[0] != w.shape[0] or (sizes and w.shape[1] != sizes[-1]):
            raise _say(
                src,
                f"policy.pth: {name} has weight {tuple(w.shape)} and bias {tuple(b.shape)}, which do not chain "
                f"after layer sizes {sizes}",
            )
        if not (w.is_floating_point() and b.is_floating_point()):
            raise _say(src, f"policy.pth: {name} is not floating point ({w.dtype})")
        if not sizes:
            sizes.append(int(w.shape[1]))
        sizes.append(int(w.shape[0]))
        if max(sizes) > MAX_LAYER_WIDTH:
            raise _say(src, f"the actor's layer sizes {sizes} exceed the width limit of {MAX_LAYER_WIDTH}")
        for part, t in (("weight", w), ("bias", b)):
            arr = t.detach().to(torch.float32).numpy().copy()
            if not np.all(np.isfinite(arr)):
                raise _say(src, f"policy.pth: {name}.{part} holds non-finite values (NaN or infinity)")
            tensors[f"layers.{i}.{part}"] = arr
    return sizes, tensors


def read_sb3_zip(path: str | Path, algo: str) -> SB3Actor:
    """Read the deterministic actor of an SB3 ``.zip`` as data (no unpickling, no SB3 needed).

    Parameters
    ----------
    path : str or Path
        The model file written by ``model.save``.
    algo : {"ppo", "sac", "td3"}
        Its algorithm (the ``data`` field ``policy_class`` is checked to match).

    Returns
    -------
    SB3Actor
        The actor's layer sizes, activation, output transform and float32 weights, and the zip's
        ``num_timesteps``, ``seed`` and SB3 version.

    Raises
    ------
    ValueError
        One line naming the file and what is wrong: a member that is not part of an SB3 archive, a
        size or compression ratio over the caps, ``data`` that is not JSON or lacks a field, a
        ``policy.pth`` that is not a state dict, an architecture that cannot be read without
        unpickling.
    """
    from .names import ALGOS

    src = Path(path)
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if not src.is_file():
        raise FileNotFoundError(f"no such model file: {src}")
    size = src.stat().st_size
    if size > MAX_ZIP_BYTES:
        raise _say(src, f"file of {size} bytes is larger than the cap of {MAX_ZIP_BYTES} bytes")
    try:
        with zipfile.ZipFile(src) as zf:
            members = _check_members(src, zf.infolist(), _outer_name_ok, "zip")
            for need in ("data", "policy.pth"):
                if need not in members:
                    raise _say(src, f"zip has no {need!r} member: not a Stable-Baselines3 model archive")
            raw_data = _read_member(src, zf, members["data"])
            blob = _read_member(src, zf, members["policy.pth"])
            version = None
            if "_stable_baselines3_version" in members:
                version = _read_member(src, zf, members["_stable_baselines3_version"]).decode("utf-8", "replace")
                version = version.strip()[:40] or None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError, RuntimeError) as exc:
        raise _say(src, f"not a readable zip archive ({' '.join(str(exc).split())[:120]})") from None
    try:
        data = json.loads(raw_data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        reason = "nested too deeply" if isinstance(exc, RecursionError) else " ".join(str(exc).split())[:120]
        raise _say(src, f"member 'data' is not valid JSON ({reason})") from None
    if not isinstance(data, dict):
        raise _say(src, f"member 'data' holds a JSON {type(data).__name__}, an object expected")
    _check_policy_class(src, algo, data)
    if data.get("use_sde", False) is not False:
        raise _say(src, "data field 'use_sde' is not false: export does not support gSDE policies")
    activation = _activation(src, algo, data)
    (obs_dim,) = _space_shape(data, "observation_space", src)
    (act_dim,) = _space_shape(data, "action_space", src)
    space = data["action_space"]
    if space.get("low") != "[-1.]" or space.get("high") != "[1.]":
        raise _say(src, "data field 'action_space' must be Box(-1, 1, (1,)) as a DHC env's")
    state = _load_state_dict(src, blob)
    sizes, tensors = _actor_tensors(src, algo, state)
    if sizes[0] != obs_dim or sizes[-1] != act_dim:
        raise _say(src, f"actor layer sizes {sizes} do not match obs_dim {obs_dim} / action_dim {act_dim}")
    if len(sizes) == 2:
        activation = "tanh"  # no hidden layer: the activation is never applied (as agent.json stores it)
    steps, seed = data.get("num_timesteps"), data.get("seed")
    steps = steps if isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0 else None
    seed = seed if isinstance(seed, int) and not isinstance(seed, bool) else None
    output = "clip" if algo == "ppo" else "tanh"
    return SB3Actor(algo, sizes, activation, output, tensors, steps, seed, version)


# ----- VecNormalize ------------------------------------------------------------------------------
class _Record:
    """A stand-in for a pickled object: it keeps the state it is given and runs no code of its class."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, dict):
            self.__dict__.update(state)
        else:
            self.state = state


def _record(*args: Any, **kwargs: Any) -> _Record:
    return _Record(*args)


def _reconstruct(cls: Any, shape: Any, dtype: Any) -> Any:
    """Numpy's ``_reconstruct`` for the empty array pickle starts from (refuses anything bigger)."""
    if cls is not np.ndarray or tuple(shape) != (0,):
        raise pickle.UnpicklingError("an array is not pickled as numpy pickles one")
    return np.ndarray.__new__(np.ndarray, (0,), dtype)


#: The only globals ``vecnormalize.pkl`` may name: numpy's array reconstruction, and stand-ins for
#: the SB3 and gymnasium classes (and numpy's random generators of a space) whose code never runs.
_VECNORM_GLOBALS: dict[tuple[str, str], Any] = {
    **{(m, "_reconstruct"): _reconstruct for m in ("numpy.core.multiarray", "numpy._core.multiarray")},
    **{(m, "scalar"): _np_scalar for m in ("numpy.core.multiarray", "numpy._core.multiarray")},
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"): _Record,
    ("stable_baselines3.common.running_mean_std", "RunningMeanStd"): _Record,
    ("gymnasium.spaces.box", "Box"): _Record,
    ("numpy.random._pickle", "__generator_ctor"): _record,
    ("numpy.random._pickle", "__bit_generator_ctor"): _record,
    ("numpy.random._pcg64", "PCG64"): _Record,
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"): _record,
    ("numpy.random.bit_generator", "SeedSequence"): _Record,
}


class _VecNormUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        """Only the globals of :data:`_VECNORM_GLOBALS`; any other refuses the file."""
        try:
            return _VECNORM_GLOBALS[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"it names {module[:60]}.{name[:60]}, which is not allowed") from None


def _stat(src: Path, value: Any, name: str, n: int | None) -> np.ndarray:
    arr = np.asarray(value) if isinstance(value, (np.ndarray, np.generic, float, int)) else None
    if arr is None or arr.dtype.kind not in "fi" or (n is not None and arr.shape != (n,)):
        got = f"shape {arr.shape} dtype {arr.dtype}" if arr is not None else type(value).__name__
        raise _say(src, f"obs_rms.{name} must be {n} finite numbers, got {got}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise _say(src, f"obs_rms.{name} holds non-finite values (NaN or infinity)")
    return arr


def read_vecnormalize(path: str | Path, obs_dim: int) -> dict[str, Any] | None:
    """The observation statistics of an SB3 ``VecNormalize`` file, read without running its code.

    Parameters
    ----------
    path : str or Path
        ``vecnormalize.pkl`` (``VecNormalize.save``; rl_zoo3 writes it with ``normalize: true``).
    obs_dim : int
        The model's observation size: the statistics must have that many entries.

    Returns
    -------
    dict or None
        ``{"mean", "var", "epsilon", "clip"}`` (lists of floats and floats) when the file
        normalizes observations; None when it normalizes rewards only (nothing to apply when acting).

    Raises
    ------
    ValueError
        One line: a file over :data:`MAX_VECNORMALIZE_BYTES`, a pickle naming any class outside the
        allowed set, statistics of the wrong shape, non-finite or negative variances, dict
        observations (``norm_obs_keys``).

    Notes
    -----
    The agent applies what SB3's ``VecNormalize.normalize_obs`` does, in float64 then cast to float32:
    ``clip((o - mean) / sqrt(var + epsilon), -clip, clip)``.
    """
    src = Path(path)
    if not src.is_file():
        raise FileNotFoundError(f"no such VecNormalize file: {src}")
    size = src.stat().st_size
    if size > MAX_VECNORMALIZE_BYTES:
        raise _say(src, f"file of {size} bytes is larger than the cap of {MAX_VECNORMALIZE_BYTES} bytes")
    try:
        obj = _VecNormUnpickler(io.BytesIO(src.read_bytes())).load()
    except (
        pickle.UnpicklingError,
        EOFError,
        TypeError,
        ValueError,
        AttributeError,
        IndexError,
        KeyError,
        OverflowError,
    ) as exc:
        raise _say(src, f"not a VecNormalize file read as data ({' '.join(str(exc).split())[:160]})") from None
    except (RecursionError, MemoryError):
        raise _say(src, "not a VecNormalize file read as data (nested too deeply or too large)") from None
    if not isinstance(obj, _Record) or obj.__dict__.get("norm_obs") not in (True, False):
        raise _say(src, "not a VecNormalize file (no norm_obs flag)")
    if obj.__dict__["norm_obs"] is False:
        return None
    rms = obj.__dict__.get("obs_rms")
    if not isinstance(rms, (_Record, dict)):
        raise _say(src, "not a VecNormalize file (norm_obs without obs_rms statistics)")
    if isinstance(rms, dict) or obj.__dict__.get("norm_obs_keys") not in (None, []):
        raise _say(src, "it normalizes a dict observation (norm_obs_keys): a DHC env's observation is a flat Box")
    mean = _stat(src, rms.__dict__.get("mean"), "mean", obs_dim)
    var = _stat(src, rms.__dict__.get("var"), "var", obs_dim)
    if np.any(var < 0):
        raise _say(src, "obs_rms.var holds negative values")
    eps, clip = obj.__dict__.get("epsilon"), obj.__dict__.get("clip_obs")
    for name, v in (("epsilon", eps), ("clip_obs", clip)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (math.isfinite(v) and v > 0):
            raise _say(src, f"{name} must be a finite number > 0, got {str(v)[:40]}")
    return {
        "mean": [float(x) for x in mean],
        "var": [float(x) for x in var],
        "epsilon": float(eps),  # type: ignore[arg-type]  # checked to be a finite number just above
        "clip": float(clip),  # type: ignore[arg-type]
    }
