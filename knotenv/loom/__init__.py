"""The loom around the knot: mechanism models (heddle, weft, sley, pile preparation), patterns, config.

The env that puts them together is :class:`knotenv.envs.loom_cycle.LoomCycleEnv`
(``knotenv/LoomCycle-v0``); see ``docs/explanation/loom.md``.
"""

from knotenv.loom.config import LoomConfig, make_loom_config
from knotenv.loom.mechanisms import LoomMechanisms, MechanismFault
from knotenv.loom.patterns import Pattern, PatternError, load_pattern
from knotenv.loom.render import render_carpet

__all__ = [
    "LoomConfig",
    "LoomMechanisms",
    "MechanismFault",
    "Pattern",
    "PatternError",
    "load_pattern",
    "make_loom_config",
    "render_carpet",
]
