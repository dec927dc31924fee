"""Accuracy of the plant kernel's default integrator against a Radau reference, in closed loop.

The default integrator (RK4, 20 substeps per 1 ms period) must stay within 1e-8 m of Radau IIA
(rtol 1e-10) in piston position over a closed-loop run of each paper task. The reference itself
is checked to be converged far below that bound. The full 2-s runs take ~15 s of Radau each and
are marked ``slow`` (``make test-slow``); the default run keeps short windows of every task at the
same bound. Never loosen :data:`BOUND`: if the kernel misses it, the kernel has a problem.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.bench.policies import CONTROLLERS, named_policy, pid_policy, proportional_policy
from dhc_env import ACTION_SCALE
from dhc_env.validation import DEFAULT_ATOL, simulate_kernel, simulate_reference

#: Largest allowed position error of the default integrator against Radau [m].
BOUND = 1e-8

#: Short windows of the default run [control steps]: the step task's window covers the 100 N
#: load step at 0.5 s, the triangle's its first reversal at 0.2 s.
SHORT_STEPS = {"step": 600, "ramp": 300, "triangle": 300}


def _worst_error(env_kwargs: dict, controller: str, n_steps: int) -> tuple[float, dict, dict]:
    ref = simulate_reference(env_kwargs, named_policy(controller), n_steps)
    fix = simulate_kernel(env_kwargs, named_policy(controller), n_steps)  # the env's default: rk4 x 20
    assert fix["integrator"] == "rk4" and fix["substeps"] == 20
    return float(np.max(np.abs(fix["x"] - ref["x"]))), ref, fix


@pytest.mark.parametrize("task", ["step", "ramp", "triangle"])
def test_rk4x20_matches_radau_short(task: str) -> None:
    err, ref, _ = _worst_error({"task": task}, "PID-B", SHORT_STEPS[task])
    # friction must matter: the piston slips (mm/s) rather than creeping at the reference speed
    assert np.max(np.abs(ref["v"])) > 1e-3
    assert err <= BOUND, f"{task}: rk4 x 20 is {err:.3e} m off Radau (bound {BOUND:.0e} m)"


def test_rk4x20_matches_radau_short_proportional_and_drift() -> None:
    ref = simulate_reference({"task": "step", "drift": "warmup"}, proportional_policy(), 300)
    fix = simulate_kernel({"task": "step", "drift": "warmup"}, proportional_policy(), 300)
    err = float(np.max(np.abs(fix["x"] - ref["x"])))
    assert err <= BOUND, f"step, warmup drift, PI: rk4 x 20 is {err:.3e} m off Radau"


@pytest.mark.slow
@pytest.mark.parametrize("controller", list(CONTROLLERS))
@pytest.mark.parametrize("task", ["step", "ramp", "triangle"])
def test_rk4x20_matches_radau_2s(task: str, controller: str) -> None:
    err, ref, _ = _worst_error({"task": task}, controller, 2000)
    assert np.max(np.abs(ref["v"])) > 1e-3
    assert err <= BOUND, f"{task}: rk4 x 20 is {err:.3e} m off Radau over 2 s (bound {BOUND:.0e} m)"


@pytest.mark.slow
def test_rk4x20_matches_radau_2s_warmup_drift() -> None:
    err, _, _ = _worst_error({"task": "step", "drift": "warmup"}, "PID-B", 2000)
    assert err <= BOUND, f"step, warmup drift: rk4 x 20 is {err:.3e} m off Radau over 2 s"


def test_reference_is_converged() -> None:
    """Radau at rtol 1e-10 agrees with rtol 1e-12 a thousand times tighter than the bound."""
    n = 100  # the first slip of the step task
    a = simulate_reference({"task": "step"}, pid_policy(), n)
    b = simulate_reference({"task": "step"}, pid_policy(), n, rtol=1e-12, atol=tuple(t * 1e-2 for t in DEFAULT_ATOL))
    assert np.max(np.abs(a["v"])) > 1e-3
    assert np.max(np.abs(a["x"] - b["x"])) <= BOUND * 1e-3


def test_refined_kernel_converges_to_reference() -> None:
    """RK4 with 200 substeps lands much closer to Radau than with 20: both see the same problem."""
    n = 100
    ref = simulate_reference({"task": "step"}, pid_policy(), n)
    e20 = np.max(np.abs(simulate_kernel({"task": "step"}, pid_policy(), n, "rk4", 20)["x"] - ref["x"]))
    e200 = np.max(np.abs(simulate_kernel({"task": "step"}, pid_policy(), n, "rk4", 200)["x"] - ref["x"]))
    assert e200 < 0.1 * e20 or e200 < 1e-12


@pytest.mark.parametrize(
    "env_kwargs",
    [{"task": "ramp"}, {"task": "step", "drift": "warmup"}, {"task": "tracking", "drift": "random"}],
)
def test_simulate_kernel_is_the_env_loop(env_kwargs: dict) -> None:
    """The kernel loop reproduces gym.make(...).step when fed the same controller outputs.

    The action ``u / ACTION_SCALE`` maps back to ``u`` within a rounding error, hence the 1e-15 m.
    """
    n = 200
    fix = simulate_kernel(env_kwargs, pid_policy(), n)
    env_id = next(i for i, task in dhc_env.ENV_IDS.items() if task == env_kwargs["task"] and i.endswith("-v0"))
    env = gym.make(env_id, **{k: v for k, v in env_kwargs.items() if k != "task"})
    env.reset(seed=0)
    xs = []
    for k in range(n):
        _, _, term, trunc, info = env.step(np.array([fix["u"][k] / ACTION_SCALE]))
        assert not term and not trunc
        xs.append(info["x"])
    env.close()
    np.testing.assert_allclose(np.array(xs), fix["x"][1:], rtol=0, atol=1e-15)
