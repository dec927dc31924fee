"""The names shared by the agent format, the residual task and ``dhc-bench train`` (one owner each).

Kept in a module without imports, so that the command line can offer them as choices without
loading numpy, torch or the environment. :mod:`dhc_bench.agents.loading` and
:mod:`dhc_bench.agents.residual` re-export them.
"""

from __future__ import annotations

__all__ = ["ACTIVATIONS", "ALGOS", "BASE_NAMES", "OUTPUTS"]

#: Algorithms whose actors can be trained and exported (``agent.json``'s ``algo``, ``--algo``).
#: ``"recurrent-ppo"`` is sb3-contrib's ``RecurrentPPO`` (the ``contrib`` extra), an LSTM actor.
ALGOS: tuple[str, ...] = ("ppo", "sac", "td3", "recurrent-ppo")
#: Hidden-layer activations of an exported MLP (``architecture.activation``; the training
#: configuration's ``model.policy_kwargs.activation_fn``).
ACTIVATIONS: tuple[str, ...] = ("tanh", "relu", "elu", "leaky_relu")
#: Output transforms: ``clip`` (PPO's Gaussian mean clipped to [-1, 1]); ``tanh`` (SAC, TD3).
OUTPUTS: tuple[str, ...] = ("clip", "tanh")
#: Names of the built-in residual bases (``residual.base``, ``--base``).
#: ``"pid+ff:tuned"``, ``"adaptive:v1"`` and ``"adaptive:v1:tuned"`` are the registered controllers of those
#: names (the strong bases of the v1 plant: the tuned zero, and the paper's law engineered for the v1 sensors,
#: untuned and tuned).
BASE_NAMES: tuple[str, ...] = ("pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none")
