# Learned agents v2, tuned: the best trial (22) of the Optuna study
# train/sweeps/tune_ppo_residual_pidff_gated.yml (32 trials x 100k agent steps on 2 workers, 1004 s
# of wall time; objective: the board's score on 36 validation cells, 8.48 against the start
# recipe's 6.87), written by `dhc-bench tune` as runs/tune/tune-ppo-residual-pidff-gated/best_sweep.yml
# and copied here unchanged. Train, deploy, test and submit with
#   dhc-bench sweep train/sweeps/agents_v2_tuned.yml --resume --submit --root leaderboard \
#       --suite standard-v2 heldout-v2 --deploy agents/zoo
# docs/learned_agents.md, section 13, has the study and what the safety rule says.
name: ppo-residual-pidff-gated-tuned
out: runs
specs:
- name: ppo-residual-pidff-gated-tuned
  algo: ppo
  seeds: 10
  base: pid+ff:tuned
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]
    progress_bar: false
    model.learning_rate: 0.00011176247811966016
    model.n_epochs: 5
    model.gamma: 0.9157677261624266
    model.gae_lambda: 0.8659572259244194
    model.clip_range: 0.15667072553661832
    model.batch_size: 128
    model.policy_kwargs.log_std_init: -1.7105038020782004
    model.policy_kwargs.net_arch: [64, 64]
    residual.scale: 0.03893918789271635
    residual.error_gate: 2.145696889672903e-06
    residual.rate_penalty: 37.72102128645211
  timesteps: 100000
