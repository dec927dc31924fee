# Hyperparameter study of the PPO residual on PID-B (the shipped agents' task and scenario):
#   dhc-bench tune train/sweeps/tune_ppo_residual.yml            # local processes, 2 workers
#   dhc-bench tune train/sweeps/tune_ppo_residual.yml --engine dask --address tcp://HOST:8786
# Re-running the command continues the study (runs/tune/tune-ppo-residual-pid/journal.log).
#
# BUDGET: 32 trials x 100,000 agent steps = 3.2M agent steps at most (a pruned trial stops early),
# about 11 runs of the default 300k recipe. Each trial trains in 4 chunks; after each of the first
# three its policy is scored on 6 validation cells (the default intermediate cells: the soft corner
# of the training box and one draw of the training scenario, per task) and the median pruner may stop
# it; a finished trial is scored on 36 of the 39 validation cells (face_delay is left out: its
# episodes are heldout's delay_2 ones). The objective is the board's score
# (IQM against pid+ff) on the validation suite only: standard and heldout never enter tuning.
# The best configuration is written to runs/tune/tune-ppo-residual-pid/best_sweep.yml, a sweep file
# of 10 seeds at the same budget: train, deploy and test it with dhc-bench sweep.
name: tune-ppo-residual-pid
budget:
  trials: 32
  timesteps: 100000          # agent steps of every trial
  reports: 4                 # chunks of 25,000 steps: 3 intermediate reports, then the objective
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
  n_startup_trials: 8        # random trials before TPE takes over
pruner:                      # optuna.pruners.MedianPruner; steps are agent steps
  n_startup_trials: 4        # complete trials before anything is pruned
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
  name: ppo-residual-pid-tuned
