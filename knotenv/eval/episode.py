"""The one episode loop: every tool that plays a policy in an env (evaluate, demo, bench, weave, viz) calls
:func:`run_episode`.

Hooks are objects with any of ``on_reset(env, obs, info, policy)`` and
``on_step(env, obs, action, reward, info, policy)`` (``obs`` is the observation after the
step), e.g. :class:`knotenv.viz.EpisodeRecorder`. ``stop(info) -> bool`` ends the episode
early, before the env terminates (the record then has ``stopped=True``); ``max_steps`` caps
the number of steps. The loop threads SB3's ``state`` and ``episode_start`` through
``predict``, so recurrent policies work too, and times the policy and the env separately.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """What one episode did: the harness's record fields, the final ``info``, and where the time went."""

    seed: int | None
    steps: int = 0
    total_reward: float = 0.0
    info: dict = field(default_factory=dict)
    stopped: bool = False  # ended by ``stop``/``max_steps`` rather than by the env
    wall_time: float = 0.0  # s, reset included
    reset_wall: float = 0.0
    policy_wall: float = 0.0
    env_wall: float = 0.0
    policy_cpu: float = 0.0
    env_cpu: float = 0.0

    @property
    def success(self) -> bool:
        return bool(self.info.get("is_success", False))

    def record(self) -> dict[str, Any]:
        """The per-episode record of the evaluation harness (JSON-ready)."""
        info = self.info
        return {
            "seed": None if self.seed is None else int(self.seed),
            "success": self.success,
            "knot_class": str(info.get("knot_class", "none")),
            "holds": info.get("knot_holds"),
            "hold_test": info.get("hold_test"),  # the hold test that decided (bare or woven)
            "hold_tests": {k: v["holds"] for k, v in (info.get("hold_tests") or {}).items()},  # each that ran
            "knot_time": info.get("knot_time"),
            "knot_gap": _finite_or_none(info.get("knot_gap")),
            "sim_time": float(info.get("sim_time", float("nan"))),
            "wall_time": self.wall_time,
            "failure_reason": None if self.success else info.get("failure_reason", "unknown"),
            "return": self.total_reward,
            "steps": self.steps,
            "stage": None if info.get("stage") is None else int(info["stage"]),  # the ladder stage reached
        }


def _finite_or_none(v) -> float | None:
    """A float for JSON, or None where the env gave none (or NaN: no knot to measure)."""
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None


def _calls(hooks: Iterable[Any], name: str) -> list[Callable]:
    return [getattr(h, name) for h in hooks if callable(getattr(h, name, None))]


def make_env(env_id: str, randomize: int = 0, fidelity: str = "standard", config=None):
    """The env every evaluation plays in: ``gym.make`` with the harness's three settings (also in Ray workers)."""
    import gymnasium as gym

    import knotenv  # noqa: F401  (registers the env ids, also in a fresh worker process)

    return gym.make(env_id, randomize=randomize, fidelity=fidelity, config=config)


def run_episode(
    env,
    policy,
    seed: int | None = None,
    hooks: Iterable[Any] = (),
    stop: Callable[[dict], bool] | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
) -> Episode:
    """Reset ``env`` with ``seed`` and play ``policy`` until the env ends the episode (or ``stop``/``max_steps``)."""
    hooks = list(hooks)
    on_reset, on_step = _calls(hooks, "on_reset"), _calls(hooks, "on_step")
    t0 = time.perf_counter()
    if hasattr(policy, "reset"):
        policy.reset()
    if seed is not None and hasattr(policy, "seed_episode"):  # random actions from the episode's own seed
        policy.seed_episode(seed)
    obs, info = env.reset(seed=seed)
    ep = Episode(seed=seed, info=info, reset_wall=time.perf_counter() - t0)
    for h in on_reset:
        h(env, obs, info, policy)
    state, first = None, True
    while max_steps is None or ep.steps < max_steps:
        c0, w0 = time.thread_time(), time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=np.array([first]), deterministic=deterministic)
        c1, w1 = time.thread_time(), time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(action)
        w2, c2 = time.perf_counter(), time.thread_time()
        ep.policy_wall += w1 - w0
        ep.policy_cpu += c1 - c0
        ep.env_wall += w2 - w1
        ep.env_cpu += c2 - c1
        first = False
        ep.steps += 1
        ep.total_reward += float(reward)
        ep.info = info
        for h in on_step:
            h(env, obs, action, reward, info, policy)
        if terminated or truncated:
            break
        if stop is not None and stop(info):
            ep.stopped = True
            break
    else:
        ep.stopped = True
    ep.wall_time = time.perf_counter() - t0
    return ep


__all__ = ["Episode", "make_env", "run_episode"]
