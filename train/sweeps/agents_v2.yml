# Learned agents v2: residuals on the strongest bases of the v1 plant. Train, deploy, test and submit with
#   dhc-bench sweep train/sweeps/agents_v2.yml --resume --submit --root leaderboard \
#       --suite standard heldout --deploy agents/zoo
# The bases are the tuned zero (`pid+ff:tuned`: PID-B with the static friction feed-forward) and the best
# model-based controller of the v1 plant (`adaptive:v1:tuned`: the paper's adaptive LuGre compensation
# engineered for the v1 sensors), both tuned by dhc_bench.eval.tuning on cells no suite uses. Their residual
# scale is 0.02 (dhc_bench.agents.residual, DEFAULT_SCALES). PPO, 300k agent steps in the default layout of
# 32 envs x 128 steps, 10 seeds each, on DHC-Tracking-v1 under the randomized scenario with a delay of 1 or 2
# control periods drawn per episode, as the v1 agents (train/sweeps/agents_v1.yml). The off-policy residuals
# on the same bases are train/sweeps/agents_v2_offpolicy.yml. Deployment and safety: docs/learned_agents.md.
name: agents-v2
out: runs
defaults:
  task: DHC-Tracking-v1
  drift: randomized
  set:
    env_kwargs.delay: [1, 2]   # (low, high) control periods, drawn per episode
    progress_bar: false
specs:
  - name: ppo-residual-pidff-v2
    algo: ppo
    base: pid+ff:tuned
    seeds: 10
  - name: ppo-residual-servo-tuned-v2
    algo: ppo
    base: adaptive:v1:tuned
    seeds: 10
