# Hyperparameter study of the gated PPO residual on the tuned zero (train/sweeps/agents_v2_gated.yml's
# first recipe: pid+ff:tuned, error gate 1 um, rate price 30):
#   dhc-bench tune train/sweeps/tune_ppo_residual_pidff_gated.yml            # local processes, 2 workers
#   dhc-bench tune train/sweeps/tune_ppo_residual_pidff_gated.yml --engine dask --address tcp://HOST:8786
# Re-running the command continues the study (runs/tune/tune-ppo-residual-pidff-gated/journal.log).
#
# BUDGET: 32 trials x 100,000 agent steps = 3.2M agent steps at most (a pruned trial stops early),
# as tune_ppo_residual.yml. The objective is the board's score (IQM against pid+ff) on 36 of the
# 39 validation cells, and the intermediate reports score 18 of them (below): standard, heldout
# and every v2 suite never enter tuning. The space adds the residual's
# scale around the base's 0.02 and the gate's two settings to the PPO hyperparameters.
# The best configuration is written to runs/tune/tune-ppo-residual-pidff-gated/best_sweep.yml, a
# sweep file of 10 seeds at the same budget: train, deploy and test it with dhc-bench sweep.
name: tune-ppo-residual-pidff-gated
budget:
  trials: 32
  timesteps: 100000          # agent steps of every trial
  reports: 4                 # chunks of 25,000 steps: 3 intermediate reports, then the objective
recipe:
  algo: ppo
  base: pid+ff:tuned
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
  n_warmup_steps: 50000      # no pruning on the first report (Optuna prunes from step >= this; at 25k a residual has barely moved)
objective:
  suite: validation          # the only suite a study may use
  # Intermediate reports on plants of both kinds: where the base is near-perfect (face_ctp, face_ps,
  # box_stiff, draw 103) and where it is sluggish (box_soft, draw 100), 18 cells. The default (the
  # soft corner and draw 100 only) scored the trials in the opposite order to the objective
  # (docs/learned_agents.md, section 13).
  intermediate: {scenarios: [face_ctp, face_ps, box_stiff, box_soft, randomized], seeds: [100, 103]}
space:                       # dotted keys of the run configuration (train/hyperparams/ppo.yml)
  model.learning_rate: {distribution: float, low: 3.0e-5, high: 1.0e-3, log: true}
  model.n_epochs: {distribution: int, low: 3, high: 20}
  model.gamma: {distribution: float, low: 0.9, high: 0.995}
  model.gae_lambda: {distribution: float, low: 0.8, high: 0.99}
  model.clip_range: {distribution: float, low: 0.1, high: 0.3}
  model.batch_size: {distribution: categorical, choices: [128, 256, 512]}
  model.policy_kwargs.log_std_init: {distribution: float, low: -3.0, high: 0.0}
  model.policy_kwargs.net_arch: {distribution: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
  residual.scale: {distribution: float, low: 0.005, high: 0.05, log: true}
  residual.error_gate: {distribution: float, low: 5.0e-7, high: 4.0e-6, log: true}   # [m]
  residual.rate_penalty: {distribution: float, low: 3.0, high: 100.0, log: true}     # [reward per decision]
start:                       # trial 0: agents_v2_gated.yml's first recipe
  - model.learning_rate: 3.0e-4
    model.n_epochs: 10
    model.gamma: 0.98
    model.gae_lambda: 0.95
    model.clip_range: 0.2
    model.batch_size: 256
    model.policy_kwargs.log_std_init: -1.0
    model.policy_kwargs.net_arch: [64, 64]
    residual.scale: 0.02
    residual.error_gate: 1.0e-6
    residual.rate_penalty: 30.0
best:
  seeds: 10
  name: ppo-residual-pidff-gated-tuned
