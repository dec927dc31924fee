"""Run Gymnasium's and Stable-Baselines3's environment checkers on every registered DHC ID.

For each ID of :data:`dhc_env.ENV_IDS`, :func:`gymnasium.utils.env_checker.check_env` and
:func:`stable_baselines3.common.env_checker.check_env` are run on the unwrapped environment (the
checkers want the raw env, not the ``TimeLimit``/``OrderEnforcing`` wrappers of ``gym.make``). A
line per ID says whether both passed and lists any warning they raised; the exit code is 1 if a
checker failed.

Run::

    python examples/check_env.py            # every ID, every check
    python examples/check_env.py --short    # the same, skipping Gymnasium's render check
"""

from __future__ import annotations

import argparse
import re
import traceback
import warnings
from collections.abc import Sequence

import gymnasium as gym
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import dhc_env

#: ANSI colour codes Gymnasium puts around its warnings.
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def check_one(env_id: str, skip_render: bool) -> tuple[bool, list[str]]:
    """Run both checkers on one ID.

    Parameters
    ----------
    env_id : str
        A registered ID.
    skip_render : bool
        Skip Gymnasium's render check (faster).

    Returns
    -------
    tuple of (bool, list of str)
        Whether both checkers passed, and the distinct warning messages they raised.
    """
    messages: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id).unwrapped
        try:
            gym_check_env(env, skip_render_check=skip_render)
            sb3_check_env(env, warn=True, skip_render_check=True)
            ok = True
        except Exception:  # a checker failure is reported, not raised: the other IDs still run
            messages.append(traceback.format_exc(limit=1).strip().splitlines()[-1])
            ok = False
        finally:
            env.close()
    for w in caught:
        text = _ANSI.sub("", str(w.message)).splitlines()[0]
        if text not in messages:
            messages.append(text)
    return ok, messages


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python examples/check_env.py [--short]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="skip Gymnasium's render check (a smoke run)")
    args = parser.parse_args(argv)
    failed = 0
    for env_id in dhc_env.ENV_IDS:
        ok, messages = check_one(env_id, skip_render=args.short)
        failed += not ok
        status = "passed" if ok else "FAILED"
        extra = f" ({len(messages)} warning(s): {'; '.join(messages)})" if messages else ""
        print(f"{env_id}: gymnasium check_env and SB3 check_env {status}{extra}")
    print(f"{len(dhc_env.ENV_IDS) - failed} of {len(dhc_env.ENV_IDS)} IDs passed")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
