"""dhc_env: a Gymnasium environment of a digital hydraulic cylinder with drifting LuGre friction.

Importing the package registers the tasks:

========================  ============================================================
ID                        task
========================  ============================================================
``DHC-Step-v0``           1e-4 m step, 100 N load step at 0.5 s (paper Fig. 4)
``DHC-Ramp-v0``           5e-5 m/s low-speed ramp (paper Fig. 5)
``DHC-Triangle-v0``       +-10 um triangle, period 0.8 s (paper Fig. 6)
``DHC-Tracking-v0``       randomized steps, ramps, triangles, sines and loads
``DHC-MicroStep-v0``      1-5 um moves from rest under a swinging load (benchmark v2's step)
``DHC-Step-v1`` ...       the same five tasks on the v1 plant: realistic sensors, one period
                          of actuation delay (``DHC-Ramp-v1``, ``DHC-Triangle-v1``,
                          ``DHC-Tracking-v1``, ``DHC-MicroStep-v1``)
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
from .tasks import ENV_IDS, EPISODE_STEPS, TASKS, Task, register_task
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
    "TASKS",
    "V1_IDS",
    "CylinderParams",
    "DHCEnv",
    "DHCVectorEnv",
    "DriftSpec",
    "LuGreParams",
    "PlantModel",
    "Profile",
    "SensingParams",
    "Task",
    "make_drift",
    "paper_preset",
    "register_task",
]

__version__ = "0.1.0"

#: The paper's three tasks (the tracking task is for training): the suites' and the board's tasks.
_PAPER_TASKS: tuple[str, ...] = ("step", "ramp", "triangle")
#: The three tasks of the paper on the v0 plant.
PAPER_IDS: tuple[str, ...] = tuple(TASKS[t].env_id(0) for t in _PAPER_TASKS)
#: The same three tasks on the v1 plant.
V1_IDS: tuple[str, ...] = tuple(TASKS[t].env_id(1) for t in _PAPER_TASKS)

for _id, _task in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="dhc_env.env:DHCEnv",
            vector_entry_point="dhc_env.vector:DHCVectorEnv",
            kwargs={"task": _task, "version": int(_id[-1])},
            max_episode_steps=EPISODE_STEPS,
        )

# The v0 IDs are the paper's ideal plant, kept on purpose beside v1: Gymnasium's "out of date" warning
# on making them would be misleading, so it is silenced for these IDs only.
warnings.filterwarnings("ignore", message=r".*The environment DHC-\w+-v0 is out of date", category=DeprecationWarning)
