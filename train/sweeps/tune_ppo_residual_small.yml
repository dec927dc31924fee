# A small study of the same search (train/sweeps/tune_ppo_residual.yml), to try the command and
# measure it (docs/learned_agents.md, "Tuning"):
#   dhc-bench tune train/sweeps/tune_ppo_residual_small.yml
# BUDGET: 4 trials x 20,000 agent steps = 80,000 agent steps at most. Each trial trains in 2 chunks,
# is scored on the 6 default intermediate validation cells after the first (the median pruner may
# stop it once 2 trials are complete), and on 36 of the 39 validation cells at the end. Trial 0 is
# the default recipe. Too small to choose a recipe: it checks the machinery and measures its cost.
name: tune-ppo-residual-pid-small
budget:
  trials: 4
  timesteps: 20000           # agent steps of every trial
  reports: 2                 # chunks of 10,000 steps: 1 intermediate report, then the objective
recipe:                      # a sweep spec without seeds (train/sweeps/default_recipe.yml)
  algo: ppo
  base: pid
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
seed: 0                      # training seed of every trial
sampler:                     # optuna.samplers.TPESampler
  seed: 0
  n_startup_trials: 2        # random trials before TPE takes over
pruner:                      # optuna.pruners.MedianPruner; steps are agent steps
  n_startup_trials: 2        # complete trials before anything is pruned
  n_warmup_steps: 0
objective:
  suite: validation          # the only suite a study may use
space:                       # dotted keys of the run configuration (train/hyperparams/ppo.yml)
  model.learning_rate: {distribution: float, low: 3.0e-5, high: 1.0e-3, log: true}
  model.n_epochs: {distribution: int, low: 3, high: 20}
  model.gamma: {distribution: float, low: 0.9, high: 0.995}
  model.gae_lambda: {distribution: float, low: 0.8, high: 0.99}
  model.clip_range: {distribution: float, low: 0.1, high: 0.3}
  model.batch_size: {distribution: categorical, choices: [128, 256, 512]}
  model.policy_kwargs.log_std_init: {distribution: float, low: -3.0, high: 0.0}
  model.policy_kwargs.net_arch: {distribution: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
  residual.scale: {distribution: float, low: 0.02, high: 0.2, log: true}
start:                       # trial 0: the default recipe (train/hyperparams/ppo.yml)
  - model.learning_rate: 3.0e-4
    model.n_epochs: 10
    model.gamma: 0.98
    model.gae_lambda: 0.95
    model.clip_range: 0.2
    model.batch_size: 256
    model.policy_kwargs.log_std_init: -1.0
    model.policy_kwargs.net_arch: [64, 64]
    residual.scale: 0.05
best:
  seeds: 10
  name: ppo-residual-pid-tuned-small
