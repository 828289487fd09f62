"""The ``predict`` protocol shared by scripted policies and SB3 models.

``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``
accepts one observation (1-D) or a batch (2-D, one row per vector-env member)
and returns actions of the same leading shape, exactly like an SB3 model, so a
single evaluation harness judges both.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

RANDOM = "random"  # the name of :class:`RandomPolicy` in the harness


class Policy(Protocol):
    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


def forward(policies, hook: str, *args) -> None:
    """Call the episode hook ``hook`` (``reset`` or ``seed_episode``) on each policy that has it: what a policy
    wrapping others passes on."""
    for p in policies:
        if p is not None and hasattr(p, hook):
            getattr(p, hook)(*args)


def episode_starts(episode_start) -> bool:
    """Whether ``predict``'s ``episode_start`` says a new episode begins (for a single environment)."""
    return episode_start is not None and bool(np.asarray(episode_start).ravel()[0])


class RandomPolicy:
    """Uniform random actions: a floor every learned policy must beat."""

    def __init__(self, env, seed: int = 0):
        self.space = env.action_space
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)

    def seed_episode(self, episode_seed: int) -> None:
        """Draw this episode's actions from (policy seed, episode seed), not from where the last episode stopped.

        The harness calls it at every reset, so an episode's actions do not depend on which episodes ran
        before it in the same process; that is what lets distributed evaluation match the serial one.
        """
        self.rng = np.random.default_rng([self.seed, int(episode_seed)])

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        shape = (obs.shape[0], *self.space.shape) if obs.ndim == 2 else self.space.shape
        a = self.rng.uniform(self.space.low, self.space.high, size=shape).astype(np.float32)
        return a, state
