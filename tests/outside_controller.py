"""An outside controller, as a user would write one in their own package (used by tests/test_registry.py)."""

from __future__ import annotations

from typing import Any

import numpy as np


class HoldStill:
    """A controller that always commands zero: the simplest valid ``module:Class`` agent."""

    def __init__(self, env: Any) -> None:
        self.env = env

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        shape = (1,) if obs.ndim == 1 else (obs.shape[0], 1)
        return np.zeros(shape, dtype=np.float32), None

    def describe(self) -> dict[str, Any]:
        return {"name": "hold still", "observes": [], "knows": "nothing"}


def not_a_class(env: Any) -> None:
    """A function: refused as an agent before it is called."""
    raise AssertionError("must never be called")


class NoPredict:
    """A class without predict: refused before it is built."""

    def __init__(self, env: Any) -> None:
        raise AssertionError("must never be built")
