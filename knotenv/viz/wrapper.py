"""``RerunRecord``: a gymnasium wrapper that records every step of the wrapped env."""

from __future__ import annotations

import gymnasium as gym

from knotenv.viz.recorder import EpisodeRecorder


class RerunRecord(gym.Wrapper):
    """Record every reset and step of ``env`` to ``target`` (see :class:`~knotenv.viz.EpisodeRecorder`).

    Observations, rewards, flags and infos pass through unchanged; recording only
    reads the simulation. ``policy`` (optional, settable later as ``.policy``) adds
    its ``phase_name()`` to the log. The recording is finished by ``close()``.
    """

    def __init__(
        self,
        env: gym.Env,
        target: str,
        name: str = "episode",
        images_every: int | None = None,
        policy=None,
        **recorder_kwargs,
    ):
        super().__init__(env)
        self.policy = policy
        self.recorder = EpisodeRecorder(target, name, images_every=images_every, **recorder_kwargs)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.recorder.on_reset(self.env, obs, info, policy=self.policy)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.recorder.on_step(self.env, obs, action, reward, info, policy=self.policy)
        return obs, reward, terminated, truncated, info

    def close(self):
        try:
            self.recorder.close()
        finally:
            super().close()
