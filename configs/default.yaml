# The README's main job: a policy that ties the symmetric knot without the script at run time, sized for
# <= 10 min on 2 CPU cores. It collects 100 scripted demos with DART noise (the executed action is the
# script's plus N(0, 0.02^2), the label the script's own) at standard fidelity (a clone of fast-fidelity demos
# tied 19/20 at fast but 0/20 at standard: it does not transfer), clones them into a 256-256 ReLU PPO policy
# (knotenv/learning/bc.py), then fine-tunes the clone with PPO: the exploration std starts at the demos'
# noise, the first rollouts train only the value function, the step size is small, and model.zip is the
# policy of the best periodic evaluation (the clone itself unless the fine-tune beats it). The final
# evaluation puts the fine-tuned policy, the clone (bc/model.zip) and the scripted knot side by side at
# level 1, standard fidelity, on held-out seeds 10000+ (the script's episodes play while the policy trains).
#   python train.py --config configs/default.yaml
# Every field not given here keeps its typed default (knotenv/training/config.py); the run folder's
# config.yaml lists them all.
train:
  algo: ppo
  mode: full            # the policy controls every actuator: no script at run time
  env_id: knotenv/SymmetricKnot-v0
  randomize: 1
  fidelity: standard    # of the demos, the fine-tune and its evaluations
  total_timesteps: 12288  # 6 rollouts of 2048 steps: 2 value-only, 4 fine-tuning the actor
  n_envs: 2
  vec_env: subproc      # one process per sub-env, so the two sub-envs step on both cores at once
  rollout: async        # each sub-env plays its whole rollout column in its worker (knotenv/training/async_rollout.py):
                        # an episode's last step holds the whole pull test, so SB3's lockstep would idle a core
  seed: 0
bc:
  demos: 100            # DART demos of the scripted knot, seeds 50000+ (disjoint from the final seeds 10000+)
  sigma: 0.02           # noisy demos teach the clone to recover from its own small errors; clean demos do not
  workers: 2
  epochs: 200
  learning_rate: 1.0e-3
  batch_size: 256
normalize:
  obs: true             # by the demos' statistics, frozen during the fine-tune
  reward: false
ppo:
  learning_rate: 3.0e-5 # small: a step of 3e-4 moves a cloned policy off its knot within a few updates
  n_steps: 1024         # per sub-env: 2048 steps (~8 episodes) per update
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  target_kl: 0.02       # stop an update early if the policy moves too far from the clone
  log_std_init: -3.9    # std 0.02: the demos' own noise, the states the clone has seen
  net_arch: [256, 256]
  activation: relu
  value_warmup_rollouts: 2
eval:
  freq: 4096
  episodes: 8
  n_envs: 2             # two processes: the training sub-envs idle while it runs
  fidelity: standard
  keep_best: true       # model.zip: the best periodic evaluation's policy (step 0 = the clone)
checkpoint:
  freq: 4096
final_eval:
  episodes: 40
  fidelity: standard
  transfer: false
  baseline: scripted-symmetric
  workers: 2            # the final episodes on 2 local Ray workers (same episodes as in-process); with
                        # --rerun add final_eval.workers=0 (recording runs in this process)
  baseline_during_training: true  # the baseline's standard episodes in a nice-19 process while the policy
                        # trains (same figures; not with --rerun)
