"""Safe model files: export a trained SB3 actor to a folder and load it back without unpickling.

A shipped agent is a folder with two files:

``agent.json``
    What the network is and how it is used: ``architecture`` (an MLP: ``layer_sizes``,
    ``activation``, ``output``), ``obs_dim`` and ``obs_names`` (the env's scaled signals, then
    ``base_action`` = a_base / scale if observed, then the stacked frames and past applied
    actions of the delay-aware options; informational), ``action_dim``, the ``residual`` spec
    (base, scale, decision period, observation options: ``include_base_action``, and
    ``action_history`` / ``frame_stack`` only when on;
    :class:`~dhc_bench.agents.residual.ResidualSpec`), the training ``algo``, the ``weights`` file name and
    its SHA-256, and ``training`` provenance (env ID, drift, seed, config hash, package versions).
``policy.safetensors``
    The actor's weights in the `safetensors <https://github.com/huggingface/safetensors>`_ format
    (8-byte little-endian header length, a JSON header, raw little-endian float32 data), written
    and read with numpy only (:mod:`dhc_bench.agents.safetensors`): the format has no code in it,
    and :func:`load_agent` never calls ``pickle`` or ``torch.load``. The files are byte-identical
    to what the ``safetensors`` package writes for the same tensors, and it reads them.

SB3's own ``.zip`` (pickled, for resuming training) stays in the run folder and is never needed to
run or verify an agent.

A recurrent agent (``algo`` ``"recurrent-ppo"``, sb3-contrib's ``RecurrentPPO`` with its
``MlpLstmPolicy``) has ``architecture.type`` ``"lstm"``: its actor's LSTM (``lstm_hidden_size``,
``lstm_layers``, fed the agent's observation) and then the MLP of ``layer_sizes`` (from the
LSTM's output to the action); the LSTM's weights are ``lstm.weight_ih_l{i}``,
``lstm.weight_hh_l{i}``, ``lstm.bias_ih_l{i}`` and ``lstm.bias_hh_l{i}`` in the same file, and
:class:`LSTMActor` carries its hidden state per row (:class:`~dhc_bench.agents.residual.ResidualAgent`
holds it and returns it as ``predict``'s ``state``).

Deterministic actions of a loaded actor equal the SB3 model's bit for bit: the network runs the
same torch operations as SB3's modules (``torch.nn.functional.linear`` and the activation, in
float32) and the output is post-processed as SB3's ``predict`` does (PPO: ``clip(mean, -1, 1)``;
SAC and TD3: ``tanh``, then SB3's ``unscale_action`` to [-1, 1]).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import stat
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from . import schema
from .base import PlantModel
from .names import ACTIVATIONS, ALGOS, BASE_NAMES, OUTPUTS
from .residual import ResidualAgent, ResidualSpec, make_base, residual_obs_names
from .residual_spec import MAX_ACTION_HISTORY, MAX_ERROR_GATE, MAX_FRAME_STACK
from .safetensors import read_safetensors, read_safetensors_data, read_safetensors_header, write_safetensors

__all__ = [
    "ACTIVATIONS",
    "AGENT_FORMAT",
    "AGENT_JSON",
    "ALGOS",
    "MAX_AGENT_JSON_BYTES",
    "MAX_AGENT_JSON_DEPTH",
    "MAX_LAYER_WIDTH",
    "MAX_LINEAR_LAYERS",
    "MAX_LSTM_LAYERS",
    "MAX_OPTIONAL_FILE_BYTES",
    "MAX_PARAMETERS",
    "OPTIONAL_FILES",
    "OUTPUTS",
    "WEIGHTS_FILE",
    "LSTMActor",
    "MLPActor",
    "activation_class",
    "actor_layers",
    "actor_of",
    "agent_files",
    "agent_schema",
    "check_agent_json",
    "export_agent",
    "load_actor",
    "load_agent",
    "parameter_count",
    "read_agent_json",
    "read_safetensors",
    "read_safetensors_header",
    "write_agent_folder",
    "write_safetensors",
]

#: ``agent.json``'s ``format`` and ``format_version``.
AGENT_FORMAT: tuple[str, int] = ("dhc-bench-residual-agent", 1)
#: File names inside an agent folder.
AGENT_JSON: str = "agent.json"
WEIGHTS_FILE: str = "policy.safetensors"
#: Caps on a loaded agent, checked before anything is allocated or read: widest layer, number of
#: linear layers, weights + biases, size of ``agent.json`` [bytes].
MAX_LAYER_WIDTH: int = 1024
MAX_LINEAR_LAYERS: int = 8
MAX_PARAMETERS: int = 1_000_000
#: Most stacked LSTM layers of a recurrent actor.
MAX_LSTM_LAYERS: int = 4
MAX_AGENT_JSON_BYTES: int = 1024 * 1024
#: Deepest nesting of arrays and objects in ``agent.json`` (the schema needs 4), checked before parsing.
MAX_AGENT_JSON_DEPTH: int = 16
#: Files an agent folder may hold besides ``agent.json`` and its weights (hashed with them when present).
OPTIONAL_FILES: tuple[str, ...] = ("evaluations.csv",)
#: Size cap of each of :data:`OPTIONAL_FILES` [bytes].
MAX_OPTIONAL_FILE_BYTES: int = 16 * 1024 * 1024
_MAX_AGENT_HEADER = 64 * 1024  # bytes, the safetensors header of an agent's weights (8 layers need ~1 kB)


# ----- the actor network -------------------------------------------------------------------------
def activation_class(name: str) -> Any:
    """The ``torch.nn`` module class of an activation name of :data:`ACTIVATIONS`.

    Parameters
    ----------
    name : {"tanh", "relu", "elu", "leaky_relu"}
        The activation's name, one of :data:`ACTIVATIONS` (as ``architecture.activation`` of
        ``agent.json`` spells it).

    Returns
    -------
    type
        The module class (``torch.nn.Tanh``, ``ReLU``, ``ELU`` or ``LeakyReLU``), not an instance;
        instantiated without arguments it has PyTorch's (and SB3's) defaults.

    Raises
    ------
    ValueError
        For a name not in :data:`ACTIVATIONS`, naming the allowed ones.
    """
    from torch import nn

    classes = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
    if name not in classes:
        raise ValueError(f"activation must be one of {list(ACTIVATIONS)}, got {name!r}")
    return classes[name]


def _activation_name(module: Any) -> str | None:
    for name in ACTIVATIONS:
        if type(module) is activation_class(name):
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
    normalization : mapping, optional
        ``{"mean", "var", "epsilon", "clip"}``: the observation statistics of the ``VecNormalize``
        the model was trained behind (``agent.json``'s ``observation_normalization``), applied to
        every observation before the first layer as SB3's ``VecNormalize.normalize_obs`` does,
        ``clip((o - mean) / sqrt(var + epsilon), -clip, clip)`` in float64, then cast to float32.
        None (the default): observations go in as they are.
    """

    def __init__(
        self,
        layer_sizes: list[int],
        activation: str,
        output: str,
        weights: Mapping[str, np.ndarray],
        normalization: Mapping[str, Any] | None = None,
    ) -> None:
        import torch
        import torch.nn.functional as F

        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {list(ACTIVATIONS)}, got {activation!r}")
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {list(OUTPUTS)}, got {output!r}")
        sizes = [int(s) for s in layer_sizes]
        if not (2 <= len(sizes) <= MAX_LINEAR_LAYERS + 1 and all(1 <= s <= MAX_LAYER_WIDTH for s in sizes)):
            raise ValueError(
                f"layer_sizes must be 2 to {MAX_LINEAR_LAYERS + 1} integers in [1, {MAX_LAYER_WIDTH}], got {sizes}"
            )
        if parameter_count(sizes) > MAX_PARAMETERS:
            raise ValueError(f"layer_sizes {sizes} give more than {MAX_PARAMETERS} parameters")
        expected = _expected_tensors(sizes)
        if set(weights) != set(expected):
            missing, extra = sorted(set(expected) - set(weights)), sorted(set(weights) - set(expected))
            raise ValueError(f"weights do not match architecture.layer_sizes: missing {missing}, unexpected {extra}")
        arrays = {}
        for name, shape in expected.items():
            w = np.asarray(weights[name], dtype=np.float32)
            if w.shape != shape:
                raise ValueError(f"weights {name} has shape {w.shape}, architecture.layer_sizes needs {shape}")
            if not np.all(np.isfinite(w)):
                raise ValueError(f"weights {name} hold non-finite values (NaN or infinity)")
            arrays[name] = w
        self.layer_sizes = sizes
        self.activation = activation
        self.output = output
        # the layers as plain tensors, run by torch.nn.functional in raw(): the arithmetic of SB3's
        # nn.Linear / activation modules bit for bit, without their call machinery (half the cost of
        # a one-row call), and no module is built, so loading never draws from torch's global RNG
        functional = {"tanh": torch.tanh, "relu": torch.relu, "elu": F.elu, "leaky_relu": F.leaky_relu}
        self._layers = [
            (torch.from_numpy(arrays[f"layers.{i}.weight"].copy()), torch.from_numpy(arrays[f"layers.{i}.bias"].copy()))
            for i in range(len(sizes) - 1)
        ]
        self._act = functional[activation]
        self._low = np.full(sizes[-1], -1.0, dtype=np.float32)  # the action bounds, [-1, 1] per entry
        self._norm: tuple[np.ndarray, np.ndarray, float] | None = None
        if normalization is not None:
            mean = np.asarray(normalization["mean"], dtype=np.float64)
            var = np.asarray(normalization["var"], dtype=np.float64)
            if mean.shape != (sizes[0],) or var.shape != (sizes[0],):
                raise ValueError(
                    f"normalization mean and var must have {sizes[0]} entries, got {mean.shape}, {var.shape}"
                )
            self._norm = (mean, np.sqrt(var + float(normalization["epsilon"])), float(normalization["clip"]))
        self._high = np.full(sizes[-1], 1.0, dtype=np.float32)

    def raw(self, obs: np.ndarray) -> np.ndarray:
        """The network's output ``(m, action_dim)`` (after ``tanh`` for that output), before clipping/unscaling.

        The observations are normalized first when the actor carries VecNormalize statistics
        (``(obs - mean) / sqrt(var + epsilon)``, clipped to ``[-clip, clip]``), then run through
        the linear layers, the hidden activation between them, and ``tanh`` for the ``"tanh"``
        output.

        Parameters
        ----------
        obs : numpy.ndarray
            Observations of the residual task, shape ``(m, obs_dim)`` with ``obs_dim`` the first
            entry of ``layer_sizes``, any ``m >= 0``; cast to float32.

        Returns
        -------
        numpy.ndarray
            Float32 array ``(m, action_dim)``: in [-1, 1] for the ``"tanh"`` output, unbounded (the
            Gaussian mean) for ``"clip"``; not checked for finiteness (:meth:`__call__` is).

        Raises
        ------
        ValueError
            When ``obs`` is not two-dimensional with ``obs_dim`` columns.
        """
        import torch
        import torch.nn.functional as F

        x = np.asarray(obs, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.layer_sizes[0]:
            raise ValueError(f"obs must have shape (m, {self.layer_sizes[0]}), got {x.shape}")
        if self._norm is not None:
            mean, std, clip = self._norm
            x = np.clip((x - mean) / std, -clip, clip).astype(np.float32)
        last = len(self._layers) - 1
        with torch.inference_mode():
            y = torch.from_numpy(np.ascontiguousarray(x))
            for i, (w, b) in enumerate(self._layers):
                y = F.linear(y, w, b)
                if i < last:
                    y = self._act(y)
            if self.output == "tanh":
                y = torch.tanh(y)
            return y.numpy().copy()

    def __call__(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Deterministic actions ``(m, action_dim)`` in [-1, 1] for observations ``(m, obs_dim)``.

        ``deterministic`` is accepted for the :class:`~dhc_bench.agents.residual.ResidualAgent` policy
        signature; the exported actor has no noise model, so the action is always the mode. A
        non-finite output (the weights overflow on this observation) raises ``ValueError``.
        """
        a = self.raw(obs)
        if not np.all(np.isfinite(a)):
            raise ValueError("the actor's output is not finite (NaN) for this observation: its weights overflow")
        low, high = self._low, self._high
        if self.output == "tanh":  # SB3's BasePolicy.unscale_action, same float32 arithmetic
            return low + (0.5 * (a + 1.0) * (high - low))
        return np.clip(a, low, high)


class LSTMActor:
    """A deterministic recurrent actor (``RecurrentPPO``'s ``MlpLstmPolicy``) rebuilt from its weights.

    One step maps the agent observations ``(m, obs_dim)`` and the hidden state ``(h, c)``, each
    ``(lstm_layers, m, lstm_hidden_size)``, to the actions and the next state: the LSTM (torch's
    own ``torch.lstm`` kernel, what ``torch.nn.LSTM`` runs, on a sequence of length 1), then the
    MLP head of ``layer_sizes`` with the Gaussian mean clipped to [-1, 1] (:class:`MLPActor`).

    Parameters
    ----------
    obs_dim : int
        Size of the observation fed to the LSTM.
    hidden_size : int
        LSTM hidden units per layer.
    num_layers : int
        Stacked LSTM layers, in [1, :data:`MAX_LSTM_LAYERS`].
    layer_sizes : list of int
        The head: ``[hidden_size, hidden..., action_dim]``.
    activation : str
        The head's hidden activation, one of :data:`ACTIVATIONS`.
    weights : mapping of str to numpy.ndarray
        ``lstm.weight_ih_l{i}`` ``(4 H, in)``, ``lstm.weight_hh_l{i}`` ``(4 H, H)``,
        ``lstm.bias_ih_l{i}``, ``lstm.bias_hh_l{i}`` ``(4 H,)``, and the head's ``layers.{i}.*``.
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_size: int,
        num_layers: int,
        layer_sizes: list[int],
        activation: str,
        weights: Mapping[str, np.ndarray],
    ) -> None:
        import torch

        if not (1 <= int(num_layers) <= MAX_LSTM_LAYERS):
            raise ValueError(f"lstm_layers must be in [1, {MAX_LSTM_LAYERS}], got {num_layers!r}")
        if int(layer_sizes[0]) != int(hidden_size):
            raise ValueError(f"layer_sizes must start with lstm_hidden_size {hidden_size}, got {layer_sizes}")
        expected = _lstm_tensors(int(obs_dim), int(hidden_size), int(num_layers))
        lstm = {k: v for k, v in weights.items() if k.startswith("lstm.")}
        if set(lstm) != set(expected):
            missing, extra = sorted(set(expected) - set(lstm)), sorted(set(lstm) - set(expected))
            raise ValueError(f"LSTM weights do not match the architecture: missing {missing}, unexpected {extra}")
        params = []
        for name, shape in expected.items():
            w = np.asarray(lstm[name], dtype=np.float32)
            if w.shape != shape:
                raise ValueError(f"weights {name} has shape {w.shape}, the architecture needs {shape}")
            if not np.all(np.isfinite(w)):
                raise ValueError(f"weights {name} hold non-finite values (NaN or infinity)")
            params.append(torch.from_numpy(w.copy()))
        self.head = MLPActor(
            layer_sizes, activation, "clip", {k: v for k, v in weights.items() if k.startswith("layers.")}
        )
        self.obs_dim, self.hidden_size, self.num_layers = int(obs_dim), int(hidden_size), int(num_layers)
        self._params = params

    def initial_state(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Zero hidden and cell states ``(lstm_layers, m, lstm_hidden_size)``, float32 (an episode start).

        Parameters
        ----------
        m : int
            Number of rows (sub-envs) of the batch.

        Returns
        -------
        tuple of numpy.ndarray
            The hidden and the cell state, zeros.
        """
        shape = (self.num_layers, int(m), self.hidden_size)
        return np.zeros(shape, np.float32), np.zeros(shape, np.float32)

    def step(
        self, obs: np.ndarray, state: tuple[np.ndarray, ...], deterministic: bool = True
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Actions ``(m, action_dim)`` in [-1, 1] and the next state, for observations ``(m, obs_dim)``.

        Parameters
        ----------
        obs : numpy.ndarray
            Agent observations, float32.
        state : tuple of numpy.ndarray
            ``(h, c)``, each ``(lstm_layers, m, lstm_hidden_size)``.
        deterministic : bool
            Accepted for the policy signature; the exported actor acts with the mode.

        Returns
        -------
        tuple
            ``(actions, (h, c))``.
        """
        import torch

        x = np.asarray(obs, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(f"obs must have shape (m, {self.obs_dim}), got {x.shape}")
        h0, c0 = (np.ascontiguousarray(s, dtype=np.float32) for s in state)
        shape = (self.num_layers, x.shape[0], self.hidden_size)
        if h0.shape != shape or c0.shape != shape:
            raise ValueError(f"state must be two arrays of shape {shape}, got {h0.shape} and {c0.shape}")
        with torch.inference_mode():
            seq = torch.from_numpy(np.ascontiguousarray(x))[None]
            out, h, c = torch.lstm(
                seq,
                (torch.from_numpy(h0), torch.from_numpy(c0)),
                self._params,
                True,
                self.num_layers,
                0.0,
                False,
                False,
                False,
            )
            latent = out[0].numpy().copy()
            new = (h.numpy().copy(), c.numpy().copy())
        a = self.head.raw(latent)
        if not np.all(np.isfinite(a)):
            raise ValueError("the actor's output is not finite (NaN) for this observation: its weights overflow")
        return np.clip(a, -1.0, 1.0).astype(np.float32), new


def _lstm_tensors(obs_dim: int, hidden: int, layers: int) -> dict[str, tuple[int, ...]]:
    """The LSTM's tensor names and shapes, in ``torch.nn.LSTM``'s flat-weights order."""
    out: dict[str, tuple[int, ...]] = {}
    for i in range(layers):
        out[f"lstm.weight_ih_l{i}"] = (4 * hidden, obs_dim if i == 0 else hidden)
        out[f"lstm.weight_hh_l{i}"] = (4 * hidden, hidden)
        out[f"lstm.bias_ih_l{i}"] = (4 * hidden,)
        out[f"lstm.bias_hh_l{i}"] = (4 * hidden,)
    return out


def lstm_parameter_count(obs_dim: int, hidden: int, layers: int) -> int:
    """Number of weights and biases of an LSTM of ``layers`` layers of ``hidden`` units fed ``obs_dim`` entries.

    Parameters
    ----------
    obs_dim : int
        Size of the LSTM's input (the agent's observation).
    hidden : int
        Hidden units per layer.
    layers : int
        Number of stacked layers.

    Returns
    -------
    int
        The parameter count (torch's ``nn.LSTM`` layout: input and hidden weights and biases per layer).
    """
    return sum(int(np.prod(s)) for s in _lstm_tensors(obs_dim, hidden, layers).values())


def recurrent_actor_parts(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The actor of a ``RecurrentPPO`` model: its tensors and ``agent.json``'s ``architecture``.

    Parameters
    ----------
    model : sb3_contrib.RecurrentPPO
        A model with the ``MlpLstmPolicy`` (the default flatten extractor, no gSDE, and the
        actor's own LSTM: ``shared_lstm`` False, the default).

    Returns
    -------
    tuple
        ``(tensors, architecture)``.
    """
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    if getattr(policy, "shared_lstm", False):
        raise ValueError("export needs the actor's own LSTM (shared_lstm=False, the default)")
    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise ValueError("export needs the default FlattenExtractor (MlpLstmPolicy)")
    if getattr(policy, "use_sde", False):
        raise ValueError("export does not support gSDE policies")
    lstm = policy.lstm_actor
    if lstm.bidirectional or lstm.batch_first or not lstm.bias or getattr(lstm, "proj_size", 0):
        raise ValueError("export needs a plain LSTM (unidirectional, with biases, no projection)")
    mods = [*policy.mlp_extractor.policy_net, policy.action_net]
    from torch import nn

    linears = [m for m in mods if isinstance(m, nn.Linear)]
    acts = {_activation_name(m) for m in mods if not isinstance(m, nn.Linear)}
    if len(mods) != 2 * len(linears) - 1 or None in acts or len(acts) > 1:
        raise ValueError(f"the actor's head must alternate Linear and one activation of {list(ACTIVATIONS)}")
    tensors = _actor_tensors(linears)
    for name in _lstm_tensors(lstm.input_size, lstm.hidden_size, lstm.num_layers):
        tensors[name] = getattr(lstm, name[len("lstm.") :]).detach().cpu().numpy().copy()
    arch = {
        "type": "lstm",
        "lstm_hidden_size": int(lstm.hidden_size),
        "lstm_layers": int(lstm.num_layers),
        "layer_sizes": [linears[0].in_features] + [lin.out_features for lin in linears],
        "activation": acts.pop() if acts else "tanh",
        "output": "clip",
    }
    return tensors, arch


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


def _actor_tensors(linears: Sequence[Any]) -> dict[str, np.ndarray]:
    """The ``layers.{i}.weight`` / ``layers.{i}.bias`` arrays of an actor's linear layers (copies)."""
    tensors = {}
    for i, lin in enumerate(linears):
        tensors[f"layers.{i}.weight"] = lin.weight.detach().cpu().numpy().copy()
        tensors[f"layers.{i}.bias"] = lin.bias.detach().cpu().numpy().copy()
    return tensors


def actor_of(model: Any) -> MLPActor | LSTMActor:
    """A snapshot of an SB3 model's deterministic actor as an :class:`MLPActor`.

    The same network, weights and output transform as :func:`export_agent` writes, without a file:
    its actions equal what the exported agent will do, and one call costs a plain torch forward
    (no SB3 ``predict`` overhead), which is what training evaluation needs.

    Parameters
    ----------
    model : stable_baselines3.PPO, SAC or TD3
        A model with an ``MlpPolicy`` (:func:`actor_layers`).

    Returns
    -------
    MLPActor or LSTMActor
        A copy: later training steps of ``model`` do not change it (an :class:`LSTMActor` for a
        ``RecurrentPPO`` model).
    """
    if hasattr(model.policy, "lstm_actor"):
        tensors, arch = recurrent_actor_parts(model)
        return LSTMActor(
            model.policy.lstm_actor.input_size,
            arch["lstm_hidden_size"],
            arch["lstm_layers"],
            arch["layer_sizes"],
            arch["activation"],
            tensors,
        )
    linears, activation, output = actor_layers(model)
    sizes = [linears[0].in_features] + [lin.out_features for lin in linears]
    return MLPActor(sizes, activation, output, _actor_tensors(linears))


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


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
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if not isinstance(spec, ResidualSpec):
        raise ValueError(f"spec must be a ResidualSpec, got {type(spec).__name__}")
    if hasattr(model.policy, "lstm_actor"):
        tensors, arch = recurrent_actor_parts(model)
        lstm = {"lstm_hidden_size": arch["lstm_hidden_size"], "lstm_layers": arch["lstm_layers"]}
        return write_agent_folder(
            folder, tensors, arch["layer_sizes"], arch["activation"], "clip", spec, algo, training, lstm=lstm
        )
    linears, activation, output = actor_layers(model)
    sizes = [linears[0].in_features] + [lin.out_features for lin in linears]
    obs_dim = int(np.prod(model.observation_space.shape))
    act_dim = int(np.prod(model.action_space.shape))
    if sizes[0] != obs_dim or sizes[-1] != act_dim:
        raise ValueError(f"actor layer sizes {sizes} do not match obs_dim {obs_dim} / action_dim {act_dim}")
    return write_agent_folder(folder, _actor_tensors(linears), sizes, activation, output, spec, algo, training)


def write_agent_folder(
    folder: str | Path,
    tensors: Mapping[str, np.ndarray],
    layer_sizes: Sequence[int],
    activation: str,
    output: str,
    spec: ResidualSpec,
    algo: str,
    training: Mapping[str, Any] | None = None,
    observation_normalization: Mapping[str, Any] | None = None,
    lstm: Mapping[str, int] | None = None,
) -> Path:
    """Write an actor's weights and description to an agent folder (``agent.json`` + weights).

    :func:`export_agent` calls it with a live SB3 model's layers; ``dhc-bench export`` with the
    layers read from a model's ``.zip`` as data (:func:`dhc_bench.agents.sb3_zip.read_sb3_zip`):
    the same weights give the same bytes.

    Parameters
    ----------
    folder : str or Path
        Output folder (created).
    tensors : mapping of str to numpy.ndarray
        ``layers.{i}.weight`` / ``layers.{i}.bias``, float32.
    layer_sizes : sequence of int
        ``[obs_dim, hidden..., action_dim]``.
    activation, output : str
        Hidden activation (:data:`ACTIVATIONS`) and output transform (:data:`OUTPUTS`).
    spec : ResidualSpec
        Base, scale, decision period and observation options of the residual task.
    algo : {"ppo", "sac", "td3"}
        The training algorithm.
    training : mapping, optional
        JSON-serializable provenance stored under ``training``; the installed SB3 and torch
        versions are added.
    observation_normalization : mapping, optional
        ``{"mean", "var", "epsilon", "clip"}`` of a ``VecNormalize`` the model was trained behind
        (:func:`dhc_bench.agents.sb3_zip.read_vecnormalize`), stored as ``agent.json``'s
        ``observation_normalization`` block and applied by the loaded actor.
    lstm : mapping, optional
        ``{"lstm_hidden_size", "lstm_layers"}`` of a recurrent actor (``architecture.type``
        ``"lstm"``): ``tensors`` then hold its ``lstm.*`` weights and ``layer_sizes`` is the head
        after the LSTM.

    Returns
    -------
    Path
        The folder.
    """
    import importlib.metadata

    import torch

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if not isinstance(spec, ResidualSpec):
        raise ValueError(f"spec must be a ResidualSpec, got {type(spec).__name__}")
    sizes = [int(n) for n in layer_sizes]
    obs_dim, act_dim = sizes[0], sizes[-1]
    if lstm is not None:
        obs_dim = int(np.shape(tensors["lstm.weight_ih_l0"])[1])
    if obs_dim != spec.obs_dim:
        raise ValueError(f"the model observes {obs_dim} entries but the spec gives {spec.obs_dim}")
    try:
        sb3_version = importlib.metadata.version("stable_baselines3")
    except importlib.metadata.PackageNotFoundError:  # reading a zip as data needs no SB3
        sb3_version = str(dict(training or {}).get("stable_baselines3", "unknown"))
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    wpath = out / WEIGHTS_FILE
    write_safetensors(wpath, tensors, {"format": AGENT_FORMAT[0]})
    meta = {
        "format": AGENT_FORMAT[0],
        "format_version": AGENT_FORMAT[1],
        "algo": algo,
        "architecture": {"type": "mlp", "layer_sizes": sizes, "activation": activation, "output": output},
        "obs_dim": obs_dim,
        "obs_names": list(residual_obs_names(spec.include_base_action, spec.frame_stack, spec.action_history)),
        "action_dim": act_dim,
        "residual": spec.to_dict(),
        "weights": {"file": WEIGHTS_FILE, "sha256": _sha256(wpath)},
        "training": {
            **dict(training or {}),
            "stable_baselines3": sb3_version,
            "torch": torch.__version__,
        },
    }
    if lstm is not None:
        meta["architecture"] = {
            **meta["architecture"],  # type: ignore[dict-item]
            "type": "lstm",
            "lstm_hidden_size": int(lstm["lstm_hidden_size"]),
            "lstm_layers": int(lstm["lstm_layers"]),
        }
    if observation_normalization is not None:
        meta["observation_normalization"] = dict(observation_normalization)
    (out / AGENT_JSON).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return out


# ----- loading -----------------------------------------------------------------------------------
_SHA256 = "[0-9a-f]{64}"


def _weights_file_rule(name: str) -> str | None:
    if name and Path(name).name == name and name.endswith(".safetensors") and name not in (".", ".."):
        return None
    return f"must be a .safetensors file name in the folder, got {name!r}"


def agent_schema() -> schema.Field:
    """The schema of ``agent.json`` (:mod:`dhc_bench.agents.schema`); cross-field rules: :func:`check_agent_json`."""
    return schema.mapping(
        {
            "format": schema.string(choices=[AGENT_FORMAT[0]]),
            "format_version": schema.integer(choices=[AGENT_FORMAT[1]]),
            "algo": schema.string(choices=ALGOS),
            "architecture": schema.mapping(
                {
                    "type": schema.string(choices=["mlp", "lstm"]),
                    "lstm_hidden_size": schema.integer(1, MAX_LAYER_WIDTH, required=False),
                    "lstm_layers": schema.integer(1, MAX_LSTM_LAYERS, required=False),
                    "layer_sizes": schema.array(
                        schema.integer(1, MAX_LAYER_WIDTH), min_items=2, max_items=MAX_LINEAR_LAYERS + 1
                    ),
                    "activation": schema.string(choices=ACTIVATIONS),
                    "output": schema.string(choices=OUTPUTS),
                }
            ),
            "obs_dim": schema.integer(1, MAX_LAYER_WIDTH),
            "obs_names": schema.array(schema.string(), required=False),
            "action_dim": schema.integer(choices=[1]),
            "residual": schema.mapping(
                {
                    "base": schema.string(choices=BASE_NAMES),
                    "base_kwargs": schema.mapping(extra=True, required=False),
                    "scale": schema.number(0.0, 1.0, exclusive_minimum=True),
                    "decision_period": schema.integer(1),
                    "include_base_action": schema.boolean(),
                    "action_history": schema.integer(0, MAX_ACTION_HISTORY, required=False),
                    "frame_stack": schema.integer(1, MAX_FRAME_STACK, required=False),
                    "error_gate": schema.number(0.0, MAX_ERROR_GATE, required=False),
                }
            ),
            "weights": schema.mapping(
                {"file": schema.string(check=_weights_file_rule), "sha256": schema.string(pattern=_SHA256)}
            ),
            "training": _training_schema(),
            "observation_normalization": schema.mapping(
                {
                    "mean": schema.array(schema.number(), min_items=1, max_items=MAX_LAYER_WIDTH),
                    "var": schema.array(schema.number(0.0), min_items=1, max_items=MAX_LAYER_WIDTH),
                    "epsilon": schema.number(0.0, exclusive_minimum=True),
                    "clip": schema.number(0.0, exclusive_minimum=True),
                },
                required=False,
            ),
            "deployment": schema.mapping(
                {
                    "authority": schema.number(0.0, 1.0, exclusive_minimum=True),
                    "trained_scale": schema.number(0.0, 1.0, exclusive_minimum=True),
                    "selected_on": schema.mapping(
                        {"suite": schema.string(check=_short_text), "hash": schema.string(check=_short_text)},
                        required=False,
                    ),
                },
                required=False,
            ),
        },
    )


def _short_text(value: str) -> str | None:
    if len(value) > 200 or not value.isprintable():
        return f"must be printable text of at most 200 characters, got {value[:40]!r}"
    return None


def _plain_values(value: Any) -> str | None:
    """Keyword arguments of the training env: numbers, strings, booleans or flat lists of them."""
    for k, v in value.items():
        items = v if isinstance(v, list) else [v]
        if len(items) > 64 or not all(isinstance(x, (bool, int, float, str)) or x is None for x in items):
            return f"must map names to numbers, strings, booleans or short lists of them; {k!r} is not"
    return None


def _training_schema() -> schema.Field:
    """Provenance of the training (informational): the keys that :mod:`dhc_bench.train` and export write."""
    text = schema.string(check=_short_text, required=False, nullable=True)
    return schema.mapping(
        {
            "env_id": text,
            "drift": text,
            "seed": schema.integer(0, 2**63 - 1, required=False, nullable=True),
            "timesteps": schema.integer(0, 2**63 - 1, required=False, nullable=True),
            "config_sha256": text,
            "run_hash": text,
            "env_kwargs": schema.mapping(extra=True, required=False, check=_plain_values),
            "source": text,
            "model_file": text,
            "model_sha256": text,
            "stable_baselines3": text,
            "torch": text,
        },
        required=False,
        nullable=True,
    )


def parameter_count(layer_sizes: Sequence[int]) -> int:
    """Number of weights and biases of an MLP with ``layer_sizes`` ``[in, hidden..., out]``.

    Parameters
    ----------
    layer_sizes : sequence of int
        The widths ``[in, hidden..., out]``, each >= 1; fewer than two entries describe no layer.

    Returns
    -------
    int
        The sum of ``(a + 1) * b`` over consecutive widths ``a, b`` (a weight matrix and a bias per
        linear layer), e.g. 8 -> 64 -> 1 has 641 parameters; 0 for fewer than two widths.
    """
    return sum((a + 1) * b for a, b in itertools.pairwise(layer_sizes))


def check_agent_json(meta: Any, where: str = AGENT_JSON) -> dict[str, Any]:
    """Validate a parsed ``agent.json``; return it with its :class:`ResidualSpec` under ``"spec"``.

    Checks the schema (:func:`agent_schema`), the size caps (:data:`MAX_LAYER_WIDTH`,
    :data:`MAX_LINEAR_LAYERS`, :data:`MAX_PARAMETERS`) and the cross-field rules, before anything is
    allocated.

    Parameters
    ----------
    meta : Any
        The parsed JSON.
    where : str
        The prefix of error messages: the file, e.g. ``"agents/zoo/ppo_pid_s0/agent.json"``.

    Returns
    -------
    dict
        A copy of ``meta`` with ``"spec"`` added.

    Raises
    ------
    SchemaError
        (a ``ValueError``) naming the field, e.g. ``agent.json: field 'architecture.activation' must be one of [...]``;
        a key the schema does not name (``class``, ``module``, ...) is refused.
    """
    schema.validate(meta, agent_schema(), where)
    meta = dict(meta)
    arch = meta["architecture"]
    sizes = arch["layer_sizes"]
    obs_dim, act_dim = meta["obs_dim"], meta["action_dim"]
    _check_recurrence(meta, where)
    n_params = _weights_count(arch, obs_dim)
    if n_params > MAX_PARAMETERS:
        raise schema.fail(
            where,
            "architecture.layer_sizes",
            f"gives {n_params} parameters, more than the limit of {MAX_PARAMETERS}, got {sizes}",
        )
    first, what = (
        (arch["lstm_hidden_size"], "architecture.lstm_hidden_size") if _is_lstm(arch) else (obs_dim, "obs_dim")
    )
    if sizes[0] != first:
        raise schema.fail(where, "architecture.layer_sizes", f"starts with {sizes[0]}, but {what} is {first}")
    if sizes[-1] != act_dim:
        raise schema.fail(where, "architecture.layer_sizes", f"ends with {sizes[-1]}, but action_dim is {act_dim}")
    res = meta["residual"]
    try:
        spec = ResidualSpec(
            base=res["base"],
            scale=res["scale"],
            decision_period=res["decision_period"],
            include_base_action=res["include_base_action"],
            base_kwargs=res.get("base_kwargs", {}),
            action_history=res.get("action_history", 0),
            frame_stack=res.get("frame_stack", 1),
            error_gate=res.get("error_gate", 0.0),
        )
    except ValueError as exc:
        raise schema.fail(where, "residual", f"is not valid: {exc}") from None
    if spec.obs_dim != obs_dim:
        raise schema.fail(
            where,
            "obs_dim",
            f"is {obs_dim}, but residual.include_base_action={spec.include_base_action}, "
            f"frame_stack={spec.frame_stack} and action_history={spec.action_history} give {spec.obs_dim}",
        )
    meta["spec"] = spec
    return meta


def _is_lstm(arch: Mapping[str, Any]) -> bool:
    return arch["type"] == "lstm"


def _weights_count(arch: Mapping[str, Any], obs_dim: int) -> int:
    """Weights and biases of an ``architecture`` (its LSTM, if any, fed ``obs_dim`` entries, then the MLP)."""
    n = parameter_count(arch["layer_sizes"])
    if _is_lstm(arch):
        n += lstm_parameter_count(obs_dim, arch["lstm_hidden_size"], arch["lstm_layers"])
    return n


def _check_recurrence(meta: Mapping[str, Any], where: str) -> None:
    """The cross-field rules of the ``lstm`` architecture (its sizes, its algo, no normalization)."""
    arch = meta["architecture"]
    lstm_keys = [k for k in ("lstm_hidden_size", "lstm_layers") if k in arch]
    if _is_lstm(arch):
        for key in ("lstm_hidden_size", "lstm_layers"):
            if key not in arch:
                raise schema.fail(where, f"architecture.{key}", "is required for architecture.type 'lstm'")
        if meta["algo"] != "recurrent-ppo":
            raise schema.fail(
                where, "architecture.type", f"is 'lstm', but algo is {meta['algo']!r}, not 'recurrent-ppo'"
            )
        if "observation_normalization" in meta:
            raise schema.fail(where, "observation_normalization", "is not supported with architecture.type 'lstm'")
    else:
        if lstm_keys:
            raise schema.fail(where, f"architecture.{lstm_keys[0]}", "is only allowed with architecture.type 'lstm'")
        if meta["algo"] == "recurrent-ppo":
            raise schema.fail(where, "architecture.type", "must be 'lstm' for algo 'recurrent-ppo'")


def _agent_folder(path: str | Path) -> tuple[Path, Path]:
    p = Path(path)
    if p.is_dir():
        return p, p / AGENT_JSON
    if p.name == AGENT_JSON and p.is_file():
        return p.parent, p
    if not p.exists():
        raise ValueError(f"no such folder: {p} (an agent is a folder with {AGENT_JSON} and its weights)")
    raise ValueError(f"not a folder: {p} (an agent is a folder with {AGENT_JSON} and its weights)")


def read_agent_json(path: str | Path) -> dict[str, Any]:
    """Read and validate an agent folder's ``agent.json`` (:func:`check_agent_json`).

    Parameters
    ----------
    path : str or Path
        The agent folder, or its ``agent.json``.

    Returns
    -------
    dict
        The validated description, with ``residual`` turned into a :class:`ResidualSpec` under
        ``"spec"`` and the folder under ``"_folder"``.

    Raises
    ------
    ValueError
        For a missing folder (``no such folder: ...``), a folder without ``agent.json``, or a bad
        one (naming the field).
    """
    folder, jpath = _agent_folder(path)
    where = str(folder / AGENT_JSON)
    if not jpath.is_file():
        raise ValueError(f"no {AGENT_JSON} in {folder} (an agent folder holds {AGENT_JSON} and its weights)")
    raw = _read_capped(jpath, MAX_AGENT_JSON_BYTES, where)
    meta = schema.loads_capped(raw, where, max_bytes=MAX_AGENT_JSON_BYTES, max_depth=MAX_AGENT_JSON_DEPTH)
    meta = check_agent_json(meta, where)
    meta["_folder"] = str(folder)
    return meta


def _read_capped(path: Path, max_bytes: int, where: str) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``, read once (a FIFO or device is refused, never read)."""
    size = path.stat().st_size
    if size > max_bytes:
        raise ValueError(f"{where}: file of {size} bytes is larger than the limit of {max_bytes} bytes")
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise ValueError(f"{where}: not a regular file")
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise ValueError(f"{where}: file is larger than the limit of {max_bytes} bytes")
    return raw


def agent_files(path: str | Path) -> list[Path]:
    """The files of an agent folder that belong to the agent, in name order; every other file is ignored unread.

    They are ``agent.json``, the weights file it names and, if present, :data:`OPTIONAL_FILES`
    (the training curve). Each is checked to be a regular file within its size cap (``agent.json``:
    :data:`MAX_AGENT_JSON_BYTES`; the weights: what the architecture allows; others:
    :data:`MAX_OPTIONAL_FILE_BYTES`) without being read; anything else in the folder (a stray file,
    a 20 GB sparse file, a FIFO, a subfolder) is never listed, opened or hashed.

    Parameters
    ----------
    path : str or Path
        The agent folder (validated: :func:`read_agent_json`).

    Returns
    -------
    list of Path
        The files, sorted by name.

    Raises
    ------
    ValueError
        For a file over its cap or one that is not a regular file, naming the folder and the file.
    """
    meta = read_agent_json(path)
    folder = Path(meta["_folder"])
    arch = meta["architecture"]
    caps = {
        AGENT_JSON: MAX_AGENT_JSON_BYTES,
        meta["weights"]["file"]: 8 + _MAX_AGENT_HEADER + 4 * _weights_count(arch, meta["obs_dim"]),
    }
    files = []
    for name in sorted({*caps, *OPTIONAL_FILES}):
        p = folder / name
        if name in OPTIONAL_FILES and not os.path.lexists(p):
            continue
        try:
            st = os.stat(p)
        except OSError as exc:
            raise ValueError(f"{folder}: file {name} cannot be read ({exc.strerror})") from None
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{folder}: file {name} is not a regular file")
        cap = caps.get(name, MAX_OPTIONAL_FILE_BYTES)
        if st.st_size > cap:
            raise ValueError(f"{folder}: file {name} has {st.st_size} bytes, more than the limit of {cap}")
        files.append(p)
    return files


def _expected_tensors(layer_sizes: Sequence[int]) -> dict[str, tuple[int, ...]]:
    out: dict[str, tuple[int, ...]] = {}
    for i in range(len(layer_sizes) - 1):
        out[f"layers.{i}.weight"] = (layer_sizes[i + 1], layer_sizes[i])
        out[f"layers.{i}.bias"] = (layer_sizes[i + 1],)
    return out


def _probe_observations(obs_dim: int) -> np.ndarray:
    """Observations the actor must map to finite actions: zeros, unit and large pushes, random ones."""
    eye = np.eye(obs_dim, dtype=np.float32)
    rng = np.random.default_rng(0)
    return np.concatenate(
        [np.zeros((1, obs_dim), np.float32), eye, -eye, 100.0 * eye, -100.0 * eye, rng.normal(size=(64, obs_dim))]
    ).astype(np.float32)


def _normalization(meta: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """``agent.json``'s ``observation_normalization`` block, its lengths checked against ``obs_dim``."""
    norm = meta.get("observation_normalization")
    if norm is None:
        return None
    for key in ("mean", "var"):
        if len(norm[key]) != meta["obs_dim"]:
            raise schema.fail(
                AGENT_JSON,
                f"observation_normalization.{key}",
                f"has {len(norm[key])} entries, but obs_dim is {meta['obs_dim']}",
            )
    return norm


def load_actor(path: str | Path) -> tuple[MLPActor | LSTMActor, dict[str, Any]]:
    """Rebuild the actor network of an agent folder (no unpickling).

    In order, before anything is allocated: ``agent.json`` (schema and size caps), the weights
    file's size, its safetensors header against ``architecture.layer_sizes`` (names, dtype, shapes,
    offsets); then the file is read once (SHA-256 and data), the weights are checked to be finite,
    and the actor is checked to give finite actions on probe observations.

    Parameters
    ----------
    path : str or Path
        The agent folder (``agent.json`` + weights).

    Returns
    -------
    tuple
        ``(actor, meta)``: the :class:`MLPActor` (:class:`LSTMActor` for an ``lstm``
        architecture) and the validated ``agent.json`` (:func:`read_agent_json`).
    """
    meta = read_agent_json(path)
    folder = Path(meta["_folder"])
    fname = meta["weights"]["file"]
    wpath = folder / fname
    where = str(folder / AGENT_JSON)
    if not wpath.is_file():
        raise ValueError(f"{where}: field 'weights.file' names {fname!r}, which is not in {folder}")
    arch = meta["architecture"]
    expected = _expected_tensors(arch["layer_sizes"])
    if _is_lstm(arch):
        expected.update(_lstm_tensors(meta["obs_dim"], arch["lstm_hidden_size"], arch["lstm_layers"]))
    n_data = 4 * _weights_count(arch, meta["obs_dim"])
    size = wpath.stat().st_size
    if size > 8 + _MAX_AGENT_HEADER + n_data:
        raise ValueError(
            f"{wpath}: file of {size} bytes is larger than architecture.layer_sizes {arch['layer_sizes']} allows "
            f"({n_data} data bytes + a header of <= {_MAX_AGENT_HEADER} bytes)"
        )
    header, n, _ = read_safetensors_header(wpath, max_header=_MAX_AGENT_HEADER)
    shapes = {k: tuple(v["shape"]) for k, v in header.items() if k != "__metadata__"}
    if set(shapes) != set(expected):
        missing, extra = sorted(set(expected) - set(shapes)), sorted(set(shapes) - set(expected))
        raise ValueError(
            f"{where}: field 'architecture' does not match {fname}: the weights do not match "
            f"architecture.layer_sizes: missing {missing}, unexpected {extra}"
        )
    for name, shape in expected.items():
        if shapes[name] != shape:
            raise ValueError(
                f"{where}: field 'architecture' does not match {fname}: weights {name} has shape "
                f"{shapes[name]}, architecture.layer_sizes needs {shape}"
            )
    tensors, digest = read_safetensors_data(wpath, header, n)
    if digest != meta["weights"]["sha256"]:
        raise ValueError(f"{where}: field 'weights.sha256' does not match the contents of {fname}")
    for name in expected:
        if not np.all(np.isfinite(tensors[name])):
            raise ValueError(f"{wpath}: weights {name} hold non-finite values (NaN or infinity)")
    actor: MLPActor | LSTMActor
    if _is_lstm(arch):
        actor = LSTMActor(
            meta["obs_dim"],
            arch["lstm_hidden_size"],
            arch["lstm_layers"],
            arch["layer_sizes"],
            arch["activation"],
            tensors,
        )
        probes = _probe_observations(meta["obs_dim"])
        with np.errstate(all="ignore"):
            try:
                probe, _ = actor.step(probes, actor.initial_state(len(probes)))
            except ValueError:
                probe = np.full(1, np.nan)
    else:
        actor = MLPActor(arch["layer_sizes"], arch["activation"], arch["output"], tensors, _normalization(meta))
        with np.errstate(all="ignore"):
            probe = actor.raw(_probe_observations(arch["layer_sizes"][0]))
    if not np.all(np.isfinite(probe)):
        raise ValueError(f"{wpath}: the actor gives NaN actions on probe observations: its weights overflow")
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
    A shipped agent (``agents/zoo/`` in the repository, ``dhc_bench/agents/zoo/`` installed):

    >>> from dhc_bench.agents.registry import ZOO_DIR
    >>> agent = load_agent(ZOO_DIR / "ppo_pid_s0")
    >>> agent.metadata["algo"], agent.metadata["residual"]["base"]
    ('ppo', 'pid')
    >>> from dhc_bench.eval.rollout import rollout
    >>> episode = rollout(lambda env: load_agent(ZOO_DIR / "ppo_pid_s0", env), "DHC-Step-v0", seed=0)
    >>> episode.terminated
    False
    """
    from dhc_env import CylinderParams, LuGreParams

    actor, meta = load_actor(path)
    spec: ResidualSpec = meta["spec"]
    source = env if env is not None else PlantModel(CylinderParams(), LuGreParams(), 1e-3)
    try:
        base = make_base(spec.base, source, **spec.base_kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{meta['_folder']}/{AGENT_JSON}: field 'residual.base_kwargs' is not valid for base {spec.base!r}: {exc}"
        ) from None
    agent = ResidualAgent(base, actor, spec)
    agent.metadata = {k: v for k, v in meta.items() if not k.startswith("_") and k != "spec"}
    return agent
