# The README's main job: residual PPO on the scripted symmetric knot, sized for <= 30 min on 2 CPU cores:
# 80k env steps (PPO rounds up to 81920) with periodic evals, then the final evaluation (10 episodes x 2
# policies at standard fidelity + 10 at fast for the transfer gap, 2 Ray workers; the baseline's 10 are played
# during training by a nice-19 process). Measured with idle cores, MuJoCo 4.1.0 (docs/training.md): session 21
# (fast at 1 ms), 2 min 7 s, of which training 1 min 36 s at 855.3 env steps/s (each sub-env plays its rollout
# columns and evaluation episodes in its worker) and the final evaluation 21 s; session 20 (0.909 ms): 2 min 39 s
# at 634.4; session 19, on a slow phase of the VM: 3 min 34 s at 516.2. Expect more on busy shared cores.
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
  rollout: async        # knotenv/training/async_rollout.py: each sub-env plays its whole rollout column in its worker
                        # (an episode's last step holds the whole pull test, so lockstep would idle a core); 2.77x
                        # SB3's lockstep after the first rollout in the bench (501 vs 181 env steps/s; docs/training.md)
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
  workers: 2            # the final episodes on 2 local Ray workers (same episodes as in-process); with
                        # --rerun add final_eval.workers=0 (recording runs in this process)
  baseline_during_training: true  # the baseline's 10 standard episodes in a nice-19 process while the policy
                        # trains, on the cores the lockstep sub-envs leave idle (same figures; not with --rerun)
