# Residual SAC on the scripted symmetric knot (off-policy alternative to ppo_residual.yaml).
#   python train.py --config configs/sac_residual.yaml
# SAC does one gradient step per vector step, which keeps it at about residual PPO's env steps per second on
# 2 cores: 300k steps take about 1 h.
train:
  algo: sac
  mode: residual
  env_id: knotenv/SymmetricKnot-v0
  randomize: 2
  fidelity: fast
  total_timesteps: 300000
  n_envs: 2
  vec_env: dummy
  seed: 0
residual:
  base: scripted-symmetric
  scale: 0.2
normalize:
  obs: true
  reward: false
sac:
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 1
  gradient_steps: 1
  ent_coef_auto: true
  ent_coef_init: 0.01
  log_std_init: -3.0
  net_arch: [256, 256]
eval:
  freq: 25000
  episodes: 10
  fidelity: fast
checkpoint:
  freq: 25000
final_eval:
  episodes: 50
  fidelity: standard
  transfer: true
  baseline: scripted-symmetric
