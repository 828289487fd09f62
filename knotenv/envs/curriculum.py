"""A reverse curriculum over demonstration states (Salimans & Chen 2018; RFCL, ICLR 2024).

:class:`ReverseCurriculum` wraps a knot env that has a demo bank (:mod:`knotenv.envs.demo_start`). Each
demonstration has its own start step, first near its end (``start_back`` steps before its last stored step).
Every reset picks a demonstration (uniformly, or the one with the fewest episodes so far: ``"balanced"``), starts
the episode at that demonstration's current start (``reset(options={"start": "demo", "demo": i, "step": t})``),
and when the episode ends records whether it succeeded (``info["is_success"]``). Once the success rate over the
last ``window`` episodes from that start reaches ``threshold``, the start moves ``step_size`` env steps back
towards the demonstration's reset (step 0), and the window starts afresh. A start that does not succeed often
enough stays where it is. A demonstration whose start is at step 0 is *done*: its episodes start from the
standard initial state of that demonstration, and :attr:`ReverseCurriculum.progress` is 1 when all are done.

The wrapper adds ``info["curriculum"]`` to every step: the demonstration, its start step, that start's success
rate so far and the overall progress. Evaluation never uses it: the harness builds plain envs and resets them
without options.
"""

from __future__ import annotations

import dataclasses
from collections import deque

import gymnasium as gym
import numpy as np

from knotenv.config.episode import CurriculumConfig
from knotenv.configtree import check_value


class ReverseCurriculum(gym.Wrapper):
    """Start each episode at a demonstration's current start and move it back as it succeeds (module doc).

    ``env``: a knot env (through wrappers) with a demo bank; ``lengths``: for tests or a custom env, each
    demonstration's number of stored steps (default: from the env's bank). ``seed`` seeds the demo pick.
    """

    def __init__(self, env: gym.Env, config: CurriculumConfig | None = None, lengths=None, seed: int | None = None):
        super().__init__(env)
        self.config = config or CurriculumConfig()
        for f in dataclasses.fields(self.config):  # ConfigError naming the field and its range
            check_value(f"curriculum.{f.name}", f, getattr(self.config, f.name))
        if lengths is None:
            bank = env.unwrapped.demo_bank
            lengths = [len(bank.rows_of(d)) for d in range(bank.n_demos)]
        self.lengths = [int(n) for n in lengths]
        if not self.lengths or min(self.lengths) < 1:
            raise ValueError("the reverse curriculum needs at least one demonstration with a stored step")
        self.start = [max(n - 1 - self.config.start_back, 0) for n in self.lengths]  # each demo's start step
        self.results = [deque(maxlen=self.config.window) for _ in self.lengths]
        self.episodes = [0] * len(self.lengths)
        self.rng = np.random.default_rng(seed)
        self._demo: int | None = None

    @property
    def progress(self) -> float:
        """How far back the starts have moved, 0 (all at their first start) to 1 (all at step 0)."""
        first = [max(n - 1 - self.config.start_back, 0) for n in self.lengths]
        moved = sum(f - s for f, s in zip(first, self.start, strict=True))
        total = sum(first)
        return 1.0 if total == 0 else moved / total

    def _pick(self) -> int:
        if self.config.pick == "uniform":
            return int(self.rng.integers(len(self.lengths)))
        low = min(self.episodes)
        return int(self.rng.choice([i for i, n in enumerate(self.episodes) if n == low]))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise ValueError("ReverseCurriculum chooses the start itself; reset it without options")
        self._demo = d = self._pick()
        self.episodes[d] += 1
        obs, info = self.env.reset(seed=seed, options={"start": "demo", "demo": d, "step": self.start[d]})
        info["curriculum"] = self._info(d)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if (terminated or truncated) and self._demo is not None:
            self.record(self._demo, bool(info.get("is_success", False)))
        info["curriculum"] = self._info(self._demo)
        return obs, reward, terminated, truncated, info

    def record(self, demo: int, success: bool) -> bool:
        """Count one episode's outcome from ``demo``'s current start; returns whether the start moved back."""
        r = self.results[demo]
        r.append(success)
        c = self.config
        if self.start[demo] > 0 and len(r) == c.window and sum(r) / c.window >= c.threshold:
            self.start[demo] = max(self.start[demo] - c.step_size, 0)
            r.clear()
            return True
        return False

    def _info(self, demo: int | None) -> dict:
        r = self.results[demo] if demo is not None else ()
        return {
            "demo": demo,
            "start_step": None if demo is None else self.start[demo],
            "success_rate": float(np.mean(r)) if len(r) else None,
            "progress": self.progress,
        }


__all__ = ["CurriculumConfig", "ReverseCurriculum"]
