# Loom-cycle overrides for knotenv/LoomCycle-v0 (docs/explanation/loom.md).
# The defaults and their allowed ranges live in knotenv/loom/config.py (LoomConfig);
# this file only overrides them. Use it with
#   python -m knotenv.cli.weave --loom-config configs/loom.yaml
#   gym.make("knotenv/LoomCycle-v0", loom_config="configs/loom.yaml")
# The thesis choices, spelled out (they equal the defaults):
pattern:
  palette_size: 6        # one colour tube per colour (§6.2.4, Fig. 6.17)
cutter:
  every_rows: 2          # "piles must be cut at each two rows" (§1.2)
loom:
  working_angle: 86.0    # App. A: warp legs at 86° -> 2·15 N·cos 86° = 2.1 N per warp
sim:
  count_pull_test: false # the knot env's pull test is a check, not a loom motion
