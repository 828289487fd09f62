# Residual PPO from pixels: a CNN on the 84x84 front close-up camera plus proprioception (the state vector),
# correcting the scripted symmetric knot at randomize=1 (appearance randomization on: yarn/warp colours,
# lighting, camera jitter). The scripted base acts on the state part; the learned policy sees both.
#   MUJOCO_GL=egl python train.py --config configs/ppo_residual_pixels.yaml
# Budget: <= 2 h on 2 CPU cores, training and final evaluation together (the result: docs/explanation/pixels.md).
# The final evaluation runs on 2 Ray workers of a local runtime (final_eval.workers; the .[ray] extra):
# the same harness and per-episode results as in-process, in half the wall time.
train:
  algo: ppo
  mode: residual
  env_id: knotenv/SymmetricKnot-v0
  obs_mode: state+pixels
  randomize: 1
  fidelity: fast
  total_timesteps: 140000
  n_envs: 2
  vec_env: dummy          # one GL context per sub-env, in this process
  seed: 0
  torch_threads: 1        # with 2 threads on 2 shared cores each CNN forward waits on OpenMP, many times slower
pixels:
  cameras: [closeup]
  frame_stack: 1
  closeup:
    width: 84
    height: 84
    fovy: 30.0
    track_knot_site: false
residual:
  base: scripted-symmetric
  scale: 0.2
normalize:
  obs: true               # the state part only; images stay uint8 (SB3 scales them to [0, 1])
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.05
  log_std_init: -1.6
  net_arch: [128, 128]
  cnn_features_dim: 128
eval:
  freq: 20000
  episodes: 10
  fidelity: fast
checkpoint:
  freq: 20000
final_eval:
  episodes: 40
  fidelity: standard
  transfer: true
  baseline: scripted-symmetric
  workers: 2
