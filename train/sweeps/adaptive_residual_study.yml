# PPO residual on the adaptive law in the default rollout layout (32 envs x 128 steps), with and
# without the base action in its observation: ten seeds each. The study of docs/learned_agents.md,
# section 6 (why no residual on the adaptive law ships). Neither spec is submitted; deploy one with
#   dhc-bench safety $(dhc-bench sweep train/sweeps/adaptive_residual_study.yml --dry-run \
#       | awk '$1 == "ppo-residual-adaptive-default" {print $NF "/agent"}') --select-authority OUT
# and run the standstill and error-deadband filters of the study with
#   python docs/studies/adaptive_gates.py RUN_FOLDERS... --factor 1 --deadband 2e-6
name: adaptive-residual-study
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: ppo-residual-adaptive-default
    algo: ppo
    base: adaptive
    seeds: 10
  - name: ppo-residual-adaptive-default-base-action
    algo: ppo
    base: adaptive
    seeds: 10
    set:
      residual.include_base_action: true
