"""Reference trajectories: the refactor guard.

A short scripted episode per knot plus a random-action run, recorded as arrays. The test
``test_reference_trajectories`` replays them and compares to the stored file, so a change that
alters the simulation (even by a bit) fails until the file is regenerated on purpose:

    python -m tests.reference_trajectory      # rewrites tests/data/reference_trajectories.npz

Regenerate only for a change that is meant to alter the physics, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import knotenv  # noqa: F401  (registers the env ids)

PATH = Path(__file__).parent / "data" / "reference_trajectories.npz"
CASES = {
    "symmetric_L1_seed3": ("knotenv/SymmetricKnot-v0", 1, 3, "scripted", 80),
    "asymmetric_L0_seed0": ("knotenv/AsymmetricKnot-v0", 0, 0, "scripted", 50),
    "random_L2_seed5": ("knotenv/SymmetricKnot-v0", 2, 5, "random", 30),
}


def record(case: str) -> dict[str, np.ndarray]:
    from knotenv.policies.loading import load_policy

    env_id, level, seed, policy_name, steps = CASES[case]
    env = gym.make(env_id, fidelity="fast", randomize=level)
    if policy_name == "scripted":
        policy = load_policy("scripted-" + env_id.split("/")[1].split("Knot")[0].lower(), env)
    else:
        policy = load_policy("random", env, seed=seed)
    obs, _ = env.reset(seed=seed)
    policy.reset() if hasattr(policy, "reset") else None
    out_obs, out_rew = [obs], []
    for _ in range(steps):
        a, _ = policy.predict(obs, deterministic=True)
        obs, r, te, tr, _ = env.step(a)
        out_obs.append(obs)
        out_rew.append(r)
        if te or tr:
            break
    env.close()
    return {f"{case}/obs": np.array(out_obs), f"{case}/reward": np.array(out_rew)}


def record_all() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for case in CASES:
        out.update(record(case))
    return out


if __name__ == "__main__":
    PATH.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATH, **record_all())
    print(f"wrote {PATH}")
