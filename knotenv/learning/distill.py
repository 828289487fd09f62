"""Teacher-student distillation for level 3: the clone learns to act from a noisy history of observations.

At level 3 a vision tracker's noise (σ ``disturb.keypoint_noise``, drawn afresh each step) sits on every yarn and
warp keypoint. A clone that sees one noisy observation cannot tell the noise from the yarn's motion, and a clone
trained on one fixed draw of it learns that draw. So the student is trained on

* the labels of a privileged teacher: the script reading the noise-free observation
  (:class:`knotenv.learning.dart.PrivilegedExpert`), with DART noise on the executed actions;
* ``passes`` copies of the demos, each with its own fresh draw of the tracker noise on the clean observations
  (:func:`knotenv.envs.disturb.add_keypoint_noise`, the env's own noise model);
* windows of the last ``history`` observations (:func:`knotenv.policies.history.stack_episodes`), which the
  loaded policy rebuilds at run time, so it can average the noise over steps.
"""

from __future__ import annotations

import numpy as np

from knotenv.envs.disturb import add_keypoint_noise
from knotenv.learning.dart import Demos
from knotenv.policies.history import check_history, stack_episodes

NOISE_STREAM = 0x5EED  # mixed into the training seed for the re-drawn tracker noise


def noisy_history_demos(
    demos: Demos, layout: dict[str, slice], sigma_mm: float, history: int, passes: int, seed: int = 0
) -> Demos:
    """``passes`` copies of ``demos``: clean observations plus fresh tracker noise, as windows of ``history``."""
    if demos.clean_obs is None:
        raise ValueError("the demos hold no clean observations: collect them with privileged=True")
    if not isinstance(passes, int) or passes < 1:
        raise ValueError(f"passes={passes!r} must be an integer >= 1")
    check_history(history)
    rng = np.random.default_rng([int(seed), NOISE_STREAM])
    obs = []
    for _ in range(passes):
        x = np.array(demos.clean_obs, dtype=np.float32)
        add_keypoint_noise(x, layout, sigma_mm, rng)
        obs.append(stack_episodes(x, demos.episode_lengths, history))
    return Demos(
        obs=np.concatenate(obs),
        actions=np.tile(demos.actions, (passes, 1)),
        episode_lengths=np.tile(demos.episode_lengths, passes),
        successes=np.tile(demos.successes, passes),
        seeds=np.tile(demos.seeds, passes),
        settings={**demos.settings, "history": history, "noise_passes": passes, "sigma_mm": float(sigma_mm)},
        wall_s=demos.wall_s,
    )


__all__ = ["noisy_history_demos"]
