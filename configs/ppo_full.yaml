# Full-control PPO: the policy drives all 12 actuators from scratch (no scripted base).
#   python train.py --config configs/ppo_full.yaml
# Much harder than residual learning: expect no verified knots within a few hours on 2 cores; it is
# here as the from-scratch reference and for machines with more cores (raise train.n_envs, vec_env: subproc).
train:
  algo: ppo
  mode: full
  env_id: knotenv/SymmetricKnot-v0
  randomize: 0
  fidelity: fast
  total_timesteps: 2000000
  n_envs: 2
  vec_env: dummy
  seed: 0
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 2048
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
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
