"""Level 3's disturbances (``randomize=3``): what a real knotting cell's sensing and drives add to level 2.

* **Keypoint noise.** Each step, zero-mean Gaussian noise of σ ``disturb.keypoint_noise`` (m) is added to every
  coordinate of the observation's ``yarn_keypoints``, ``warp_left`` and ``warp_right`` fields, independently per
  step: a vision tracker's error on a 1 mm yarn. The simulation itself is untouched; only what a policy sees moves.
* **Actuator delay.** The drives receive the targets of ``disturb.delay_steps`` env steps earlier (a FIFO that
  starts full of the home targets, so the first steps hold still).
* **Yarn slip in a grasp.** When a grasp (a knotting finger or the pile-end gripper on a yarn end) closes, with
  probability ``disturb.slip_prob`` it catches the yarn ``disturb.slip_distance`` further in from the end than
  where it closed: the grasp's anchor on the yarn moves that far along the end segment towards its middle, so the
  yarn slides through the jaw until that point sits in it, and the end sticks out that much further.

All draws come from the env's RNG, so the same seed gives the same disturbances. The state of a disturbance
(the delay FIFO) is part of a demonstration state (:mod:`knotenv.envs.demo_start`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from knotenv.config.episode import DisturbConfig

KEYPOINT_FIELDS = ("yarn_keypoints", "warp_left", "warp_right")


class Disturbance:
    """One episode's disturbances (built at reset from ``cfg``, the simulator, the action map and the first
    snapshot's grasp flags)."""

    def __init__(self, cfg: DisturbConfig, sim, actions, snap: dict, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.sigma_mm = cfg.keypoint_noise * 1e3  # the observation's keypoints are in mm
        self.queue: deque[np.ndarray] = deque(np.array(actions.home, dtype=float) for _ in range(cfg.delay_steps))
        self._grasps = list(sim.grasps.values())  # (eq id, gripper site, jaw joint, yarn end site), GRASPS order
        self._was_on = [bool(f) for f in snap["flags"][: len(self._grasps)]]
        self.slips = 0  # grasps that slipped this episode

    def delayed(self, ctrl: np.ndarray) -> np.ndarray:
        """The targets the drives get this step: those commanded ``delay_steps`` steps ago."""
        if not self.queue:
            return ctrl
        self.queue.append(np.array(ctrl, dtype=float))
        return self.queue.popleft()

    def noisy_keypoints(self, obs: np.ndarray, layout: dict[str, slice]) -> None:
        """Add the tracker noise to the keypoint fields of the state vector ``obs`` (in place, mm)."""
        add_keypoint_noise(obs, layout, self.sigma_mm, self.rng)

    def slip(self, sim, flags) -> None:
        """After a step: each grasp that has just closed slips with probability ``slip_prob``."""
        for i, (eq_id, _site, _jaw, end) in enumerate(self._grasps):
            on = bool(flags[i])
            if on and not self._was_on[i] and self.cfg.slip_prob > 0.0 and self.rng.random() < self.cfg.slip_prob:
                slip_anchor(sim.model, eq_id, end, self.cfg.slip_distance)
                self.slips += 1
            self._was_on[i] = on

    def state(self) -> np.ndarray:
        """The delay FIFO, oldest first, (delay_steps, A)."""
        return np.array(list(self.queue), dtype=float).reshape(len(self.queue), -1)

    def restore(self, queue: np.ndarray, flags) -> None:
        """Set the delay FIFO (from :meth:`state`) and the grasp flags seen last."""
        self.queue = deque(np.array(q, dtype=float) for q in queue)
        self._was_on = [bool(f) for f in flags[: len(self._grasps)]]


def add_keypoint_noise(obs: np.ndarray, layout: dict[str, slice], sigma_mm: float, rng: np.random.Generator) -> None:
    """Add N(0, ``sigma_mm``²) to every keypoint coordinate of ``obs`` (in place; one state vector, or a batch of
    them along the leading axes), each field in ``KEYPOINT_FIELDS`` order: the tracker noise of level 3."""
    if sigma_mm <= 0.0:
        return
    for name in KEYPOINT_FIELDS:
        s = layout[name]
        obs[..., s] += rng.normal(0.0, sigma_mm, (*obs.shape[:-1], s.stop - s.start)).astype(np.float32)


def slip_anchor(model, eq_id: int, end_site: int, distance: float) -> float:
    """Move grasp ``eq_id``'s anchor on the yarn (``eq_data[0:3]``, in the end segment's frame) ``distance`` along
    the segment from its end towards its middle (at most to the middle). Returns the distance moved, m."""
    body = model.site_bodyid[end_site]
    geom = next(g for g in range(model.ngeom) if model.geom_bodyid[g] == body)
    end = model.site_pos[end_site]
    inward = model.geom_pos[geom] - end  # the end to the segment's middle, in the segment's frame
    length = float(np.linalg.norm(inward))
    if length == 0.0:
        return 0.0
    d = min(distance, length)
    model.eq_data[eq_id, 0:3] = end + inward * (d / length)
    return d


__all__ = ["KEYPOINT_FIELDS", "Disturbance", "slip_anchor"]
