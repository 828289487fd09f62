"""Scripted demonstrations with DART noise injection (Laskey et al. 2017), for behaviour cloning.

The scripted knot plays each episode, but the action that the env *executes* is the script's action plus
Gaussian noise of standard deviation ``sigma`` (normalized action units, clipped to [-1, 1]), while the
*label* kept for cloning is the script's clean action. The clone so sees the states that its own small
errors lead to, and what the script does to recover from them. Clean demonstrations (``sigma = 0``) never
leave the script's own path, and a clone trained on them compounds its errors (0/10 knots in the probe of
``/work/shared/notes/learning-anchors.md``); ``sigma = 0.02`` gave 10/10 at level 0 and 9/10 at level 1
from 100 demos; ``sigma = 0.05`` rarely reaches the release, so its clones never learn it.

Episode ``i`` uses seed ``seed + i`` and its own noise stream (drawn from that seed), so the demos are the
same whatever the number of worker processes. Every episode is played by the one episode loop
(:func:`knotenv.eval.episode.run_episode`) and kept, failures included: their labels are still the script's.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from knotenv.eval.episode import run_episode
from knotenv.policies.base import forward
from knotenv.policies.loading import load_policy

NOISE_STREAM = 0xDA27  # mixed into each episode's seed for its noise stream (separate from the env's)


def noise_rng(episode_seed: int) -> np.random.Generator:
    """The DART noise stream of the episode reset with ``episode_seed`` (independent of the env's own)."""
    return np.random.default_rng([int(episode_seed), NOISE_STREAM])


def add_noise(clean: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """The executed action: ``clip(clean + sigma * N(0, 1), -1, 1)`` (``clean`` itself for ``sigma = 0``)."""
    noisy = clean if sigma == 0.0 else clean + sigma * rng.standard_normal(np.shape(clean))
    return np.clip(noisy, -1.0, 1.0).astype(np.float32)


def check_sigma(sigma) -> float:
    sigma = float(sigma)
    if not np.isfinite(sigma) or not 0.0 <= sigma <= 1.0:
        raise ValueError(f"sigma={sigma!r} is out of range; allowed [0, 1] (normalized action units)")
    return sigma


class ActionNoise(gym.Wrapper):
    """The env executes ``clip(action + N(0, sigma²), -1, 1)``; ``info["executed_action"]`` says what it ran.

    The noise stream restarts at each seeded reset from that seed (:func:`noise_rng`), so an expert playing
    the env through this wrapper sees exactly the states that :class:`NoisyExpert` would lead it to.
    """

    def __init__(self, env: gym.Env, sigma: float):
        super().__init__(env)
        self.sigma = check_sigma(sigma)
        self.rng = noise_rng(0)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.rng = noise_rng(seed)
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        clean = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        executed = add_noise(clean, self.sigma, self.rng)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        info["executed_action"] = executed
        return obs, reward, terminated, truncated, info


class NoisyExpert:
    """A policy that plays ``expert``'s action plus N(0, sigma²) noise and keeps (observation, clean action).

    ``predict`` returns the noisy, clipped action that the env executes; :attr:`obs` and :attr:`labels`
    hold, per step of the current episode, the observation the expert saw and its clean (clipped) action.
    """

    def __init__(self, expert, sigma: float, name: str = "dart"):
        self.expert, self.sigma, self.name = expert, check_sigma(sigma), name
        self.rng = noise_rng(0)
        self.obs: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []
        self.executed: list[np.ndarray] = []

    def reset(self) -> None:
        self.obs, self.labels, self.executed = [], [], []
        forward((self.expert,), "reset")

    def seed_episode(self, episode_seed: int) -> None:
        self.rng = noise_rng(episode_seed)
        forward((self.expert,), "seed_episode", episode_seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, state = self.expert.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        clean = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        noisy = add_noise(clean, self.sigma, self.rng)
        self.obs.append(np.array(obs, dtype=np.float32))
        self.labels.append(clean)
        self.executed.append(noisy)
        return noisy, state


class PrivilegedExpert:
    """``expert`` acting on the env's noise-free observation (``env.unwrapped.clean_obs``), not the one it is given.

    At level 3 the observation carries a vision tracker's keypoint noise. A teacher that reads the true keypoints
    labels each noisy observation with what the script does from the true state, and the clone learns to act from
    the noisy observation alone (teacher-student distillation: Chen et al. 2019, "Learning by Cheating"). At levels
    0-2 the two observations are the same, and so are the labels.
    """

    def __init__(self, expert, env: gym.Env):
        self.expert, self.env = expert, env.unwrapped
        self.name = f"privileged-{getattr(expert, 'name', 'expert')}"
        self.clean: list[np.ndarray] = []  # per step of the current episode, the observation the teacher read

    def reset(self) -> None:
        self.clean = []
        forward((self.expert,), "reset")

    def seed_episode(self, episode_seed: int) -> None:
        forward((self.expert,), "seed_episode", episode_seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        clean = self.env.clean_obs if self.env.clean_obs is not None else obs
        self.clean.append(np.array(clean, dtype=np.float32))
        return self.expert.predict(clean, state=state, episode_start=episode_start, deterministic=deterministic)


@dataclass
class Demos:
    """Demonstrations for cloning: stacked per-step observations and clean labels, and per-episode facts."""

    obs: np.ndarray  # (steps, obs_dim) float32
    actions: np.ndarray  # (steps, act_dim) float32: the script's clean actions (the labels)
    episode_lengths: np.ndarray  # (episodes,) int
    successes: np.ndarray  # (episodes,) bool: verified knot in the noisy demo
    seeds: np.ndarray  # (episodes,) int
    settings: dict = field(default_factory=dict)
    wall_s: float = 0.0
    clean_obs: np.ndarray | None = None  # (steps, obs_dim): what a privileged teacher read (None otherwise)

    @property
    def episodes(self) -> int:
        return len(self.episode_lengths)

    def first(self, n: int) -> Demos:
        """The first ``n`` episodes (the demos of a smaller budget are a prefix of a larger one's)."""
        if not 1 <= n <= self.episodes:
            raise ValueError(f"n={n} must lie in [1, {self.episodes}]")
        steps = int(self.episode_lengths[:n].sum())
        return Demos(
            self.obs[:steps],
            self.actions[:steps],
            self.episode_lengths[:n],
            self.successes[:n],
            self.seeds[:n],
            {**self.settings, "episodes": n},
            self.wall_s,
            None if self.clean_obs is None else self.clean_obs[:steps],
        )

    def summary(self) -> dict:
        return {
            **self.settings,
            "episodes": self.episodes,
            "steps": int(self.episode_lengths.sum()),
            "script_successes": int(self.successes.sum()),
            "wall_s": self.wall_s,
        }


def _play(args) -> list[tuple]:
    """One worker's share: (seed, obs, labels, success, clean obs or None) per episode."""
    env_id, expert, seeds, sigma, randomize, fidelity, config, threads, privileged = args
    import torch

    import knotenv  # noqa: F401  (registers the env ids in a spawned worker)

    torch.set_num_threads(threads)
    env = gym.make(env_id, randomize=randomize, fidelity=fidelity, config=config)
    try:
        teacher = PrivilegedExpert(load_policy(expert, env), env) if privileged else load_policy(expert, env)
        policy = NoisyExpert(teacher, sigma)
        out = []
        for s in seeds:
            ep = run_episode(env, policy, int(s))
            clean = np.stack(teacher.clean) if privileged else None
            out.append((int(s), np.stack(policy.obs), np.stack(policy.labels), ep.success, clean))
        return out
    finally:
        env.close()


def collect(
    episodes: int,
    sigma: float = 0.02,
    *,
    env_id: str = "knotenv/SymmetricKnot-v0",
    expert: str = "scripted-symmetric",
    seed: int = 50_000,
    randomize: int = 1,
    fidelity: str = "fast",
    config: dict | None = None,
    workers: int = 1,
    privileged: bool = False,
) -> Demos:
    """``episodes`` DART demos of ``expert`` (seeds ``seed, seed+1, ...``), on ``workers`` processes.

    ``privileged``: the expert reads the noise-free observation (:class:`PrivilegedExpert`); the demos keep the
    observation the env emitted, noise included.
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be an integer >= 1")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r} must be an integer >= 1")
    check_sigma(sigma)  # before any process starts
    t0 = time.perf_counter()
    seeds = np.arange(seed, seed + episodes)
    workers = min(workers, episodes)
    jobs = [
        (env_id, expert, seeds[k::workers], sigma, randomize, fidelity, config, 1, bool(privileged))
        for k in range(workers)
    ]
    if workers == 1:
        parts = [_play(jobs[0])]
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            parts = pool.map(_play, jobs)
    rows = sorted((r for part in parts for r in part), key=lambda r: r[0])
    return Demos(
        obs=np.concatenate([r[1] for r in rows]),
        actions=np.concatenate([r[2] for r in rows]),
        episode_lengths=np.array([len(r[1]) for r in rows]),
        successes=np.array([r[3] for r in rows], dtype=bool),
        seeds=np.array([r[0] for r in rows]),
        settings={
            "env_id": env_id,
            "expert": expert,
            "sigma": float(sigma),
            "seed": int(seed),
            "randomize": int(randomize),
            "fidelity": fidelity,
            "privileged": bool(privileged),
        },
        wall_s=time.perf_counter() - t0,
        clean_obs=np.concatenate([r[4] for r in rows]) if privileged else None,
    )


__all__ = [
    "ActionNoise",
    "Demos",
    "NoisyExpert",
    "PrivilegedExpert",
    "add_noise",
    "check_sigma",
    "collect",
    "noise_rng",
]
