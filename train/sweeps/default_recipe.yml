# The default PPO residual-on-PID recipe (train/hyperparams/ppo.yml: 300k agent steps, 32 envs x 128
# steps per update), on the shipped agents' task, ten training seeds. It is the check of the recipe's
# goals in docs/learned_agents.md ("The default recipe"): each run's wall time is in its
# run_info.json, and the deployment and held-out test are
#   dhc-bench sweep train/sweeps/default_recipe.yml --resume
#   dhc-bench safety $(dhc-bench sweep train/sweeps/default_recipe.yml --dry-run | awk '$2 == "seed" {print $NF "/agent"}') \
#       --select-authority runs/default-recipe
# Its agents are not submitted: the shipped
# ppo-residual-pid-v1 agents (recipe v1.0) score higher once deployed.
name: default-recipe
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: ppo-residual-pid-default
    algo: ppo
    base: pid
    seeds: 10
