# PPO from scratch on the task ladder's rung "wrap_second" (issue 41): the episode succeeds, and ends, once
# both warps wrapped (the first, then the second, each at least 0.8 turns). Delta actions and the learning
# observations, as configs/ppo_full_delta.yaml; level 1, fast fidelity.
# The final evaluation is the harness from the standard reset on held-out seeds 10000+, 50 episodes, beside the
# scripted knot on the same rung. Results: docs/results/ppo_ladder_wrap_second.json.
#   nice -n 10 python train.py --config configs/ppo_ladder_wrap_second.yaml --run-dir runs/ladder_wrap_second
# Evaluate the policy again:
#   python -m knotenv.cli.evaluate --env knotenv/SymmetricKnot-WrapSecond-v0 --policy runs/ladder_wrap_second/model.zip \
#     --randomize 1 --fidelity fast --episodes 50 --seed 10000 action.mode=delta task.learning_obs=true
train:
  algo: ppo
  mode: full
  env_id: knotenv/SymmetricKnot-WrapSecond-v0
  randomize: 1
  fidelity: fast
  total_timesteps: 300000
  n_envs: 2
  vec_env: dummy
  seed: 0
env:
  action:
    mode: delta
  task:
    learning_obs: true
    w_action: 0.001  # as configs/ppo_full_delta.yaml: the default 0.01 outweighs progress in delta mode
    reward_mode: dense  # shaped by winding progress: random play reaches no stage, so staged pays nothing
                        # (python -m knotenv.learning.probes reward-mode)
normalize:
  obs: true
  reward: true
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  log_std_init: -0.5
  net_arch: [256, 256]
eval:
  freq: 20000
  episodes: 10
  fidelity: fast
checkpoint:
  freq: 20000
final_eval:
  episodes: 50
  fidelity: fast
  transfer: false
  seed: 10000
  baseline: scripted-symmetric
