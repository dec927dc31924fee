# TD3 hyperparameters of `dhc-bench train --algo td3`, keyed by env ID; `default` applies to all.
# Step counts are AGENT steps (one agent step = residual.decision_period env steps of 1 ms).
# `model.action_noise_std` (not an SB3 argument) builds NormalActionNoise(0, std) on the residual.
default:
  n_timesteps: 80000
  n_envs: 1
  policy: MlpPolicy
  vec: native                  # native: one DHCVectorEnv (ResidualVecEnv); dummy: SB3 DummyVecEnv (same results)
  env_kwargs: {}               # keyword arguments of the training env, e.g. {delay: [1, 2]} on a v1 ID
  normalize_reward: true
  progress_bar: true
  checkpoint_freq: 20000
  residual:
    scale: null
    decision_period: 2
    include_base_action: false
  eval:
    env_id: DHC-Tracking-v0
    scenarios: [warmup, wear]
    seeds: [1000, 1001]
    freq: 10000
  model:
    learning_rate: 1.0e-3
    buffer_size: 200000
    learning_starts: 2000
    batch_size: 256
    tau: 0.005
    gamma: 0.98
    train_freq: 4
    gradient_steps: 1
    policy_delay: 2
    action_noise_std: 0.3
    policy_kwargs:
      net_arch: [64, 64]
      activation_fn: relu
DHC-Tracking-v0: {}
DHC-Tracking-v1:
  eval:
    env_id: DHC-Tracking-v1   # held-out scenarios on the plant it trains on
