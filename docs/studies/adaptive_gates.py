r"""Study: deployment filters on a residual over the adaptive law, scored by the safety rule on ``validation``.

A prototype, not part of the package (docs/learned_agents.md, section 6). Each trained residual of
``train/sweeps/adaptive_residual_study.yml`` (spec ``ppo-residual-adaptive-default``) runs behind
the adaptive law with its scale times ``--factor``, and its correction is passed through

* ``--gate still``: off while the reference stands still (``v_ref = 0``; the whole step task);
* ``--gate dead``: off while the measured tracking error is below ``--deadband`` [m];
* ``--gate both`` (default): both; ``--gate none``: neither (the deployed agent as it is).

The applied action is ``clip(a_base + g * factor * scale * clip(a_res, -1, 1), -1, 1)`` with the gate
``g`` in {0, 1}, which for ``g = 1`` is :class:`dhc_bench.agents.residual.ResidualAgent`'s.
It prints :func:`dhc_bench.train.safety.check_safety`'s verdict against the adaptive law, the
failures and the worst seed per task and metric. About a minute per call for ten seeds on one core.

    python docs/studies/adaptive_gates.py runs/ppo/DHC-Tracking-v1_adaptive_*_89e350fa/agent ... \\
        --factor 1 --deadband 2e-6
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

GATES = ("none", "still", "dead", "both")


class GatedResidual:
    """The adaptive law plus a loaded residual actor behind a standstill and/or error-deadband gate."""

    def __init__(self, env: Any, actor: Any, scale: float, gate: str, deadband: float) -> None:
        from dhc_bench.agents.residual import make_base
        from dhc_env import OBS_NAMES, OBS_SCALES

        self.base = make_base("adaptive", env)
        self.actor, self.scale, self.gate = actor, scale, gate
        self._e = OBS_NAMES.index("error")
        self._v = OBS_NAMES.index("v_ref")
        self._deadband = deadband / float(OBS_SCALES[self._e])  # [m] -> observation units

    def predict(
        self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """SB3's signature: the gated action for one observation ``(8,)``."""
        o = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        a, _ = self.base.predict(o, episode_start=episode_start, deterministic=True)
        res = np.clip(np.asarray(self.actor(o), dtype=np.float64).reshape(1, 1), -1.0, 1.0)
        on = True
        if self.gate in ("still", "both") and o[0, self._v] == 0.0:
            on = False
        if self.gate in ("dead", "both") and abs(o[0, self._e]) < self._deadband:
            on = False
        applied = np.asarray(a, dtype=np.float32).reshape(1, 1).astype(np.float64) + self.scale * on * res
        return np.clip(applied, -1.0, 1.0).astype(np.float32).reshape(1), None


def main() -> None:
    """Parse the arguments, run every agent on ``validation`` behind the gate and print the verdict."""
    import torch

    from dhc_bench.agents.loading import load_actor
    from dhc_bench.eval.suite import get_suite, run_suite
    from dhc_bench.train.safety import base_rows, check_safety, tagged_rows

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("agents", nargs="+", help="trained agent folders of one spec (one per training seed)")
    p.add_argument("--gate", choices=GATES, default="both")
    p.add_argument("--factor", type=float, default=1.0, help="authority factor of the training scale, in (0, 1]")
    p.add_argument("--deadband", type=float, default=2e-6, help="error deadband of the 'dead' gate [m]")
    args = p.parse_args()
    if not 0.0 < args.factor <= 1.0:
        p.error(f"--factor must be in (0, 1], got {args.factor}")
    if not args.deadband >= 0.0:
        p.error(f"--deadband must be >= 0 m, got {args.deadband}")
    suite = get_suite("validation")
    results, seeds = [], []
    for folder in args.agents:
        actor, meta = load_actor(folder)
        if meta["spec"].base != "adaptive" or meta["spec"].decision_period != 1 or meta["spec"].include_base_action:
            raise SystemExit(f"{folder}: the study takes residuals on the adaptive law, period 1, no base action")
        scale = meta["spec"].scale * args.factor

        def factory(env: Any, actor: Any = actor, scale: float = scale) -> GatedResidual:
            return GatedResidual(env, actor, scale, args.gate, args.deadband)

        results.append(run_suite(factory, suite, progress=False))
        seeds.append(int(meta["training"]["seed"]))
        print(f"{Path(folder)}: seed {seeds[-1]} done", flush=True)
    # the rule's rows, tagged by place in the list as dhc-bench safety does; reported as training seeds
    rows, base = tagged_rows(results), base_rows(args.agents[0], suite, workers=1)
    report = check_safety(rows, base)
    print(f"gate {args.gate}, factor {args.factor}, deadband {args.deadband:g} m on validation:", end=" ")
    print("PASS" if report.ok else f"FAIL ({len(report.failures)} failures)")
    for line in report.failures:  # "seed i" is the i-th folder given
        print("  ", line)
    worst: dict[tuple[str, str], tuple[int, float]] = {}
    for (i, task, metric), ratio in report.ratios.items():
        if ratio > worst.get((task, metric), (0, -1.0))[1]:
            worst[(task, metric)] = (seeds[i], ratio)
    for (task, metric), (seed, ratio) in sorted(worst.items()):
        print(f"   worst {task:9s} {metric:20s} seed {seed}: {ratio:.4f}x the adaptive law")


if __name__ == "__main__":
    main()
