"""Shared fixtures of the test suite.

``env_id`` parametrizes a test over every registered environment ID (``dhc_env.ENV_IDS``), so a
new registration is tested without editing the tests. Torch, when something imports it (SB3 does),
must run on one thread on this 2-core machine: the environment variables below are set before any
import of torch, and the fixture ``one_torch_thread`` is for tests that import it (e.g. through SB3).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# the leaderboard's trusted reference results are cached here, not in the user's home
os.environ.setdefault(
    "DHC_BENCH_CACHE", os.path.join(os.path.dirname(os.path.dirname(__file__)), ".pytest_cache", "dhc-bench")
)
# numba's on-disk cache of the compiled kernels is not redirected: it stays where numba keeps it
# ($NUMBA_CACHE_DIR, else __pycache__ next to the sources), so the tests, the CLI runs and the fuzz
# workers they start (which inherit this environment) all use the same, warm cache when there is one.
# A cold cache makes the first env of a process compile for about a minute; the tests that wait for
# a subprocess wait for what it prints or writes, with limits that allow for that.

import pytest

import dhc_env

#: Every registered ID, in registration order.
ALL_ENV_IDS: tuple[str, ...] = tuple(dhc_env.ENV_IDS)


@pytest.fixture(params=ALL_ENV_IDS)
def env_id(request: pytest.FixtureRequest) -> str:
    """One registered environment ID; a test using it runs once per ID."""
    return request.param


@pytest.fixture(scope="session")
def all_env_ids() -> tuple[str, ...]:
    """Every registered environment ID."""
    return ALL_ENV_IDS


@pytest.fixture
def one_torch_thread() -> None:
    """Import torch and restrict it to one thread (two threads are ~10x slower on this machine)."""
    import torch

    torch.set_num_threads(1)


@pytest.fixture
def tiny_run() -> dict:
    """Overrides of a training configuration for a run of seconds: 2 envs, one 64-step PPO update, no evaluation."""
    return {
        "eval": {"seeds": [0], "scenarios": ["wear"], "freq": 0},
        "progress_bar": False,
        "checkpoint_freq": 0,
        "n_envs": 2,
        "model": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    }
