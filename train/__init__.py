"""Training of residual agents (floor 4: imports eval, agents, dhc_env).

* :mod:`dhc_bench.train.run` — ``dhc-bench train`` / ``python -m dhc_bench train``: one run folder per
  (algo, task, base, seed), hyperparameters from ``train/hyperparams/{algo}.yml``.
* :mod:`dhc_bench.train.compare` — ``dhc-bench compare RUN``: IAE of a shipped agent vs PID-B and the
  adaptive law on the paper's tasks under held-out drift.
"""
