"""Named reward terms with weights from :class:`~knotenv.config.TaskConfig`.

Every weighted term is reported in ``info["reward_terms"]``; their sum is the reward.

* ``progress``: change of a knot potential φ ∈ [0, 2]: half the clipped winding of
  the yarn around each target warp, plus 0.5 when the crossing word is the target
  class, plus ``w_seated`` (0.5) more when that knot is also seated on the fell.
* ``success``: once, when the pull test verifies the target knot holds.
* ``tension``: penalty on warp over-tension, relative to the configured tension.
* ``action``: penalty on the mean squared action.
* ``failure``: once, on an unrecoverable failure (yarn dropped, warp break, instability).

``task.reward_mode`` picks the terms: ``dense`` (default) all of the above; ``staged`` replaces ``progress`` by
``stage``: ``w_stage`` for each stage of the task ladder (:mod:`knotenv.knots.stages`) first reached this step,
the goal stage excepted (``success`` rewards it); ``sparse`` keeps ``success`` alone.
"""

from __future__ import annotations

import numpy as np

from knotenv.config import TaskConfig


def potential(knot_class: str, wraps, seated: bool, cfg: TaskConfig) -> float:
    """φ: the mean clipped winding over the target warps, + 0.5 for the target class, + ``w_seated`` if seated."""
    left, right = wraps  # two numbers: plain floats, no array round trip (and no generator: every step)
    left, right = min(abs(float(left)), 1.0), min(abs(float(right)), 1.0)
    w = (left + right) / 2
    hit = knot_class == cfg.target
    return float(w + 0.5 * hit + cfg.w_seated * (hit and seated))


def reward_terms(
    cfg: TaskConfig,
    *,
    phi: float,
    phi_prev: float,
    success: bool,
    failure: bool,
    max_tension: float | None,
    nominal_tension: float,
    action: np.ndarray,
    new_stages: int = 0,
) -> dict[str, float]:
    """The weighted terms of ``cfg.reward_mode``; ``max_tension``: the highest warp tension now, N (None: no
    tensions, no penalty); ``new_stages``: how many ladder stages (not the goal) were first reached this step."""
    mode = cfg.reward_mode
    if mode == "sparse":
        return {"success": cfg.w_success * float(success)}
    # (the largest excess is the largest tension's: subtracting is monotone, so the same bits as over every warp;
    # add.reduce: np.mean's numbers without its wrapper, every step)
    over = 0.0 if max_tension is None else max(max_tension - nominal_tension, 0.0) / nominal_tension
    first = {"stage": cfg.w_stage * new_stages} if mode == "staged" else {"progress": cfg.w_progress * (phi - phi_prev)}
    return {
        **first,
        "success": cfg.w_success * float(success),
        "tension": -cfg.w_tension * over,
        "action": -cfg.w_action * float(np.add.reduce(np.square(action), axis=None) / action.size),
        "failure": -cfg.w_failure * float(failure),
    }
