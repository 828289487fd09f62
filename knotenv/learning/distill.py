"""Teacher-student distillation for level 3: the clone learns to act from a noisy history of observations.

At level 3 a vision tracker's noise (σ ``disturb.keypoint_noise``, drawn afresh each step) sits on every yarn and
warp keypoint. A clone that sees one noisy observation cannot tell the noise from the yarn's motion, and a clone
trained on one fixed draw of it learns that draw. So the student is trained on

* the labels of a privileged teacher: the script reading the noise-free observation
  (:class:`knotenv.learning.dart.PrivilegedExpert`), with DART noise on the executed actions;
* ``passes`` copies of the demos, each with its own fresh draw of the tracker noise on the clean observations
  (:func:`knotenv.envs.disturb.add_keypoint_noise`, the env's own noise model);
* windows of the last ``history`` observations (:func:`knotenv.policies.history.stack_episodes`), which the
  loaded policy rebuilds at run time, so it can average the noise over steps;
* optionally, DAgger rounds (Ross et al. 2011): the student plays, the teacher labels the states the student
  visits (:func:`dagger_demos`), and the student is trained again on all the data so far.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from knotenv.envs.disturb import add_keypoint_noise
from knotenv.eval.episode import run_episode
from knotenv.learning.dart import Demos, PrivilegedExpert
from knotenv.policies.base import forward
from knotenv.policies.history import check_history, stack_episodes
from knotenv.policies.loading import load_policy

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


class Relabeller:
    """Plays ``student``; per step keeps the privileged teacher's (clipped) action from the noise-free
    observation, which the teacher records (DAgger's labels of the student's own states)."""

    def __init__(self, student, teacher: PrivilegedExpert):
        self.student, self.teacher = student, teacher
        self.name = f"dagger-{getattr(student, 'name', 'student')}"
        self.labels: list[np.ndarray] = []

    def reset(self) -> None:
        self.labels = []
        forward((self.student, self.teacher), "reset")

    def seed_episode(self, episode_seed: int) -> None:
        forward((self.student, self.teacher), "seed_episode", episode_seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        label, _ = self.teacher.predict(obs, episode_start=episode_start, deterministic=True)
        self.labels.append(np.clip(np.asarray(label, dtype=np.float32), -1.0, 1.0))
        return self.student.predict(obs, state=state, episode_start=episode_start, deterministic=True)


def dagger_demos(
    student: str,
    episodes: int,
    seed: int,
    *,
    env_id: str,
    expert: str,
    randomize: int,
    fidelity: str,
    config: dict | None = None,
) -> Demos:
    """``episodes`` episodes of the ``student`` policy (seeds ``seed, seed+1, ...``), labelled by the privileged
    ``expert``: the clean observations and the teacher's actions, as :func:`noisy_history_demos` takes them."""
    t0 = time.perf_counter()
    env = gym.make(env_id, randomize=randomize, fidelity=fidelity, config=config)
    try:
        teacher = PrivilegedExpert(load_policy(expert, env), env)
        policy = Relabeller(load_policy(student, env), teacher)
        clean, labels, lengths, wins = [], [], [], []
        for s in range(seed, seed + episodes):
            ep = run_episode(env, policy, s)
            clean.append(np.stack(teacher.clean))
            labels.append(np.stack(policy.labels))
            lengths.append(len(policy.labels))
            wins.append(ep.success)
    finally:
        env.close()
    obs = np.concatenate(clean)
    return Demos(
        obs=obs,
        actions=np.concatenate(labels),
        episode_lengths=np.array(lengths),
        successes=np.array(wins, dtype=bool),  # the student's own successes while it was relabelled
        seeds=np.arange(seed, seed + episodes),
        settings={"student": student, "expert": expert, "seed": seed, "randomize": randomize, "fidelity": fidelity},
        wall_s=time.perf_counter() - t0,
        clean_obs=obs,
    )


def concat(parts: list[Demos]) -> Demos:
    """Demos of several collections, end to end (each keeps its clean observations)."""
    return Demos(
        obs=np.concatenate([d.obs for d in parts]),
        actions=np.concatenate([d.actions for d in parts]),
        episode_lengths=np.concatenate([d.episode_lengths for d in parts]),
        successes=np.concatenate([d.successes for d in parts]),
        seeds=np.concatenate([d.seeds for d in parts]),
        settings={**parts[0].settings, "collections": len(parts)},
        wall_s=sum(d.wall_s for d in parts),
        clean_obs=None if any(d.clean_obs is None for d in parts) else np.concatenate([d.clean_obs for d in parts]),
    )


__all__ = ["Relabeller", "concat", "dagger_demos", "noisy_history_demos"]
