# Residual PPO at randomize=2: the long experiment (1-2 h of training on 2 CPU cores, then about 15 min of
# final evaluation; not part of CI).
#   python train.py --config configs/ppo_residual.yaml
# Target: beat the scripted symmetric knot by >= 15 points at randomize=2 and lose <= 2 points at randomize=0
# (the evaluation commands: docs/tutorials/train-and-evaluate.md).
train:
  algo: ppo
  mode: residual
  env_id: knotenv/SymmetricKnot-v0
  randomize: 2
  fidelity: fast
  total_timesteps: 600000   # 1-2 h of training on 2 cores
  n_envs: 2
  vec_env: dummy
  seed: 0
residual:
  base: scripted-symmetric
  scale: 0.2
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.05       # stop an update early if the policy moves too far from its base
  log_std_init: -1.6
  net_arch: [128, 128]
eval:
  freq: 50000
  episodes: 10
  fidelity: fast
checkpoint:
  freq: 50000
final_eval:
  episodes: 50
  fidelity: standard
  transfer: true
  baseline: scripted-symmetric
