# Ray Tune search over the residual PPO config at randomize=2 (docs/explanation/scaling.md):
#   python -m knotenv.cli.sweep --config configs/sweep_residual.yaml
# Short by design (4 trials x 4,096 steps, 10 fast final-eval episodes each, about 3-5 min on 2 cores);
# for a real search raise sweep.trials, train.total_timesteps and final_eval.episodes, e.g.
#   python -m knotenv.cli.sweep --config configs/sweep_residual.yaml sweep.trials=32 train.total_timesteps=200000
sweep:
  name: sweep_residual
  base: [configs/ppo_residual.yaml]   # the trials start from this training config
  out: runs/sweeps
  trials: 4
  max_concurrent: 2                   # trials at once; each reserves cpus_per_trial Ray CPUs
  cpus_per_trial: 1
  seed: 0                             # random state of the search
  address: local                      # or auto / HOST:PORT for a running cluster
overrides:                            # every trial
  train.total_timesteps: 4096
  train.progress_bar: false
  train.verbose: 0
  eval.freq: 0                        # the objective is the final harness run; no periodic eval
  checkpoint.freq: 0
  final_eval.episodes: 10
  final_eval.fidelity: fast
  final_eval.transfer: false
  final_eval.baseline: none
search:                               # sampled per trial
  residual.scale: {uniform: [0.05, 0.4]}
  ppo.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  ppo.ent_coef: {choice: [0.0, 0.001, 0.01]}
