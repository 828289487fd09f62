# Full-control SAC in delta action mode (issue #15): the off-policy counterpart of ppo_full_delta.yaml, the
# same task, action interface and learning observations. The policy drives all 12 actuators from scratch.
#   python train.py --config configs/sac_full_delta.yaml
# The learning curve of the potential phi (mean final phi of each checkpoint, 10 episodes each):
#   python -m knotenv.training.phi_curve runs/<run> --episodes 10
# SAC does one gradient step per vector step, so its runs are short per hour (docs/explanation/action-modes.md).
train:
  algo: sac
  mode: full
  env_id: knotenv/SymmetricKnot-v0
  randomize: 0
  fidelity: fast
  total_timesteps: 300000
  n_envs: 2
  vec_env: subproc
  seed: 0
env:
  action:
    mode: delta
  task:
    learning_obs: true
    w_action: 0.001  # as in ppo_full_delta.yaml: at 0.01 the action penalty teaches the policy to hold still
normalize:
  obs: true
  reward: false
sac:
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef_auto: true
  ent_coef_init: 0.1
  log_std_init: -0.5  # explores like ppo_full_delta.yaml (full control needs wide exploration, not a residual's)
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
