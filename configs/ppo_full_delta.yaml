# Full-control PPO in delta action mode (issue #15): the policy drives all 12 actuators from scratch, each
# step moving each target by at most its drive speed x the control period (knotenv/envs/actions.py), and it
# sees the learning observations (task.learning_obs: targets, yarn ends relative to their grippers and to the
# warp gap). The task is the same as configs/ppo_full.yaml (same reward, same verified knot); only the action
# interface and the observation differ.
#   python train.py --config configs/ppo_full_delta.yaml
# The learning curve of the potential phi (mean final phi of each checkpoint, 10 episodes each):
#   python -m knotenv.training.phi_curve runs/<run> --episodes 10
# A short look (about 10 min on 2 shared cores; docs/explanation/action-modes.md):
#   python train.py --config configs/ppo_full_delta.yaml train.total_timesteps=30720 checkpoint.freq=6144 \
#     eval.freq=0 final_eval.episodes=5 final_eval.transfer=false final_eval.baseline=none
train:
  algo: ppo
  mode: full
  env_id: knotenv/SymmetricKnot-v0
  randomize: 0
  fidelity: fast
  total_timesteps: 2000000
  n_envs: 2
  vec_env: subproc
  seed: 0
env:
  action:
    mode: delta
  task:
    learning_obs: true
    # In delta mode the action is a drive speed, so the default 0.01 action penalty outweighs early progress and
    # teaches the policy to hold still. At 0.001 it costs about 0.1 per episode, against up to 1.7 of progress
    # (docs/explanation/action-modes.md).
    w_action: 0.001
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  log_std_init: -0.5
  net_arch: [256, 256]
eval:
  freq: 50000
  episodes: 5
  fidelity: fast
checkpoint:
  freq: 50000
final_eval:
  episodes: 20
  fidelity: standard
  transfer: true
  baseline: scripted-symmetric
