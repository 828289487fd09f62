# PPO with a reverse curriculum from demonstration states (issue 41): no behaviour cloning, no script in the
# policy. The scripted knot records demos.count demos (fast fidelity, level 1); each episode starts at a
# demonstration's current start, which moves curriculum.step_size steps back towards the demo's reset once
# curriculum.threshold of the last curriculum.window episodes from it verified (knotenv/envs/curriculum.py).
# The final evaluation is the harness from the standard reset on held-out seeds 10000+.
#   nice -n 10 python -m knotenv.learning.reverse_curriculum --config configs/ppo_reverse_curriculum.yaml \
#     --run-dir runs/rc_L1_staged
#   (continue it: python -m knotenv.learning.reverse_curriculum --run-dir runs/rc_L1_staged --resume)
# Evaluate a run's policy (delta actions and learning observations, as trained):
#   python -m knotenv.cli.evaluate --policy runs/rc_L1_staged/model.zip --config runs/rc_L1_staged/env.yaml \
#     --randomize 1 --fidelity fast --episodes 50 --seed 10000
run:
  knot: symmetric
  randomize: 1
  fidelity: fast
  total_timesteps: 1000000
  n_envs: 2
  seed: 0
  checkpoint_freq: 20000
  log_freq: 2048
demos:
  count: 20
  seed: 50000
curriculum:
  # a start moves back after 3 of its last 4 episodes verified; 20 steps (0.2 s) at a time from 5 steps before
  # the end: about 10 moves per 207-step demo
  threshold: 0.75
  window: 4
  step_size: 20
  start_back: 5
  pick: balanced
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # a quiet start: in delta mode a zero action holds the drives, and the demo states are near a knot already
  log_std_init: -1.0
  net_arch: [256, 256]
final_eval:
  episodes: 50
  seed: 10000
  fidelity: fast
env:
  action:
    # delta: a zero action holds the drives where the demo state left them, while an untrained policy's mean
    # absolute action commands the middle of every range; from every distance to the demo's end the untrained
    # policy verified more knots in delta mode (docs/results/rl_reverse_curriculum_L1.json, action_mode_probe)
    mode: delta
  task:
    learning_obs: true
    w_action: 0.001  # as configs/ppo_full_delta.yaml: the default 0.01 outweighs progress in delta mode
    # staged: a bonus for each ladder stage first reached (tight, seated) beyond the start state's. With dense the
    # potential phi does not change between tails out and seated, and the start stalled 107 steps before the end
    # (progress 0.51 at 170k steps); staged passed that point (docs/results/rl_reverse_curriculum_L1*.json)
    reward_mode: staged
