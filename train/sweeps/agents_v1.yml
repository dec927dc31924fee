# The shipped learned agents of the v1 plant. Train, deploy, test and submit them with
#   dhc-bench sweep train/sweeps/agents_v1.yml --resume --submit --root leaderboard \
#       --suite standard heldout --deploy agents/zoo
# Each residual spec is deployed at the largest authority factor whose worst seed is no worse than
# its base on the `validation` suite, then tested once on `heldout`; a spec that fails is not
# submitted (dhc_bench.train.safety.deploy_spec, report in agents/zoo/<spec>.safety.json).
# 45 runs: PPO residual on PID-B, PPO residual on the adaptive law (without and with a price on
# its authority), plain PPO (10 seeds each),
# SAC residual on PID-B (5 seeds), all on DHC-Tracking-v1 under the randomized scenario (friction,
# hydraulic and sensing variation) with a delay of 1 or 2 control periods drawn per episode.
# Budgets are the hyperparameter files' n_timesteps (PPO 300k, SAC 60k agent steps). The PPO specs
# keep the rollout layout they were trained with (recipe v1.0: 4 envs x 1024 steps per update);
# ppo.yml's default is now 32 envs x 128 steps, the same 4096 steps per update (dhc-bench bench,
# section 7, and docs/learned_agents.md).
name: agents-v1
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: ppo-residual-pid-v1
    algo: ppo
    base: pid
    seeds: 10
    set: &v1_0_layout
      n_envs: 4
      model.n_steps: 1024
  - name: ppo-residual-adaptive-v1
    algo: ppo
    base: adaptive
    seeds: 10
    set: *v1_0_layout
  # The residual on the adaptive law, with a price on its authority (train/shaping.py): c = 0.35,
  # the adaptive law's own mean cost per env step on the training run's evaluation cells.
  - name: ppo-residual-adaptive-penalty-v1
    algo: ppo
    base: adaptive
    seeds: 10
    set:
      <<: *v1_0_layout
      residual.action_penalty: 0.35
  - name: ppo-plain-v1
    algo: ppo
    base: none
    seeds: 10
    set: *v1_0_layout
  - name: sac-residual-pid-v1
    algo: sac
    base: pid
    seeds: 5
