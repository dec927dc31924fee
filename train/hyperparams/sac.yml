# SAC hyperparameters of `dhc-bench train --algo sac`, keyed by env ID; `default` applies to all.
# Step counts are AGENT steps (one agent step = residual.decision_period env steps of 1 ms).
# SAC's cost is its gradient steps (~38 steps/s at one gradient step per agent step on this machine):
# one gradient step every 4 agent steps keeps a 60k-step run inside ~10 minutes.
default:
  n_timesteps: 60000
  n_envs: 1
  policy: MlpPolicy
  vec: native                  # native: one DHCVectorEnv (ResidualVecEnv); dummy: SB3 DummyVecEnv (same results)
  env_kwargs: {}               # keyword arguments of the training env, e.g. {delay: [1, 2]} on a v1 ID
  normalize_reward: true
  progress_bar: true
  checkpoint_freq: 20000
  residual:
    scale: null                # null: the base's default (dhc_bench.agents.residual.DEFAULT_SCALES: pid 0.05)
    decision_period: 2
    include_base_action: false
  eval:
    env_id: DHC-Tracking-v0
    scenarios: [warmup, wear]
    seeds: [1000, 1001]
    freq: 10000
  model:
    learning_rate: 3.0e-4
    buffer_size: 200000
    learning_starts: 2000      # critic-only burn-in before the actor moves (RPL)
    batch_size: 256
    tau: 0.005
    gamma: 0.98
    train_freq: 4
    gradient_steps: 1
    ent_coef: auto
    policy_kwargs:
      net_arch: [64, 64]
      activation_fn: relu
      log_std_init: -1.0
DHC-Tracking-v0: {}
DHC-Tracking-v1:
  eval:
    env_id: DHC-Tracking-v1   # held-out scenarios on the plant it trains on
