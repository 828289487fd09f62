"""Record a demo bank: scripted demonstrations with every step's full state, for starts from demonstration states.

``record_demo_bank(path, knot="symmetric", seeds=range(50000, 50010), randomize=1, fidelity="fast")`` runs the
knot's scripted policy (or any policy with SB3's ``predict``) from the standard reset with each seed and writes
the file format of :mod:`knotenv.envs.demo_start` (an ``.npz``, atomically). An env then starts from its states
with ``reset(options={"start": "demo", "stage": ...})`` or ``start.mode: demo`` / ``start.demos: <path>``, and the
reverse curriculum (:mod:`knotenv.envs.curriculum`) moves the start back along each demonstration.

Each stored row is the env's state *before* a step (the reset state is step 0) with the observation there and the
action the demonstration took, so continuing a row's action from its restored state gives the next row's
observation exactly (tested). By default only demonstrations that verified are kept.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import gymnasium as gym
import numpy as np

from knotenv.configtree import to_dict
from knotenv.envs.demo_start import write_bank
from knotenv.envs.knot import KnotEnv
from knotenv.knots import catalog
from knotenv.policies.loading import scripted_policy


def record_demo_bank(
    path: str | Path,
    *,
    knot: str = "symmetric",
    seeds: Iterable[int] = range(50000, 50010),
    randomize: int = 1,
    fidelity: str = "fast",
    config=None,
    policy=None,
    keep_failures: bool = False,
) -> dict:
    """Record demonstrations into a demo bank at ``path``; returns its meta (seeds, lengths, successes).

    ``policy``: a callable ``env -> policy`` (default: the knot's scripted policy). Every step is stored (about
    7 kB each, 1.4 MB per symmetric demonstration before compression): a start replays the step before it.
    """
    spec = catalog.get(knot)
    env = gym.make(spec.env_id, randomize=randomize, fidelity=fidelity, config=config)
    u: KnotEnv = env.unwrapped
    pol = (policy or (lambda e: scripted_policy(knot, e)))(env)
    rows, kept_seeds, lengths, successes, tried = [], [], [], [], 0
    for seed in seeds:
        tried += 1
        obs, info = env.reset(seed=int(seed))
        if hasattr(pol, "reset"):
            pol.reset()
        episode, step, done = [], 0, False
        while not done:
            action, _ = pol.predict(obs, deterministic=True)
            action = np.asarray(action, dtype=np.float32)
            episode.append({**u.demo_state(), "obs": np.asarray(obs, np.float32), "action": action, "step": step})
            obs, _, term, trunc, info = env.step(action)
            step += 1
            done = term or trunc
        if info["is_success"] or keep_failures:
            d = len(kept_seeds)
            rows += [{**r, "demo": d} for r in episode]
            kept_seeds.append(int(seed))
            lengths.append(step)
            successes.append(bool(info["is_success"]))
    env.close()
    if not rows:
        raise RuntimeError(f"none of the {tried} demonstrations verified; nothing to store (keep_failures=True?)")
    meta = {
        "target": knot,
        "fidelity": fidelity,
        "randomize": randomize,
        "config": to_dict(u.base_cfg),
        "stage_names": list(u.stage_names),
        "seeds": kept_seeds,
        "lengths": lengths,
        "successes": successes,
        "tried": tried,
    }
    write_bank(path, meta, rows)
    return meta


__all__ = ["record_demo_bank"]
