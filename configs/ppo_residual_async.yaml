# Residual PPO on the scripted symmetric knot with async rollouts: 80k env steps on 2 subprocess sub-envs,
# periodic evals, then the final evaluation (10 episodes x 2 policies at standard fidelity + 10 at fast for the
# transfer gap, 2 Ray workers; the baseline's 10 are played during training by a nice-19 process). At best it
# ties what the script ties (7/10 against the script's 10/10 at level 1 in issue 41). The async-rollout,
# Ray and training-throughput tests and benches train it.
#   python train.py --config configs/ppo_residual_async.yaml
train:
  algo: ppo
  mode: residual
  env_id: knotenv/SymmetricKnot-v0
  randomize: 1
  fidelity: fast
  total_timesteps: 80000
  n_envs: 2
  vec_env: subproc      # one process per sub-env, so the two sub-envs step on both cores at once
  rollout: async        # each sub-env plays its whole rollout column in its worker (knotenv/training/async_rollout.py):
                        # an episode's last step holds the whole pull test, so SB3's lockstep would idle a core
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
