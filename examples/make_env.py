"""Make the environment by its ID, run a PID episode and print its IAE.

Shows the three ways to get the digital hydraulic cylinder:

* ``gym.make("DHC-Step-v0")`` after ``import dhc_env`` (the import registers the IDs);
* ``gym.make("dhc_env:DHC-Ramp-v0")``, which imports the package itself;
* ``gym.make_vec("DHC-Step-v0", num_envs=8)``, the native vector env (all cylinders in one kernel call).

Each is driven by the PID-B baseline (:class:`dhc_bench.agents.pid.PIDController`) for one episode,
and the integral of the absolute tracking error (IAE, trapezoid rule over the samples including
the reset one, as :func:`dhc_bench.eval.metrics.iae` computes it) is printed in um*s.

Run::

    python examples/make_env.py            # full 2-s episodes
    python examples/make_env.py --short    # 0.3-s episodes, a few seconds in all
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import dhc_env  # noqa: F401  (registers DHC-Step-v0, DHC-Ramp-v0, DHC-Triangle-v0, DHC-Tracking-v0)
from dhc_bench.agents.base import PlantModel
from dhc_bench.agents.pid import PIDController


def trapezoid_iae(abs_errors: np.ndarray, dt: float) -> np.ndarray:
    """IAE [m s] of sampled absolute errors by the trapezoid rule.

    Parameters
    ----------
    abs_errors : numpy.ndarray
        ``|x_ref - x|`` [m], shape ``(n_samples,)`` or ``(n_samples, n_envs)``.
    dt : float
        Sample period [s].

    Returns
    -------
    numpy.ndarray
        IAE per column [m s] (a 0-d array for a single series).
    """
    e = np.asarray(abs_errors, dtype=float)
    return 0.5 * dt * (e[1:] + e[:-1]).sum(axis=0)


def run_single(env_id: str, max_steps: int) -> float:
    """Run PID-B on ``gym.make(env_id)`` for one episode (at most ``max_steps`` steps).

    Parameters
    ----------
    env_id : str
        A registered ID, optionally with its module prefix (``"dhc_env:DHC-Ramp-v0"``).
    max_steps : int
        Stop after this many 1-ms steps (2000 is a whole episode).

    Returns
    -------
    float
        IAE of the episode [m s].
    """
    env = gym.make(env_id)
    ctrl = PIDController(env)  # built from the env's nominal parameters
    obs, info = env.reset(seed=0)
    errors = [abs(info["x_ref"] - info["x"])]
    start = True
    for _ in range(max_steps):
        action, _ = ctrl.predict(obs, episode_start=start)
        start = False
        obs, _reward, terminated, truncated, info = env.step(action)
        errors.append(abs(info["x_ref"] - info["x"]))
        if terminated or truncated:
            break
    env.close()
    return float(trapezoid_iae(np.array(errors), 1e-3))


def run_vector(env_id: str, num_envs: int, max_steps: int) -> np.ndarray:
    """Run PID-B on ``gym.make_vec(env_id, num_envs=num_envs)`` for one episode of every sub-env.

    Parameters
    ----------
    env_id : str
        A registered ID.
    num_envs : int
        Number of cylinders stepped together.
    max_steps : int
        Stop after this many 1-ms steps (the vector env truncates at 2000 by itself).

    Returns
    -------
    numpy.ndarray
        IAE of each sub-env [m s], shape ``(num_envs,)``.
    """
    venv = gym.make_vec(env_id, num_envs=num_envs)
    cfg = venv.config  # a vector env is not a single env: give the controller its nominal model
    ctrl = PIDController(PlantModel(cfg.cylinder, cfg.friction, cfg.dt))
    obs, info = venv.reset(seed=0)  # sub-env i is seeded 0 + i
    errors = [np.abs(info["x_ref"] - info["x"])]
    start = np.ones(num_envs, dtype=bool)
    for _ in range(max_steps):
        action, _ = ctrl.predict(obs, episode_start=start)
        start[:] = False
        obs, _reward, terminated, truncated, info = venv.step(action)
        errors.append(np.abs(info["x_ref"] - info["x"]))
        if np.any(terminated | truncated):
            break
    venv.close()
    return trapezoid_iae(np.array(errors), cfg.dt)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python examples/make_env.py [--short]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="0.3-s episodes instead of 2 s (a smoke run)")
    parser.add_argument("--num-envs", type=int, default=8, help="sub-envs of the vector env (default: 8)")
    args = parser.parse_args(argv)
    steps = 300 if args.short else 2000
    span = f"first {steps * 1e-3:g} s" if args.short else "whole episode"

    j = run_single("DHC-Step-v0", steps)
    print(f"DHC-Step-v0 (gym.make): PID-B IAE = {j * 1e6:.3f} um*s ({span})")
    j = run_single("dhc_env:DHC-Ramp-v0", steps)
    print(f"dhc_env:DHC-Ramp-v0 (module prefix): PID-B IAE = {j * 1e6:.3f} um*s ({span})")
    js = run_vector("DHC-Step-v0", args.num_envs, steps)
    print(
        f"DHC-Step-v0 (gym.make_vec, num_envs={args.num_envs}): PID-B IAE = {js.mean() * 1e6:.3f} um*s mean, "
        f"{js.min() * 1e6:.3f}..{js.max() * 1e6:.3f} over sub-envs ({span})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
