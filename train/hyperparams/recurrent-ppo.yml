# RecurrentPPO (sb3-contrib, `pip install 'dhc-bench[contrib]'`) hyperparameters of
# `dhc-bench train --algo recurrent-ppo`, keyed by env ID; `default` applies to all. The PPO recipe
# (ppo.yml) with an LSTM actor: the residual's memory of the actions in flight is the LSTM's state
# instead of an observation option. Step counts are AGENT steps.
default:
  n_timesteps: 300000
  n_envs: 32
  policy: MlpLstmPolicy
  vec: native
  env_kwargs: {}
  normalize_reward: true
  progress_bar: true
  checkpoint_freq: 100000
  residual:
    scale: null
    decision_period: 1
    include_base_action: false
  eval:
    env_id: DHC-Tracking-v0
    scenarios: [warmup, wear]
    seeds: [1000, 1001]
    freq: 50000
  model:
    learning_rate: 3.0e-4
    n_steps: 128               # per env; also the longest sequence the LSTM is trained on (128 ms)
    batch_size: 256
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    policy_kwargs:
      net_arch: [64]           # the MLP after the LSTM (actor and critic)
      activation_fn: tanh
      log_std_init: -1.0
      lstm_hidden_size: 32
      n_lstm_layers: 1
      enable_critic_lstm: true
DHC-Tracking-v0: {}
DHC-Tracking-v1:
  eval:
    env_id: DHC-Tracking-v1
