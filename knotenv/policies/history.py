"""A window of the last ``k`` state observations: what a history policy sees.

A policy acting on one observation cannot tell a vision tracker's noise from the yarn's motion; one that sees
the last few observations can average the noise away (level 3's keypoint noise is drawn afresh each step).
:class:`ObservationHistory` builds that window at run time, and :func:`stack_episodes` builds the same windows
from recorded episodes for training, so the two agree step for step. At an episode's start the window holds
the first observation repeated.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def check_history(k) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= int(k) <= 64:
        raise ValueError(f"obs_history={k!r} must be an integer in [1, 64] (observations in the window)")
    return int(k)


def history_space(space: gym.spaces.Box, k: int) -> gym.spaces.Box:
    """The space of ``k`` observations of ``space`` concatenated, oldest first."""
    k = check_history(k)
    return gym.spaces.Box(np.tile(space.low, k), np.tile(space.high, k), dtype=space.dtype)


class ObservationHistory:
    """The last ``k`` observations, oldest first, concatenated into one vector."""

    def __init__(self, k: int):
        self.k = check_history(k)
        self.frames: list[np.ndarray] = []

    def reset(self) -> None:
        self.frames = []

    def __call__(self, obs, start: bool = False) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if start or not self.frames:
            self.frames = [obs] * self.k
        self.frames = [*self.frames[1:], obs]
        return np.concatenate(self.frames)


def stack_episodes(obs: np.ndarray, lengths, k: int) -> np.ndarray:
    """Per step of the episodes laid end to end in ``obs`` (``lengths`` steps each), the window of ``k``
    observations that :class:`ObservationHistory` gives at that step."""
    k = check_history(k)
    lengths = np.asarray(lengths, dtype=int)
    if lengths.sum() != len(obs) or np.any(lengths < 1):
        raise ValueError(f"episode lengths summing to {int(lengths.sum())} do not split {len(obs)} observations")
    starts = np.repeat(np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    t = np.arange(len(obs)) - starts  # step within its episode
    rows = starts[:, None] + np.clip(t[:, None] - np.arange(k - 1, -1, -1)[None, :], 0, None)
    return np.asarray(obs)[rows].reshape(len(obs), -1)


__all__ = ["ObservationHistory", "check_history", "history_space", "stack_episodes"]
