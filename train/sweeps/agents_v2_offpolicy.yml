# Learned agents v2, off-policy: SAC residuals on the strong bases of train/sweeps/agents_v2.yml (the same
# task, scenario, delay range and residual scale), 10 seeds each, 60k agent steps (train/hyperparams/sac.yml;
# about 10 CPU-minutes a run on one core). Train, deploy, test and submit with
#   dhc-bench sweep train/sweeps/agents_v2_offpolicy.yml --resume --submit --root leaderboard \
#       --suite standard heldout --deploy agents/zoo
name: agents-v2-offpolicy
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: sac-residual-pidff-v2
    algo: sac
    base: pid+ff:tuned
    seeds: 10
  - name: sac-residual-servo-tuned-v2
    algo: sac
    base: adaptive:v1:tuned
    seeds: 10
  - name: sac-residual-pidff-gated-v2
    algo: sac
    base: pid+ff:tuned
    seeds: 10
    set:
      residual.error_gate: 1.0e-6     # agents_v2_gated.yml's first recipe (fewest failures at 10 seeds)
      residual.rate_penalty: 30.0     # [reward per decision at a unit change of the residual]
