# Env fidelity override: the "fast" physics (knotenv.config.FAST_OVERRIDES) written out as env overrides.
# Layer it over any training config to run *everything* (training, periodic and final evaluation) at fast
# fidelity, e.g. for a quick look without the slow standard-fidelity evaluation:
#   python train.py --config configs/default.yaml --config configs/fast.yaml
# It is also a plain env config: gym.make(..., config="configs/fast.yaml") or
#   python -m knotenv.cli.evaluate --config configs/fast.yaml ...
# (tests/test_train.py checks it stays equal to fidelity="fast").
env:
  yarn:
    self_exclude: 3
  warp:
    target_segments: 2
    neighbour_segments: 1
  sim:
    timestep: 1.0e-3
    frame_skip: 10
    tolerance: 3.0e-5
  weaver:
    coupling_solref: 2.0e-3  # 2 x the step
