"""Gymnasium wrappers for learning on the knot envs.

:class:`ResidualAction` turns a scripted controller into a *base* that a learned
policy only corrects: the learned action ``a_res ∈ [-1, 1]^12`` moves the env
action by at most ``scale`` (in normalized action units) away from what the base
would do, ``env_action = clip(base_action + scale * a_res, -1, 1)``. With a
zero-mean initial policy the agent starts out as good as the scripted knot and
only has to learn the corrections that randomization makes necessary.

The base acts on the *raw* observation of the wrapped env (it decodes named
fields; with pixel observations, on their state part: see
:func:`knotenv.envs.pixels.state_part`); observation normalization (``VecNormalize``)
sits outside this wrapper and only affects what the learned policy sees.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from knotenv.envs.pixels import state_part


def combine_residual(base: np.ndarray, a_res: np.ndarray, scale: float, low=-1.0, high=1.0) -> np.ndarray:
    """The env action of a residual policy: ``clip(clip(base) + scale * clip(a_res, -1, 1), low, high)``.

    The one definition, shared by :class:`ResidualAction` (training) and ``policies.loading`` (evaluation).
    """
    base = np.clip(np.asarray(base, dtype=np.float64), low, high)
    a_res = np.clip(np.asarray(a_res, dtype=np.float64), -1.0, 1.0)
    return np.clip(base + scale * a_res, low, high)


class ResidualAction(gym.Wrapper):
    """Learned action = bounded correction of a base policy's action.

    ``step(a_res)`` sends ``clip(base.predict(last_obs) + scale * a_res, -1, 1)`` to the
    wrapped env, where ``last_obs`` is the observation returned by the previous
    ``reset``/``step``. The step's ``info`` gains ``base_action`` (what the base
    asked for) and ``env_action`` (what the env received).
    """

    def __init__(self, env: gym.Env, base_policy: Any, scale: float = 0.2):
        super().__init__(env)
        if not isinstance(env.action_space, gym.spaces.Box):
            raise TypeError("ResidualAction needs a Box action space")
        scale = float(scale)
        if not np.isfinite(scale) or not 0.0 <= scale <= 2.0:
            raise ValueError(f"scale={scale!r} is out of range; allowed [0, 2]")
        if not callable(getattr(base_policy, "predict", None)):
            raise TypeError(f"base_policy must have SB3's predict(obs) -> (action, state), got {base_policy!r}")
        self.base_policy = base_policy
        self.scale = scale
        self.low = env.action_space.low.astype(np.float64)
        self.high = env.action_space.high.astype(np.float64)
        shape = env.action_space.shape
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape, np.float32)
        self._last_obs: np.ndarray | None = None

    def set_scale(self, scale: float) -> None:
        """Change the largest correction (a schedule anneals it during training: knotenv.training.callbacks)."""
        scale = float(scale)
        if not np.isfinite(scale) or not 0.0 <= scale <= 2.0:
            raise ValueError(f"scale={scale!r} is out of range; allowed [0, 2]")
        self.scale = scale

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        reset = getattr(self.base_policy, "reset", None)
        if callable(reset):
            reset()
        self._last_obs = obs
        return obs, info

    def base_action(self) -> np.ndarray:
        """What the base policy does on the last observation (float64, clipped to the env's bounds)."""
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        a, _ = self.base_policy.predict(state_part(self.env, self._last_obs), deterministic=True)
        return np.clip(np.asarray(a, dtype=np.float64).reshape(self.low.shape), self.low, self.high)

    def residual_to_env(self, base: np.ndarray, a_res: np.ndarray) -> np.ndarray:
        return combine_residual(base, np.reshape(a_res, self.low.shape), self.scale, self.low, self.high)

    def step(self, action):
        base = self.base_action()
        env_action = self.residual_to_env(base, action)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        self._last_obs = obs
        info["base_action"] = base.astype(np.float32)
        info["env_action"] = env_action.astype(np.float32)
        return obs, reward, terminated, truncated, info


__all__ = ["ResidualAction", "combine_residual"]
