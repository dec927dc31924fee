# Delay-aware observations: what the action history and the frame stack buy at 1, 2 and 3 control
# periods of actuation delay (docs/learned_agents.md, "Delay-aware observations"). Run with
#   dhc-bench sweep train/sweeps/delay_obs.yml --workers 2
# PPO residual on PID-B (base pid, scale 0.05) on DHC-Tracking-v1 under the randomized scenario, trained
# and evaluated at one fixed delay d per spec; for each d: (a) no option, (b) action_history = d (exactly
# the actions in flight), (c) frame_stack = 3, (d) no option but an LSTM actor (recurrent-ppo, sb3-contrib's
# RecurrentPPO: `pip install 'dhc-bench[contrib]'`). 100k agent steps and 2 seeds here (the first measurement);
# raise `seeds` and `timesteps` to rerun it at a larger budget. The evaluation of each run
# (evaluations.csv, eval_final.json) is on the same delay: 3 scenarios x 5 seeds at 0, 50k and 100k steps;
# its first row (timesteps 0) is PID-B itself, since a zero-initialized residual acts as its base.
name: delay-obs
out: runs/delay_obs
defaults:
  algo: ppo
  base: pid
  task: DHC-Tracking-v1
  drift: randomized
  seeds: 2
  timesteps: 100000
  set:
    progress_bar: false
    checkpoint_freq: 0
    eval.env_id: DHC-Tracking-v1
    eval.scenarios: [warmup, wear, randomized]
    eval.seeds: [1000, 1001, 1002, 1003, 1004]
    eval.freq: 50000
specs:
  - {name: delay1-plain, set: {env_kwargs.delay: 1, eval.env_kwargs.delay: 1}}
  - {name: delay1-history, set: {env_kwargs.delay: 1, eval.env_kwargs.delay: 1, residual.action_history: 1}}
  - {name: delay1-stack3, set: {env_kwargs.delay: 1, eval.env_kwargs.delay: 1, residual.frame_stack: 3}}
  - {name: delay2-plain, set: {env_kwargs.delay: 2, eval.env_kwargs.delay: 2}}
  - {name: delay2-history, set: {env_kwargs.delay: 2, eval.env_kwargs.delay: 2, residual.action_history: 2}}
  - {name: delay2-stack3, set: {env_kwargs.delay: 2, eval.env_kwargs.delay: 2, residual.frame_stack: 3}}
  - {name: delay3-plain, set: {env_kwargs.delay: 3, eval.env_kwargs.delay: 3}}
  - {name: delay3-history, set: {env_kwargs.delay: 3, eval.env_kwargs.delay: 3, residual.action_history: 3}}
  - {name: delay3-stack3, set: {env_kwargs.delay: 3, eval.env_kwargs.delay: 3, residual.frame_stack: 3}}
  - {name: delay1-recurrent, algo: recurrent-ppo, set: {env_kwargs.delay: 1, eval.env_kwargs.delay: 1}}
  - {name: delay2-recurrent, algo: recurrent-ppo, set: {env_kwargs.delay: 2, eval.env_kwargs.delay: 2}}
  - {name: delay3-recurrent, algo: recurrent-ppo, set: {env_kwargs.delay: 3, eval.env_kwargs.delay: 3}}
