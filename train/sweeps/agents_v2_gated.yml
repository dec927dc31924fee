# Learned agents v2, gated: PPO residuals with an error gate and a price on their rate of change, on
# the tuned zero (two recipes) and on the best ranked base (adaptive:v1:tuned, the first recipe).
# Train, deploy, test and submit with
#   dhc-bench sweep train/sweeps/agents_v2_gated.yml --resume --submit --root leaderboard \
#       --suite standard-v2 heldout-v2 --deploy agents/zoo
# Why (docs/learned_agents.md, section 12): on the cells where the tuned zero `pid+ff:tuned` already
# tracks to a fraction of an encoder count (a ramp with nominal friction: 0.05 um of mean error),
# any output of the ungated residual (agents_v2.yml) makes it several times worse, which safety
# rule v2's hard limit of 1.5x a cell catches on hundreds of cells. The gate
# (`residual.error_gate`, ResidualSpec) hands the action to the base alone where the observed error
# is below 1 um and gives the residual its full authority above 2 um; the rate price
# (`residual.rate_penalty`, train/shaping.py) charges 30 reward units per decision at a unit change
# of the residual (the second recipe: a 2 um gate and a price of 100). Both were chosen on one seed
# on `validation` (the selection suite; docs/learned_agents.md, section 12, lists the arms tried and
# what the 10 seeds gave). Everything else is agents_v2.yml's recipe: PPO, 300k agent steps in the
# default layout, DHC-Tracking-v1 under `randomized` with 1-2 periods of delay, residual scale 0.02.
name: agents-v2-gated
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: ppo-residual-pidff-gated-v2
    algo: ppo
    base: pid+ff:tuned
    seeds: 10
    set:
      residual.error_gate: 1.0e-6     # [m]: the base alone below 1 um of observed error
      residual.rate_penalty: 30.0     # [reward per decision at a unit change of the residual]
  - name: ppo-residual-pidff-gated2-v2
    algo: ppo
    base: pid+ff:tuned
    seeds: 10
    set:
      residual.error_gate: 2.0e-6     # [m]: the base alone below 2 um of observed error
      residual.rate_penalty: 100.0    # [reward per decision at a unit change of the residual]
  - name: ppo-residual-servo-tuned-gated-v2
    algo: ppo
    base: adaptive:v1:tuned
    seeds: 10
    set:
      residual.error_gate: 1.0e-6     # the first gated spec's recipe, on the best ranked base
      residual.rate_penalty: 30.0
