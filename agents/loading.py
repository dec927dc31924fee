"""Safe model files: export a trained SB3 actor to a folder and load it back without unpickling.

A shipped agent is a folder with two files:

``agent.json``
    What the network is and how it is used: ``architecture`` (an MLP: ``layer_sizes``,
    ``activation``, ``output``), ``obs_dim`` and ``obs_names`` (the env's scaled signals, then
    ``base_action`` = a_base / scale if observed; informational), ``action_dim``, the
    ``residual`` spec (base, scale, decision period, observation options;
    :class:`~dhc_bench.agents.residual.ResidualSpec`), the training ``algo``, the ``weights`` file name and
    its SHA-256, and ``training`` provenance (env ID, drift, seed, config hash, package versions).
``policy.safetensors``
    The actor's weights in the `safetensors <https://github.com/huggingface/safetensors>`_ format
    (8-byte little-endian header length, a JSON header, raw little-endian float32 data), written
    and read here with numpy only: the format has no code in it, and :func:`load_agent` never calls
    ``pickle`` or ``torch.load``. The files are byte-identical to what the ``safetensors`` package
    writes for the same tensors, and it reads them.

SB3's own ``.zip`` (pickled, for resuming training) stays in the run folder and is never needed to
run or verify an agent.

Deterministic actions of a loaded actor equal the SB3 model's bit for bit: the network is rebuilt
from the same torch modules and the output is post-processed as SB3's ``predict`` does (PPO:
``clip(mean, -1, 1)``; SAC and TD3: ``tanh``, then SB3's ``unscale_action`` to [-1, 1]).
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .base import PlantModel
from .residual import ResidualAgent, ResidualSpec, make_base, residual_obs_names

__all__ = [
    "ACTIVATIONS",
    "AGENT_FORMAT",
    "AGENT_JSON",
    "OUTPUTS",
    "WEIGHTS_FILE",
    "MLPActor",
    "actor_layers",
    "export_agent",
    "load_actor",
    "load_agent",
    "read_agent_json",
    "read_safetensors",
    "write_safetensors",
]

#: ``agent.json``'s ``format`` and ``format_version``.
AGENT_FORMAT: tuple[str, int] = ("dhc-bench-residual-agent", 1)
#: File names inside an agent folder.
AGENT_JSON: str = "agent.json"
WEIGHTS_FILE: str = "policy.safetensors"
#: Hidden-layer activations an exported MLP may use (``agent.json``'s ``architecture.activation``).
ACTIVATIONS: tuple[str, ...] = ("tanh", "relu", "elu", "leaky_relu")
#: Output transforms: ``clip`` (PPO's Gaussian mean clipped to [-1, 1]); ``tanh`` (SAC, TD3).
OUTPUTS: tuple[str, ...] = ("clip", "tanh")
#: Algorithms whose actors can be exported.
ALGOS: tuple[str, ...] = ("ppo", "sac", "td3")

_MAX_HEADER = 16 * 1024 * 1024  # bytes


# ----- safetensors (numpy only) -----------------------------------------------------------------
def write_safetensors(
    path: str | Path, tensors: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None
) -> None:
    """Write float32 tensors to a safetensors file (deterministic bytes for equal input).

    Parameters
    ----------
    path : str or Path
        File to write.
    tensors : mapping of str to numpy.ndarray
        Named arrays; stored as little-endian float32, in sorted name order.
    metadata : mapping of str to str, optional
        The header's ``__metadata__`` (string values only, per the format).
    """
    header: dict[str, Any] = {}
    if metadata:
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in metadata.items()):
            raise ValueError("safetensors metadata must map str to str")
        header["__metadata__"] = dict(sorted(metadata.items()))
    chunks: list[bytes] = []
    offset = 0
    for name in sorted(tensors):
        arr = np.ascontiguousarray(np.asarray(tensors[name], dtype="<f4"))
        data = arr.tobytes()
        header[name] = {"dtype": "F32", "shape": list(arr.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    hbytes = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hbytes += b" " * (-len(hbytes) % 8)  # align the data to 8 bytes, as the reference writer does
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(hbytes)))
        f.write(hbytes)
        for c in chunks:
            f.write(c)


def read_safetensors(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Read a float32 safetensors file with numpy (no pickle, no code execution).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    tuple
        ``(tensors, metadata)``: float32 arrays by name, and the header's ``__metadata__``.
    """
    raw = Path(path).read_bytes()
    if len(raw) < 8:
        raise ValueError(f"{path}: not a safetensors file (shorter than its 8-byte header length)")
    (n,) = struct.unpack("<Q", raw[:8])
    if n > _MAX_HEADER or 8 + n > len(raw):
        raise ValueError(f"{path}: bad safetensors header length {n}")
    try:
        header = json.loads(raw[8 : 8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: safetensors header is not valid JSON ({exc})") from None
    if not isinstance(header, dict):
        raise ValueError(f"{path}: safetensors header must be a JSON object")
    meta = header.pop("__metadata__", {}) or {}
    buf = raw[8 + n :]
    out: dict[str, np.ndarray] = {}
    for name, desc in header.items():
        if not isinstance(desc, dict) or desc.get("dtype") != "F32":
            raise ValueError(f"{path}: tensor {name!r} must have dtype F32, got {desc!r}")
        shape = desc.get("shape")
        offs = desc.get("data_offsets")
        if not (isinstance(shape, list) and all(isinstance(s, int) and s >= 0 for s in shape)):
            raise ValueError(f"{path}: tensor {name!r} has a bad shape {shape!r}")
        if not (isinstance(offs, list) and len(offs) == 2 and all(isinstance(o, int) for o in offs)):
            raise ValueError(f"{path}: tensor {name!r} has bad data_offsets {offs!r}")
        begin, end = offs
        count = math.prod(shape)
        if not (0 <= begin <= end <= len(buf)) or end - begin != 4 * count:
            raise ValueError(f"{path}: tensor {name!r} data_offsets {offs} do not fit shape {shape} in the buffer")
        out[name] = np.frombuffer(buf, dtype="<f4", count=count, offset=begin).reshape(shape).astype(np.float32)
    return out, {str(k): str(v) for k, v in dict(meta).items()}


# ----- the actor network -------------------------------------------------------------------------
def _activation_module(name: str) -> Any:
    from torch import nn

    return {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}[name]()


def _activation_name(module: Any) -> str | None:
    from torch import nn

    for name, cls in (("tanh", nn.Tanh), ("relu", nn.ReLU), ("elu", nn.ELU), ("leaky_relu", nn.LeakyReLU)):
        if type(module) is cls:
            if name == "elu" and module.alpha != 1.0:
                return None
            if name == "leaky_relu" and module.negative_slope != 0.01:
                return None
            return name
    return None


class MLPActor:
    """A deterministic MLP actor rebuilt from ``agent.json`` and its weights.

    Parameters
    ----------
    layer_sizes : list of int
        ``[obs_dim, hidden..., action_dim]``.
    activation : str
        Hidden activation, one of :data:`ACTIVATIONS`.
    output : str
        ``"clip"`` (PPO: the Gaussian mean clipped to [-1, 1]) or ``"tanh"`` (SAC, TD3: tanh, then
        SB3's affine unscaling to [-1, 1]).
    weights : mapping of str to numpy.ndarray
        ``layers.{i}.weight`` (shape ``(out, in)``) and ``layers.{i}.bias`` for each linear layer i.
    """

    def __init__(self, layer_sizes: list[int], activation: str, output: str, weights: Mapping[str, np.ndarray]) -> None:
        import torch
        from torch import nn

        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {list(ACTIVATIONS)}, got {activation!r}")
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {list(OUTPUTS)}, got {output!r}")
        self.layer_sizes = [int(s) for s in layer_sizes]
        self.activation = activation
        self.output = output
        mods: list[Any] = []
        n_lin = len(self.layer_sizes) - 1
        for i in range(n_lin):
            mods.append(nn.Linear(self.layer_sizes[i], self.layer_sizes[i + 1]))
            if i < n_lin - 1:
                mods.append(_activation_module(activation))
        self.net = nn.Sequential(*mods)
        expected = {}
        for i in range(n_lin):
            expected[f"layers.{i}.weight"] = (self.layer_sizes[i + 1], self.layer_sizes[i])
            expected[f"layers.{i}.bias"] = (self.layer_sizes[i + 1],)
        if set(weights) != set(expected):
            missing, extra = sorted(set(expected) - set(weights)), sorted(set(weights) - set(expected))
            raise ValueError(f"weights do not match architecture.layer_sizes: missing {missing}, unexpected {extra}")
        linears = [m for m in self.net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for i, lin in enumerate(linears):
                for part in ("weight", "bias"):
                    w = np.asarray(weights[f"layers.{i}.{part}"], dtype=np.float32)
                    if w.shape != expected[f"layers.{i}.{part}"]:
                        raise ValueError(
                            f"weights layers.{i}.{part} has shape {w.shape}, architecture.layer_sizes needs "
                            f"{expected[f'layers.{i}.{part}']}"
                        )
                    if not np.all(np.isfinite(w)):
                        raise ValueError(f"weights layers.{i}.{part} has non-finite values")
                    getattr(lin, part).copy_(torch.from_numpy(w.copy()))
        self.net.eval()
        for p in self.net.parameters():
            p.requires_grad_(False)

    def __call__(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Deterministic actions ``(m, action_dim)`` in [-1, 1] for observations ``(m, obs_dim)``.

        ``deterministic`` is accepted for the :class:`~dhc_bench.agents.residual.ResidualAgent` policy
        signature; the exported actor has no noise model, so the action is always the mode.
        """
        import torch

        x = np.asarray(obs, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.layer_sizes[0]:
            raise ValueError(f"obs must have shape (m, {self.layer_sizes[0]}), got {x.shape}")
        with torch.no_grad():
            y = self.net(torch.as_tensor(x))
            if self.output == "tanh":
                y = torch.tanh(y)
        a = y.cpu().numpy()
        low = np.full(a.shape[1], -1.0, dtype=np.float32)
        high = np.full(a.shape[1], 1.0, dtype=np.float32)
        if self.output == "tanh":  # SB3's BasePolicy.unscale_action, same float32 arithmetic
            return low + (0.5 * (a + 1.0) * (high - low))
        return np.clip(a, low, high)


def actor_layers(model: Any) -> tuple[list[Any], str, str]:
    """The linear layers, activation and output transform of an SB3 model's actor.

    Parameters
    ----------
    model : stable_baselines3.PPO, SAC or TD3
        A model with an ``MlpPolicy`` on a flat Box observation and action space.

    Returns
    -------
    tuple
        ``(linears, activation, output)``: the actor's ``torch.nn.Linear`` layers in order, the
        hidden activation's name and ``"clip"`` or ``"tanh"``.
    """
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from torch import nn

    policy = model.policy
    if hasattr(policy, "action_net"):  # PPO / A2C ActorCriticPolicy
        if not isinstance(policy.pi_features_extractor, FlattenExtractor):
            raise ValueError("export needs the default FlattenExtractor (MlpPolicy)")
        if getattr(policy, "use_sde", False):
            raise ValueError("export does not support gSDE policies")
        mods, output = [*policy.mlp_extractor.policy_net, policy.action_net], "clip"
    elif hasattr(policy, "actor") and hasattr(policy.actor, "latent_pi"):  # SAC
        actor = policy.actor
        if not isinstance(actor.features_extractor, FlattenExtractor):
            raise ValueError("export needs the default FlattenExtractor (MlpPolicy)")
        if getattr(actor, "use_sde", False):
            raise ValueError("export does not support gSDE policies")
        mods, output = [*actor.latent_pi, actor.mu], "tanh"
    elif hasattr(policy, "actor") and isinstance(getattr(policy.actor, "mu", None), nn.Sequential):  # TD3
        actor = policy.actor
        if not isinstance(actor.features_extractor, FlattenExtractor):
            raise ValueError("export needs the default FlattenExtractor (MlpPolicy)")
        mods = list(actor.mu)
        if not mods or not isinstance(mods[-1], nn.Tanh):
            raise ValueError("TD3 actor must end with Tanh")
        mods, output = mods[:-1], "tanh"
    else:
        raise ValueError(f"cannot export policy {type(policy).__name__}: PPO, SAC or TD3 MlpPolicy expected")
    linears = [m for m in mods if isinstance(m, nn.Linear)]
    acts = {_activation_name(m) for m in mods if not isinstance(m, nn.Linear)}
    if len(mods) != 2 * len(linears) - 1 or not all(isinstance(m, nn.Linear) for m in mods[::2]):
        raise ValueError("the actor must alternate Linear and activation layers")
    if None in acts or len(acts) > 1:
        raise ValueError(f"the actor must use one activation of {list(ACTIVATIONS)}")
    return linears, (acts.pop() if acts else "tanh"), output


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_agent(
    model: Any,
    folder: str | Path,
    spec: ResidualSpec,
    algo: str,
    training: Mapping[str, Any] | None = None,
) -> Path:
    """Export an SB3 model's actor and its residual spec to a folder that loads without pickle.

    Parameters
    ----------
    model : stable_baselines3.PPO, SAC or TD3
        The trained model (trained on :class:`~dhc_bench.agents.residual.ResidualWrapper` with ``spec``).
    folder : str or Path
        Output folder (created); receives ``agent.json`` and ``policy.safetensors``.
    spec : ResidualSpec
        Base, scale, decision period and observation options of the residual task.
    algo : {"ppo", "sac", "td3"}
        The training algorithm (informational; also fixes nothing in the network).
    training : mapping, optional
        JSON-serializable provenance stored under ``training`` (env ID, drift, seed, config hash...).

    Returns
    -------
    Path
        The folder.
    """
    import stable_baselines3
    import torch

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if not isinstance(spec, ResidualSpec):
        raise ValueError(f"spec must be a ResidualSpec, got {type(spec).__name__}")
    linears, activation, output = actor_layers(model)
    sizes = [linears[0].in_features] + [lin.out_features for lin in linears]
    obs_dim = int(np.prod(model.observation_space.shape))
    act_dim = int(np.prod(model.action_space.shape))
    if sizes[0] != obs_dim or sizes[-1] != act_dim:
        raise ValueError(f"actor layer sizes {sizes} do not match obs_dim {obs_dim} / action_dim {act_dim}")
    if obs_dim != spec.obs_dim:
        raise ValueError(f"the model observes {obs_dim} entries but the spec gives {spec.obs_dim}")
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {}
    for i, lin in enumerate(linears):
        tensors[f"layers.{i}.weight"] = lin.weight.detach().cpu().numpy()
        tensors[f"layers.{i}.bias"] = lin.bias.detach().cpu().numpy()
    wpath = out / WEIGHTS_FILE
    write_safetensors(wpath, tensors, {"format": AGENT_FORMAT[0]})
    meta = {
        "format": AGENT_FORMAT[0],
        "format_version": AGENT_FORMAT[1],
        "algo": algo,
        "architecture": {"type": "mlp", "layer_sizes": sizes, "activation": activation, "output": output},
        "obs_dim": obs_dim,
        "obs_names": list(residual_obs_names(spec.include_base_action)),
        "action_dim": act_dim,
        "residual": spec.to_dict(),
        "weights": {"file": WEIGHTS_FILE, "sha256": _sha256(wpath)},
        "training": {
            **dict(training or {}),
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
    }
    (out / AGENT_JSON).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return out


# ----- loading -----------------------------------------------------------------------------------
def _field(meta: Mapping[str, Any], key: str, where: str = "") -> Any:
    if key not in meta:
        raise ValueError(f"agent.json: missing field '{where}{key}'")
    return meta[key]


def _int_field(value: Any, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"agent.json: field '{name}' must be an integer >= {minimum}, got {value!r}")
    return value


def read_agent_json(path: str | Path) -> dict[str, Any]:
    """Read and validate an agent folder's ``agent.json``.

    Every problem raises ``ValueError`` naming the field, e.g.
    ``agent.json: field 'architecture.activation' must be one of [...]``.

    Parameters
    ----------
    path : str or Path
        The agent folder, or its ``agent.json``.

    Returns
    -------
    dict
        The validated description, with ``residual`` turned into a :class:`ResidualSpec` under
        ``"spec"``.
    """
    p = Path(path)
    jpath = p / AGENT_JSON if p.is_dir() else p
    if not jpath.is_file():
        raise ValueError(f"no {AGENT_JSON} at {jpath}")
    try:
        meta = json.loads(jpath.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"agent.json: not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError("agent.json: must be a JSON object")
    if _field(meta, "format") != AGENT_FORMAT[0]:
        raise ValueError(f"agent.json: field 'format' must be {AGENT_FORMAT[0]!r}, got {meta['format']!r}")
    if _field(meta, "format_version") != AGENT_FORMAT[1]:
        raise ValueError(
            f"agent.json: field 'format_version' must be {AGENT_FORMAT[1]}, got {meta['format_version']!r}"
        )
    if _field(meta, "algo") not in ALGOS:
        raise ValueError(f"agent.json: field 'algo' must be one of {list(ALGOS)}, got {meta['algo']!r}")
    arch = _field(meta, "architecture")
    if not isinstance(arch, dict):
        raise ValueError(f"agent.json: field 'architecture' must be an object, got {arch!r}")
    if _field(arch, "type", "architecture.") != "mlp":
        raise ValueError(f"agent.json: field 'architecture.type' must be 'mlp', got {arch['type']!r}")
    sizes = _field(arch, "layer_sizes", "architecture.")
    if not (isinstance(sizes, list) and len(sizes) >= 2):
        raise ValueError(f"agent.json: field 'architecture.layer_sizes' must be a list of >= 2 integers, got {sizes!r}")
    for i, s in enumerate(sizes):
        _int_field(s, f"architecture.layer_sizes[{i}]")
    if _field(arch, "activation", "architecture.") not in ACTIVATIONS:
        raise ValueError(
            f"agent.json: field 'architecture.activation' must be one of {list(ACTIVATIONS)}, "
            f"got {arch['activation']!r}"
        )
    if _field(arch, "output", "architecture.") not in OUTPUTS:
        raise ValueError(
            f"agent.json: field 'architecture.output' must be one of {list(OUTPUTS)}, got {arch['output']!r}"
        )
    obs_dim = _int_field(_field(meta, "obs_dim"), "obs_dim")
    act_dim = _int_field(_field(meta, "action_dim"), "action_dim")
    if act_dim != 1:
        raise ValueError(f"agent.json: field 'action_dim' must be 1 (the DHC action), got {act_dim}")
    if sizes[0] != obs_dim:
        raise ValueError(
            f"agent.json: field 'architecture.layer_sizes' starts with {sizes[0]}, but obs_dim is {obs_dim}"
        )
    if sizes[-1] != act_dim:
        raise ValueError(
            f"agent.json: field 'architecture.layer_sizes' ends with {sizes[-1]}, but action_dim is {act_dim}"
        )
    res = _field(meta, "residual")
    if not isinstance(res, dict):
        raise ValueError(f"agent.json: field 'residual' must be an object, got {res!r}")
    allowed = {"base", "base_kwargs", "scale", "decision_period", "include_base_action"}
    unknown = sorted(set(res) - allowed)
    if unknown:
        raise ValueError(f"agent.json: unknown field(s) {['residual.' + k for k in unknown]}")
    for key in ("base", "scale", "decision_period", "include_base_action"):
        _field(res, key, "residual.")
    try:
        spec = ResidualSpec(
            base=res["base"],
            scale=res["scale"],
            decision_period=res["decision_period"],
            include_base_action=res["include_base_action"],
            base_kwargs=res.get("base_kwargs", {}),
        )
    except ValueError as exc:
        raise ValueError(f"agent.json: field 'residual': {exc}") from None
    if spec.obs_dim != obs_dim:
        raise ValueError(
            f"agent.json: field 'obs_dim' is {obs_dim}, but residual.include_base_action="
            f"{spec.include_base_action} gives {spec.obs_dim}"
        )
    w = _field(meta, "weights")
    if not isinstance(w, dict):
        raise ValueError(f"agent.json: field 'weights' must be an object, got {w!r}")
    fname = _field(w, "file", "weights.")
    if not (isinstance(fname, str) and fname and Path(fname).name == fname and fname.endswith(".safetensors")):
        raise ValueError(
            f"agent.json: field 'weights.file' must be a .safetensors file name in the folder, got {fname!r}"
        )
    sha = _field(w, "sha256", "weights.")
    if not (isinstance(sha, str) and len(sha) == 64 and all(c in "0123456789abcdef" for c in sha)):
        raise ValueError(f"agent.json: field 'weights.sha256' must be 64 lowercase hex digits, got {sha!r}")
    meta["spec"] = spec
    meta["_folder"] = str(jpath.parent)
    return meta


def load_actor(path: str | Path) -> tuple[MLPActor, dict[str, Any]]:
    """Rebuild the actor network of an agent folder (no unpickling).

    Parameters
    ----------
    path : str or Path
        The agent folder (``agent.json`` + weights).

    Returns
    -------
    tuple
        ``(actor, meta)``: the :class:`MLPActor` and the validated ``agent.json``
        (:func:`read_agent_json`).
    """
    meta = read_agent_json(path)
    folder = Path(meta["_folder"])
    wpath = folder / meta["weights"]["file"]
    if not wpath.is_file():
        raise ValueError(f"agent.json: field 'weights.file' names {wpath.name!r}, which is not in {folder}")
    if _sha256(wpath) != meta["weights"]["sha256"]:
        raise ValueError(f"agent.json: field 'weights.sha256' does not match the contents of {wpath.name}")
    tensors, _ = read_safetensors(wpath)
    arch = meta["architecture"]
    try:
        actor = MLPActor(arch["layer_sizes"], arch["activation"], arch["output"], tensors)
    except ValueError as exc:
        raise ValueError(f"agent.json: field 'architecture' does not match {wpath.name}: {exc}") from None
    return actor, meta


def load_agent(path: str | Path, env: gym.Env | PlantModel | None = None) -> ResidualAgent:
    """Load a shipped residual agent: base controller + exported actor, without unpickling.

    Parameters
    ----------
    path : str or Path
        The agent folder written by :func:`export_agent` (``agent.json`` + ``policy.safetensors``).
    env : gymnasium.Env, PlantModel or None
        What the base controller is built for (its nominal model); default the nominal default
        parameters at 1 kHz (the registered tasks).

    Returns
    -------
    ResidualAgent
        Scores like any controller: ``agent.predict(obs, episode_start=...)`` on the original env's
        observations. ``agent.metadata`` holds the validated ``agent.json``.

    Examples
    --------
    >>> from dhc_bench.agents.loading import load_agent          # doctest: +SKIP
    >>> from dhc_bench.eval.rollout import rollout               # doctest: +SKIP
    >>> agent = load_agent("agents/trained/ppo_pid")   # doctest: +SKIP
    >>> episode = rollout(lambda env: load_agent("agents/trained/ppo_pid", env), "DHC-Step-v0")  # doctest: +SKIP
    """
    from dhc_env import CylinderParams, LuGreParams

    actor, meta = load_actor(path)
    spec: ResidualSpec = meta["spec"]
    source = env if env is not None else PlantModel(CylinderParams(), LuGreParams(), 1e-3)
    try:
        base = make_base(spec.base, source, **spec.base_kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"agent.json: field 'residual.base_kwargs' is not valid for base {spec.base!r}: {exc}"
        ) from None
    agent = ResidualAgent(base, actor, spec)
    agent.metadata = {k: v for k, v in meta.items() if not k.startswith("_") and k != "spec"}
    return agent
