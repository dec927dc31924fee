"""dhc_env: a Gymnasium environment of a digital hydraulic cylinder with drifting LuGre friction.

Importing the package registers the tasks:

========================  ============================================================
ID                        task
========================  ============================================================
``DHC-Step-v0``           1e-4 m step, 100 N load step at 0.5 s (paper Fig. 4)
``DHC-Ramp-v0``           5e-5 m/s low-speed ramp (paper Fig. 5)
``DHC-Triangle-v0``       +-10 um triangle, period 0.8 s (paper Fig. 6)
``DHC-Tracking-v0``       randomized steps, ramps, triangles, sines and loads
``DHC-Step-v1`` ...       the same four tasks on the v1 plant: realistic sensors, one period
                          of actuation delay (``DHC-Ramp-v1``, ``DHC-Triangle-v1``,
                          ``DHC-Tracking-v1``)
========================  ============================================================

``gymnasium.make("dhc_env:DHC-Step-v0")`` works without importing the package first.
``gymnasium.make_vec(ID, num_envs=N)`` gives the native vector env
:class:`~dhc_env.vector.DHCVectorEnv` (all N cylinders in one kernel call; ``vectorization_mode=
"sync"`` still gives Gymnasium's ``SyncVectorEnv``); :mod:`dhc_env.sb3` adapts it to
Stable-Baselines3 (imported on demand: this package does not import Stable-Baselines3).
"""

from __future__ import annotations

import warnings

from gymnasium.envs.registration import register, registry

from .core import PlantModel
from .drift import SCENARIOS, DriftSpec, Profile, make_drift
from .env import ACTION_SCALE, OBS_NAMES, OBS_SCALES, OBS_UNITS, DHCEnv
from .params import FRICTION_FIELDS, SENSING_PROFILES, CylinderParams, LuGreParams, SensingParams, paper_preset
from .vector import DHCVectorEnv

__all__ = [
    "ACTION_SCALE",
    "ENV_IDS",
    "FRICTION_FIELDS",
    "OBS_NAMES",
    "OBS_SCALES",
    "OBS_UNITS",
    "PAPER_IDS",
    "SCENARIOS",
    "SENSING_PROFILES",
    "V1_IDS",
    "CylinderParams",
    "DHCEnv",
    "DHCVectorEnv",
    "DriftSpec",
    "LuGreParams",
    "PlantModel",
    "Profile",
    "SensingParams",
    "make_drift",
    "paper_preset",
]

__version__ = "0.1.0"

_TASK_NAMES = {"Step": "step", "Ramp": "ramp", "Triangle": "triangle", "Tracking": "tracking"}

#: Registered IDs and their task names: the v0 (ideal, the paper's) and v1 (realistic) plants.
ENV_IDS: dict[str, str] = {f"DHC-{name}-v{ver}": task for ver in (0, 1) for name, task in _TASK_NAMES.items()}

#: The three tasks of the paper on the v0 plant (the tracking task is for training).
PAPER_IDS: tuple[str, ...] = ("DHC-Step-v0", "DHC-Ramp-v0", "DHC-Triangle-v0")
#: The same three tasks on the v1 plant.
V1_IDS: tuple[str, ...] = ("DHC-Step-v1", "DHC-Ramp-v1", "DHC-Triangle-v1")

for _id, _task in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="dhc_env.env:DHCEnv",
            vector_entry_point="dhc_env.vector:DHCVectorEnv",
            kwargs={"task": _task, "version": int(_id[-1])},
            max_episode_steps=2000,
        )

# The v0 IDs are the paper's ideal plant, kept on purpose beside v1: Gymnasium's "out of date" warning
# on making them would be misleading, so it is silenced for these IDs only.
warnings.filterwarnings("ignore", message=r".*The environment DHC-\w+-v0 is out of date", category=DeprecationWarning)
