# PPO hyperparameters of `dhc-bench train --algo ppo`, keyed by env ID; `default` applies to all.
# Step counts are AGENT steps (one agent step = residual.decision_period env steps of 1 ms).
default:
  n_timesteps: 300000          # agent steps = env steps at decision_period 1; ~40 s on one core here
  n_envs: 32                   # one native vector env steps all 32 together (dhc-bench bench, section 7)
  policy: MlpPolicy
  vec: native                  # native: one DHCVectorEnv (ResidualVecEnv); dummy: SB3 DummyVecEnv (same results)
  env_kwargs: {}               # keyword arguments of the training env, e.g. {delay: [1, 2]} on a v1 ID
  normalize_reward: true       # VecNormalize on rewards only (obs are already O(1)-scaled)
  progress_bar: true
  checkpoint_freq: 100000
  residual:
    scale: null                # null: the base's default (dhc_bench.agents.residual.DEFAULT_SCALES: pid 0.05, adaptive 0.005)
    decision_period: 1         # the residual acts every 1 ms step, like the base (2 was ~20 % worse)
    include_base_action: false
  eval:                        # held-out: drift scenarios the training never sees, fixed references
    env_id: DHC-Tracking-v0
    scenarios: [warmup, wear]
    seeds: [1000, 1001]
    freq: 50000
  model:
    learning_rate: 3.0e-4
    n_steps: 128               # per env: 4096 agent steps per update (v1.0 of the recipe: 4 envs x 1024)
    batch_size: 256
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    policy_kwargs:
      net_arch: [64, 64]
      activation_fn: tanh
      log_std_init: -1.0       # residual noise std 0.37 x scale
DHC-Tracking-v0:               # the v0 agents' rollout layout (agents/zoo/ppo_*_s0..2), kept so that they reproduce
  n_envs: 4
  model:
    n_steps: 1024
DHC-Tracking-v1:
  eval:
    env_id: DHC-Tracking-v1   # held-out scenarios on the plant it trains on
