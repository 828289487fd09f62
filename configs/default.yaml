# The README's main job: residual PPO on the scripted symmetric knot, sized for <= 30 min on 2 CPU cores:
# 80k env steps (PPO rounds up to 81920) at the measured 174 env steps/s with periodic evals (docs/training.md)
# = 8 min, plus the final evaluation (10 episodes x 2 policies at standard fidelity + 10 at fast for the
# transfer gap, 2 Ray workers: 1 min 50 s). Measured twice: 10 min 3 s and 9 min 57 s on 2 idle cores; expect
# more on busy shared ones.
#   python train.py --config configs/default.yaml
# Every field not given here keeps its typed default (knotenv/training/config.py); the run folder's
# config.yaml lists them all.
train:
  algo: ppo
  mode: residual
  env_id: knotenv/SymmetricKnot-v0
  randomize: 1
  fidelity: fast
  total_timesteps: 80000
  n_envs: 2
  vec_env: subproc      # one process per sub-env: 1.81x DummyVecEnv with 2 envs on 2 free cores (bench --quick)
  seed: 0
residual:
  base: scripted-symmetric
  scale: 0.2
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024         # per sub-env: 2048 steps (~6 episodes) per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.05       # stop an update early if the policy moves too far from its base
  log_std_init: -1.6    # std 0.2 -> 0.04 action units of exploration through scale 0.2
  net_arch: [128, 128]
eval:
  freq: 10000
  episodes: 4
  n_envs: 2             # two processes: the training sub-envs idle while it runs
  fidelity: fast
checkpoint:
  freq: 20000
final_eval:
  episodes: 10
  fidelity: standard
  transfer: true
  baseline: scripted-symmetric
  workers: 2            # the 30 final episodes on 2 local Ray workers (same episodes as in-process); with
                        # --rerun add final_eval.workers=0 (recording runs in this process)
