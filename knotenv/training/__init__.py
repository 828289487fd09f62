"""Training with Stable-Baselines3: typed config, env building, callbacks, the run folder.

``train.py`` (repo root) is the command line; ``docs/tutorials/train-and-evaluate.md`` the guide.
Modules import SB3/torch lazily where they can, so ``knotenv.training.config``
stays cheap to import (configs are checked before anything heavy loads).
"""

from knotenv.training.config import TrainConfig, resolve, to_resolved_dict

__all__ = ["TrainConfig", "resolve", "to_resolved_dict"]
