"""Randomization levels 0 (nominal), 1 (a well-kept loom), 2 (a worn loom) and 3 (a worn loom seen and driven
through a real cell's sensors and drives), sampled from the env's RNG.

Each level is a table of real tolerances; a sample perturbs a copy of the config and gives a
:class:`~knotenv.sim.scene.ScenePose`. All draws are uniform:

==========================  =====================  =====================
parameter                   level 1                level 2
==========================  =====================  =====================
warp pitch                  ±4 %                   ±8 %
each warp's x offset        ±0.1 mm                ±0.2 mm
warp tension                13–17 N (×13/15–17/15)  11–19 N
pile (cut yarn) length      27–33 mm (±10 %)       24–36 mm (±20 %)
yarn–warp, yarn–yarn μ      0.4–0.7 (each)         0.35–0.8 (each)
yarn bending stiffness EI   ×/÷ 1.5                ×/÷ 2.25
pile offset x, y, z         ±0.2 mm                ±0.4 mm
pile yaw                    ±3°                    ±6°
==========================  =====================  =====================

Sources. The level-1 numbers are the tolerances of a well-kept hand-knotting loom as set in issue #11
(pitch from reed and dent spacing, warp tension around the thesis's ~15 N, cut pile length around the
30 mm nominal, the pile handler's placement); level 2 is about twice each. The friction range is the
dry wool-on-textile band of Morton & Hearle, *Physical Properties of Textile Fibres* (4th ed., 2008,
§25.5, Table 25.8: 0.3 with the scales to 0.5 against, up to 0.6–0.8 on swollen surfaces); EI spans
the 0.1–1 cN·mm² measured for wool yarns (docs/explanation/model.md). Nominal values: ``knotenv/config.py``.

Level 3 is level 2's tolerances plus the disturbances of :mod:`knotenv.envs.disturb`: Gaussian noise on the
observed yarn and warp keypoints, an actuator delay and yarn slip in a closing grasp (``disturb.*`` in
``knotenv.config.episode``, with their sources). Their draws come from the env's RNG during the episode.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from knotenv.config import KnotEnvConfig
from knotenv.sim.scene import ScenePose


@dataclass(frozen=True)
class Ranges:
    pitch: float  # relative ±
    warp_dx: float  # m ±
    tension: tuple  # (lo, hi) × the base tension (13–17 N around the nominal 15 N)
    yarn_length: tuple  # (lo, hi) × the base pile length (27–33 mm around 30 mm)
    stiffness_factor: float  # ×/÷
    friction: tuple  # (lo, hi), yarn–warp and yarn–yarn drawn independently
    pile_offset: float  # m ±
    pile_yaw_deg: float  # ±


LEVELS = {
    0: None,
    1: Ranges(0.04, 0.1e-3, (13 / 15, 17 / 15), (0.9, 1.1), 1.5, (0.4, 0.7), 0.2e-3, 3.0),
    2: Ranges(0.08, 0.2e-3, (11 / 15, 19 / 15), (0.8, 1.2), 2.25, (0.35, 0.8), 0.4e-3, 6.0),
}
LEVELS[3] = LEVELS[2]  # level 3: level 2's tolerances, and the disturbances (disturbed)
DISTURBED = frozenset({3})


def disturbed(level: int) -> bool:
    """Whether ``level`` adds the sensing and drive disturbances of :mod:`knotenv.envs.disturb`."""
    return level in DISTURBED


def sample(cfg: KnotEnvConfig, level: int, rng: np.random.Generator) -> tuple[KnotEnvConfig, ScenePose]:
    if level not in LEVELS:
        raise ValueError(f"randomize={level!r} is not allowed; choose one of {sorted(LEVELS)}")
    if level == 0:
        return cfg, ScenePose()
    r = LEVELS[level]
    c = copy.deepcopy(cfg)
    u = lambda: rng.uniform(-1.0, 1.0)  # noqa: E731
    c.warp.pitch = max(cfg.warp.pitch * (1 + r.pitch * u()), 2 * cfg.warp.radius * 1.05)
    c.warp.tension = cfg.warp.tension * float(rng.uniform(*r.tension))
    c.yarn.length = cfg.yarn.length * float(rng.uniform(*r.yarn_length))
    c.yarn.bending_stiffness = cfg.yarn.bending_stiffness * r.stiffness_factor ** u()
    c.yarn.friction = float(rng.uniform(*r.friction))
    c.warp.friction = float(rng.uniform(*r.friction))
    n_warps = 2 * cfg.warp.n_neighbours + 2
    pose = ScenePose(
        warp_dx=rng.uniform(-r.warp_dx, r.warp_dx, n_warps),
        yarn_offset=tuple(rng.uniform(-r.pile_offset, r.pile_offset, 3)),
        yarn_yaw=math.radians(r.pile_yaw_deg) * u(),
    )
    return c, pose
