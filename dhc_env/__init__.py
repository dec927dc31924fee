"""dhc_env: a Gymnasium environment of a digital hydraulic cylinder with drifting LuGre friction.

Importing the package registers the tasks:

========================  ============================================================
ID                        task
========================  ============================================================
``DHC-Step-v0``           1e-4 m step, 100 N load step at 0.5 s (paper Fig. 4)
``DHC-Ramp-v0``           5e-5 m/s low-speed ramp (paper Fig. 5)
``DHC-Triangle-v0``       +-10 um triangle, period 0.8 s (paper Fig. 6)
``DHC-Tracking-v0``       randomized steps, ramps, triangles, sines and loads
========================  ============================================================

``gymnasium.make("dhc_env:DHC-Step-v0")`` works without importing the package first.
``gymnasium.make_vec(ID, num_envs=N)`` gives the native vector env
:class:`~dhc_env.vector.DHCVectorEnv` (all N cylinders in one kernel call; ``vectorization_mode=
"sync"`` still gives Gymnasium's ``SyncVectorEnv``); :mod:`dhc_env.sb3` adapts it to
Stable-Baselines3 (imported on demand: this package does not import Stable-Baselines3).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .drift import SCENARIOS, DriftSpec, Profile, make_drift
from .env import ACTION_SCALE, OBS_NAMES, OBS_SCALES, OBS_UNITS, DHCEnv
from .params import FRICTION_FIELDS, CylinderParams, LuGreParams, paper_preset
from .vector import DHCVectorEnv

__all__ = [
    "ACTION_SCALE",
    "ENV_IDS",
    "FRICTION_FIELDS",
    "OBS_NAMES",
    "OBS_SCALES",
    "OBS_UNITS",
    "SCENARIOS",
    "CylinderParams",
    "DHCEnv",
    "DHCVectorEnv",
    "DriftSpec",
    "LuGreParams",
    "Profile",
    "make_drift",
    "paper_preset",
]

__version__ = "0.1.0"

#: Registered IDs and their task names.
ENV_IDS: dict[str, str] = {
    "DHC-Step-v0": "step",
    "DHC-Ramp-v0": "ramp",
    "DHC-Triangle-v0": "triangle",
    "DHC-Tracking-v0": "tracking",
}

#: The three tasks of the paper (the tracking task is for training).
PAPER_IDS: tuple[str, ...] = ("DHC-Step-v0", "DHC-Ramp-v0", "DHC-Triangle-v0")

for _id, _task in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="dhc_env.env:DHCEnv",
            vector_entry_point="dhc_env.vector:DHCVectorEnv",
            kwargs={"task": _task},
            max_episode_steps=2000,
        )
