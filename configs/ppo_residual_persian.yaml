# Residual PPO on the scripted Persian (asymmetric) knot, level 1, fast fidelity: a short run, about 20 min of
# one core's time (1146 CPU-s measured), judged with the woven hold test like the scripted knot it corrects.
#   python train.py --config configs/ppo_residual_persian.yaml --run-dir runs/ppo_residual_persian
# The table beside the scripted knot, on the same seeds (docs/results.md, "Persian residual"):
#   python -m knotenv.cli.evaluate --env knotenv/AsymmetricKnot-v0 --policy runs/ppo_residual_persian/model.zip \
#       --policy scripted-asymmetric --episodes 50 --seed 10000 --randomize 1 --fidelity fast \
#       --json docs/results/persian_residual_L1_fast.json
# (the run's own final evaluation, section final_eval, plays the same 50 episodes into its eval.json).
# The residual scale starts at 0 and grows to 0.05 over the first half of the run: a residual that explores at
# full scale from the first step breaks the base's knot (knotenv.training.config, residual.scale_start).
train:
  algo: ppo
  mode: residual
  env_id: knotenv/AsymmetricKnot-v0
  randomize: 1
  fidelity: fast
  total_timesteps: 150000   # about 410 episodes of 362 steps; about 130 env steps per CPU-second
  n_envs: 1
  vec_env: dummy
  seed: 0
residual:
  base: scripted-asymmetric
  scale: 0.05
  scale_start: 0.0
  anneal_steps: 75000      # the first half of the run; the second trains at the full scale
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 1.0e-4
  n_steps: 2048
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.05       # stop an update early if the policy moves too far from its base
  log_std_init: -1.6
  net_arch: [128, 128]
eval:
  freq: 30000
  episodes: 10
  fidelity: fast
  at_start: false
checkpoint:
  freq: 30000
final_eval:
  episodes: 50
  fidelity: fast
  transfer: false
  baseline: scripted-asymmetric
